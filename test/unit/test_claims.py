"""Verdict logic of the Section 3 claims, fed with hand-made metrics (the oracle)."""

import copy

from cnf_fuzzy_ros.evaluation.claims import better, claims_markdown, compare, EQUAL_MARGIN
from cnf_fuzzy_ros.evaluation.claims import evaluate_claims, growth_ratio, LOG_GROWTH_RATIO
from cnf_fuzzy_ros.evaluation.claims import theta_bounded, theta_envelope, verdict
from cnf_fuzzy_ros.model.robot_model import make_config
import numpy as np
import pytest
import shared_runs

#: A hand-made run set in which every claim holds clearly (differences >= 20 %).
CLEAR = {
    'cnf': {'rms_error': [1.0, 1.0], 'overshoot': [0.1, 0.1], 'settling_time': [None, None],
            'max_abs_error_after_5s': [1.0, 1.0], 'torque_total_variation': [500.0, 500.0],
            'rms_compensation_error': [20.0, 20.0]},
    'af': {'rms_error': [0.8, 0.8], 'overshoot': [0.5, 0.5], 'settling_time': [15.0, 15.0],
           'max_abs_error_after_5s': [0.8, 0.8], 'torque_total_variation': [300.0, 300.0],
           'rms_compensation_error': [5.0, 5.0]},
    'cnf_af1': {'rms_error': [0.5, 0.5], 'overshoot': [0.05, 0.05],
                'settling_time': [10.0, 10.0], 'max_abs_error_after_5s': [0.5, 0.5],
                'torque_total_variation': [200.0, 200.0], 'rms_compensation_error': [5.0, 5.0]},
    'cnf_af2': {'rms_error': [0.4, 0.4], 'overshoot': [0.04, 0.04],
                'settling_time': [8.0, 8.0], 'max_abs_error_after_5s': [0.4, 0.4],
                'torque_total_variation': [150.0, 150.0], 'rms_compensation_error': [4.0, 4.0]},
}
BOUNDED = {'duration': 200.0, 'status': 'ok', 'theta_norm_running_max': [100.0, 110.0, 113.0]}
GROWING = {'duration': 200.0, 'status': 'ok', 'theta_norm_running_max': [100.0, 150.0, 195.0]}


def runs_from(metrics, long_runs=(BOUNDED, GROWING), status=None):
    """Run entries of the JSON schema; long_runs = (cnf_af2's, cnf_af1's)."""
    runs = {name: {'controller': name, 'status': (status or {}).get(name, 'ok'),
                   'metrics': copy.deepcopy(m)} for name, m in metrics.items()}
    runs['cnf_af2']['theta_long_run'], runs['cnf_af1']['theta_long_run'] = long_runs
    return runs


def verdicts(runs):
    return [row['verdict'] for row in evaluate_claims(runs)]


def with_metric(name, metric, values):
    metrics = copy.deepcopy(CLEAR)
    metrics[name][metric] = values
    return metrics


def test_equality_margin_boundaries():
    assert EQUAL_MARGIN == 0.05
    assert compare(95.0, 100.0) == 'equal'            # exactly 5 % of the larger: equal
    assert compare(94.9, 100.0) == 'holds'
    assert compare(100.0, 94.9) == 'fails'
    assert compare(105.0, 100.0) == 'equal'           # 5 of 105 is 4.8 %
    assert compare(105.3, 100.0) == 'fails'           # 5.3 of 105.3 is 5.03 %
    assert compare(0.0, 0.0) == 'equal'
    assert compare(0.0, 1e-9) == 'holds'              # relative: any difference from 0
    assert compare(None, 1.0) == compare(1.0, None) == 'n/a'


def test_settling_never_counts_as_longest():
    assert compare(None, None, never_is_worst=True) == 'equal'
    assert compare(19.9, None, never_is_worst=True) == 'holds'
    assert compare(None, 0.5, never_is_worst=True) == 'fails'
    assert compare(10.0, 10.4, never_is_worst=True) == 'equal'


def test_verdict_of_the_outcome_counts():
    assert verdict(['holds', 'holds']) == 'holds'
    assert verdict(['holds', 'equal']) == 'partly'
    assert verdict(['holds', 'fails']) == 'partly'
    assert verdict(['equal', 'fails']) == 'does not hold'
    assert verdict(['fails', 'fails']) == 'does not hold'
    assert verdict(['equal', 'n/a']) == 'not supported'
    assert verdict(['n/a']) == 'not supported'


def test_a_diverged_run_is_the_worst():
    runs = runs_from(CLEAR, status={'cnf': 'diverged', 'af': 'diverged'})
    assert better(runs, 'rms_error', 'cnf_af1', 'cnf', 0)[0] == 'holds'
    assert better(runs, 'rms_error', 'cnf', 'cnf_af1', 0)[0] == 'fails'
    assert better(runs, 'rms_error', 'af', 'cnf', 0)[0] == 'n/a'


def test_every_claim_holds_on_clear_metrics():
    assert verdicts(runs_from(CLEAR)) == ['holds'] * 7


def test_claim_1_with_the_paper_rms_errors_is_partly():
    # measured, paper configuration: AF 0.1501 vs CNF 0.1536 on joint 1 is 2.3 %
    metrics = copy.deepcopy(CLEAR)
    for name, rms in (('cnf', [0.1536, 0.5801]), ('af', [0.1501, 0.4201]),
                      ('cnf_af1', [0.1186, 0.3938]), ('cnf_af2', [0.1188, 0.3956])):
        metrics[name]['rms_error'] = rms
    table = evaluate_claims(runs_from(metrics))
    assert table[0]['verdict'] == 'partly'
    assert 'rms_error j1: af 0.1501 vs cnf 0.1536 (equal)' in table[0]['evidence']


def test_claim_2_needs_af_overshoot_above_cnf_and_new_controller_1():
    # the paper configuration: AF 0.118 / 0.676 is below CNF's 0.230 / 0.833
    metrics = with_metric('af', 'overshoot', [0.118, 0.676])
    metrics['cnf']['overshoot'] = [0.230, 0.833]
    metrics['cnf_af1']['overshoot'] = [0.102, 0.624]
    assert verdicts(runs_from(metrics))[1] == 'partly'
    metrics['cnf_af1']['overshoot'] = [0.23, 0.833]   # AF now below both: none of four
    metrics['af']['rms_error'] = [1.0, 1.0]            # and no better than CNF
    assert verdicts(runs_from(metrics))[1] == 'does not hold'


def test_claim_3_compares_settling():
    assert verdicts(runs_from(with_metric('cnf_af1', 'settling_time', [16.0, 16.0])))[2] \
        == 'partly'                                    # settles after AF's 15 s
    nobody = copy.deepcopy(CLEAR)
    for name in nobody:
        nobody[name]['settling_time'] = [None, None]
    table = evaluate_claims(runs_from(nobody))
    assert table[2]['verdict'] == 'partly'            # never vs never: equal, not a win
    assert 'settling_time j1: cnf_af1 never vs cnf never (equal)' in table[2]['evidence']
    only = with_metric('cnf_af1', 'settling_time', [19.0, 19.0])
    only['af']['settling_time'] = [None, None]
    assert verdicts(runs_from(only))[2] == 'holds'    # settles late, but the others never


def test_claim_4_within_the_margin_is_not_supported():
    metrics = copy.deepcopy(CLEAR)
    for metric in ('rms_error', 'overshoot', 'max_abs_error_after_5s', 'settling_time'):
        metrics['cnf_af2'][metric] = [0.97 * v for v in metrics['cnf_af1'][metric]]
    assert verdicts(runs_from(metrics))[3] == 'not supported'
    metrics['cnf_af2']['overshoot'] = [0.9 * v for v in metrics['cnf_af1']['overshoot']]
    assert verdicts(runs_from(metrics))[3] == 'partly'


def test_claim_6_rougher_torque_does_not_hold():
    # measured, paper configuration: the new controllers' TV is 3x CNF's
    assert verdicts(runs_from(with_metric('cnf', 'torque_total_variation', [100.0, 100.0])))[5] \
        == 'does not hold'


def test_claim_7_with_the_paper_compensation_errors_is_not_supported():
    # measured, paper configuration: 11.84 vs 11.88 and 4.621 vs 4.69 (0.3 %, 1.5 %)
    metrics = with_metric('cnf_af2', 'rms_compensation_error', [11.84, 4.621])
    metrics['cnf_af1']['rms_compensation_error'] = [11.88, 4.69]
    assert verdicts(runs_from(metrics))[6] == 'not supported'


def test_growth_ratio_and_the_bounded_threshold():
    assert growth_ratio(BOUNDED) == pytest.approx(0.3)
    assert growth_ratio(GROWING) == pytest.approx(0.9)
    flat = dict(BOUNDED, theta_norm_running_max=[5.0, 5.0, 5.0])
    resumed = dict(BOUNDED, theta_norm_running_max=[5.0, 5.0, 6.0])
    assert growth_ratio(flat) == 0.0 and growth_ratio(resumed) is None
    assert theta_bounded(flat)[0] == 'holds' and theta_bounded(resumed)[0] == 'fails'
    low, high = LOG_GROWTH_RATIO * 0.949, LOG_GROWTH_RATIO * 1.051
    for ratio, outcome in ((low, 'holds'), (LOG_GROWTH_RATIO, 'equal'), (high, 'fails')):
        envelope = dict(BOUNDED, theta_norm_running_max=[0.0, 100.0, 100.0 + 100.0 * ratio])
        assert theta_bounded(envelope)[0] == outcome, ratio
    assert theta_bounded(dict(BOUNDED, duration=99.0))[0] == 'n/a'
    assert theta_bounded(dict(BOUNDED, status='diverged'))[0] == 'fails'


def test_log_growth_ratio_is_the_ratio_of_log_t():
    t = np.linspace(1.0, 400.0, 4000)
    envelope = theta_envelope(t, 7.0 + np.log(t))
    assert growth_ratio(envelope) == pytest.approx(LOG_GROWTH_RATIO, rel=2e-3)


def test_claim_5_from_the_long_runs():
    assert verdicts(runs_from(CLEAR, (GROWING, GROWING)))[4] == 'partly'
    assert verdicts(runs_from(CLEAR, (GROWING, BOUNDED)))[4] == 'does not hold'
    short = dict(BOUNDED, duration=50.0)
    assert verdicts(runs_from(CLEAR, (short, short)))[4] == 'not supported'
    runs = runs_from(CLEAR)
    del runs['cnf_af1']['theta_long_run'], runs['cnf_af2']['theta_long_run']
    assert verdicts(runs)[4] == 'not supported'


def test_missing_controller_gives_no_table_and_markdown_states_the_rules():
    runs = runs_from(CLEAR)
    assert evaluate_claims({k: v for k, v in runs.items() if k != 'af'}) == []
    text = claims_markdown(evaluate_claims(runs))
    assert text.count('\n| ') == 7 and 'within 5% of the larger count as equal' in text


@pytest.mark.slow
def test_theta_verdict_is_the_same_at_100_150_and_200_s():
    """
    Paper parameters.  A run of horizon T is the first T s of the 200 s run (causal).

    The two laws' runs are kept for test_generated_docs: they are the long runs of
    docs/offline_paper (shared_runs).
    """
    outcomes = {}
    for label, name, over in (('law 1', 'cnf_af1', {}), ('law 2', 'cnf_af2', {}),
                              ('law 2 printed +', 'cnf_af2', {'fuzzy.leakage_sign': 'printed'})):
        result = shared_runs.simulate(make_config(over), name, duration=200.0)
        assert result.status == 'ok'
        t, norm = result.series.t, result.series.theta_norm
        for horizon in (100.0, 150.0, 200.0):
            keep = t < horizon - 1e-9
            outcomes[label, horizon] = theta_bounded(theta_envelope(t[keep], norm[keep]))[0]
    for horizon in (100.0, 150.0, 200.0):
        assert outcomes['law 2', horizon] == 'holds', outcomes
        assert outcomes['law 1', horizon] == 'fails', outcomes
        assert outcomes['law 2 printed +', horizon] == 'fails', outcomes
