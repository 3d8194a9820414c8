"""
Regenerate the committed results under docs/ and the README tables made from them.

    python -m cnf_fuzzy_ros.apps.regenerate_docs                 # offline reports, README
    python -m cnf_fuzzy_ros.apps.regenerate_docs --bench         # also the benchmark record
    python -m cnf_fuzzy_ros.apps.regenerate_docs --faults        # also the fault-injection report
    python -m cnf_fuzzy_ros.apps.regenerate_docs --campaign-bench  # also the batch throughput
    python -m cnf_fuzzy_ros.apps.regenerate_docs --montecarlo    # also the Monte Carlo campaigns
    python -m cnf_fuzzy_ros.apps.regenerate_docs --torque-bound  # also the torque witness
    python -m cnf_fuzzy_ros.apps.regenerate_docs --readme-only   # only re-render the tables
    python -m cnf_fuzzy_ros.apps.regenerate_docs --small-cases   # only the small cases

Run from a source checkout (the repository root is found next to the package, or
given with ``--root``).  What it writes:

* ``report.md`` and the plots of ``docs/tuning``, ``docs/tuning_ur5e`` and
  ``docs/tuning_torque_limit``, re-rendered
  from their committed ``results.json`` (:data:`TUNING_REPORTS`).  The tuner itself
  (cnf_fuzzy_tune, which wrote those and ``config/tuned.yaml``, ``config/tuned_ur5e.yaml``)
  is not rerun here: it searches for up to 15 minutes; its command is in each file;
* ``docs/offline_paper``, ``docs/offline_tuned``, ``docs/offline_paper_per_joint`` and the
  UR5e's ``docs/offline_ur5e`` and
  ``docs/offline_ur5e_per_joint`` (cnf_fuzzy_sim --out, without the ``.npz`` series,
  which are large and not read by anything committed);
* ``docs/cnf_design`` (cnf_fuzzy_design for config/paper.yaml) and ``docs/step_study``
  (cnf_fuzzy_sim --scenario steps on the paper arm and the UR5e);
* with ``--bench``: ``docs/benchmarks/record.json`` (cnf_fuzzy_bench --ros --bags; several
  minutes, and machine dependent);
* with ``--faults``: ``docs/faults`` (test/support/fault_scenarios.py; realtime DDS runs);
* with ``--campaign-bench``: ``docs/benchmarks/campaign_throughput.json``
  (benchmarks/campaign_bench.py: 1000 batch runs against single runs; machine dependent);
* with ``--torque-bound``: ``docs/tuning_torque_bound`` (campaigns/torque_bound.py, the
  exact-model witness of the paper start; deterministic);
* with ``--montecarlo``: ``docs/montecarlo``, ``docs/montecarlo_ur5e`` and
  ``docs/tuning_torque_limit/montecarlo``
  (cnf_fuzzy_montecarlo, :data:`MONTECARLO_CAMPAIGNS`; minutes, in-process);
* the generated blocks of the README and the docs pages (report.generated_docs,
  ``DOC_BLOCKS``), from the files above;
* with ``--small-cases`` (only these; also with the flag of their record): the small
  cases of :data:`SMALL_CASES`, each beside its record.

The offline parts are deterministic: test/unit/test_generated_docs.py reruns them and
fails when a committed file or README table differs from what the code produces.

A record too costly to rerun in a test has a *small case* (report.small_cases): the same
command at a small size, rerun by test/unit/test_drift_small_cases.py.  This module is
the command line only: the records and their commands are report.regeneration's, the
small cases report.small_cases'; the runners below run the command lines in-process.
"""

import argparse
import contextlib
import io
import os
import sys

from cnf_fuzzy_ros.params.parameter_files import SOURCE_ROOT
from cnf_fuzzy_ros.report import small_cases
from cnf_fuzzy_ros.report.generated_docs import COMMAND, regenerate_blocks
from cnf_fuzzy_ros.report.regeneration import montecarlo_args, MONTECARLO_CAMPAIGNS
from cnf_fuzzy_ros.report.regeneration import offline_report_args, OFFLINE_REPORTS
from cnf_fuzzy_ros.report.regeneration import regenerate_bench, regenerate_campaign_bench
from cnf_fuzzy_ros.report.regeneration import regenerate_faults, regenerate_montecarlo
from cnf_fuzzy_ros.report.regeneration import regenerate_offline
from cnf_fuzzy_ros.report.regeneration import regenerate_set_point_design
from cnf_fuzzy_ros.report.regeneration import regenerate_torque_bound
from cnf_fuzzy_ros.report.regeneration import regenerate_tuning_reports
from cnf_fuzzy_ros.report.regeneration import torque_bound_args, TORQUE_BOUND_DIR
from cnf_fuzzy_ros.report.small_cases import small_case_command, SMALL_CASES

#: What the tests and the other tools read from here (report.regeneration's tables).
__all__ = ['COMMAND', 'MONTECARLO_CAMPAIGNS', 'OFFLINE_REPORTS', 'SMALL_CASES',
           'TORQUE_BOUND_DIR', 'main', 'montecarlo_args', 'offline_report_args',
           'run_small_case', 'small_case_command', 'torque_bound_args']


def run_program(program, argv):
    """Run the command line ``program`` (cnf_fuzzy_sim, ...) in this process; its exit code."""
    from cnf_fuzzy_ros.apps import design, montecarlo, simulate
    mains = {'cnf_fuzzy_sim': simulate.main, 'cnf_fuzzy_design': design.main,
             'cnf_fuzzy_montecarlo': montecarlo.main}
    return mains[program](argv)


def _quiet_main(function, argv):
    """Run an app's ``main(argv)`` with its stdout kept; return (exit code, the stdout)."""
    stream = io.StringIO()
    with contextlib.redirect_stdout(stream):
        code = function(argv)
    return code, stream.getvalue()


def _run_tune(argv, out):
    from cnf_fuzzy_ros.apps import tune
    code = tune.main(argv)
    return code, os.path.join(out, 'results.json')


def _run_montecarlo(argv, out):
    from cnf_fuzzy_ros.apps import montecarlo
    return montecarlo.main(argv), os.path.join(out, 'montecarlo.json')


def _run_campaign_bench(argv, out):
    from cnf_fuzzy_ros.benchmarks import campaign_bench
    code, _ = _quiet_main(campaign_bench.main, argv)
    return code, os.path.join(out, 'campaign_throughput.json')


def _run_bench(argv, out):
    from cnf_fuzzy_ros.benchmarks import bench
    code, _ = _quiet_main(bench.main, argv)
    return code, os.path.join(out, 'record.json')


def _run_bag_bench(argv, out):
    from cnf_fuzzy_ros.benchmarks import bag_bench
    code, text = _quiet_main(bag_bench.main, argv)
    path = os.path.join(out, 'bags.json')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return code, path


#: report.small_cases' tool name -> runner(argv, out) -> (exit code, the record's path).
RUNNERS = {'tune': _run_tune, 'montecarlo': _run_montecarlo,
           'campaign_bench': _run_campaign_bench, 'bench': _run_bench,
           'bag_bench': _run_bag_bench}


def run_small_case(name, root):
    """Rerun small case ``name`` in this process (report.small_cases.run_small_case)."""
    return small_cases.run_small_case(name, root, RUNNERS)


def regenerate_small_cases(root, names=None):
    """Rerun the small cases ``names`` (default all) and write each beside its record."""
    small_cases.regenerate_small_cases(root, RUNNERS, names)


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='regenerate_docs',
                                     description=__doc__.splitlines()[1])
    parser.add_argument('--root', default=SOURCE_ROOT,
                        help='repository root (default: the checkout next to the package)')
    parser.add_argument('--bench', action='store_true',
                        help='also rerun the benchmarks (several minutes)')
    parser.add_argument('--faults', action='store_true',
                        help='also rerun the fault-injection scenarios (realtime, DDS)')
    parser.add_argument('--campaign-bench', action='store_true',
                        help='also rerun the batch simulation throughput benchmark')
    parser.add_argument('--montecarlo', action='store_true',
                        help='also rerun the Monte Carlo campaigns (minutes)')
    parser.add_argument('--torque-bound', action='store_true',
                        help='also rerun the exact-model torque witness (seconds)')
    parser.add_argument('--screenshots', action='store_true',
                        help='also retake the screenshots of the report pages in chromium '
                        '(docs/screenshots, apps.report_screenshots; a minute)')
    parser.add_argument('--readme-only', action='store_true',
                        help='only re-render the generated tables of the README and docs '
                        'from the committed files')
    parser.add_argument('--small-cases', nargs='*', metavar='NAME', choices=SMALL_CASES,
                        help='only rerun the small cases (all, or these: '
                        + ', '.join(SMALL_CASES) + '; seconds each)')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    root = os.path.abspath(args.root)
    if not os.path.isfile(os.path.join(root, 'README.md')):
        print(f'regenerate_docs: --root {root}: no README.md there (run from a source '
              'checkout)', file=sys.stderr)
        return 2
    os.chdir(root)
    if args.small_cases is not None:
        regenerate_small_cases(root, args.small_cases)
        return 0
    if not args.readme_only:
        regenerate_tuning_reports(root)
        regenerate_offline(root, run_program)
        regenerate_set_point_design(root, run_program)
        if args.bench:
            regenerate_bench(root)
            regenerate_small_cases(root, ['benchmarks', 'bag_measurements'])
        if args.faults:
            regenerate_faults(root)
        if args.montecarlo:
            regenerate_montecarlo(root, run_program)
            regenerate_small_cases(root, [n for n in SMALL_CASES if n.startswith('montecarlo')])
        if args.campaign_bench:
            regenerate_campaign_bench(root)
            regenerate_small_cases(root, ['campaign_throughput'])
        if args.torque_bound:
            regenerate_torque_bound(root)
        if args.screenshots:
            from cnf_fuzzy_ros.apps import report_screenshots
            if report_screenshots.main(['--out', os.path.join(root, 'docs', 'screenshots')]):
                raise SystemExit('regenerate_docs: the screenshots failed')
    changed = regenerate_blocks(root)
    print(f"regenerate_docs: generated tables {'updated' if changed else 'unchanged'}",
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
