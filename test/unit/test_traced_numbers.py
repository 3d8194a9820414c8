"""
Every number in the prose of README.md and docs/*.md is generated, traced or a constant.

The rule is report/traced_numbers.py's docstring: a figure outside a generated block must
sit in a paragraph (list item, table row) that names a record file holding it at the
printed precision, or be a constant of the configuration, of a source file the paragraph
names, or of the allow-list docs/paper_constants.yaml.
"""

import json
import os

from cnf_fuzzy_ros.report import traced_numbers
from cnf_fuzzy_ros.report.traced_numbers import check, check_text, DOCUMENTS
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: Documents not yet brought under the rule, each still printing untraced figures.  An
#: entry here is a known gap, listed so that it is not silently skipped; remove it once
#: the document passes (test_no_finished_document_is_listed_as_unfinished says when).
#: Empty: every document of DOCUMENTS is under the rule.
UNFINISHED = ()
FINISHED = tuple(d for d in DOCUMENTS if d not in UNFINISHED)


def _gaps(findings):
    return [f for f in findings if f.untraced]


@pytest.fixture(scope='module')
def constants():
    return traced_numbers.configuration_constants(ROOT), traced_numbers.load_allow_list(ROOT)


@pytest.mark.parametrize('document', FINISHED)
def test_every_number_of_the_prose_is_traced(document):
    untraced = [str(f) for f in _gaps(check(ROOT, [document]))]
    assert not untraced, (
        f'{len(untraced)} untraced numbers (put the figure in a generated block, name the '
        'record that holds it, or drop it):\n' + '\n'.join(untraced))


def test_no_finished_document_is_listed_as_unfinished():
    passing = [d for d in UNFINISHED if not _gaps(check(ROOT, [d]))]
    assert not passing, f'these pass now: remove them from UNFINISHED: {passing}'


def _untraced(tmp_path, constants, text, record=None):
    """Return the untraced figures of ``text``, with ``record`` as docs/bench/record.json."""
    if record is not None:
        (tmp_path / 'docs' / 'bench').mkdir(parents=True, exist_ok=True)
        (tmp_path / 'docs' / 'bench' / 'record.json').write_text(json.dumps(record))
    values, allow_list = constants
    return [str(f) for f in check_text(str(tmp_path), 'README.md', text, values, allow_list)
            if f.untraced]


def test_a_typed_time_with_no_record_is_untraced(tmp_path, constants):
    found = _untraced(tmp_path, constants, 'Intro.\n\nThe batch took 18.6 s here.\n')
    assert found == ['README.md:3: 18.6 s is untraced']


def test_the_same_time_naming_a_record_that_holds_it_is_traced(tmp_path, constants):
    text = 'The batch took 18.6 s (`docs/bench/record.json`).\n'
    assert _untraced(tmp_path, constants, text, {'batch': {'wall_s': 18.585566}}) == []


def test_the_same_time_naming_a_record_that_holds_another_is_untraced(tmp_path, constants):
    text = 'The batch took 18.6 s (`docs/bench/record.json`).\n'
    found = _untraced(tmp_path, constants, text, {'batch': {'wall_s': 2.9}})
    assert found == ['README.md:1: 18.6 s is untraced (names docs/bench/record.json, none '
                     'holds it)']


def test_a_named_record_that_does_not_exist_traces_nothing(tmp_path, constants):
    assert _untraced(tmp_path, constants, 'It took 18.6 s (`docs/bench/gone.json`).\n') == \
        ['README.md:1: 18.6 s is untraced']


def test_the_record_traces_only_its_own_paragraph(tmp_path, constants):
    text = 'Took 18.6 s (`docs/bench/record.json`).\n\nAgain 18.6 s.\n'
    assert _untraced(tmp_path, constants, text, {'wall_s': 18.6}) == \
        ['README.md:3: 18.6 s is untraced']


@pytest.mark.parametrize('printed, value, traced', [
    ('97.4 %', 0.9741, True),      # a percentage is also the record's fraction
    ('97.4 %', 97.4, True),
    ('97.4 %', 0.9736, True),      # 97.36 rounds to 97.4
    ('97.4 %', 0.9734, False),
    ('55 ms', 0.0553, True),       # ms and us are also the record's seconds
    ('9.0 us', 9.007e-6, True),
    ('0.48 s', 481.9, True),       # s is also the record's ms: 481.9 ms is 0.4819 s
    ('0.49 s', 481.9, False),
    ('0.4819 s', 481.9, True),
    ('1.257e+04', 12573.2, True),
    ('1.257e+04', 12583.2, False),
    ('2026-12-18', '2026-12-18T03:46:04+00:00', True),
    ('2026-12-15', '2026-12-18T03:46:04+00:00', False),
])
def test_a_record_holds_a_number_at_the_printed_precision(tmp_path, constants, printed,
                                                          value, traced):
    text = f'Measured: {printed} (`docs/bench/record.json`).\n'
    assert (_untraced(tmp_path, constants, text, {'value': value}) == []) == traced


def test_numbers_inside_a_record_s_strings_count(tmp_path, constants):
    text = 'The campaign ran 1234 runs (`docs/bench/record.json`).\n'
    assert _untraced(tmp_path, constants, text, {'command': 'tool --runs 1234'}) == []


def test_a_directory_names_the_records_in_it(tmp_path, constants):
    text = 'A session of 836 s (`docs/bench/`).\n'
    assert _untraced(tmp_path, constants, text, {'wall_time_s': 835.6}) == []


def test_what_is_not_prose_is_not_checked(tmp_path, constants):
    text = '\n'.join([
        '<!-- generated: block (python -m tool) -->',
        '| run | 18.6 s |',
        '<!-- end generated: block -->',
        '',
        'Run `tool --runs 18` and see [the record](docs/bench/r18.json) or <!-- 18.6 -->.',
        '',
        '```bash',
        'tool --duration 18.6',
        '```',
        '',
        '    tool --duration 18.6',
        '',
        'See https://example.org/v18/page.',
    ]) + '\n'
    assert _untraced(tmp_path, constants, text) == []


@pytest.mark.parametrize('text', [
    'Eq. (10) and Eqs. (9) and (11), Fig. 3, Figs. 1, 4, Section 3.1, Table 2.',
    'Errata E4 and E14, issue 11, claims 4 and 7, law 2, joints 1 and 2, new controller 1.',
    'On Python 3.11 with ROS 2 Jazzy; q2, q̇1, UR5e, float64, 2n states, ur5e.yaml, (M⁻¹)22.',
    '1. a first step\n2. a second step',
    'Lin, Pachter & Banda (1998); International Journal of Control, 1998.',
])
def test_references_versions_names_and_list_markers_are_not_figures(tmp_path, constants,
                                                                    text):
    assert _untraced(tmp_path, constants, text + '\n') == []


@pytest.mark.parametrize('text, untraced', [
    ('The loop runs at 1 kHz with Q = 50 I on the 2-DOF arm.', []),
    ('The loop runs at 7 kHz.', ['README.md:1: 7 is untraced']),
    # config/paper.yaml: watchdog.timeout 0.05 s, control.accel_limit [47.5, 30]
    ('The timeout is 50 ms, sat_h is [47.5, 30].', []),
    ('The timeout is 51 ms.', ['README.md:1: 51 ms is untraced']),
    # a source file named beside the number holds it (a test's tolerance)
    ('Equal to 1e-9 (`test/unit/test_batch_simulation.py`).', []),
    ('Equal to 1e-9.', ['README.md:1: 1e-9 is untraced']),
])
def test_constants_of_the_configuration_the_code_and_the_allow_list(tmp_path, constants,
                                                                    text, untraced):
    assert _untraced(tmp_path, constants, text + '\n') == untraced


def test_every_allow_list_entry_gives_its_reason():
    for entry in traced_numbers.load_allow_list(ROOT):
        assert entry['reason'].strip(), entry


def test_the_constants_come_from_the_configuration():
    values = traced_numbers.configuration_constants(ROOT)
    # control.lyapunov_q, control.accel_limit, the tuner's torque-limit bound, the goal
    assert {50.0, 47.5, 30.0, 0.005, 0.03} <= set(values)


def test_a_list_or_a_table_has_what_its_caption_names(tmp_path, constants):
    text = ('Measured (`docs/bench/record.json`):\n\n- took 18.6 s\n- and 2.9 s\n\n'
            '| run | wall |\n|---|---|\n| batch | 18.6 s |\n\n# Next\n\n- took 18.6 s\n')
    assert _untraced(tmp_path, constants, text, {'wall_s': 18.6}) == [
        'README.md:4: 2.9 s is untraced (names docs/bench/record.json, none holds it)',
        'README.md:12: 18.6 s is untraced']


#: Numbers of this file for the next test: one in its code, one only in a comment.
CODE_ONLY = 27.1828   # and 31.4159 is only in this comment


@pytest.mark.parametrize('text, untraced', [
    ('A code constant, 27.1828 (`test/unit/test_traced_numbers.py`).', []),
    ('A comment, 31.4159 (`test/unit/test_traced_numbers.py`).',
     ['README.md:1: 31.4159 is untraced']),
])
def test_a_source_file_holds_its_code_s_numbers_not_its_comments(tmp_path, constants,
                                                                 text, untraced):
    assert _untraced(tmp_path, constants, text + '\n') == untraced
