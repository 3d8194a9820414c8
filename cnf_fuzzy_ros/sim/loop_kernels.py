"""
The closed loop's tick compiled once (Numba), shared by the single run and the batch.

One control tick k: the controller measures the plant's state (plus row k of the
measurement noise, model/model_error.py's NoisyMeasurement) and the reference at t_k,
runs the law (control/joint_space_kernels.py), and the plant holds the clamped torque
over the period while RK4 integrates (sim/plant_kernels.py).  The same functions in
the same order serve

* :func:`run_paper_arm`: one offline run on the paper arm (sim/simulation.py), every
  tick's row logged in simulation.build_series' layout;
* sim/batch_kernels.py: many runs in parallel, the metrics summed per tick;
* :func:`offline_tick`: the URDF arm's offline loop between Pinocchio's calls.

so that a batch entry equals its single run bit for bit before the metrics (a test
checks that to 1e-12), and the ROS controller's step (TrackingController.step) is the
same law.
"""

import math

from cnf_fuzzy_ros.control.adaptation_kernels import ROBUST_ROWS
from cnf_fuzzy_ros.control.joint_space_kernels import control_law, paper_arm_law
from cnf_fuzzy_ros.model.arm_kernels import ARM_FIELDS
from cnf_fuzzy_ros.sim.borrowed_views import borrowed, borrowed_shaped
from cnf_fuzzy_ros.sim.plant_kernels import (hold_torque, NOT_FINITE_TORQUE, OK, paper_arm_rk4,
                                             rk4_begin, WORKSPACE_ROWS, X)
from numba import njit
import numpy as np

#: The paper arm's sizes, which the paper-arm loops promise Numba through
#: borrowed_shaped views (sim/borrowed_views.py): every per-joint loop of the inlined
#: tick then has a constant trip count, unrolled (the batch's kernel alone: about 20 %
#: less time, commit 86a2586).  :func:`check_paper_arm_sizes`
#: refuses arrays of other sizes before a loop starts.
JOINTS = 2
STATE = 2 * JOINTS                     # q, qdot: the workspace's columns, the noise's
ARM_ROW = len(ARM_FIELDS)              # model/arm_kernels.py's arm_row
REFERENCE_COLUMNS = 1 + 3 * JOINTS     # t, q_d, qdot_d, qddot_d
GAIN_ROWS = 6                          # control_law's gains
ROBUST = ROBUST_ROWS + JOINTS          # control_law's robust rows
INPUTS = 5 * JOINTS                    # control_law's inputs


@njit(cache=True, error_model='numpy')
def check_paper_arm_sizes(work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta,
                          robust):
    """
    Raise ValueError unless the last axes of the arrays are the paper arm's sizes.

    The arrays of :func:`run_paper_arm`, or their stacks over runs (one more leading
    axis, as sim/batch_kernels.py's run_paper_arm takes them).
    """
    w, g, b, r = work.shape, gains.shape, btp.shape, robust.shape
    if not (w[-2] == WORKSPACE_ROWS and w[-1] == STATE and ctrl_arm.shape[-1] == ARM_ROW
            and plant_arm.shape[-1] == ARM_ROW
            and reference.shape[-1] == REFERENCE_COLUMNS and noise.shape[-1] == STATE
            and g[-2] == GAIN_ROWS and g[-1] == JOINTS and b[-2] == JOINTS and b[-1] == STATE
            and theta.shape[-1] == JOINTS and r[-2] == ROBUST and r[-1] == JOINTS):
        raise ValueError("the paper-arm loop takes arrays of the paper arm's sizes (rule: "
                         'sim/loop_kernels.py JOINTS, STATE, ARM_ROW, ...)')


@njit(cache=True, inline='always', error_model='numpy')
def borrowed_tick_arrays(work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta,
                         centers, flags, scalars, out, robust, inputs, inertia, bias,
                         acceleration):
    """
    Return the tick's arrays as borrowed views (sim/borrowed_views.py), in this order.

    With the paper arm's sizes where they are fixed (:data:`JOINTS` ...; the loops check
    them first with :func:`check_paper_arm_sizes`), so that the inlined tick counts no
    references and its per-joint loops have constant trip counts.  For the paper-arm
    loops' own arguments only: the views must not outlive the call that borrows them.
    """
    return (borrowed_shaped(work, (WORKSPACE_ROWS, STATE)), borrowed_shaped(ctrl_arm, (ARM_ROW,)),
            borrowed_shaped(plant_arm, (ARM_ROW,)),
            borrowed_shaped(reference, (-1, REFERENCE_COLUMNS)),
            borrowed_shaped(noise, (-1, STATE)), borrowed_shaped(gains, (GAIN_ROWS, JOINTS)),
            borrowed_shaped(btp, (JOINTS, STATE)), borrowed_shaped(theta, (-1, JOINTS)),
            borrowed(centers), borrowed(flags), borrowed(scalars), borrowed(out),
            borrowed_shaped(robust, (ROBUST, JOINTS)), borrowed_shaped(inputs, (INPUTS,)),
            borrowed_shaped(inertia, (JOINTS, JOINTS)), borrowed_shaped(bias, (JOINTS,)),
            borrowed_shaped(acceleration, (JOINTS,)))


@njit(cache=True, inline='always', error_model='numpy')
def measure(k, work, reference, noise, inputs):
    """Fill the law's ``inputs`` (q, qdot measured, then row k's q_d, qdot_d, qddot_d)."""
    size = work.shape[1]
    noisy = noise.shape[0] > 0
    for i in range(size):
        inputs[i] = work[X, i] + noise[k, i] if noisy else work[X, i]
    for i in range(inputs.shape[0] - size):
        inputs[size + i] = reference[k, 1 + i]


@njit(cache=True, inline='always', error_model='numpy')
def torque_is_finite(out, n):
    """Return True if the law's torque (``out`` after control_law) is finite."""
    total = 0.0
    for i in range(n):
        total += out[7 * n + i]
    return math.isfinite(total)


@njit(cache=True, inline='always', error_model='numpy')
def log_row(row, time, work, reference_row, out, n):
    """
    Write one tick's row in simulation.build_series' layout.

    (t, q, qdot (the plant's, not the measured), q_d, qdot_d, tau, M fhat, ||theta||,
    rho, sat_h flags, torque-limit flags), from the workspace before the plant's step
    and the law's ``out``.
    """
    row[0] = time
    for i in range(2 * n):
        row[1 + i] = work[X, i]
        row[1 + 2 * n + i] = reference_row[1 + i]
    for i in range(n):
        row[1 + 4 * n + i] = out[7 * n + i]      # tau
        row[1 + 5 * n + i] = out[4 * n + i]      # M fhat
        row[2 + 6 * n + i] = out[5 * n + i]      # rho
        row[2 + 7 * n + i] = out[6 * n + i]      # sat_h flags
        row[2 + 8 * n + i] = out[8 * n + i]      # torque-limit flags
    row[1 + 6 * n] = out[9 * n]


@njit(cache=True, inline='always', error_model='numpy')
def paper_arm_control(k, work, ctrl_arm, reference, noise, inputs, inertia, bias, gains, btp,
                      theta, centers, flags, scalars, out, robust):
    """Tick k's law on the paper arm; returns False for a non-finite torque."""
    measure(k, work, reference, noise, inputs)
    paper_arm_law(inputs, ctrl_arm, gains, btp, inertia, bias, theta, centers, flags, scalars,
                  out, robust)
    return torque_is_finite(out, 2)


@njit(cache=True, inline='always', error_model='numpy')
def paper_arm_plant(work, plant_arm, out, start, h, substeps, acceleration):
    """Take the plant's step after the law: hold the clamped torque, RK4; return the status."""
    hold_torque(work, out, 14, 2)
    return paper_arm_rk4(work, plant_arm, start, h, substeps, acceleration)


@njit(cache=True, error_model='numpy')
def run_paper_arm(work, ctrl_arm, plant_arm, reference, noise, log, gains, btp, theta, centers,
                  flags, scalars, out, robust, substeps, period_ns, time_ns):
    """
    Run the paper arm's closed loop over the rows of ``reference``; returns 3 numbers.

    (status, rows logged, the plant's clock [ns] at the end).  ``work`` is the plant's
    workspace (plant_kernels; its X row the initial state), ``ctrl_arm`` and
    ``plant_arm`` the nominal and the plant's parameter rows, ``reference`` one row per
    tick (t_k, q_d, qdot_d, qddot_d), ``noise`` (ticks, 4) or (0, 4), ``log`` (ticks,
    20) the rows; the law's arrays are TrackingController's (``scalars[0]`` = dt).
    """
    check_paper_arm_sizes(work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta,
                          robust)
    return _paper_arm_loop(work, ctrl_arm, plant_arm, reference, noise, log, gains, btp, theta,
                           centers, flags, scalars, out, robust, substeps, period_ns, time_ns,
                           np.empty(INPUTS), np.empty((JOINTS, JOINTS)), np.empty(JOINTS),
                           np.empty(JOINTS))


@njit(cache=True, error_model='numpy')
def _paper_arm_loop(work, ctrl_arm, plant_arm, reference, noise, log, gains, btp, theta,
                    centers, flags, scalars, out, robust, substeps, period_ns, time_ns, inputs,
                    inertia, bias, acceleration):
    # every array through a borrowed view (the caller's arrays outlive the call, the last
    # four are the tick's scratch): no reference counts per tick, the paper arm's sizes
    (work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta, centers, flags, scalars,
     out, robust, inputs, inertia, bias, acceleration) = borrowed_tick_arrays(
        work, ctrl_arm, plant_arm, reference, noise, gains, btp, theta, centers, flags,
        scalars, out, robust, inputs, inertia, bias, acceleration)
    log = borrowed(log)
    n = JOINTS
    h = scalars[0] / substeps
    for k in range(reference.shape[0]):
        if not paper_arm_control(k, work, ctrl_arm, reference, noise, inputs, inertia, bias,
                                 gains, btp, theta, centers, flags, scalars, out, robust):
            return NOT_FINITE_TORQUE, k, time_ns
        log_row(log[k], reference[k, 0], work, reference[k], out, n)
        status = paper_arm_plant(work, plant_arm, out, time_ns / 1e9, h, substeps,
                                 acceleration)
        time_ns += period_ns
        if status != OK:
            return status, k + 1, time_ns
    return OK, reference.shape[0], time_ns


@njit(cache=True, error_model='numpy')
def offline_tick(k, start, work, crba_m, bias, reference, noise, log, gains, btp, theta,
                 centers, flags, scalars, out, robust):
    """
    Tick ``k`` of the URDF arm's offline loop between Pinocchio's calls; returns 0 or 1.

    ``crba_m`` is crba's M (its upper triangle mirrored, as UrdfArm.inertia does),
    ``bias`` nonLinearEffects' C qdot + G at the measured state: the state plus row k of
    ``noise`` (no rows: no noise, :func:`measure`).  Runs :func:`control_law`; a
    non-finite torque returns 1 with nothing logged (the caller raises, as
    TrackingController.step does).  Otherwise logs row k (:func:`log_row`), holds the
    clamped torque (:func:`plant_kernels.hold_torque`) and forms the first RK4 stage's
    input at the plant time ``start``.
    """
    n = bias.shape[0]
    inputs = np.empty(5 * n)
    measure(k, work, reference, noise, inputs)
    inertia = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            inertia[i, j] = crba_m[j, i] if i > j else crba_m[i, j]
    control_law(inputs, gains, btp, inertia, bias, theta, centers, flags, scalars, out, robust)
    if not torque_is_finite(out, n):
        return 1
    log_row(log[k], reference[k, 0], work, reference[k], out, n)
    hold_torque(work, out, 7 * n, n)
    rk4_begin(work, start)
    return 0
