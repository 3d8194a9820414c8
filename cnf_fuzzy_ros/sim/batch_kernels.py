"""
The paper arm's closed loop for many runs at once, compiled with Numba (``prange``).

One run is exactly what sim.simulation runs on the paper arm: each tick calls the same
compiled functions as the single run (sim/loop_kernels.py's paper_arm_control, the law
of control/joint_space_kernels.py on model/arm_kernels.py's M and C qdot + G, then
paper_arm_plant, the plant's RK4 of sim/plant_kernels.py), so the trajectories agree
bit for bit; only the metrics are formed another way, and the disturbance's sin(w t),
a function of time alone, is tabulated once for all runs (plant_kernels.wave_table, the
same operations as the single run's).  Nothing per tick is stored but
the controller's ||theta|| (the metrics need its value at half the run, which a
diverged run only knows at its end): the metrics of evaluation.metrics.compute_metrics
are accumulated as streaming sums (:data:`ACC_FIELDS`) and finished by
sim.batch_simulation.
"""

from cnf_fuzzy_ros.control.joint_space_kernels import out_size
from cnf_fuzzy_ros.model.arm_kernels import applied_torque
from cnf_fuzzy_ros.sim.borrowed_views import borrowed
from cnf_fuzzy_ros.sim.loop_kernels import (borrowed_tick_arrays, check_paper_arm_sizes,
                                            INPUTS, JOINTS, paper_arm_control)
from cnf_fuzzy_ros.sim.plant_kernels import (DIVERGED_POSITION, DIVERGED_VELOCITY, FREQUENCY,
                                             hold_torque, NOT_FINITE_TORQUE, OK,
                                             paper_arm_rk4_step, VISCOUS, wave_table, X)
from numba import njit, prange
import numpy as np

__all__ = ['OK', 'DIVERGED_POSITION', 'DIVERGED_VELOCITY', 'NOT_FINITE_TORQUE', 'FREQUENCY',
           'ACC_FIELDS', 'A', 'M_FIELDS', 'run_paper_arm', 'wave_table']

#: Per-run metric parameters (columns of ``metric``).
M_FIELDS = ('metric_lim1', 'metric_lim2', 'error_window_start', 'settling_band',
            'torque_start_window')
#: Per-joint accumulators (``acc[run, joint, k]``).
ACC_FIELDS = ('sum_e2', 'iae', 'max_late', 'sum_e2_late', 'overshoot', 'crossed',
              'last_outside', 'tv', 'limit_count', 'accel_count', 'sum_comp2',
              'limit_count_start')
A = {name: i for i, name in enumerate(ACC_FIELDS)}
(SUM_E2, IAE, MAX_LATE, SUM_E2_LATE, OVERSHOOT, CROSSED, LAST_OUTSIDE, TV, LIMIT_COUNT,
 ACCEL_COUNT, SUM_COMP2, LIMIT_COUNT_START) = range(len(ACC_FIELDS))
#: Rows of _accumulate's ``tails`` (indexed, not viewed: a view costs a reference count).
SIDE, NEG_TAIL, POS_TAIL, NEG_SEEN, POS_SEEN = range(5)
TAIL_ROWS = 5


@njit(cache=True, inline='always', error_model='numpy')
def _accumulate(k, times, wave, work, reference, out, metric, acc, tails, previous):
    """
    Add tick k's logged row to the streaming sums of evaluation.metrics.compute_metrics.

    ``tails`` (5, 2): the overshoot state per joint (side of the first |e| > 1e-12, and
    before it the largest excursion to either side after the first sample on that
    side); ``previous`` (2, 2): the last tick's tau and |e|.
    """
    tk = times[k]
    for j in range(2):
        e = work[X, j] - reference[k, 1 + j]
        tau = out[14 + j]
        abs_e = abs(e)
        acc[j, SUM_E2] += e * e
        if k > 0:
            acc[j, IAE] += previous[1, j] * (tk - times[k - 1])
            acc[j, TV] += abs(tau - previous[0, j])
        if tk >= metric[2]:
            acc[j, MAX_LATE] = max(acc[j, MAX_LATE], abs_e)
            acc[j, SUM_E2_LATE] += e * e
        elif tails[SIDE, j] == 0.0:
            if abs_e > 1e-12:
                tails[SIDE, j] = 1.0 if e > 0.0 else -1.0
                tail = tails[NEG_TAIL, j] if tails[SIDE, j] > 0.0 else tails[POS_TAIL, j]
                seen = tails[NEG_SEEN, j] if tails[SIDE, j] > 0.0 else tails[POS_SEEN, j]
                if seen > 0.0:
                    acc[j, CROSSED] = 1.0
                    acc[j, OVERSHOOT] = max(tail, -tails[SIDE, j] * e)
            else:
                if e < 0.0:
                    tails[NEG_SEEN, j] = 1.0
                if tails[NEG_SEEN, j] > 0.0:
                    tails[NEG_TAIL, j] = max(tails[NEG_TAIL, j], -e)
                if e > 0.0:
                    tails[POS_SEEN, j] = 1.0
                if tails[POS_SEEN, j] > 0.0:
                    tails[POS_TAIL, j] = max(tails[POS_TAIL, j], e)
        else:
            if acc[j, CROSSED] == 0.0 and tails[SIDE, j] * e < 0.0:
                acc[j, CROSSED] = 1.0
                acc[j, OVERSHOOT] = -tails[SIDE, j] * e
            elif acc[j, CROSSED] > 0.0:
                acc[j, OVERSHOOT] = max(acc[j, OVERSHOOT], -tails[SIDE, j] * e)
        if abs_e > metric[3]:
            acc[j, LAST_OUTSIDE] = k
        if abs(tau) >= metric[j] * (1.0 - 1e-12):
            acc[j, LIMIT_COUNT] += 1.0
            if tk - times[0] < metric[4]:
                acc[j, LIMIT_COUNT_START] += 1.0
        if out[12 + j] > 0.5:
            acc[j, ACCEL_COUNT] += 1.0
        comp_error = applied_torque(work, VISCOUS, j, wave, work[X, 2 + j], work[X, 2], 0.0) \
            - out[8 + j]
        acc[j, SUM_COMP2] += comp_error * comp_error
        previous[0, j] = tau
        previous[1, j] = abs_e


@njit(cache=True, error_model='numpy')
def _run(work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta, centers, flags,
         scalars, out, robust, substeps, times, waves, period_ns, metric, acc, theta_series,
         logged, inputs, inertia, bias, acceleration, tails, previous):
    """
    Run one closed loop; returns (status, rows logged, plant time_ns at the end).

    The last six arrays are the tick's scratch (the law's inputs, M, h, the plant's
    acceleration, _accumulate's tails and previous), allocated by the caller: every
    array here is used through a borrowed view (sim/borrowed_views.py), which the
    caller's arrays outlive, so the inlined tick counts no references, and with the
    paper arm's sizes of sim/loop_kernels.py (checked by run_paper_arm).
    """
    (work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta, centers, flags, scalars,
     out, robust, inputs, inertia, bias, acceleration) = borrowed_tick_arrays(
        work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta, centers, flags,
        scalars, out, robust, inputs, inertia, bias, acceleration)
    times, waves, metric, acc, theta_series, logged, tails, previous = (
        borrowed(times), borrowed(waves), borrowed(metric), borrowed(acc),
        borrowed(theta_series), borrowed(logged), borrowed(tails), borrowed(previous))
    n = JOINTS
    for j in range(n):                     # _accumulate's overshoot state and last tick
        tails[SIDE, j] = tails[NEG_SEEN, j] = tails[POS_SEEN, j] = 0.0
        tails[NEG_TAIL, j] = tails[POS_TAIL, j] = -np.inf
        previous[0, j] = previous[1, j] = 0.0
    h = scalars[0] / substeps
    time_ns = 0
    status = OK
    rows = 0
    for k in range(times.shape[0]):
        if not paper_arm_control(k, work, ctrl_arm, reference, noise, inputs, inertia, bias,
                                 gains, btp, theta, centers, flags, scalars, out, robust):
            status = NOT_FINITE_TORQUE
            break
        theta_series[k] = out[9 * n] if flags[1] != 0 else 0.0
        rows = k + 1
        for i in range(2 * n):
            logged[i] = work[X, i]
        _accumulate(k, times, waves[k, 0], work, reference, out, metric, acc, tails,
                    previous)
        hold_torque(work, out, 14, n)               # loop_kernels.paper_arm_plant, F tabulated
        for i in range(substeps):
            status = paper_arm_rk4_step(work, plant_arm, h, acceleration, waves[k, 1 + 3 * i],
                                        waves[k, 2 + 3 * i], waves[k, 3 + 3 * i])
        time_ns += period_ns
        if status != OK:
            break
    if rows > 0:    # the last row's dt, as np.diff(t, append=t[-1] + (t[-1] - t[-2]))
        last = times[rows - 1]
        last_dt = (last + (last - times[rows - 2])) - last if rows > 1 else 0.0
        for j in range(n):
            acc[j, IAE] += previous[1, j] * last_dt
    return status, rows, time_ns


@njit(cache=True, parallel=True, error_model='numpy')
def run_paper_arm(work, ctrl_arm, plant_arm, refs, noise, gains, btp, theta, centers, flags,
                  scalars, robust, indices, times, waves, period_ns, metric, acc,
                  theta_series, status, rows, time_ns, logged):
    """
    Run every run r of the stacked arrays (axis 0), in parallel.

    Per run: ``work`` the plant's workspace (plant_kernels; X its initial state),
    ``ctrl_arm`` / ``plant_arm`` the parameter rows, the law's arrays as
    TrackingController.compiled_law gives them (``theta`` and ``robust`` updated in
    place), ``indices`` (substeps, reference index, noise index or -1, wave table
    index) and ``metric`` (:data:`M_FIELDS`).  ``refs`` (references, ticks, 7) are
    reference tables (t_k, q_d, qdot_d, qddot_d), ``noise`` (noisy runs, ticks, 4) the
    measurement noise added to q, qdot, ``times`` the tick times, ``waves`` (tables,
    ticks, 1 + 3 substeps) the disturbance's sines of plant_kernels.wave_table, and
    ``period_ns`` the period in integer nanoseconds (the plant's clock).  Writes ``acc``
    (runs, 2, :data:`ACC_FIELDS`), ``theta_series`` (runs, ticks) and per run ``status``,
    ``rows`` (ticks logged), ``time_ns`` and ``logged`` (q, qdot of the last row logged).
    """
    check_paper_arm_sizes(work, ctrl_arm, plant_arm, refs, noise, gains, btp, theta, robust)
    for r in prange(work.shape[0]):
        for j in range(2):
            for m in range(acc.shape[2]):
                acc[r, j, m] = 0.0
            acc[r, j, LAST_OUTSIDE] = -1.0
            acc[r, j, MAX_LATE] = -np.inf
        noisy = noise[indices[r, 2]] if indices[r, 2] >= 0 else np.zeros((0, 4))
        out = np.zeros(out_size(2, theta.shape[1], centers.shape[1]))
        s, n, t = _run(work[r], ctrl_arm[r], plant_arm[r], refs[indices[r, 1]], noisy, gains[r],
                       btp[r], theta[r], centers[r], flags[r], scalars[r], out, robust[r],
                       indices[r, 0], times, waves[indices[r, 3]], period_ns, metric[r],
                       acc[r], theta_series[r], logged[r], np.empty(INPUTS),
                       np.empty((JOINTS, JOINTS)), np.empty(JOINTS), np.empty(JOINTS),
                       np.empty((TAIL_ROWS, JOINTS)), np.empty((2, JOINTS)))
        status[r] = s
        rows[r] = n
        time_ns[r] = t
