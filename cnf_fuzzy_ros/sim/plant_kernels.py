"""
The plant's RK4 compiled once (Numba): the one kernel of the simulated arm's step.

Classical RK4 on the stacked state x = (q, qdot) of Eq. (1) with the friction and
disturbance F of Section 3.1 (errata E2, E3, model/arm_kernels.py) added to the held
torque; plant.rk4 (numpy) is the oracle.  The stages work on one workspace array
(rows :data:`X` ... :data:`BOUNDS`):

* :func:`rk4_begin` and :func:`rk4_stage` chain the stages so that one call lies
  between two accelerations: the URDF arm calls Pinocchio's ABA between them
  (plant.CompiledRk4 and the offline loop), the paper arm
  model/arm_kernels.py's :func:`paper_arm_acceleration` (:func:`paper_arm_rk4`);
* :func:`hold_torque`: ArmPlant.clamp's rule (a non-finite entry becomes 0, the rest
  clamped to the LIMIT row) into the TAU row.
"""

import math

from cnf_fuzzy_ros.model.arm_kernels import (applied_torque, disturbance_wave,
                                             paper_arm_acceleration)
from numba import njit
import numpy as np

#: Rows of the plant's workspace: the state, the four stage rates, the stage state, the
#: applied torque and the stage's tau + F (rows of 2n; torque rows use the first n),
#: F's rows (model/arm_kernels.py's friction_rows: sign b, sign f, d, then w and the
#: joint-1 Coulomb flag), the plant's torque limits and the divergence bounds (|q| max,
#: |qdot| max).
X, K1, XS, TAU, TOTAL, VISCOUS, COULOMB, AMPLITUDE, FREQUENCY = 0, 1, 5, 6, 7, 8, 9, 10, 11
LIMIT, BOUNDS = 12, 13
WORKSPACE_ROWS = 14
#: Statuses of :func:`rk4_stage`, :func:`paper_arm_rk4` and the loops of loop_kernels.
OK, DIVERGED_POSITION, DIVERGED_VELOCITY, NOT_FINITE_TORQUE = 0, 1, 2, 3


@njit(cache=True, inline='always', error_model='numpy')
def rk4_stage_input(work, stage, step, t):
    """
    Stage state x_s = x + step * k_{stage-1} (x itself for stage 0) and its torque.

    Writes x_s to row XS and tau + F(qdot_s, t) to row TOTAL.
    """
    rk4_stage_input_of(work, stage, step, disturbance_wave(work, VISCOUS, t))


@njit(cache=True, inline='always', error_model='numpy')
def rk4_stage_input_of(work, stage, step, wave):
    """:func:`rk4_stage_input` with F's sin(w t) given (``wave``, :func:`stage_waves`)."""
    size = work.shape[1]
    n = size // 2
    for i in range(size):
        work[XS, i] = work[X, i] if stage == 0 else work[X, i] + step * work[K1 + stage - 1, i]
    for i in range(n):
        work[TOTAL, i] = applied_torque(work, VISCOUS, i, wave, work[XS, n + i], work[XS, n],
                                        work[TAU, i])


@njit(cache=True, inline='always', error_model='numpy')
def stage_waves(work, t, h):
    """
    Return F's sin(w t) at an RK4 step's stage times: t, t + h/2 (stages 1, 2), t + h.

    The disturbance is a function of time alone: the batch kernel tabulates it once for
    all its runs (:func:`wave_table`), the single run forms it here, with the same
    operations, so both get the same bits.
    """
    hh = 0.5 * h
    return (disturbance_wave(work, VISCOUS, t), disturbance_wave(work, VISCOUS, t + hh),
            disturbance_wave(work, VISCOUS, t + h))


@njit(cache=True, inline='always', error_model='numpy')
def rk4_stage_rate(work, stage, acceleration):
    """Store the stage's rate k = (qdot_s, qddot_s) in row K1 + stage."""
    n = work.shape[1] // 2
    for i in range(n):
        work[K1 + stage, i] = work[XS, n + i]
        work[K1 + stage, n + i] = acceleration[i]


@njit(cache=True, inline='always', error_model='numpy')
def rk4_combine(work, h6):
    """Advance x by RK4: x + h/6 (k1 + 2 k2 + 2 k3 + k4), in plant.rk4's order."""
    for i in range(work.shape[1]):
        work[X, i] = work[X, i] + h6 * (((work[K1, i] + 2.0 * work[K1 + 1, i])
                                         + 2.0 * work[K1 + 2, i]) + work[K1 + 3, i])


@njit(cache=True, inline='always', error_model='numpy')
def rk4_begin(work, t):
    """Form the first stage's input of an RK4 step from t (x itself; F at time t)."""
    rk4_stage_input(work, 0, 0.0, t)


@njit(cache=True, inline='always', error_model='numpy')
def rk4_stage(work, stage, acceleration, t, h):
    """
    Store stage ``stage``'s rate, then form the next stage's input or (stage 3) advance x.

    The RK4 step of length ``h`` starts at ``t``; stages 1 and 2 are evaluated at
    t + h/2, stage 3 at t + h (plant.rk4's order).  Returns OK, or after stage 3 the
    divergence check of the new x against the BOUNDS row (ArmPlant.check_bounds' rule,
    which also catches NaN): DIVERGED_POSITION or DIVERGED_VELOCITY.
    """
    wave = 0.0
    if stage < 3:                                      # F at the next stage's time
        wave = disturbance_wave(work, VISCOUS, t + (0.5 * h if stage < 2 else h))
    return rk4_stage_of(work, stage, acceleration, h, wave)


@njit(cache=True, inline='always', error_model='numpy')
def rk4_stage_of(work, stage, acceleration, h, wave):
    """:func:`rk4_stage` with F's sin(w t) at the next stage's time given (unused at 3)."""
    rk4_stage_rate(work, stage, acceleration)
    if stage < 2:
        rk4_stage_input_of(work, stage + 1, 0.5 * h, wave)
        return OK
    if stage == 2:
        rk4_stage_input_of(work, 3, h, wave)
        return OK
    rk4_combine(work, h / 6.0)
    n = work.shape[1] // 2
    position, velocity = work[BOUNDS, 0], work[BOUNDS, 1]
    for i in range(n):
        if not -position <= work[X, i] <= position:
            return DIVERGED_POSITION
    for i in range(n):
        if not -velocity <= work[X, n + i] <= velocity:
            return DIVERGED_VELOCITY
    return OK


@njit(cache=True, inline='always', error_model='numpy')
def hold_torque(work, out, first, n):
    """Clamp tau = out[first:first + n] to the LIMIT row into the TAU row; NaN, inf -> 0."""
    for i in range(n):
        value = out[first + i]
        limit = work[LIMIT, i]
        if not -math.inf < value < math.inf:
            value = 0.0
        elif value > limit:
            value = limit
        elif value < -limit:
            value = -limit
        work[TAU, i] = value


@njit(cache=True, inline='always', error_model='numpy')
def paper_arm_rk4(work, arm, start, h, substeps, acceleration):
    """
    Run ``substeps`` RK4 steps of ``h`` from ``start`` on the paper arm, TAU held.

    ``arm`` is the plant's parameter row (model/arm_kernels.py's arm_row);
    ``acceleration`` (2) is scratch.  Returns the last step's status.
    """
    status = OK
    for i in range(substeps):
        wave, wave_half, wave_end = stage_waves(work, start + i * h, h)
        status = paper_arm_rk4_step(work, arm, h, acceleration, wave, wave_half, wave_end)
    return status


@njit(cache=True, inline='always', error_model='numpy')
def paper_arm_rk4_step(work, arm, h, acceleration, wave, wave_half, wave_end):
    """
    One RK4 step of ``h`` on the paper arm, TAU held, F's sin(w t) of :func:`stage_waves`.

    The stages of :func:`rk4_begin` and :func:`rk4_stage_of` (plant.rk4's order), with
    the disturbance's sine given instead of formed.  Returns the step's status.
    """
    rk4_stage_input_of(work, 0, 0.0, wave)
    status = OK
    for stage in range(4):
        acceleration[0], acceleration[1] = paper_arm_acceleration(
            arm, work[XS, 0], work[XS, 1], work[XS, 2], work[XS, 3], work[TOTAL, 0],
            work[TOTAL, 1])
        status = rk4_stage_of(work, stage, acceleration, h,
                              wave_half if stage < 2 else wave_end)
    return status


@njit(cache=True, error_model='numpy')
def wave_table(work, ticks, period_ns, h, substeps, times):
    """
    Tabulate F's sine for ``ticks`` ticks of a run on the plant clock (one batch's runs).

    Row k: sin(w times[k]) (the metrics' tau + F), then per substep i the three values of
    :func:`stage_waves` at t = k period_ns / 1e9 + i h, the start the loops form.
    """
    table = np.empty((ticks, 1 + 3 * substeps))
    time_ns = 0
    for k in range(ticks):
        start = time_ns / 1e9
        table[k, 0] = disturbance_wave(work, VISCOUS, times[k])
        for i in range(substeps):
            table[k, 1 + 3 * i], table[k, 2 + 3 * i], table[k, 3 + 3 * i] = stage_waves(
                work, start + i * h, h)
        time_ns += period_ns
    return table


def workspace(n_joints, friction):
    """Return a zero workspace for ``n_joints`` with F's rows (friction_rows) set."""
    work = np.zeros((WORKSPACE_ROWS, 2 * n_joints))
    work[VISCOUS:FREQUENCY + 1] = friction
    return work
