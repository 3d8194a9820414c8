"""
Offline closed-loop simulation of Section 3: digital controller + plant (RK4 or MuJoCo).

Each control tick k (t_k = k dt): the controller reads the plant state and the
reference at t_k and returns tau_k, which the plant holds over [t_k, t_k + dt]
(zero-order hold).  A run that diverges stops with status 'diverged' and the time.
With ``simulation.command_delay`` d > 0 the plant first runs with zero torque from
t = -d to 0 (the arm let fall before the first command, issue 20 item 4), unlogged.
"""

from dataclasses import dataclass
import functools
import gc
import time

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, TrackingController
from cnf_fuzzy_ros.evaluation.metrics import compute_metrics, RunSeries
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.model_error import NoisyMeasurement
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.mujoco_plant import plant_for
from cnf_fuzzy_ros.sim.plant import ArmPlant, CompiledRk4, Diverged, PaperArmRk4
import numpy as np


@dataclass
class SimulationResult:
    """One run: its series, status ('ok' or 'diverged'), and the divergence time."""

    controller: str
    series: RunSeries
    status: str
    diverged_at: float = None
    reason: str = ''
    wall_time: float = 0.0

    def summary(self, cfg):
        """Return the run's JSON entry: controller, status and metrics (schema in README)."""
        return run_entry(self.controller, self.series, cfg, self.status, self.diverged_at,
                         self.reason)


def run_entry(controller, series, cfg, status='ok', diverged_at=None, reason=''):
    """
    One entry of the metrics JSON ``{"runs": [...]}`` for a RunSeries.

    Shared by the offline simulator, the bringup and the bag analysis.
    """
    entry = {'controller': controller, 'joints': list(cfg['joints']), 'status': status,
             'metrics': compute_metrics(
                 series, cfg['control.torque_limit'], cfg['metrics.error_window_start'],
                 cfg['metrics.settling_band'], CONTROLLERS[controller].adaptive_law is not None)}
    if status != 'ok':
        entry['diverged_at'] = diverged_at
        entry['reason'] = reason
    return entry


def build_series(uncertainty, rows, n_joints=2):
    """
    Assemble a RunSeries from per-tick rows.

    Each row is (t, q, qdot, q_ref, qdot_ref, tau, comp, theta_norm, rho, accel_sat,
    torque_sat), every group but t and theta_norm one entry per joint (9 n + 2 values),
    where comp is M(q) fhat [N*m].
    """
    n = n_joints
    data = np.array(rows, dtype=float).reshape(-1, 9 * n + 2)

    def group(i):           # the i-th per-joint group after t
        return data[:, 1 + i * n:1 + (i + 1) * n]
    t = data[:, 0]
    q, qdot = group(0), group(1)
    theta_column = 1 + 6 * n
    rest = data[:, theta_column + 1:]
    return RunSeries(
        t=t, q=q, qdot=qdot, q_ref=group(2), qdot_ref=group(3), tau=group(4),
        uncertainty=uncertainty.torque_series(t, q, qdot),
        compensation=group(5), theta_norm=data[:, theta_column],
        rho=rest[:, :n], accel_saturated=rest[:, n:2 * n] > 0.5,
        torque_saturated=rest[:, 2 * n:] > 0.5)


def simulate(cfg, controller=None, duration=None, dt=None, uncertainty=None,
             model_error=None):
    """
    Run one closed loop of Section 3: the digital controller and the RK4 plant.

    Parameters
    ----------
    cfg : params.schema.Config
        The configuration (model.robot_model.load_config or make_config).
    controller : str, optional
        One of control.controllers.CONTROLLERS; default ``control.controller``.
    duration : float, optional
        Simulated time [s]; default ``simulation.duration``.
    dt : float, optional
        Control period [s]; default 1 / ``simulation.control_rate``.
    uncertainty : model.uncertainty.Uncertainty, optional
        Replaces the configured F (friction and disturbance).
    model_error : model.model_error.ModelError, optional
        Perturbs the plant's model, F and initial state and adds noise to what the
        controller measures; the controller keeps the nominal model and the series hold
        the plant's true state and F.  None or a nominal one leaves the run exactly as
        without it.

    Returns
    -------
    SimulationResult
        The run's series, status ('ok' or 'diverged') and divergence time;
        ``result.summary(cfg)`` is its entry of the metrics JSON.

    """
    name = controller or cfg['control.controller']
    dt = float(dt if dt is not None else cfg.dt)
    duration = float(duration if duration is not None else cfg['simulation.duration'])
    model = cfg.model if getattr(cfg, 'arm', None) is not None else TwoLinkArm.from_config(cfg)
    n = int(getattr(model, 'n_joints', 2))
    if uncertainty is None:
        uncertainty = FrictionDisturbance.from_config(cfg, n)
    ctrl = TrackingController.from_config(cfg, name, model, warm_up=False)
    perturbed = model_error is not None and not model_error.is_nominal()
    # plant.engine: the rk4 ArmPlant or MuJoCo, each with the model error's plant
    plant = plant_for(cfg, model, uncertainty, model_error if perturbed else None, record=True)
    uncertainty = plant.uncertainty
    delay = int(round(float(cfg.get('simulation.command_delay', 0.0)) / dt))
    reference = Reference.from_config(cfg)
    ticks = int(round(duration / dt))
    noise = model_error.measurement_noise(ticks, n) if perturbed else None
    late = model_error.measurement_delay if perturbed else 0
    # a delayed measurement is read through NoisyMeasurement's history (the step loop)
    compiled = paper_arm_parts(ctrl, plant) if not late else None
    # a URDF arm's compiled loop adds the noise itself; a delay needs the step loop
    urdf = _compiled_parts(ctrl, plant) if compiled is None and not late else None
    if (noise is not None or late) and compiled is None and urdf is None:
        ctrl = NoisyMeasurement(ctrl, noise, late)
    times = np.arange(ticks) * dt
    table = reference_table(reference, times, n)
    if compiled is None:       # the step loop reads Python floats
        ref_q, ref_qd, ref_qdd = (table[:, 1 + i * n:1 + (i + 1) * n].tolist()
                                  for i in range(3))
        times = times.tolist()
    rows = []
    log = rows.append
    status, diverged_at, reason = 'ok', None, ''
    # The loop allocates only short-lived tuples; cyclic GC passes over the growing log
    # cost about 7 % of the run, so the collector pauses for the loop (as timeit does).
    collecting = gc.isenabled()
    gc.disable()
    start = time.perf_counter()
    try:
        if delay:
            fall_without_command(plant, delay, dt)
        if compiled is not None:
            _run_paper_arm(ctrl, plant, compiled, table, noise, dt, log)
        else:
            _run_n_joints(ctrl, plant, times, ref_q, ref_qd, ref_qdd, dt, log, urdf, noise)
    except Diverged as error:
        status, diverged_at, reason = 'diverged', error.time, error.reason
    finally:
        wall = time.perf_counter() - start
        if collecting:
            gc.enable()
    # the true F of each row: the plant's F, or MuJoCo's lumped uncertainty (mujoco_plant)
    series = build_series(plant.series_uncertainty() if hasattr(plant, 'series_uncertainty')
                          else uncertainty, rows, n)
    return SimulationResult(name, series, status, diverged_at, reason, wall)


def fall_without_command(plant, ticks, dt):
    """
    Run the plant with zero torque for ``ticks`` periods, from t = -ticks dt to 0.

    simulation.command_delay: the brakes released, no command yet.  The plant's clock
    ends at 0, where the controller's first tick is; a recording plant (MuJoCo) forgets
    these steps, so that its rows start with the run's.
    """
    plant.time_ns = -ticks * int(round(dt * 1e9))
    zero = (0.0,) * plant.n_joints
    for _ in range(ticks):
        plant.step(zero, dt)
    steps = getattr(plant, 'steps', None)
    if steps is not None:
        steps.clear()


def paper_arm_parts(ctrl, plant):
    """
    Return the paper arm's compiled loop parts (the law's arrays, the plant's) or None.

    The loop applies to a TrackingController on the nominal TwoLinkArm (the paper
    arm's law kernel, any rho but the set-point one) and an ArmPlant on the compiled
    RK4 of the paper arm (TwoLinkArm + FrictionDisturbance).
    """
    if type(ctrl) is not TrackingController or type(plant) is not ArmPlant:
        return None
    law = ctrl.compiled_law()
    rk4 = plant.compiled_workspace()
    if law is None or ctrl.paper_arm_row is None or not isinstance(rk4, PaperArmRk4):
        return None
    return law, rk4


def _run_paper_arm(ctrl, plant, compiled, table, noise, dt, log):
    """
    Run the paper arm's loop in one kernel call (sim/loop_kernels.py's run_paper_arm).

    The tick of TrackingController.step then ArmPlant.step, compiled; the batch runs the
    same functions.  ctrl and plant end in the state the step loop leaves; a divergence
    raises :class:`Diverged` and a non-finite torque FloatingPointError, as the step
    methods do (the controller's internals then are not those of the last finite tick).
    """
    from cnf_fuzzy_ros.sim import loop_kernels, plant_kernels
    (gains, btp, theta, centers, flags, scalars, out, robust), rk4 = compiled
    scalars[0] = dt
    rows = np.zeros((table.shape[0], 20))
    period_ns = int(round(dt * 1e9))
    noise = np.zeros((0, 4)) if noise is None else np.ascontiguousarray(noise, dtype=float)
    status, logged, time_ns = loop_kernels.run_paper_arm(
        rk4.work, ctrl.paper_arm_row, rk4.arm, table, noise, rows, gains, btp, theta, centers,
        flags, scalars, out, robust, plant.substeps, period_ns, plant.time_ns)
    log(rows[:logged])
    work = rk4.work
    plant.state = tuple(work[plant_kernels.X].tolist())
    plant.time_ns = time_ns
    if logged:
        plant.applied = tuple(work[plant_kernels.TAU, :2].tolist())
        plant.last_period, plant.last_period_ns = dt, period_ns
    if status == plant_kernels.NOT_FINITE_TORQUE:     # the internals stay as they were
        raise ctrl.torque_not_finite(plant.state[:2], plant.state[2:])
    if logged:
        ctrl.take_outputs(out.tolist())
    if status != plant_kernels.OK:
        plant.check_bounds(plant.state[:2], plant.state[2:])


def reference_table(reference, times, n):
    """Return (ticks, 3 n + 1) rows (t_k, q_d, qdot_d, qddot_d) of ``reference``."""
    table = np.empty((times.size, 3 * n + 1))
    table[:, 0] = times
    if times.size:
        table[:, 1:] = np.column_stack(reference.series(times))
    return table


def _run_n_joints(ctrl, plant, times, ref_q, ref_qd, ref_qdd, dt, log, compiled=None,
                  noise=None):
    """
    Run any arm's loop tick by tick: TrackingController.step, then ArmPlant.step.

    With ``compiled`` (:func:`_compiled_parts`) the loop of :func:`_run_compiled`, which
    adds ``noise`` (ModelError.measurement_noise rows) to what the law reads; without it
    ``ctrl`` reads the measurement itself (a NoisyMeasurement when there is noise).
    """
    if compiled is not None:
        table = np.zeros((len(times), 3 * plant.n_joints + 1))
        if len(times):
            table[:] = np.column_stack([times, ref_q, ref_qd, ref_qdd])
        _run_compiled(ctrl, plant, compiled, table, noise, dt, log)
        return
    step, advance = ctrl.step, plant.step
    n = plant.n_joints
    state = plant.state
    for k in range(len(times)):
        q, w = state[:n], state[n:]
        qr, qdr = ref_q[k], ref_qd[k]
        tau = step(q, w, qr, qdr, ref_qdd[k], dt)
        log((times[k], *q, *w, *qr, *qdr, *tau, *ctrl.compensation, ctrl.theta_norm,
             *ctrl.rho, *ctrl.accel_saturated, *ctrl.torque_saturated))
        state = advance(tau, dt)


def _compiled_parts(ctrl, plant):
    """
    Return the compiled loop's parts or None.

    The parts: the law's arrays, the CompiledRk4, Pinocchio's handles of the controller's
    model and the plant's forward dynamics f(q, qdot, tau).  The loop applies to a
    controller's URDF arm whose q is Pinocchio's, a TrackingController itself (not a
    wrapper such as model_error.NoisyMeasurement, whose step reads something else) on
    the compiled law, and an ArmPlant on the compiled RK4
    (FrictionDisturbance) of any arm: Pinocchio's ABA on the plant's model and data when
    its q is Pinocchio's, else the ABA its RK4 calls (a continuous joint's q, the
    per-joint gravity of model_error's JointGravityArm).
    """
    if type(ctrl) is not TrackingController or type(plant) is not ArmPlant:
        return None
    pinocchio_arguments = getattr(ctrl.model, 'pinocchio_arguments', None)
    handles = pinocchio_arguments() if pinocchio_arguments is not None else None
    law = ctrl.compiled_law()
    rk4 = plant.compiled_workspace()
    if handles is None or law is None or not isinstance(rk4, CompiledRk4):
        return None
    plant_arguments = getattr(plant.model, 'pinocchio_arguments', lambda: None)()
    if plant_arguments is not None:
        pinocchio, model, data = plant_arguments
        forward = functools.partial(pinocchio.aba, model, data)
    else:
        forward = rk4.aba
    return law, rk4, handles, forward


def _run_compiled(ctrl, plant, compiled, reference, noise, dt, log):
    """
    :func:`_run_n_joints` with the work between Pinocchio's calls in Numba kernels.

    The tick of TrackingController.step then ArmPlant.step (clamp, zero-order hold,
    RK4 on the integer clock, divergence check) as ten calls: crba and nonLinearEffects
    at the state, :func:`loop_kernels.offline_tick` (law, log row, clamp, first
    stage), then per RK4 substep four ABA calls each followed by
    :func:`plant_kernels.rk4_stage`.  With ``noise`` the law, crba and nonLinearEffects
    read the measured q + n_q, qdot + n_qdot of the tick, as NoisyMeasurement's step
    does.  The same kernels and Pinocchio calls in the same order as the step methods,
    so the run is bit-identical to theirs (a test checks it).  The rows go to a
    preallocated array, handed to ``log`` once as a block (build_series reshapes it);
    ctrl and plant end in the state the step loop leaves.
    """
    from cnf_fuzzy_ros.sim import loop_kernels, plant_kernels
    law, rk4, (pinocchio, control_model, control_data), forward = compiled
    gains, btp, theta, centers, flags, scalars, out, robust = law
    scalars[0] = dt
    n = plant.n_joints
    ticks = reference.shape[0]
    rows = np.zeros((ticks, 9 * n + 2))
    work = rk4.work
    q, w = rk4.position, rk4.velocity
    stage_q, stage_w, stage_torque = rk4.stage_q, rk4.stage_w, rk4.stage_torque
    crba, bias = pinocchio.crba, pinocchio.nonLinearEffects
    noisy = noise is not None
    noise = np.zeros((0, 2 * n)) if noise is None else np.ascontiguousarray(noise, float)
    q_m, w_m = q, w
    tick, stage = loop_kernels.offline_tick, plant_kernels.rk4_stage
    begin = plant_kernels.rk4_begin
    substeps = plant.substeps
    h = dt / substeps
    period_ns = int(round(dt * 1e9))
    time_ns = plant.time_ns
    logged, last_out_taken = 0, True
    try:
        for k in range(ticks):
            start = time_ns / 1e9
            if noisy:
                q_m, w_m = q + noise[k, :n], w + noise[k, n:]
            if tick(k, start, work, crba(control_model, control_data, q_m),
                    bias(control_model, control_data, q_m, w_m), reference, noise, rows,
                    gains, btp, theta, centers, flags, scalars, out, robust):
                last_out_taken = False
                raise ctrl.torque_not_finite(q_m.tolist(), w_m.tolist())
            logged = k + 1
            for i in range(substeps):
                t = start + i * h
                if i:
                    begin(work, t)
                stage(work, 0, forward(stage_q, stage_w, stage_torque), t, h)
                stage(work, 1, forward(stage_q, stage_w, stage_torque), t, h)
                stage(work, 2, forward(stage_q, stage_w, stage_torque), t, h)
                diverged = stage(work, 3, forward(stage_q, stage_w, stage_torque), t, h)
            time_ns += period_ns
            if diverged:
                plant.time_ns = time_ns
                plant.check_bounds(q.tolist(), w.tolist())
    finally:
        plant.state = tuple(work[plant_kernels.X].tolist())
        plant.time_ns = time_ns
        if logged:
            plant.applied = tuple(work[plant_kernels.TAU, :n].tolist())
            plant.last_period, plant.last_period_ns = dt, period_ns
            if last_out_taken:
                ctrl.take_outputs(out.tolist())
        log(rows[:logged])
