"""
A multi-objective study's Pareto front re-scored on fresh model errors, and what gives way.

Issue 23 asks for a tuned configuration that meets bounds on the nominal plant and on
the p95 of a Monte Carlo campaign; "if no point meets this, report the Pareto front of
nominal against p95, and say which bound gives way".  A study whose objectives are, say,
``nominal:rms_error`` and ``p95:torque_total_variation`` (campaigns/tuning_problem.py,
where a term is judged) fits its p95 on the K model errors it searched with.
:func:`rescore_front` runs every front point (and any reference parameter file) again:
the nominal plant once, and N fresh model errors drawn with another seed (run i from
``default_rng([seed, i])``, as campaigns.tuning_rescore draws them), so each point's
p95 is not the one the search fitted.  Each *goal* (``TERM<=BOUND``, the issue's bounds;
``nominal:`` terms on the nominal run, the others over the fresh runs) is judged per
point, and :func:`verdict` says in a sentence computed from those numbers which goal no
front point meets (the bound that gives way).
"""

import math

from cnf_fuzzy_ros.campaigns.tuning import evaluate_configs, trial_config
from cnf_fuzzy_ros.campaigns.tuning_problem import aggregate, METRICS, nominal_metrics, Term
from cnf_fuzzy_ros.campaigns.tuning_selection import best_overrides, completed
from cnf_fuzzy_ros.campaigns.tuning_selection import objective_values, study_front

#: Front points simulated in one batch (each N fresh runs and the nominal one).
POINTS_PER_BATCH = 8
#: The unit of each metric in the verdict's sentences.
UNITS = {'rms_error': 'rad', 'max_abs_error_after_5s': 'rad',
         'torque_total_variation': 'N*m', 'torque_limit_fraction': '',
         'torque_limit_fraction_after_start': '', 'torque_limit_ticks_in_start': 'ticks'}
#: The goal every point is also judged on: no fresh run diverges.
NO_DIVERGENCE = 'no diverged run'


def front_trials(study):
    """
    Return the study's Pareto front, sorted by the objective values.

    The front of the feasible completed trials (of all completed ones when none is
    feasible), as the results JSON's ``pareto_front`` (campaigns.tuning_results).
    """
    return sorted(study_front(completed(study)), key=lambda t: (objective_values(t), t.number))


def fresh_p95(runs):
    """Return {METRIC: per-joint p95 over ``runs``} (a diverged run counts as DIVERGED)."""
    n_joints = len(runs[0]['metrics'][METRICS[0]])
    result = {}
    for name in METRICS:
        if any(e['status'] == 'ok' and None in e['metrics'][name] for e in runs):
            result[name] = [None] * n_joints       # not defined for these runs
            continue
        result[name] = [aggregate([Term(name, j).of_run(e) for e in runs], 'p95')
                        for j in range(n_joints)]
    return result


def point_record(setup, runs, nominal, goals):
    """
    Return one point judged on its fresh ``runs`` and its ``nominal`` run (JSON-ready).

    ``objectives``: the setup's objective terms on these runs; ``goals``: per goal
    {value, bound, met}; ``nominal``: the nominal run's metrics per joint; ``p95``: each
    metric's p95 per joint over the fresh runs.
    """
    diverged = sum(e['status'] != 'ok' for e in runs)
    judged = {}
    for goal in goals:
        value = goal.term.judged(runs, nominal, setup.aggregate)
        judged[goal.label] = {'value': value, 'bound': goal.bound, 'met': value <= goal.bound}
    judged[NO_DIVERGENCE] = {'value': diverged, 'bound': 0, 'met': diverged == 0}
    return {'objectives': [t.judged(runs, nominal, setup.aggregate) for t in setup.objectives],
            'nominal_status': nominal['status'], 'nominal': nominal_metrics(nominal),
            'p95': fresh_p95(runs), 'diverged_runs': diverged, 'goals': judged}


def rescore_front(setup, trials, distribution, runs, seed, goals=(), references=(),
                  progress=None):
    """
    Re-run each of ``trials`` and ``references`` on the nominal plant and N fresh plants.

    ``references``: (label, Config) pairs, e.g. a committed parameter file, judged the
    same way.  ``progress(done, total)`` is called after each batch.  Returns the
    front document: the sample (runs, seed), the goals, one :func:`point_record` per
    point (with its trial number and the objective values the search scored), the
    references, and the :func:`verdict`.
    """
    errors = distribution.sample(seed, runs, n_joints=setup.n_joints)
    jobs = [('trial', t.number, trial_config(setup, best_overrides(setup, t)), t)
            for t in trials] + [('reference', label, cfg, None) for label, cfg in references]
    points, refs = [], []
    for start in range(0, len(jobs), POINTS_PER_BATCH):
        batch = jobs[start:start + POINTS_PER_BATCH]
        grouped = evaluate_configs([cfg for _, _, cfg, _ in batch], setup.duration,
                                   [*errors, None])
        for (kind, name, _, trial), entries in zip(batch, grouped):
            record = point_record(setup, entries[:-1], entries[-1], goals)
            if kind == 'trial':
                points.append({'trial': name, 'searched': objective_values(trial), **record})
            else:
                refs.append({'reference': name, **record})
        if progress:
            progress(min(start + POINTS_PER_BATCH, len(jobs)), len(jobs))
    labels = [g.label for g in goals] + [NO_DIVERGENCE]
    objectives = [t.label for t in setup.objectives]
    text = ' '.join([verdict(points, labels, objectives, runs),
                     *(reference_sentence(r, labels, objectives) for r in refs)])
    return {'runs': runs, 'seed': seed, 'searched_runs': len(setup.model_errors or []),
            'objective_labels': objectives,
            'goals': [{'term': g.term.label, 'bound': g.bound} for g in goals],
            'points': points, 'references': refs, 'verdict': text}


def reference_sentence(reference, goal_labels, objective_labels):
    """Return one sentence on a reference point: its objectives and the goals it misses."""
    values = ', '.join(f'{label} {_number(v, _metric_of(label))}'
                       for label, v in zip(objective_labels, reference['objectives']))
    missed = [g for g in goal_labels if not reference['goals'][g]['met']]
    return (f"{reference['reference']}: {values}; "
            + ('it meets every goal.' if not missed else 'it misses '
               + '; '.join(f"{g} ({_number(reference['goals'][g]['value'], _metric_of(g))})"
                           for g in missed) + '.'))


def _number(value, metric=None):
    unit = UNITS.get(metric, '')
    return f'{value:.4g}' + (f' {unit}' if unit else '')


def _metric_of(label):
    """Return the metric a goal label names (``p95:rms_error[1]<=0.03`` -> rms_error)."""
    name = label.split('<=')[0].split(':')[-1]
    return name.split('[')[0]


def _where(label, runs):
    if label.startswith('nominal:'):
        return 'on the nominal plant'
    return f'over {runs} fresh model errors'


def verdict(points, goal_labels, objective_labels, runs):
    """
    Return the sentences that say which goal gives way, computed from ``points``.

    Every point that meets every goal is named; when none does, each goal no point
    meets is named with its smallest value on the front (and that point's trial and
    first objective), and the goals met only apart are listed with the point that
    misses the fewest.
    """
    if not points:
        return 'The front is empty: no trial completed.'
    first = objective_labels[0]

    def missed(point):
        return [g for g in goal_labels if not point['goals'][g]['met']]
    good = [p for p in points if not missed(p)]
    if good:
        return ('Front point(s) ' + ', '.join(f"trial {p['trial']}" for p in good)
                + ' meet every goal (' + '; '.join(goal_labels) + f'), judged on {runs} '
                'fresh model errors and the nominal plant: no bound gives way.')
    sentences, never = [], []
    for goal in goal_labels:
        if any(p['goals'][goal]['met'] for p in points):
            continue
        never.append(goal)
        best = min(points, key=lambda p: (p['goals'][goal]['value'], p['trial']))
        value = best['goals'][goal]['value']
        if goal == NO_DIVERGENCE:
            sentences.append(f'every front point has a diverged run among the {runs} fresh '
                             f'ones; the fewest is {value} (trial {best["trial"]})')
            continue
        sentences.append(
            f'no front point has {goal} {_where(goal, runs)}; the smallest is '
            f'{_number(value, _metric_of(goal))} (trial {best["trial"]}, {first} '
            f'{_number(best["objectives"][0], _metric_of(first))}), '
            f'{_above(value, best["goals"][goal]["bound"])}')
    text = f'No front point of {len(points)} meets every goal. '
    if never:
        text += ('The bound that gives way: ' if len(never) == 1 else
                 'The bounds that give way: ') + '; '.join(never) + '. '
        text += ' '.join(s[0].upper() + s[1:] + '.' for s in sentences)
        rest = [g for g in goal_labels if g not in never]
        together = [p for p in points if all(p['goals'][g]['met'] for g in rest)]
        if rest:
            text += (f' {len(together)} of the {len(points)} front points meet every other '
                     'goal together.')
        return text
    closest = min(points, key=lambda p: (len(missed(p)), p['trial']))
    return (text + 'Each goal is met by some front point, never all together; the point '
            f"that misses the fewest, trial {closest['trial']}, misses "
            + '; '.join(missed(closest)) + '.')


def _above(value, bound):
    """Return how far ``value`` is above ``bound``, as text (a ratio for a large miss)."""
    if bound <= 0 or not math.isfinite(value):
        return 'above the bound'
    excess = value / bound - 1.0
    return (f'{excess * 100:.0f} % above the bound' if excess < 1.0 else
            f'{value / bound:.3g} times the bound')
