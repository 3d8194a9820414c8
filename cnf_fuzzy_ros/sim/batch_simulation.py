"""
Batch simulation: many closed-loop runs of sim.simulation, one entry per run.

:func:`run_batch` returns for each run what ``simulation.simulate(cfg, controller,
duration, model_error=me).summary(cfg)`` returns (controller, joints, status, every
metric of evaluation.metrics.compute_metrics, and diverged_at / reason for a diverged run),
to 1e-9 (docs/campaigns.md, "Batch equivalence").

Paper-arm runs (TwoLinkArm, the configured FrictionDisturbance, the rk4 plant) run
together in the compiled kernel of sim/batch_kernels.py, parallel over runs: each tick
is the same compiled law and plant step as simulate's (sim/loop_kernels.py), for
either fuzzy structure and with the modifications of the adaptive law.  The controller
and the plant are built as simulate builds them and the kernel takes their arrays, so
no setting is resolved twice.  Every other run (a URDF arm, the set-point rho, a drive
in the controller's model, a plant on ``plant.engine: mujoco``, a command delay, a
measurement delay) goes
through simulate itself.  A caller never depends on which path ran.
"""

import math
import threading

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, TrackingController
from cnf_fuzzy_ros.evaluation.metrics import TORQUE_START_WINDOW
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.plant import ArmPlant
from cnf_fuzzy_ros.sim.simulation import paper_arm_parts, reference_table, simulate
import numpy as np

__all__ = ['run_batch']

#: Runs per kernel call: bounds the memory of the noise and ||theta|| arrays.
CHUNK = 64
#: One kernel call at a time per process: each already runs on every core, and Numba's
#: workqueue threading layer (where neither OpenMP nor TBB is present) aborts when two
#: threads enter a parallel function at once (e.g. an Optuna study with n_jobs > 1).
_KERNEL_LOCK = threading.Lock()


def _per_run(value, runs, what):
    """Return ``value`` as a list of ``runs`` entries (one given for each run)."""
    values = list(value)
    if len(values) != runs:
        raise ValueError(f'run_batch: {len(values)} {what} for {runs} configurations '
                         '(rule: one per run)')
    return values


def run_batch(configs, controller=None, duration=None, model_errors=None, compiled=True):
    """
    Run many closed loops at once; each entry equals the single run's.

    Parameters
    ----------
    configs : list of params.schema.Config
        One per run (gains, gamma, rho ... may differ; the same arm, joints and control
        rate for all).
    controller : str or list of str, optional
        None (each config's ``control.controller``), a name, or one name per run.
    duration : float, optional
        Simulated time [s]; None for each config's ``simulation.duration``.
    model_errors : list of model.model_error.ModelError, optional
        None, or one ModelError (or None) per run.
    compiled : bool
        False runs every run through sim.simulation.simulate (the reference the
        kernel is tested against).

    Returns
    -------
    list of dict
        One run entry per run: what ``simulate(cfg, name, duration,
        model_error=me).summary(cfg)`` gives (controller, status, metrics, and
        ``diverged_at`` / ``reason`` for a diverged run).

    """
    configs = list(configs)
    runs = len(configs)
    if controller is None or isinstance(controller, str):
        names = [controller or cfg['control.controller'] for cfg in configs]
    else:
        names = _per_run(controller, runs, 'controller names')
    unknown = sorted({name for name in names if name not in CONTROLLERS})
    if unknown:
        raise ValueError(f'run_batch: unknown controller(s) {", ".join(unknown)} (rule: one '
                         f'of {", ".join(CONTROLLERS)})')
    if model_errors is None:
        errors = [None] * runs
    else:
        errors = _per_run(model_errors, runs, 'model errors')
    entries = [None] * runs
    groups = {}
    shared = {}       # (config, controller) -> its controller and reference, built once
    for i, (cfg, name, error) in enumerate(zip(configs, names, errors)):
        run = _kernel_run(cfg, name, duration, error, shared) if compiled else None
        if run is None:
            entries[i] = simulate(cfg, name, duration, model_error=error).summary(cfg)
        else:
            groups.setdefault((run['ticks'], run['dt'], run['rules']), []).append((i, run))
    for (ticks, dt, _), members in groups.items():
        for start in range(0, len(members), CHUNK):
            chunk = members[start:start + CHUNK]
            entries_of_chunk, _ = _run_chunk([run for _, run in chunk], ticks, dt)
            for (i, _), entry in zip(chunk, entries_of_chunk):
                if entry is None:     # a non-finite torque: simulate raises what it raises
                    entry = simulate(configs[i], names[i], duration,
                                     model_error=errors[i]).summary(configs[i])
                entries[i] = entry
    return entries


def _kernel_run(cfg, name, duration, error, shared=None):
    """
    Build run's controller and plant as simulate does; None if the kernel can't run it.

    ``shared`` (a dict, filled here) keeps the controller and the reference of each
    (config, controller) pair of one run_batch call: the model error changes only the
    plant, and the kernel copies the controller's arrays (so no run changes them), so the
    runs of a pair share them; building a controller took most of a run's set-up time.
    """
    if cfg.get('plant.engine', 'rk4') != 'rk4':
        # the kernel is the rk4 plant (the paper arm's closed form, RK4 in Numba): a run
        # on another engine (MuJoCo, sim/mujoco_plant.py) steps that engine in simulate
        return None
    if cfg.get('simulation.command_delay', 0.0) > 0.0:
        return None       # the arm let fall before the first command: simulate runs it
    if error is not None and error.measurement_delay:
        return None       # a delayed measurement: simulate's step loop keeps its history
    model = cfg.model if getattr(cfg, 'arm', None) is not None else TwoLinkArm.from_config(cfg)
    if type(model) is not TwoLinkArm:
        return None
    shared = {} if shared is None else shared
    key = (id(cfg), name)       # the configs outlive the run_batch call: ids are stable
    if key not in shared:
        reference = Reference.from_config(cfg)
        shared[key] = (TrackingController.from_config(cfg, name, model, warm_up=False),
                       reference, repr(sorted(vars(reference).items())),
                       FrictionDisturbance.from_config(cfg, 2))
    ctrl, reference, reference_key, uncertainty = shared[key]
    perturbed = error is not None and not error.is_nominal()
    plant_model = model
    if perturbed:
        uncertainty = error.plant_uncertainty(uncertainty)
        plant_model = error.plant_model(model)
    plant = ArmPlant.from_config(cfg, plant_model, uncertainty)
    if perturbed:
        plant.state = error.initial_state(plant.state, 2)
    if paper_arm_parts(ctrl, plant) is None:
        return None
    dt = float(cfg.dt)
    ticks = int(round(float(duration if duration is not None
                            else cfg['simulation.duration']) / dt))
    if ticks < 1:          # no samples: simulate's compute_metrics says so
        return None
    return {'cfg': cfg, 'name': name, 'ctrl': ctrl, 'plant': plant, 'ticks': ticks, 'dt': dt,
            'error': error if perturbed else None, 'rules': ctrl.theta_initial.shape[0],
            'reference': reference, 'reference_key': reference_key}


def _run_chunk(chunk, ticks, dt):
    """
    Run one chunk of kernel runs of ``ticks`` ticks of ``dt``.

    Returns their entries and a (runs, 4) array of the last logged q1, q2, qd1, qd2.
    """
    from cnf_fuzzy_ros.sim import batch_kernels as kernels
    times = np.arange(ticks) * dt
    period_ns = int(round(dt * 1e9))
    references, ref_index, noises = [], {}, []
    runs = len(chunk)
    indices = np.zeros((runs, 4), dtype=np.int64)
    waves, wave_index = [], {}
    parts = [[] for _ in range(12)]
    for r, run in enumerate(chunk):
        ctrl, plant, cfg = run['ctrl'], run['plant'], run['cfg']
        (gains, btp, theta, centers, flags, scalars, _, robust), rk4 = \
            paper_arm_parts(ctrl, plant)
        work = plant.compiled_workspace().work.copy()
        scalars = scalars.copy()
        scalars[0] = dt
        metric = [*cfg['control.torque_limit'][:2], cfg['metrics.error_window_start'],
                  cfg['metrics.settling_band'], TORQUE_START_WINDOW]
        for part, value in zip(parts, (work, ctrl.paper_arm_row, rk4.arm, gains, btp, theta,
                                       centers, flags, scalars, robust, metric)):
            part.append(value)
        key = run['reference_key']
        if key not in ref_index:
            ref_index[key] = len(references)
            references.append(reference_table(run['reference'], times, 2))
        noise = run['error'].measurement_noise(ticks, 2) if run['error'] else None
        # F's sines depend on w, the substeps and the clock only: one table for them all
        wave_key = (float(work[kernels.FREQUENCY, 0]), plant.substeps)
        if wave_key not in wave_index:
            wave_index[wave_key] = len(waves)
            waves.append(kernels.wave_table(work, ticks, period_ns, dt / plant.substeps,
                                            plant.substeps, times))
        indices[r] = (plant.substeps, ref_index[key], -1 if noise is None else len(noises),
                      wave_index[wave_key])
        if noise is not None:
            noises.append(noise)
    (work, ctrl_arm, plant_arm, gains, btp, theta, centers, flags, scalars, robust,
     metric) = (np.ascontiguousarray(np.stack(part)) for part in parts[:11])
    refs = np.ascontiguousarray(np.stack(references))
    noise = np.ascontiguousarray(np.stack(noises)) if noises else np.zeros((1, 1, 4))
    width = max(table.shape[1] for table in waves)
    wave_tables = np.zeros((len(waves), ticks, width))
    for i, table in enumerate(waves):
        wave_tables[i, :, :table.shape[1]] = table
    acc = np.zeros((runs, 2, len(kernels.ACC_FIELDS)))
    theta_series = np.zeros((runs, ticks))
    status, rows, time_ns = (np.zeros(runs, dtype=np.int64) for _ in range(3))
    logged = np.zeros((runs, 4))
    with _KERNEL_LOCK:
        kernels.run_paper_arm(work, ctrl_arm, plant_arm, refs, noise, gains, btp, theta,
                              centers, flags, scalars, robust, indices, times, wave_tables,
                              period_ns, metric, acc, theta_series, status, rows, time_ns,
                              logged)
    entries = [_entry(run, kernels, times, acc[r], theta_series[r], int(status[r]),
                      int(rows[r]), int(time_ns[r]))
               for r, run in enumerate(chunk)]
    return entries, logged


def _entry(run, kernels, times, acc, theta, status, rows, time_ns):
    """Finish one run's streaming sums into run_entry's dict; None for a non-finite torque."""
    if status == kernels.NOT_FINITE_TORQUE:
        return None
    cfg, name = run['cfg'], run['name']
    a = kernels.A
    n = rows
    t = times[:n]
    last_dt = (t[-1] + (t[-1] - t[-2])) - t[-1] if n > 1 else 0.0
    late = int(np.count_nonzero(t >= cfg['metrics.error_window_start']))
    after_start = int(np.count_nonzero((t - t[0]) >= TORQUE_START_WINDOW))

    def joints(fn):
        return [fn(acc[j]) for j in range(2)]

    def settling(row):
        last = int(row[a['last_outside']])
        if last < 0:
            return 0.0
        return None if last + 1 >= n else float(t[last + 1])
    has_compensator = CONTROLLERS[name].adaptive_law is not None
    metrics = {
        'samples': n,
        'duration': float(t[-1] - t[0] + (last_dt if n > 1 else 0.0)),
        'rms_error': joints(lambda row: math.sqrt(row[a['sum_e2']] / n)),
        'iae': joints(lambda row: float(row[a['iae']])),
        'max_abs_error_after_5s': joints(
            lambda row: float(row[a['max_late']]) if late else None),
        'rms_error_after_5s': joints(
            lambda row: math.sqrt(row[a['sum_e2_late']] / late) if late else None),
        'overshoot': joints(lambda row: max(0.0, float(row[a['overshoot']]))
                            if row[a['crossed']] > 0.0 else 0.0),
        'settling_time': joints(settling),
        'torque_total_variation': joints(lambda row: float(row[a['tv']])),
        'torque_limit_ticks_in_start': joints(lambda row: int(row[a['limit_count_start']])),
        'torque_limit_fraction_after_start': joints(
            lambda row: float((row[a['limit_count']] - row[a['limit_count_start']])
                              / after_start) if after_start else None),
        'torque_limit_fraction': joints(lambda row: float(row[a['limit_count']] / n)),
        'accel_saturation_fraction': joints(lambda row: float(row[a['accel_count']] / n)),
        'rms_compensation_error': joints(lambda row: math.sqrt(row[a['sum_comp2']] / n)),
        'theta_norm_final': float(theta[n - 1]) if has_compensator else None,
        'theta_norm_max': float(np.max(theta[:n])) if has_compensator else None,
        'theta_norm_mid': float(theta[n // 2]) if has_compensator else None,
    }
    entry = {'controller': name, 'joints': list(cfg['joints']),
             'status': 'ok' if status == kernels.OK else 'diverged', 'metrics': metrics}
    if status != kernels.OK:
        entry['diverged_at'] = time_ns / 1e9
        plant = run['plant']
        entry['reason'] = (f'|q| > {plant.divergence_position:g} rad or not finite'
                           if status == kernels.DIVERGED_POSITION else
                           f'|qdot| > {plant.divergence_velocity:g} rad/s or not finite')
    return entry
