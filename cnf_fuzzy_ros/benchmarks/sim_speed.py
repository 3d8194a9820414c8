"""
Issue 22's speed measurements of the one kernel, in one run, medians of several rounds.

    python -m cnf_fuzzy_ros.benchmarks.bench --sim-speed --out docs/benchmarks/sim_speed.json

* ``sim_200s``: ``cnf_fuzzy_sim --controller cnf_af2 --duration 200 --json`` as a whole
  process with a warm Numba cache: wall time and real-time factor (200 s / wall);
* ``naive_200s``: the same run as a plain numpy simulation written from the paper, in
  this process (control/equation_oracle.py's equation_step, sim/plant.py's numpy rk4 on
  manipulator.forward_dynamics and F): its wall time and the ratio to ``sim_200s``;
* ``controller_step``: TrackingController.step on the paper arm (the ROS controller
  node's step), median per call, every controller;
* ``start``: ``cnf_fuzzy_sim --json`` for a 0.01 s run, process start to exit, warm, and
  the cold first run in a fresh Numba cache directory (NUMBA_CACHE_DIR), which compiles
  every kernel;
* ``start_floor``: what any process with the same tools pays before the package runs,
  timed beside ``start`` (process start to exit, warm, medians): the interpreter alone,
  ``import numpy``, ``import numba``, and a one-line ``@njit(cache=True)`` function
  called once from its warm cache (numba's first dispatch loads its typing and target
  registries, scipy among them).  ``start`` minus the last is the package's own share.

The targets are issue 22's; ``met`` says which were met on this machine.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.control.equation_oracle import equation_step
from cnf_fuzzy_ros.model.manipulator import forward_dynamics, TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.plant import rk4
import numpy as np

TARGETS = {'sim_real_time_factor': 300.0, 'sim_over_naive': 20.0,
           'controller_step_us_median': 3.0, 'start_warm_s_median': 0.3}
AT_LEAST = frozenset({'sim_real_time_factor', 'sim_over_naive'})
DURATION = 200.0


def sim_command(out, duration, controller='cnf_af2'):
    """Return the argv of one ``cnf_fuzzy_sim`` run writing its JSON to ``out``."""
    return [sys.executable, '-m', 'cnf_fuzzy_ros.apps.simulate', '--controller', controller,
            '--duration', repr(duration), '--json', out]


def process_wall(argv, env):
    """Run ``argv`` as a process; return its wall time [s] (start to exit)."""
    start = time.perf_counter()
    subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


#: the floor's steps: name -> Python source run with ``python -c`` (cwd: the scratch dir)
FLOOR_STEPS = {
    'interpreter': 'pass',
    'import_numpy': 'import numpy',
    'import_numba': 'import numba',
    'cached_njit_call': 'import floor_kernel; floor_kernel.plus_one(1.0)',
}
FLOOR_KERNEL = ('from numba import njit\n\n\n@njit(cache=True)\n'
                'def plus_one(x):\n    return x + 1.0\n')


def start_floor(directory, env, rounds):
    """
    Time each of :data:`FLOOR_STEPS` as a process, warm; returns {step: JSON block}.

    The cached kernel is written to ``directory`` and called once first, so its Numba
    cache (``env``'s NUMBA_CACHE_DIR) is warm when it is timed.
    """
    with open(os.path.join(directory, 'floor_kernel.py'), 'w') as f:
        f.write(FLOOR_KERNEL)
    env = dict(env, PYTHONPATH=directory)
    argv = {name: [sys.executable, '-c', source] for name, source in FLOOR_STEPS.items()}
    for command in argv.values():
        process_wall(command, env)                                  # warm caches
    walls = {name: [] for name in argv}
    for _ in range(rounds):                                         # interleaved rounds
        for name, command in argv.items():
            walls[name].append(process_wall(command, env))
    return {name: {'source': FLOOR_STEPS[name],
                   'wall_s_runs': [round(v, 3) for v in runs],
                   'wall_s_median': round(statistics.median(runs), 3)}
            for name, runs in walls.items()}


def naive_run(cfg, name, duration):
    """
    One run of the paper's loop in plain numpy, tick by tick; returns (wall s, RMS error).

    The law is equation_step (cnf_law and fuzzy composed as printed), the plant the
    numpy rk4 on Eq. (1) (manipulator.forward_dynamics with F added), the torque
    clamped and held, the reference sampled per tick.
    """
    ctrl = TrackingController.from_config(cfg, name)
    arm, friction = TwoLinkArm.from_config(cfg), FrictionDisturbance.from_config(cfg, 2)
    reference = Reference.from_config(cfg)
    limit = np.array(cfg['control.torque_limit'], dtype=float)
    dt, substeps = cfg.dt, int(cfg['simulation.plant_substeps'])
    ticks = int(round(duration / dt))

    def acc(t, q, w, tau):
        return forward_dynamics(arm, q, w, tau + np.array(friction.joint_torque(t, q, w)))
    start = time.perf_counter()
    q = tuple(cfg['simulation.initial_position'])
    w = tuple(cfg['simulation.initial_velocity'])
    theta = ctrl.theta
    errors = np.empty((ticks, 2))
    for k in range(ticks):
        t = k * dt
        q_ref, qdot_ref, qddot_ref = reference.sample(t)
        errors[k] = np.subtract(q, q_ref)
        tau, theta = equation_step(ctrl, theta, q, w, q_ref, qdot_ref, qddot_ref, dt)
        tau = np.clip(tau, -limit, limit)
        q, w = rk4(acc, t, dt / substeps, substeps, q, w, tau)
    rms = np.sqrt(np.mean(errors ** 2, axis=0))
    return time.perf_counter() - start, [round(float(v), 6) for v in rms]


def run(bench_controller_step, met, rounds=3, quick=False):
    """
    Measure everything above; returns the JSON block (with ``summary`` and ``met``).

    ``bench_controller_step`` and ``met`` are benchmarks/bench.py's (it calls this).
    """
    duration = 20.0 if quick else DURATION
    block = {'rounds': rounds, 'duration_s': duration}
    with tempfile.TemporaryDirectory(prefix='cnf_fuzzy_sim_speed_') as directory:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(directory, 'numba'))
        out = os.path.join(directory, 'run.json')
        cold = process_wall(sim_command(out, 0.01), env)            # compiles every kernel
        starts = [process_wall(sim_command(out, 0.01), env) for _ in range(rounds)]
        floor = start_floor(directory, env, rounds)
        walls = [process_wall(sim_command(out, duration), env) for _ in range(rounds)]
    sim = statistics.median(walls)
    naive = [naive_run(make_config(), 'cnf_af2', duration) for _ in range(rounds)]
    naive_wall = statistics.median(wall for wall, _ in naive)
    step = bench_controller_step(make_config(), 4000 if quick else 20000, rounds)
    block['sim_200s'] = {'command': ' '.join(sim_command('out.json', duration)[1:]),
                         'wall_s_runs': [round(v, 3) for v in walls],
                         'wall_s_median': round(sim, 3),
                         'real_time_factor': round(duration / sim, 1)}
    block['naive_200s'] = {'wall_s_runs': [round(v, 3) for v, _ in naive],
                           'wall_s_median': round(naive_wall, 3),
                           'rms_error': naive[-1][1],
                           'what': 'in this process: equation_step + numpy rk4, per tick'}
    block['controller_step'] = step
    block['start'] = {'warm_s_runs': [round(v, 3) for v in starts],
                      'warm_s_median': round(statistics.median(starts), 3),
                      'cold_first_run_s': round(cold, 3),
                      'what': 'cnf_fuzzy_sim --duration 0.01 --json, process start to exit; '
                              'cold: a fresh NUMBA_CACHE_DIR'}
    block['start_floor'] = floor
    floor_s = floor['cached_njit_call']['wall_s_median']
    summary = {'sim_real_time_factor': round(duration / sim, 1),
               'sim_over_naive': round(naive_wall / sim, 1),
               'controller_step_us_median': max(v['fast_us_median'] for v in step.values()),
               'start_warm_s_median': block['start']['warm_s_median'],
               'start_cold_s': block['start']['cold_first_run_s'],
               'start_floor_s': floor_s,
               'start_above_floor_s': round(block['start']['warm_s_median'] - floor_s, 3),
               'start_target_below_floor': TARGETS['start_warm_s_median'] < floor_s}
    summary['met'] = met(summary, TARGETS, AT_LEAST) if not quick else {}
    block['targets'] = TARGETS
    block['summary'] = summary
    return block
