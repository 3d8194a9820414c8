"""
What a tuning study optimises, and how one trial's runs are scored.

A :class:`TuningSetup` holds the base configuration, the search space
(campaigns.search_space), the objective terms (:class:`Term`: a metric of the worst joint
or of one joint) and the constraints (:class:`Constraint`, ``TERM<=BOUND``).  :func:`score`
reduces the runs of a trial (one per model error) to its objective and constraint values;
:func:`penalised` is what CMA-ES is told for an infeasible trial (Deb's rules).  The loop
that runs the study is campaigns/tuning.py.

Where a term is judged (issue 23, the Pareto front of nominal against p95): ``NAME`` is
reduced over the K sampled model errors by the setup's ``aggregate``; ``nominal:NAME``
is the nominal plant's (no model error, no noise: one more run per trial), and
``worst:NAME`` / ``p95:NAME`` the worst run or the 95th percentile of the K, whatever
the setup's aggregate.
"""

from dataclasses import dataclass, field
import math
import re

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np

#: The metrics a term can use (one value per joint in every run entry).
#: torque_limit_fraction_after_start and torque_limit_ticks_in_start are the two parts of
#: evaluation.metrics.torque_limit_split; torque_limit_fraction is the old whole-run
#: measure (kept: a bound on it moves with the run length).
METRICS = ('rms_error', 'torque_total_variation', 'torque_limit_fraction',
           'max_abs_error_after_5s', 'torque_limit_fraction_after_start',
           'torque_limit_ticks_in_start')
#: How the runs of one trial (one per model error) are reduced to one value.
AGGREGATES = ('worst', 'p95')
#: Where a term is judged (``WHERE:NAME``): the nominal plant, or an aggregate of the K.
WHERE = ('nominal', *AGGREGATES)
#: Single-objective samplers: multivariate TPE, or CMA-ES (continuous dimensions).
SAMPLERS = ('tpe', 'cmaes')
#: The score of a diverged run on every term (finite: Optuna's samplers learn from it).
DIVERGED = 1.0e6
#: What CMA-ES is told on top of an infeasible trial's violation (:func:`penalised`):
#: above any feasible value (a diverged run's terms are DIVERGED, its violation more).
INFEASIBLE_OFFSET = DIVERGED
#: Study attribute that records what the study optimises, checked when it is resumed.
SETUP_ATTR = 'cnf_fuzzy_tune_setup'
_TERM = re.compile(r'^((?P<where>[a-z_0-9]+):)?(?P<metric>[a-z_0-9]+)(\[(?P<joint>\d+)\])?$')


@dataclass(frozen=True)
class Term:
    """
    One scored quantity: a metric of the worst joint (joint None) or of one joint.

    ``where``: None (the setup's aggregate over the K model errors), ``'nominal'`` (the
    nominal plant's run) or an aggregate of :data:`AGGREGATES` (over the K).
    """

    metric: str
    joint: int = None
    where: str = None

    @classmethod
    def parse(cls, text, where='objective'):
        """
        Parse ``[WHERE:]NAME[[i]]``; raise ConfigError naming ``where`` and the rule.

        ``where`` is the argument the text came from (``--objectives``, ``--constraint``).
        """
        match = _TERM.match(text.strip())
        if not match or match.group('metric') not in METRICS:
            raise ConfigError([f'{where} {text!r}: must be one of {", ".join(METRICS)}, '
                               'optionally [joint index], optionally after '
                               f'{": or ".join(WHERE)}: (where it is judged)'])
        judged = match.group('where')
        if judged is not None and judged not in WHERE:
            raise ConfigError([f'{where} {text!r}: {judged!r} is not where a term is judged '
                               f'(rule: one of {", ".join(w + ":" for w in WHERE)}, or no '
                               'prefix for --aggregate)'])
        joint = match.group('joint')
        return cls(match.group('metric'), None if joint is None else int(joint), judged)

    @property
    def label(self):
        """Return the text form, ``[WHERE:]NAME`` or ``[WHERE:]NAME[i]``."""
        name = self.metric if self.joint is None else f'{self.metric}[{self.joint}]'
        return name if self.where is None else f'{self.where}:{name}'

    def judged(self, runs, nominal, how):
        """
        Return this term for one trial: ``runs`` over the K model errors, ``nominal``.

        ``how`` is the setup's aggregate, used when the term names none; a nominal term
        takes the nominal run's entry (:meth:`of_run`).
        """
        if self.where == 'nominal':
            return float(self.of_run(nominal))
        return aggregate([self.of_run(entry) for entry in runs], self.where or how)

    def of_run(self, entry):
        """Return this term for one run entry (:data:`DIVERGED` for a diverged run)."""
        if entry['status'] != 'ok':
            return DIVERGED
        values = entry['metrics'][self.metric]
        value = max(values) if self.joint is None else values[self.joint]
        return value if math.isfinite(value) else DIVERGED


@dataclass(frozen=True)
class Constraint:
    """``term <= bound``; Optuna's convention: feasible when the returned value is <= 0."""

    term: Term
    bound: float

    @classmethod
    def parse(cls, text, where='--constraint'):
        """Parse ``TERM<=BOUND``; raise ConfigError naming ``where`` on a bad constraint."""
        name, sep, bound = text.partition('<=')
        if not sep:
            raise ConfigError([f'{where} {text!r}: expected TERM<=BOUND, e.g. '
                               'max_abs_error_after_5s<=0.02'])
        term = Term.parse(name, where)
        try:
            value = float(bound)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ConfigError([f'{where} {text!r}: the bound must be a finite number'])
        return cls(term, value)

    def violation(self, value):
        """
        Return Optuna's constraint value: ``value / bound - 1`` (``value - bound`` for 0).

        Relative, so that the samplers, which rank infeasible trials by their summed
        violation, weigh a torque bound in N*m and a fraction of ticks alike.
        """
        if self.bound == 0.0:
            return value - self.bound
        return value / abs(self.bound) - math.copysign(1.0, self.bound)

    @property
    def label(self):
        """Return the text form ``TERM<=BOUND``."""
        return f'{self.term.label}<={self.bound:g}'


def aggregate(values, how):
    """Reduce one term over the runs of a trial: the worst run, or the 95th percentile."""
    if how == 'worst':
        return float(max(values))
    return float(np.percentile(np.asarray(values, dtype=float), 95.0))


@dataclass
class TuningSetup:
    """Everything a study is about: base, space, objectives, constraints, model errors."""

    base_values: dict
    space: object                    # campaigns.search_space.SearchSpace
    controller: str
    duration: float
    objectives: tuple                # of Term
    weights: tuple = None            # one per objective: a weighted sum (single objective)
    constraints: tuple = ()          # of Constraint
    model_errors: list = None        # ModelError per run of a trial, or None (nominal)
    aggregate: str = 'worst'
    seed: int = 0
    batch_size: int = 8
    population_size: int = 20        # NSGA-II
    startup_trials: int = 10         # TPE: random trials before it models the results
    n_joints: int = field(default=0)
    sampler: str = 'tpe'             # single objective: 'tpe' or 'cmaes' (SAMPLERS)

    @property
    def multi_objective(self):
        """Tell whether this is multi-objective: several objectives, no weights (NSGA-II)."""
        return len(self.objectives) > 1 and self.weights is None

    @property
    def directions(self):
        """Return Optuna's directions: every objective is minimised."""
        return ['minimize'] * (len(self.objectives) if self.multi_objective else 1)

    @property
    def terms(self):
        """Return every term the setup scores: the objectives', then the constraints'."""
        return tuple(self.objectives) + tuple(c.term for c in self.constraints)

    @property
    def nominal_run(self):
        """Tell whether a trial also runs the nominal plant (a ``nominal:`` term, K > 0)."""
        return bool(self.model_errors) and any(t.where == 'nominal' for t in self.terms)

    def fingerprint(self):
        """
        Return what must not change when a study is resumed (JSON-ready).

        The labels carry where each term is judged (``nominal:``, ``p95:``, ``worst:``);
        a study with a nominal run says so (absent otherwise: older studies resume).
        """
        return {'space': self.space.as_dict(), 'controller': self.controller,
                'duration': self.duration, 'objectives': [t.label for t in self.objectives],
                'weights': None if self.weights is None else list(self.weights),
                'constraints': [c.label for c in self.constraints],
                'model_errors': 0 if self.model_errors is None else len(self.model_errors),
                'startup_trials': self.startup_trials,
                'aggregate': self.aggregate,
                **({'nominal_run': True} if self.nominal_run else {}),
                # (absent for TPE: the studies made before the option resume as they were)
                **({} if self.sampler == 'tpe' else {'sampler': self.sampler})}


def score(setup, runs, nominal=None):
    """
    Score one trial's runs; return (values, constraint values, per-joint metrics).

    ``runs``: one entry per model error (or the one nominal run without model errors);
    ``nominal``: the nominal plant's entry (None: ``runs[0]`` when there are no model
    errors).  ``values`` is the objective vector (a one-entry list for a single
    objective); the constraint values are :meth:`Constraint.violation` (feasible when <= 0);
    the metrics are each METRIC per joint, reduced over the runs like the unprefixed
    terms, and with a nominal run ``nominal_metrics``, its own (JSON-ready).
    """
    if nominal is None and not setup.model_errors:
        nominal = runs[0]
    if nominal is None and any(t.where == 'nominal' for t in setup.terms):
        raise ValueError('score: a nominal: term needs the nominal run')

    def term_value(term):
        return term.judged(runs, nominal, setup.aggregate)
    terms = [term_value(t) for t in setup.objectives]
    if setup.multi_objective:
        values = terms
    else:
        weights = setup.weights or (1.0,)
        values = [sum(w * v for w, v in zip(weights, terms))]
    constraints = [c.violation(term_value(c.term)) for c in setup.constraints]
    metrics = {}
    n = setup.n_joints
    for name in METRICS:
        if any(e['status'] == 'ok' and None in e['metrics'][name] for e in runs):
            metrics[name] = [None] * n      # not defined for this run (e.g. too short)
            continue
        metrics[name] = [aggregate([Term(name, j).of_run(e) for e in runs], setup.aggregate)
                         for j in range(n)]
    diverged = sum(entry['status'] != 'ok' for entry in runs)
    summary = {'metrics': metrics, 'diverged_runs': diverged, 'objective_terms': terms}
    if setup.nominal_run:
        summary['nominal_metrics'] = nominal_metrics(nominal)
        summary['nominal_status'] = nominal['status']
    return values, constraints, summary


def nominal_metrics(entry):
    """Return {METRIC: per-joint values} of one run entry (None where not defined)."""
    return {name: [None if v is None else float(v) for v in entry['metrics'][name]]
            for name in METRICS}


def penalised(value, constraints):
    """
    Return the value told to CMA-ES under Deb's feasibility rules.

    A feasible trial is told its value; an infeasible one INFEASIBLE_OFFSET plus its
    summed violation (relative, :meth:`Constraint.violation`: 0.01 = 1 % beyond a bound).
    CMA-ES uses only the ranks of a generation, so every feasible trial ranks before
    every infeasible one, and the infeasible ones rank by how far they miss (K. Deb,
    "An efficient constraint handling method for genetic algorithms", 2000).  Only the
    sampler sees this; campaigns.tuning_selection.best_trial ranks from the constraint
    values themselves.
    """
    violation = sum(max(0.0, c) for c in constraints)
    return value if violation <= 0.0 else INFEASIBLE_OFFSET + violation
