"""
The modifications of the adaptive law compiled (Numba), beyond the paper, off by default.

Issue 20, item 4 (docs/drive_and_adaptation.md): the dead zone on the model error with
relaxation inside it, the projection of theta onto a box per joint and gamma scaled by
the inertia.  control/joint_space_kernels.py's control_law calls them when its
``flags[3]`` (:data:`MODIFY_DEAD_ZONE`, ...) is not 0; their state is the law's
``robust`` array (the ROBUST_* rows).  The oracle is control/equation_oracle.py's
equation_step with fuzzy.py's model_error_sample, filter_model_error, dead_zone_step and
project_box.  theta's step is Eq. (D1) (docs/errata.md, "Digital implementation"):
the leakage of Eq. (10) stepped exactly, e^c, as in control_law.
"""

import math

from numba import njit
import numpy as np

#: Bits of control_law's flags[3]: the modifications of the adaptive law (0: the paper's).
MODIFY_DEAD_ZONE, MODIFY_PROJECTION, MODIFY_SCALING = 1, 2, 4
#: Rows of control_law's ``robust`` array (n columns): the dead zone delta_i [rad/s^2], the
#: projection bound in torque B_i [N*m] (0: none) and in theta's units b_i = B_i / M_n,ii
#: (NaN until the first tick sets it, with the gain factor s_i), the filtered model error
#: f_i [rad/s^2], 1 where joint i adapted this tick, the previous tick's qdot, applied
#: tau and h_n, in STATUS[0] 1 when that previous tick exists, the factor s_i of gamma
#: (fuzzy.scaling inertia: max_j M_n,jj / M_n,ii; else 1), then n rows of the previous
#: tick's M_n.
ROBUST_DEAD_ZONE, ROBUST_TORQUE_BOUND, ROBUST_BOUND, ROBUST_ERROR, ROBUST_ADAPTING = range(5)
ROBUST_QDOT, ROBUST_TAU, ROBUST_BIAS, ROBUST_STATUS, ROBUST_GAMMA = range(5, 10)
ROBUST_INERTIA = ROBUST_ROWS = 10


@njit(cache=True, inline='always', error_model='numpy')
def solve_spd(a, b, out):
    """
    Solve a y = b for a symmetric positive definite ``a`` by Cholesky; y into ``out``.

    ``a`` is overwritten with its factor L (lower triangle).  Returns False (``out`` not
    set) if ``a`` is not positive definite or not finite.
    """
    n = b.shape[0]
    for j in range(n):
        total = a[j, j]
        for k in range(j):
            total -= a[j, k] * a[j, k]
        if not total > 0.0:
            return False
        root = math.sqrt(total)
        a[j, j] = root
        for i in range(j + 1, n):
            value = a[i, j]
            for k in range(j):
                value -= a[i, k] * a[j, k]
            a[i, j] = value / root
    for i in range(n):                                       # L z = b
        value = b[i]
        for k in range(i):
            value -= a[i, k] * out[k]
        out[i] = value / a[i, i]
    for i in range(n - 1, -1, -1):                           # L^T y = z
        value = out[i]
        for k in range(i + 1, n):
            value -= a[k, i] * out[k]
        out[i] = value / a[i, i]
    return True


@njit(cache=True, inline='always', error_model='numpy')
def model_error_update(inputs, inertia, bias, robust, dt, time_constant):
    """
    Update the filtered model error f = M_n^-1 F of the last tick (row ROBUST_ERROR).

    Eq. (1) solved for the acceleration the nominal model misses, over the tick from
    t_{k-1} to t_k with the torque held (trapezoidal rule for M_n and h_n):

        f_raw = (qdot_k - qdot_{k-1}) / dt - Mbar^-1 (tau_{k-1} - hbar),
        Mbar = (M_n,k-1 + M_n,k) / 2,  hbar = (h_n,k-1 + h_n,k) / 2,

    then the first-order low-pass f <- f + dt / (T + dt) (f_raw - f), T =
    ``time_constant`` (fuzzy.model_error_time_constant; backward Euler).  Without a
    previous tick (the first, or after a held tick dt = 0) there is no evidence: f = 0.
    dt <= 0 leaves f as it is.  A non-positive-definite Mbar leaves f as it is.
    """
    n = bias.shape[0]
    error = robust[ROBUST_ERROR]
    if not dt > 0.0:
        return
    if not robust[ROBUST_STATUS, 0] > 0.0:
        for i in range(n):
            error[i] = 0.0
        return
    mbar = np.empty((n, n))
    rhs = np.empty(n)
    solved = np.empty(n)
    for i in range(n):
        for j in range(n):
            mbar[i, j] = 0.5 * (inertia[i, j] + robust[ROBUST_INERTIA + i, j])
        rhs[i] = robust[ROBUST_TAU, i] - 0.5 * (bias[i] + robust[ROBUST_BIAS, i])
    if not solve_spd(mbar, rhs, solved):
        return
    share = dt / (time_constant + dt)
    for i in range(n):
        raw = (inputs[n + i] - robust[ROBUST_QDOT, i]) / dt - solved[i]
        error[i] += share * (raw - error[i])


@njit(cache=True, inline='always', error_model='numpy')
def robust_update(theta, xi, v, leak, gain, robust, modify, decay):
    """
    Take theta's step of Eq. (9) / (10) (Eq. (D1)) with ``modify``'s changes.

    Returns ||theta||^2.  Eq. (D1): theta <- e^c theta + gain xi v^T, ``leak`` = c =
    sign dt k1 gamma ||x|| (0 for Eq. (9)), ``gain`` = gamma dt.  Column i's step is the
    law's with gamma_i = s_i gamma (MODIFY_SCALING; s_i = 1 otherwise): the factor
    e^(s_i c) and the gain s_i gain, the leakage of Eq. (10) being proportional to
    gamma.  MODIFY_DEAD_ZONE: column i takes that step
    only while |f_i| > delta_i (the model error outside the dead zone); inside, it relaxes
    to 0: theta_i <- decay theta_i, decay = exp(-sigma dt), the exact step of
    d(theta_i)/dt = -sigma theta_i (fuzzy.relaxation_rate).  MODIFY_PROJECTION: then
    every entry of column i is projected onto [-b_i, b_i] (the Euclidean projection onto
    the box).
    """
    rules, n = theta.shape[0], theta.shape[1]
    for i in range(n):
        adapting = 1.0
        if modify & MODIFY_DEAD_ZONE:
            adapting = 1.0 if abs(robust[ROBUST_ERROR, i]) > robust[ROBUST_DEAD_ZONE, i] else 0.0
        robust[ROBUST_ADAPTING, i] = adapting
        scale = robust[ROBUST_GAMMA, i]
        keep_i = math.exp(scale * leak)
        gain_i = scale * gain
        for r in range(rules):
            if adapting > 0.0:
                theta[r, i] = keep_i * theta[r, i] + gain_i * xi[r, i] * v[i]
            else:
                theta[r, i] = decay * theta[r, i]
    squares = 0.0
    for r in range(rules):
        for i in range(n):
            t = theta[r, i]
            if modify & MODIFY_PROJECTION:
                bound = robust[ROBUST_BOUND, i]
                if t > bound:
                    t = bound
                elif t < -bound:
                    t = -bound
                theta[r, i] = t
            squares += t * t
    return squares
