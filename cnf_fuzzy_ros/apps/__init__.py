"""The command lines: arguments, their checks and what they print (argparse only)."""
