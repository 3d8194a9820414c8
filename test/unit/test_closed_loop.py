"""Closed-loop properties of the four controllers and the offline simulator."""

import math

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, equation_step, TrackingController
from cnf_fuzzy_ros.control.fuzzy import fuzzy_basis, lyapunov_function
from cnf_fuzzy_ros.evaluation.metrics import assert_finite_metrics
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance, Uncertainty
from cnf_fuzzy_ros.sim.plant import ArmPlant
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest

RNG = np.random.default_rng(99)
THETA_STAR = np.array([[0.5, -1.0], [1.0, 0.5], [2.0, 1.0], [-1.0, 0.0], [0.0, 2.0]])


@pytest.mark.parametrize('name', list(CONTROLLERS))
def test_torque_never_exceeds_its_limits(name):
    ctrl = TrackingController(name)
    for scale in (0.01, 1.0, 100.0, 1e6):
        for _ in range(300):
            q, qdot, qr, qdr, qddr = RNG.uniform(-scale, scale, size=(5, 2))
            tau = ctrl.step(q, qdot, qr, qdr, qddr, 1e-3)
            assert all(math.isfinite(v) for v in tau)
            assert abs(tau[0]) <= 100.0 and abs(tau[1]) <= 50.0
            assert ctrl.torque_saturated == (abs(tau[0]) == 100.0, abs(tau[1]) == 50.0)


def test_accel_saturation_is_reported_and_bounds_the_command():
    ctrl = TrackingController('cnf', lyapunov_q=None, torque_limit=(1e9, 1e9))
    arm = ctrl.model
    q, qdot = (0.0, 0.0), (0.0, 0.0)
    tau = ctrl.step(q, qdot, (-5.0, 5.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
    assert ctrl.accel_saturated == (True, True)
    u = np.linalg.solve(arm.inertia(q), np.array(tau) - arm.gravity(q))
    assert np.allclose(np.abs(u), [47.5, 30.0])


def test_two_instances_never_interfere():
    a, b, ref = TrackingController('cnf_af2'), TrackingController('cnf_af2'), \
        TrackingController('cnf_af2')
    inputs = [RNG.uniform(-1, 1, size=(5, 2)) for _ in range(200)]
    for x in inputs:
        b.step(*(-x), 1e-3)          # b sees other data in between
        assert a.step(*x, 1e-3) == ref.step(*x, 1e-3)
    assert np.array_equal(a.theta, ref.theta) and not np.array_equal(a.theta, b.theta)


class RepresentableUncertainty(Uncertainty):
    """F = M(q) theta*^T xi(x): f = M^-1 F is exactly a fuzzy system output."""

    def __init__(self, model, reference, cfg):
        self.model, self.reference, self.cfg = model, reference, cfg

    def torque(self, t, q1, q2, qd1, qd2):
        qd, qdd, _ = self.reference.sample(t)
        x = [q1 - qd[0], q2 - qd[1], qd1 - qdd[0], qd2 - qdd[1]]
        f = THETA_STAR.T @ fuzzy_basis(x, self.cfg['fuzzy.centers'], self.cfg['fuzzy.width'])
        return tuple(self.model.inertia((q1, q2)) @ f)


def run_representable(name, duration=20.0, dt=1e-3):
    cfg = make_config()
    model, reference = TwoLinkArm(), Reference()
    uncertainty = RepresentableUncertainty(model, reference, cfg)
    ctrl = TrackingController.from_config(cfg, name, model)
    plant = ArmPlant(model, uncertainty)
    v, comp_error = [], []
    for k in range(int(duration / dt)):
        t = k * dt
        qd, qdd, qddd = reference.sample(t)
        q1, q2, w1, w2 = plant.state
        x = np.array([q1 - qd[0], q2 - qd[1], w1 - qdd[0], w2 - qdd[1]])
        v.append(lyapunov_function(ctrl.p, x, ctrl.theta - THETA_STAR, ctrl.gamma))
        tau = ctrl.step((q1, q2), (w1, w2), qd, qdd, qddd, dt)
        comp_error.append(np.subtract(uncertainty.torque(t, q1, q2, w1, w2), ctrl.compensation))
        plant.step(tau, dt)
    return np.array(v), np.array(comp_error)


def test_law1_with_representable_uncertainty_v_does_not_grow():
    """Law 1 via af, the exact setting of Section 2's proof (no sat_h, no rho)."""
    v, comp_error = run_representable('af')
    assert np.max(np.diff(v)) < 1e-6 * v[0]           # discrete-time round-off only
    assert v[-1] < 0.6 * v[0]
    tenth = len(comp_error) // 10
    first = np.sqrt(np.mean(comp_error[:tenth] ** 2, axis=0))
    last = np.sqrt(np.mean(comp_error[-tenth:] ** 2, axis=0))
    assert np.all(last < 0.01 * first)


def test_law1_with_cnf_terms_reduces_compensation_error():
    """cnf_af1 learns too, but V can rise in discrete time (sat_h, rho); see README E11."""
    v, comp_error = run_representable('cnf_af1')
    tenth = len(comp_error) // 10
    first = np.sqrt(np.mean(comp_error[:tenth] ** 2, axis=0))
    last = np.sqrt(np.mean(comp_error[-tenth:] ** 2, axis=0))
    assert np.all(last < 0.5 * first)
    assert v.max() > v[0]          # the measured finding; if this flips, update README


def test_same_inputs_give_bit_identical_runs():
    cfg = make_config()
    for name in CONTROLLERS:
        a, b = simulate(cfg, name, duration=2.0), simulate(cfg, name, duration=2.0)
        for key, value in a.series.arrays().items():
            assert np.array_equal(value, getattr(b.series, key)), (name, key)


def test_literal_sign_plant_diverges_cleanly_errata_e2():
    cfg = make_config({'uncertainty.friction_sign': 'printed'})
    for name in CONTROLLERS:
        result = simulate(cfg, name)
        assert result.status == 'diverged'
        assert 0.0 < result.diverged_at < 3.0
        entry = result.summary(cfg)
        assert entry['diverged_at'] == result.diverged_at
        assert_finite_metrics(entry['metrics'])


def test_paper_runs_are_finite_and_compensation_helps():
    cfg = make_config()
    rms = {}
    for name in CONTROLLERS:
        result = simulate(cfg, name)
        assert result.status == 'ok'
        metrics = result.summary(cfg)['metrics']
        assert_finite_metrics(metrics)
        rms[name] = metrics['rms_error']
    for name in ('af', 'cnf_af1', 'cnf_af2'):
        assert all(r < c for r, c in zip(rms[name], rms['cnf']))


def test_step_mode_settles_near_the_set_point_without_uncertainty():
    cfg = make_config({'reference.mode': 'step', 'uncertainty.viscous': [0.0, 0.0],
                       'uncertainty.coulomb': [0.0, 0.0],
                       'uncertainty.disturbance_amplitude': [0.0, 0.0]})
    for name in CONTROLLERS:
        result = simulate(cfg, name, duration=10.0)
        assert np.allclose(result.series.q[-1], [1.0, 1.0], atol=0.02), name
        metrics = result.summary(cfg)['metrics']
        assert all(s is not None and s < 10.0 for s in metrics['settling_time']), name


@pytest.mark.parametrize('printed_double_kp', [True, False])
def test_printed_double_kp_closes_the_loop_with_2_kp_errata_e6(printed_double_kp):
    """
    Without F, rho and saturation, Eq. (2) leaves e'' + kv e' + k e = 0 per joint.

    Printed "- kp e - kp e": k = 2 kp = 18, roots -3 +- 3i (underdamped); one kp: k = 9,
    a double root at -3.  The oracle is the closed-form solution of each ODE, from
    e(0) = q(0) - q_d(0) and e'(0) = 0 - qdot_d(0) = -1.
    """
    cfg = make_config({
        'control.printed_double_kp': printed_double_kp, 'uncertainty.viscous': [0.0, 0.0],
        'uncertainty.coulomb': [0.0, 0.0], 'uncertainty.disturbance_amplitude': [0.0, 0.0],
        'control.rho_amplitude': [0.0, 0.0], 'control.accel_limit': [1e6, 1e6],
        'control.torque_limit': [1e6, 1e6], 'simulation.initial_position': [0.2, -0.1]})
    result = simulate(cfg, 'cnf', duration=4.0, dt=1e-4)
    t = result.series.t[:, None]
    e0, slope = np.array([0.2, -0.1]), np.array([-1.0, -1.0]) + 3.0 * np.array([0.2, -0.1])
    underdamped = np.exp(-3.0 * t) * (e0 * np.cos(3.0 * t) + slope / 3.0 * np.sin(3.0 * t))
    critical = np.exp(-3.0 * t) * (e0 + slope * t)
    expected, other = (underdamped, critical) if printed_double_kp else (critical, underdamped)
    assert np.abs(expected - other).max() > 0.08
    # the zero-order hold costs O(dt): 1.3e-4 and 1.9e-4 rad at dt = 0.1 ms
    assert np.abs(result.series.error - expected).max() < 5e-4


@pytest.mark.parametrize('name', list(CONTROLLERS))
def test_fast_step_equals_the_composition_of_the_equations(name):
    fast, oracle = TrackingController(name), TrackingController(name)
    theta = oracle.theta
    for scale in (0.05, 0.5, 5.0):
        for _ in range(100):
            args = [tuple(float(v) for v in row) for row in RNG.uniform(-scale, scale, (5, 2))]
            tau = fast.step(*args, 1e-3)
            expected, theta = equation_step(oracle, theta, *args, 1e-3)
            assert np.allclose(tau, expected, rtol=1e-9, atol=1e-9)
            assert np.allclose(fast.theta, theta, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('make, keyword, parameter', [
    (lambda v: TwoLinkArm(gravity_first_angle=v), 'gravity_first_angle',
     'model.gravity_first_angle'),
    (lambda v: TwoLinkArm(coriolis_c21=v), 'coriolis_c21', 'model.coriolis_c21'),
    (lambda v: FrictionDisturbance(friction_sign=v), 'friction_sign', 'uncertainty.friction_sign'),
    (lambda v: TrackingController('cnf_af2', leakage_sign=v), 'leakage_sign',
     'fuzzy.leakage_sign'),
])
def test_a_setting_outside_its_schema_choices_is_refused_by_name(make, keyword, parameter):
    with pytest.raises(ValueError) as caught:
        make('sideways')
    text = str(caught.value)
    assert keyword in text and parameter in text and "'sideways'" in text
    assert 'must be one of' in text
