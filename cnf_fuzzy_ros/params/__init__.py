"""The parameter schema as data: defaults, units, rules, parameter files."""
