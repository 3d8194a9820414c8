"""
Analyse recorded bags into the paper's metrics, figures and claims (no ROS needed).

    python -m cnf_fuzzy_ros.apps.analyze bags/*_cnf* --out report/ [--config config/paper.yaml]

Each bag gives one run entry of the metrics JSON of the offline simulator, computed
from the recorded messages alone (joint states, controller internals, and the plant's
uncertainty when present), for any number of joints n: every per-joint metric has n
entries and the entry's ``joints`` names them.  The figures overlay every bag; with
runs of all four controllers the claims table is added.  ``--out`` receives
metrics.json, report.md, the figures (PNG) and each run's series (npz).

Which controller ran comes from the bag: its metadata's custom_data ``controller``
(written by bag_recorder, or ``ros2 bag record --custom-data controller=NAME``), else
the bag's name when it ends in a controller name (``..._cnf_af2``), else --controller.
"""

import argparse
import sys
import time

from cnf_fuzzy_ros.apps.error_exit import exit_status
from cnf_fuzzy_ros.bags.run_analysis import AnalysisError
from cnf_fuzzy_ros.bags.run_reading import BagError, ROLES
from cnf_fuzzy_ros.report.bag_report import analyse_bags

PROG = 'cnf_fuzzy_analyze'


class Progress:
    """Progress of reading one bag on stderr: sim time reached and time left."""

    def __init__(self, label, quiet):
        self.label, self.quiet = label, quiet
        self.start = time.monotonic()
        self.shown = False

    def __call__(self, read, total, sim_time, done):
        if self.quiet or (done and not self.shown):
            return
        self.shown = True
        elapsed = time.monotonic() - self.start
        left = elapsed * (total - read) / read if read else float('nan')
        print(f'{PROG}: {self.label}: t = {sim_time:.2f} s, {read}/{total} messages, '
              f'~{left:.1f} s left', file=sys.stderr)


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog=PROG, description='Metrics, figures and claims of recorded runs (rosbag2 bags).')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='bag directory, or a .mcap / .db3 storage file')
    parser.add_argument('--out', required=True, metavar='DIR',
                        help='write metrics.json, report.md, figures and series here')
    parser.add_argument('--config', help='ROS 2 parameter file of the runs (default: the '
                        "paper values; joints default to the bag's)")
    parser.add_argument('--json', metavar='PATH', help='also write the metrics JSON here')
    parser.add_argument('--controller', action='append', default=[], metavar='NAME',
                        help='controller of each bag, in order (default: from the bag)')
    for role in ROLES:
        parser.add_argument(role.option, metavar='TOPIC', dest=f'topic_{role.key}',
                            help=f'topic of {role.description} (default {role.default})')
    parser.add_argument('--title', default='Analysis of recorded runs',
                        help='title of report.md')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    parser.add_argument('--debug', action='store_true',
                        help='show a traceback for unexpected errors')
    return parser.parse_args(argv)


def run(args):
    """Analyse the bags of ``args``; returns the metrics JSON document."""
    topics = {role.key: getattr(args, f'topic_{role.key}') for role in ROLES}
    return analyse_bags(args.bags, args.out, args.config, args.json, args.controller, topics,
                        args.title, quiet=args.quiet,
                        log=lambda text: print(f'{PROG}: {text}', file=sys.stderr),
                        progress=lambda label: Progress(label, args.quiet))


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return exit_status(PROG, lambda: run(args), (BagError, AnalysisError), args.debug)


if __name__ == '__main__':
    sys.exit(main())
