"""
The tuner's core (``cnf_fuzzy_tune``): an Optuna study over a search space of schema parameters.

A trial is one point of the search space (campaigns.search_space) on top of a base
configuration.  Its runs -- one per sampled model error, or one nominal run -- are
simulated together with the other trials of its batch (:func:`evaluate_configs`), and
scored by terms taken from the run metrics (evaluation.metrics): ``rms_error``,
``torque_total_variation``, ``torque_limit_fraction`` and ``max_abs_error_after_5s``,
each the worst joint (``NAME``) or one joint (``NAME[i]``, 0-based), and over the model
errors the worst run or the 95th percentile; a term can name where it is judged
(``nominal:NAME``: one more run per trial, the nominal plant; ``p95:NAME``,
``worst:NAME``: over the K whatever ``aggregate`` says; campaigns/tuning_problem.py).

* single objective: one term, or a weighted sum of terms (``weights``), minimised by
  TPE; constraints ``TERM<=BOUND`` go to Optuna's ``constraints_func`` (a trial is
  feasible when every term is at most its bound);
* multi-objective: several terms without weights, NSGA-II, the Pareto front;
* single objective with ``sampler='cmaes'``: Optuna's CMA-ES (the ``cmaes`` package),
  one generation per batch.  CMA-ES takes no constraints, so an infeasible trial is
  told a value behind every feasible one (Deb's rules, campaigns.tuning_problem.penalised);
  which trial is best is still decided feasible first, from the constraint values
  themselves.

A diverged run scores :data:`DIVERGED` on every term, so it never wins and the sampler
still learns from it.  The study lives in an Optuna storage (SQLite by default): running
the same command again adds trials to the same study.

This module is the loop: evaluating a batch of trials, the samplers, opening and running
the study.  What a study optimises and the scores are campaigns/tuning_problem.py, which
trials count campaigns/tuning_selection.py, the results JSON and the tuned parameter file
campaigns/tuning_results.py.
"""

import copy
import time
import warnings

from cnf_fuzzy_ros.campaigns.study_storage import add_trials
from cnf_fuzzy_ros.campaigns.tuning_problem import DIVERGED, penalised, score, SETUP_ATTR
from cnf_fuzzy_ros.campaigns.tuning_selection import best_trial
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError


def base_config(base_values):
    """Validate the base values (ConfigError on a problem); return the Config."""
    return make_config(base_values)


def batch_runner():
    """Return sim.batch_simulation.run_batch, or None where it is not available."""
    try:
        from cnf_fuzzy_ros.sim.batch_simulation import run_batch
    except ImportError:
        return None
    return run_batch


def evaluate_configs(configs, duration, model_errors=None):
    """
    Simulate every config once per model error; return ``entries[config][run]``.

    One call of sim.batch_simulation.run_batch when that module exists (same
    results as single runs, faster), else a loop over sim.simulation.simulate; each
    entry is sim.simulation.run_entry's.  Every config names its controller.
    """
    errors = [None] if not model_errors else list(model_errors)
    run_configs = [cfg for cfg in configs for _ in errors]
    run_errors = [error for _ in configs for error in errors]
    run_batch = batch_runner()
    if run_batch is not None:
        entries = run_batch(run_configs, None, duration,
                            None if model_errors is None else run_errors)
    else:
        from cnf_fuzzy_ros.sim.simulation import simulate
        entries = []
        for cfg, error in zip(run_configs, run_errors):
            extra = {} if error is None else {'model_error': error}
            entries.append(simulate(cfg, None, duration, **extra).summary(cfg))
    k = len(errors)
    return [entries[i * k:(i + 1) * k] for i in range(len(configs))]


def evaluate_trials(setup, configs, model_errors=None):
    """
    Simulate the runs of each config's trial; return ``[(runs, nominal entry)]``.

    ``runs``: one entry per model error (``model_errors``, default the setup's K; the
    one nominal run without them).  With a ``nominal:`` term (setup.nominal_run) the
    nominal plant (no model error, no noise) runs too, in the same batch; else the
    nominal entry is None.
    """
    errors = setup.model_errors if model_errors is None else list(model_errors)
    if not (errors and setup.nominal_run):
        return [(runs, None) for runs in evaluate_configs(configs, setup.duration, errors)]
    grouped = evaluate_configs(configs, setup.duration, [*errors, None])
    return [(runs[:-1], runs[-1]) for runs in grouped]


def _sampler(setup, n_existing):
    import optuna
    # a resumed study must not replay the first session's random draws: the seed moves
    # on with the trial count (still deterministic for the same command history)
    seed = (setup.seed + 1000003 * n_existing) % 2 ** 32      # numpy's seed range

    def constraints_func(trial):
        return trial.user_attrs.get('constraints', [DIVERGED] * len(setup.constraints))
    constraints = constraints_func if setup.constraints else None
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')     # multivariate TPE is 'experimental'
        if setup.multi_objective:
            return optuna.samplers.NSGAIISampler(
                population_size=setup.population_size, seed=seed,
                constraints_func=constraints)
        if setup.sampler == 'cmaes':
            # one CMA-ES generation per batch; choices (e.g. control.controller) are
            # sampled apart by a univariate TPE.  No restart_strategy: since Optuna 4.4
            # it is ignored (a FutureWarning says so), so asking for IPOP did nothing.
            return optuna.samplers.CmaEsSampler(
                seed=seed, popsize=setup.batch_size, n_startup_trials=setup.startup_trials,
                warn_independent_sampling=False,
                independent_sampler=optuna.samplers.TPESampler(seed=seed))
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=setup.startup_trials,
                                          constraints_func=constraints)


def open_study(setup, storage, study_name):
    """
    Create the study or load it to resume; return it.

    A stored study made for another search space, objective or constraint set is
    refused (ConfigError), as it cannot be continued meaningfully.
    """
    import optuna
    names = [s.study_name for s in storage.get_all_studies()]
    n_existing = 0
    if study_name in names:
        existing = optuna.load_study(study_name=study_name, storage=storage)
        stored = existing.user_attrs.get(SETUP_ATTR)
        if stored != setup.fingerprint() or \
                [d.name.lower() for d in existing.directions] != setup.directions:
            raise ConfigError([f'--study-name {study_name}: the stored study was made with '
                               'another search space, objective, constraints or model errors '
                               '(give a new --study-name)'])
        n_existing = len(existing.get_trials(deepcopy=False))
    study = optuna.create_study(storage=storage, study_name=study_name,
                                directions=setup.directions, load_if_exists=True,
                                sampler=_sampler(setup, n_existing))
    if not n_existing:
        study.set_user_attr(SETUP_ATTR, setup.fingerprint())
    return study


def trial_config(setup, overrides):
    """Return the Config of one trial: base values, then the sampled overrides."""
    values = dict(setup.base_values)
    values.update(overrides)
    values['control.controller'] = overrides.get('control.controller', setup.controller)
    return make_config(values)


def run_study(setup, study, trials=None, timeout=None, progress=None, enqueue=()):
    """
    Ask, evaluate and tell batches of trials until ``trials`` ran or ``timeout`` passed.

    A batch is started only while the time used plus the last batch's time stays within
    ``timeout`` [s], so the session ends within it.  ``progress(done, planned, best,
    elapsed, eta)`` is called after each batch.  Returns the number of trials told.

    The sampler asks and is told on an in-memory copy of the study (its finished trials
    copied in first); each batch's finished trials are then added to ``study``'s storage
    in one go.  With SQLite every suggestion otherwise re-reads the study's trials from
    the file, which took most of a session's time, far more than the simulations; a
    crash loses at most the batch in flight, and the same command still resumes.
    Workers sharing one storage see each other's trials from their next session on.
    ``enqueue``: Optuna parameter dicts (SearchSpace.point_of) asked first, each once
    in the study (``skip_if_exists``: a resumed session does not repeat them).
    """
    import optuna
    stored, study = study, _in_memory_copy(study)
    for params in enqueue:
        study.enqueue_trial(params, skip_if_exists=True)
    stored_generations = set()
    start = time.perf_counter()
    done, last_batch = 0, 0.0
    while trials is None or done < trials:
        elapsed = time.perf_counter() - start
        if timeout is not None and elapsed + last_batch > timeout:
            break
        size = setup.batch_size if trials is None else min(setup.batch_size, trials - done)
        batch_start = time.perf_counter()
        asked, configs, failed = [], [], []
        for _ in range(size):
            trial = study.ask()
            overrides = setup.space.suggest(trial, setup.n_joints)
            try:
                configs.append(trial_config(setup, overrides))
                asked.append(trial)
            except ConfigError as error:      # a point the schema's cross rules refuse
                trial.set_user_attr('error', str(error))
                failed.append(trial)
        for trial in failed:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        grouped = evaluate_trials(setup, configs) if configs else []
        for trial, (runs, nominal) in zip(asked, grouped):
            values, constraints, summary = score(setup, runs, nominal)
            trial.set_user_attr('constraints', constraints)
            for key, value in summary.items():
                trial.set_user_attr(key, value)
            trial.set_user_attr('objective_values', values)
            told = values if setup.multi_objective else values[0]
            if setup.sampler == 'cmaes':
                told = penalised(told, constraints)
            study.tell(trial, told)
        finished = study.get_trials(deepcopy=False)     # study.trials copies them all
        add_trials(stored, once_per_generation(
            [finished[trial.number] for trial in failed + asked], stored_generations))
        done += size
        last_batch = time.perf_counter() - batch_start
        if progress:
            elapsed = time.perf_counter() - start
            rate = elapsed / done
            left = [] if trials is None else [(trials - done) * rate]
            if timeout is not None:
                left.append(max(0.0, timeout - elapsed))
            progress(done, trials, best_trial(setup, study), elapsed,
                     min(left) if left else None)
    return done


#: CmaEsSampler's system attributes: PREFIX + 'generation', PREFIX + 'optimizer:<i>'.
_GENERATION, _OPTIMIZER = 'generation', 'optimizer:'


def once_per_generation(trials, seen):
    """
    Return ``trials`` with CMA-ES's pickled optimizer kept on one trial per generation.

    Asked a batch at a time, CmaEsSampler tells the last generation again at every ask
    (the trial it stored the told optimizer on is still running) and stores the same
    pickle on each trial of the generation: about 14 kB per trial in this space, half of
    a 15-minute study's file.  It restores from the newest completed trial that carries
    one, so one copy per generation restores the same state.  ``seen`` (a set, updated)
    holds the generations already stored; trials without a copy pass unchanged, the
    others are shallow copies (the sampler's own trials are not touched).
    """
    kept = []
    for trial in trials:
        attrs = trial.system_attrs
        prefixes = {key[:-len(_GENERATION)] for key in attrs if key.endswith(_GENERATION)}
        drop = set()
        for prefix in prefixes:
            copies = [key for key in attrs if key.startswith(prefix + _OPTIMIZER)]
            generation = (prefix, attrs[prefix + _GENERATION])
            if copies and generation in seen:
                drop.update(copies)
            elif copies:
                seen.add(generation)
        if drop:
            trial = copy.copy(trial)
            trial.system_attrs = {k: v for k, v in attrs.items() if k not in drop}
        kept.append(trial)
    return kept


def _in_memory_copy(study):
    """
    Return an in-memory study with ``study``'s sampler, directions and trials.

    Finished trials are copied as they are; a trial an interrupted session left running
    is copied as failed, so the copy numbers its new trials as the storage will.
    """
    import optuna
    memory = optuna.create_study(directions=[d.name.lower() for d in study.directions],
                                 sampler=study.sampler)
    for trial in study.get_trials(deepcopy=False):
        if not trial.state.is_finished():
            trial = optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL,
                                              params=trial.params,
                                              distributions=trial.distributions,
                                              user_attrs=trial.user_attrs)
        memory.add_trial(trial)
    return memory
