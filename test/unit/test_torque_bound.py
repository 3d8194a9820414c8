"""campaigns.torque_bound: the witness's torque solves Eq. (1); the committed sweep replays."""

import json
import os

from cnf_fuzzy_ros.campaigns import torque_bound
from cnf_fuzzy_ros.evaluation.result_tolerance import assert_matches
from cnf_fuzzy_ros.model.manipulator import forward_dynamics, TwoLinkArm
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = os.path.join(ROOT, 'docs', 'tuning_torque_bound')


@pytest.fixture(scope='module')
def committed():
    """Return the committed sweep document (docs/tuning_torque_bound/witness.json)."""
    with open(os.path.join(OUT, 'witness.json'), encoding='utf-8') as stream:
        return json.load(stream)


def test_unclamped_witness_torque_gives_the_pd_acceleration():
    """Fed to the plant's Eq. (1) with the true F, the torque yields qdd_d - kv edot - kp e."""
    cfg = load_config(None)
    model, friction = TwoLinkArm.from_config(cfg), FrictionDisturbance.from_config(cfg, 2)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qdot = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2)
        q_ref, qdot_ref, qddot_ref = (rng.uniform(-1, 1, 2) for _ in range(3))
        t = float(rng.uniform(0, 20))
        tau = torque_bound.witness_torque(model, friction, t, q, qdot, q_ref, qdot_ref,
                                          qddot_ref, 900.0, 60.0, (1e9, 1e9))
        f = friction.torque(t, *q, *qdot)
        got = forward_dynamics(model, q, qdot, np.add(tau, f))
        want = qddot_ref - 60.0 * (qdot - qdot_ref) - 900.0 * (q - q_ref)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-8)


def test_clamped_witness_stays_within_its_budget():
    """A short run at 0.6 x the limit never reaches the limit and peaks at the budget."""
    cfg = load_config(None)
    entry = torque_bound.run_witness(cfg, 30.0, 0.6, duration=1.0)
    limit = cfg['control.torque_limit']
    assert entry['torque_limit_fraction'] == [0.0, 0.0]
    for peak, bound in zip(entry['max_abs_torque'], limit):
        assert peak == pytest.approx(0.6 * bound, rel=1e-9)
    assert min(entry['budget_fraction']) > 0.0        # the start does use the whole budget


def test_committed_sweep_replays_and_report_matches(committed):
    """The least meeting case and the last failing bisection step rerun to the same numbers."""
    cfg = load_config(None)
    least = committed['least_case']
    assert least['fraction'] == committed['least_fraction_meeting_bounds']
    assert torque_bound.meets_bounds(least)
    assert_matches(least, torque_bound.run_witness(cfg, least['alpha'], least['fraction'],
                                                   committed['duration']), 'least_case')
    failing = [e for e in committed['bisection'] + committed['entries']
               if e['fraction'] < least['fraction'] and e['alpha'] == least['alpha']]
    closest = max(failing, key=lambda e: e['fraction'])
    rerun = torque_bound.run_witness(cfg, closest['alpha'], closest['fraction'],
                                     committed['duration'])
    assert_matches(closest, rerun, 'closest failing')
    assert not torque_bound.meets_bounds(rerun)
    with open(os.path.join(OUT, 'report.md'), encoding='utf-8') as stream:
        assert stream.read() == torque_bound.report_markdown(committed)


def test_bad_duration_is_one_line_and_exit_2(tmp_path, capsys):
    """A non-positive --duration is refused before any run."""
    code = torque_bound.main(['--duration', '-1', '--json', str(tmp_path / 'w.json')])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and '--duration' in err[0]
    assert not (tmp_path / 'w.json').exists()
