"""
Per-term evaluation (``nominal:``, ``p95:``, ``worst:``) and the re-scored Pareto front.

Oracles: a nominal term against a single nominal run of sim.simulation.simulate; a p95
term against numpy's percentile over the K model errors, each run alone; the front
against Optuna's own ``best_trials`` and a brute-force dominance check; the fresh p95
against the fresh sample replayed through run_batch; the verdict on hand-built points.
"""

import json
import os

from cnf_fuzzy_ros.apps import tune
from cnf_fuzzy_ros.campaigns import study_storage, tuning, tuning_front, tuning_problem
from cnf_fuzzy_ros.campaigns import tuning_selection
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.campaigns.search_space import SearchSpace
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import optuna
import pytest
from tuning_files import write_study_files

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DISTRIBUTION = os.path.join(ROOT, 'config', 'campaigns', 'robustness.yaml')
K, N, SEED, DURATION = 3, 12, 2, 0.6
Term = tuning_problem.Term


@pytest.mark.parametrize('text, term', [
    ('rms_error', Term('rms_error')),
    ('nominal:rms_error', Term('rms_error', None, 'nominal')),
    ('p95:torque_total_variation[1]', Term('torque_total_variation', 1, 'p95')),
    ('worst:max_abs_error_after_5s', Term('max_abs_error_after_5s', None, 'worst')),
])
def test_a_term_names_where_it_is_judged_and_prints_back(text, term):
    assert Term.parse(text) == term
    assert term.label == text


@pytest.mark.parametrize('text, words', [
    ('median:rms_error', ["'median' is not where a term is judged", 'nominal:']),
    ('nominal:rms', ['must be one of rms_error']),
    ('p95:', ['must be one of']),
])
def test_a_bad_prefix_names_the_argument_and_the_rule(text, words):
    with pytest.raises(ConfigError) as error:
        Term.parse(text, '--objectives')
    assert str(error.value).count('--objectives') == 1
    for word in words:
        assert word in str(error.value)


def _argv(tmp, *extra):
    base, space = str(tmp / 'base.yaml'), str(tmp / 'space.yaml')
    return ['--config', base, '--space', space, '--duration', str(DURATION), '--out',
            str(tmp / 'out'), *extra]


def test_bad_per_term_input_is_one_line_and_exit_2(tmp_path, capsys):
    tmp, _, _ = write_study_files(tmp_path)
    cases = [(['--constraint', 'mean:rms_error<=1'], '--constraint'),
             (['--objectives', 'p95:rms_error'], 'give --model-errors K'),
             (['--objectives', 'nominal:rms_error', '--goal', 'p95:rms_error<=1'], '--goal'),
             (['--objectives', 'nominal:rms_error,p95:rms_error', '--model-errors', '2',
               '--distribution', DISTRIBUTION, '--goal', 'rms_error<='], 'finite number'),
             (['--objectives', 'nominal:rms_error', '--model-errors', '2', '--distribution',
               DISTRIBUTION, '--reference', str(tmp / 'base.yaml')],
              'judged on the re-scored Pareto front')]
    for extra, word in cases:
        assert tune.main(_argv(tmp, *extra)) == 2
        err = capsys.readouterr().err
        assert word in err and 'Traceback' not in err and err.count('\n') == 1, err


def _setup(tmp, *extra):
    return tune.build_setup(tune.parse_args(_argv(tmp, '--model-errors', str(K),
                                                  '--distribution', DISTRIBUTION,
                                                  '--seed', str(SEED), *extra)))


def test_the_fingerprint_carries_the_per_term_choices(tmp_path):
    tmp, _, _ = write_study_files(tmp_path)
    plain = _setup(tmp, '--objectives', 'rms_error', '--aggregate', 'p95').fingerprint()
    prefixed = _setup(tmp, '--objectives', 'p95:rms_error').fingerprint()
    nominal = _setup(tmp, '--objectives', 'rms_error', '--constraint',
                     'nominal:rms_error<=1').fingerprint()
    assert 'nominal_run' not in plain and plain['objectives'] == ['rms_error']
    assert prefixed['objectives'] == ['p95:rms_error'] and prefixed != plain
    assert nominal['nominal_run'] is True and nominal['constraints'] == ['nominal:rms_error<=1']
    storage = study_storage.open_storage(str(tmp / 'study.journal'))
    tuning.open_study(_setup(tmp, '--objectives', 'rms_error'), storage, 'x')
    with pytest.raises(ConfigError, match='--study-name x'):
        tuning.open_study(_setup(tmp, '--objectives', 'nominal:rms_error'), storage, 'x')


def test_a_nominal_term_is_the_nominal_run_and_a_p95_term_numpys_percentile(tmp_path):
    tmp, _, _ = write_study_files(tmp_path)
    setup = _setup(tmp, '--objectives', 'nominal:rms_error,p95:torque_total_variation[1]',
                   '--constraint', 'worst:max_abs_error_after_5s<=1', '--constraint',
                   'rms_error<=1')           # unprefixed: --aggregate worst
    assert setup.nominal_run and setup.multi_objective
    cfg = tuning.trial_config(setup, {'control.alpha': [7.0, 4.0], 'fuzzy.gamma': 300.0})
    (runs, nominal), = tuning.evaluate_trials(setup, [cfg])
    values, constraints, summary = tuning_problem.score(setup, runs, nominal)
    alone = simulate(cfg, None, DURATION).summary(cfg)
    assert values[0] == pytest.approx(max(alone['metrics']['rms_error']), rel=1e-9)
    assert summary['nominal_metrics']['rms_error'] == \
        pytest.approx(alone['metrics']['rms_error'], rel=1e-9)
    each = [simulate(cfg, None, DURATION, model_error=e).summary(cfg)
            for e in setup.model_errors]
    tv = [e['metrics']['torque_total_variation'][1] for e in each]
    assert values[1] == pytest.approx(float(np.percentile(tv, 95)), rel=1e-9)
    worst = max(max(e['metrics']['max_abs_error_after_5s']) for e in each)
    assert constraints[0] == pytest.approx(worst / 1.0 - 1.0, rel=1e-9)
    assert constraints[1] == pytest.approx(
        max(max(e['metrics']['rms_error']) for e in each) - 1.0, rel=1e-9)
    # the nominal plant is not one of the sampled ones (they carry the encoder noise)
    assert values[0] != pytest.approx(max(max(e['metrics']['rms_error']) for e in each))


def test_a_point_of_the_space_round_trips_through_point_of():
    space = SearchSpace.from_yaml(os.path.join(ROOT, 'config', 'search_spaces',
                                               'paper_arm.yaml'))
    rng = np.random.default_rng(5)
    params = {}
    for dim in space.dimensions:
        for key in dim.keys(2):
            params[key] = (dim.choices[1] if dim.choices else
                           float(np.exp(rng.uniform(np.log(dim.low), np.log(dim.high)))))
    overrides = space.suggest(optuna.trial.FixedTrial(params), 2)
    assert space.point_of(overrides, 2) == params
    q = overrides['control.lyapunov_q']
    assert space.point_of({**overrides, 'control.lyapunov_q': [q, 0, 0, q]}, 2) == params
    with pytest.raises(ConfigError, match='--enqueue f: control.alpha = 1000.0 is off'):
        space.point_of({**overrides, 'control.alpha': 1000.0}, 2, '--enqueue f')


@pytest.fixture(scope='module')
def front_study(tmp_path_factory):
    """Run a tiny two-objective study, nominal against p95, its front re-scored on N."""
    tmp, _, _ = write_study_files(tmp_path_factory.mktemp('front'))
    reference = tmp / 'reference.yaml'
    reference.write_text('/**:\n  ros__parameters:\n    control:\n      alpha: [9.0, 3.0]\n'
                         '    fuzzy:\n      gamma: 50.0\n', encoding='utf-8')
    argv = _argv(tmp, '--objectives', 'nominal:rms_error,p95:torque_total_variation',
                 '--constraint', 'p95:rms_error<=0.5', '--model-errors', str(K),
                 '--distribution', DISTRIBUTION, '--seed', str(SEED), '--trials', '16',
                 '--batch', '8', '--population', '8', '--rescore', str(N),
                 '--goal', 'nominal:rms_error<=0.5', '--goal', 'p95:torque_total_variation<=1',
                 '--reference', str(reference), '--enqueue', str(reference),
                 '--storage', str(tmp / 'study.journal'), '--study-name', 'front')
    assert tune.main(argv) == 0
    results = json.loads((tmp / 'out' / 'results.json').read_text(encoding='utf-8'))
    study = optuna.load_study(study_name='front', storage=study_storage.open_storage(
        str(tmp / 'study.journal')))
    return {'tmp': tmp, 'results': results, 'study': study, 'argv': argv}


def _dominates(a, b):
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def test_the_front_is_optunas_and_no_point_off_it_is_undominated(front_study):
    results, study = front_study['results'], front_study['study']
    front = results['front']
    numbers = [p['trial'] for p in front['points']]
    assert sorted(numbers) == sorted(t.number for t in study.best_trials)
    assert numbers == results['pareto_front'] or sorted(numbers) == \
        sorted(results['pareto_front'])
    feasible = [t for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
                if all(c <= 0 for c in t.user_attrs['constraints'])]
    assert len(feasible) > len(numbers) >= 1      # the check below is not vacuous
    on = [t for t in feasible if t.number in numbers]
    for t in on:
        assert not any(_dominates(o.values, t.values) for o in feasible)
    for t in feasible:
        if t.number not in numbers:
            assert any(_dominates(o.values, t.values) for o in on)


def test_the_enqueued_file_is_trial_0_and_equals_its_reference_row(front_study):
    results = front_study['results']
    trial0 = next(t for t in front_study['study'].trials if t.number == 0)
    assert trial0.params == {'control.alpha[0]': 9.0, 'control.alpha[1]': 3.0,
                             'fuzzy.gamma': 50.0}
    reference, = results['front']['references']
    assert reference['nominal'] == trial0.user_attrs['nominal_metrics']
    assert reference['objectives'][0] == trial0.user_attrs['objective_values'][0]


def test_each_front_point_is_rescored_on_the_fresh_sample_and_judged(front_study):
    results, tmp = front_study['results'], front_study['tmp']
    front = results['front']
    assert (front['runs'], front['seed']) == (N, SEED + 1)
    errors = ModelErrorDistribution.from_yaml(DISTRIBUTION).sample(SEED + 1, N)
    searched = results['setup']['model_error_samples']
    assert not any(e.as_dict() in searched for e in errors)
    setup = tune.build_setup(tune.parse_args(front_study['argv']))
    point = front['points'][0]
    trial = next(t for t in front_study['study'].trials if t.number == point['trial'])
    cfg = tuning.trial_config(setup, tuning_selection.best_overrides(setup, trial))
    entries = run_batch([cfg] * N, None, DURATION, errors)
    for j in range(2):
        tv = [e['metrics']['torque_total_variation'][j] for e in entries]
        assert point['p95']['torque_total_variation'][j] == \
            pytest.approx(float(np.percentile(tv, 95)), rel=1e-12)
    assert point['objectives'][0] == pytest.approx(point['searched'][0], rel=1e-12)
    goal = point['goals']['p95:torque_total_variation<=1']
    worst_joint = [max(e['metrics']['torque_total_variation']) for e in entries]
    assert goal['value'] == pytest.approx(float(np.percentile(worst_joint, 95)), rel=1e-12)
    assert point['objectives'][1] == goal['value'] and goal['met'] is False
    smallest = min(p['goals']['p95:torque_total_variation<=1']['value']
                   for p in front['points'])
    assert 'The bound that gives way: p95:torque_total_variation<=1.' in front['verdict']
    assert f'the smallest is {smallest:.4g} N*m' in front['verdict']
    report = (tmp / 'out' / 'report.md').read_text(encoding='utf-8')
    assert front['verdict'] in report and '## The Pareto front re-scored' in report


def _point(trial, first, **met):
    goals = {label: {'value': value, 'bound': 1.0, 'met': value <= 1.0}
             for label, value in met.items()}
    return {'trial': trial, 'objectives': [first, 0.0], 'goals': goals}


def test_the_verdict_is_computed_from_the_numbers():
    labels = ['a', 'b']
    meets = [_point(1, 0.1, a=0.5, b=0.9), _point(2, 0.2, a=2.0, b=0.5)]
    assert tuning_front.verdict(meets, labels, ['x'], 7).startswith(
        'Front point(s) trial 1 meet every goal')
    gives = [_point(1, 0.1, a=0.5, b=3.0), _point(2, 0.2, a=0.9, b=1.5)]
    text = tuning_front.verdict(gives, labels, ['x'], 7)
    assert 'The bound that gives way: b.' in text
    assert 'the smallest is 1.5 (trial 2, x 0.2), 50 % above the bound' in text
    assert '2 of the 2 front points meet every other goal together' in text
    apart = [_point(1, 0.1, a=0.5, b=3.0), _point(2, 0.2, a=3.0, b=0.5)]
    text = tuning_front.verdict(apart, labels, ['x'], 7)
    assert 'never all together' in text and 'trial 1, misses b' in text


def test_the_committed_front_verdict_is_the_one_its_numbers_give():
    """docs/tuning_front: the verdict recomputed from the stored points, and its claim."""
    with open(os.path.join(ROOT, 'docs', 'tuning_front', 'results.json'),
              encoding='utf-8') as stream:
        front = json.load(stream)['front']
    labels = [f"{g['term']}<={g['bound']:g}" for g in front['goals']]
    labels.append(tuning_front.NO_DIVERGENCE)
    text = ' '.join([tuning_front.verdict(front['points'], labels, front['objective_labels'],
                                          front['runs']),
                     *(tuning_front.reference_sentence(r, labels, front['objective_labels'])
                       for r in front['references'])])
    assert text == front['verdict']
    # the claim, from the per-joint p95 rather than the goal records: the p95 of the
    # worst joint's TV is at least every joint's own p95 (percentiles are monotone), so
    # a per-joint p95 above the bound means the point misses the goal
    tv = [max(p['p95']['torque_total_variation']) for p in front['points']]
    assert min(tv) > 1200 and 'p95:torque_total_variation<=1200' in text
    assert all(p['goals']['p95:torque_total_variation<=1200']['value'] >= max(
        p['p95']['torque_total_variation']) - 1e-9 for p in front['points'])
