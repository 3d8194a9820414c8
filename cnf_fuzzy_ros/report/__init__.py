"""All rendering: the figures, report.md files, the README tables and their numbers."""
