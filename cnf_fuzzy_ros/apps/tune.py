"""
cnf_fuzzy_tune: search the controller's parameters with Optuna; write the best as a parameter file.

    cnf_fuzzy_tune --config config/paper.yaml --controller cnf_af2 \
        --space config/search_spaces/paper_arm.yaml --objectives rms_error \
        --constraint max_abs_error_after_5s<=0.02 --constraint torque_total_variation<=1000 \
        --timeout 840 --out docs/tuning --write config/tuned.yaml

The study is kept in ``--storage`` (default ``OUT/study.journal``, an Optuna journal file;
or a database URL, ``sqlite:///study.db``): the same command again resumes it.
``--objectives a,b`` without ``--weights`` is multi-objective (NSGA-II, a Pareto
front); with ``--weights`` a weighted sum.  A single objective is
searched by multivariate TPE, or with ``--sampler cmaes`` by Optuna's CMA-ES (one
generation per batch; under Deb's rules the constraints rank the value it is told).
With ``--model-errors K --distribution FILE`` every trial runs under the same K sampled
model errors and counts the worst run (``--aggregate p95``: the 95th percentile); the
chosen trial is then re-scored on ``--rescore N`` (1000) fresh model errors drawn with
``--rescore-seed`` (default seed + 1), and the results, the report and the parameter
file's header give the fresh figures beside the searched ones.
A term can name where it is judged: ``nominal:rms_error`` on the nominal plant (one more
run per trial), ``p95:NAME`` / ``worst:NAME`` over the K whatever ``--aggregate`` says.
Multi-objective with model errors, every Pareto front point is re-scored on the
``--rescore`` fresh model errors and its nominal run (campaigns.tuning_front), with any
``--reference`` parameter file beside it; ``--goal TERM<=BOUND`` names the bounds each
point is judged on, and the report says which one gives way.
Writes OUT/results.json, OUT/report.md, OUT/history.png, OUT/pareto.png and the
parameter file (``--write``, default OUT/tuned.yaml).  Bad input: one line, exit 2,
before any trial runs.
"""

import argparse
import os
import shlex
import sys
import time

from cnf_fuzzy_ros.campaigns import study_storage, tuning, tuning_problem, tuning_results
from cnf_fuzzy_ros.campaigns import tuning_front, tuning_rescore, tuning_selection
from cnf_fuzzy_ros.campaigns.search_space import SearchSpace
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import read_parameter_file, shipped_file
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.report import tuning_report
from cnf_fuzzy_ros.report.interactive_campaigns import study_page, write_page
from cnf_fuzzy_ros.report.outputs import output_problems

PROG = 'cnf_fuzzy_tune'


def default_space():
    """Return config/search_spaces/paper_arm.yaml (parameter_files.shipped_file)."""
    return shipped_file('config', 'search_spaces', 'paper_arm.yaml', option='--space')


def parse_args(argv):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[1])
    parser.add_argument('--config', help='base ROS 2 parameter file (default: paper values)')
    parser.add_argument('--urdf', metavar='FILE', help='tune on the arm of this URDF')
    parser.add_argument('--controller', help='one of ' + ', '.join(CONTROLLERS)
                        + ' (default: control.controller of the config)')
    parser.add_argument('--space', metavar='FILE',
                        help='search space YAML (default config/search_spaces/paper_arm.yaml)')
    parser.add_argument('--duration', type=float,
                        help='simulated time per run [s] (default simulation.duration, 20)')
    parser.add_argument('--objectives', default='rms_error',
                        help='comma-separated terms: ' + ', '.join(tuning_problem.METRICS)
                        + ', each the worst joint or NAME[i], optionally after nominal:, '
                        'worst: or p95: (where it is judged; default rms_error)')
    parser.add_argument('--weights', help='comma-separated weights: minimise the weighted '
                        'sum of the objectives (single objective)')
    parser.add_argument('--constraint', action='append', default=[], metavar='TERM<=BOUND',
                        help='e.g. max_abs_error_after_5s<=0.02 (repeatable)')
    parser.add_argument('--model-errors', type=int, metavar='K',
                        help='score each trial over K sampled model errors')
    parser.add_argument('--distribution', metavar='FILE',
                        help='model-error distribution YAML (with --model-errors)')
    parser.add_argument('--aggregate', choices=tuning_problem.AGGREGATES, default='worst',
                        help='over the K model errors: the worst run or the p95 (default worst)')
    parser.add_argument('--rescore', type=int, default=tuning_rescore.DEFAULT_RUNS,
                        metavar='N', help='with --model-errors: re-score the chosen trial '
                        f'on N fresh model errors (default {tuning_rescore.DEFAULT_RUNS}; '
                        '0: not)')
    parser.add_argument('--rescore-seed', type=int, metavar='S',
                        help='seed of the fresh model errors (default --seed + 1; never '
                        '--seed)')
    parser.add_argument('--goal', action='append', default=[], metavar='TERM<=BOUND',
                        help='multi-objective: a bound each re-scored Pareto front point is '
                        'judged on (repeatable; the report says which gives way)')
    parser.add_argument('--reference', action='append', default=[], metavar='FILE',
                        help='multi-objective: a parameter file (on top of --config) '
                        're-scored and judged beside the front (repeatable)')
    parser.add_argument('--enqueue', action='append', default=[], metavar='FILE',
                        help='start with the point of this parameter file (on top of '
                        "--config; its values of the space's parameters; repeatable)")
    parser.add_argument('--trials', type=int, help='trials to run in this session')
    parser.add_argument('--timeout', type=float, metavar='S',
                        help='start no batch that would end after S seconds')
    parser.add_argument('--batch', type=int, default=8,
                        help='trials asked and simulated together (default 8)')
    parser.add_argument('--startup-trials', type=int, default=10,
                        help='single objective: random trials before TPE models the results '
                        '(default 10)')
    parser.add_argument('--sampler', choices=tuning_problem.SAMPLERS, default='tpe',
                        help='single objective: multivariate TPE (default) or CMA-ES '
                        '(the cmaes package; constraints become a penalty on the value)')
    parser.add_argument('--population', type=int, default=20,
                        help='NSGA-II population size (multi-objective; default 20)')
    parser.add_argument('--seed', type=int, default=0, help='sampler and model-error seed')
    parser.add_argument('--storage', metavar='FILE|URL',
                        help='Optuna journal file, or a database URL such as '
                        'sqlite:///study.db (default OUT/study.journal)')
    parser.add_argument('--study-name', default='cnf_fuzzy_tune', help='study to create or resume')
    parser.add_argument('--out', metavar='DIR', default='tuning_out',
                        help='results.json, report.md and plots (default ./tuning_out)')
    parser.add_argument('--write', metavar='PATH',
                        help='the best configuration as a parameter file (default OUT/tuned.yaml)')
    return parser.parse_args(argv)


def _terms(text, where):
    names = [t for t in (text or '').split(',') if t.strip()]
    if not names:
        raise ConfigError([f'{where}: give at least one of {", ".join(tuning_problem.METRICS)}'])
    terms = tuple(tuning_problem.Term.parse(t, where) for t in names)
    if len(set(terms)) != len(terms):
        raise ConfigError([f'{where} {text!r}: a term is given twice'])
    return terms


def _model_errors(args, n_joints):
    if args.model_errors is None and args.distribution is None:
        return None
    if args.model_errors is None or args.distribution is None:
        raise ConfigError(['--model-errors K and --distribution FILE go together'])
    if args.model_errors < 1:
        raise ConfigError([f'--model-errors {args.model_errors}: must be >= 1'])
    try:
        from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
    except ImportError:
        raise ConfigError(['--model-errors: campaigns.distributions is not available in '
                           'this installation']) from None
    distribution = ModelErrorDistribution.from_yaml(args.distribution)
    return distribution.sample(args.seed, args.model_errors, n_joints=n_joints)


def build_setup(args):
    """Check every option and build the TuningSetup; raise ConfigError on the first problem."""
    for name, value, rule in (('--duration', args.duration, lambda v: v > 0),
                              ('--timeout', args.timeout, lambda v: v > 0),
                              ('--trials', args.trials, lambda v: v >= 1),
                              ('--batch', args.batch, lambda v: v >= 1),
                              ('--startup-trials', args.startup_trials, lambda v: v >= 1),
                              ('--population', args.population, lambda v: v >= 2)):
        if value is not None and not rule(value):
            raise ConfigError([f'{name} {value}: must be '
                               + ('> 0' if name in ('--duration', '--timeout') else
                                  '>= 2' if name == '--population' else '>= 1')])
    base_values = read_parameter_file(args.config, node='sim') if args.config else {}
    if args.urdf is not None:
        base_values.update({'model.source': 'urdf', 'model.urdf': args.urdf})
    cfg = make_config(base_values)
    space = SearchSpace.from_yaml(args.space or default_space())
    controller = args.controller or cfg['control.controller']
    if controller not in CONTROLLERS:
        raise ConfigError([f'--controller {controller!r}: must be one of '
                           + ', '.join(CONTROLLERS)])
    if args.controller and 'control.controller' in space.names:
        raise ConfigError(['--controller: the search space also varies control.controller '
                           '(give one of them)'])
    objectives = _terms(args.objectives, '--objectives')
    weights = None
    if args.weights is not None:
        try:
            weights = tuple(float(w) for w in args.weights.split(','))
        except ValueError:
            raise ConfigError([f'--weights {args.weights!r}: must be comma-separated '
                               'numbers']) from None
        if len(weights) != len(objectives):
            raise ConfigError([f'--weights: {len(weights)} weights for {len(objectives)} '
                               'objectives (give one per objective)'])
    constraints = tuple(tuning_problem.Constraint.parse(c) for c in args.constraint)
    if args.sampler == 'cmaes':
        if len(objectives) > 1 and weights is None:
            raise ConfigError(['--sampler cmaes: single objective only (one objective, or '
                               'several with --weights); multi-objective runs NSGA-II'])
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise ConfigError(['--sampler cmaes: the cmaes package is not installed '
                               "(pip install cmaes, or the 'campaigns' extra)"]) from None
    goals = tuple(tuning_problem.Constraint.parse(g, '--goal') for g in args.goal)
    judged = [(t, '--objectives') for t in objectives] + \
        [(c.term, '--constraint') for c in constraints] + [(g.term, '--goal') for g in goals]
    for term, where in judged:
        if term.where in tuning_problem.AGGREGATES and args.model_errors is None:
            raise ConfigError([f'{where} {term.label}: a {term.where}: term is judged over '
                               'sampled model errors (rule: give --model-errors K and '
                               '--distribution FILE)'])
    for term, where in judged:
        if term.joint is not None and term.joint >= cfg.n_joints:
            raise ConfigError([f'{where} {term.label}: joint index must be < {cfg.n_joints} '
                               f'(the arm has {cfg.n_joints} joints)'])
    duration = args.duration if args.duration is not None else cfg['simulation.duration']
    window = cfg['metrics.error_window_start']
    for term, where in judged:
        if term.metric == 'max_abs_error_after_5s' and not duration > window:
            raise ConfigError([f'{where} {term.label}: needs runs longer than '
                               f'metrics.error_window_start ({window:g} s; the duration is '
                               f'{duration:g} s)'])
    if args.rescore < 0:
        raise ConfigError([f'--rescore {args.rescore}: must be an integer >= 0'])
    if args.model_errors is not None:
        tuning_rescore.fresh_seed(args.seed, args.rescore_seed)     # refused before trials
    setup = tuning_problem.TuningSetup(
        base_values=base_values, space=space, controller=controller, duration=duration,
        objectives=objectives, weights=weights, constraints=constraints,
        model_errors=_model_errors(args, cfg.n_joints), aggregate=args.aggregate, seed=args.seed,
        batch_size=args.batch, population_size=args.population,
        startup_trials=args.startup_trials, n_joints=cfg.n_joints, sampler=args.sampler)
    # every sampled value must make a valid config: check the range ends on this arm now
    for dim in space.dimensions:
        ends = dim.choices if dim.choices is not None else (dim.low, dim.high)
        for end in ends:
            tuning.trial_config(setup, {dim.name: [end] * cfg.n_joints if dim.per_joint
                                        else [end] * dim.entries if dim.entries else end})
    return setup


def front_options(args, setup):
    """
    Check ``--goal`` and ``--reference``; return (goals, [(label, Config)]).

    Both belong to the re-scored Pareto front, so they need a multi-objective study
    over model errors with ``--rescore N > 0`` (ConfigError otherwise).
    """
    goals = tuple(tuning_problem.Constraint.parse(g, '--goal') for g in args.goal)
    if (goals or args.reference) and not (setup.multi_objective and setup.model_errors
                                          and args.rescore):
        option = '--goal' if goals else '--reference'
        raise ConfigError([f'{option}: judged on the re-scored Pareto front (rule: several '
                           '--objectives without --weights, --model-errors K and --rescore '
                           'N > 0)'])
    return goals, [(path, file_config(setup, path, '--reference'))
                   for path in args.reference]


def file_config(setup, path, where):
    """Return the Config of a parameter file on top of the base; ConfigError naming ``where``."""
    values = {**setup.base_values, **read_parameter_file(path, node='sim')}
    values.setdefault('control.controller', setup.controller)
    try:
        return make_config(values)
    except ConfigError as error:
        raise ConfigError([f'{where} {path}: {error}']) from None


def enqueued(args, setup):
    """Return the Optuna parameters of each ``--enqueue`` file (SearchSpace.point_of)."""
    return [setup.space.point_of(file_config(setup, path, '--enqueue'), setup.n_joints,
                                 f'--enqueue {path}') for path in args.enqueue]


def _storage_label(url):
    if not study_storage.is_url(url):
        return url                      # a journal file
    try:
        from sqlalchemy.engine import make_url
        return make_url(url).render_as_string(hide_password=True)
    except Exception:                   # noqa: B902 - only a label; open_storage checks it
        return url


def _evaluator():
    if tuning.batch_runner() is not None:
        return 'sim.batch_simulation.run_batch'
    return 'a loop over sim.simulation.simulate'


def prepare(args):
    """Check the options, the output paths and the storage; return what run() needs."""
    setup = build_setup(args)
    front_options(args, setup)
    enqueued(args, setup)
    problems = output_problems(None, args.out)
    write = args.write or os.path.join(args.out, 'tuned.yaml')
    problems += output_problems(write, None)
    if problems:
        raise ConfigError(problems[:1])
    url = args.storage or os.path.join(args.out, 'study' + study_storage.JOURNAL_SUFFIX)
    storage = study_storage.open_storage(url)
    study = tuning.open_study(setup, storage, args.study_name)
    return setup, study, url, write


def progress_line(done, planned, best, elapsed, eta):
    """Print one progress line with the best value so far and the ETA to stderr."""
    values = [] if best is None else tuning_selection.objective_values(best)
    best_text = 'none yet' if best is None else \
        f"{', '.join(f'{v:.4g}' for v in values)} (trial {best.number}" \
        + (')' if tuning_selection.feasible(best) else ', infeasible)')
    eta_text = '?' if eta is None else f'{eta:.0f} s'
    print(f"{PROG}: {done}/{planned or '?'} trials, best {best_text}, "
          f'{elapsed:.0f} s elapsed, ETA {eta_text}', file=sys.stderr, flush=True)


def _rescored(args, setup, best):
    """Re-score ``best`` on ``--rescore`` fresh model errors (campaigns.tuning_rescore)."""
    if best is None or setup.model_errors is None or not args.rescore:
        return None
    from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
    seed = tuning_rescore.fresh_seed(args.seed, args.rescore_seed)
    print(f'{PROG}: re-scoring trial {best.number} on {args.rescore} fresh model errors '
          f'(seed {seed})', file=sys.stderr, flush=True)
    return tuning_rescore.rescore(setup, best, ModelErrorDistribution.from_yaml(
        args.distribution), args.rescore, seed)


def _front(args, setup, study):
    """Re-score the Pareto front (campaigns.tuning_front) when the options ask for it."""
    if not (setup.multi_objective and setup.model_errors and args.rescore):
        return None
    from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
    goals, references = front_options(args, setup)
    trials = tuning_front.front_trials(study)
    seed = tuning_rescore.fresh_seed(args.seed, args.rescore_seed)
    print(f'{PROG}: re-scoring the {len(trials)} Pareto front points and '
          f'{len(references)} references on {args.rescore} fresh model errors (seed {seed})',
          file=sys.stderr, flush=True)

    def progress(done, total):
        print(f'{PROG}: front re-score {done}/{total} points', file=sys.stderr, flush=True)
    start = time.perf_counter()
    front = tuning_front.rescore_front(
        setup, trials, ModelErrorDistribution.from_yaml(args.distribution), args.rescore,
        seed, goals, references, progress)
    front['wall_time_s'] = round(time.perf_counter() - start, 1)
    return front


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    try:
        setup, study, url, write = prepare(args)
    except ConfigError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2
    trials = args.trials if args.trials is not None or args.timeout is not None else 100
    command = f'{PROG} {shlex.join(argv)}'
    start = time.perf_counter()
    done = tuning.run_study(setup, study, trials, args.timeout, progress_line,
                            enqueued(args, setup))
    wall = time.perf_counter() - start
    label = _storage_label(url)
    best = tuning_selection.best_trial(setup, study)
    rescored = _rescored(args, setup, best)
    document = tuning_results.results_document(setup, study, {
        'command': command, 'storage': label,
        'base': (args.config or 'paper defaults') + (f'; arm {args.urdf}' if args.urdf else ''),
        'parameter_file': write,
        'session': {'trials': done, 'wall_time_s': round(wall, 1), 'evaluator': _evaluator()}})
    if rescored is not None:
        document['rescore'] = rescored
    front = _front(args, setup, study)
    if front is not None:
        document['front'] = front
    with open(os.path.join(args.out, 'results.json'), 'w', encoding='utf-8') as stream:
        stream.write(tuning_results.dump_results(document))
    tuning_report.write_report(document, args.out)
    write_page(study_page(document, study), args.out)
    if best is None:
        print(f'{PROG}: no trial completed; no parameter file written', file=sys.stderr)
        return 1
    with open(write, 'w', encoding='utf-8') as stream:
        stream.write(tuning_results.parameter_file(setup, best, command, study.study_name, label,
                                                   rescored))
    state = 'feasible' if tuning_selection.feasible(best) else 'infeasible'
    print(f'{PROG}: trial {best.number} ({state})'
          f' -> {write}; report {os.path.join(args.out, "report.md")}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
