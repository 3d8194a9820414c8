"""
The tables of docs/drive_and_adaptation.md, rendered from its record.

docs/drive_and_adaptation/record.json is written by ``python -m
cnf_fuzzy_ros.apps.adaptation_study``; each renderer here is a ``render(root) -> str``
of report.generated_docs: max |e| after 5 s per joint, with its ratio to cnf's, for the
sag runs (``sag``) and for the runs where the nominal model is wrong (``friction``,
``light_wrist``).
"""

from cnf_fuzzy_ros.report.result_tables import load_json

RECORD = 'docs/drive_and_adaptation/record.json'
JOINTS = ('pan', 'lift', 'elbow', 'wrist 1', 'wrist 2', 'wrist 3')

#: The sag runs in table order: record key -> the row's label.
SAG_ROWS = {
    'cnf': 'cnf',
    'cnf_af2': "cnf_af2, the paper's law",
    'cnf_af2 chosen': 'cnf_af2 chosen: dead zone on the model error, scaling',
    'cnf_af2 chosen, theta(0) = 0': 'cnf_af2 chosen, θ(0) = 0',
    'cnf_af2 dead zone only': 'cnf_af2, the dead zone alone',
    'cnf_af2 scaling only': 'cnf_af2, the scaling alone',
    'cnf_af2 projection only': 'cnf_af2, projection alone',
    'cnf_af2 e-modification k1 = 1': 'cnf_af2, e-modification k1 = 1',
    'cnf_af2 sigma-modification': 'cnf_af2, σ-modification (prototype)',
    'cnf_af2 Lyapunov dead zone': 'cnf_af2, dead zone on ½xᵀPx (prototype)',
    'cnf_af2 Lyapunov dead zone and projection':
        'cnf_af2, dead zone on ½xᵀPx and projection (prototype)',
}
#: The runs where the model is wrong: (scenario, record key) in table order.
WRONG_MODEL_ROWS = (('friction', 'cnf'), ('friction', 'cnf_af2'),
                    ('friction', 'cnf_af2 chosen'), ('light_wrist', 'cnf'),
                    ('light_wrist', 'cnf_af2'), ('light_wrist', 'cnf_af2 chosen'))


def _ratio(x):
    return f'{x:.3g}'


def _cells(run, reference):
    values = run['max_abs_error_after_5s']
    if reference is None:
        return [f'{v:.4f}' for v in values]
    return [f'{v:.4f} ({_ratio(v / r)})' for v, r in zip(values, reference)]


def sag_table(root):
    """Render the sag runs: max |e| after 5 s [rad] (ratio to cnf's), the largest ratio."""
    runs = load_json(root, RECORD)['sag']['runs']
    reference = runs['cnf']['max_abs_error_after_5s']
    lines = ['| run | ' + ' | '.join(JOINTS) + ' | largest ratio |',
             '|---|' + '---|' * (len(JOINTS) + 1)]
    for key, label in SAG_ROWS.items():
        run = runs[key]
        largest = max(v / r for v, r in zip(run['max_abs_error_after_5s'], reference))
        cells = _cells(run, None if key == 'cnf' else reference)
        lines.append(f'| {label} | ' + ' | '.join(cells) + f' | {_ratio(largest)} |')
    return '\n'.join(lines) + '\n'


def wrong_model_table(root):
    """Render friction and light_wrist: max |e| after 5 s [rad] (ratio to cnf's)."""
    record = load_json(root, RECORD)
    lines = ['| scenario, run | ' + ' | '.join(JOINTS) + ' |',
             '|---|' + '---|' * len(JOINTS)]
    for scenario, key in WRONG_MODEL_ROWS:
        runs = record[scenario]['runs']
        reference = None if key == 'cnf' else runs['cnf']['max_abs_error_after_5s']
        lines.append(f'| {scenario}, {key} | ' + ' | '.join(_cells(runs[key], reference))
                     + ' |')
    return '\n'.join(lines) + '\n'
