"""Run reports: the metrics JSON document, a Markdown and an HTML report, time-series files."""

import json
import os

from cnf_fuzzy_ros.evaluation.claims import claims_markdown, evaluate_claims
from cnf_fuzzy_ros.report.figures import draw_figures, FIGURES
from cnf_fuzzy_ros.report.interactive_run import REPORT_HTML, write_run_page
from cnf_fuzzy_ros.report.markdown import cell
import numpy as np

TABLE_METRICS = (
    ('rms_error', 'RMS e [rad]'), ('max_abs_error_after_5s', 'max|e| t>5s [rad]'),
    ('overshoot', 'overshoot [rad]'), ('settling_time', 'settling [s]'),
    ('torque_total_variation', 'TV(tau) [N*m]'),
    ('torque_limit_fraction_after_start', 'at limit after start'),
    ('torque_limit_ticks_in_start', 'at limit in start [ticks]'),
    ('torque_limit_fraction', 'at limit, whole run'),
    ('rms_compensation_error', 'RMS(F - M fhat) [N*m]'),
)


def _joint_counts(entries):
    return {len(entry['metrics']['rms_error']) for entry in entries}


def _one_row_per_joint(entries):
    """Up to 2 joints: the paper's table, cells 'joint 1 / joint 2'; more: a row per joint."""
    return max(_joint_counts(entries), default=2) > 2


def metrics_heading(entries):
    """Return the heading of :func:`metrics_markdown`'s table: how it lists the joints."""
    if _one_row_per_joint(entries):
        return 'Metrics (one row per joint)'
    n_joints = max(_joint_counts(entries), default=2)
    return 'Metrics (' + ' / '.join(f'joint {j + 1}' for j in range(n_joints)) + ')'


def _status(entry):
    return entry['status'] if entry['status'] == 'ok' \
        else f"diverged at t = {entry['diverged_at']:.3f} s"


def metrics_markdown(entries):
    """
    Markdown table of the main metrics for each run entry.

    For up to 2 joints one row per run, a per-joint metric as 'joint 1 / joint 2' (the
    paper's arm); for more joints one row per run and joint, the joint named by the
    entry's ``joints`` (else its number), status and final ||theta|| on its first row.
    """
    if _one_row_per_joint(entries):
        return _per_joint_markdown(entries)
    head = '| run | status | ' + ' | '.join(label for _, label in TABLE_METRICS) \
        + ' | final ||theta|| |'
    lines = [head, '|' + '---|' * (len(TABLE_METRICS) + 3)]
    for entry in entries:
        m = entry['metrics']
        cells = [cell(m.get(key)) for key, _ in TABLE_METRICS]
        lines.append(f"| {entry.get('label', entry['controller'])} | {_status(entry)} | "
                     + ' | '.join(cells) + f" | {cell(m.get('theta_norm_final'))} |")
    return '\n'.join(lines) + '\n'


def _per_joint_markdown(entries):
    head = '| run | status | joint | ' + ' | '.join(label for _, label in TABLE_METRICS) \
        + ' | final ||theta|| |'
    lines = [head, '|' + '---|' * (len(TABLE_METRICS) + 4)]
    for entry in entries:
        m = entry['metrics']
        n_joints = len(m['rms_error'])
        names = entry.get('joints') or [str(j + 1) for j in range(n_joints)]
        for j in range(n_joints):
            cells = [cell(m[key][j] if isinstance(m.get(key), list) else m.get(key))
                     for key, _ in TABLE_METRICS]
            first = j == 0
            lines.append(f"| {entry.get('label', entry['controller'])} | "
                         f"{_status(entry) if first else ''} | {names[j]} | "
                         + ' | '.join(cells)
                         + f" | {cell(m.get('theta_norm_final')) if first else ''} |")
    return '\n'.join(lines) + '\n'


def output_problems(json_path=None, out_dir=None):
    """
    Check, before any work, that ``--json`` and ``--out`` can be written.

    Creates ``out_dir`` (as the report would).  Returns the problems, one sentence each
    naming the option (empty when both are fine).
    """
    problems = []
    if json_path:
        parent = os.path.dirname(os.path.abspath(json_path))
        if os.path.isdir(json_path):
            problems.append(f'--json {json_path}: is a directory, not a file')
        elif not (os.path.isdir(parent) and os.access(parent, os.W_OK)):
            problems.append(f'--json {json_path}: directory {parent} does not exist or is '
                            'not writable')
    if out_dir:
        try:
            os.makedirs(out_dir, exist_ok=True)
        except OSError as error:
            problems.append(f'--out {out_dir}: cannot create the directory '
                            f'({error.strerror or error})')
        else:
            if not os.access(out_dir, os.W_OK):
                problems.append(f'--out {out_dir}: the directory is not writable')
    return problems


def write_json(document, path):
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=2, allow_nan=False)
        stream.write('\n')


def write_outputs(entries, runs, json_path, out_dir, torque_limit, title, preamble='',
                  html=True):
    """
    Write what a CLI was asked for: the runs document, then the report.

    ``json_path`` gets ``{'runs': entries}`` and ``out_dir`` the report of
    :func:`write_report` (``html``: with report.html), each if given.  Returns the
    report's path, or None without ``out_dir``.
    """
    if json_path:
        write_json({'runs': entries}, json_path)
    if not out_dir:
        return None
    return write_report(entries, runs, out_dir, torque_limit, title, preamble, html)


def write_series(label, series, out_dir):
    """Write one run's time series as ``<label>.npz``; returns the path."""
    path = os.path.join(out_dir, f'{label}.npz')
    np.savez_compressed(path, **series.arrays(), error=series.error)
    return path


def write_report(entries, runs, out_dir, torque_limit, title, preamble='', html=True):
    """
    Figures, series, metrics.json, report.md and (``html``) report.html in ``out_dir``.

    ``entries``: run entries of the JSON schema (with an optional 'label');
    ``runs``: matching (label, RunSeries, has_compensator).  Returns the report path.
    """
    os.makedirs(out_dir, exist_ok=True)
    draw_figures(runs, out_dir, torque_limit)
    for label, series, _ in runs:
        write_series(label, series, out_dir)
    by_name = {}
    for entry in entries:
        by_name.setdefault(entry['controller'], entry)
    claims = evaluate_claims(by_name)
    document = {'runs': entries}
    if claims:
        document['claims'] = claims
    write_json(document, os.path.join(out_dir, 'metrics.json'))
    lines = [f'# {title}', '', preamble, '', f'## {metrics_heading(entries)}', '',
             metrics_markdown(entries)]
    engagements = watchdog_markdown(entries)
    if engagements:
        lines += ['## Watchdog engagements', '', engagements, '']
    if claims:
        lines += ['## Claims of Section 3', '', claims_markdown(claims)]
    else:
        lines += ['(The claims table needs runs of all four controllers.)', '']
    lines += ['## Figures', '']
    if html:
        write_run_page(entries, runs, out_dir, TABLE_METRICS, torque_limit, title, claims)
        lines += [f'The same, to zoom and toggle in a browser: [{REPORT_HTML}]({REPORT_HTML}) '
                  '(self-contained, opens offline).', '']
    for name in FIGURES:
        lines += [f'![{name}]({name}.png)', '']
    path = os.path.join(out_dir, 'report.md')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines))
    return path


def bag_counts_markdown(entries):
    """Return the report's table of recorded vs expected messages per run and topic."""
    recorded = [e for e in entries if e.get('bag_counts')]
    if not recorded:
        return ''
    topics = list(recorded[0]['bag_counts'])
    lines = ['Bags: messages recorded / expected per topic (stamped topics: distinct '
             'stamps).', '', '| run | ' + ' | '.join(f'`{t}`' for t in topics) + ' |',
             '|---|' + '---|' * len(topics)]
    for entry in recorded:
        counts = entry['bag_counts']
        lines.append(f"| {entry['label']} | " + ' | '.join(
            f"{counts[t]['recorded']} / {counts[t]['expected']}" if t in counts else '-'
            for t in topics) + ' |')
    problems = [f"- {e['label']}: {line}"
                for e in entries for line in e.get('bag_incomplete', [])]
    lines += (['', 'Incomplete bags:', ''] + problems) if problems else \
        ['', 'Every bag is complete.']
    return '\n'.join(lines)


def watchdog_markdown(entries):
    """
    Return the report's table of the watchdog's engagements per recorded run, or ''.

    From each entry's ``watchdog`` block (bags.watchdog_marks.watchdog_summary; runs
    without one, as the offline simulator's, are left out): how many engagements and
    their total time, the resume blends' time, and the spans.
    """
    rows = [(entry.get('label', entry['controller']), entry['watchdog'])
            for entry in entries if entry.get('watchdog') is not None]
    if not rows:
        return ''
    lines = ["From the controller's input watchdog statuses on /diagnostics, placed on the "
             "joint states' stamps.", '',
             '| run | engagements | engaged [s] | resuming [s] | spans (start-end s) |',
             '|---|---|---|---|---|']
    for label, watchdog in rows:
        if not watchdog.get('recorded'):
            lines.append(f"| {label} | not recorded | - | - | {watchdog.get('why', '')} |")
            continue
        spans = [f"{s['start']:.3f}-{s['end']:.3f}" for s in watchdog['spans']
                 if s['mode'] == 'engaged' and s['end'] > s['start']]
        text = ', '.join(spans[:10]) + (f' and {len(spans) - 10} more' if len(spans) > 10
                                        else '')
        if watchdog.get('after_last_state'):
            text += (f"{'; ' if text else ''}{watchdog['after_last_state']} after the last "
                     'joint state (the states stopped)')
        lines.append(f"| {label} | {watchdog['engagements']} | {watchdog['engaged_s']:.3f} | "
                     f"{watchdog['resuming_s']:.3f} | {text or '-'} |")
    return '\n'.join(lines)
