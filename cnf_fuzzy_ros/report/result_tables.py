"""
The result tables of the docs pages, each rendered from a committed record.

Each function returns a renderer ``render(root) -> str`` (or is one): the Markdown body of
one generated block of report.generated_docs, read from the record files under the
repository ``root``.  The benchmark tables are report.benchmark_tables'.
"""

import json
import os

from cnf_fuzzy_ros.evaluation.claims import claims_markdown
from cnf_fuzzy_ros.report.markdown import cell
from cnf_fuzzy_ros.report.outputs import metrics_markdown
from cnf_fuzzy_ros.report.tuning_report import front_lines


def load_json(root, path):
    """Return the JSON record ``path`` (relative to the repository ``root``)."""
    with open(os.path.join(root, path), encoding='utf-8') as stream:
        return json.load(stream)


def summary_table(paths):
    """
    Render the README's small results table: RMS error and torque variation per controller.

    ``paths`` maps a configuration label to an offline report's metrics.json; one row per
    controller, two cells (RMS e, TV(tau); joint after joint) per configuration.
    """
    def render(root):
        documents = {label: {run['controller']: run for run in load_json(root, path)['runs']}
                     for label, path in paths.items()}
        controllers = list(next(iter(documents.values())))
        head = ['| controller | ' + ' | '.join(
            f'{label}: RMS e [rad] | {label}: TV(tau) [N*m]' for label in documents) + ' |',
            '|---' * (1 + 2 * len(documents)) + '|']
        rows = []
        for name in controllers:
            cells = []
            for runs in documents.values():
                metrics = runs[name]['metrics']
                cells += [cell(metrics['rms_error'], '.3g'),
                          cell(metrics['torque_total_variation'], '.0f')]
            rows.append(f'| {name} | ' + ' | '.join(cells) + ' |')
        return '\n'.join(head + rows) + '\n'
    return render


def offline_metrics(path):
    """Render the metrics table of an offline report's metrics.json."""
    def render(root):
        return metrics_markdown(load_json(root, path)['runs'])
    return render


def offline_claims(path):
    """Render the claims table of an offline report's metrics.json."""
    def render(root):
        return claims_markdown(load_json(root, path)['claims'])
    return render


def arm_structures_table(paths):
    """
    Render one arm's offline runs under each fuzzy structure: one row per controller.

    ``paths`` maps a structure name to its report's metrics.json; per-joint cells list
    one value per joint, in the order of the run's ``joints``.
    """
    def render(root):
        lines, joints = [], None
        for structure, path in paths.items():
            for run in load_json(root, path)['runs']:
                joints = joints or run.get('joints')
                m = run['metrics']
                cells = [', '.join(f'{v:{spec}}' for v in m[key]) for key, spec in
                         (('rms_error', '.4f'), ('torque_total_variation', '.4g'),
                          ('torque_limit_fraction', '.3f'))]
                lines.append(f"| {run['controller']} | {structure} | {run['status']} | "
                             + ' | '.join(cells) + ' |')
        head = [f"Joints, in each cell's order: {', '.join(joints or [])}.", '',
                '| controller | fuzzy.structure | status | RMS e [rad] | TV(tau) [N*m] | '
                'torque-limit fraction |', '|---|---|---|---|---|---|']
        return '\n'.join(head + lines) + '\n'
    return render


#: The metrics of a tuning table: (key, header, number format).
TUNING_COLUMNS = (('rms_error', 'RMS e [rad]', '.4g'),
                  ('max_abs_error_after_5s', 'max|e| t>5s [rad]', '.4g'),
                  ('torque_total_variation', 'TV(tau) [N*m]', '.4g'),
                  ('torque_limit_fraction_after_start', 'at limit after start', '.3g'),
                  ('torque_limit_ticks_in_start', 'at limit in start [ticks]', 'g'),
                  ('torque_limit_fraction', 'at limit, whole run (old)', '.3g'))


def _space_text(space):
    parts = []
    for name, entry in space['parameters'].items():
        if 'choices' in entry:
            text = 'one of ' + ', '.join(map(str, entry['choices']))
        else:
            text = f"[{entry['low']:g}, {entry['high']:g}]" + (' log' if entry['log'] else '')
        parts.append(f'`{name}` {text}' + (' per joint' if entry.get('per_joint') else ''))
    return '; '.join(parts)


def tuning_table(results_path, reference_path, reference_label, targets=None):
    """
    Render a cnf_fuzzy_tune result beside reference runs, against the tuner's bounds.

    ``results_path``: the tuner's results.json; ``reference_path``: an offline report's
    metrics.json whose cnf_af1 and cnf_af2 runs are shown above the tuned one.  A row
    meets the target when every joint is within every bound the tuner was given.
    ``targets`` ({metric: bound}), when given, adds a column judging every row against
    them too (e.g. the issue's four bounds, one of them the study's objective).
    """
    def within(metrics, bounds):
        return all(v is not None and v <= bound for key, bound in bounds.items()
                   for v in metrics.get(key, [None]))

    def mark(met):
        return '**yes**' if met else 'no'

    def render(root):
        document = load_json(root, results_path)
        setup, study, best = document['setup'], document['study'], document['best']
        bounds = {b['term']: b['bound'] for b in setup['constraint_bounds']}
        # a record made before a metric existed shows the columns it has
        columns = [c for c in TUNING_COLUMNS if best is None or c[0] in best['metrics']]

        def row(label, metrics):
            cells = [' / '.join('-' if v is None else f'{v:{spec}}'
                                for v in metrics.get(key, [None]))
                     for key, _, spec in columns]
            cells.append(mark(within(metrics, bounds)))
            if targets:
                cells.append(mark(within(metrics, targets)))
            return f'| {label} | ' + ' | '.join(cells) + ' |'
        lines = ['| run | ' + ' | '.join(h for _, h, _ in columns)
                 + ' | within every bound' + (' | within the target' if targets else '')
                 + ' |',
                 '|---' * (len(columns) + 2 + bool(targets)) + '|']
        for run in load_json(root, reference_path)['runs']:
            if run['controller'] in ('cnf_af1', 'cnf_af2'):
                lines.append(row(f"{reference_label} {run['controller']} "
                                 f"({run['metrics']['duration']:g} s, {run['status']})",
                                 run['metrics']))
        if best is not None:
            controller = best['overrides'].get('control.controller', setup['controller'])
            lines.append(row(f"**tuned** {controller} ({setup['duration']:g} s, trial "
                             f"{best['trial']})", best['metrics']))
        lines.append('| bound given to the tuner | ' + ' | '.join(
            f'<= {bounds[key]:g}' if key in bounds else '' for key, _, _ in columns)
            + ' | |' + (' |' if targets else ''))
        if targets:
            lines.append('| the target | ' + ' | '.join(
                f'<= {targets[key]:g}' if key in targets else ''
                for key, _, _ in columns) + ' | | |')
        runs = (f"{setup['duration']:g} s runs" + (
            '' if not setup['model_errors'] else
            f", each trial the {setup['aggregate']} of {setup['model_errors']} sampled model "
            'errors'))
        session = document['session']
        head = (f"Study `{study['name']}`: {study['trials']} trials ({study['feasible']} "
                f"within every bound), the last session {session['trials']} trials in "
                f"{session['wall_time_s']:.0f} s; {runs}; objective "
                f"{' + '.join(setup['objective_labels'])}. Chosen: trial {best['trial']}"
                + (' (within every bound)' if best and best['feasible'] else
                   ' (NOT within every bound: the least violation)') + '. Produced by '
                f"`{document['command']}`.\n\nSearch space: {_space_text(setup['space'])}."
                '\n\n')
        return head + '\n'.join(lines) + '\n'
    return render


#: Front points shown in the docs block (report.md shows every one).
FRONT_SHOWN = 12


def tuning_front_table(results_path):
    """
    Render a multi-objective cnf_fuzzy_tune result's re-scored Pareto front.

    The study's size and command, then report.tuning_report.front_lines: the goals, the
    verdict (computed by campaigns.tuning_front when the command ran) and one row per
    front point and reference, nominal and fresh p95.
    """
    def render(root):
        document = load_json(root, results_path)
        study, session, front = document['study'], document['session'], document['front']
        head = (f"Study `{study['name']}`: {study['trials']} trials ({study['feasible']} "
                f"within every constraint), the last session {session['trials']} trials in "
                f"{session['wall_time_s']:.0f} s, the front re-scored in "
                f"{front['wall_time_s']:.0f} s. Produced by `{document['command']}`.")
        lines = front_lines(front, FRONT_SHOWN)[2:] + ['', searched_extremes(document)]
        return head + '\n' + '\n'.join(lines) + '\n'
    return render


def searched_extremes(document):
    """
    Return a sentence: each objective's smallest value over every completed trial.

    Feasible or not, on the searched sample (the results JSON's history, 6 significant
    digits): how far the search itself got on each objective, the constraints aside.
    """
    labels = document['setup']['objectives']
    rows = [dict(zip(document['history']['columns'], row))
            for row in document['history']['rows']]
    done = [r for r in rows if r['state'] == 'COMPLETE' and r['values'] is not None]
    if not done:
        return 'No trial completed.'
    parts = []
    for i, label in enumerate(labels):
        best = min(done, key=lambda r: (r['values'][i], r['number']))
        others = ', '.join(f'{other} {best["values"][k]:.4g}'
                           for k, other in enumerate(labels) if k != i)
        parts.append(f"the smallest {label} is {best['values'][i]:.4g} (trial "
                     f"{best['number']}, {'feasible' if best['feasible'] else 'infeasible'}"
                     + (f', {others}' if others else '') + ')')
    return (f'Over all {len(done)} completed trials of the study, feasible or not, on the '
            f"searched sample: {'; '.join(parts)}.")


def fault_table(root):
    """Return the scenario table of docs/faults/table.md (written by fault_scenarios)."""
    with open(os.path.join(root, 'docs/faults/table.md'), encoding='utf-8') as stream:
        lines = stream.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith('|')),
               len(lines))
    return '\n'.join(lines[start:end]) + '\n'


def torque_bound_table(root):
    """Return the witness table of docs/tuning_torque_bound (campaigns.torque_bound)."""
    from cnf_fuzzy_ros.campaigns.torque_bound import report_markdown
    lines = report_markdown(load_json(root, TORQUE_BOUND_JSON)).splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    return '\n'.join(line for line in lines[start:] if line) + '\n'


#: The committed sweep of campaigns.torque_bound (regenerate_docs.regenerate_torque_bound).
TORQUE_BOUND_JSON = 'docs/tuning_torque_bound/witness.json'


def set_point_design_table(path):
    """Render the set-point design table of a cnf_fuzzy_design JSON (control/cnf_design.py)."""
    def render(root):
        from cnf_fuzzy_ros.control.cnf_design import design_table
        return design_table(load_json(root, path))
    return render


def step_study_verdicts(paths):
    """Render the step study's verdict table of each arm's steps.json, arm after arm."""
    def render(root):
        from cnf_fuzzy_ros.campaigns.step_response import claims_markdown
        return claims_markdown([row for path in paths
                                for row in load_json(root, path)['claims']])
    return render


def step_study_runs(paths, multiples=(1.0,)):
    """Render each arm's step measurements at ``multiples`` x r_max, one table per arm."""
    def render(root):
        from cnf_fuzzy_ros.campaigns.step_response import runs_markdown
        parts = []
        for path in paths:
            document = load_json(root, path)
            parts.append(f"**{document['arm']}** ({', '.join(document['joints'])}; each cell "
                         'spans the joints):\n\n' + runs_markdown(document, multiples))
        return '\n'.join(parts)
    return render


def step_study_guarantee(paths):
    """Render, per arm and variant, how the joint-steps inside the guarantee ended."""
    def render(root):
        lines = ['| arm | variant | joint-steps inside | left the ellipsoid | missed the target '
                 '| sat_h active | outside the guarantee |', '|---|---|---|---|---|---|---|']
        for path in paths:
            document = load_json(root, path)
            for key, row in document['guarantee_checks'].items():
                lines.append(f"| {document['arm']} | {key} | {row['inside_steps']} | "
                             f"{row['left_ellipsoid']} | {row['missed_target']} | "
                             f"{row['sat_h_active']} | {row['outside_steps']} |")
        return '\n'.join(lines) + '\n'
    return render


STEP_STUDY_JSON = ('docs/step_study/paper/steps.json', 'docs/step_study/ur5e/steps.json')


def montecarlo_table(path):
    """Render a cnf_fuzzy_montecarlo campaign JSON: what ran, then RMS p50 / p95 / max."""
    def render(root):
        from cnf_fuzzy_ros.report.montecarlo_report import campaign_caption, robustness_markdown
        document = load_json(root, path)
        return campaign_caption(document) + '\n' + robustness_markdown(document)
    return render
