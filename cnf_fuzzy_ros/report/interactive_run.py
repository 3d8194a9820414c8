"""
The interactive report of a run or a bag: report.html beside report.md.

Written by report.outputs.write_report, so by ``cnf_fuzzy_sim --out``,
``cnf_fuzzy_analyze BAG --out`` and ``cnf_fuzzy_bringup --out``.  One figure per
quantity, one row per joint, the time axes shared within a figure and linked across
figures (report.interactive_page):

* q_d and q; the tracking error e; the torque tau with the limits drawn and the ticks
  at the limit shaded; F and its estimate M(q) fhat (runs with the compensator and a
  known F); ||theta-hat||.
* The watchdog's engagements of a recorded run (the entry's ``watchdog`` block,
  bags.watchdog_marks) shaded on every time axis: red while engaged (the safe output),
  yellow during the blend back to the law; the page says how many, or that the bag does
  not record them.
* Each controller is one legend group: a click on its legend entry hides or shows all
  its curves in that figure.
* The metrics table and the claims table above the figures.

Curves are thinned for display (report.decimation: each pixel bucket's minimum and
maximum); the page says so, and the full-rate series are the .npz files beside it.
"""

import html
import os

from cnf_fuzzy_ros.report.decimation import DISPLAY_BUCKETS, thinned
from cnf_fuzzy_ros.report.interactive_page import page, table_html
from cnf_fuzzy_ros.report.markdown import cell
import numpy as np

__all__ = ['run_figures', 'run_page', 'write_run_page', 'REPORT_HTML']

REPORT_HTML = 'report.html'
#: The plotly palette, one colour per run in order (the reference is black).
COLORS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
          '#7f7f7f', '#bcbd22', '#17becf')
#: At most this many shaded at-limit intervals per joint and run (the first ones).
LIMIT_SPANS = 50
#: At most this many watchdog spans shaded per run (the first ones; the page says so).
WATCHDOG_SPANS = 50
#: Fill of a watchdog span by its mode, and the shape names the page gives them.
WATCHDOG_FILL = {'engaged': ('red', 0.2), 'resuming': ('gold', 0.25)}
WATCHDOG_SHAPE = 'watchdog {mode}: {label}'


def _figure(title, n_joints, ylabel):
    from plotly.subplots import make_subplots
    figure = make_subplots(rows=n_joints, cols=1, shared_xaxes=True, vertical_spacing=0.03,
                           subplot_titles=[f'joint {j + 1}' for j in range(n_joints)])
    figure.update_layout(title=title, height=max(320, 190 * n_joints), hovermode='x',
                         legend={'groupclick': 'togglegroup'},
                         margin={'l': 60, 'r': 20, 't': 70, 'b': 40})
    for j in range(n_joints):
        figure.update_yaxes(title_text=ylabel, row=j + 1, col=1)
    figure.update_xaxes(title_text='time t [s]', row=n_joints, col=1)
    return figure


def _curve(figure, t, y, joint, label, color, dash=None, shown=True):
    import plotly.graph_objects as go
    x, values = thinned(t, y)
    figure.add_trace(go.Scatter(x=x, y=values, mode='lines', name=label, legendgroup=label,
                                showlegend=shown and joint == 0,
                                line={'color': color, 'width': 1, 'dash': dash}),
                     row=joint + 1, col=1)


def _limit_spans(saturated):
    """Return [(first, last)] index intervals where ``saturated`` is true (at most LIMIT_SPANS)."""
    flags = np.asarray(saturated, dtype=bool)
    edges = np.flatnonzero(np.diff(np.r_[0, flags.astype(np.int8), 0]))
    return list(zip(edges[::2], edges[1::2] - 1))[:LIMIT_SPANS]


def drawn_spans(watchdog):
    """Return the spans of a run's ``watchdog`` block that are shaded: of positive length."""
    if not (watchdog or {}).get('recorded'):
        return []
    return [s for s in watchdog['spans'] if s['end'] > s['start']][:WATCHDOG_SPANS]


def _mark_watchdog(figures, subplots, runs, watchdogs):
    """Shade every run's watchdog spans on every time axis of ``figures``."""
    marked = False
    for (label, _, _), watchdog in zip(runs, watchdogs):
        for span in drawn_spans(watchdog):
            color, opacity = WATCHDOG_FILL.get(span['mode'], ('grey', 0.2))
            for figure in figures:
                rows = {'row': 'all', 'col': 1} if any(figure is f for f in subplots) else {}
                figure.add_vrect(x0=span['start'], x1=span['end'], fillcolor=color,
                                 opacity=opacity, line_width=0, layer='below',
                                 name=WATCHDOG_SHAPE.format(mode=span['mode'], label=label),
                                 **rows)
                marked = True
    if marked:
        for figure in figures:
            figure.add_annotation(text='shaded red: watchdog engaged; yellow: resuming',
                                  xref='paper', yref='paper', x=1.0, y=1.0, xanchor='right',
                                  yanchor='bottom', showarrow=False,
                                  font={'size': 11, 'color': '#a00'})


def run_figures(runs, torque_limit=None, watchdogs=None):
    """
    Return [(plotly Figure, time_axis)] for ``runs``: (label, RunSeries, has_compensator).

    The figures of the module docstring, each trace named by its run's label;
    ``watchdogs``: each run's ``watchdog`` block (or None), shaded on every figure.
    """
    import plotly.graph_objects as go
    n = runs[0][1].n_joints
    tracking = _figure('q_d and q', n, 'q [rad]')
    error = _figure('tracking error e = q - q_d', n, 'e [rad]')
    torque = _figure('torque tau (shaded: ticks at the limit)', n, 'tau [N*m]')
    estimate = _figure('F and its estimate M(q) fhat', n, 'torque [N*m]')
    theta = go.Figure(layout={'title': '||theta-hat||_F', 'height': 320,
                              'xaxis': {'title': 'time t [s]'},
                              'yaxis': {'title': '||theta-hat|| [rad/s^2]'}})
    t0 = runs[0][1].t
    for j in range(n):
        _curve(tracking, t0, runs[0][1].q_ref[:, j], j, 'reference q_d', 'black', 'dash')
    has_estimate = False
    for i, (label, s, compensated) in enumerate(runs):
        color = COLORS[i % len(COLORS)]
        for j in range(n):
            _curve(tracking, s.t, s.q[:, j], j, label, color)
            _curve(error, s.t, s.error[:, j], j, label, color)
            _curve(torque, s.t, s.tau[:, j], j, label, color)
            for first, last in _limit_spans(s.torque_saturated[:, j]):
                torque.add_vrect(x0=float(s.t[first]), x1=float(s.t[last]), fillcolor=color,
                                 opacity=0.15, line_width=0, row=j + 1, col=1)
            if compensated and s.extra.get('has_uncertainty', True):
                has_estimate = True
                _curve(estimate, s.t, s.uncertainty[:, j], j, f'{label}: F', color, 'dot')
                _curve(estimate, s.t, s.compensation[:, j], j, f'{label}: M fhat', color)
        if compensated:
            x, values = thinned(s.t, s.theta_norm)
            theta.add_trace(go.Scatter(x=x, y=values, mode='lines', name=label,
                                       line={'color': color, 'width': 1}))
    if torque_limit is not None:
        for j, limit in enumerate(torque_limit):
            for sign in (1.0, -1.0):
                torque.add_hline(y=sign * float(limit), line_dash='dot', line_color='grey',
                                 row=j + 1, col=1)
    figures = [(tracking, True), (error, True), (torque, True)]
    if has_estimate:
        figures.append((estimate, True))
    if theta.data:
        figures.append((theta, True))
    _mark_watchdog([figure for figure, _ in figures], (tracking, error, torque, estimate),
                   runs, watchdogs or [None] * len(runs))
    return figures


def watchdog_note(entries):
    """Return the page's paragraph on the watchdog's engagements, '' for runs without."""
    parts = []
    for entry in entries:
        watchdog = entry.get('watchdog')
        if watchdog is None:
            continue
        label = html.escape(entry.get('label', entry['controller']))
        if not watchdog.get('recorded'):
            parts.append(f"{label}: not recorded ({html.escape(watchdog.get('why', ''))})")
            continue
        text = (f"{label}: {watchdog['engagements']} engagements, "
                f"{watchdog['engaged_s']:.3f} s engaged")
        if watchdog.get('after_last_state'):
            text += (f" (and {watchdog['after_last_state']} after the last joint state: the "
                     'states stopped)')
        shown, spans = len(drawn_spans(watchdog)), len(watchdog['spans'])
        if spans > shown:
            text += f', {shown} of {spans} spans shaded'
        parts.append(text)
    if not parts:
        return ''
    return ('<p class="note">Watchdog (the controller\'s /diagnostics; shaded red while '
            'engaged, yellow while resuming): ' + '; '.join(parts) + '.</p>')


def _metrics_table(entries, table_metrics):
    header = ['run', 'joint', 'status', *(label for _, label in table_metrics)]
    rows = []
    for entry in entries:
        m = entry['metrics']
        status = entry['status'] if entry['status'] == 'ok' else \
            f"diverged at t = {entry['diverged_at']:.3f} s"
        joints = entry.get('joints') or [f'{j + 1}' for j in range(len(m['rms_error']))]
        for j, joint in enumerate(joints):
            values = [m.get(key) for key, _ in table_metrics]
            rows.append([entry.get('label', entry['controller']), joint, status,
                         *(cell(v[j] if isinstance(v, list) else v) for v in values)])
    return table_html(header, rows, 'Metrics')


def _claims_table(claims):
    rows = [[c['claim'], c['verdict'], c['evidence']] for c in claims]
    return table_html(['claim (Section 3)', 'verdict', 'evidence'], rows,
                      'Claims of Section 3 (the rules: report.md)')


def run_page(entries, runs, table_metrics, torque_limit=None, title='Run report', claims=None):
    """
    Return the HTML page of the module docstring for ``entries`` and their ``runs``.

    ``table_metrics``: (metric key, column label) of the metrics table, report.md's.
    """
    samples = max(len(s.t) for _, s, _ in runs)
    note = (f'<p class="note">Each curve is thinned for display to the minimum and maximum '
            f'of {DISPLAY_BUCKETS} buckets (of {samples} samples); the full-rate series are '
            'the .npz files beside this page. Click a legend entry to hide or show a run; '
            'drag to zoom (every time axis follows), double-click to reset.</p>')
    sections = [note, watchdog_note(entries), _metrics_table(entries, table_metrics)]
    if claims:
        sections.append(_claims_table(claims))
    return page(title, [section for section in sections if section],
                run_figures(runs, torque_limit, [e.get('watchdog') for e in entries]))


def write_run_page(entries, runs, out_dir, table_metrics, torque_limit=None,
                   title='Run report', claims=None):
    """Write report.html into ``out_dir`` (:func:`run_page`); returns its path."""
    path = os.path.join(out_dir, REPORT_HTML)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(run_page(entries, runs, table_metrics, torque_limit, title, claims))
    return path
