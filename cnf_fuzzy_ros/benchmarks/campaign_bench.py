"""
Throughput of the batch simulator against single runs, measured in the same process.

``python -m cnf_fuzzy_ros.benchmarks.campaign_bench [--runs 1000] [--duration 20]
[--single-sample 20] [--out PATH]`` prints a JSON record: N paper-arm runs through
campaigns.batch_simulation.run_batch (the four controllers in turn, each run with its
own model error sampled from +-20 % inertia and +-50 % friction), against a sample of
the same runs through core.simulation.simulate one by one, scaled to N (the JSON says
so).  Both are timed by wall clock (perf_counter) and by process CPU time
(process_time, every thread of the process): on a shared machine the wall time of
either inflates with the other users' load, so the record keeps both and the load
average at the start and at the end.  The sampled single runs are also compared with
their batch entries (to 1e-9).  Not a test: it asserts nothing.
"""

import argparse
import json
import sys
import time

from cnf_fuzzy_ros.benchmarks.bench import load_average, machine_block, out_problem
from cnf_fuzzy_ros.campaigns.batch_simulation import run_batch
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.core.controllers import CONTROLLERS
from cnf_fuzzy_ros.core.schema import make_config
from cnf_fuzzy_ros.core.simulation import simulate

#: The issue's targets for 1000 runs of 20 s at 1 kHz.
TARGETS = {'batch_wall_s': 30.0, 'speedup': 10.0}
#: The model error of every run (the Monte Carlo campaign's ranges).
MODEL_ERROR = {'inertia_scale': {'uniform': [0.8, 1.2]},
               'viscous_scale': {'uniform': [0.5, 1.5]},
               'coulomb_scale': {'uniform': [0.5, 1.5]}}
SEED = 2026


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    value = function()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def _agree(batch, single):
    """Return True if two run entries agree: floats to 1e-9 (relative above 1)."""
    if isinstance(single, dict):
        return set(batch) == set(single) and all(_agree(batch[k], single[k]) for k in single)
    if isinstance(single, list):
        return len(batch) == len(single) and all(map(_agree, batch, single))
    if isinstance(single, float) and isinstance(batch, float):
        return abs(batch - single) <= 1e-9 * max(1.0, abs(single))
    return batch == single


def run(runs=1000, duration=20.0, single_sample=20):
    """Measure and return the record (a JSON-ready dict)."""
    machine = machine_block()        # the load average before the measurements
    cfg = make_config()
    names = [list(CONTROLLERS)[i % len(CONTROLLERS)] for i in range(runs)]
    errors = ModelErrorDistribution.from_dict(MODEL_ERROR).sample(SEED, runs)
    _, warm_wall, warm_cpu = _timed(lambda: run_batch([cfg], 'cnf_af2', 0.01))
    batch, wall, cpu = _timed(lambda: run_batch([cfg] * runs, names, duration, errors))
    step = max(1, runs // single_sample)
    sample = list(range(0, runs, step))[:single_sample]
    singles, single_wall, single_cpu = _timed(lambda: [
        simulate(cfg, names[i], duration, model_error=errors[i]).summary(cfg) for i in sample])
    agree = sum(_agree(batch[i], entry) for i, entry in zip(sample, singles))
    scale = runs / len(sample)
    record = {
        'machine': machine,
        'what': (f'{runs} paper-arm runs (config/paper.yaml) of {duration:g} s at '
                 f"{cfg['simulation.control_rate']:g} Hz, controllers {', '.join(CONTROLLERS)} "
                 f'in turn, model error per run from {json.dumps(MODEL_ERROR)} (seed {SEED})'),
        'warm_up': {'wall_s': warm_wall, 'cpu_s': warm_cpu,
                    'note': 'one short run_batch first: loads (or compiles) the kernel'},
        'batch': {'runs': runs, 'wall_s': wall, 'cpu_s': cpu, 'runs_per_s': runs / wall,
                  'diverged': sum(entry['status'] != 'ok' for entry in batch)},
        'single': {'runs_timed': len(sample), 'wall_s': single_wall, 'cpu_s': single_cpu,
                   'scaled_wall_s': single_wall * scale, 'scaled_cpu_s': single_cpu * scale,
                   'runs_per_s': len(sample) / single_wall,
                   'note': f'{len(sample)} of the same runs (every {step}th) through simulate '
                           f'one by one, scaled by {scale:g} to {runs} runs'},
        'speedup_wall': (single_wall * scale) / wall,
        'speedup_cpu': (single_cpu * scale) / cpu,
        'sampled_runs_equal_to_simulate': f'{agree} of {len(sample)}',
        'targets': TARGETS,
        'note': ('wall time by perf_counter, CPU time by process_time (all threads); the '
                 'machine is a shared 2-core VM loaded by other users, so the wall times '
                 'move with their load; compare the two rows within one record'),
    }
    record['met'] = {'batch_wall_s': wall <= TARGETS['batch_wall_s'] if runs >= 1000 else None,
                     'speedup': record['speedup_wall'] >= TARGETS['speedup']}
    record['machine']['load_average_end'] = load_average()
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(prog='campaign_bench', description=__doc__.split('\n')[1])
    parser.add_argument('--runs', type=int, default=1000, help='batch size (default 1000)')
    parser.add_argument('--duration', type=float, default=20.0, help='[s] per run (20)')
    parser.add_argument('--single-sample', type=int, default=20,
                        help='single runs timed and scaled to --runs (default 20)')
    parser.add_argument('--out', metavar='PATH', help='also write the JSON record to PATH')
    args = parser.parse_args(argv)
    problems = [f'--{name.replace("_", "-")} {value}: must be >= 1'
                for name, value in (('runs', args.runs), ('single_sample', args.single_sample))
                if value < 1]
    if not args.duration > 0.0:
        problems.append(f'--duration {args.duration}: must be > 0')
    if args.out and out_problem(args.out):
        problems.append(out_problem(args.out))
    if problems:
        print(f'campaign_bench: {problems[0]}', file=sys.stderr)
        return 2
    text = json.dumps(run(args.runs, args.duration, args.single_sample), indent=2) + '\n'
    sys.stdout.write(text)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
