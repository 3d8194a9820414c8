"""A tuner session samples in memory and stores each batch: numbering and resume stay exact."""

import json

from cnf_fuzzy_ros.apps import tune
from cnf_fuzzy_ros.campaigns import study_storage
import optuna
from tuning_files import write_study_files


def test_a_session_after_an_interrupted_one_keeps_the_storage_numbering(tmp_path):
    _, base, space = write_study_files(tmp_path)
    argv = ['--config', base, '--space', space, '--duration', '0.6',
            '--trials', '3', '--batch', '2', '--startup-trials', '2',
            '--out', str(tmp_path / 'out')]
    assert tune.main(argv) == 0
    storage = study_storage.open_storage(str(tmp_path / 'out' / 'study.journal'))
    optuna.load_study(study_name='cnf_fuzzy_tune', storage=storage).ask()   # left running
    assert tune.main(argv) == 0
    stored = optuna.load_study(study_name='cnf_fuzzy_tune', storage=storage).trials
    assert [t.number for t in stored] == list(range(7))
    assert [t.state.name for t in stored] == ['COMPLETE'] * 3 + ['RUNNING'] + ['COMPLETE'] * 3
    # every completed trial was stored with its scores; the report names stored trials
    assert all('metrics' in t.user_attrs and 'constraints' in t.user_attrs
               for t in stored if t.state.name == 'COMPLETE')
    document = json.loads((tmp_path / 'out' / 'results.json').read_text(encoding='utf-8'))
    assert document['study']['trials'] == 7 and document['study']['completed'] == 6
    best = document['best']
    assert best['overrides']['fuzzy.gamma'] == stored[best['trial']].params['fuzzy.gamma']
    # the second session's points are new ones, not the first session's replayed
    assert stored[4].params != stored[0].params
