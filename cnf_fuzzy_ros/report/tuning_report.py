"""
The report of a tuning run (campaigns/tuning.py): report.md, the history and the trade-off.

Drawn from the results JSON alone (campaigns.tuning_results.results_document), so a
committed study renders again without its storage.
"""

import math
import os

from cnf_fuzzy_ros.campaigns.tuning_results import history_records
from cnf_fuzzy_ros.report.figures import load_pyplot
from cnf_fuzzy_ros.report.markdown import cell


def _log_axis(ax, which):
    """Log scale with plain tick labels (mathtext labels cost a second per figure here)."""
    from matplotlib.ticker import FormatStrFormatter, NullFormatter
    getattr(ax, f'set_{which}scale')('log')
    axis = ax.xaxis if which == 'x' else ax.yaxis
    axis.set_major_formatter(FormatStrFormatter('%g'))
    axis.set_minor_formatter(NullFormatter())


def _plottable(record):
    return record['state'] == 'COMPLETE' and not record['diverged_runs']


def draw_history(document, path):
    """Plot each objective per trial, feasible or not, and the best feasible so far."""
    pyplot = load_pyplot()
    labels = (document['setup']['objectives'] if document['setup']['multi_objective']
              else [' + '.join(document['setup']['objective_labels'])])
    fig, axes = pyplot.subplots(len(labels), 1, figsize=(8, 1.5 + 2.5 * len(labels)),
                                squeeze=False, sharex=True)
    records = [r for r in history_records(document) if _plottable(r)]
    for i, (ax, label) in enumerate(zip(axes[:, 0], labels)):
        for ok, style in ((True, {'color': 'tab:blue', 'marker': 'o', 'label': 'feasible'}),
                          (False, {'color': '0.6', 'marker': 'x', 'label': 'infeasible'})):
            chosen = [r for r in records if r['feasible'] == ok]
            ax.scatter([r['number'] for r in chosen], [r['values'][i] for r in chosen],
                       s=10, **style)
        best, xs, ys = math.inf, [], []
        for r in records:
            if r['feasible'] and r['values'][i] < best:
                best = r['values'][i]
            if math.isfinite(best):
                xs.append(r['number'])
                ys.append(best)
        if xs and not document['setup']['multi_objective']:
            ax.step(xs, ys, where='post', color='tab:red', label='best feasible so far')
        _log_axis(ax, 'y')
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel('trial')
    diverged = sum(1 for r in history_records(document) if r['diverged_runs'])
    fig.suptitle(f"Optimisation history: study {document['study']['name']}"
                 + (f' ({diverged} trials with diverged runs not drawn)' if diverged else ''))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot.close(fig)


def draw_pareto(document, path):
    """
    Plot the trade-off between two quantities, the Pareto front and the best trial.

    Multi-objective: the first two objectives.  Single objective: the worst-joint RMS
    error against the worst-joint torque total variation, with their bounds.
    """
    pyplot = load_pyplot()
    setup = document['setup']
    records = [r for r in history_records(document) if _plottable(r)]
    if setup['multi_objective']:
        names = setup['objectives'][:2]

        def point(r):
            return r['values'][0], r['values'][1]
    else:
        names = ['rms_error', 'torque_total_variation']

        def point(r):
            return r['worst_joint']['rms_error'], r['worst_joint']['torque_total_variation']
    fig, ax = pyplot.subplots(figsize=(7, 5.5))
    for ok, style in ((True, {'color': 'tab:blue', 'marker': 'o', 'label': 'feasible'}),
                      (False, {'color': '0.6', 'marker': 'x', 'label': 'infeasible'})):
        chosen = [point(r) for r in records if r['feasible'] == ok]
        if chosen:
            ax.scatter(*zip(*chosen), s=12, **style)
    if len(names) == 2:
        pool = [r for r in records if r['feasible']] or records
        front = [r for r in pool if not any(
            all(b <= a for a, b in zip(point(r), point(o)))
            and any(b < a for a, b in zip(point(r), point(o))) for o in pool)]
        front.sort(key=point)
        if front:
            ax.plot(*zip(*[point(r) for r in front]), color='tab:orange', marker='s',
                    markersize=4, label='Pareto front')
    _draw_front(ax, document.get('front'), names)
    best = document['best']
    if best is not None:
        record = next(r for r in history_records(document) if r['number'] == best['trial'])
        if _plottable(record):
            ax.scatter(*point(record), s=120, marker='*', color='tab:red', zorder=5,
                       label=f"chosen: trial {best['trial']}")
    for bound in setup['constraint_bounds']:
        if bound['term'] == names[0]:
            ax.axvline(bound['bound'], color='k', linestyle='--', linewidth=0.8)
        if len(names) > 1 and bound['term'] == names[1]:
            ax.axhline(bound['bound'], color='k', linestyle='--', linewidth=0.8)
    _log_axis(ax, 'x')
    _log_axis(ax, 'y')
    ax.set_xlabel(f'{names[0]} (worst joint)' if '[' not in names[0] else names[0])
    ax.set_ylabel(f'{names[1]} (worst joint)' if '[' not in names[1] else names[1])
    ax.grid(True, alpha=0.3, which='both')
    ax.legend(fontsize=8)
    ax.set_title('Trade-off of the trials (dashed: constraint bounds'
                 + (', dash-dotted: goals)' if document.get('front') else ')'))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot.close(fig)


def _draw_front(ax, front, names):
    """Draw the front re-scored on fresh model errors, the references and the goals' bounds."""
    if not front or front['objective_labels'][:2] != list(names):
        return
    points = sorted(p['objectives'][:2] for p in front['points'])
    if points:
        ax.plot(*zip(*points), color='tab:green', marker='D', markersize=4, linestyle=':',
                label=f"front re-scored ({front['runs']} fresh model errors)")
    for reference in front['references']:
        ax.scatter(*reference['objectives'][:2], s=90, marker='P', color='tab:purple',
                   zorder=5, label=f"{reference['reference']} (re-scored)")
    for goal in front['goals']:
        if goal['term'] == names[0]:
            ax.axvline(goal['bound'], color='tab:green', linestyle='-.', linewidth=0.8)
        if goal['term'] == names[1]:
            ax.axhline(goal['bound'], color='tab:green', linestyle='-.', linewidth=0.8,
                       label=f"goal {goal['term']} <= {goal['bound']:g}")


def report_markdown(document):
    """Return report.md of a tuning run: command, space, objective, best trial, figures."""
    setup, study, best = document['setup'], document['study'], document['best']
    lines = [f"# Tuning: study {study['name']}", '',
             f"Command: `{document['command']}`", '',
             f"Storage: {document['storage']}; {study['trials']} trials in the study "
             f"({study['completed']} completed, {study['feasible']} feasible); this session "
             f"ran {document['session']['trials']} trials in "
             f"{document['session']['wall_time_s']:.0f} s "
             f"(evaluated by {document['session']['evaluator']}).", '',
             f"Base: {document['base']}; controller {setup['controller']}; "
             f"{setup['duration']:g} s runs; "
             + ('nominal model (no model error)' if not setup['model_errors'] else
                f"each trial over {setup['model_errors']} sampled model errors "
                f"({setup['aggregate']} run counts)") + '.', '',
             '## Search space', '', '| parameter | range |', '|---|---|']
    lines += [f'| `{name}` | {_describe(entry)} |'
              for name, entry in setup['space']['parameters'].items()]
    lines += ['', '## Objective and constraints', '',
              ('Multi-objective (NSGA-II), minimise each of: ' if setup['multi_objective']
               else 'Minimise (TPE): ') + ' + '.join(setup['objective_labels']) + '.',
              'Constraints: ' + (', '.join(setup['constraints']) or 'none') + '.', '']
    if best is None:
        lines.append('No trial completed.')
    else:
        lines += [f"## Chosen: trial {best['trial']} ("
                  + ('feasible' if best['feasible'] else 'NOT feasible: no trial met every '
                     'constraint; the least violation') + ')', '',
                  '| parameter | value |', '|---|---|']
        lines += [f'| `{k}` | {cell(v)} |' for k, v in best['overrides'].items()]
        lines += ['', '| metric (per joint) | value |', '|---|---|']
        lines += [f'| {k} | {cell(v)} |' for k, v in (best['metrics'] or {}).items()]
        lines += _margin_lines(document)
        lines += _rescore_lines(document.get('rescore'))
    lines += front_lines(document.get('front'))
    lines += ['', '![optimisation history](history.png)', '', '![trade-off](pareto.png)', '']
    return '\n'.join(lines)


#: The columns of the re-scored front's table: (heading, where, metric).
FRONT_COLUMNS = (
    ('nominal RMS e [rad]', 'nominal', 'rms_error'),
    ('nominal max|e| t>5s [rad]', 'nominal', 'max_abs_error_after_5s'),
    ('nominal TV [N*m]', 'nominal', 'torque_total_variation'),
    ('nominal at limit after start', 'nominal', 'torque_limit_fraction_after_start'),
    ('p95 RMS e [rad]', 'p95', 'rms_error'),
    ('p95 max|e| t>5s [rad]', 'p95', 'max_abs_error_after_5s'),
    ('p95 TV [N*m]', 'p95', 'torque_total_variation'),
)


def front_lines(front, shown=None):
    """
    Return the re-scored Pareto front: one row per point, its goals and the verdict.

    ``shown``: at most this many front points, evenly spaced along the front (its two
    ends included), the rest counted in a line; None shows every point.
    """
    if not front:
        return []
    points = front['points']
    if shown is not None and len(points) > shown:
        picks = sorted({round(i * (len(points) - 1) / (shown - 1)) for i in range(shown)})
        points = [points[i] for i in picks]
    lines = ['', '## The Pareto front re-scored', '',
             f"Every point of the front ({len(front['points'])}, objectives "
             f"{', '.join(front['objective_labels'])}, searched on {front['searched_runs']} "
             f"model errors) run again on the nominal plant and on {front['runs']} fresh "
             f"model errors (seed {front['seed']}, none of them searched); p95 per joint "
             'over the fresh runs (a diverged run counts as 1e6).', '',
             'Goals: ' + ', '.join(f"`{g['term']}<={g['bound']:g}`" for g in front['goals'])
             + ', and no diverged run.', '', f"**Verdict**: {front['verdict']}", '',
             '| point | ' + ' | '.join(h for h, _, _ in FRONT_COLUMNS)
             + ' | diverged | goals missed |',
             '|---|' + '---|' * (len(FRONT_COLUMNS) + 2)]
    rows = [(f"trial {p['trial']}", p) for p in points] + \
        [(f"`{r['reference']}`", r) for r in front['references']]
    for name, point in rows:
        missed = [g for g, judged in point['goals'].items() if not judged['met']]
        lines.append(f'| {name} | ' + ' | '.join(cell(point[where][metric])
                                                 for _, where, metric in FRONT_COLUMNS)
                     + f" | {point['diverged_runs']} | {', '.join(missed) or 'none'} |")
    if len(points) < len(front['points']):
        lines += ['', f"{len(points)} of the {len(front['points'])} front points shown, evenly "
                  'spaced along the front (every point: the report of the results).']
    return lines


def _rescore_lines(rescored):
    """Return the chosen trial on the searched and on the fresh model errors, side by side."""
    if not rescored:
        return []
    search, fresh = rescored['search_sample'], rescored['fresh_sample']
    lines = ['', '### Re-scored on fresh model errors', '',
             f"The search scored every trial on {search['runs']} model errors (seed "
             f"{search['seed']}); the chosen one was run again on {fresh['runs']} fresh ones "
             f"(seed {fresh['seed']}, none of them searched), {fresh['aggregate']} run "
             f"counting as in the search. Diverged: {search['diverged_runs']} of "
             f"{search['runs']} searched, {fresh['diverged_runs']} of {fresh['runs']} fresh.",
             '', f"| metric (per joint) | searched ({search['aggregate']} of {search['runs']}) "
             f"| fresh ({fresh['aggregate']} of {fresh['runs']}) | fresh p95 (non-diverged) |",
             '|---|---|---|---|']
    for key, value in (fresh['metrics'] or {}).items():
        p95 = (fresh['montecarlo'].get(key) or {}).get('p95')
        lines.append(f"| {key} | {cell((search['metrics'] or {}).get(key))} | {cell(value)} "
                     f'| {cell(p95)} |')
    if fresh['margins']:
        lines += ['', '| bound | margin, searched | margin, fresh |', '|---|---|---|']
        lines += [f"| `{label}` | {cell(search['margins'].get(label))} | {cell(margin)} |"
                  for label, margin in fresh['margins'].items()]
    return lines


def _margin_lines(document):
    """Return the lines of the selection rule and every bound's margin (chosen, runner-up)."""
    selection, best = document.get('selection'), document['best']
    if not selection:           # a results JSON written before the selection with margin
        return []
    lines = ['', f"Selection: {selection['rule']}.", '']
    runner = selection['runner_up']
    if not best.get('margins'):
        return lines
    head = f"| bound | margin, chosen: trial {best['trial']} |"
    rule = '|---|---|'
    if runner is not None:
        head += f" margin, runner-up: trial {runner['trial']} |"
        rule += '---|'
    lines += ['Relative margin 1 - value / bound of the worst joint (unrounded, shown to '
              '4 digits; below 0: the bound is missed).', '', head, rule]
    for label, margin in best['margins'].items():
        row = f'| `{label}` | {margin:.4g} |'
        if runner is not None:
            row += f" {runner['margins'][label]:.4g} |"
        lines.append(row)
    return lines


def write_report(document, out_dir):
    """Write report.md, history.png and pareto.png of a results document into ``out_dir``."""
    draw_history(document, os.path.join(out_dir, 'history.png'))
    draw_pareto(document, os.path.join(out_dir, 'pareto.png'))
    with open(os.path.join(out_dir, 'report.md'), 'w', encoding='utf-8') as stream:
        stream.write(report_markdown(document))


def _describe(entry):
    if 'choices' in entry:
        text = 'one of ' + ', '.join(map(str, entry['choices']))
    else:
        text = f"[{entry['low']:g}, {entry['high']:g}]" + (', log' if entry['log'] else '')
        text += f", step {entry['step']:g}" if entry.get('step') else ''
    return text + (', one per joint' if entry.get('per_joint') else
                   ', one per entry' if entry.get('per_entry') else '')
