"""The tolerance rule of evaluation/result_tolerance.py, against the round-off it is meant for."""

import json
import os

from cnf_fuzzy_ros.campaigns.round_off import step_metrics_perturbed
from cnf_fuzzy_ros.evaluation import result_tolerance as rt
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SENSITIVITY = os.path.join(ROOT, 'docs', 'result_tolerance', 'sensitivity.json')
#: The chattering case of the paper step study that first failed on another processor
#: (docs/step_study/paper/steps.json: CNF with the set-point rho, no F, one r_max step).
CHATTERING_CASE = ('cnf_set_point', False, 1.0)


def test_one_ulp_moves_a_chattering_run_beyond_1e9_but_within_the_stated_tolerance():
    base = step_metrics_perturbed(*CHATTERING_CASE, (0, 0))
    moved = step_metrics_perturbed(*CHATTERING_CASE, (1, 0))
    assert rt.chatters({'joints': base})
    a, b = base[0]['torque_total_variation'], moved[0]['torque_total_variation']
    assert abs(a - b) > 1e-9 * abs(a)                     # 1e-9 would test the processor
    assert rt.tolerance_for('torque_total_variation', True).holds(a, b)
    assert not rt.SMOOTH.holds(a, b)
    assert rt.mismatches({'runs': [{'joints': base}]}, {'runs': [{'joints': moved}]}) == []


def test_one_ulp_leaves_a_smooth_run_within_1e9():
    base = step_metrics_perturbed('linear', False, 0.5, (0, 0))
    moved = step_metrics_perturbed('linear', False, 0.5, (1, 1))
    assert not rt.chatters({'joints': base})
    assert rt.mismatches({'runs': [{'joints': base}]}, {'runs': [{'joints': moved}]}) == []


def _record():
    with open(SENSITIVITY, encoding='utf-8') as stream:
        return json.load(stream)


def test_the_sensitivity_record_names_its_command_commit_and_processor():
    record = _record()
    assert record['command'].startswith('python -m cnf_fuzzy_ros.apps.measure_round_off')
    assert record['machine']['git_commit'] and record['machine']['processor']


def test_every_chattering_tolerance_is_factor_times_what_one_ulp_did():
    measured = {key[:-len(' (chattering)')]: value
                for key, value in _record()['sensitivity'].items()
                if key.endswith('(chattering)')}
    for quantity, tolerance in rt.CHATTERING.items():
        seen = measured[quantity]
        form = 'rel' if tolerance.rel else 'abs'
        # at least FACTOR x the record, rounded up by at most 10 % (the table's digits)
        assert rt.FACTOR * seen[form] * (1 - 1e-12) <= getattr(tolerance, form) <= \
            1.1 * rt.FACTOR * seen[form], quantity
    # no quantity that one ulp moved more than the default allows is left to the default
    for quantity, seen in measured.items():
        if quantity not in rt.CHATTERING:
            assert seen['rel'] <= rt.CHATTERING_DEFAULT.rel / rt.FACTOR, quantity


def test_every_smooth_quantity_moved_by_less_than_the_smooth_tolerance():
    for key, seen in _record()['sensitivity'].items():
        if key.endswith('(smooth)'):
            assert seen['abs'] <= rt.SMOOTH.abs or seen['rel'] <= rt.SMOOTH.rel / 10, key


def _run(tv, sat=0.0, status='ok'):
    return {'status': status, 'metrics': {'torque_total_variation': [tv, tv],
                                          'accel_saturation_fraction': [sat, 0.0]}}


def test_the_regime_is_decided_per_run():
    committed = {'runs': [_run(100.0), _run(100.0, sat=0.3)]}
    # 1 % on the chattering run passes, 1e-6 on the smooth one does not
    assert rt.mismatches(committed, {'runs': [_run(100.0), _run(101.0, sat=0.3)]}) == []
    found = rt.mismatches(committed, {'runs': [_run(100.0001), _run(100.0, sat=0.3)]})
    assert len(found) == 2 and all('runs[0]' in line and 'smooth' in line for line in found)


def test_a_record_that_cannot_show_sat_h_idle_is_taken_as_chattering():
    # a Monte Carlo case keeps the torque-limit fraction only
    assert rt.chatters({'metrics': {'rms_error': [0.1], 'torque_limit_fraction': [0.0]}})
    assert not rt.chatters({'metrics': {'rms_error': [0.1], 'torque_limit_fraction': [0.0],
                                        'accel_saturation_fraction': [0.0, 0.0]}})


@pytest.mark.parametrize('fresh, where', [
    ({'runs': [_run(100.0, status='diverged')]}, 'status'),             # verdicts exact
    ({'runs': [{**_run(100.0), 'extra': 1}]}, 'keys differ'),
    ({'runs': []}, 'items'),
    ({'runs': [_run(float('inf'))]}, 'torque_total_variation'),
])
def test_structure_and_verdicts_are_exact(fresh, where):
    found = rt.mismatches({'runs': [_run(100.0)]}, fresh)
    assert found and where in found[0]


def test_machine_measurements_are_not_compared_and_assert_names_the_difference():
    assert rt.mismatches({'wall_time_s': 1.0, 'x': 2.0}, {'wall_time_s': 9.0, 'x': 2.0}) == []
    with pytest.raises(AssertionError, match=r'document\.x: committed 2\.0, now 3\.0'):
        rt.assert_matches({'x': 2.0}, {'x': 3.0})
