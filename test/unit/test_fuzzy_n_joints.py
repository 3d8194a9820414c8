"""Fuzzy system for n joints: the paper's structure (E7) and per_joint (E12 demonstration)."""

import itertools

from cnf_fuzzy_ros.control import fuzzy
from cnf_fuzzy_ros.params.schema import defaults
import numpy as np
import pytest

CENTERS = defaults()['fuzzy.centers']
WIDTH = defaults()['fuzzy.width']
M = len(CENTERS)
RNG = np.random.default_rng(12)


@pytest.mark.parametrize('n', [1, 2, 3, 6])
def test_both_structures_are_partitions_of_unity_even_for_huge_x(n):
    for scale in (0.01, 0.3, 3.0, 1e3, 1e6):
        x = RNG.uniform(-scale, scale, size=(100, 2 * n))
        x[0] = scale                                   # ||x|| = scale sqrt(2n) at least once
        paper = fuzzy.paper_basis(x, CENTERS, WIDTH)
        joint = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
        assert paper.shape == (100, M) and joint.shape == (100, n, M * M)
        for xi in (paper, joint):
            assert np.all(np.isfinite(xi)) and np.all(xi >= 0.0)
            assert np.abs(xi.sum(axis=-1) - 1.0).max() < 1e-12


def test_the_paper_structure_for_two_joints_equals_fuzzy_basis_exactly():
    x = RNG.uniform(-1.0, 1.0, size=(500, 4))
    batch = fuzzy.paper_basis(x, CENTERS, WIDTH)
    for row, xi in zip(x, batch):
        expected = fuzzy.fuzzy_basis(row, CENTERS, WIDTH)
        assert np.array_equal(xi, expected)
        assert np.array_equal(fuzzy.paper_basis(row, CENTERS, WIDTH), expected)


def test_the_paper_structure_for_n_joints_sees_only_the_sum_of_x_errata_e12():
    x = RNG.uniform(-0.5, 0.5, size=(100, 12))
    for row, xi in zip(x, fuzzy.paper_basis(x, CENTERS, WIDTH)):
        assert np.allclose(xi, fuzzy.fuzzy_basis_of_sum(row.sum(), 12, CENTERS, WIDTH),
                           atol=1e-12)


def test_per_joint_basis_is_the_normalised_product_of_the_two_memberships():
    n = 3
    rate_centers, rate_width = [-1.0, 0.0, 1.0], 0.6
    for x in RNG.uniform(-0.6, 0.6, size=(30, 2 * n)):
        xi = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
        xi_rate = fuzzy.per_joint_basis(x, CENTERS, WIDTH, rate_centers, rate_width)
        for i in range(n):
            e, edot = x[i], x[n + i]
            for sets, width2, got in ((CENTERS, WIDTH, xi[i]),
                                      (rate_centers, rate_width, xi_rate[i])):
                strength = np.array([fuzzy.membership(e, cj, WIDTH)
                                     * fuzzy.membership(edot, ck, width2)
                                     for cj, ck in itertools.product(CENTERS, sets)])
                assert np.allclose(got, strength / strength.sum(), rtol=1e-9, atol=1e-15)


def test_per_joint_basis_of_a_joint_ignores_the_other_joints():
    n = 4
    x = RNG.uniform(-0.5, 0.5, size=2 * n)
    xi = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
    moved = x.copy()
    moved[[1, n + 1]] += 0.3                              # move joint 2 only
    xi_moved = fuzzy.per_joint_basis(moved, CENTERS, WIDTH)
    assert np.array_equal(np.delete(xi, 1, axis=0), np.delete(xi_moved, 1, axis=0))
    assert not np.allclose(xi[1], xi_moved[1])


def test_per_joint_output_and_laws_are_eq_4_9_10_applied_joint_by_joint():
    n = 3
    x = RNG.uniform(-0.5, 0.5, size=2 * n)
    xi = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
    theta = RNG.normal(size=(M * M, n))
    v = RNG.normal(size=n)
    gamma, k1 = [20.0, 10.0, 5.0], 0.001
    fhat = fuzzy.per_joint_output(theta, xi)
    assert np.array_equal(fuzzy.per_joint_output([theta[:, i] for i in range(n)], xi), fhat)
    grad = fuzzy.per_joint_law_gradient(xi, v, gamma)
    leak = fuzzy.per_joint_law_leakage(xi, v, theta, np.linalg.norm(x), gamma, k1)
    printed = fuzzy.per_joint_law_leakage(xi, v, theta, np.linalg.norm(x), gamma, k1, 1.0)
    for i in range(n):
        # the two-joint functions on a one-joint system are the oracle
        assert fhat[i] == pytest.approx(float(fuzzy.fuzzy_output(theta[:, [i]], xi[i])[0]))
        assert np.allclose(grad[:, i], fuzzy.adaptive_law_gradient(xi[i], [v[i]], gamma[i])[:, 0])
        for sign, got in ((-1.0, leak), (1.0, printed)):
            expected = fuzzy.adaptive_law_leakage(xi[i], [v[i]], theta[:, [i]],
                                                  np.linalg.norm(x), gamma[i], k1, sign)
            assert np.allclose(got[:, i], expected[:, 0], rtol=1e-14, atol=1e-14)


def test_per_joint_gain_of_the_wrong_length_is_refused_by_name():
    xi = fuzzy.per_joint_basis(np.zeros(6), CENTERS, WIDTH)
    with pytest.raises(ValueError, match=r'^fuzzy\.gamma: 2 entries given for 3 joints'):
        fuzzy.per_joint_law_gradient(xi, np.zeros(3), [1.0, 2.0])


def least_squares_residual(basis, target):
    """Relative residual ||Phi theta - f|| / ||f|| of the best theta, column by column."""
    theta, *_ = np.linalg.lstsq(basis, target, rcond=None)
    return np.linalg.norm(basis @ theta - target) / np.linalg.norm(target)


def e12_fit(n, samples=4000):
    """Best fit of f(x) = [sin(3 e1), 0, ..., 0] by each structure; (paper, per_joint)."""
    x = RNG.uniform(-0.5, 0.5, size=(samples, 2 * n))
    f = np.zeros((samples, n))
    f[:, 0] = np.sin(3.0 * x[:, 0])
    paper = least_squares_residual(fuzzy.paper_basis(x, CENTERS, WIDTH), f)
    xi = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
    # per_joint: joint i is fitted on its own basis; the total residual over all joints
    residual = np.column_stack([xi[:, i] @ np.linalg.lstsq(xi[:, i], f[:, i], rcond=None)[0]
                                - f[:, i] for i in range(n)])
    return paper, np.linalg.norm(residual) / np.linalg.norm(f)


@pytest.mark.parametrize('n', [2, 6])
def test_only_per_joint_represents_an_uncertainty_that_differs_between_joints_e12(n):
    paper, per_joint = e12_fit(n)
    # the paper basis is a function of sum(x): sin(3 e1) is mostly out of its reach
    assert paper > 0.85
    assert per_joint < 0.1 and per_joint < paper / 8.0


def test_leakage_keeps_theta_bounded_under_persistent_excitation():
    n, dt, steps = 3, 2e-3, 10000                          # 20 s
    gamma, k1 = 20.0, 0.05
    t = np.arange(steps) * dt
    phase = np.array([0.0, 1.0, 2.0])
    e = 0.3 * np.sin(t[:, None] * [1.0, 1.3, 0.7] + phase)
    edot = 0.3 * np.cos(t[:, None] * [1.0, 1.3, 0.7] + phase)
    x = np.hstack([e, edot])
    v = 2.0 + np.sin(3.0 * t[:, None] + phase)             # biased: law 1 drifts
    xi = fuzzy.per_joint_basis(x, CENTERS, WIDTH)
    norm = np.linalg.norm(x, axis=1)
    # theta_dot_r = gamma (xi_r v - k1 |x| theta_r) with xi_r <= 1: |theta_r| and the joint
    # sum |sum_r theta_r| (sum_r xi_r = 1) stay below sup|v| / (k1 min|x|) (dt small enough)
    bound = np.abs(v).max() / (k1 * norm.min())
    assert dt * k1 * gamma * norm.max() < 1.0
    theta_leak = np.zeros((M * M, n))
    theta_grad = np.zeros((M * M, n))
    peak = 0.0
    for k in range(steps):
        theta_leak = theta_leak + dt * fuzzy.per_joint_law_leakage(
            xi[k], v[k], theta_leak, norm[k], gamma, k1)
        theta_grad = theta_grad + dt * fuzzy.per_joint_law_gradient(xi[k], v[k], gamma)
        peak = max(peak, np.abs(theta_leak).max(), np.abs(theta_leak.sum(axis=0)).max())
    assert np.all(np.isfinite(theta_leak)) and peak <= bound
    assert np.abs(theta_grad.sum(axis=0)).min() > 2.0 * bound   # without leakage it drifts


def test_initial_theta_per_structure_and_its_named_errors():
    t0 = [-2.0, -1.0, 0.0, 1.0, 2.0]
    paper = fuzzy.initial_theta('paper', t0, 6, M)
    assert paper.shape == (M, 6) and np.all(paper == np.array(t0)[:, None])
    joint = fuzzy.initial_theta('per_joint', t0, 3, M)
    assert joint.shape == (M * M, 3)
    # rule (j, k) starts at theta_initial[j]: at edot = 0 and e on a centre, fhat_i(0) ~ t0_j
    x = np.array([CENTERS[0], CENTERS[4], CENTERS[2], 0.0, 0.0, 0.0])
    fhat = fuzzy.per_joint_output(joint, fuzzy.per_joint_basis(x, CENTERS, WIDTH))
    assert np.allclose(fhat, [-2.0, 2.0, 0.0], atol=0.1)
    full = np.arange(M * M, dtype=float)
    assert np.array_equal(fuzzy.initial_theta('per_joint', full, 2, M)[:, 1], full)
    with pytest.raises(ValueError, match=r'^fuzzy\.theta_initial: 3 entries given; the '
                                         r'per_joint structure with 5 sets needs 5'):
        fuzzy.initial_theta('per_joint', [1.0, 2.0, 3.0], 2, M)
    with pytest.raises(ValueError, match=r'^fuzzy\.structure must be one of paper, per_joint'):
        fuzzy.structure_basis('grid', np.zeros(4), CENTERS, WIDTH)
