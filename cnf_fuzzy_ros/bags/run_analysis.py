"""
A recorded run's entry from its bag alone: the controller, where it diverged, metrics.

ROS-free.  bags.run_reading reads the messages back; here they become the offline simulator's run
entry (sim.simulation.run_entry), for any number of joints.  Which controller ran comes
from the bag: its metadata's custom_data ``controller`` (written by bag_recorder, or
``ros2 bag record --custom-data controller=NAME``), else the bag's name when it ends in
a controller name (``..._cnf_af2``), else the one given.
"""

import dataclasses
import os

from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.sim.simulation import run_entry
import numpy as np


class AnalysisError(Exception):
    """The bags cannot be analysed as asked; the message says why."""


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


def analyse_bag(path, given_controller, cfg, joints=None, topics=None, progress=None):
    """
    Return (run entry, RunSeries, RecordedRun) of one bag.

    ``given_controller``: the controller that ran (None: from the bag, :func:`controller_of`);
    ``cfg``: the runs' Config; ``joints`` / ``topics`` / ``progress`` as
    bags.run_reading.read_run takes them.  The entry is sim.simulation.run_entry's, cut
    at the first state past the plant's bounds (status 'diverged'), with what the bag
    says of itself under ``'bag'`` and the watchdog's engagements under ``'watchdog'``
    (RecordedRun.watchdog).
    """
    run = read_run(path, joints, topics, progress)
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
    # the engagement spans up to the last state analysed (bags.watchdog_marks)
    entry['watchdog'] = run.watchdog(series)
    return entry, series, run


def run_labels(entries):
    """Label runs by controller name, adding the bag name where a controller repeats."""
    names = [e['controller'] for e in entries]
    return [name if names.count(name) == 1 else
            f"{os.path.basename(os.path.normpath(e['bag']['path']))} [{name}]"
            for name, e in zip(names, entries)]
