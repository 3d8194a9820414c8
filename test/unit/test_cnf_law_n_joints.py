"""CNF law for n joints: per-joint settings, gains, error system and P (Section 2)."""

import os

from cnf_fuzzy_ros.control import cnf_law
from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.urdf_model import UrdfArm
import numpy as np
import pytest

RNG = np.random.default_rng(2026)
UR5E_URDF = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots',
                         'ur5e.urdf')


def random_spd(size):
    a = RNG.normal(size=(size, size))
    return a @ a.T + size * np.eye(size)


def test_a_scalar_is_broadcast_to_every_joint_and_an_array_kept():
    assert cnf_law.broadcast_per_joint(600, 6, 'control.rho_amplitude').tolist() == [600.0] * 6
    assert cnf_law.broadcast_per_joint([2.5], 3, 'control.alpha').tolist() == [2.5] * 3
    given = [1.0, 2.0, 3.0]
    out = cnf_law.broadcast_per_joint(given, 3, 'control.accel_limit')
    assert out.tolist() == given and out.dtype == float


@pytest.mark.parametrize('value, expected', [
    ([600.0, 1500.0], 'control.rho_amplitude: 2 entries given for 6 joints (give one value '
                      'for all joints or one per joint)'),
    ([[1.0] * 6], 'control.rho_amplitude: an array of shape (1, 6) given for 6 joints'),
    ('fast', "control.rho_amplitude: expected a number or one number per joint, got 'fast'"),
])
def test_a_wrong_per_joint_value_names_the_parameter_and_the_rule(value, expected):
    with pytest.raises(ValueError) as info:
        cnf_law.broadcast_per_joint(value, 6, 'control.rho_amplitude')
    assert str(info.value).startswith(expected)
    assert '\n' not in str(info.value)


def test_gains_per_joint_match_the_paper_gains_for_a_scalar():
    kp, kv = cnf_law.cnf_gains_per_joint(3.0, 2)
    kp0, kv0 = cnf_law.cnf_gains(3.0)
    assert np.array_equal(kp, kp0) and np.array_equal(kv, kv0)


def test_each_joint_error_has_both_poles_at_minus_its_alpha():
    alpha = np.array([1.0, 2.5, 3.0, 4.0, 6.0, 0.5])
    kp, kv = cnf_law.cnf_gains_per_joint(alpha, 6)
    a, _ = cnf_law.error_system(kp, kv)
    # characteristic polynomial of A against prod_i (s + alpha_i)^2, built by hand
    expected = np.array([1.0])
    for a_i in alpha:
        expected = np.convolve(expected, [1.0, 2.0 * a_i, a_i * a_i])
    assert np.allclose(np.poly(a), expected, rtol=1e-9, atol=1e-9)


def test_a_non_positive_alpha_is_refused_by_name():
    with pytest.raises(ValueError, match=r'^control\.alpha: every entry must be > 0'):
        cnf_law.cnf_gains_per_joint([3.0, 0.0, 2.0], 3)


def test_error_system_maps_x_to_its_derivative_for_n_joints():
    n = 5
    kp, kv = RNG.uniform(1, 10, n), RNG.uniform(1, 10, n)
    a, b = cnf_law.error_system(kp, kv)
    assert a.shape == (2 * n, 2 * n) and b.shape == (2 * n, n)
    for _ in range(20):
        e, edot, w = RNG.normal(size=n), RNG.normal(size=n), RNG.normal(size=n)
        x = np.concatenate([e, edot])
        # edot_dot = -kp e - kv edot + w, written per joint
        assert np.allclose(a @ x + b @ w, np.concatenate([edot, -kp * e - kv * edot + w]))
        assert np.array_equal(b.T @ x, edot)


def closed_form_p(k, c, q):
    """
    P of [[0, 1], [-k, -c]]^T P + P [[0, 1], [-k, -c]] = -Q by hand.

    Entry (1,1): -2 k p12 = -q11; (2,2): 2 (p12 - c p22) = -q22;
    (1,2): p11 - c p12 - k p22 = -q12.
    """
    p12 = q[0, 0] / (2.0 * k)
    p22 = (p12 + 0.5 * q[1, 1]) / c
    p11 = k * p22 + c * p12 - q[0, 1]
    return np.array([[p11, p12], [p12, p22]])


def test_per_joint_p_equals_the_closed_form_of_each_2x2_block():
    n = 4
    alpha = RNG.uniform(0.5, 8.0, n)
    kp, kv = cnf_law.cnf_gains_per_joint(alpha, n)
    blocks = np.array([random_spd(2) for _ in range(n)])
    p = cnf_law.lyapunov_p_per_joint(kp, kv, blocks)
    for i in range(n):
        idx = [i, n + i]
        expected = closed_form_p(alpha[i] ** 2, 2.0 * alpha[i], blocks[i])
        assert np.allclose(p[np.ix_(idx, idx)], expected, rtol=1e-12, atol=1e-12)
    # nothing couples different joints
    mask = np.zeros((2 * n, 2 * n), dtype=bool)
    for i in range(n):
        mask[np.ix_([i, n + i], [i, n + i])] = True
    assert np.all(p[~mask] == 0.0)


def test_per_joint_p_equals_the_full_solve_when_q_is_block_diagonal():
    n = 6
    kp, kv = cnf_law.cnf_gains_per_joint(RNG.uniform(0.5, 8.0, n), n)
    q = np.zeros((2 * n, 2 * n))
    for i in range(n):
        idx = [i, n + i]
        q[np.ix_(idx, idx)] = random_spd(2)
    p_joint = cnf_law.lyapunov_p_per_joint(kp, kv, q)
    p_full = cnf_law.lyapunov_p_full(kp, kv, q)
    assert np.allclose(p_joint, p_full, rtol=1e-10, atol=1e-10 * np.abs(p_full).max())
    for p in (p_joint, p_full):
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-kp, -kv]])
        assert np.abs(a.T @ p + p @ a + q).max() < 1e-9 * np.abs(q).max()
        assert np.linalg.eigvalsh(p).min() > 0.0 and np.array_equal(p, p.T)


def assert_solves_the_lyapunov_equation(p, kp, kv, q):
    """
    Assert P is symmetric positive definite with A^T P + P A = -Q, A written out here.

    A = [[0, I], [-diag(kp), -diag(kv)]] on x = [e; edot] (Section 2); with A Hurwitz
    the solution is unique, so a small residual pins P.  A backward-stable solve leaves
    a residual of a few eps ||A|| ||P||: 100 eps (2 ||A|| ||P|| + ||Q||) allows that and
    still catches P scaled by 1 + 1e-8 (on this file's gains and Q; the residuals
    seen use under 1 % of it).
    """
    n = len(kp)
    a = np.zeros((2 * n, 2 * n))
    for i in range(n):
        a[i, n + i] = 1.0
        a[n + i, i], a[n + i, n + i] = -kp[i], -kv[i]
    residual = np.abs(a.T @ p + p @ a + q).max()
    norm = np.linalg.norm
    assert residual <= 100 * np.finfo(float).eps * (2 * norm(a) * norm(p) + norm(q)), residual
    assert np.array_equal(p, p.T)
    assert np.linalg.eigvalsh(p).min() > 0.0


def test_the_paper_arm_p_solves_section_2_with_q_50_i_either_way():
    # docs/paper.md: alpha = 3, Q = 50 I; kp = alpha^2, kv = 2 alpha per joint
    full, per_joint = (TrackingController('cnf_af2', lyapunov_solve=solve).p
                       for solve in ('full', 'per_joint'))
    for p in (full, per_joint):
        assert_solves_the_lyapunov_equation(p, [9.0, 9.0], [6.0, 6.0], 50.0 * np.eye(4))
    assert np.array_equal(full, per_joint)      # the 2x2 blocks and the 4x4 solve agree


@pytest.mark.parametrize('solve', ['full', 'per_joint'])
def test_the_controller_p_solves_section_2_for_gains_and_q_per_joint(solve):
    n = 6
    arm = UrdfArm(UR5E_URDF)
    for _ in range(5):
        alpha = RNG.uniform(0.5, 8.0, n)
        if solve == 'full':
            q = random_spd(2 * n)
        else:         # per-joint blocks on (e_i, edot_i), nothing coupling joints
            q = np.zeros((2 * n, 2 * n))
            for i in range(n):
                q[np.ix_([i, n + i], [i, n + i])] = random_spd(2)
        ctrl = TrackingController('cnf_af2', arm, alpha=alpha.tolist(),
                                  lyapunov_q=q.ravel().tolist(), lyapunov_solve=solve)
        assert_solves_the_lyapunov_equation(ctrl.p, alpha ** 2, 2.0 * alpha, q)


def test_p_solves_section_2_for_any_hurwitz_gains_per_joint():
    n = 5
    for _ in range(10):
        kp, kv = RNG.uniform(0.1, 100.0, n), RNG.uniform(0.1, 30.0, n)
        q = random_spd(2 * n)
        assert_solves_the_lyapunov_equation(cnf_law.lyapunov_p_full(kp, kv, q), kp, kv, q)


def test_a_q_coupling_joints_needs_the_full_solve():
    n = 3
    kp, kv = cnf_law.cnf_gains_per_joint([2.0, 3.0, 4.0], n)
    q = random_spd(2 * n)
    with pytest.raises(ValueError, match='without entries coupling different joints'):
        cnf_law.lyapunov_p_per_joint(kp, kv, q)
    p = cnf_law.lyapunov_p_full(kp, kv, q)
    a, _ = cnf_law.error_system(kp, kv)
    assert np.abs(a.T @ p + p @ a + q).max() < 1e-9 * np.abs(q).max()
    assert np.abs(p[0, 1]) > 0.0      # and its P couples them too


def test_a_bad_block_or_gain_is_refused_naming_the_joint():
    kp, kv = cnf_law.cnf_gains_per_joint(3.0, 3)
    blocks = np.array([np.eye(2), [[1.0, 2.0], [2.0, 1.0]], np.eye(2)])   # joint 2: indefinite
    with pytest.raises(ValueError, match=r'^control\.lyapunov_q, joint 2: Q must be sym'):
        cnf_law.lyapunov_p_per_joint(kp, kv, blocks)
    with pytest.raises(ValueError, match=r'^control\.lyapunov_q, joint 3: A must be Hurwitz'):
        cnf_law.lyapunov_p_per_joint(np.diag([9.0, 9.0, -1.0]), kv, np.eye(6))
    with pytest.raises(ValueError, match=r'^control\.lyapunov_q: Q must be 6 x 6'):
        cnf_law.lyapunov_p_full(kp, kv, np.eye(4))
    with pytest.raises(ValueError, match=r'^control\.lyapunov_q: Q must be sym'):
        cnf_law.lyapunov_p_full(kp, kv, -np.eye(6))


def test_rho_and_saturation_take_broadcast_per_joint_values():
    n = 6
    a = cnf_law.broadcast_per_joint(600.0, n, 'control.rho_amplitude')
    b = cnf_law.broadcast_per_joint([60, 50, 40, 30, 20, 10], n, 'control.rho_decay')
    h = cnf_law.broadcast_per_joint(30.0, n, 'control.accel_limit')
    edot = RNG.normal(size=n)
    rho = cnf_law.nonlinear_gain(edot, a, b)
    for i in range(n):
        assert rho[i] == pytest.approx(600.0 * np.exp(-b[i] * abs(edot[i])), rel=1e-15)
    u = np.array([-100.0, -30.0, -1.0, 0.0, 29.0, 1e9])
    assert cnf_law.saturate(u, h).tolist() == [-30.0, -30.0, -1.0, 0.0, 29.0, 30.0]


@pytest.mark.parametrize('name', ['cnf', 'af', 'cnf_af1', 'cnf_af2'])
def test_the_n_joint_functions_compose_the_four_controllers_of_the_paper_arm(name):
    # the n-joint pieces, set up from the schema defaults alone, against the 2-joint fast path
    from cnf_fuzzy_ros.control import fuzzy
    from cnf_fuzzy_ros.control.controllers import CONTROLLERS
    from cnf_fuzzy_ros.params.schema import defaults
    d = defaults()
    n, dt = 2, 1e-3
    kind = CONTROLLERS[name]
    kp, kv = cnf_law.cnf_gains_per_joint(d['control.alpha'], n)
    p = cnf_law.lyapunov_p_per_joint(kp, kv, np.reshape(d['control.lyapunov_q'], (4, 4)))
    _, b = cnf_law.error_system(kp, kv)
    theta = fuzzy.initial_theta('paper', d['fuzzy.theta_initial'], n, 5)
    ctrl = TrackingController(name)
    for _ in range(50):
        q, qdot = RNG.uniform(-0.4, 0.4, n), RNG.uniform(-0.6, 0.6, n)
        q_ref, qdot_ref, qddot_ref = (RNG.uniform(-0.4, 0.4, n) for _ in range(3))
        e, edot = q - q_ref, qdot - qdot_ref
        x = np.concatenate([e, edot])
        v = b.T @ p @ x
        u, _ = cnf_law.commanded_acceleration(
            e, edot, qddot_ref, kp, kv, v, d['control.rho_amplitude'], d['control.rho_decay'],
            d['control.accel_limit'], kind.cnf_terms)
        fhat = np.zeros(n)
        if kind.adaptive_law is not None:
            xi = fuzzy.structure_basis('paper', x, d['fuzzy.centers'], d['fuzzy.width'])
            fhat = fuzzy.structure_output('paper', theta, xi)
            # Eq. (D1): Eq. (9)'s gradient term by Euler, Eq. (10)'s leakage by its flow
            forcing = fuzzy.structure_rate('paper', 'gradient', xi, v, theta, 0.0,
                                           d['fuzzy.gamma'], d['fuzzy.leakage_k1'])
            leak = (-d['fuzzy.leakage_k1'] * d['fuzzy.gamma'] * np.linalg.norm(x)
                    if kind.adaptive_law == 'leakage' else 0.0)
            theta = fuzzy.leakage_step(theta, forcing, leak, dt)
        m = ctrl.model.inertia(q)
        bias = ctrl.model.coriolis(q, qdot) @ qdot + ctrl.model.gravity(q)
        tau, _ = cnf_law.joint_torque(m, bias, u, fhat, d['control.torque_limit'])
        assert np.allclose(ctrl.step(q, qdot, q_ref, qdot_ref, qddot_ref, dt), tau,
                           rtol=1e-12, atol=1e-10)
        if kind.adaptive_law is not None:
            assert np.allclose(ctrl.theta, theta, rtol=1e-12, atol=1e-12)


def test_saturation_flags_report_which_joint_hit_its_limit():
    u, sat = cnf_law.commanded_acceleration([0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 50.0],
                                            9.0, 6.0, np.zeros(3), 0.0, 0.0, 5.0)
    assert u.tolist() == [0.0, -5.0, 5.0] and sat.tolist() == [False, True, True]
    tau, tsat = cnf_law.joint_torque(np.eye(2), [0.0, 3.0], [1.0, 0.0], [0.0, 0.0], [2.0, 2.0])
    assert tau.tolist() == [1.0, 2.0] and tsat.tolist() == [False, True]
