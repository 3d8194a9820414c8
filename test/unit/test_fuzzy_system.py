"""Fuzzy logic system of Section 1 (errata E7) and the adaptive laws, Eqs. (9), (10)."""

import math

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.control.fuzzy import adaptive_law_gradient, adaptive_law_leakage, fuzzy_basis
from cnf_fuzzy_ros.control.fuzzy import fuzzy_basis_of_sum, fuzzy_output, membership
from cnf_fuzzy_ros.params.schema import defaults
import numpy as np

CENTERS = defaults()['fuzzy.centers']
WIDTH = defaults()['fuzzy.width']
RNG = np.random.default_rng(7)


def test_basis_is_a_partition_of_unity():
    for scale in (0.01, 0.3, 3.0, 1e3, 1e6):
        for x in RNG.uniform(-scale, scale, size=(200, 4)):
            xi = fuzzy_basis(x, CENTERS, WIDTH)
            assert np.all(np.isfinite(xi)) and np.all(xi >= 0.0)
            assert abs(xi.sum() - 1.0) < 1e-12


def test_basis_equals_normalised_product_of_memberships():
    for x in RNG.uniform(-0.5, 0.5, size=(100, 4)):
        strength = np.array([np.prod(membership(x, c, WIDTH)) for c in CENTERS])
        assert np.allclose(fuzzy_basis(x, CENTERS, WIDTH), strength / strength.sum(),
                           rtol=1e-9, atol=1e-15)


def test_basis_depends_on_the_sum_of_x_only():
    for x in RNG.uniform(-1.0, 1.0, size=(100, 4)):
        assert np.allclose(fuzzy_basis(x, CENTERS, WIDTH),
                           fuzzy_basis_of_sum(x.sum(), 4, CENTERS, WIDTH), atol=1e-12)


def test_basis_saturates_to_the_outer_rules_for_huge_errors():
    assert np.allclose(fuzzy_basis([1e6, 1e6, 1e6, 1e6], CENTERS, WIDTH), [0, 0, 0, 0, 1])
    assert np.allclose(fuzzy_basis([-1e6, 0, 0, 0], CENTERS, WIDTH), [1, 0, 0, 0, 0])


def test_controller_step_uses_fuzzy_output_and_law_1():
    ctrl = TrackingController('cnf_af1')
    theta0 = ctrl.theta
    q, qdot = (0.05, -0.02), (0.1, 0.3)
    ctrl.step(q, qdot, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
    x = np.array([*q, *qdot])
    xi = fuzzy_basis(x, CENTERS, WIDTH)
    assert np.allclose(ctrl.fhat, fuzzy_output(theta0, xi), atol=1e-12)
    v = ctrl.p[2:4] @ x
    assert np.allclose(ctrl.v, v)
    assert np.allclose(ctrl.theta, theta0 + 1e-3 * adaptive_law_gradient(xi, v, 20.0),
                       atol=1e-12)


def test_controller_step_uses_law_2_with_errata_e4_sign():
    for sign_name, sign in (('corrected', -1.0), ('printed', 1.0)):
        ctrl = TrackingController('cnf_af2', leakage_sign=sign_name)
        theta0 = ctrl.theta
        q, qdot = (0.2, -0.1), (0.4, 0.3)
        ctrl.step(q, qdot, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
        x = np.array([*q, *qdot])
        xi = fuzzy_basis(x, CENTERS, WIDTH)
        v = ctrl.p[2:4] @ x
        rate = adaptive_law_leakage(xi, v, theta0, np.linalg.norm(x), 20.0, 0.001, sign)
        # Eq. (D1) is Euler's step but for the factor e^c in place of 1 + c: they differ
        # by |e^c - 1 - c| |theta| < c^2 |theta| (|c| < 1e-4), plus round-off; the other
        # sign's step is 2 |c| |theta| away, far outside
        c = 1e-3 * 0.001 * 20.0 * np.linalg.norm(x)
        bound = c * c * np.abs(theta0) + 1e-15
        assert np.all(np.abs(ctrl.theta - (theta0 + 1e-3 * rate)) <= bound)
        assert np.all(np.abs(ctrl.theta - (theta0 + 1e-3 * rate))[theta0 != 0.0]
                      < np.abs(2.0 * c * theta0)[theta0 != 0.0] / 10.0)


def test_leakage_term_shrinks_theta_only_with_the_corrected_sign():
    theta = np.ones((5, 2))
    xi = np.full(5, 0.2)
    v = np.zeros(2)
    shrink = adaptive_law_leakage(xi, v, theta, 1.0, 20.0, 0.001)
    grow = adaptive_law_leakage(xi, v, theta, 1.0, 20.0, 0.001, sign=+1.0)
    assert np.sum(shrink * theta) < 0.0 < np.sum(grow * theta)


def test_membership_peaks_at_its_centre():
    assert membership(0.3, 0.3, WIDTH) == 1.0
    assert math.isclose(membership(0.3 + WIDTH, 0.3, WIDTH), math.exp(-1.0))
