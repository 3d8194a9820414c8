"""
Compiled (Numba) kernels of the n-joint control law and of the URDF plant's RK4 stages.

For a 6-joint arm a tick of the law is some fifty small-array operations and one of the
plant about as many; each costs about a microsecond of interpreter and dispatch time,
whatever n, so the arithmetic between the Pinocchio calls runs here as loops compiled
once (``cache=True``: later processes load the machine code).  Pinocchio still computes
M, C qdot + G and the ABA; these kernels do only what lies between its calls.

* :func:`control_law`: Eq. (2) / (5) with the fuzzy term of Eq. (4) and the adaptive laws
  Eq. (9) / (10) (sign per errata E4), for ``fuzzy.structure`` paper (E7) or per_joint
  (E12), given M(q) and C qdot + G.  The oracle is controllers.equation_step, built
  from the array functions of cnf_law and fuzzy.
* :func:`rk4_stage_input` / :func:`rk4_stage_rate` / :func:`rk4_combine`: the classical
  RK4 of plant.rk4 on the stacked state x = (q, qdot) with the friction and disturbance
  of Section 3.1 (errata E2, E3) added to the torque; plant.rk4 is their oracle.
  :func:`rk4_begin` and :func:`rk4_stage` chain them so that one call lies between two
  ABA calls (plant.CompiledRk4 and the offline loop).
* :func:`offline_tick`: the offline loop's work between Pinocchio's calls at one tick:
  the law, the tick's row of the log, the plant's clamp and the first RK4 stage
  (sim/simulation.py; the oracle is the loop of TrackingController.step and
  ArmPlant.step, which a test matches bit for bit).

Imported only for an arm other than the paper's: the closed-form arm never needs Numba.
"""

import math

from numba import njit
import numpy as np

#: Rows of the plant's workspace: the state, the four stage rates, the stage state, the
#: applied torque and the friction coefficients (rows of 2n; torque rows use the first n),
#: the plant's torque limits, the divergence bounds (|q| max, |qdot| max) and, in
#: FREQUENCY[0], the disturbance's w [rad/s].
X, K1, XS, TAU, TOTAL, VISCOUS, COULOMB, AMPLITUDE = 0, 1, 5, 6, 7, 8, 9, 10
LIMIT, BOUNDS, FREQUENCY = 11, 12, 13
WORKSPACE_ROWS = 14
#: Flags of control_law.
LAW_NONE, LAW_GRADIENT, LAW_LEAKAGE = 0, 1, 2
STRUCTURE_PAPER, STRUCTURE_PER_JOINT = 0, 1


@njit(cache=True)
def _sign(value):
    # np.sign: 0 at 0 (an arm at rest feels no Coulomb friction), NaN stays NaN
    if value > 0.0:
        return 1.0
    if value < 0.0:
        return -1.0
    return value


@njit(cache=True)
def rk4_stage_input(work, stage, step, disturbance):
    """
    Stage state x_s = x + step * k_{stage-1} (x itself for stage 0) and its torque.

    Writes x_s to row XS and tau + F(qdot_s, t_s) to row TOTAL, with
    F = sign (b qdot + f sgn(qdot)) + d sin(w t_s): ``disturbance`` is sin(w t_s) and the
    sign is folded into the VISCOUS and COULOMB rows.
    """
    size = work.shape[1]
    n = size // 2
    for i in range(size):
        work[XS, i] = work[X, i] if stage == 0 else work[X, i] + step * work[K1 + stage - 1, i]
    for i in range(n):
        rate = work[XS, n + i]
        work[TOTAL, i] = work[TAU, i] + ((work[VISCOUS, i] * rate
                                          + work[COULOMB, i] * _sign(rate))
                                         + work[AMPLITUDE, i] * disturbance)


@njit(cache=True)
def rk4_stage_rate(work, stage, acceleration):
    """Store the stage's rate k = (qdot_s, qddot_s) in row K1 + stage."""
    n = work.shape[1] // 2
    for i in range(n):
        work[K1 + stage, i] = work[XS, n + i]
        work[K1 + stage, n + i] = acceleration[i]


@njit(cache=True)
def rk4_combine(work, h6):
    """Advance x by RK4: x + h/6 (k1 + 2 k2 + 2 k3 + k4), in plant.rk4's order."""
    for i in range(work.shape[1]):
        work[X, i] = work[X, i] + h6 * (((work[K1, i] + 2.0 * work[K1 + 1, i])
                                         + 2.0 * work[K1 + 2, i]) + work[K1 + 3, i])


@njit(cache=True)
def rk4_begin(work, t):
    """Form the first stage's input of an RK4 step from t (x itself; F at time t)."""
    rk4_stage_input(work, 0, 0.0, math.sin(work[FREQUENCY, 0] * t))


@njit(cache=True)
def rk4_stage(work, stage, acceleration, t, h):
    """
    Store stage ``stage``'s rate, then form the next stage's input or (stage 3) advance x.

    The RK4 step of length ``h`` starts at ``t``; stages 1 and 2 are evaluated at
    t + h/2, stage 3 at t + h (plant.rk4's order).  Returns 0, or after stage 3 the
    divergence check of the new x against the BOUNDS row (ArmPlant.step's rule, which
    also catches NaN): 1 for a position, 2 for a velocity out of bounds.
    """
    rk4_stage_rate(work, stage, acceleration)
    hh = 0.5 * h
    if stage < 2:
        rk4_stage_input(work, stage + 1, hh, math.sin(work[FREQUENCY, 0] * (t + hh)))
        return 0
    if stage == 2:
        rk4_stage_input(work, 3, h, math.sin(work[FREQUENCY, 0] * (t + h)))
        return 0
    rk4_combine(work, h / 6.0)
    n = work.shape[1] // 2
    position, velocity = work[BOUNDS, 0], work[BOUNDS, 1]
    for i in range(n):
        if not -position <= work[X, i] <= position:
            return 1
    for i in range(n):
        if not -velocity <= work[X, n + i] <= velocity:
            return 2
    return 0


@njit(cache=True)
def _memberships(value, centers, inv, p):
    # one input's sets, normalised: softmax of (2 c y - c^2) / s^2 (E7's Gaussian up to
    # the -y^2 / s^2 every set shares), largest log subtracted so it never underflows
    top = -np.inf
    for k in range(centers.shape[0]):
        p[k] = 2.0 * centers[k] * inv * value - centers[k] * centers[k] * inv
        top = max(top, p[k])
    total = 0.0
    for k in range(centers.shape[0]):
        p[k] = math.exp(p[k] - top)
        total += p[k]
    for k in range(centers.shape[0]):
        p[k] /= total


@njit(cache=True)
def control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out):
    """
    One tick of the n-joint law; returns nothing, writes ``theta`` and ``out`` in place.

    ``inputs`` = (q, qdot, q_d, qdot_d, qddot_d), 5n; ``gains`` rows kp, kv, rho
    amplitude, rho decay, sat_h limit h, torque limit (6 x n); ``btp`` = B^T P (n x 2n);
    ``inertia`` M(q), ``bias`` C qdot + G; ``theta`` (rules x n); ``centers`` the m fuzzy
    centres; ``flags`` = (cnf terms 0/1, law LAW_*, structure STRUCTURE_*); ``scalars`` =
    (dt, gamma, leakage k1, leakage sign, theta_max, width).  ``out`` (9 n + 1) receives
    e, edot (2n), v, fhat, M fhat, rho, sat_h flags, tau, torque-limit flags (n each)
    and ||theta||_F.  A non-finite torque is left in ``out`` for the caller to refuse.
    """
    n = bias.shape[0]
    dt, gamma, k1, leak_sign, theta_max, width = (scalars[0], scalars[1], scalars[2],
                                                  scalars[3], scalars[4], scalars[5])
    x = out[0:2 * n]
    for i in range(2 * n):                                       # x = [e; edot]
        x[i] = inputs[i] - inputs[2 * n + i]
    v = out[2 * n:3 * n]
    for i in range(n):                                           # v = B^T P x
        total = 0.0
        for j in range(2 * n):
            total += btp[i, j] * x[j]
        v[i] = total
    u = np.empty(n)
    rho = out[5 * n:6 * n]
    accel_sat = out[6 * n:7 * n]
    for i in range(n):                                           # Eq. (2) / (5), E13
        edot = x[n + i]
        u[i] = (inputs[4 * n + i] - gains[1, i] * edot) - gains[0, i] * x[i]
        rho[i] = 0.0
        accel_sat[i] = 0.0
        if flags[0]:
            rho[i] = gains[2, i] * math.exp(-gains[3, i] * abs(edot))
            u[i] -= rho[i] * v[i]
            h = gains[4, i]
            if u[i] > h:
                u[i], accel_sat[i] = h, 1.0
            elif u[i] < -h:
                u[i], accel_sat[i] = -h, 1.0
    fhat = out[3 * n:4 * n]
    compensation = out[4 * n:5 * n]
    for i in range(n):
        fhat[i] = 0.0
        compensation[i] = 0.0
    law = flags[1]
    if law != LAW_NONE:
        rules = theta.shape[0]
        sets = centers.shape[0]
        inv = 1.0 / (width * width)
        gain = gamma * dt
        xi = np.empty((rules, n))
        if flags[2] == STRUCTURE_PAPER:                          # Eq. (4), E7: xi of sum(x)
            s1 = 0.0
            for j in range(2 * n):
                s1 += x[j]
            logs = np.empty(sets)
            for k in range(sets):
                logs[k] = 2.0 * centers[k] * inv * s1 - 2 * n * centers[k] * centers[k] * inv
            top = logs.max()
            total = 0.0
            for k in range(sets):
                logs[k] = math.exp(logs[k] - top)
                total += logs[k]
            for k in range(sets):
                for i in range(n):
                    xi[k, i] = logs[k] / total
        else:                                                    # E12: own rules per joint
            pe = np.empty(sets)
            pr = np.empty(sets)
            for i in range(n):
                _memberships(x[i], centers, inv, pe)
                _memberships(x[n + i], centers, inv, pr)
                for j in range(sets):
                    for k in range(sets):
                        xi[j * sets + k, i] = pe[j] * pr[k]
        keep = 1.0
        if law == LAW_LEAKAGE:                                   # Eq. (10), sign per E4
            norm_x = 0.0
            for j in range(2 * n):
                norm_x += x[j] * x[j]
            keep += leak_sign * dt * k1 * gamma * math.sqrt(norm_x)
        for i in range(n):
            total = 0.0
            for r in range(rules):
                total += theta[r, i] * xi[r, i]
            fhat[i] = total                                      # fhat = theta^T xi
        squares = 0.0
        for r in range(rules):                                   # Eq. (9) / (10), Euler
            for i in range(n):
                theta[r, i] = keep * theta[r, i] + gain * xi[r, i] * v[i]
                squares += theta[r, i] * theta[r, i]
        if not math.sqrt(squares) <= theta_max:                  # E14 bound; NaN -> 0
            squares = 0.0
            for r in range(rules):
                for i in range(n):
                    t = theta[r, i]
                    t = 0.0 if t != t else min(theta_max, max(-theta_max, t))
                    theta[r, i] = t
                    squares += t * t
        out[9 * n] = math.sqrt(squares)
        for i in range(n):
            u[i] -= fhat[i]
        for i in range(n):
            total = 0.0
            for j in range(n):
                total += inertia[i, j] * fhat[j]
            compensation[i] = total
    else:
        out[9 * n] = 0.0
    tau = out[7 * n:8 * n]
    torque_sat = out[8 * n:9 * n]
    for i in range(n):                                           # tau = sat[M u + C qdot + G]
        total = 0.0
        for j in range(n):
            total += inertia[i, j] * u[j]
        total += bias[i]
        limit = gains[5, i]
        torque_sat[i] = 0.0
        if total > limit:
            total, torque_sat[i] = limit, 1.0
        elif total < -limit:
            total, torque_sat[i] = -limit, 1.0
        tau[i] = total


@njit(cache=True)
def offline_tick(k, start, work, crba_m, bias, reference, log, gains, btp, theta, centers,
                 flags, scalars, out):
    """
    Tick ``k`` of the offline n-joint loop between Pinocchio's calls; returns 0 or 1.

    ``work`` is the plant's workspace (its X row the state at tick k), ``crba_m`` crba's
    M (its upper triangle mirrored, as UrdfArm.inertia does), ``bias`` nonLinearEffects'
    C qdot + G, ``reference`` one row per tick (t_k, q_d, qdot_d, qddot_d); the law's
    arrays are TrackingController's (``scalars[0]`` = dt).  Runs :func:`control_law`;
    a non-finite torque returns 1 with nothing logged (the caller raises, as
    TrackingController.step does).  Otherwise writes row k of ``log`` in
    simulation.build_series' layout (t, q, qdot, q_d, qdot_d, tau, M fhat,
    ||theta||, rho, sat_h flags, torque flags), clamps tau to the LIMIT row into TAU
    (ArmPlant.clamp: a non-finite entry becomes 0) and forms the first RK4 stage's
    input at the plant time ``start`` (:func:`rk4_begin`).
    """
    n = bias.shape[0]
    inputs = np.empty(5 * n)
    for i in range(2 * n):
        inputs[i] = work[X, i]
    for i in range(3 * n):
        inputs[2 * n + i] = reference[k, 1 + i]
    inertia = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            inertia[i, j] = crba_m[j, i] if i > j else crba_m[i, j]
    control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out)
    total = 0.0
    for i in range(n):
        total += out[7 * n + i]
    if not math.isfinite(total):
        return 1
    row = log[k]
    row[0] = reference[k, 0]
    for i in range(4 * n):                       # q, qdot, then q_d, qdot_d
        row[1 + i] = inputs[i]
    for i in range(n):
        row[1 + 4 * n + i] = out[7 * n + i]      # tau
        row[1 + 5 * n + i] = out[4 * n + i]      # M fhat
        row[2 + 6 * n + i] = out[5 * n + i]      # rho
        row[2 + 7 * n + i] = out[6 * n + i]      # sat_h flags
        row[2 + 8 * n + i] = out[8 * n + i]      # torque-limit flags
    row[1 + 6 * n] = out[9 * n]
    for i in range(n):
        tau = out[7 * n + i]
        limit = work[LIMIT, i]
        if not -math.inf < tau < math.inf:
            tau = 0.0
        elif tau > limit:
            tau = limit
        elif tau < -limit:
            tau = -limit
        work[TAU, i] = tau
    rk4_begin(work, start)
    return 0


def warm_up():
    """
    Compile every kernel now (or load it from Numba's cache), on a 2-joint dummy.

    The first use in a fresh checkout compiles for a few seconds; a launcher calls this
    once before it starts several nodes, so that they load the cached code instead of
    all compiling at once.
    """
    n = 2
    work = np.zeros((WORKSPACE_ROWS, 2 * n))
    rk4_stage_input(work, 1, 0.5, 0.0)
    rk4_stage_rate(work, 1, np.zeros(n))
    rk4_combine(work, 1.0)
    rk4_begin(work, 0.5)
    rk4_stage(work, 3, np.zeros(n), 0.0, 1.0)
    for law, structure in ((LAW_GRADIENT, STRUCTURE_PAPER), (LAW_LEAKAGE, STRUCTURE_PER_JOINT)):
        control_law(np.zeros(5 * n), np.ones((6, n)), np.zeros((n, 2 * n)), np.eye(n),
                    np.zeros(n), np.zeros((25 if structure else 5, n)), np.linspace(-1, 1, 5),
                    np.array([1, law, structure], dtype=np.int64),
                    np.array([1e-3, 1.0, 1e-3, -1.0, 1e4, 0.1]), np.zeros(9 * n + 1))
    offline_tick(0, 0.0, work, np.eye(n), np.zeros(n), np.zeros((1, 3 * n + 1)),
                 np.zeros((1, 9 * n + 2)), np.ones((6, n)), np.zeros((n, 2 * n)),
                 np.zeros((5, n)), np.linspace(-1, 1, 5),
                 np.array([1, LAW_GRADIENT, STRUCTURE_PAPER], dtype=np.int64),
                 np.array([1e-3, 1.0, 1e-3, -1.0, 1e4, 0.1]), np.zeros(9 * n + 1))
