"""
Throughput of the batch simulator against single runs, measured in the same process.

``python -m cnf_fuzzy_ros.benchmarks.campaign_bench [--runs 1000] [--duration 20]
[--single-sample 20] [--out PATH]`` prints a JSON record: N paper-arm runs through
sim.batch_simulation.run_batch (the four controllers in turn, each run with its
own model error sampled from +-20 % inertia and +-50 % friction), against a sample of
the same runs through sim.simulation.simulate one by one, scaled to N (the JSON says
so).  The sample takes runs of every controller (:func:`sample_per_controller`), and
each controller's time is scaled to its own runs before the sum
(:func:`scaled_to_batch`): the controllers cost differently, so a pooled scale would
weigh them by their share of the sample.  Both are timed by wall clock (perf_counter)
and by process CPU time (process_time, every thread of the process): on a shared
machine the wall time of either inflates with the other users' load, so the record
keeps both and the load average at the start and at the end.  Every sampled single
run is also compared with its batch entry (to 1e-9), per controller.

The record's ``campaign_scale`` block (:func:`scale_runs`) times whole Monte Carlo
campaigns in this same process, through campaigns.montecarlo.run_campaign as
``cnf_fuzzy_montecarlo`` runs them (results streamed to a campaigns.run_store file,
percentiles read back): ``--scale-runs`` paper-arm runs of ``--scale-duration`` s (the
compiled batch), with the resident memory (VmRSS) sampled as the runs
pass 10 %, 50 % and 100 % and the peak (VmHWM), so a flat memory shows; and
``--ur5e-runs`` runs of the UR5e URDF of ``--ur5e-duration`` s (Pinocchio, per run), both
in ``--processes`` local processes (one thread each, campaigns.scale_out), and, beside
them in the same record, ``--in-process-runs`` of the same paper-arm campaign in this
process (the batch kernel's Numba threads), the way the two compare.  Memory: this
process's, and the pool processes' summed as the runs pass and their largest peak.
Not a test: it asserts nothing.
"""

import argparse
import json
import math
import os
import resource
import sys
import time

from cnf_fuzzy_ros.benchmarks import campaign_floor
from cnf_fuzzy_ros.benchmarks.bench import emit_record, out_problem
from cnf_fuzzy_ros.campaigns import montecarlo
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.evaluation.provenance import load_average, machine_block
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import robot_file, UR5E_URDF
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
from cnf_fuzzy_ros.sim.simulation import simulate

#: The issue's targets for 1000 runs of 20 s at 1 kHz.
TARGETS = {'batch_wall_s': 30.0, 'speedup': 10.0}
#: Issue 23's targets for whole campaigns [s of wall time, on 2 cores]: 100 000 paper-arm
#: runs of 20 s, 1000 UR5e runs of 10 s.
SCALE_TARGETS = {'paper': {'runs': 100000, 'duration_s': 20.0, 'wall_s': 300.0},
                 'ur5e': {'runs': 1000, 'duration_s': 10.0, 'wall_s': 200.0}}
#: The fractions of a campaign's runs at which its resident memory is sampled.
RSS_POINTS = (0.1, 0.5, 1.0)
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


def sample_per_controller(names, size):
    """
    Return {controller: run indices} of the single runs to time, every controller included.

    ``names`` is each batch run's controller.  Each controller present gets
    ceil(``size`` / its number of controllers) runs (all its runs if it has fewer),
    evenly spaced over its own runs, so neither the controllers' turn order nor the
    batch size can leave one out; the total may exceed ``size`` to keep one each.
    """
    runs_of = {}
    for i, name in enumerate(names):
        runs_of.setdefault(name, []).append(i)
    each = max(1, math.ceil(size / max(1, len(runs_of))))
    sample = {}
    for name, indices in runs_of.items():
        k = min(len(indices), each)
        sample[name] = [indices[(j * len(indices)) // k] for j in range(k)]
    return sample


def _scaled(block, key):
    """Return one controller's timed ``key`` scaled to its runs in the batch."""
    return block[key] * block['runs'] / block['runs_timed']


def scaled_to_batch(blocks, key):
    """
    Return the batch's estimate of ``key``: each controller's timed runs scaled to its runs.

    ``blocks``: controller -> {'runs', 'runs_timed', key}.  A stratified estimate: each
    controller's timed runs stand for its own runs only, so a controller that costs
    more is weighted by its share of the batch, not by its share of the sample.
    """
    return sum(_scaled(block, key) for block in blocks.values())


def children_memory_mb():
    """
    Return (summed VmRSS, largest VmHWM) of this process's child processes [MB].

    (0, 0) if there are none or /proc does not say.  The peak is read from /proc, not from
    getrusage(RUSAGE_CHILDREN): Linux keeps in a spawned child's ru_maxrss the size it had
    as a fork of this process before its exec, so that figure is never below this process's
    own resident size at the fork.
    """
    pids = []
    try:
        for task in os.listdir('/proc/self/task'):
            with open(f'/proc/self/task/{task}/children', encoding='ascii') as stream:
                pids += stream.read().split()
    except OSError:
        return 0.0, 0.0
    sizes = [memory_mb(pid) for pid in pids]
    return (sum(rss or 0.0 for rss, _ in sizes),
            max((peak or 0.0 for _, peak in sizes), default=0.0))


def memory_mb(pid='self'):
    """Return (VmRSS, VmHWM) of process ``pid`` [MB], from /proc/PID/status (else None)."""
    values = {}
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as stream:
            for line in stream:
                key, _, rest = line.partition(':')
                if key in ('VmRSS', 'VmHWM'):
                    values[key] = int(rest.split()[0]) / 1024.0     # kB
    except OSError:
        pass
    return values.get('VmRSS'), values.get('VmHWM')


def campaign_run(source, controller, runs, duration, processes=1, chunk_size=50):
    """
    Time one campaign through montecarlo.run_campaign and summarise, in this process.

    One run of the campaign goes first, untimed (``warm_up_wall_s``).  Returns the
    block: runs, wall and CPU time (``cpu_s`` this process's,
    ``children_cpu_s`` the pool processes' with ``processes`` > 1), runs/s, diverged
    runs, the resident memory at :data:`RSS_POINTS` of the runs and its peak, and the
    size of the run file.
    """
    distribution = ModelErrorDistribution.from_yaml(
        montecarlo.default_distribution_path())
    campaign = montecarlo.make_campaign([source], controller, runs, duration, SEED,
                                        distribution)
    marks = sorted({max(1, int(round(f * runs))) for f in RSS_POINTS})
    rss, pool_rss, pool_peak = {}, {}, [0.0]

    def progress(done, total, eta):
        while marks and done >= marks[0]:
            mark = str(marks.pop(0))
            rss[mark] = round(memory_mb()[0] or 0.0, 1)
            if processes > 1:
                summed, peak = children_memory_mb()
                pool_rss[mark] = round(summed, 1)
                pool_peak[0] = max(pool_peak[0], peak)
    # one run here first, untimed: compiles the campaign's kernels into Numba's cache if
    # they are not there, so that the timed processes load them (a checkout compiles once)
    warm_up = time.perf_counter()
    montecarlo.run_chunk(campaign, [(0, 0)])
    warm_up = time.perf_counter() - warm_up
    rss_start = memory_mb()[0]
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    start, cpu = time.perf_counter(), time.process_time()
    by_pair = montecarlo.run_campaign(campaign, chunk_size, progress=progress,
                                      processes=processes)
    results = montecarlo.summarise(campaign, by_pair)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    done = resource.getrusage(resource.RUSAGE_CHILDREN)
    children = (done.ru_utime + done.ru_stime) - (children.ru_utime + children.ru_stime)
    store = by_pair[0].store
    block = {'runs': runs, 'duration_s': duration, 'controller': controller,
             'processes': processes, 'chunk_size': chunk_size, 'warm_up_wall_s': warm_up,
             'wall_s': wall,
             'cpu_s': cpu, 'children_cpu_s': children, 'runs_per_s': runs / wall,
             'diverged': sum(r['diverged'] for r in results),
             'rss_mb_at_start': round(rss_start or 0.0, 1), 'rss_mb_at_runs': rss,
             'peak_rss_mb': round(memory_mb()[1] or 0.0, 1),
             'pool_rss_mb_at_runs': pool_rss,
             'pool_peak_rss_mb': round(pool_peak[0], 1) if processes > 1 else None,
             'run_file_bytes': store.size_bytes(),
             'rms_error_p95': results[0]['metrics']['rms_error']['p95']}
    store.close()
    return block


def scale_runs(paper_runs, paper_duration, ur5e_runs, ur5e_duration, processes,
               in_process_runs=0):
    """
    Return the ``campaign_scale`` block: the paper-arm and the UR5e campaigns, timed.

    Both in ``processes`` local processes; ``in_process_runs`` (0: none) of the paper-arm
    campaign also in this process, for comparison (``paper_in_process``).
    """
    block = {'load_average_start': load_average()}
    if paper_runs:
        block['paper'] = campaign_run(montecarlo.config_source(None), 'cnf_af2', paper_runs,
                                      paper_duration, processes)
    if in_process_runs:
        block['paper_in_process'] = campaign_run(montecarlo.config_source(None), 'cnf_af2',
                                                 in_process_runs, paper_duration)
    if paper_runs:
        source = montecarlo.config_source(None)
        errors = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path()) \
            .sample(SEED, campaign_floor.RUNS_TIMED, n_joints=2)
        floor = campaign_floor.measure(
            int(round(paper_duration * source.config()['simulation.control_rate'])), errors)
        floor['wall_s_for_runs'] = campaign_floor.floor_wall_s(floor, paper_runs, processes)
        floor['cores'] = processes
        block['paper_floor'] = floor
    if ur5e_runs:
        block['ur5e'] = campaign_run(montecarlo.config_source(None, robot_file(UR5E_URDF)),
                                     'cnf_af2', ur5e_runs, ur5e_duration, processes)
        block['ur5e']['urdf'] = os.path.relpath(robot_file(UR5E_URDF))
    block['targets'] = SCALE_TARGETS
    block['met'] = {
        arm: (block[arm]['wall_s'] <= target['wall_s']
              if arm in block and block[arm]['runs'] >= target['runs']
              and block[arm]['duration_s'] >= target['duration_s'] else None)
        for arm, target in SCALE_TARGETS.items()}
    block['load_average_end'] = load_average()
    block['note'] = ('the campaigns of cnf_fuzzy_montecarlo (run_campaign + summarise, '
                     'results streamed to a temporary runs file) in `processes` local '
                     'processes of one thread each (cnf_fuzzy_montecarlo --processes N), the '
                     'paper arm also in this process (paper_in_process: the batch kernel on '
                     'Numba threads), controller cnf_af2, the default distribution '
                     f'(config/campaigns/robustness.yaml), seed {SEED}; memory: VmRSS of this '
                     'process and the summed VmRSS of the pool processes as the runs pass '
                     f'{", ".join(f"{100 * f:g} %" for f in RSS_POINTS)}, this process\'s '
                     'peak (VmHWM, which includes the batch/single comparison run before '
                     'and, in a checkout whose Numba cache is cold, compiling the kernels) '
                     'and the largest peak of a pool process (its VmHWM, read with its VmRSS '
                     'as the runs pass those points); '
                     'met (judged on the pooled runs) is None for a campaign smaller than '
                     'its target')
    return block


def run(runs=1000, duration=20.0, single_sample=20, scale=None):
    """
    Measure and return the record (a JSON-ready dict).

    ``scale``: None, or the arguments of :func:`scale_runs` (the ``campaign_scale``
    block, measured after the rest).
    """
    machine = machine_block()        # the load average before the measurements
    cfg = make_config()
    names = [list(CONTROLLERS)[i % len(CONTROLLERS)] for i in range(runs)]
    errors = ModelErrorDistribution.from_dict(MODEL_ERROR).sample(SEED, runs)
    _, warm_wall, warm_cpu = _timed(lambda: (run_batch([cfg], 'cnf_af2', 0.01), [
        simulate(cfg, name, 0.01) for name in CONTROLLERS]))
    batch, wall, cpu = _timed(lambda: run_batch([cfg] * runs, names, duration, errors))
    sample = sample_per_controller(names, single_sample)
    blocks = {}
    for name, indices in sample.items():
        singles, single_wall, single_cpu = _timed(lambda indices=indices: [
            simulate(cfg, names[i], duration, model_error=errors[i]).summary(cfg)
            for i in indices])
        agree = sum(_agree(batch[i], entry) for i, entry in zip(indices, singles))
        blocks[name] = {'runs': names.count(name), 'runs_timed': len(indices),
                        'runs_timed_indices': indices, 'wall_s': single_wall,
                        'cpu_s': single_cpu, 'equal_to_batch': f'{agree} of {len(indices)}',
                        'agree': agree}
    for block in blocks.values():
        block['scaled_wall_s'], block['scaled_cpu_s'] = (_scaled(block, 'wall_s'),
                                                         _scaled(block, 'cpu_s'))
    timed = sum(block['runs_timed'] for block in blocks.values())
    agree = sum(block.pop('agree') for block in blocks.values())
    single_wall = sum(block['wall_s'] for block in blocks.values())
    single_cpu = sum(block['cpu_s'] for block in blocks.values())
    scaled_wall, scaled_cpu = scaled_to_batch(blocks, 'wall_s'), scaled_to_batch(blocks, 'cpu_s')
    each = ', '.join(f"{block['runs_timed']} {name}" for name, block in blocks.items())
    record = {
        'machine': machine,
        'what': (f'{runs} paper-arm runs (config/paper.yaml) of {duration:g} s at '
                 f"{cfg['simulation.control_rate']:g} Hz, controllers {', '.join(CONTROLLERS)} "
                 f'in turn, model error per run from {json.dumps(MODEL_ERROR)} (seed {SEED})'),
        'warm_up': {'wall_s': warm_wall, 'cpu_s': warm_cpu,
                    'note': 'one short run_batch and one short simulate per controller first: '
                            'loads (or compiles) the batch and the single-run kernels'},
        'batch': {'runs': runs, 'wall_s': wall, 'cpu_s': cpu, 'runs_per_s': runs / wall,
                  'diverged': sum(entry['status'] != 'ok' for entry in batch)},
        'single': {'runs_timed': timed, 'wall_s': single_wall, 'cpu_s': single_cpu,
                   'scaled_wall_s': scaled_wall, 'scaled_cpu_s': scaled_cpu,
                   'runs_per_s': timed / single_wall,
                   'controllers_compared': list(blocks),
                   'per_controller': blocks,
                   'note': f'{timed} of the same runs ({each}, evenly spaced over each '
                           "controller's runs) through simulate one by one; each controller's "
                           f'time scaled by its runs / its timed runs, summed to {runs} runs'},
        'speedup_wall': scaled_wall / wall,
        'speedup_cpu': scaled_cpu / cpu,
        'sampled_runs_equal_to_simulate': f'{agree} of {timed}',
        'targets': TARGETS,
        'note': ('wall time by perf_counter, CPU time by process_time (all threads); the '
                 'machine is a shared 2-core VM loaded by other users, so the wall times '
                 'move with their load; compare the two rows within one record'),
    }
    record['met'] = {'batch_wall_s': wall <= TARGETS['batch_wall_s'] if runs >= 1000 else None,
                     'speedup': record['speedup_wall'] >= TARGETS['speedup']}
    if scale is not None:
        record['campaign_scale'] = scale_runs(*scale)
    record['machine']['load_average_end'] = load_average()
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(prog='campaign_bench', description=__doc__.split('\n')[1])
    parser.add_argument('--runs', type=int, default=1000, help='batch size (default 1000)')
    parser.add_argument('--duration', type=float, default=20.0, help='[s] per run (20)')
    parser.add_argument('--single-sample', type=int, default=20,
                        help='single runs timed and scaled to --runs, split evenly over the '
                             'controllers, at least one each (default 20)')
    defaults = SCALE_TARGETS
    parser.add_argument('--scale-runs', type=int, default=defaults['paper']['runs'],
                        help='paper-arm runs of the whole-campaign measurement (default '
                        f"{defaults['paper']['runs']}; 0 leaves it out)")
    parser.add_argument('--scale-duration', type=float,
                        default=defaults['paper']['duration_s'], help='[s] per run (20)')
    parser.add_argument('--ur5e-runs', type=int, default=defaults['ur5e']['runs'],
                        help=f"UR5e runs (default {defaults['ur5e']['runs']}; 0 leaves it out)")
    parser.add_argument('--ur5e-duration', type=float,
                        default=defaults['ur5e']['duration_s'], help='[s] per run (10)')
    parser.add_argument('--processes', type=int, default=os.cpu_count() or 1,
                        help='local processes of the paper-arm and UR5e campaigns (default: '
                             'the CPUs)')
    parser.add_argument('--in-process-runs', type=int, default=20000,
                        help='paper-arm runs of the same campaign in this process, for '
                             'comparison (default 20000; 0 leaves it out)')
    parser.add_argument('--out', metavar='PATH', help='also write the JSON record to PATH')
    args = parser.parse_args(argv)
    problems = [f'--{name.replace("_", "-")} {value}: must be >= 1'
                for name, value in (('runs', args.runs), ('single_sample', args.single_sample))
                if value < 1]
    problems += [f'--{name.replace("_", "-")} {value}: must be >= {low}'
                 for name, value, low in (('scale_runs', args.scale_runs, 0),
                                          ('ur5e_runs', args.ur5e_runs, 0),
                                          ('in_process_runs', args.in_process_runs, 0),
                                          ('processes', args.processes, 1)) if value < low]
    for name in ('duration', 'scale_duration', 'ur5e_duration'):
        if not getattr(args, name) > 0.0:
            problems.append(f'--{name.replace("_", "-")} {getattr(args, name)}: must be > 0')
    if args.out and out_problem(args.out):
        problems.append(out_problem(args.out))
    if problems:
        print(f'campaign_bench: {problems[0]}', file=sys.stderr)
        return 2
    scale = (args.scale_runs, args.scale_duration, args.ur5e_runs, args.ur5e_duration,
             args.processes, args.in_process_runs)
    return emit_record(run(args.runs, args.duration, args.single_sample, scale), args.out,
                       'campaign_bench')


if __name__ == '__main__':
    sys.exit(main())
