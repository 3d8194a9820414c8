"""
The files of a tuning run: the results JSON and the tuned parameter file.

:func:`results_document` is the results JSON (the setup, every trial's row, the leaders,
the best trial and the Pareto front; report/tuning_report.py draws its report from it
alone); :func:`parameter_file` the ROS 2 parameter file of a trial.
"""

from cnf_fuzzy_ros.campaigns.tuning_problem import METRICS
from cnf_fuzzy_ros.campaigns.tuning_rescore import header_lines
from cnf_fuzzy_ros.campaigns.tuning_selection import best_overrides, best_trial, completed
from cnf_fuzzy_ros.campaigns.tuning_selection import feasible, leaders, margins, NEAR_TIE
from cnf_fuzzy_ros.campaigns.tuning_selection import objective_values, runner_up
from cnf_fuzzy_ros.campaigns.tuning_selection import smallest_margin, study_front
from cnf_fuzzy_ros.params.parameter_files import parameter_file_text
from cnf_fuzzy_ros.params.schema import defaults


def _short(value):
    """Round a number to 6 significant digits (the per-trial history; the best is exact)."""
    return None if value is None else float(f'{value:.6g}')


#: The columns of the results JSON's trial history, one row per trial.
HISTORY_COLUMNS = ('number', 'state', 'values', 'feasible', 'diverged_runs', *METRICS)


def trial_row(trial):
    """
    Return one trial of the results JSON's history: values and worst-joint metrics.

    One row of :data:`HISTORY_COLUMNS`, rounded to 6 significant digits and without the
    parameters, so that thousands of trials stay small; the parameters of any trial are
    in the study storage (and :data:`LEADERS` trials are listed in full).
    """
    attrs = trial.user_attrs
    metrics = attrs.get('metrics', {})
    worst = [None if name not in metrics or None in metrics[name] else
             _short(max(metrics[name])) for name in METRICS]
    return [trial.number, trial.state.name,
            None if trial.values is None else [_short(v) for v in objective_values(trial)],
            trial.values is not None and feasible(trial), attrs.get('diverged_runs'), *worst]


def history_records(document):
    """Return the results JSON's trial history as dicts (worst-joint metrics in one)."""
    records = []
    # a history written before a metric was added lacks its column: read its own columns
    columns = document['history'].get('columns', HISTORY_COLUMNS)
    for row in document['history']['rows']:
        record = dict(zip(columns, row))
        record['worst_joint'] = {name: record.pop(name) for name in METRICS if name in record}
        records.append(record)
    return records


def leader_record(setup, trial):
    """Return a trial in full: parameters, values, constraint values, per-joint metrics."""
    attrs = trial.user_attrs
    return {'number': trial.number, 'overrides': best_overrides(setup, trial),
            'values': objective_values(trial), 'feasible': feasible(trial),
            'constraints': attrs.get('constraints'), 'metrics': attrs.get('metrics'),
            'diverged_runs': attrs.get('diverged_runs')}


def dump_results(document):
    """Return the results JSON text: indented, one line per trial of the history."""
    import json
    head = {key: value for key, value in document.items() if key != 'history'}
    text = json.dumps(head, indent=2, allow_nan=False)
    rows = ',\n'.join(f'      {json.dumps(row, allow_nan=False)}'
                      for row in document['history']['rows'])
    columns = json.dumps(document['history']['columns'])
    return (text[:-2] + ',\n  "history": {\n    "columns": ' + columns
            + ',\n    "rows": [\n' + rows + '\n    ]\n  }\n}\n')


def _changed(name, value, paper):
    """Tell whether ``value`` differs from the paper's (a per-joint number: every joint)."""
    default = paper.get(name)
    if isinstance(default, list) and not isinstance(value, list):
        return [value] * len(default) != default
    return value != default


def parameter_file(setup, trial, command, study_name, storage_label, rescored=None):
    """
    Return the ROS 2 parameter file of a trial: what differs from the paper, and a header.

    The header records the command that made it, the study and the trial, and the
    trial's scores; with ``rescored`` (campaigns.tuning_rescore.rescore) also the p95 of
    the fresh sample.  The file loads like config/tuned.yaml
    (model.robot_model.load_config).
    """
    paper = defaults()
    values = dict(setup.base_values)
    overrides = best_overrides(setup, trial)
    values.update(overrides)
    values['control.controller'] = overrides.get('control.controller', setup.controller)
    # the controller is always named: the gains were tuned for it
    changed = {k: v for k, v in values.items()
               if _changed(k, v, paper) or k == 'control.controller'}
    metrics = trial.user_attrs.get('metrics', {})

    def joined(name):
        return ' / '.join('-' if v is None else f'{v:.4g}' for v in metrics.get(name, []))
    window = values.get('metrics.error_window_start', paper['metrics.error_window_start'])
    over = ('' if setup.model_errors is None else
            f', {setup.aggregate} of {len(setup.model_errors)} sampled model errors')
    lines = [
        "# A tuned configuration -- NOT the paper's. Parameters not listed keep their",
        '# defaults (config/paper.yaml; on a URDF arm the any-arm defaults of docs/robots.md).',
        '# Generated by cnf_fuzzy_tune:',
        f'#   {command}',
        f"# study '{study_name}' ({storage_label}), trial {trial.number} "
        f'(objective {" + ".join(objective_labels(setup))}'
        + (f'; constraints {", ".join(c.label for c in setup.constraints)}' if
           setup.constraints else '') + ')',
        f"# {values['control.controller']}, {setup.duration:g} s runs{over}, per joint:",
        f'#   RMS e {joined("rms_error")} rad; max|e| after {window:g} s '
        f'{joined("max_abs_error_after_5s")} rad;',
        f'#   TV(tau) {joined("torque_total_variation")} N*m; at the torque limit '
        f'{joined("torque_limit_fraction_after_start")} of the ticks after the start window, '
        f'{joined("torque_limit_ticks_in_start")} ticks in it',
        f'#   ({joined("torque_limit_fraction")} of the whole run, the old measure).',
    ]
    if rescored is not None:
        lines += header_lines(rescored, window)
    return parameter_file_text(changed, [line[2:] for line in lines])


def objective_labels(setup):
    """Return the objective terms as text, with their weights for a weighted sum."""
    if setup.weights is None:
        return [t.label for t in setup.objectives]
    return [f'{w:g} x {t.label}' for w, t in zip(setup.weights, setup.objectives)]


def results_document(setup, study, info):
    """
    Return the results JSON: the setup, every trial, the best one and the Pareto front.

    ``info`` carries what the caller knows (command, storage label, base config path,
    this session's trial count and wall time); it is stored as given.
    """
    every = study.get_trials(deepcopy=False)
    trials = completed(study)
    best = best_trial(setup, study)
    feasible_trials = [t for t in trials if feasible(t)]
    front = study_front(trials) if setup.multi_objective else []
    document = {
        **info,
        'study': {'name': study.study_name, 'directions': setup.directions,
                  'trials': len(every), 'completed': len(trials),
                  'feasible': len(feasible_trials)},
        'setup': {**setup.fingerprint(), 'objective_labels': objective_labels(setup),
                  'constraint_bounds': [{'term': c.term.label, 'bound': c.bound}
                                        for c in setup.constraints],
                  'seed': setup.seed, 'batch_size': setup.batch_size,
                  'multi_objective': setup.multi_objective,
                  'model_error_samples': None if setup.model_errors is None else
                  [e.as_dict() for e in setup.model_errors]},
        'leaders': [leader_record(setup, t) for t in leaders(setup, study)],
        'errors': {str(t.number): t.user_attrs['error'] for t in every
                   if t.user_attrs.get('error')},
        'history': {'columns': list(HISTORY_COLUMNS),
                    'rows': [trial_row(t) for t in every]},
        'pareto_front': [t.number for t in front],
        'best': None if best is None else {
            'trial': best.number, 'values': objective_values(best),
            'feasible': feasible(best), 'overrides': best_overrides(setup, best),
            'metrics': best.user_attrs.get('metrics'),
            'diverged_runs': best.user_attrs.get('diverged_runs'),
            'constraints': best.user_attrs.get('constraints'),
            'margins': margins(setup, best)},
        'selection': _selection(setup, study, best),
    }
    return document


def _selection(setup, study, best):
    """Return the rule that chose the best trial, and the runner-up with its margins."""
    second = None if best is None else runner_up(setup, study)
    rule = ('Pareto front, closest to the ideal point' if setup.multi_objective else
            f'smallest objective; near-ties within {NEAR_TIE:g} of it (relative) broken by '
            'the largest smallest relative margin 1 - value / bound over all bounds')
    return {'rule': rule, 'near_tie': NEAR_TIE,
            'best_smallest_margin': None if best is None or not setup.constraints
            else smallest_margin(best),
            'runner_up': None if second is None else {
                'trial': second.number, 'values': objective_values(second),
                'feasible': feasible(second), 'margins': margins(setup, second),
                'smallest_margin': smallest_margin(second) if setup.constraints else None}}
