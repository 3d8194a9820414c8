"""
Fuzzy logic system of Section 1 and the adaptive laws of Section 3, as pure functions.

Rule structure (errata E7): rule l uses fuzzy set l on every component of
x = [e1, e2, edot1, edot2]; its firing strength is the product of the memberships

    mu_l(x_i) = exp(-((x_i - c_l) / s)^2),

and xi_l(x) = strength_l / sum_k strength_k is the normalised fuzzy basis, so the
output is  fhat = theta^T xi(x)  (Eq. (4)) with theta of shape (rules, joints).

Because every rule applies one set to all inputs, the log strength is
-(S2 - 2 c_l S1 + n c_l^2)/s^2 with S1 = sum x_i, S2 = sum x_i^2; S2 is common to all
rules and cancels in the normalisation, so xi depends on x only through sum(x).
"""

import math

from cnf_fuzzy_ros.control import cnf_law
import numpy as np


def membership(x, center, width):
    """Gaussian set of Section 3.1: mu(x) = exp(-((x - center) / width)^2)."""
    return np.exp(-((np.asarray(x, dtype=float) - center) / width) ** 2)


def fuzzy_basis(x, centers, width):
    """
    Normalised fuzzy basis xi(x) of Section 1 (product inference, errata E7).

    Computed in the log domain (the largest exponent is subtracted) so that it stays a
    finite partition of unity for any finite x.  Returns an array of len(centers).
    """
    x = np.asarray(x, dtype=float)
    c = np.asarray(centers, dtype=float)
    log_strength = -(((x[None, :] - c[:, None]) / width) ** 2).sum(axis=1)
    log_strength -= log_strength.max()
    w = np.exp(log_strength)
    return w / w.sum()


def rule_weights_of_sum(n_inputs, centers, width):
    """
    Return weights(s1) -> (w, total): the fuzzy basis of errata E7 as xi = w / total.

    The scalar form of :func:`fuzzy_basis` for the rule structure of E7: ``s1`` is
    sum(x) over the ``n_inputs`` components and rule l's log strength is
    (2 c_l s1 - n c_l^2) / s^2 up to the shared -S2 / s^2 (module docstring); the largest
    is subtracted, so w is a list of finite floats in (0, 1] and total >= 1.  The
    controller builds it once, calls it every tick and folds 1 / total into its sums.
    """
    inv = 1.0 / (width * width)
    slopes_offsets = tuple((2.0 * c * inv, n_inputs * c * c * inv) for c in centers)
    exp = math.exp

    def weights(s1):
        logs = [a * s1 - b for a, b in slopes_offsets]
        top = max(logs)
        w = [exp(v - top) for v in logs]
        return w, sum(w)
    return weights


def fuzzy_basis_of_sum(s1, n_inputs, centers, width):
    """Fuzzy basis xi as a function of s1 = sum(x) (E7), from :func:`rule_weights_of_sum`."""
    w, total = rule_weights_of_sum(n_inputs, centers, width)(s1)
    return [v / total for v in w]


def fuzzy_output(theta, xi):
    """Evaluate Eq. (4): fhat = theta^T xi, with theta of shape (rules, joints)."""
    return np.asarray(theta, dtype=float).T @ np.asarray(xi, dtype=float)


def adaptive_law_gradient(xi, v, gamma):
    """
    Eq. (9), adaptive law 1:  d(theta)/dt = gamma xi(x) (B^T P x)^T.

    ``v`` = B^T P x (one entry per joint).  Returns an array of shape (rules, joints).
    With f - fhat = eps - theta_tilde^T xi this cancels the theta_tilde cross term of
    V-dot in Eq. (8).
    """
    return gamma * np.outer(np.asarray(xi, dtype=float), np.asarray(v, dtype=float))


def adaptive_law_leakage(xi, v, theta, x_norm, gamma, k1, sign=-1.0):
    """
    Eq. (10), adaptive law 2, sign per errata E4 (e-modification leakage).

        d(theta)/dt = gamma xi(x) (B^T P x)^T - k1 gamma ||x|| theta.

    ``sign=+1.0`` gives the printed '+' term, which makes theta grow instead.
    """
    return (adaptive_law_gradient(xi, v, gamma)
            + sign * k1 * gamma * x_norm * np.asarray(theta, dtype=float))


def leakage_step(theta, forcing, leak_rate, dt):
    """
    Return theta after one tick of Eq. (9) / (10) by Eq. (D1): the leakage exactly.

        theta_i <- e^(lambda_i dt) theta_i + dt forcing_i                       (D1)

    ``forcing`` = gamma xi (B^T P x)^T (Eq. (9), shape of theta) is stepped by Euler as
    before; the leakage d(theta_i)/dt = lambda_i theta_i of Eq. (10), ``leak_rate``
    lambda_i = sign k1 gamma_i ||x|| (one per column, sign -1 per errata E4; 0 for law
    1), by its exact flow over the tick.  With the E4 sign the factor e^(lambda_i dt) is
    in (0, 1] for any dt, k1, gamma and ||x||, where explicit Euler's 1 + lambda_i dt
    turns negative once dt k1 gamma ||x|| > 1 (docs/errata.md, "Digital
    implementation").
    """
    theta = np.asarray(theta, dtype=float)
    c = np.broadcast_to(np.asarray(leak_rate, dtype=float) * dt, theta.shape[-1:])
    return np.exp(c)[None, :] * theta + dt * np.asarray(forcing, dtype=float)


def lyapunov_function(p, x, theta_tilde, gamma):
    """V of Section 2:  V = 1/2 x^T P x + ||theta_tilde||_F^2 / (2 gamma)."""
    x = np.asarray(x, dtype=float)
    return float(0.5 * x @ p @ x + np.sum(np.asarray(theta_tilde) ** 2) / (2.0 * gamma))


# --- n joints (issue "Any arm from its URDF", item 2) -----------------------------------
# x = [e_1..e_n, edot_1..edot_n] as in cnf_law.  Two structures:
#   paper      E7 over all 2n inputs: m rules, rule l applies set l to every input,
#              one basis xi (m,) shared by all joints, theta of shape (m, n).
#   per_joint  joint i has its own fuzzy system on (e_i, edot_i): m x m rules, rule (j, k)
#              applies set j to e_i and set k to edot_i, basis xi_i (m^2,), theta (m^2, n).
# Under E12 the paper basis sees only sum(x), so its columns cannot tell the joints apart.

#: the fuzzy.structure choices
FUZZY_STRUCTURES = ('paper', 'per_joint')


def paper_basis(x, centers, width):
    """
    Fuzzy basis of the paper's structure (errata E7) over all 2n inputs, batched.

    ``x`` is one state (2n,) or a batch (N, 2n); returns xi of shape (m,) or (N, m),
    xi_l = prod_i mu_l(x_i) / sum_k prod_i mu_k(x_i), in the log domain as
    :func:`fuzzy_basis` (row for row the same arithmetic, so for n = 2 it equals it).
    """
    x = np.asarray(x, dtype=float)
    c = np.asarray(centers, dtype=float)
    log_strength = -(((x[..., None, :] - c[:, None]) / width) ** 2).sum(axis=-1)
    log_strength -= log_strength.max(axis=-1, keepdims=True)
    w = np.exp(log_strength)
    return w / w.sum(axis=-1, keepdims=True)


def per_joint_basis(x, centers, width, rate_centers=None, rate_width=None):
    """
    Fuzzy bases of the ``per_joint`` structure: joint i's m x m rules on (e_i, edot_i).

    Rule (j, k) of joint i has strength mu_j(e_i) mu_k(edot_i) (product inference, sets
    as in E7: mu(x) = exp(-((x - c) / s)^2)); xi_i is that strength normalised over the
    m^2 rules, in the log domain, so it is a finite partition of unity for any finite x.
    The rule index is j m + k (set of e_i major).  ``rate_centers`` / ``rate_width`` are
    the sets on edot_i (default: the same as on e_i).  ``x`` is (2n,) or (N, 2n); returns
    (n, m^2) or (N, n, m^2).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1] // 2
    if x.shape[-1] != 2 * n or n == 0:
        raise ValueError(f'x must hold [e; edot] (an even number of entries), got {x.shape}')
    ce = np.asarray(centers, dtype=float)
    cr = ce if rate_centers is None else np.asarray(rate_centers, dtype=float)
    sr = width if rate_width is None else rate_width
    log_e = -((x[..., :n, None] - ce) / width) ** 2             # (..., n, m)
    log_r = -((x[..., n:, None] - cr) / sr) ** 2                # (..., n, m_rate)
    log_strength = (log_e[..., :, None] + log_r[..., None, :]).reshape(
        *x.shape[:-1], n, ce.size * cr.size)
    log_strength -= log_strength.max(axis=-1, keepdims=True)
    w = np.exp(log_strength)
    return w / w.sum(axis=-1, keepdims=True)


def per_joint_theta(theta, n_joints=None):
    """
    Return theta-hat of the ``per_joint`` structure as an (m^2, n) array.

    Accepts that array or a list of n per-joint vectors of m^2 entries (column i is
    joint i's theta_i).
    """
    if isinstance(theta, (list, tuple)):
        theta = np.column_stack([np.asarray(t, dtype=float).ravel() for t in theta])
    theta = np.asarray(theta, dtype=float)
    if theta.ndim != 2 or (n_joints is not None and theta.shape[1] != n_joints):
        raise ValueError(f'theta must be (rules, {n_joints or "joints"}), got {theta.shape}')
    return theta


def per_joint_output(theta, xi):
    """
    Eq. (4) per joint:  fhat_i = theta_i^T xi_i(e_i, edot_i).

    ``theta`` is (m^2, n) or a list of n vectors, ``xi`` is (n, m^2) from
    :func:`per_joint_basis`; returns fhat of shape (n,).
    """
    xi = np.asarray(xi, dtype=float)
    theta = per_joint_theta(theta, xi.shape[0])
    return np.einsum('ri,ir->i', theta, xi)


def per_joint_law_gradient(xi, v, gamma):
    """
    Eq. (9), adaptive law 1, per joint:  d(theta_i)/dt = gamma_i xi_i (B^T P x)_i.

    The same form as :func:`adaptive_law_gradient`, with joint i's own basis in column i.
    ``xi`` (n, m^2), ``v`` = B^T P x (n,), ``gamma`` a scalar or one per joint; returns
    (m^2, n).
    """
    xi = np.asarray(xi, dtype=float)
    n = xi.shape[0]
    g = cnf_law.broadcast_per_joint(gamma, n, 'fuzzy.gamma')
    v = cnf_law.broadcast_per_joint(v, n, 'v = B^T P x')
    return (xi * (g * v)[:, None]).T


def per_joint_law_leakage(xi, v, theta, x_norm, gamma, k1, sign=-1.0):
    """
    Eq. (10), adaptive law 2, per joint, sign per errata E4 (e-modification leakage).

        d(theta_i)/dt = gamma_i xi_i (B^T P x)_i - k1_i gamma_i ||x|| theta_i.

    ``x_norm`` is ||x|| (the paper's form) or one norm per joint (e.g. ||(e_i, edot_i)||);
    ``gamma``, ``k1`` are scalars or one per joint.  ``sign=+1.0`` gives the printed '+'.
    Returns (m^2, n).
    """
    xi = np.asarray(xi, dtype=float)
    n = xi.shape[0]
    theta = per_joint_theta(theta, n)
    g = cnf_law.broadcast_per_joint(gamma, n, 'fuzzy.gamma')
    k = cnf_law.broadcast_per_joint(k1, n, 'fuzzy.leakage_k1')
    norm = cnf_law.broadcast_per_joint(x_norm, n, 'x_norm')
    return per_joint_law_gradient(xi, v, g) + sign * (k * g * norm) * theta


def structure_basis(structure, x, centers, width):
    """xi(x) of ``fuzzy.structure``: (m,) for 'paper' (E7), (n, m^2) for 'per_joint'."""
    if structure == 'paper':
        return paper_basis(x, centers, width)
    if structure == 'per_joint':
        return per_joint_basis(x, centers, width)
    raise ValueError(f"fuzzy.structure must be one of {', '.join(FUZZY_STRUCTURES)}, "
                     f'not {structure!r}')


def structure_output(structure, theta, xi):
    """Eq. (4), fhat = theta^T xi, for ``fuzzy.structure`` (see :func:`structure_basis`)."""
    if structure == 'paper':
        return fuzzy_output(theta, xi)
    return per_joint_output(theta, xi)


def structure_rate(structure, law, xi, v, theta, x_norm, gamma, k1, sign=-1.0):
    """
    Return d(theta)/dt of ``fuzzy.structure`` under adaptive law ``law``.

    'gradient' is Eq. (9) (law 1), 'leakage' Eq. (10) (law 2) with the errata E4 sign for
    ``sign=-1.0``.  Shape as theta: (m, n) for 'paper', (m^2, n) for 'per_joint'.
    """
    if law not in ('gradient', 'leakage'):
        raise ValueError(f'adaptive law must be gradient or leakage, not {law!r}')
    if structure == 'paper':
        if law == 'gradient':
            return adaptive_law_gradient(xi, v, gamma)
        return adaptive_law_leakage(xi, v, theta, x_norm, gamma, k1, sign)
    if law == 'gradient':
        return per_joint_law_gradient(xi, v, gamma)
    return per_joint_law_leakage(xi, v, theta, x_norm, gamma, k1, sign)


def initial_theta(structure, theta_initial, n_joints, n_sets):
    """
    theta-hat(0) for ``fuzzy.structure`` from ``fuzzy.theta_initial``, one column per joint.

    'paper': m entries, every column starts there (E7).  'per_joint': m^2 entries taken
    as rule order j m + k, or m entries, rule (j, k) starting at entry j (the value of
    its set on e_i, so fhat_i(0) is the paper's ramp in e_i instead of in sum(x)).
    """
    t0 = np.asarray(theta_initial, dtype=float).ravel()
    if structure == 'paper' and t0.size == n_sets:
        column = t0
    elif structure == 'per_joint' and t0.size in (n_sets, n_sets * n_sets):
        column = np.repeat(t0, n_sets) if t0.size == n_sets else t0
    else:
        sizes = (f'{n_sets}' if structure == 'paper'
                 else f'{n_sets} (one per set) or {n_sets * n_sets} (one per rule)')
        raise ValueError(f'fuzzy.theta_initial: {t0.size} entries given; the {structure} '
                         f'structure with {n_sets} sets needs {sizes}')
    return np.tile(column[:, None], (1, n_joints))


# --- adaptation that does no harm (issue 20, item 4; docs/drive_and_adaptation.md) -------
# Not in the paper, off by default (fuzzy.modification none, fuzzy.projection_bound 0).
# The equation oracle's forms; joint_space_kernels.control_law is the controller's.

def model_error_sample(qdot, qdot_previous, dt, inertia, inertia_previous, bias,
                       bias_previous, tau_previous):
    """
    Return the model error of one tick: Eq. (1) solved for f = M_n^-1 F (rad/s^2).

    Over the tick from t_{k-1} to t_k, with the torque tau_{k-1} held and the nominal
    model's M_n and h_n = C qdot + G (+ the drive) by the trapezoidal rule:

        f = (qdot_k - qdot_{k-1}) / dt - Mbar^-1 (tau_{k-1} - hbar),
        Mbar = (M_{k-1} + M_k) / 2,  hbar = (h_{k-1} + h_k) / 2.

    Zero (to the rule's O(dt^2)) where the nominal model is the plant's; M_n^-1 F, what
    fhat estimates, where it is not.
    """
    mbar = 0.5 * (np.asarray(inertia, dtype=float) + np.asarray(inertia_previous, dtype=float))
    hbar = 0.5 * (np.asarray(bias, dtype=float) + np.asarray(bias_previous, dtype=float))
    rate = (np.asarray(qdot, dtype=float) - np.asarray(qdot_previous, dtype=float)) / dt
    return rate - np.linalg.solve(mbar, np.asarray(tau_previous, dtype=float) - hbar)


def filter_model_error(error, sample, dt, time_constant):
    """Low-pass the model error over one tick (backward Euler): e + dt / (T + dt) (f - e)."""
    error = np.asarray(error, dtype=float)
    return error + dt / (time_constant + dt) * (np.asarray(sample, dtype=float) - error)


def dead_zone_step(theta, stepped, adapting, relaxation_rate, dt):
    """
    Return theta after one tick of the dead-zone modification.

    Column i (joint i) with ``adapting[i]`` (its model error outside the dead zone)
    takes the law's step, ``stepped`` (Eq. (9) / (10) over the tick, Eq. (D1):
    :func:`leakage_step`); any other relaxes to 0 by the exact step of
    d(theta_i)/dt = -sigma theta_i, theta_i exp(-sigma dt).
    """
    theta = np.asarray(theta, dtype=float)
    adapting = np.asarray(adapting, dtype=bool)
    return np.where(adapting[None, :], np.asarray(stepped, dtype=float),
                    theta * math.exp(-relaxation_rate * dt))


def project_box(theta, bounds):
    """
    Return the Euclidean projection of theta onto the box |theta_ri| <= bounds_i.

    One bound per column (joint); an infinite bound leaves its column free.  For any
    theta* in the box, ||P(theta) - theta*|| <= ||theta - theta*|| (projection onto a
    convex set), so V of Section 2 does not grow by it.
    """
    bounds = np.asarray(bounds, dtype=float)[None, :]
    return np.clip(np.asarray(theta, dtype=float), -bounds, bounds)
