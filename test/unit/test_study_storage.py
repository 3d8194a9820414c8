"""study_storage.add_trials stores what Optuna's own Study.add_trials stores, in one go."""

import datetime
import math
import multiprocessing

from cnf_fuzzy_ros.campaigns import study_storage
import optuna
from optuna.distributions import (CategoricalDistribution, FloatDistribution,
                                  IntDistribution)
from optuna.trial import create_trial, TrialState
import pytest

DISTRIBUTIONS = {'alpha': FloatDistribution(1.0, 300.0, log=True),
                 'theta': FloatDistribution(-100.0, 100.0),
                 'steps': IntDistribution(1, 9),
                 'controller': CategoricalDistribution(['cnf_af1', 'cnf_af2', None])}


def _trials(count, objectives=1):
    """Finished trials of every kind a study holds: values, inf, failures, attributes."""
    start = datetime.datetime(2026, 12, 18, 6, 0, 0, 123456)
    trials = []
    for i in range(count):
        params = {'alpha': 1.0 + 3.7 * i % 299, 'theta': -99.5 + 11.25 * i % 199,
                  'steps': 1 + i % 9, 'controller': ['cnf_af1', 'cnf_af2', None][i % 3]}
        state = TrialState.FAIL if i % 5 == 4 else TrialState.COMPLETE
        values = None
        if state == TrialState.COMPLETE:
            values = [0.001 * i + k for k in range(objectives)]
            if i % 7 == 3:
                values[0] = math.inf
        trials.append(create_trial(
            state=state, values=values, params=params, distributions=DISTRIBUTIONS,
            user_attrs={'metrics': {'rms_error': [0.01 * i, 0.02]}, 'constraints': [-1.0, i],
                        'note': None if i % 2 else f'trial {i}'},
            system_attrs={'cma:generation': i // 4, 'x': [1.5, 2.5]},
            intermediate_values={} if i % 3 else {0: 0.5 * i, 3: -math.inf}))
        trials[-1].datetime_start = start + datetime.timedelta(seconds=i)
        trials[-1].datetime_complete = start + datetime.timedelta(seconds=i, microseconds=7)
    return trials


def _fields(trial):
    return (trial.number, trial.state, trial.values, trial.params, trial.distributions,
            trial.user_attrs, trial.system_attrs, trial.intermediate_values,
            trial.datetime_start, trial.datetime_complete)


def _study(url, name='s', directions=('minimize',)):
    return optuna.create_study(storage=study_storage.open_storage(url), study_name=name,
                               directions=list(directions), load_if_exists=True)


@pytest.mark.parametrize('directions', [('minimize',), ('minimize', 'maximize')])
def test_the_rows_load_back_as_optunas_own_add_trials_stores_them(tmp_path, directions):
    trials = _trials(23, objectives=len(directions))
    ours = _study(f"sqlite:///{tmp_path / 'ours.db'}", directions=directions)
    optunas = _study(f"sqlite:///{tmp_path / 'optuna.db'}", directions=directions)
    ours.add_trial(trials[0])                       # a trial already stored the public way
    study_storage.add_trials(ours, trials[1:12])
    study_storage.add_trials(ours, trials[12:])
    optunas.add_trials(trials)
    loaded = [optuna.load_study(study_name='s', storage=f'sqlite:///{tmp_path / name}').trials
              for name in ('ours.db', 'optuna.db')]
    assert [t.number for t in loaded[0]] == list(range(23))
    assert [_fields(t) for t in loaded[0]] == [_fields(t) for t in loaded[1]]
    # the study object that stored them sees them too (Optuna caches its trials)
    assert [_fields(t) for t in ours.get_trials(deepcopy=False)] == \
        [_fields(t) for t in loaded[1]]


def _writer(url, batches, size):
    study = _study(url)
    for _ in range(batches):
        study_storage.add_trials(study, _trials(size))


def test_workers_sharing_one_file_get_distinct_gap_free_numbers(tmp_path):
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    _study(url)
    context = multiprocessing.get_context('spawn')
    workers = [context.Process(target=_writer, args=(url, 6, 15)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(120)
        assert worker.exitcode == 0
    numbers = [t.number for t in optuna.load_study(study_name='s', storage=url).trials]
    assert sorted(numbers) == list(range(2 * 6 * 15))


def test_an_unfinished_trial_is_refused_and_nothing_is_stored(tmp_path):
    study = _study(f"sqlite:///{tmp_path / 's.db'}")
    running = create_trial(state=TrialState.COMPLETE, value=1.0)
    running.state = TrialState.RUNNING
    with pytest.raises(ValueError, match='not finished'):
        study_storage.add_trials(study, _trials(3) + [running])
    assert study.get_trials(deepcopy=False) == []


def test_an_in_memory_study_takes_the_public_path():
    study = optuna.create_study()
    study_storage.add_trials(study, _trials(4))
    assert [_fields(t)[1:] for t in study.trials] == [_fields(t)[1:] for t in _trials(4)]
