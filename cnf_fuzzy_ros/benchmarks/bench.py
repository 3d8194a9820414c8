"""
Benchmarks (not timed tests): print JSON with medians, alternatives compared in one run.

    python -m cnf_fuzzy_ros.benchmarks.bench            # controller step and offline run
    python -m cnf_fuzzy_ros.benchmarks.bench --quick    # fewer repeats, 2 s 6-DOF runs
    python -m cnf_fuzzy_ros.benchmarks.bench --ros      # also the DDS measurements (ros_bench)
    python -m cnf_fuzzy_ros.benchmarks.bench --ros-extended   # and SCHED_FIFO, single executor
    python -m cnf_fuzzy_ros.benchmarks.bench --bags     # also bag recording and analysis
    python -m cnf_fuzzy_ros.benchmarks.bench --out docs/bench.json   # also store the record
    python -m cnf_fuzzy_ros.benchmarks.bench --sim-speed   # only issue 22's (sim_speed.py)

Each is measured on the paper arm (``model.source: paper``, the law kernel with its M,
C qdot + G compiled in the same call) and
on the 6-DOF UR5e of ``config/robots/ur5e.urdf`` (``model.source: urdf``, through
Pinocchio) under both ``fuzzy.structure`` values; ``summary`` holds the worst controller
of each, and ``summary.met`` says which of :data:`TARGETS` were met.

The JSON starts with a ``machine`` block (platform, Python, CPU count, load average at
start and end, UTC date, git commit of the package) so that a stored record says where
and on what code it was measured.
"""

import argparse
import json
import os
import statistics
import sys
import time

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, equation_step, TrackingController
from cnf_fuzzy_ros.evaluation.provenance import git_commit, load_average, machine_block
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import robot_file, SOURCE_ROOT, UR5E_URDF
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np

TARGETS = {'controller_step_us_median': 10.0, 'paper_run_wall_s_median': 0.2,
           'ur5e_controller_step_us_median': 40.0, 'ur5e_run_real_time_factor': 20.0}
#: Targets that are a floor (measured >= target); every other one is a ceiling.
AT_LEAST = frozenset({'ur5e_run_real_time_factor'})
#: The shipped 6-DOF arm the n-joint measurements run on.
FUZZY_STRUCTURES = ('paper', 'per_joint')


def ur5e_config(structure='paper', **values):
    """Return the Config of the UR5e URDF (any-arm defaults) with ``fuzzy.structure``."""
    return make_config({'model.source': 'urdf', 'model.urdf': robot_file(UR5E_URDF),
                        'fuzzy.structure': structure, **values})


def met(summary, targets=None, at_least=None):
    """Return {target: measured value meets it} for every target ``summary`` holds."""
    targets = TARGETS if targets is None else targets
    at_least = AT_LEAST if at_least is None else at_least
    return {name: (summary[name] >= target if name in at_least else summary[name] <= target)
            for name, target in targets.items() if summary.get(name) is not None}


def _inputs(count, n_joints=2, seed=3):
    # q, qdot, q_ref, qdot_ref, qddot_ref of n joints each (the paper arm's as before)
    rng = np.random.default_rng(seed)
    rows = rng.uniform(-0.3, 0.3, size=(count, 5, n_joints))
    return [[tuple(float(v) for v in row) for row in sample] for sample in rows]


def time_per_call(fn, samples, repeats):
    """Median over ``repeats`` of the mean time per call of ``fn(*sample)`` [us]."""
    results = []
    for _ in range(repeats):
        start = time.perf_counter()
        for sample in samples:
            fn(*sample)
        results.append((time.perf_counter() - start) / len(samples) * 1e6)
    return statistics.median(results), results


def bench_controller_step(cfg, count=20000, repeats=7):
    """
    Median step time of every controller: its step and the numpy equations.

    ``fast_us_median`` is TrackingController.step (one call of the compiled law; on an
    arm other than the paper's with Pinocchio's M and C qdot + G before it);
    ``numpy_equations_us_median`` is
    controllers.equation_step, the composition of the equations, on a tenth of the
    samples.
    """
    samples = _inputs(count, cfg.n_joints)
    out = {}
    for name in CONTROLLERS:
        ctrl = TrackingController.from_config(cfg, name)
        fast, runs = time_per_call(lambda *a: ctrl.step(*a, 1e-3), samples, repeats)
        oracle = TrackingController.from_config(cfg, name)
        state = {'theta': oracle.theta}

        def numpy_step(*args):
            _, state['theta'] = equation_step(oracle, state['theta'], *args, 1e-3)
        slow, _ = time_per_call(numpy_step, samples[:count // 10], max(3, repeats // 2))
        out[name] = {'fast_us_median': round(fast, 3), 'fast_us_runs': [round(r, 3) for r in runs],
                     'numpy_equations_us_median': round(slow, 3),
                     'speedup': round(slow / fast, 1)}
    return out


def bench_paper_run(cfg, repeats=5, duration=None):
    """
    Wall time of one offline run per controller (median of ``repeats``).

    ``duration`` [s] defaults to simulation.duration (20 s at 1 kHz); the real-time
    factor is the simulated time over that median.  ``cpu_s_median`` is the process
    time of the whole simulate() call (set-up and series included), which other
    processes on a loaded machine inflate less than the wall time.
    """
    duration = float(cfg['simulation.duration'] if duration is None else duration)
    out = {}
    for name in CONTROLLERS:
        results, cpus = [], []
        for _ in range(repeats):
            start = time.process_time()
            results.append(simulate(cfg, name, duration))
            cpus.append(time.process_time() - start)
        walls = [r.wall_time for r in results]
        median = statistics.median(walls)
        out[name] = {'wall_s_median': round(median, 4),
                     'wall_s_runs': [round(w, 4) for w in walls],
                     'cpu_s_median': round(statistics.median(cpus), 4),
                     'real_time_factor': round(duration / median, 1),
                     'status': results[-1].status}
    return out


def bench_ur5e(quick=False):
    """
    Measure the 6-DOF UR5e: controller step and offline run, under each fuzzy structure.

    The run is 20 s at 1 kHz (2 s with ``quick``); returns the JSON block and the
    summary entries (worst controller and structure).
    """
    duration = 2.0 if quick else 20.0
    block = {'urdf': os.path.relpath(robot_file(UR5E_URDF), SOURCE_ROOT),
             'run_duration_s': duration, 'controller_step': {}, 'run': {}}
    for structure in FUZZY_STRUCTURES:
        cfg = ur5e_config(structure)
        block['joints'] = list(cfg.joints)
        block['controller_step'][structure] = bench_controller_step(
            cfg, 500 if quick else 5000, 3 if quick else 7)
        block['run'][structure] = bench_paper_run(cfg, 1 if quick else 3, duration)
    steps = [v for per in block['controller_step'].values() for v in per.values()]
    runs = [v for per in block['run'].values() for v in per.values()]
    summary = {'ur5e_controller_step_us_median': max(v['fast_us_median'] for v in steps),
               'ur5e_numpy_equations_us_median':
                   max(v['numpy_equations_us_median'] for v in steps),
               'ur5e_run_wall_s_median': max(v['wall_s_median'] for v in runs),
               'ur5e_run_cpu_s_median': max(v['cpu_s_median'] for v in runs),
               'ur5e_run_real_time_factor': min(v['real_time_factor'] for v in runs),
               'ur5e_run_duration_s': duration}
    return block, summary


def out_problem(path):
    """Return why ``--out PATH`` cannot be written (one line), or None."""
    directory = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f'--out {path}: is a directory; give a file path for the JSON record'
    if not os.path.isdir(directory):
        return f'--out {path}: directory {directory} does not exist'
    if not os.access(directory, os.W_OK):
        return f'--out {path}: directory {directory} is not writable'
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(prog='cnf_fuzzy_bench', description=__doc__.split('\n')[1])
    parser.add_argument('--ros', action='store_true',
                        help="also measure over DDS (issue 11's set, medians of 3 rounds)")
    parser.add_argument('--ros-extended', action='store_true',
                        help='--ros and also SCHED_FIFO and the SingleThreadedExecutor')
    parser.add_argument('--bags', action='store_true', help='also measure bag record/analyse')
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke run)')
    parser.add_argument('--sim-speed', action='store_true',
                        help="only issue 22's speed measurements (benchmarks/sim_speed.py)")
    parser.add_argument('--out', metavar='PATH',
                        help='also write the JSON record to PATH (a file)')
    args = parser.parse_args(argv)
    if args.out:
        problem = out_problem(args.out)
        if problem:
            print(f'cnf_fuzzy_bench: {problem}', file=sys.stderr)
            return 2
    if args.sim_speed:
        return _sim_speed(args, argv)
    cfg = make_config()
    report = {'machine': machine_block(), 'targets': TARGETS}
    step = bench_controller_step(cfg, 2000 if args.quick else 20000, 3 if args.quick else 7)
    run = bench_paper_run(cfg, 1 if args.quick else 5)
    report['controller_step'] = step
    report['paper_run_20s'] = run
    report['ur5e'], ur5e_summary = bench_ur5e(args.quick)
    summary = {
        'controller_step_us_median': max(v['fast_us_median'] for v in step.values()),
        'paper_run_wall_s_median': max(v['wall_s_median'] for v in run.values()),
        'paper_run_cpu_s_median': max(v['cpu_s_median'] for v in run.values()),
        **ur5e_summary,
        'note': 'worst controller (and fuzzy structure on the UR5e); medians; '
                '2-core shared machine, expect noise',
    }
    summary['met'] = met(summary)
    report['summary'] = summary
    if args.ros or args.ros_extended:
        from cnf_fuzzy_ros.benchmarks import ros_bench
        report['ros'] = ros_bench.run(quick=args.quick, extended=args.ros_extended)
    if args.bags:
        from cnf_fuzzy_ros.benchmarks import bag_bench
        report['bags'] = bag_bench.run()
    report['machine']['load_average_end'] = load_average()
    return emit_record(report, args.out)


def emit_record(report, out, program='cnf_fuzzy_bench'):
    """
    Print the JSON record and, with ``--out``, store it; returns the exit status 0.

    The benchmarks' one way out: ``out`` was checked by :func:`out_problem` before the
    measurement, so a long run is not lost to a bad path.
    """
    text = json.dumps(report, indent=2) + '\n'
    sys.stdout.write(text)
    if out:
        with open(out, 'w', encoding='utf-8') as stream:
            stream.write(text)
        print(f'{program}: record written to {out}', file=sys.stderr)
    return 0


def _sim_speed(args, argv):
    """Run benchmarks/sim_speed.py; print (and with --out store) its stamped record."""
    from cnf_fuzzy_ros.benchmarks import sim_speed
    command = 'python -m cnf_fuzzy_ros.benchmarks.bench ' + ' '.join(
        sys.argv[1:] if argv is None else argv)
    report = {'provenance': {'command': command.strip(), 'commit': git_commit(),
                             'machine': machine_block()}}
    report['sim_speed'] = sim_speed.run(bench_controller_step, met, quick=args.quick)
    report['provenance']['machine']['load_average_end'] = load_average()
    return emit_record(report, args.out)


if __name__ == '__main__':
    sys.exit(main())
