"""
The interactive reports of campaigns and designs: report.html beside report.md.

* **A Monte Carlo campaign** (``cnf_fuzzy_montecarlo --out``): per metric one figure,
  a row per joint, the ECDF and the histogram of each (configuration, controller) over
  the non-diverged runs, one legend group each; the worst cases with the command that
  replays each.
* **A tuning study** (``cnf_fuzzy_tune --out``): Optuna's own plotly figures
  (``optuna.visualization``) of the optimisation history, the Pareto front (two or
  three objectives) and the parameter importances, from the study's storage.
* **A set-point design** (``cnf_fuzzy_design --out``): per joint the invariant
  ellipsoid {x : x^T P x <= c_delta} in the (e, e_dot) plane with the admissible
  step's initial state on it.

Each page is built by report.interactive_page (plotly.js inlined, opens offline).
"""

import html
import os

from cnf_fuzzy_ros.report.interactive_page import page, table_html
from cnf_fuzzy_ros.report.markdown import cell
import numpy as np

__all__ = ['design_page', 'montecarlo_page', 'study_page', 'write_page', 'REPORT_HTML']

REPORT_HTML = 'report.html'
COLORS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2')
METRIC_LABELS = {'rms_error': 'RMS e [rad]', 'max_abs_error_after_5s': 'max |e| after 5 s [rad]',
                 'torque_total_variation': 'TV(tau) [N*m]',
                 'torque_limit_fraction_after_start': 'at the torque limit after the start '
                                                      'window',
                 'torque_limit_ticks_in_start': 'ticks at the torque limit in the start window',
                 'torque_limit_fraction': 'at the torque limit, whole run (old measure)'}


def write_page(text, out_dir):
    """Write ``text`` as report.html in ``out_dir``; returns its path."""
    path = os.path.join(out_dir, REPORT_HTML)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return path


def _result_name(result, several):
    return f"{result['config']} [{result['controller']}]" if several else result['controller']


def montecarlo_figures(document, by_pair, metrics=tuple(METRIC_LABELS)):
    """Return [(Figure, False)]: per metric the ECDFs and histograms (module docstring)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    joints = document['campaign']['joints']
    results = document['results']
    several = len({r['config'] for r in results}) > 1
    figures = []
    for key in metrics:
        if not all(key in r['metrics'] for r in results):
            continue            # a record made before the metric existed
        figure = make_subplots(rows=len(joints), cols=2, horizontal_spacing=0.08,
                               subplot_titles=[f'{joint}: {kind}' for joint in joints
                                               for kind in ('ECDF', 'histogram')])
        figure.update_layout(title=f"{METRIC_LABELS[key]} over {document['campaign']['runs']} "
                             'runs (non-diverged)', height=max(320, 230 * len(joints)),
                             legend={'groupclick': 'togglegroup'}, barmode='overlay')
        for p, result in enumerate(results):
            name, color = _result_name(result, several), COLORS[p % len(COLORS)]
            for j in range(len(joints)):
                values = np.sort(np.asarray(
                    [run['metrics'][key][j] for run in by_pair[p]
                     if run['status'] == 'ok' and run['metrics'][key][j] is not None],
                    dtype=float))
                if not values.size:
                    continue
                figure.add_trace(go.Scatter(
                    x=values, y=np.arange(1, values.size + 1) / values.size, mode='lines',
                    line={'shape': 'hv', 'color': color}, name=name, legendgroup=name,
                    showlegend=j == 0), row=j + 1, col=1)
                figure.add_trace(go.Histogram(
                    x=values, nbinsx=30, name=name, legendgroup=name, showlegend=False,
                    marker={'color': color}, opacity=0.45), row=j + 1, col=2)
        figures.append((figure, False))
    return figures


def _cases_table(cases):
    rows = [[c['case'], c['why'], c['controller'], c['run'], c['status'],
             cell(c['metrics'].get('rms_error')), c['command']] for c in cases]
    return table_html(['case', 'why', 'controller', 'run', 'status', 'RMS e [rad]',
                       'replay it'], rows, 'Worst cases (each replays with its command)')


def _percentile_table(document):
    several = len({r['config'] for r in document['results']}) > 1
    rows = []
    for result in document['results']:
        for key in (key for key in METRIC_LABELS if key in result['metrics']):
            stats = result['metrics'][key]
            rows.append([_result_name(result, several), METRIC_LABELS[key],
                         *(cell(stats.get(s)) for s in ('p50', 'p95', 'p99', 'max'))])
    return table_html(['run', 'metric', 'p50', 'p95', 'p99', 'max'], rows,
                      'Percentiles per joint (non-diverged runs)')


def montecarlo_page(document, by_pair, cases):
    """Return the Monte Carlo page for the campaign JSON, its runs per pair and its cases."""
    campaign = document['campaign']
    diverged = ', '.join(f"{_result_name(r, False)} {r['diverged']}/{r['runs']}"
                         for r in document['results'])
    note = (f'<p class="note">Command: <code>{html.escape(campaign["command"])}</code>; '
            f"{campaign['runs']} runs of {campaign['duration']:g} s per pair; diverged: "
            f'{html.escape(diverged)}. Click a legend entry to hide or show a run.</p>')
    return page('Monte Carlo campaign', [note, _percentile_table(document),
                                         _cases_table(cases)],
                montecarlo_figures(document, by_pair))


def study_figures(study, names=None):
    """
    Return [(Figure, False)]: Optuna's history, Pareto front and importances of ``study``.

    ``names``: the objectives' names (the results JSON's ``objective_labels``).
    """
    from optuna import visualization
    directions = len(study.directions)
    names = list(names or [])
    names += [f'objective {i}' for i in range(len(names), directions)]
    figures = []
    if directions == 1:
        figures.append((visualization.plot_optimization_history(study), False))
    else:
        for i in range(directions):
            figures.append((visualization.plot_optimization_history(
                study, target=lambda t, i=i: t.values[i], target_name=names[i]), False))
        if directions in (2, 3):
            figures.append((visualization.plot_pareto_front(study, target_names=names),
                            False))
    completed = [t for t in study.trials if t.state.name == 'COMPLETE']
    if len(completed) >= 2 and len(completed[0].params) >= 2:
        target = None if directions == 1 else (lambda t: t.values[0])
        figures.append((visualization.plot_param_importances(
            study, target=target, target_name=names[0]), False))
    return figures


def study_page(document, study):
    """Return the tuning page: the results JSON's choice and Optuna's figures of ``study``."""
    best = document.get('best') or {}
    rows = [[key, cell(value)] for key, value in sorted((best.get('metrics') or {}).items())]
    note = (f"<p class=\"note\">Study {html.escape(str(document['study'].get('name')))}: "
            f"{document['study'].get('trials')} trials, "
            f"{document['study'].get('feasible')} feasible; the chosen trial is "
            f"{best.get('trial')}.</p>")
    return page('Tuning study', [note, table_html(['metric', 'chosen trial'], rows)],
                study_figures(study, (document.get('setup') or {}).get('objective_labels')))


def design_figures(design):
    """
    Return [(Figure, False)]: per joint the invariant ellipsoid and the admissible step.

    In the (e, e_dot) plane: the boundary x^T P x = c_delta, the linear region's edges
    F x = +-h, and the initial errors (+-step, 0) of the admissible step.
    """
    import plotly.graph_objects as go
    figures = []
    for joint in design['joints']:
        p = np.asarray(joint['P'], dtype=float)
        level = float(joint['c_delta'])
        angle = np.linspace(0.0, 2.0 * np.pi, 361)
        # x^T P x = c on the boundary: x = sqrt(c) L^-T u with P = L L^T and |u| = 1
        lower = np.linalg.cholesky(p)
        circle = np.vstack([np.cos(angle), np.sin(angle)])
        boundary = np.sqrt(level) * np.linalg.solve(lower.T, circle)
        step = float(joint['max_step'])
        figure = go.Figure(layout={
            'title': f"{joint['joint']}: invariant ellipsoid x^T P x <= c_delta ({level:.4g}), "
                     f'admissible step {step:.4g} rad',
            'xaxis': {'title': 'e [rad]'}, 'yaxis': {'title': 'e_dot [rad/s]'},
            'height': 420})
        figure.add_trace(go.Scatter(x=boundary[0], y=boundary[1], mode='lines',
                                    name='x^T P x = c_delta'))
        gain, h = np.asarray(joint['F'], dtype=float), float(joint['h'])
        e = np.array([boundary[0].min(), boundary[0].max()]) * 1.2
        for sign in (1.0, -1.0):             # F x = sign h: e_dot = (sign h - F_1 e) / F_2
            figure.add_trace(go.Scatter(x=e, y=(sign * h - gain[0] * e) / gain[1],
                                        mode='lines', line={'dash': 'dot', 'color': 'grey'},
                                        name='|F x| = h (linear region)', legendgroup='h',
                                        showlegend=sign > 0))
        figure.add_trace(go.Scatter(x=[-step, step], y=[0.0, 0.0], mode='markers',
                                    name='initial error of the admissible step',
                                    marker={'size': 9}))
        figure.update_yaxes(range=[1.3 * boundary[1].min(), 1.3 * boundary[1].max()])
        figures.append((figure, False))
    return figures


def design_page(design):
    """Return the set-point design page for ``design``, cnf_fuzzy_design's JSON document."""
    rows = [[j['joint'], cell(j['c_delta']), cell(j['h']), cell(j['max_step'])]
            for j in design['joints']]
    return page('CNF set-point design',
                [table_html(['joint', 'c_delta', 'h', 'admissible step [rad]'], rows)],
                design_figures(design))
