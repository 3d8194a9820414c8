"""
Robust tuning: common random numbers across trials, the pick re-scored on a fresh sample.

Oracles: each trial's stored metrics replayed on the results' K samples (one set of
plants for every trial); the fresh plants drawn from their own seed, none a searched
one; the re-score against an independent cnf_fuzzy_montecarlo campaign of the written
parameter file with the fresh seed.
"""

import json
import os

from cnf_fuzzy_ros.apps import montecarlo as montecarlo_app
from cnf_fuzzy_ros.apps import tune
from cnf_fuzzy_ros.campaigns import tuning, tuning_problem, tuning_rescore
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
import numpy as np
import pytest
from tuning_files import write_study_files

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DISTRIBUTION = os.path.join(ROOT, 'config', 'campaigns', 'robustness.yaml')
K, N, SEED, DURATION = 3, 40, 4, 0.6


@pytest.fixture(scope='module')
def study(tmp_path_factory):
    """Run a 4-trial study over K model errors; its pick is re-scored on N fresh ones."""
    tmp, base, space = write_study_files(tmp_path_factory.mktemp('rescore'))
    out = tmp / 'out'
    argv = ['--config', base, '--space', space, '--duration', str(DURATION), '--trials', '4',
            '--batch', '2', '--startup-trials', '2', '--seed', str(SEED),
            '--model-errors', str(K), '--distribution', DISTRIBUTION, '--aggregate', 'p95',
            '--constraint', 'torque_total_variation<=5000', '--rescore', str(N),
            '--out', str(out)]
    assert tune.main(argv) == 0
    results = json.loads((out / 'results.json').read_text(encoding='utf-8'))
    return {'tmp': tmp, 'out': out, 'results': results}


def test_every_trial_meets_the_same_k_plants(study):
    """Common random numbers: every trial's metrics replay on the one stored sample."""
    results = study['results']
    samples = [ModelError.from_dict(s) for s in results['setup']['model_error_samples']]
    distribution = ModelErrorDistribution.from_yaml(DISTRIBUTION)
    assert samples == distribution.sample(SEED, K)       # drawn once, from --seed
    leaders = results['leaders']
    assert len(leaders) >= 2
    setup = tune.build_setup(tune.parse_args(
        ['--config', str(study['tmp'] / 'base.yaml'), '--space',
         str(study['tmp'] / 'space.yaml'), '--out', str(study['tmp'] / 'unused')]))
    for leader in leaders:
        cfg = tuning.trial_config(setup, leader['overrides'])
        entries = run_batch([cfg] * K, None, DURATION, samples)
        for name in tuning_problem.METRICS:
            replayed = [float(np.percentile([e['metrics'][name][j] for e in entries], 95.0))
                        for j in range(2)]
            assert replayed == pytest.approx(leader['metrics'][name], rel=1e-12), name


def test_the_fresh_sample_is_drawn_apart_from_the_searched_one(study):
    rescored = study['results']['rescore']
    search, fresh = rescored['search_sample'], rescored['fresh_sample']
    assert (search['runs'], search['seed']) == (K, SEED)
    assert (fresh['runs'], fresh['seed']) == (N, SEED + 1)
    distribution = ModelErrorDistribution.from_yaml(DISTRIBUTION)
    searched = {json.dumps(e.as_dict(), sort_keys=True)
                for e in distribution.sample(SEED, K)}
    drawn = {json.dumps(e.as_dict(), sort_keys=True)
             for e in distribution.sample(fresh['seed'], N)}
    assert len(drawn) == N and not searched & drawn
    # the searched figures are the chosen trial's, as the study stored them
    assert search['metrics'] == study['results']['best']['metrics']
    assert search['margins'] == study['results']['best']['margins']


def test_the_rescore_is_an_independent_campaign_of_the_written_file(study, tmp_path):
    fresh = study['results']['rescore']['fresh_sample']
    tuned = str(study['out'] / 'tuned.yaml')
    path = tmp_path / 'mc.json'
    assert montecarlo_app.main(['--config', tuned, '--runs', str(N), '--seed',
                                str(fresh['seed']), '--duration', str(DURATION),
                                '--distribution', DISTRIBUTION, '--chunk-size', '7',
                                '--json', str(path)]) == 0
    campaign = json.loads(path.read_text())['results'][0]
    assert campaign['diverged'] == fresh['diverged_runs']
    for key, stats in campaign['metrics'].items():
        for name, values in stats.items():
            assert fresh['montecarlo'][key][name] == pytest.approx(values, rel=1e-12), \
                (key, name)
    # and the fresh p95 term of the search's aggregate is numpy's over the campaign's runs
    assert fresh['metrics']['rms_error'][0] == pytest.approx(
        campaign['metrics']['rms_error']['p95'][0], rel=1e-12)


def test_the_header_and_the_report_name_the_fresh_figures(study):
    fresh = study['results']['rescore']['fresh_sample']
    header = (study['out'] / 'tuned.yaml').read_text(encoding='utf-8')
    p95 = ' / '.join(f'{v:.4g}' for v in fresh['montecarlo']['rms_error']['p95'])
    assert f"Re-scored on {N} fresh model errors (seed {fresh['seed']}, none of the {K} " \
        'searched)' in header
    assert f'RMS e {p95} rad' in header
    report = (study['out'] / 'report.md').read_text(encoding='utf-8')
    assert '### Re-scored on fresh model errors' in report
    assert f'fresh (p95 of {N})' in report and f'searched (p95 of {K})' in report


def test_a_fresh_seed_equal_to_the_search_seed_is_refused_before_any_trial(tmp_path, capsys):
    _, base, space = write_study_files(tmp_path)
    code = tune.main(['--config', base, '--space', space, '--duration', '0.6', '--trials', '1',
                      '--seed', '3', '--model-errors', '2', '--distribution', DISTRIBUTION,
                      '--rescore-seed', '3', '--out', str(tmp_path / 'out')])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and '--rescore-seed 3' in err[0]
    assert not (tmp_path / 'out' / 'results.json').exists()
    with pytest.raises(Exception, match='--rescore-seed'):
        tuning_rescore.fresh_seed(5, 5)
    assert tuning_rescore.fresh_seed(5) == 6 and tuning_rescore.fresh_seed(5, 0) == 0
