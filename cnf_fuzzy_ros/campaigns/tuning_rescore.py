"""
The tuner's pick re-scored on a fresh, larger sample of model errors (issue 23, item 3).

A study over K model errors (``cnf_fuzzy_tune --model-errors K``) picks the trial that
does best on those K plants: its p95 (or worst run) is the one the search fitted.
:func:`rescore` runs the chosen trial again on N fresh plants, drawn from the same
distribution with another seed (run i from ``default_rng([fresh_seed, i])``, the
search's from ``default_rng([seed, i])``: two seed sequences, so no plant of one is a
plant of the other), and reports both:

* ``search_sample``: what the study stored for the trial (K runs, ``--aggregate``);
* ``fresh_sample``: the same terms, metrics and margins over the N fresh runs with the
  same aggregate, and the percentiles over the non-diverged runs as
  ``cnf_fuzzy_montecarlo --config TUNED.yaml --runs N --seed FRESH_SEED`` gives them
  (campaigns.montecarlo.percentiles), so the re-score is that campaign's.
"""

from cnf_fuzzy_ros.campaigns.montecarlo import METRICS as CAMPAIGN_METRICS, percentiles
from cnf_fuzzy_ros.campaigns.tuning import evaluate_trials, trial_config
from cnf_fuzzy_ros.campaigns.tuning_problem import score
from cnf_fuzzy_ros.campaigns.tuning_selection import best_overrides, margins
from cnf_fuzzy_ros.params.parameter_spec import ConfigError

#: Fresh model errors the pick is re-scored on by default.
DEFAULT_RUNS = 1000


def fresh_seed(seed, given=None):
    """
    Return the seed of the fresh sample: ``given``, or ``seed + 1``; never ``seed``.

    Raises ConfigError (naming ``--rescore-seed``) when the two would be equal: the
    fresh sample would then begin with the search's K plants.
    """
    fresh = seed + 1 if given is None else int(given)
    if fresh == seed:
        raise ConfigError([f'--rescore-seed {fresh}: must differ from --seed {seed} (rule: '
                           'the fresh sample is drawn apart from the searched one)'])
    if fresh < 0:
        raise ConfigError([f'--rescore-seed {fresh}: must be an integer >= 0'])
    return fresh


def search_block(setup, trial):
    """Return what the study scored for ``trial`` on its K model errors."""
    attrs = trial.user_attrs
    return {'runs': len(setup.model_errors), 'seed': setup.seed,
            'aggregate': setup.aggregate, 'values': attrs.get('objective_values'),
            'metrics': attrs.get('metrics'), 'diverged_runs': attrs.get('diverged_runs'),
            'margins': margins(setup, trial)}


def rescore(setup, trial, distribution, runs, seed):
    """
    Re-run ``trial`` on ``runs`` fresh model errors of ``distribution`` seeded ``seed``.

    Returns {'search_sample', 'fresh_sample'} (module docstring).  The fresh sample's
    ``montecarlo`` block is {metric: {'p50', 'p95', 'p99', 'max'} per joint} over its
    non-diverged runs, as the Monte Carlo campaign's ``results[0]['metrics']``.
    """
    errors = distribution.sample(seed, runs, n_joints=setup.n_joints)
    cfg = trial_config(setup, best_overrides(setup, trial))
    entries, nominal = evaluate_trials(setup, [cfg], errors)[0]
    values, constraints, summary = score(setup, entries, nominal)
    ok = [entry['metrics'] for entry in entries if entry['status'] == 'ok']
    fresh = {'runs': runs, 'seed': seed, 'aggregate': setup.aggregate, 'values': values,
             'metrics': summary['metrics'], 'diverged_runs': summary['diverged_runs'],
             'margins': {c.label: -float(v) for c, v in zip(setup.constraints, constraints)},
             'feasible': all(v <= 0.0 for v in constraints),
             'montecarlo': {key: percentiles([m[key] for m in ok])
                            for key in CAMPAIGN_METRICS}}
    return {'search_sample': search_block(setup, trial), 'fresh_sample': fresh}


def header_lines(rescored, window):
    """Return the tuned parameter file's header lines naming the fresh sample's figures."""
    fresh = rescored['fresh_sample']
    stats = fresh['montecarlo']

    def p95(name):
        values = (stats.get(name) or {}).get('p95') or []
        return ' / '.join('-' if v is None else f'{v:.4g}' for v in values)
    return [
        f"# Re-scored on {fresh['runs']} fresh model errors (seed {fresh['seed']}, none of "
        f"the {rescored['search_sample']['runs']} searched): {fresh['diverged_runs']} "
        'diverged; p95 per joint:',
        f"#   RMS e {p95('rms_error')} rad; max|e| after {window:g} s "
        f"{p95('max_abs_error_after_5s')} rad;",
        f"#   TV(tau) {p95('torque_total_variation')} N*m; at the torque limit "
        f"{p95('torque_limit_fraction')} of ticks.",
    ]
