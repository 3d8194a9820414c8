"""
Batch simulation: many closed-loop runs of sim.simulation, one entry per run.

:func:`run_batch` returns for each run what ``simulation.simulate(cfg, controller,
duration, model_error=me).summary(cfg)`` returns (controller, joints, status, every
metric of evaluation.metrics.compute_metrics, and diverged_at / reason for a diverged run),
to 1e-9 (docs/campaigns.md, "Batch equivalence").

Paper-arm runs (TwoLinkArm, the paper fuzzy structure and rho, the configured
FrictionDisturbance) run together in the compiled kernel of sim/batch_kernels.py,
parallel over runs, with equal gains (the controller's scalar fast path) or a gain per
joint (its n-joint path, whose order of operations the kernel then follows); the
controller and the plant are built as simulate builds them and the kernel reads their
parameters, so no setting is resolved twice.  Every other run (a URDF arm, the
per_joint fuzzy structure, the set-point rho, a plant on ``plant.engine: mujoco``, which
the kernel's RK4 is not, any option beyond the paper's law such as a drive in the
controller's model: TrackingController.is_paper_law) goes through simulate itself, and so
does every run where Numba (the 'campaigns' extra) is not installed.  A caller never
depends on which path ran.
"""

import math
import threading

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, TrackingController
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.plant import ArmPlant
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np

__all__ = ['run_batch']

#: Runs per kernel call: bounds the memory of the noise and ||theta|| arrays.
CHUNK = 64
_LAWS = {None: 0, 'gradient': 1, 'leakage': 2}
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
    compiled = compiled and _kernels_available()
    for i, (cfg, name, error) in enumerate(zip(configs, names, errors)):
        run = _kernel_run(cfg, name, duration, error) if compiled else None
        if run is None:
            entries[i] = simulate(cfg, name, duration, model_error=error).summary(cfg)
        else:
            groups.setdefault((run['ticks'], run['dt']), []).append((i, run))
    for (ticks, dt), members in groups.items():
        for start in range(0, len(members), CHUNK):
            chunk = members[start:start + CHUNK]
            entries_of_chunk, _ = _run_chunk([run for _, run in chunk], ticks, dt)
            for (i, _), entry in zip(chunk, entries_of_chunk):
                if entry is None:     # a non-finite torque: simulate raises what it raises
                    entry = simulate(configs[i], names[i], duration,
                                     model_error=errors[i]).summary(configs[i])
                entries[i] = entry
    return entries


def _kernels_available():
    """Return True if Numba is installed (the 'campaigns' extra); else every run loops."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _kernel_law(ctrl):
    """
    Tell whether the kernel runs this controller: the paper arm's law, a gain per joint.

    The kernel is the tick of Eq. (2) / (5) with (9) / (10) on the paper arm, the paper
    fuzzy structure and the paper rho, with kp, kv per joint: equal gains (the scalar
    fast path) or unequal ones (per-joint ``control.alpha``, which the controller runs on
    its n-joint path; the kernel then takes that path's order of operations, so the
    runs agree bit for bit either way).
    """
    if not ctrl.is_paper_law:   # a drive, a modified adaptive law: simulate runs it
        return False
    return ctrl.fast_path or (type(ctrl.model) is TwoLinkArm and ctrl.n_joints == 2
                              and ctrl.fuzzy_structure == 'paper'
                              and ctrl.rho_form == 'paper')


def _kernel_run(cfg, name, duration, error):
    """Build run's controller and plant as simulate does; None if the kernel can't run it."""
    if cfg.get('plant.engine', 'rk4') != 'rk4':
        # the kernel is the rk4 plant (the paper arm's closed form, RK4 in Numba): a run
        # on another engine (MuJoCo, sim/mujoco_plant.py) steps that engine in simulate
        return None
    if cfg.get('simulation.command_delay', 0.0) > 0.0:
        return None       # the arm let fall before the first command: simulate runs it
    model = cfg.model if getattr(cfg, 'arm', None) is not None else TwoLinkArm.from_config(cfg)
    if type(model) is not TwoLinkArm:
        return None
    ctrl = TrackingController.from_config(cfg, name, model)
    if not _kernel_law(ctrl):
        return None
    uncertainty = FrictionDisturbance.from_config(cfg, 2)
    perturbed = error is not None and not error.is_nominal()
    plant_model = model
    if perturbed:
        uncertainty = error.plant_uncertainty(uncertainty)
        plant_model = error.plant_model(model)
    plant = ArmPlant.from_config(cfg, plant_model, uncertainty)
    if perturbed:
        plant.state = error.initial_state(plant.state, 2)
    if type(plant.model) is not TwoLinkArm or type(uncertainty) is not FrictionDisturbance:
        return None
    dt = float(cfg.dt)
    ticks = int(round(float(duration if duration is not None
                            else cfg['simulation.duration']) / dt))
    if ticks < 1:          # no samples: simulate's compute_metrics says so
        return None
    return {'cfg': cfg, 'name': name, 'ctrl': ctrl, 'plant': plant, 'ticks': ticks, 'dt': dt,
            'error': error if perturbed else None,
            'reference': Reference.from_config(cfg)}


def _parameters(run, kernels):
    """Return the kernel's (fparams, iparams) rows of one run."""
    ctrl, plant, cfg = run['ctrl'], run['plant'], run['cfg']
    arm, ctrl_arm, friction = plant.model, ctrl.model, plant.uncertainty
    inv = 1.0 / (ctrl.fuzzy_width * ctrl.fuzzy_width)
    values = {
        'kp1': ctrl.kp_vec[0], 'kp2': ctrl.kp_vec[1],
        'kv1': ctrl.kv_vec[0], 'kv2': ctrl.kv_vec[1],
        **{f'p{k}': v for k, v in enumerate(ctrl.btp.ravel())},
        'rho_a1': ctrl.rho_a_vec[0], 'rho_a2': ctrl.rho_a_vec[1],
        'rho_b1': ctrl.rho_b_vec[0], 'rho_b2': ctrl.rho_b_vec[1],
        'h1': ctrl.h_vec[0], 'h2': ctrl.h_vec[1],
        'lim1': ctrl.torque_limit[0], 'lim2': ctrl.torque_limit[1],
        'gamma': ctrl.gamma, 'leakage_k1': ctrl.leakage_k1, 'leak_sign': ctrl.leak_sign,
        'theta_max': ctrl.theta_max,
        'ctrl_a1': ctrl_arm.a1, 'ctrl_a2': ctrl_arm.a2, 'ctrl_a3': ctrl_arm.a3,
        'ctrl_g1': ctrl_arm.g1, 'ctrl_g2': ctrl_arm.g2,
        'plant_a1': arm.a1, 'plant_a2': arm.a2, 'plant_a3': arm.a3,
        'plant_g1': arm.g1, 'plant_g2': arm.g2,
        'f_sign': friction.sign, 'f_b1': friction.b1, 'f_b2': friction.b2,
        'f_f1': friction.f1, 'f_f2': friction.f2, 'f_d1': friction.d1, 'f_d2': friction.d2,
        'f_w': friction.w,
        'plant_lim1': plant.torque_limit[0], 'plant_lim2': plant.torque_limit[1],
        'div_position': plant.divergence_position, 'div_velocity': plant.divergence_velocity,
        'q1_0': plant.state[0], 'q2_0': plant.state[1],
        'w1_0': plant.state[2], 'w2_0': plant.state[3],
        'metric_lim1': cfg['control.torque_limit'][0],
        'metric_lim2': cfg['control.torque_limit'][1],
        'error_window_start': cfg['metrics.error_window_start'],
        'settling_band': cfg['metrics.settling_band'],
    }
    # fuzzy.rule_weights_of_sum's slopes and offsets for the 4 inputs of the paper arm
    for k, c in enumerate(ctrl.fuzzy_centers):
        values[f'slope{k}'] = 2.0 * c * inv
        values[f'offset{k}'] = 4 * c * c * inv
    for k in range(5):
        values[f'th1_{k}'] = ctrl.theta_initial[k, 0]
        values[f'th2_{k}'] = ctrl.theta_initial[k, 1]
    fparams = [float(values[name]) for name in kernels.F_FIELDS]
    iparams = {'cnf_terms': int(ctrl.kind.cnf_terms), 'law': _LAWS[ctrl.kind.adaptive_law],
               'ctrl_g1_on_q1': int(ctrl_arm.g1_on_q1),
               'ctrl_c21_printed': int(ctrl_arm.c21_printed),
               'plant_g1_on_q1': int(arm.g1_on_q1), 'plant_c21_printed': int(arm.c21_printed),
               'coulomb_joint1': int(friction.joint1_sgn), 'substeps': plant.substeps,
               'noise_index': -1, 'reference_index': 0,
               'n_joint_order': int(not ctrl.fast_path)}
    return fparams, iparams


def _run_chunk(chunk, ticks, dt):
    """
    Run one chunk of kernel runs of ``ticks`` ticks of ``dt``.

    Returns their entries and a (runs, 4) array of the last logged q1, q2, qd1, qd2.
    """
    from cnf_fuzzy_ros.sim import batch_kernels as kernels
    times = np.arange(ticks) * dt
    references, ref_index, noises = [], {}, []
    fparams = np.empty((len(chunk), len(kernels.F_FIELDS)))
    iparams = np.empty((len(chunk), len(kernels.I_FIELDS)), dtype=np.int64)
    for r, run in enumerate(chunk):
        floats, ints = _parameters(run, kernels)
        reference = run['reference']
        key = repr(sorted(vars(reference).items()))
        if key not in ref_index:
            ref_index[key] = len(references)
            references.append(np.column_stack(reference.series(times)))
        ints['reference_index'] = ref_index[key]
        noise = run['error'].measurement_noise(ticks, 2) if run['error'] else None
        if noise is not None:
            ints['noise_index'] = len(noises)
            noises.append(noise)
        fparams[r] = floats
        iparams[r] = [ints[name] for name in kernels.I_FIELDS]
    refs = np.ascontiguousarray(np.stack(references))
    noise = np.ascontiguousarray(np.stack(noises)) if noises else np.zeros((1, 1, 4))
    acc = np.zeros((len(chunk), 2, len(kernels.ACC_FIELDS)))
    theta = np.zeros((len(chunk), ticks))
    status = np.zeros(len(chunk), dtype=np.int64)
    rows = np.zeros(len(chunk), dtype=np.int64)
    time_ns = np.zeros(len(chunk), dtype=np.int64)
    logged = np.zeros((len(chunk), 4))
    with _KERNEL_LOCK:
        kernels.run_paper_arm(fparams, iparams, times, dt, int(round(dt * 1e9)), refs, noise,
                              acc, theta, status, rows, time_ns, logged)
    entries = [_entry(run, kernels, times, acc[r], theta[r], int(status[r]), int(rows[r]),
                      int(time_ns[r]), fparams[r])
               for r, run in enumerate(chunk)]
    return entries, logged


def _entry(run, kernels, times, acc, theta, status, rows, time_ns, fparams):
    """Finish one run's streaming sums into run_entry's dict; None for a non-finite torque."""
    if status == kernels.NOT_FINITE_TORQUE:
        return None
    cfg, name = run['cfg'], run['name']
    a = kernels.A
    n = rows
    t = times[:n]
    last_dt = (t[-1] + (t[-1] - t[-2])) - t[-1] if n > 1 else 0.0
    late = int(np.count_nonzero(t >= cfg['metrics.error_window_start']))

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
        f = kernels.F
        entry['reason'] = (f"|q| > {fparams[f['div_position']]:g} rad or not finite"
                           if status == kernels.DIVERGED_POSITION else
                           f"|qdot| > {fparams[f['div_velocity']]:g} rad/s or not finite")
    return entry
