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
import dataclasses
import os
import sys
import time

from cnf_fuzzy_ros.bags.run_reading import BagError, read_run, ROLES
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.schema import ConfigError
from cnf_fuzzy_ros.report.outputs import output_problems, write_outputs
from cnf_fuzzy_ros.sim.simulation import run_entry
import numpy as np

PROG = 'cnf_fuzzy_analyze'


class AnalysisError(Exception):
    """The bags cannot be analysed as asked; the message says why."""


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


def controller_from_name(path):
    """Return the controller a bag's name ends with (``..._cnf_af2``), or None."""
    stem = os.path.splitext(os.path.basename(os.path.normpath(path)))[0]
    for name in sorted(CONTROLLERS, key=len, reverse=True):
        if stem == name or stem.endswith(('_' + name, '-' + name)):
            return name
    return None


def controller_of(run, given):
    """Return (controller name, where it came from) for one recorded run."""
    if given:
        if given not in CONTROLLERS:
            raise AnalysisError(f'--controller {given!r}: must be one of '
                                + ', '.join(CONTROLLERS))
        return given, '--controller'
    recorded = (run.custom_data or {}).get('controller')
    if recorded:
        if recorded not in CONTROLLERS:
            raise AnalysisError(f'{run.path}: custom_data names controller {recorded!r}, '
                                'which is not one of ' + ', '.join(CONTROLLERS))
        return recorded, 'bag metadata'
    named = controller_from_name(run.path)
    if named:
        return named, 'bag name'
    raise AnalysisError(f'{run.path}: the bag does not say which controller ran (no '
                        "custom_data 'controller', and its name does not end in one of "
                        + ', '.join(CONTROLLERS) + '); pass --controller NAME')


def first_divergence(series, cfg):
    """Return (index, reason) of the first sample past the plant's bounds, or (None, '')."""
    position, velocity = cfg['simulation.divergence_position'], \
        cfg['simulation.divergence_velocity']
    bad_q = ~(np.abs(series.q) <= position).all(axis=1)
    bad_w = ~(np.abs(series.qdot) <= velocity).all(axis=1)
    bad = np.flatnonzero(bad_q | bad_w)
    if bad.size == 0:
        return None, ''
    i = int(bad[0])
    if bad_q[i]:
        return i, f'|q| > {position:g} rad or not finite'
    return i, f'|qdot| > {velocity:g} rad/s or not finite'


def _head(series, n):
    def cut(value):
        return value[:n] if isinstance(value, np.ndarray) and len(value) == len(series) \
            else value
    return dataclasses.replace(series, **{f.name: cut(getattr(series, f.name))
                                          for f in dataclasses.fields(series)
                                          if f.name != 'extra'},
                               extra={k: cut(v) for k, v in series.extra.items()})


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


def analyse_bag(path, given_controller, cfg, joints, topics, label, quiet):
    """Return (run entry, RunSeries, RecordedRun) for one bag."""
    run = read_run(path, joints, topics, Progress(label, quiet))
    controller, source = controller_of(run, given_controller)
    limits = cfg['control.torque_limit']
    if len(limits) != len(run.joints):
        raise AnalysisError(f'{path}: the run has {len(run.joints)} joints {list(run.joints)}, '
                            f'the config {len(limits)} torque limits (control.torque_limit); '
                            "give the run's parameter file with --config")
    series, unmatched = run.series()
    if len(series) == 0:
        raise AnalysisError(f'{path}: none of the {len(run.internals)} internals messages '
                            f'answers one of the {len(run.states)} joint states (their state '
                            'stamps differ)')
    index, reason = first_divergence(series, cfg)
    status, diverged_at = 'ok', None
    if index is not None:
        if index == 0:
            raise AnalysisError(f'{path}: the first joint state is already past the plant '
                                f'bounds ({reason})')
        status, diverged_at = 'diverged', float(series.t[index])
        series = _head(series, index)
    entry = run_entry(controller, series, cfg, status, diverged_at, reason)
    # the bag's joints, which the config's (run_entry's, without --config) may not be
    entry['joints'] = list(run.joints)
    entry['bag'] = {'path': run.path, 'storage': run.storage,
                    'controller_from': source, 'joints_from': run.joints_from,
                    'message_counts': run.counts,
                    'unmatched_internals': unmatched,
                    'has_uncertainty': bool(series.extra.get('has_uncertainty'))}
    if run.recovered:
        entry['bag']['recovered'] = run.recovered
    return entry, series, run


def _labels(entries):
    """Label runs by controller name, adding the bag name where a controller repeats."""
    names = [e['controller'] for e in entries]
    return [name if names.count(name) == 1 else
            f"{os.path.basename(os.path.normpath(e['bag']['path']))} [{name}]"
            for name, e in zip(names, entries)]


def _bag_table(entries, config):
    lines = [f'Recorded runs analysed with the config {config or "(paper defaults)"}.', '',
             '| run | bag | storage | controller from | joint states | internals | '
             'uncertainty | notes |', '|---|---|---|---|---|---|---|---|']
    for entry in entries:
        bag = entry['bag']
        counts = bag['message_counts']
        topics = bag.get('topics', {})
        notes = bag.get('recovered', '')
        if bag.get('joints_from') == 'joint states':
            notes += " Joints in the joint states' order (the bag does not name them)."
        if bag['unmatched_internals']:
            notes += f" {bag['unmatched_internals']} internals without their joint state."
        lines.append(f"| {entry['label']} | `{bag['path']}` | {bag['storage']} | "
                     f"{bag['controller_from']} | {counts.get(topics.get('joint_states'), 0)}"
                     f" | {counts.get(topics.get('internals'), 0)} | "
                     f"{counts.get(topics.get('uncertainty'), 0)} | {notes.strip()} |")
    return '\n'.join(lines)


def run(args):
    """Analyse the bags of ``args``; returns the metrics JSON document."""
    if args.controller and len(args.controller) != len(args.bags):
        raise AnalysisError(f'{len(args.controller)} --controller given for '
                            f'{len(args.bags)} bags: give one per bag, in order, or none')
    cfg = load_config(args.config, node='sim')
    problems = output_problems(args.json, args.out)
    if problems:
        raise AnalysisError('; '.join(problems))
    joints = list(cfg['joints']) if args.config else None
    topics = {role.key: getattr(args, f'topic_{role.key}') for role in ROLES}
    entries, all_series = [], []
    for i, path in enumerate(args.bags):
        label = f'[{i + 1}/{len(args.bags)}] {path}'
        given = args.controller[i] if args.controller else None
        entry, series, recorded = analyse_bag(path, given, cfg, joints, topics, label,
                                              args.quiet)
        entry['bag']['topics'] = dict(recorded.topics)
        entries.append(entry)
        all_series.append(series)
        if recorded.recovered:
            print(f'{PROG}: warning: {recorded.recovered}', file=sys.stderr)
        if recorded.joints_from == 'joint states':
            print(f'{PROG}: warning: {path} does not record its joints (custom_data '
                  f"'joints'): assumed in the joint states' order {list(recorded.joints)}; "
                  'give them with --config', file=sys.stderr)
        if not args.quiet:
            m = entry['metrics']
            rms = ', '.join(f'{value:.4f}' for value in m['rms_error'])
            print(f"{PROG}: {label}: {entry['controller']} {entry['status']}, "
                  f"{m['samples']} steps, rms_error = [{rms}] rad", file=sys.stderr)
    runs = []
    for entry, label, series in zip(entries, _labels(entries), all_series):
        entry['label'] = label
        runs.append((label, series, CONTROLLERS[entry['controller']].adaptive_law is not None))
    if not args.quiet:
        print(f'{PROG}: drawing the figures and writing the report in {args.out}',
              file=sys.stderr)
    try:
        report = write_outputs(entries, runs, args.json, args.out, cfg['control.torque_limit'],
                               args.title, _bag_table(entries, args.config))
    except OSError as error:   # checked at the start; a full disk, a removed directory
        raise AnalysisError(f'cannot write the outputs: {error}') from None
    if not args.quiet:
        print(f'{PROG}: report: {report}', file=sys.stderr)
    return {'runs': entries}


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        run(args)
    except (BagError, AnalysisError) as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    except ConfigError as error:
        print(f'{PROG}: error: ' + '; '.join(error.problems), file=sys.stderr)
        return 2
    except Exception as error:  # never a traceback for the user, unless asked
        if args.debug:
            raise
        print(f'{PROG}: unexpected error: {type(error).__name__}: {error} '
              '(run with --debug for the traceback)', file=sys.stderr)
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main())
