"""
Realtime at 1 kHz with and without each measure of issue 21, item 7, in one run.

    python -m cnf_fuzzy_ros.benchmarks.realtime_measures \
        --out docs/benchmarks/realtime_measures.json

Each round measures the floor first (ros/ping_pong.py, as ros_bench does), then one
realtime run per entry of :data:`MEASURES` (orchestration.plant_probe.run_plant with
the trajectory generator, the controller and the bag recorder, as ros_bench's
``realtime``), the order rotated from round to round so that no measure always runs
first or last on a machine whose load drifts.  Reported per measure: the medians over
the rounds of the late fraction (a command after the next plant step) and of
state -> command p50/p99, and the median of its paired difference to ``baseline`` in
the same round; with each, whether late <= max(0.1 %, 2 x the floor's fraction of
round trips over 1 ms) (benchmarks.ros_bench.late_bound) holds.

Measures (ros.loop_tuning, ros.transport):

* ``gc_freeze``: CNF_FUZZY_GC=freeze for every node and the plant's loop;
* ``cpu_affinity``: the plant (this process) on CPU 0, the controller on CPU 1;
* ``sched_fifo``: SCHED_FIFO 50 for the plant's and the controller's threads, when
  the kernel permits it (``sched_fifo_permitted`` says whether it did);
* ``all``: the three together.

Preallocated messages are already what the nodes do (the controller fills one
Float64MultiArray per publisher, the plant packs serialized bytes); ``preallocation``
times, in this process, what a message built per period would cost instead.
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

from cnf_fuzzy_ros.benchmarks.bench import emit_record, out_problem
from cnf_fuzzy_ros.benchmarks.ros_bench import bench_ping_pong, environment, FIFO_PRIORITY
from cnf_fuzzy_ros.benchmarks.ros_bench import late_bound, run_plant
from cnf_fuzzy_ros.evaluation.provenance import machine_block
from cnf_fuzzy_ros.params.parameter_files import default_config
from cnf_fuzzy_ros.ros.loop_tuning import AFFINITY_VARIABLE, GC_VARIABLE
from cnf_fuzzy_ros.ros.transport import multiarray, set_thread_priority

AFFINITY = 'plant_sim:0,cnf_controller:1'
MEASURES = {
    'baseline': ({}, 0),
    'gc_freeze': ({GC_VARIABLE: 'freeze'}, 0),
    'cpu_affinity': ({AFFINITY_VARIABLE: AFFINITY}, 0),
    'sched_fifo': ({}, FIFO_PRIORITY),
    'all': ({GC_VARIABLE: 'freeze', AFFINITY_VARIABLE: AFFINITY}, FIFO_PRIORITY),
}


def fifo_permitted():
    """Return None if this process may take SCHED_FIFO, else the kernel's refusal."""
    refused = set_thread_priority(1)
    set_thread_priority(0)
    return refused


def preallocation(repeats=20000, joints=2, internals=25):
    """Time building the two messages of a period anew against filling preallocated ones."""
    command, inside = multiarray('joints', joints), multiarray('internals', internals)
    values, more = [0.5] * joints, [0.25] * internals

    def fresh():
        a, b = multiarray('joints', joints), multiarray('internals', internals)
        a.data, b.data = values, more

    def reused():
        command.data, inside.data = values, more
    out = {}
    for name, call in (('fresh_us', fresh), ('preallocated_us', reused)):
        start = time.perf_counter()
        for _ in range(repeats):
            call()
        out[name] = round((time.perf_counter() - start) / repeats * 1e6, 2)
    return out


def one_run(config, env, logs, name, duration):
    """One realtime run with measure ``name``; return its figures (or its error)."""
    extra, priority = MEASURES[name]
    try:
        result = run_plant(config, 'realtime', duration, {**env, **extra},
                           os.path.join(logs, name), 'recording', priority=priority)
    except RuntimeError as error:
        return {'error': str(error)}
    finally:
        for key in extra:
            os.environ.pop(key, None)   # run_plant puts the run's variables here
    ms = result['state_to_command_ms']
    return {'late_fraction': result['late_fraction'], 'periods': result['periods'],
            'p50_ms': ms.get('p50'), 'p99_ms': ms.get('p99'),
            'sched_fifo': result['sched_fifo'], 'plant_gc': result['plant_gc'],
            'plant_gc_collections': result['plant_gc_collections'],
            'plant_cpus': result['plant_cpus'],
            'bag_complete': result.get('bag', {}).get('complete'),
            'bag_incomplete': result.get('bag', {}).get('incomplete')}


def median(values):
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def summarize(rounds, names):
    """Return per measure the medians, the paired difference to baseline, the bound met."""
    floor = median([r['floor'].get('fraction_over_1ms') for r in rounds])
    bound = late_bound(floor)
    out = {'floor_fraction_over_1ms': floor, 'late_fraction_bound': bound}
    for name in names:
        runs = [r['runs'][name] for r in rounds]
        late = median([r.get('late_fraction') for r in runs])
        diffs = [r['runs'][name].get('late_fraction') - r['runs']['baseline']['late_fraction']
                 for r in rounds if r['runs'][name].get('late_fraction') is not None
                 and r['runs']['baseline'].get('late_fraction') is not None]
        out[name] = {'late_fraction': late, 'late_fraction_runs': [
            r.get('late_fraction') for r in runs],
            'late_minus_baseline': median(diffs),
            'p50_ms': median([r.get('p50_ms') for r in runs]),
            'p99_ms': median([r.get('p99_ms') for r in runs]),
            'bags_complete': all(r.get('bag_complete') is True for r in runs),
            'met': None if late is None else late <= bound}
    return out


def run(repeats=3, duration=20.0, names=tuple(MEASURES)):
    """Run ``repeats`` rounds of the floor and every measure; return the JSON record."""
    config = default_config()
    env = environment()
    refused = fifo_permitted()
    names = [n for n in names if refused is None or MEASURES[n][1] == 0]
    rounds = []
    with tempfile.TemporaryDirectory(prefix='realtime_measures_') as logs:
        for index in range(repeats):
            order = names[index % len(names):] + names[:index % len(names)]
            entry = {'order': order, 'floor': bench_ping_pong(env, 5000), 'runs': {}}
            for name in order:
                entry['runs'][name] = one_run(config, env, os.path.join(logs, f'r{index}'),
                                              name, duration)
                print(json.dumps({'round': index, name: entry['runs'][name]}),
                      file=sys.stderr, flush=True)
            rounds.append(entry)
    return {'command': 'python -m cnf_fuzzy_ros.benchmarks.realtime_measures ' +
                       ' '.join(sys.argv[1:]), 'machine': machine_block(),
            'duration_s': duration, 'repeats': repeats, 'measures': names,
            'affinity': AFFINITY, 'fifo_priority': FIFO_PRIORITY,
            'sched_fifo_permitted': refused is None, 'sched_fifo_refused': refused,
            'ros_domain_id': int(env['ROS_DOMAIN_ID']), 'cpus': os.cpu_count(),
            'load_average_at_end': [round(v, 2) for v in os.getloadavg()],
            'note': 'medians of the rounds; the measures interleaved in each round, order '
                    'rotated; 2-core machine shared with other agents (noisy)',
            'preallocation': preallocation(),
            'summary': summarize(rounds, names), 'rounds': rounds}


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog='python -m cnf_fuzzy_ros.benchmarks.realtime_measures',
        description=__doc__.strip().splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--duration', type=float, default=20.0, help='s per realtime run')
    parser.add_argument('--measures', nargs='+', default=list(MEASURES), choices=MEASURES)
    parser.add_argument('--out', help='also write the JSON record here')
    args = parser.parse_args(argv)
    if 'baseline' not in args.measures:
        parser.error('--measures must include baseline (the paired comparison)')
    problem = out_problem(args.out) if args.out else None
    if problem:                         # before the runs: minutes are not lost to a bad path
        print(f'realtime_measures: {problem}', file=sys.stderr)
        return 2
    return emit_record(run(args.repeats, args.duration, args.measures), args.out,
                       'realtime_measures')


if __name__ == '__main__':
    sys.exit(main())
