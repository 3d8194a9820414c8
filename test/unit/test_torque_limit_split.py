"""
The torque-at-limit measure in two parts: ticks in the start window, fraction after it.

The oracle is a hand-built series whose ticks at the limit are placed by hand, so the
expected counts are known without computing them; the batch kernel's streaming count is
checked against compute_metrics on a run that does saturate at the start.
"""

from cnf_fuzzy_ros.campaigns.tuning_problem import Constraint, Term
from cnf_fuzzy_ros.evaluation.metrics import (compute_metrics, RunSeries,
                                              torque_limit_split, TORQUE_START_WINDOW)
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
import numpy as np
import pytest

LIMIT = 10.0


def _series(ticks, dt, at_limit_ticks, t0=0.0):
    """Return a 1-joint series: tau at the limit on ``at_limit_ticks``, half of it elsewhere."""
    tau = np.full((ticks, 1), 0.5 * LIMIT)
    for k, sign in at_limit_ticks:
        tau[k, 0] = sign * LIMIT
    zeros = np.zeros((ticks, 1))
    return RunSeries(t=t0 + np.arange(ticks) * dt, q=zeros, qdot=zeros, q_ref=zeros,
                     qdot_ref=zeros, tau=tau, uncertainty=zeros, compensation=zeros,
                     theta_norm=np.zeros(ticks), rho=zeros,
                     accel_saturated=np.zeros((ticks, 1), bool),
                     torque_saturated=np.zeros((ticks, 1), bool))


def test_the_window_splits_hand_placed_ticks():
    # 1 kHz, 2 s: ticks 0..499 are the start window (0.5 s), 500..1999 the rest
    hand = [(k, 1.0) for k in range(0, 100)] + [(499, -1.0)] + [(500, 1.0), (1999, -1.0)]
    m = compute_metrics(_series(2000, 0.001, hand), [LIMIT], has_compensator=False)
    assert TORQUE_START_WINDOW == 0.5
    assert m['torque_limit_ticks_in_start'] == [101]
    assert m['torque_limit_fraction_after_start'] == [2 / 1500]
    assert m['torque_limit_fraction'] == [103 / 2000]      # the old whole-run measure


def test_the_fraction_after_the_start_does_not_depend_on_the_run_length():
    # the same start transient (100 ticks) and one tick at the limit every 100 after it
    def run(ticks):
        hand = [(k, 1.0) for k in range(100)] + [(k, 1.0) for k in range(550, ticks, 100)]
        return compute_metrics(_series(ticks, 0.001, hand), [LIMIT], has_compensator=False)
    short, long = run(10500), run(20500)
    assert short['torque_limit_ticks_in_start'] == long['torque_limit_ticks_in_start'] == [100]
    assert short['torque_limit_fraction_after_start'] == [100 / 10000]
    assert long['torque_limit_fraction_after_start'] == [200 / 20000]
    # the old measure moves with the length: (100 + 100) / 10500 against 300 / 20500
    assert short['torque_limit_fraction'] != long['torque_limit_fraction']


def test_the_window_counts_from_the_first_sample_and_can_be_set():
    # a series that begins at activation (t0 = 3 s): the window is [3, 3.2) for 0.2 s
    hand = [(k, 1.0) for k in (0, 199, 200, 300)]
    m = compute_metrics(_series(1000, 0.001, hand, t0=3.0), [LIMIT], has_compensator=False,
                        torque_start_window=0.2)
    assert m['torque_limit_ticks_in_start'] == [2]
    assert m['torque_limit_fraction_after_start'] == [2 / 800]


def test_a_run_inside_the_window_has_no_fraction_after_it():
    assert torque_limit_split(np.arange(10) * 0.01, np.ones(10, bool), 0.5) == (10, None, 1.0)


def test_the_batch_kernel_counts_as_compute_metrics():
    # the paper arm at rest while q_d = sin t moves: the torque sits at the limit at the start
    cfg = load_config(None)
    kernel, = run_batch([cfg], 'cnf_af2', 1.0)
    single, = run_batch([cfg], 'cnf_af2', 1.0, compiled=False)
    for key in ('torque_limit_ticks_in_start', 'torque_limit_fraction_after_start',
                'torque_limit_fraction'):
        assert kernel['metrics'][key] == single['metrics'][key], key
    assert max(kernel['metrics']['torque_limit_ticks_in_start']) > 0   # the test can fail


def test_the_tuner_takes_the_new_names():
    c = Constraint.parse('torque_limit_fraction_after_start<=0.005')
    assert c.term == Term('torque_limit_fraction_after_start')
    entry = {'status': 'ok', 'metrics': {'torque_limit_ticks_in_start': [3, 7]}}
    assert Term.parse('torque_limit_ticks_in_start[1]').of_run(entry) == 7
    with pytest.raises(ConfigError, match='must be one of'):
        Term.parse('torque_limit_after_start')
