"""apps.error_exit: a user's mistake is one line and 2, anything else one line and 3."""

from cnf_fuzzy_ros.apps.error_exit import exit_status
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import pytest


class BadInput(Exception):
    pass


def raising(error):
    def action():
        raise error
    return action


def one_line(capsys):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


def test_an_action_that_returns_is_status_0_and_says_nothing(capsys):
    ran = []
    assert exit_status('tool', lambda: ran.append(1), (BadInput,)) == 0
    assert ran == [1] and capsys.readouterr().err == ''


def test_a_user_error_is_its_message_and_status_2(capsys):
    assert exit_status('tool', raising(BadInput('bag.mcap: no such bag')), (BadInput,)) == 2
    assert one_line(capsys) == 'tool: error: bag.mcap: no such bag'


def test_a_config_error_is_its_problems_and_status_2(capsys):
    error = ConfigError(["'a' (1): must be > 2", "'b': unknown"])
    assert exit_status('tool', raising(error), (BadInput,)) == 2
    assert one_line(capsys) == "tool: error: 'a' (1): must be > 2; 'b': unknown"


def test_anything_else_is_status_3_with_no_traceback_unless_debug(capsys):
    assert exit_status('tool', raising(KeyError('x')), (BadInput,)) == 3
    line = one_line(capsys)
    assert line.startswith("tool: unexpected error: KeyError: 'x'"), line
    assert '--debug' in line
    with pytest.raises(KeyError):
        exit_status('tool', raising(KeyError('x')), (BadInput,), debug=True)
