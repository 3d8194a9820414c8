"""
The control law compiled once (Numba): the one kernel of Eq. (2) / (5), (4), (9), (10).

Every runner calls :func:`control_law`: TrackingController.step (the ROS controller
node's step, through safety/guarded_controller.py), the offline loop of
sim/simulation.py, the batch and Monte Carlo kernel of sim/batch_kernels.py and the
URDF path between Pinocchio's calls.  ``cache=True``: a later process loads the machine
code instead of compiling it.  The per-tick kernels here and in adaptation_kernels,
model/arm_kernels, sim/plant_kernels and sim/loop_kernels are ``inline='always'``: Numba
inlines them into the loop that calls them (the batch's tick was a chain of calls
with a reference count per array argument: 2.6 times the time per tick), and
``error_model='numpy'``: a division by 0 gives inf or NaN, which the callers' finiteness
checks refuse, and costs no Python exception check per division.  Neither changes a bit
of the results; Numba's cache does not see a change in an inlined callee in another
file: clear the ``*.nbi`` / ``*.nbc`` files after editing one.  The oracle is
control/equation_oracle.py's equation_step, built from the numpy functions of cnf_law
and fuzzy that follow the paper.

* :func:`control_law`: Eq. (2) / (5) with the fuzzy term of Eq. (4) and the adaptive laws
  Eq. (9) / (10) (sign per errata E4), theta stepped by Eq. (D1), the leakage of
  Eq. (10) exactly (e^c, a contraction for every accepted gain, docs/errata.md "Digital
  implementation"), for ``fuzzy.structure`` paper (E7) or per_joint (E12), given M(q)
  and C qdot + G (the nominal model's, with its drive, model/drive.py).
  Beyond the paper, off by default (issue 20, item 4, docs/drive_and_adaptation.md): the
  dead zone on the model error with relaxation inside it, and the projection of theta
  onto a box per joint (control/adaptation_kernels.py).
* :func:`paper_arm_law`: the same law with M(q) and C qdot + G of the paper arm from
  model/arm_kernels.py's :func:`paper_arm_terms` at the measured state, in one call.
"""

import math

from cnf_fuzzy_ros.control.adaptation_kernels import (  # noqa: F401 (the law's constants)
    model_error_update, MODIFY_DEAD_ZONE, MODIFY_PROJECTION, MODIFY_SCALING, ROBUST_ADAPTING,
    ROBUST_BIAS, ROBUST_BOUND, ROBUST_DEAD_ZONE, ROBUST_ERROR, ROBUST_GAMMA, ROBUST_INERTIA,
    ROBUST_QDOT, ROBUST_ROWS, ROBUST_STATUS, ROBUST_TAU, ROBUST_TORQUE_BOUND, robust_update)
from cnf_fuzzy_ros.model.arm_kernels import paper_arm_terms_of, store_terms
from numba import njit
import numpy as np

#: Flags of control_law.
LAW_NONE, LAW_GRADIENT, LAW_LEAKAGE = 0, 1, 2
STRUCTURE_PAPER, STRUCTURE_PER_JOINT = 0, 1


@njit(cache=True, inline='always', error_model='numpy')
def _memberships(value, centers, inv, p, first):
    # one input's sets, normalised, into p[first:first + sets]: softmax of (2 c y - c^2) /
    # s^2 (E7's Gaussian up to the -y^2 / s^2 every set shares), largest log subtracted so
    # it never underflows; by offset, not a view (a view costs a reference count per tick)
    top = -np.inf
    for k in range(centers.shape[0]):
        p[first + k] = 2.0 * centers[k] * inv * value - centers[k] * centers[k] * inv
        top = max(top, p[first + k])
    total = 0.0
    for k in range(centers.shape[0]):
        p[first + k] = math.exp(p[first + k] - top)
        total += p[first + k]
    for k in range(centers.shape[0]):
        p[first + k] /= total


@njit(cache=True, inline='always', error_model='numpy')
def control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out, robust):
    """
    One tick of the n-joint law; returns nothing, writes ``theta`` and ``out`` in place.

    ``inputs`` = (q, qdot, q_d, qdot_d, qddot_d), 5n; ``gains`` rows kp, kv, rho
    amplitude, rho decay, sat_h limit h, torque limit (6 x n); ``btp`` = B^T P (n x 2n);
    ``inertia`` M_n(q), ``bias`` h_n = C qdot + G (+ the drive); ``theta`` (rules x n);
    ``centers`` the m fuzzy centres; ``flags`` = (cnf terms 0/1, law LAW_*, structure
    STRUCTURE_*, modifications MODIFY_* bits, the buffer's sizes, FLAG_FOLDED: 1 folds
    1 / sum(w) into fhat and gamma dt, the order of the paper arm's committed records);
    ``scalars`` = (dt, gamma, leakage k1,
    leakage sign, theta_max, width, model-error time constant T, relaxation rate sigma).
    ``out`` (:func:`out_size`) receives e, edot (2n), v, fhat, M fhat, rho, sat_h flags, tau,
    torque-limit flags (n each) and ||theta||_F, then holds the scratch.  ``robust`` is the
    modifications' state (the ROBUST_* rows), read and written only when flags[3] is not
    0: with flags[3] = 0 the tick is the paper's law, operation for operation.  theta
    takes the step of Eq. (9) / (10) of Eq. (D1): theta <- e^c theta + gamma dt xi v^T,
    c = sign dt k1 gamma ||x|| (the leakage stepped exactly, the gradient term by
    Euler; law 1: c = 0, e^0 = 1, the Euler step to the bit), then the E14 bound.  A
    non-finite torque is left in ``out`` for the caller to refuse.
    """
    n = bias.shape[0]
    dt, gamma, k1, leak_sign, theta_max, width = (scalars[0], scalars[1], scalars[2],
                                                  scalars[3], scalars[4], scalars[5])
    modify = flags[3]
    if modify:
        if robust[ROBUST_BOUND, 0] != robust[ROBUST_BOUND, 0]:   # first tick: M_n,ii(q_0)
            heaviest = 0.0
            for i in range(n):
                heaviest = max(heaviest, inertia[i, i])
            for i in range(n):
                torque_bound = robust[ROBUST_TORQUE_BOUND, i]
                robust[ROBUST_BOUND, i] = (torque_bound / inertia[i, i] if torque_bound > 0.0
                                           else math.inf)
                robust[ROBUST_GAMMA, i] = (heaviest / inertia[i, i]
                                           if modify & MODIFY_SCALING else 1.0)
        if modify & MODIFY_DEAD_ZONE:
            model_error_update(inputs, inertia, bias, robust, dt, scalars[6])
    # out's slots by offset, no views: a view costs a reference count per use (see out_size)
    v0, f0, c0, r0, a0, t0, s0 = 2 * n, 3 * n, 4 * n, 5 * n, 6 * n, 7 * n, 8 * n
    scratch = 9 * n + 1                   # u, then xi (rules x n), then the sets' weights
    rules, sets = theta.shape[0], centers.shape[0]
    xi0, w0 = scratch + n, scratch + n + rules * n
    for i in range(2 * n):                                       # x = [e; edot]
        out[i] = inputs[i] - inputs[2 * n + i]
    for i in range(n):                                           # v = B^T P x
        total = 0.0
        for j in range(2 * n):
            total += btp[i, j] * out[j]
        out[v0 + i] = total
    for i in range(n):                                           # Eq. (2) / (5), E13
        edot = out[n + i]
        u = (inputs[4 * n + i] - gains[1, i] * edot) - gains[0, i] * out[i]
        out[r0 + i] = 0.0
        out[a0 + i] = 0.0
        if flags[0]:
            out[r0 + i] = gains[2, i] * math.exp(-gains[3, i] * abs(edot))
            u -= out[r0 + i] * out[v0 + i]
            h = gains[4, i]
            if u > h:
                u, out[a0 + i] = h, 1.0
            elif u < -h:
                u, out[a0 + i] = -h, 1.0
        out[scratch + i] = u
        out[f0 + i] = 0.0
        out[c0 + i] = 0.0
    law = flags[1]
    if law != LAW_NONE:
        inv = 1.0 / (width * width)
        gain = gamma * dt
        # FLAG_FOLDED (the paper arm's order, that of the committed records): xi holds the
        # rule strengths w and 1 / total is folded into fhat and gamma dt; else xi = w / total
        folded = flags[FLAG_FOLDED] != 0
        scale = 1.0
        if flags[2] == STRUCTURE_PAPER:                          # Eq. (4), E7: xi of sum(x)
            s1 = 0.0
            for j in range(2 * n):
                s1 += out[j]
            top = -math.inf
            for k in range(sets):
                out[w0 + k] = (2.0 * centers[k] * inv * s1
                               - 2 * n * centers[k] * centers[k] * inv)
                top = max(top, out[w0 + k])
            total = 0.0
            for k in range(sets):
                out[w0 + k] = math.exp(out[w0 + k] - top)
                total += out[w0 + k]
            if folded:
                scale = 1.0 / total
            for k in range(sets):
                for i in range(n):
                    out[xi0 + k * n + i] = out[w0 + k] if folded else out[w0 + k] / total
        else:                                                    # E12: own rules per joint
            pr = w0 + sets
            for i in range(n):
                _memberships(out[i], centers, inv, out, w0)
                _memberships(out[n + i], centers, inv, out, pr)
                for j in range(sets):
                    for k in range(sets):
                        out[xi0 + (j * sets + k) * n + i] = out[w0 + j] * out[pr + k]
        leak = 0.0         # Eq. (10), sign per E4: c = sign dt k1 gamma ||x|| (0: Eq. (9))
        if law == LAW_LEAKAGE:
            norm_x = 0.0
            for j in range(2 * n):
                norm_x += out[j] * out[j]
            leak = leak_sign * dt * k1 * gamma * math.sqrt(norm_x)
        for i in range(n):
            total = 0.0
            for r in range(rules):
                total += theta[r, i] * out[xi0 + r * n + i]
            out[f0 + i] = total * scale                          # fhat = theta^T xi
        if modify:                                               # issue 20, item 4
            squares = robust_update(theta, out[xi0:w0].reshape((rules, n)), out[v0:f0], leak,
                                    gain, robust, modify, math.exp(-scalars[7] * dt))
        else:
            squares = 0.0
            keep = math.exp(leak)                                # Eq. (D1)
            gain *= scale
            for r in range(rules):                               # Eq. (9) / (10)
                for i in range(n):
                    xi = out[xi0 + r * n + i]
                    a, b = (out[v0 + i], xi) if folded else (xi, out[v0 + i])
                    theta[r, i] = keep * theta[r, i] + gain * a * b
                    squares += theta[r, i] * theta[r, i]
        norm = math.sqrt(squares)       # one square root a tick where nothing is clamped
        if not norm <= theta_max:                                # E14 bound; NaN -> 0
            squares = 0.0
            for r in range(rules):
                for i in range(n):
                    t = theta[r, i]
                    t = 0.0 if t != t else min(theta_max, max(-theta_max, t))
                    theta[r, i] = t
                    squares += t * t
            norm = math.sqrt(squares)
        out[9 * n] = norm
        for i in range(n):
            out[scratch + i] -= out[f0 + i]
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += inertia[i, j] * out[f0 + j]
            out[c0 + i] = total
    else:
        out[9 * n] = 0.0
    for i in range(n):                                           # tau = sat[M u + C qdot + G]
        total = 0.0
        for j in range(n):
            total += inertia[i, j] * out[scratch + j]
        total += bias[i]
        if total - total != 0.0:   # inf or NaN: never clamped to +-limit (callers raise)
            total = math.nan
        limit = gains[5, i]
        out[s0 + i] = 0.0
        if total > limit:
            total, out[s0 + i] = limit, 1.0
        elif total < -limit:
            total, out[s0 + i] = -limit, 1.0
        out[t0 + i] = total
    if modify:        # this tick, for the next one's model error (held, dt = 0: none)
        for i in range(n):
            robust[ROBUST_QDOT, i] = inputs[n + i]
            robust[ROBUST_TAU, i] = out[7 * n + i]
            robust[ROBUST_BIAS, i] = bias[i]
            for j in range(n):
                robust[ROBUST_INERTIA + i, j] = inertia[i, j]
        robust[ROBUST_STATUS, 0] = 1.0 if dt > 0.0 else 0.0


#: The law's arrays in one buffer (:func:`law_offsets`), in this order, and their shapes
#: for n joints, ``rules`` rules and ``sets`` fuzzy sets.
BUFFER_PARTS = ('gains', 'btp', 'theta', 'centers', 'scalars', 'out', 'robust', 'arm',
                'inertia', 'bias')
#: Entries of the law's ``flags`` after the four of :func:`control_law`: the buffer's sizes,
#: then 1 for the paper arm's order of the fuzzy sums (FLAG_FOLDED, see control_law).
FLAG_JOINTS, FLAG_RULES, FLAG_SETS, FLAG_FOLDED = 4, 5, 6, 7


@njit(cache=True, error_model='numpy')
def out_size(n, rules, sets):
    """Return the size of control_law's ``out``: 9 n + 1 outputs, then its scratch."""
    return 9 * n + 1 + n + rules * n + 2 * sets


@njit(cache=True, error_model='numpy')
def law_offsets(n, rules, sets):
    """Return the start of each of :data:`BUFFER_PARTS` in the buffer, and its end."""
    sizes = (6 * n, 2 * n * n, rules * n, sets, 8, out_size(n, rules, sets),
             (ROBUST_ROWS + n) * n, 7, n * n, n)
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    for i in range(len(sizes)):
        offsets[i + 1] = offsets[i] + sizes[i]
    return offsets


@njit(cache=True, error_model='numpy')
def law_views(buffer, flags):
    """Return the views of :data:`BUFFER_PARTS` into the law's ``buffer`` (flags' sizes)."""
    n, rules, sets = flags[FLAG_JOINTS], flags[FLAG_RULES], flags[FLAG_SETS]
    o = law_offsets(n, rules, sets)
    return (buffer[o[0]:o[1]].reshape((6, n)), buffer[o[1]:o[2]].reshape((n, 2 * n)),
            buffer[o[2]:o[3]].reshape((rules, n)), buffer[o[3]:o[4]], buffer[o[4]:o[5]],
            buffer[o[5]:o[6]], buffer[o[6]:o[7]].reshape((ROBUST_ROWS + n, n)),
            buffer[o[7]:o[8]], buffer[o[8]:o[9]].reshape((n, n)), buffer[o[9]:o[10]])


@njit(cache=True, inline='always', error_model='numpy')
def paper_arm_law(inputs, arm, gains, btp, inertia, bias, theta, centers, flags, scalars, out,
                  robust):
    """
    :func:`control_law` on the paper arm: M and h from ``arm`` at the measured q, qdot.

    ``arm`` is model/arm_kernels.py's parameter row of the controller's nominal
    TwoLinkArm; ``inertia`` and ``bias`` (2 x 2, 2) receive M(q) and C qdot + G.
    """
    store_terms(paper_arm_terms_of(arm, inputs[0], inputs[1], inputs[2], inputs[3], False),
                inertia, bias)                   # scalars: a view costs a reference count
    control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out, robust)


@njit(cache=True, error_model='numpy')
def paper_arm_step(inputs, buffer, flags):
    """:func:`paper_arm_law` on the arrays of one ``buffer`` (one call: TrackingController)."""
    gains, btp, theta, centers, scalars, out, robust, arm, inertia, bias = law_views(buffer,
                                                                                     flags)
    paper_arm_law(inputs, arm, gains, btp, inertia, bias, theta, centers, flags, scalars, out,
                  robust)


@njit(cache=True, error_model='numpy')
def law_step(inputs, buffer, flags, inertia, bias):
    """:func:`control_law` on the arrays of one ``buffer``, M and h given (any arm)."""
    gains, btp, theta, centers, scalars, out, robust, _, _, _ = law_views(buffer, flags)
    control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out, robust)


def warm_up():
    """
    Compile the law (or load it from Numba's cache) on a 2-joint dummy, every variant.

    The first use in a fresh checkout compiles for a few seconds; a launcher calls this
    once before it starts several nodes, so that they load the cached code instead of
    all compiling at once.
    """
    n = 2
    arm = np.array([3.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
    for law, structure, modify in ((LAW_GRADIENT, STRUCTURE_PAPER, 0),
                                   (LAW_LEAKAGE, STRUCTURE_PER_JOINT,
                                    MODIFY_DEAD_ZONE | MODIFY_PROJECTION | MODIFY_SCALING)):
        rules = 25 if structure else 5
        flags = np.array([1, law, structure, modify, n, rules, 5, int(not structure)],
                         dtype=np.int64)
        buffer = np.zeros(law_offsets(n, rules, 5)[-1])
        gains, _, _, centers, scalars, _, robust, arm_row, _, _ = law_views(buffer, flags)
        gains[:] = 1.0
        centers[:] = np.linspace(-1, 1, 5)
        scalars[:] = 1e-3, 1.0, 1e-3, -1.0, 1e4, 0.1, 0.01, 20.0
        robust[ROBUST_BOUND] = np.nan
        arm_row[:] = arm
        paper_arm_step(np.zeros(5 * n), buffer, flags)
        law_step(np.zeros(5 * n), buffer, flags, np.eye(n), np.zeros(n))
        paper_arm_law(np.zeros(5 * n), arm, gains, np.zeros((n, 2 * n)), np.eye(n),
                      np.zeros(n), np.zeros((rules, n)), centers, flags, scalars,
                      np.zeros(out_size(n, rules, 5)), robust)
