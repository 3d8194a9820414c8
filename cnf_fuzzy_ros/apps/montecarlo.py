"""
Monte Carlo over model error (``cnf_fuzzy_montecarlo``): what error do the gains survive.

    cnf_fuzzy_montecarlo --config config/paper.yaml config/tuned.yaml --runs 1000 --out mc/
    cnf_fuzzy_montecarlo --urdf config/robots/ur5e.urdf --runs 100 --scheduler tcp://h:8786
    cnf_fuzzy_montecarlo --replay mc/cases.json --case 3     # re-run one stored case

The model error is drawn from ``--distribution`` (default
config/campaigns/robustness.yaml: per joint +-20 % inertia, +-10 % mass, +-50 % friction,
encoder noise); run i of every
controller and configuration meets sample i of ``--seed``.  The JSON goes to ``--json``
(else stdout); ``--out`` gets report.md, one ECDF + histogram PNG per metric, the
campaign JSON, cases.json (the worst runs, each with its replay command) and runs.npy
(every run's row, campaigns.run_store: the results stream there as chunks finish, so
the memory stays flat however many runs).  ``--processes N`` runs the chunks in N
local processes (a URDF arm's runs step Pinocchio one by one); the progress on stderr
gives runs/s and the ETA.
"""

import argparse
import json
import os
import shlex
import sys
import time

from cnf_fuzzy_ros.campaigns import montecarlo
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.campaigns.scale_out import connect, format_progress, Placement
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.report import montecarlo_report
from cnf_fuzzy_ros.report.interactive_campaigns import montecarlo_page, write_page
from cnf_fuzzy_ros.report.outputs import output_problems, write_json

PROG = 'cnf_fuzzy_montecarlo'
#: Every run's status and metrics in ``--out`` (campaigns.run_store; numpy.load reads it).
RUNS_FILE = 'runs.npy'


def parse_args(argv):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[1])
    parser.add_argument('--config', nargs='+', action='extend', metavar='FILE',
                        help='ROS 2 parameter file(s); several run side by side; the '
                        'word defaults stands for no file (default: defaults, the paper '
                        'values; with --urdf the any-arm defaults)')
    parser.add_argument('--controller', default=None,
                        help='one of ' + ', '.join(CONTROLLERS) + ', several joined '
                        'by commas, or all (default: control.controller of each config)')
    parser.add_argument('--runs', type=int, default=100, help='runs per controller and '
                        'configuration (default 100)')
    parser.add_argument('--duration', type=float,
                        help='simulated time per run [s] (default: simulation.duration)')
    parser.add_argument('--seed', type=int, default=0, help='campaign seed (default 0)')
    parser.add_argument('--urdf', metavar='FILE',
                        help='the arm of this URDF (model.source urdf); per-joint '
                        'parameters not given take the any-arm defaults')
    parser.add_argument('--distribution', metavar='FILE',
                        help='YAML of ModelError field -> distribution (default '
                        'config/campaigns/robustness.yaml)')
    parser.add_argument('--json', metavar='PATH', help='write the campaign JSON here')
    parser.add_argument('--out', metavar='DIR', help='write report.md, figures, '
                        'montecarlo.json and cases.json here')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='run the chunks on the Dask cluster of this scheduler '
                        '(tcp://host:port; default: in this process)')
    parser.add_argument('--chunk-size', type=int, default=50, metavar='N',
                        help='runs per batch / per Dask task (default 50)')
    parser.add_argument('--processes', type=int, default=1, metavar='N',
                        help='without --scheduler: run the chunks in N local processes '
                        '(default 1: this process; the compiled batch of the paper arm '
                        'already uses every core, the runs of a URDF arm step Pinocchio '
                        'one run at a time and gain from N = the number of cores)')
    parser.add_argument('--replay', metavar='CASES',
                        help='re-run one case of a cases.json singly (with --case)')
    parser.add_argument('--case', type=int, metavar='K', help='the case number to replay')
    return parser.parse_args(argv)


def _progress_printer(stream=sys.stderr, every_s=None):
    """
    Return a map_runs progress callback: counts, runs/s and ETA, throttled.

    At most one line every ``every_s`` seconds (None: 2 s on a terminal, 30 s in a log,
    so a long campaign does not flood a log), and the last one.
    """
    tty = hasattr(stream, 'isatty') and stream.isatty()
    every_s = (2.0 if tty else 30.0) if every_s is None else every_s
    start, last = time.monotonic(), [None]

    def report(done, total, eta):
        now = time.monotonic()
        if done == total or last[0] is None or now - last[0] >= every_s:
            last[0] = now
            rate = done / (now - start) if now > start else None
            print(f'{PROG}: {format_progress(done, total, eta, rate)}', file=stream,
                  flush=True)
    return report


def _checked_options(args):
    problems = []
    if args.chunk_size < 1:
        problems.append(f'--chunk-size {args.chunk_size}: must be an integer >= 1')
    if args.processes < 1:
        problems.append(f'--processes {args.processes}: must be an integer >= 1')
    if args.processes > 1 and args.scheduler:
        problems.append('--processes: not with --scheduler (the cluster has its workers)')
    if args.case is not None and not args.replay:
        problems.append('--case: needs --replay CASES')
    problems += output_problems(args.json, args.out)
    if problems:
        raise ConfigError(problems)


def build_campaign(args):
    """Read and check every input of the campaign; ConfigError before any run."""
    distribution_path = args.distribution or montecarlo.default_distribution_path()
    distribution = ModelErrorDistribution.from_yaml(distribution_path)
    sources = [montecarlo.config_source(None if path == montecarlo.DEFAULTS else path,
                                        args.urdf) for path in (args.config or [None])]
    campaign = montecarlo.make_campaign(sources, args.controller, args.runs, args.duration,
                                        args.seed, distribution)
    return campaign, distribution_path


#: The options that say where the chunks run, not what they compute.
WHERE = ('--scheduler', '--processes')


def _without_scheduler(argv):
    """Return ``argv`` without :data:`WHERE`'s options (``--scheduler ADDRESS`` or ``=``)."""
    kept, skip = [], False
    for word in argv:
        if skip:
            skip = False
        elif word in WHERE:
            skip = True
        elif not any(word.startswith(option + '=') for option in WHERE):
            kept.append(word)
    return kept


def campaign_header(args, argv, campaign, distribution_path):
    """Return the ``campaign`` part of the JSON: what was run, reproducibly."""
    first = campaign.sources[0].config()
    return {
        # where it ran does not change the results: the command leaves --scheduler out
        'command': ' '.join([PROG, *map(shlex.quote, _without_scheduler(argv))]),
        'ran_on': (f'Dask scheduler {args.scheduler}' if args.scheduler else
                   f'{args.processes} local processes' if args.processes > 1 else
                   'in-process'),
        'seed': campaign.seed, 'runs': campaign.runs, 'duration': campaign.duration,
        'distribution_file': _shown_path(distribution_path),
        'distribution': campaign.distribution.as_dict(),
        'arm': campaign.sources[0].urdf or 'paper', 'joints': list(first.joints),
        'configs': [source.as_dict() for source in campaign.sources],
        'controllers': sorted({name for _, name in campaign.pairs},
                              key=list(CONTROLLERS).index),
        'chunk_size': args.chunk_size,
        'percentiles_over': 'non-diverged runs',
    }


def _shown_path(path):
    """Return ``path`` relative to the working directory when it lies below it."""
    relative = os.path.relpath(os.path.abspath(path))
    return path if relative.startswith(os.pardir) else relative


def run(args, argv):
    """Run the campaign; returns (exit code, JSON document)."""
    _checked_options(args)
    campaign, distribution_path = build_campaign(args)
    client = connect(args.scheduler) if args.scheduler else None   # refused before any run
    try:
        total = len(campaign.items())
        where = (f'the Dask cluster at {args.scheduler}' if client else
                 f'{args.processes} local processes' if args.processes > 1 else
                 'this process')
        print(f'{PROG}: {total} runs ({len(campaign.pairs)} controller/config pairs x '
              f'{campaign.runs}) on {where}', file=sys.stderr)
        start = time.perf_counter()
        placement = Placement()
        runs_file = os.path.join(args.out, RUNS_FILE) if args.out else None
        by_pair = montecarlo.run_campaign(campaign, args.chunk_size, client,
                                          _progress_printer(), placement,
                                          processes=args.processes, path=runs_file)
        wall = time.perf_counter() - start
    finally:
        if client is not None:
            client.close()
    document = {'campaign': campaign_header(args, argv, campaign, distribution_path),
                'results': montecarlo.summarise(campaign, by_pair)}
    document['campaign']['wall_time_s'] = round(wall, 3)
    document['campaign']['placement'] = placement.as_dict()
    if placement.lost_workers:
        print(f'{PROG}: lost worker(s) {", ".join(placement.lost_workers)} during the '
              'campaign; Dask ran their chunks again elsewhere', file=sys.stderr)
    print(f'{PROG}: {total} runs in {wall:.1f} s ({1e3 * wall / total:.1f} ms per run)',
          file=sys.stderr)
    for result in document['results']:
        p95 = result['metrics']['rms_error']['p95']
        print(f"{PROG}: {result['config']:>10s} {result['controller']:8s} diverged "
              f"{result['diverged']}/{result['runs']}  RMS p95 = "
              f"[{', '.join('-' if v is None else f'{v:.4f}' for v in p95 or [])}] rad",
              file=sys.stderr)
    if args.json:
        write_json(document, args.json)
    if args.out:
        write_campaign_outputs(document, campaign, by_pair, args.out)
        print(f"report: {os.path.join(args.out, 'report.md')}", file=sys.stderr)
    return 0, document


def write_campaign_outputs(document, campaign, by_pair, out_dir):
    """Write montecarlo.json, cases.json, the figures, report.md and report.html."""
    cases_path = os.path.join(out_dir, 'cases.json')
    prefix = f'{PROG} --replay {shlex.quote(cases_path)}'
    cases = montecarlo.worst_cases(campaign, by_pair, prefix)
    write_json(document, os.path.join(out_dir, 'montecarlo.json'))
    write_json({'campaign': document['campaign'], 'cases': cases}, cases_path)
    figures = montecarlo_report.draw_figures(document, by_pair, out_dir)
    with open(os.path.join(out_dir, 'report.md'), 'w', encoding='utf-8') as stream:
        stream.write(montecarlo_report.report_markdown(document, cases, figures))
    write_page(montecarlo_page(document, by_pair, cases), out_dir)


def replay(args):
    """Re-run case ``--case`` of ``--replay``; returns (exit code, the replayed entry)."""
    if args.case is None:
        raise ConfigError(['--replay: needs --case K (the case number to re-run)'])
    problems = output_problems(args.json, None)
    if problems:
        raise ConfigError(problems)
    try:
        with open(args.replay, encoding='utf-8') as stream:
            cases = json.load(stream)['cases']
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ConfigError([f'--replay {args.replay}: not a readable cases.json '
                           f'({getattr(error, "strerror", None) or error})']) from None
    case = next((c for c in cases if c.get('case') == args.case), None)
    if case is None:
        raise ConfigError([f'--case {args.case}: {args.replay} has cases 1..{len(cases)}'])
    entry = montecarlo.replay_case(case)
    differences = montecarlo.metric_differences(case['metrics'], entry['metrics'])
    if entry['config_changed']:
        print(f"{PROG}: note: {case['config']['path']} changed since the campaign "
              '(sha256 differs)', file=sys.stderr)
    same = not differences and entry['status'] == case['status']
    print(f"{PROG}: case {args.case} ({case['controller']}, {case['config']['label']}, run "
          f"{case['run']}): {entry['status']}; metrics "
          + ("equal to the campaign's (evaluation/result_tolerance)" if same else
             'DIFFER: ' + '; '.join(f'{k}[{j}] {a} -> {b}' for k, j, a, b in differences)),
          file=sys.stderr)
    document = {'case': case['case'], 'replayed': entry, 'same_as_campaign': same}
    if args.json:
        write_json(document, args.json)
    return (0 if same else 1), document


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    try:
        code, document = replay(args) if args.replay else run(args, argv)
    except ConfigError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2
    if not args.json:
        json.dump(document, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write('\n')
    return code


if __name__ == '__main__':
    sys.exit(main())
