"""cnf_fuzzy_tune: tiny studies in a temporary SQLite (0.6 s runs), resumed, seeded, refused."""

import json
import os
import shlex

from cnf_fuzzy_ros.apps import tune
from cnf_fuzzy_ros.campaigns import study_storage, tuning, tuning_problem, tuning_results
from cnf_fuzzy_ros.campaigns import tuning_selection
from cnf_fuzzy_ros.evaluation.result_tolerance import assert_matches
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.parameter_files import read_parameter_file
from cnf_fuzzy_ros.report import tuning_report
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import optuna
import pytest
from tuning_files import write_study_files

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def files(tmp_path):
    """Write a short base config (metrics window 0.3 s) and a small search space."""
    return write_study_files(tmp_path)


def _args(tmp, base, space, out='out', *extra):
    return ['--config', base, '--space', space, '--duration', '0.6', '--trials', '2',
            '--batch', '2', '--out', str(tmp / out), *extra]


def _results(tmp, out='out'):
    return json.loads((tmp / out / 'results.json').read_text(encoding='utf-8'))


def _stored(tmp, out='out'):
    return optuna.load_study(study_name='cnf_fuzzy_tune', storage=study_storage.open_storage(
        str(tmp / out / 'study.journal')))


def _bad(capsys, argv):
    code = tune.main(argv)
    err = capsys.readouterr().err.strip()
    return code, err


def test_single_objective_study_resumes_with_the_same_command(files, capsys):
    tmp, base, space = files
    argv = _args(tmp, base, space, 'out', '--constraint', 'max_abs_error_after_5s<=0.05',
                 '--seed', '5')
    assert tune.main(argv) == 0
    first = _results(tmp)
    assert first['study']['trials'] == 2
    first_params = [t.params for t in _stored(tmp).trials]
    assert tune.main(argv) == 0                     # the same command: resumed
    second = _results(tmp)
    assert second['study']['name'] == first['study']['name']
    assert second['study']['trials'] == 4 and len(second['history']['rows']) == 4
    stored = _stored(tmp)
    assert len(stored.trials) == 4
    # the first session's trials are kept, and the second drew new points
    assert [t.params for t in stored.trials[:2]] == first_params
    assert stored.trials[2].params not in first_params
    assert len(second['leaders']) == 4
    assert second['leaders'][0]['number'] == second['best']['trial']
    for name in ('report.md', 'history.png', 'pareto.png', 'tuned.yaml'):
        assert (tmp / 'out' / name).is_file(), name
    # feasibility and value, recomputed from the stored per-joint metrics
    for trial in stored.trials:
        metrics = trial.user_attrs['metrics']
        assert trial.value == pytest.approx(max(metrics['rms_error']))
        assert tuning_selection.feasible(trial) == (max(metrics['max_abs_error_after_5s']) <= 0.05)
    # the parameter file: loads through the schema, names the command, holds the best
    path = tmp / 'out' / 'tuned.yaml'
    text = path.read_text(encoding='utf-8')
    assert '#   cnf_fuzzy_tune ' + shlex.join(argv) + '\n' in text
    best = stored.trials[second['best']['trial']]
    cfg = load_config(str(path))
    assert cfg['control.alpha'] == pytest.approx([best.params['control.alpha[0]'],
                                                  best.params['control.alpha[1]']], rel=1e-12)
    assert cfg['fuzzy.gamma'] == pytest.approx(best.params['fuzzy.gamma'], rel=1e-12)
    assert read_parameter_file(str(path))['metrics.error_window_start'] == 0.3
    pool = [t for t in stored.trials if tuning_selection.feasible(t)] or stored.trials
    assert best.value == min(t.value for t in pool)
    # a study made for other objectives is not resumed
    capsys.readouterr()
    code, err = _bad(capsys, _args(tmp, base, space, 'out', '--objectives',
                                   'torque_total_variation'))
    assert code == 2 and 'another search space, objective' in err
    assert len(_stored(tmp).trials) == 4


def test_the_seed_makes_the_sampled_parameters_deterministic(files):
    tmp, base, space = files
    params = {}
    for out in ('a', 'b'):
        assert tune.main(_args(tmp, base, space, out, '--seed', '3')) == 0
        params[out] = [t.params for t in _stored(tmp, out).trials]
    assert params['a'] == params['b']
    # another seed draws other points (sampled only, nothing simulated)
    args = tune.parse_args(_args(tmp, base, space, 'c', '--seed', '4'))
    setup = tune.build_setup(args)
    study = tuning.open_study(setup, study_storage.open_storage('sqlite:///:memory:'), 'c')
    other = [study.ask() for _ in range(2)]
    for trial in other:
        setup.space.suggest(trial, 2)
    assert [t.params for t in other] != params['a']


def test_multi_objective_gives_a_pareto_front_and_weights_a_sum(files):
    tmp, base, space = files
    assert tune.main(_args(tmp, base, space, 'multi', '--objectives',
                           'rms_error,torque_total_variation[1]', '--trials', '4')) == 0
    document = _results(tmp, 'multi')
    assert document['setup']['multi_objective']
    values = {t.number: t.values for t in _stored(tmp, 'multi').trials}
    assert [r['number'] for r in tuning_results.history_records(document)] == sorted(values)
    front = set(document['pareto_front'])
    assert front and document['best']['trial'] in front
    for n, v in values.items():      # on the front exactly when no trial is better on both
        dominated = any(w[0] <= v[0] and w[1] <= v[1] and w != v for w in values.values())
        assert (n in front) == (not dominated)
    assert (tmp / 'multi' / 'pareto.png').is_file()

    assert tune.main(_args(tmp, base, space, 'sum', '--objectives',
                           'rms_error,torque_total_variation', '--weights', '1,1e-4')) == 0
    document = _results(tmp, 'sum')
    assert not document['setup']['multi_objective']
    for trial in _stored(tmp, 'sum').trials:
        m = trial.user_attrs['metrics']
        assert trial.value == pytest.approx(max(m['rms_error'])
                                            + 1e-4 * max(m['torque_total_variation']))


@pytest.mark.parametrize('change, words', [
    (('--space', 'unknown.yaml'), ('control.alphaa', 'unknown parameter')),
    (('--space', 'empty.yaml'), ('fuzzy.gamma', 'empty range')),
    (('--storage', 'nosuchdb://x/y'), ('--storage', 'cannot be opened')),
    (('--storage', 'sqlite:////nonexistent/dir/study.db'), ('--storage', 'cannot be opened')),
    (('--constraint', 'rms_error<0.1'), ('--constraint', 'TERM<=BOUND')),
    (('--objectives', 'rms'), ('--objectives', 'rms_error')),
    (('--objectives', 'rms_error[2]'), ('joint index', '2 joints')),
    (('--weights', '1,2'), ('--weights', 'one per objective')),
    (('--model-errors', '3'), ('--distribution',)),
])
def test_each_bad_input_is_one_line_and_exit_2_before_any_work(files, capsys, change, words):
    tmp, base, space = files
    (tmp / 'unknown.yaml').write_text('parameters:\n  control.alphaa: {low: 1, high: 2}\n',
                                      encoding='utf-8')
    (tmp / 'empty.yaml').write_text('parameters:\n  fuzzy.gamma: {low: 3, high: 3}\n',
                                    encoding='utf-8')
    argv = _args(tmp, base, space, 'bad')
    option = change[0]
    if option in argv:
        argv[argv.index(option) + 1] = str(tmp / change[1]) if option == '--space' \
            else change[1]
    else:
        argv += list(change)
    code, err = _bad(capsys, argv)
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith('cnf_fuzzy_tune: ')
    for word in words:
        assert word in err
    assert not (tmp / 'bad' / 'results.json').exists()
    assert not (tmp / 'bad' / 'study.journal').exists() or option == '--storage'


COMMITTED = [('docs/tuning', 'config/tuned.yaml'), ('docs/tuning_ur5e', 'config/tuned_ur5e.yaml'),
             ('docs/tuning_torque_limit', 'config/tuned_torque_limit.yaml'),
             ('docs/tuning_torque_limit/tpe', 'docs/tuning_torque_limit/tpe/tuned.yaml'),
             ('docs/tuning_torque_limit/cmaes_seed1',
              'docs/tuning_torque_limit/cmaes_seed1/tuned.yaml'),
             ('docs/tuning_torque_limit/cmaes_summed_penalty',
              'docs/tuning_torque_limit/cmaes_summed_penalty/tuned.yaml'),
             ('docs/tuning_front', 'docs/tuning_front/tuned.yaml')]


def _committed(out_dir):
    with open(os.path.join(ROOT, out_dir, 'results.json'), encoding='utf-8') as stream:
        return json.load(stream)


@pytest.mark.parametrize('out_dir, parameter_file', COMMITTED)
def test_the_committed_parameter_file_is_the_chosen_trial_and_names_its_command(
        out_dir, parameter_file):
    document = _committed(out_dir)
    path = os.path.join(ROOT, parameter_file)
    with open(path, encoding='utf-8') as stream:
        text = stream.read()
    assert f"#   {document['command']}\n" in text
    assert f"trial {document['best']['trial']} " in text
    cfg = load_config(path)
    for name, value in document['best']['overrides'].items():
        if isinstance(value, str):
            assert cfg[name] == value, name
        elif name == 'control.lyapunov_q':      # the number q stands for Q = q I
            expected = (value * np.eye(2 * cfg.n_joints)).ravel().tolist()
        else:       # a per-joint number stands for every joint
            expected = value if isinstance(value, list) or not isinstance(cfg[name], list) \
                else [value] * cfg.n_joints
            assert cfg[name] == pytest.approx(expected, rel=1e-12), name
    assert read_parameter_file(path)['control.controller'] == cfg['control.controller']
    with open(os.path.join(ROOT, out_dir, 'report.md'), encoding='utf-8') as stream:
        assert stream.read() == tuning_report.report_markdown(document)


@pytest.mark.parametrize('out_dir, parameter_file', COMMITTED)
def test_single_runs_of_the_committed_file_give_the_tuners_metrics(out_dir, parameter_file):
    # the tuner scored its trials through run_batch; runs of the written file must give
    # the same numbers: one nominal run, or one run per stored model error reduced as the
    # study did (the worst run or the p95, each joint on its own).  The first run goes
    # through simulate, the others through run_batch, checked equal to simulate on it
    # here (and in test_batch_simulation), so the 8 runs of 20 s stay cheap.
    document = _committed(out_dir)
    setup = document['setup']
    samples = setup.get('model_error_samples') or [None]
    assert len(samples) == (setup['model_errors'] or 1)
    cfg = load_config(os.path.join(ROOT, parameter_file))
    errors = [None if s is None else ModelError.from_dict(s) for s in samples]
    entries = [simulate(cfg, None, setup['duration'], model_error=errors[0]).summary(cfg)]
    if len(errors) > 1:
        batch = run_batch([cfg] * len(errors), None, setup['duration'], errors)
        for name in tuning_problem.METRICS:
            assert batch[0]['metrics'][name] == pytest.approx(entries[0]['metrics'][name],
                                                              rel=1e-9, abs=1e-12), name
        entries += batch[1:]
    for entry in entries:
        assert entry['status'] == 'ok'
        assert entry['controller'] == document['best']['overrides'].get(
            'control.controller', setup['controller'])
    reduce = (lambda v: max(v)) if setup['aggregate'] == 'worst' else \
        (lambda v: float(np.percentile(v, 95.0)))
    # the metrics the study recorded (a study made before the torque-limit split has
    # only the whole-run fraction of the three torque-limit measures)
    names = [n for n in tuning_problem.METRICS if n in document['best']['metrics']]
    assert {'rms_error', 'torque_limit_fraction'} <= set(names)
    replayed = {name: [reduce([e['metrics'][name][j] for e in entries])
                       for j in range(cfg.n_joints)] for name in names}
    # committed on another processor: evaluation/result_tolerance's rule for the regime
    assert_matches({'runs': [{'metrics': {n: document['best']['metrics'][n]
                                          for n in names}}]},
                   {'runs': [{'metrics': replayed}]}, out_dir)
