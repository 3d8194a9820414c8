"""
Selection with margin (issue 23, item 1) and the smaller defects of item 7.

Ties and near-ties of the objective (campaigns.tuning_selection.NEAR_TIE) are broken by
the largest smallest relative margin 1 - value / bound over all bounds; the results JSON
gives every bound's margin of the chosen trial and of its runner-up; the torque witness
judges its bounds on unrounded values; cnf_fuzzy_tune samples model errors for the
arm's joints.
"""

import json
import os
from types import SimpleNamespace

from cnf_fuzzy_ros.apps import tune
from cnf_fuzzy_ros.campaigns import torque_bound, tuning_selection
from cnf_fuzzy_ros.campaigns.tuning_problem import Constraint
from cnf_fuzzy_ros.model.robot_model import load_config
import optuna
import pytest
from tuning_files import write_study_files

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BOUNDS = ('rms_error<=0.02', 'torque_total_variation<=1000')
SETUP = SimpleNamespace(multi_objective=False,
                        constraints=[Constraint.parse(text) for text in BOUNDS])


def _study(trials):
    """Return a study of completed trials (objective, rms, tv), scored as the tuner does."""
    study = optuna.create_study()
    for objective, rms, tv in trials:
        violations = [c.violation(v) for c, v in zip(SETUP.constraints, (rms, tv))]
        study.add_trial(optuna.trial.create_trial(
            params={'x': 0.5}, distributions={'x': optuna.distributions.FloatDistribution(0, 1)},
            values=[objective],
            user_attrs={'objective_values': [objective], 'constraints': violations}))
    return study


def test_of_two_trials_with_equal_objectives_the_larger_margin_is_chosen():
    # trial 0 has 0.7 % margin on TV (the trial 5125), trial 1 >= 11.8 % on both
    study = _study([(0.005, 0.0153, 993.0), (0.005, 0.0170, 882.0)])
    best = tuning_selection.best_trial(SETUP, study)
    assert best.number == 1
    assert tuning_selection.runner_up(SETUP, study).number == 0
    assert tuning_selection.margins(SETUP, best) == pytest.approx(
        {'rms_error<=0.02': 1 - 0.0170 / 0.02, 'torque_total_variation<=1000': 1 - 0.882})


def test_a_near_tie_counts_and_a_worse_objective_beyond_it_does_not():
    study = _study([(0.005, 0.0199, 999.0),             # best objective, margins 0.1 %
                    (0.005 * (1 + 0.9 * tuning_selection.NEAR_TIE), 0.010, 500.0),
                    (0.005 * (1 + 2.0 * tuning_selection.NEAR_TIE), 0.001, 10.0),
                    (0.001, 0.5, 10.0)])               # infeasible: never before those
    assert tuning_selection.best_trial(SETUP, study).number == 1
    order = [t.number for t in tuning_selection.ranked(SETUP, tuning_selection.completed(
        study))]
    assert order == [1, 0, 2, 3]


def test_without_a_tie_the_smallest_objective_wins_whatever_its_margin():
    study = _study([(0.006, 0.001, 10.0), (0.005, 0.0199, 999.0)])
    assert tuning_selection.best_trial(SETUP, study).number == 1


def test_the_results_json_gives_every_bounds_margin_of_the_chosen_trial_and_runner_up(
        tmp_path):
    tmp, base, space = write_study_files(tmp_path)
    bounds = ('rms_error<=0.5', 'torque_total_variation<=50000')
    argv = ['--config', base, '--space', space, '--duration', '0.6', '--trials', '4',
            '--batch', '4', '--out', str(tmp / 'out'), '--seed', '2']
    for text in bounds:
        argv += ['--constraint', text]
    assert tune.main(argv) == 0
    document = json.loads((tmp / 'out' / 'results.json').read_text(encoding='utf-8'))
    best, selection = document['best'], document['selection']
    runner = selection['runner_up']
    assert runner is not None and runner['trial'] != best['trial']
    leaders = {t['number']: t for t in document['leaders']}
    for record in (best, runner):
        metrics = leaders[record['trial']]['metrics']
        expected = {text: 1.0 - max(metrics[text.split('<=')[0]]) / float(text.split('<=')[1])
                    for text in bounds}           # the worst joint, unrounded
        assert record['margins'] == pytest.approx(expected, rel=1e-12)
    assert selection['near_tie'] == tuning_selection.NEAR_TIE
    assert selection['best_smallest_margin'] == pytest.approx(min(best['margins'].values()))
    report = (tmp / 'out' / 'report.md').read_text(encoding='utf-8')
    assert f"runner-up: trial {runner['trial']}" in report
    for text in bounds:
        assert f'| `{text}` |' in report


def test_the_torque_witness_judges_its_bounds_on_unrounded_values(monkeypatch):
    real = torque_bound.compute_metrics

    def just_above(*args, **kwargs):
        metrics = real(*args, **kwargs)
        metrics['rms_error'] = [0.0200000004, 0.001]    # 0.02 at 6 significant digits
        return metrics
    monkeypatch.setattr(torque_bound, 'compute_metrics', just_above)
    entry = torque_bound.run_witness(load_config(None), 30.0, 0.99, duration=0.2)
    assert entry['rms_error'][0] == 0.0200000004
    assert not torque_bound.meets_bounds(entry)


def test_tune_samples_model_errors_for_every_joint_of_the_arm(tmp_path):
    argv = ['--urdf', os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf'), '--controller',
            'cnf_af2', '--space', os.path.join(ROOT, 'config', 'search_spaces', 'ur5e.yaml'),
            '--model-errors', '2', '--distribution',
            os.path.join(ROOT, 'config', 'campaigns', 'full_model_error.yaml'),
            '--out', str(tmp_path / 'out')]
    setup = tune.build_setup(tune.parse_args(argv))
    assert setup.n_joints == 6
    for error in setup.model_errors:
        assert len(error.initial_position_offset) == 6
        assert len(error.initial_velocity_offset) == 6
