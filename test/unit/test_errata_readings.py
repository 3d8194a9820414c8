"""
Errata readings E6, E8, E9, E13 and E14 (docs/errata.md), each against a hand-written oracle.

The oracles write the Section 3.1 formulas out again here, with the printed numbers, rather
than calling the model or controller code they check.
"""

import math

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
import numpy as np

RNG = np.random.default_rng(20261215)


def section_31_inertia(q2):
    """M(q) of Section 3.1, typed from the paper."""
    c2 = math.cos(q2)
    return np.array([[3.46 + 2.4 * c2, 0.96 + 1.2 * c2], [0.96 + 1.2 * c2, 0.96]])


def section_31_bias(q, qdot):
    """C(q, qdot) qdot + G(q) of Section 3.1 with C21 = 1.2 sin(q2) qdot1 (E1), G as printed."""
    s2 = math.sin(q[1])
    c = np.array([[-1.2 * s2 * qdot[1], -1.2 * s2 * (qdot[0] + qdot[1])],
                  [1.2 * s2 * qdot[0], 0.0]])
    g = np.array([2.5 * math.cos(q[1]) + 12.0 * math.cos(q[0] + q[1]),
                  12.0 * math.cos(q[0] + q[1])])
    return c @ np.asarray(qdot) + g


def test_printed_double_kp_doubles_the_position_gain_errata_e6():
    # rho = 0 and limits out of reach: Eq. (2) reduces to computed torque with kp, kv
    kwargs = {'rho_amplitude': (0.0, 0.0), 'accel_limit': (1e9, 1e9),
              'torque_limit': (1e9, 1e9)}
    single = TrackingController('cnf', **kwargs)
    double = TrackingController('cnf', printed_double_kp=True, **kwargs)
    alpha = 3.0
    for q, qdot, qr, qdr, qddr in RNG.uniform(-1.0, 1.0, size=(50, 5, 2)):
        e, edot = q - qr, qdot - qdr
        bias = section_31_bias(q, qdot)
        for ctrl, kp in ((single, alpha ** 2), (double, 2.0 * alpha ** 2)):
            expected = section_31_inertia(q[1]) @ (qddr - 2.0 * alpha * edot - kp * e) + bias
            assert np.allclose(ctrl.step(q, qdot, qr, qdr, qddr, 1e-3), expected,
                               rtol=1e-12, atol=1e-9)


def test_paper_task_starts_the_sine_with_the_arm_at_rest_errata_e8():
    cfg = make_config()
    assert cfg['simulation.initial_position'] == [0.0, 0.0]
    assert cfg['simulation.initial_velocity'] == [0.0, 0.0]
    reference = Reference.from_config(cfg)
    for t in RNG.uniform(0.0, 20.0, size=50):
        q, qd, qdd = reference.sample(t)
        assert np.allclose(q, [math.sin(t)] * 2) and np.allclose(qd, [math.cos(t)] * 2)
        assert np.allclose(qdd, [-math.sin(t)] * 2)
    assert reference.sample(0.0) == ((0.0, 0.0), (1.0, 1.0), (0.0, 0.0))


def gravity_jacobian(arm, q, h=1e-6):
    """Central-difference dG/dq; a gravity vector (gradient of a potential) has it symmetric."""
    columns = []
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = h
        columns.append((arm.gravity(q + dq) - arm.gravity(q - dq)) / (2.0 * h))
    return np.column_stack(columns)


def test_printed_gravity_is_not_the_gradient_of_any_potential_errata_e9():
    printed, textbook = TwoLinkArm(), TwoLinkArm(gravity_first_angle='q1')
    for q in RNG.uniform(-math.pi, math.pi, size=(100, 2)):
        assert np.allclose(printed.gravity(q), section_31_bias(q, (0.0, 0.0)), atol=1e-12)
        assert math.isclose(textbook.gravity(q)[0],
                            2.5 * math.cos(q[0]) + 12.0 * math.cos(q[0] + q[1]), abs_tol=1e-12)
        jac = gravity_jacobian(textbook, q)
        assert abs(jac[0, 1] - jac[1, 0]) < 1e-6
        jac = gravity_jacobian(printed, q)
        # dG1/dq2 - dG2/dq1 = -2.5 sin(q2): no potential energy has this G
        assert math.isclose(jac[0, 1] - jac[1, 0], -2.5 * math.sin(q[1]), abs_tol=1e-6)


def test_rho_is_a_function_of_the_error_rate_only_errata_e13():
    ctrl = TrackingController('cnf')
    for edot in RNG.uniform(-0.2, 0.2, size=(50, 2)):
        expected = (600.0 * math.exp(-60.0 * abs(edot[0])),
                    1500.0 * math.exp(-47.0 * abs(edot[1])))
        for e in RNG.uniform(-1.0, 1.0, size=(3, 2)):
            ctrl.step(e, edot, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
            assert np.allclose(ctrl.rho, expected, rtol=1e-12)


def test_theta_entries_stay_within_theta_max_errata_e14():
    ctrl = TrackingController('cnf_af1', theta_max=50.0)
    reached = 0.0
    for _ in range(200):
        q, qdot = RNG.uniform(-100.0, 100.0, size=(2, 2))
        ctrl.step(q, qdot, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
        assert np.all(np.abs(ctrl.theta) <= 50.0)
        reached = max(reached, np.abs(ctrl.theta).max())
    assert reached == 50.0          # the bound was active, not merely out of reach
