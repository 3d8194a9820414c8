"""
Keyword settings of the core classes, with their defaults taken from the schema.

Each class names its settings once, as ``{keyword: schema parameter}``; a keyword left
out (or None) takes that parameter's default (the paper's value), so no default is
written twice.
"""

from cnf_fuzzy_ros.params.schema import default_of, SPECS

__all__ = ['from_config', 'resolve']


def resolve(names, given, owner):
    """
    Return ``{keyword: value}`` for every keyword of ``names`` (keyword -> parameter).

    ``given`` holds the keywords passed; a missing or None one takes the default of its
    parameter.  Raises TypeError naming ``owner`` for a keyword it does not know.
    """
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise TypeError(f'{owner}: unknown setting(s) {", ".join(unknown)}; known: '
                        + ', '.join(names))
    value = {key: default_of(SPECS[name]) if given.get(key) is None else given[key]
             for key, name in names.items()}
    for key, name in names.items():
        choices = SPECS[name].choices   # the schema's rule, not a copy of it
        if choices and value[key] not in choices:
            raise ValueError(f'{owner}: {key} ({name}) must be one of {", ".join(choices)}, '
                             f'not {value[key]!r}')
    return value


def from_config(names, cfg):
    """Return ``{keyword: cfg[parameter]}`` for every keyword of ``names``."""
    return {key: cfg[name] for key, name in names.items()}
