"""
Law 2's discrete update contracts for every accepted gain: Eq. (D1), issue 21 item 5.

The update map theta -> T(theta) of one tick is measured on the compiled kernel itself
(TrackingController.step from two theta-hats at the same state), over gains drawn at
random (seeded) from the schema's accepted ranges, for both fuzzy structures and the
modifications of the adaptive law.  The oracle is not the kernel's closed form: the
leakage's flow over the tick is SciPy's matrix exponential of the linear system
theta' = lambda theta (lambda = sign k1 gamma ||x||, x held), the gradient term
gamma xi v^T added by Euler, as Eq. (D1) has it; xi and v from the numpy functions of
fuzzy and the controller's P.
"""

import math
import os

from cnf_fuzzy_ros.campaigns.search_space import SearchSpace
from cnf_fuzzy_ros.control import fuzzy
from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import load_config, make_config
from cnf_fuzzy_ros.params.checks import check_value
from cnf_fuzzy_ros.params.schema import SPECS
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import optuna
import pytest
from scipy.linalg import expm

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: The gains of Eq. (10) and the tick: name -> the window of the schema's accepted range
#: that is sampled (log-uniform).  Each accepted range is (0, inf) (checked below); the
#: window reaches dt k1 gamma ||x|| from 1e-17 to 1e4.
SAMPLED = {'fuzzy.gamma': (1e-3, 1e6), 'fuzzy.leakage_k1': (1e-6, 1e2),
           'simulation.control_rate': (1.0, 1e5)}
RUNS = 120


def _ratio(after_a, after_b, theta_a, theta_b, parts):
    """||T(a) - T(b)|| / ||a - b||, and its round-off: the flow's terms, each to 1e-13."""
    step = np.linalg.norm(theta_b - theta_a)
    slack = 1e-13 * math.sqrt(parts.size) * float(parts.max()) / step
    return np.linalg.norm(after_b - after_a) / step, slack


def _log_uniform(rng, low, high):
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def test_the_sampled_parameters_accept_every_positive_value():
    """The samples cover the schema's rule: > 0, no upper bound (so no rule is skipped)."""
    for name in (*SAMPLED, 'fuzzy.theta_max'):
        spec = SPECS[name]
        assert spec.minimum == 0.0 and spec.exclusive_minimum and spec.maximum is None, name
        assert check_value(name, 1e-300) is None and check_value(name, 1e300) is None
        assert check_value(name, 0.0) is not None


def _sample(rng, structure, sign='corrected', modification=None):
    """Return (settings, dt, state) of one seeded draw from the accepted ranges."""
    gamma, k1, rate = (_log_uniform(rng, *SAMPLED[name]) for name in SAMPLED)
    for name, value in zip(SAMPLED, (gamma, k1, rate)):
        assert check_value(name, value) is None, (name, value)
    dt = 1.0 / rate * (1.0 if rng.uniform() < 0.5 else rng.uniform(1.0, 50.0))  # late tick
    given = {'gamma': gamma, 'leakage_k1': k1, 'leakage_sign': sign, 'theta_max': 1e12,
             'fuzzy_structure': structure}
    if modification == 'scaling':
        given['scaling'] = 'inertia'
    elif modification == 'dead_zone':
        given.update(modification='dead_zone', dead_zone=[0.0, 0.0],
                     relaxation_rate=_log_uniform(rng, 1e-2, 1e4))
    elif modification == 'projection':
        given['projection_bound'] = [_log_uniform(rng, 1e-2, 1e3)] * 2
    scale = _log_uniform(rng, 1e-6, 10.0)
    state = [tuple(rng.uniform(-scale, scale, 2)) for _ in range(5)]
    return given, dt, state


def _theta_pair(rng, ctrl):
    shape = ctrl.theta.shape
    spread = _log_uniform(rng, 1e-3, 1e3)
    return rng.uniform(-spread, spread, shape), rng.uniform(-spread, spread, shape)


def _tick(ctrl, theta, state, dt, warm=None):
    """theta-hat after one step from ``theta`` (after the warm tick ``warm``, if any)."""
    ctrl.reset()
    if warm is not None:       # the dead zone's model error needs a tick before
        ctrl.step(*warm, dt)
    ctrl.theta = theta
    ctrl.step(*state, dt)
    return ctrl.theta


def _oracle(ctrl, theta, state, dt):
    """theta-hat after the tick: expm of the leakage's system, Euler's forcing, E14."""
    q, qdot, q_ref, qdot_ref, _ = (np.asarray(s, dtype=float) for s in state)
    x = np.concatenate([q - q_ref, qdot - qdot_ref])
    v = ctrl.p[q.size:] @ x
    if ctrl.fuzzy_structure == 'paper':
        forcing = fuzzy.adaptive_law_gradient(
            fuzzy.paper_basis(x, ctrl.fuzzy_centers, ctrl.fuzzy_width), v, ctrl.gamma)
    else:
        forcing = fuzzy.per_joint_law_gradient(
            fuzzy.per_joint_basis(x, ctrl.fuzzy_centers, ctrl.fuzzy_width), v, ctrl.gamma)
    lam = ctrl.leak_sign * ctrl.leakage_k1 * ctrl.gamma * np.linalg.norm(x)
    if ctrl.kind.adaptive_law == 'gradient':           # law 1, Eq. (9): no leakage
        lam = 0.0
    rules = theta.shape[0]
    out, parts = np.empty_like(theta), np.zeros_like(theta)
    flow = expm(lam * dt * np.eye(rules))      # the leakage's flow over the tick
    for i in range(theta.shape[1]):
        out[:, i] = flow @ theta[:, i] + dt * forcing[:, i]
        parts[:, i] = np.abs(flow @ theta[:, i]) + np.abs(dt * forcing[:, i])
    if not np.linalg.norm(out) <= ctrl.theta_max:
        out = np.clip(out, -ctrl.theta_max, ctrl.theta_max)
    return out, parts, math.exp(lam * dt), np.linalg.norm(x)


@pytest.mark.parametrize('structure', ['paper', 'per_joint'])
def test_the_kernels_update_is_the_exact_flow_and_contracts_for_every_accepted_gain(
        structure):
    rng = np.random.default_rng(21 if structure == 'paper' else 22)
    smallest, largest = math.inf, 0.0
    for _ in range(RUNS):
        given, dt, state = _sample(rng, structure)
        ctrl = TrackingController('cnf_af2', warm_up=False, **given)
        theta_a, theta_b = _theta_pair(rng, ctrl)
        after_a, after_b = (_tick(ctrl, t, state, dt) for t in (theta_a, theta_b))
        for theta, after in ((theta_a, after_a), (theta_b, after_b)):
            expected, parts, _, _ = _oracle(ctrl, theta, state, dt)
            assert np.all(np.abs(after - expected) <= 1e-10 * parts.max() + 1e-300), given
        _, parts, factor, norm_x = _oracle(ctrl, theta_a, state, dt)
        ratio, slack = _ratio(after_a, after_b, theta_a, theta_b, parts)
        c = dt * ctrl.leakage_k1 * ctrl.gamma * norm_x
        # e^-c < 1 for every c > 0; in floats e^-c rounds to 1 below c ~ 1e-16
        assert factor < 1.0 or (factor == 1.0 and c < 1e-15), given
        assert ratio <= factor * (1.0 + 1e-12) + slack, (given, ratio, factor)
        smallest, largest = min(smallest, c), max(largest, c)
    assert smallest < 1e-9 and largest > 1e3   # from Euler's regime to far beyond c = 2


@pytest.mark.parametrize('structure', ['paper', 'per_joint'])
def test_where_x_is_zero_the_update_is_non_expansive_not_a_contraction(structure):
    rng = np.random.default_rng(23)
    for _ in range(20):
        given, dt, state = _sample(rng, structure)
        state[2], state[3] = state[0], state[1]          # q = q_d, qdot = qdot_d: x = 0
        ctrl = TrackingController('cnf_af2', warm_up=False, **given)
        theta_a, theta_b = _theta_pair(rng, ctrl)
        after_a, after_b = (_tick(ctrl, t, state, dt) for t in (theta_a, theta_b))
        assert np.allclose(after_b - after_a, theta_b - theta_a, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize('modification', ['scaling', 'dead_zone', 'projection'])
def test_every_modification_keeps_the_update_a_contraction(modification):
    """gamma_i = s_i gamma (s_i >= 1), relaxation e^(-sigma dt), a box: factor < 1."""
    rng = np.random.default_rng(24)
    for _ in range(40):
        structure = 'paper' if rng.uniform() < 0.5 else 'per_joint'
        given, dt, state = _sample(rng, structure, modification=modification)
        ctrl = TrackingController('cnf_af2', warm_up=False, **given)
        theta_a, theta_b = _theta_pair(rng, ctrl)
        warm = [tuple(np.asarray(s) * 0.5) for s in state]
        after_a, after_b = (_tick(ctrl, t, state, dt, warm) for t in (theta_a, theta_b))
        _, parts, factor, norm_x = _oracle(ctrl, theta_a, state, dt)
        relax = math.exp(-given.get('relaxation_rate', 0.0) * dt)
        bound = max(factor, relax if modification == 'dead_zone' else 0.0)
        # s_i <= 100 on the paper arm: the scaled forcing's round-off at most 100 x
        ratio, slack = _ratio(after_a, after_b, theta_a, theta_b, 100.0 * parts)
        c = dt * ctrl.leakage_k1 * ctrl.gamma * norm_x
        assert bound < 1.0 or c < 1e-15, given
        assert ratio <= bound * (1.0 + 1e-12) + slack, (given, ratio, bound)


def test_the_printed_sign_expands_by_exactly_e_to_the_c():
    """fuzzy.leakage_sign printed (errata E4): kept as the printed law, which grows."""
    rng = np.random.default_rng(25)
    measured = 0
    for _ in range(40):
        given, dt, state = _sample(rng, 'paper', sign='printed')
        ctrl = TrackingController('cnf_af2', warm_up=False, **given)
        theta_a, theta_b = _theta_pair(rng, ctrl)
        e = np.subtract(state[:2], state[2:4]).ravel()
        if dt * ctrl.leakage_k1 * ctrl.gamma * np.linalg.norm(e) > 13.0:
            continue               # e^c > 4e5: theta_max (E14) holds it, not measured
        _, parts, factor, norm_x = _oracle(ctrl, theta_a, state, dt)
        after_a, after_b = (_tick(ctrl, t, state, dt) for t in (theta_a, theta_b))
        ratio, slack = _ratio(after_a, after_b, theta_a, theta_b, parts)
        c = dt * ctrl.leakage_k1 * ctrl.gamma * norm_x
        assert factor > 1.0 or (factor == 1.0 and c < 1e-15)
        assert abs(ratio - factor) <= 1e-12 * factor + slack, (ratio, factor)
        measured += 1
    assert measured > 20


def test_the_torque_limit_pick_before_d1_runs_with_a_factor_in_0_1_where_euler_was_negative():
    """Issue 21: dt k1 gamma = 0.898 there; Euler's 1 - c was -0.27 at the first tick."""
    cfg = load_config(os.path.join(ROOT, 'test', 'support', 'tuned_torque_limit_before_d1.yaml'))
    dt = cfg.dt
    assert math.isclose(dt * cfg['fuzzy.leakage_k1'] * cfg['fuzzy.gamma'], 0.898, abs_tol=5e-4)
    result = simulate(cfg, duration=0.2)
    assert result.status == 'ok'
    series = result.series
    reference = Reference.from_config(cfg)
    ctrl = TrackingController.from_config(cfg, warm_up=False)
    rng = np.random.default_rng(26)
    euler = []
    for k in range(series.t.size):
        q_d, qdot_d, qddot_d = reference.sample(series.t[k])
        state = (tuple(series.q[k]), tuple(series.qdot[k]), q_d, qdot_d, qddot_d)
        theta_a = ctrl.theta_initial + rng.uniform(-1.0, 1.0, ctrl.theta_initial.shape)
        theta_b = ctrl.theta_initial + rng.uniform(-1.0, 1.0, ctrl.theta_initial.shape)
        after_a, after_b = (_tick(ctrl, t, state, dt) for t in (theta_a, theta_b))
        oracle_a, parts, expected, norm_x = _oracle(ctrl, theta_a, state, dt)
        oracle_b, _, _, _ = _oracle(ctrl, theta_b, state, dt)
        slack = 1e-13 * float(parts.max())
        assert np.all(np.abs(after_a - oracle_a) <= 1e-10 * parts.max())
        assert np.all(np.abs(after_b - oracle_b) <= 1e-10 * parts.max())
        assert 0.0 < expected < 1.0
        free = np.maximum(np.abs(after_a), np.abs(after_b)) < ctrl.theta_max  # E14 idle
        factor = (after_b - after_a)[free] / (theta_b - theta_a)[free]
        assert np.all(np.abs(factor - expected) <= slack / np.abs(theta_b - theta_a)[free])
        assert np.all(np.abs(after_b - after_a) <= expected * np.abs(theta_b - theta_a)
                      + slack), k
        euler.append(1.0 - dt * ctrl.leakage_k1 * ctrl.gamma * norm_x)
    assert math.isclose(euler[0], -0.27, abs_tol=0.005)       # what the old kernel did
    assert sum(e < 0.0 for e in euler) > 1


@pytest.mark.parametrize('space', ['paper_arm', 'paper_arm_start', 'paper_arm_torque_limit',
                                   'ur5e'])
def test_the_tuner_proposes_only_gains_the_schema_accepts_and_each_contracts(space):
    """cnf_fuzzy_tune's points (random trials of each committed space): accepted, contracting."""
    searched = SearchSpace.from_yaml(os.path.join(ROOT, 'config', 'search_spaces',
                                                  f'{space}.yaml'))
    arm = ({'model.source': 'urdf', 'model.urdf': os.path.join(ROOT, 'config', 'robots',
                                                               'ur5e.urdf')}
           if space == 'ur5e' else {})
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=27))
    rng = np.random.default_rng(27)
    for _ in range(8):
        trial = study.ask()
        cfg = make_config({**arm, **searched.suggest(trial, 6 if space == 'ur5e' else 2)})
        study.tell(trial, 0.0)
        ctrl = TrackingController.from_config(cfg, warm_up=False)
        n = ctrl.n_joints
        state = [tuple(rng.uniform(-1.0, 1.0, n)) for _ in range(5)]
        theta_a, theta_b = _theta_pair(rng, ctrl)
        after_a, after_b = (_tick(ctrl, t, state, cfg.dt) for t in (theta_a, theta_b))
        _, parts, factor, _ = _oracle(ctrl, theta_a, state, cfg.dt)
        ratio, slack = _ratio(after_a, after_b, theta_a, theta_b, parts)
        assert ratio <= factor * (1.0 + 1e-12) + slack and factor <= 1.0, cfg['fuzzy.gamma']
