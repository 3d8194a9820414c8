"""The one way a report writes a number into a Markdown table cell."""

import numbers


def cell(value, spec='.4g'):
    """
    Return ``value`` as a table cell: a number in ``spec``, a list joined with ' / '.

    Parameters
    ----------
    value : float, int, str, list or None
        A metric (one number, or one per joint), a parameter value, or nothing.
    spec : str
        The format of a float (``'.4g'``, ``'.4f'``).

    Returns
    -------
    str
        '-' for None; each entry of a list formatted the same way, joined with ' / ';
        a float (numpy's too) formatted with ``spec``; anything else (an int, a bool,
        a str) as ``str`` gives it.

    """
    if value is None:
        return '-'
    if isinstance(value, (list, tuple)):
        return ' / '.join(cell(v, spec) for v in value)
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral):
        return f'{value:{spec}}'
    return str(value)
