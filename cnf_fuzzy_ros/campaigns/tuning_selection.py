"""
Which trials of a tuning study count: feasible first, the best one, the leaders.

Read from a study's completed trials and the user attributes the loop
(campaigns/tuning.py) stores on them: the objective values as scored, and the
constraint values (feasible when every one is <= 0), all unrounded.

Selection with margin (issue 23, item 1), single objective: among the feasible trials,
those whose objective is within :data:`NEAR_TIE` of the best one (relative; an exact tie
when the best is 0) form the near-tie group, and the group's trial with the largest
smallest relative margin over all bounds wins (:func:`smallest_margin`; then the lower
objective, then the lower trial number).  A bound's relative margin is
1 - value / bound (-(value - bound) for a bound 0), minus campaigns.tuning_problem's
Constraint.violation: 0.05 is 5 % below the bound.  Without it, thousands of trials
that tie at a floor were told apart by their trial numbers alone.
"""

import math

import numpy as np

#: Near-ties: a feasible trial whose objective is within this fraction of the best
#: feasible one's counts as tied with it, and the margins decide (module docstring).
NEAR_TIE = 0.001


def objective_values(trial):
    """
    Return a completed trial's objective vector as scored, before any penalty.

    What a sampler was told can differ (CMA-ES: campaigns.tuning_problem.penalised); the
    reports, the progress line and the choice of the best trial use this.
    """
    values = trial.user_attrs.get('objective_values')
    return list(trial.values) if values is None else list(values)


def feasible(trial):
    """Tell whether a completed trial meets every constraint."""
    return all(c <= 0.0 for c in trial.user_attrs.get('constraints', []))


def total_violation(trial):
    """Return a trial's summed constraint violation (0 for a feasible trial)."""
    return sum(max(0.0, c) for c in trial.user_attrs.get('constraints', []))


def margins(setup, trial):
    """Return {constraint label: relative margin} of a trial (module docstring)."""
    values = trial.user_attrs.get('constraints') or []
    return {c.label: -float(v) for c, v in zip(setup.constraints, values)}


def smallest_margin(trial):
    """Return a trial's smallest relative margin over its bounds (inf without bounds)."""
    values = trial.user_attrs.get('constraints') or []
    return min((-float(v) for v in values), default=math.inf)


def near_tie(value, best):
    """Tell whether objective ``value`` is within :data:`NEAR_TIE` of ``best``."""
    return value <= best + NEAR_TIE * abs(best)


def ranked(setup, trials):
    """
    Return ``trials`` in the order the selection ranks them: the best first.

    Feasible first.  Single objective: the near-tie group of the best value by largest
    smallest margin (then value, number), the other feasible trials by value, number.
    Multi-objective: the feasible trials by the sum of their values.  Then the
    infeasible ones by total violation, value, number.
    """
    pool = [t for t in trials if feasible(t)]
    rest = sorted((t for t in trials if not feasible(t)),
                  key=lambda t: (total_violation(t), sum(objective_values(t)), t.number))
    if setup.multi_objective or not pool:
        return sorted(pool, key=lambda t: (sum(objective_values(t)), t.number)) + rest
    best = min(objective_values(t)[0] for t in pool)
    group = [t for t in pool if near_tie(objective_values(t)[0], best)]
    group.sort(key=lambda t: (-smallest_margin(t), objective_values(t)[0], t.number))
    tied = {t.number for t in group}
    others = sorted((t for t in pool if t.number not in tied),
                    key=lambda t: (objective_values(t)[0], t.number))
    return group + others + rest


def pareto_front(trials):
    """Return the completed trials no other one dominates (every value <=, one <)."""
    front = []
    for a in trials:
        if not any(all(y <= x for x, y in zip(a.values, b.values))
                   and any(y < x for x, y in zip(a.values, b.values)) for b in trials):
            front.append(a)
    return front


def study_front(trials):
    """Return the Pareto front of the feasible ones of ``trials`` (of all when none is)."""
    return pareto_front([t for t in trials if feasible(t)] or trials)


def completed(study):
    """Return the study's completed trials, in trial order."""
    import optuna
    # not study.trials: that deep-copies every trial, per call, and is called per batch
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def best_trial(setup, study):
    """
    Return the trial whose configuration is written out (None before any completed one).

    The feasible trials count first (with none, the least total violation wins).  Single
    objective: the first of :func:`ranked`, the smallest value with near-ties broken by
    the largest smallest margin.  Multi-objective: on the Pareto front of those trials,
    the one closest to the ideal point, each objective scaled to the front's range.
    """
    trials = completed(study)
    if not trials:
        return None
    if not setup.multi_objective:
        return ranked(setup, trials)[0]
    pool = [t for t in trials if feasible(t)]
    if not pool:
        least = min(total_violation(t) for t in trials)
        pool = [t for t in trials if total_violation(t) == least]
    front = pareto_front(pool)
    values = np.array([t.values for t in front], dtype=float)
    low, span = values.min(axis=0), np.ptp(values, axis=0)
    span[span == 0] = 1.0
    distance = np.linalg.norm((values - low) / span, axis=1)
    return front[int(np.argmin(distance))]


def best_overrides(setup, trial):
    """Return the schema overrides of a trial, rebuilt from its Optuna parameters."""
    return {dim.name: dim.value(trial.params, setup.n_joints)
            for dim in setup.space.dimensions}


#: Trials listed in full (parameters, per-joint metrics) in the results JSON, best first.
LEADERS = 20


def leaders(setup, study, count=LEADERS):
    """
    Return the ``count`` best completed trials, in the order of :func:`ranked`.

    Feasible ones first (single objective: the near-tie group by margin, then by value;
    multi-objective: by the sum of the values), then the rest by their total violation.
    """
    return ranked(setup, completed(study))[:count]


def runner_up(setup, study):
    """Return the trial ranked after the best one (single objective), or None."""
    trials = completed(study)
    if setup.multi_objective or len(trials) < 2:
        return None
    return ranked(setup, trials)[1]
