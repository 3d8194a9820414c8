"""
A command's errors as one line and an exit status, never a traceback unless asked.

The bag tools (cnf_fuzzy_analyze, cnf_fuzzy_identify) end the same way: a user's mistake
(a bad bag, a bad option, a bad parameter) is one ``PROG: error: ...`` line and status
2; anything else is one ``PROG: unexpected error: ...`` line and status 3, or its
traceback with ``--debug``.
"""

import sys

from cnf_fuzzy_ros.params.parameter_spec import ConfigError

__all__ = ['USER_ERROR', 'UNEXPECTED_ERROR', 'exit_status']

USER_ERROR = 2
UNEXPECTED_ERROR = 3


def exit_status(prog, action, user_errors, debug=False):
    """
    Run ``action()`` and return the command's exit status (0 when it returns).

    ``user_errors``: the exception classes that are the user's mistake, printed as their
    message; a ConfigError is one too, printed as its problems.  With ``debug`` an
    unexpected exception propagates.
    """
    try:
        action()
    except user_errors as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return USER_ERROR
    except ConfigError as error:
        print(f'{prog}: error: ' + '; '.join(error.problems), file=sys.stderr)
        return USER_ERROR
    except Exception as error:  # never a traceback for the user, unless asked
        if debug:
            raise
        print(f'{prog}: unexpected error: {type(error).__name__}: {error} '
              '(run with --debug for the traceback)', file=sys.stderr)
        return UNEXPECTED_ERROR
    return 0
