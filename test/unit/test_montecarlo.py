"""cnf_fuzzy_montecarlo: paired seeded runs, per-joint percentiles, replayable cases, bad input."""

import hashlib
import json
import os

from cnf_fuzzy_ros.apps import montecarlo as montecarlo_app
from cnf_fuzzy_ros.apps import regenerate_docs
from cnf_fuzzy_ros.campaigns import montecarlo
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: Inertia from 1 % to 100 % of the model's: the lightest plants diverge at 1 kHz
#: (|qdot| > 1000 rad/s within a few ms), the others do not.
MIXED = 'inertia_scale: {loguniform: [0.01, 1.0]}\nviscous_scale: {uniform: [0.5, 1.5]}\n'
RUNS, DURATION, SEED = 6, 1.0, 3


def _write(path, text):
    path.write_text(text, encoding='utf-8')
    return str(path)


@pytest.fixture(scope='module')
def campaign(tmp_path_factory):
    """One campaign: 2 configurations x 2 controllers x 6 runs of 1 s, some diverged."""
    tmp = tmp_path_factory.mktemp('montecarlo')
    # the paper values with the 'after' window at 0.5 s, so that a 1 s run has max |e| after
    short = _write(tmp / 'short_window.yaml',
                   '/**:\n  ros__parameters:\n    metrics:\n      error_window_start: 0.5\n')
    distribution = _write(tmp / 'mixed.yaml', MIXED)
    out = tmp / 'out'
    configs = [os.path.join(ROOT, 'config', 'tuned.yaml'), short]
    code = montecarlo_app.main(['--config', *configs, '--controller', 'cnf,cnf_af2',
                                '--runs', str(RUNS), '--duration', str(DURATION),
                                '--seed', str(SEED), '--distribution', distribution,
                                '--chunk-size', '4', '--out', str(out),
                                '--json', str(tmp / 'mc.json')])
    assert code == 0
    document = json.loads((tmp / 'mc.json').read_text())
    return {'document': document, 'configs': configs, 'distribution': distribution,
            'out': out, 'cases': json.loads((out / 'cases.json').read_text())['cases']}


def _hand_percentile(values, q):
    """Linear interpolation between the order statistics at (N - 1) q / 100."""
    ordered = sorted(values)
    position = (len(ordered) - 1) * q / 100.0
    low = int(np.floor(position))
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def test_json_has_the_exact_shape_one_entry_per_joint(campaign):
    document = campaign['document']
    assert set(document) == {'campaign', 'results'}
    header = document['campaign']
    assert (header['seed'], header['runs'], header['duration']) == (SEED, RUNS, DURATION)
    assert header['joints'] == ['joint1', 'joint2'] and header['arm'] == 'paper'
    assert header['distribution'] == ModelErrorDistribution.from_yaml(
        campaign['distribution']).as_dict()
    assert header['command'].startswith('cnf_fuzzy_montecarlo --config ')
    assert [(r['config'], r['controller']) for r in document['results']] == [
        ('tuned', 'cnf'), ('tuned', 'cnf_af2'), ('short_window', 'cnf'),
        ('short_window', 'cnf_af2')]
    for result in document['results']:
        assert set(result) == {'controller', 'config', 'runs', 'diverged', 'metrics'}
        assert result['runs'] == RUNS and 0 < result['diverged'] < RUNS
        assert list(result['metrics']) == list(montecarlo.METRICS)
        for stats in result['metrics'].values():
            assert list(stats) == ['p50', 'p95', 'p99', 'max']
            assert all(len(values) == 2 for values in stats.values())


def test_results_are_percentiles_of_paired_single_runs(campaign):
    """Oracle: each run singly through simulate with ModelError sample i; hand percentiles."""
    distribution = ModelErrorDistribution.from_yaml(campaign['distribution'])
    errors = [distribution.sample_one(SEED, i, 2) for i in range(RUNS)]
    configs = {os.path.splitext(os.path.basename(p))[0]: load_config(p, node='sim')
               for p in campaign['configs']}
    for result in campaign['document']['results']:
        cfg = configs[result['config']]
        entries = [simulate(cfg, result['controller'], DURATION, model_error=e).summary(cfg)
                   for e in errors]
        ok = [e['metrics'] for e in entries if e['status'] == 'ok']
        assert result['diverged'] == RUNS - len(ok)
        for key, stats in result['metrics'].items():
            for name, q in (('p50', 50), ('p95', 95), ('p99', 99), ('max', 100)):
                for j in range(2):
                    values = [m[key][j] for m in ok]
                    if None in values:     # the 0.5 s window exists only in short_window
                        assert key == 'max_abs_error_after_5s' and stats[name][j] is None
                        continue
                    expected = max(values) if name == 'max' else _hand_percentile(values, q)
                    assert stats[name][j] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    short = campaign['document']['results'][2]['metrics']['max_abs_error_after_5s']
    assert all(v is not None for v in short['p95'])


def test_cases_are_the_worst_and_every_diverged_run_and_replay_to_the_same_metrics(
        campaign, tmp_path, capsys):
    cases = campaign['cases']
    for result in campaign['document']['results']:
        mine = [c for c in cases if (c['config']['label'], c['controller'])
                == (result['config'], result['controller'])]
        diverged = [c for c in mine if c['why'] == 'diverged']
        worst = [c for c in mine if c['why'] != 'diverged']
        assert len(diverged) == result['diverged']
        assert all(c['status'] == 'diverged' for c in diverged)
        ranked = [max(c['metrics']['rms_error']) for c in worst]
        assert ranked == sorted(ranked, reverse=True)
        assert len(worst) == min(montecarlo.WORST_CASES, RUNS - result['diverged'])
    for case in (cases[0], next(c for c in cases if c['why'] == 'diverged')):
        assert case['command'].endswith(f"--case {case['case']}")
        path = tmp_path / f"replay{case['case']}.json"
        code = montecarlo_app.main(['--replay', str(campaign['out'] / 'cases.json'),
                                    '--case', str(case['case']), '--json', str(path)])
        assert code == 0, capsys.readouterr().err
        replayed = json.loads(path.read_text())['replayed']
        assert replayed['status'] == case['status']
        for key in montecarlo.METRICS:
            for got, recorded in zip(replayed['metrics'][key], case['metrics'][key],
                                     strict=True):
                assert (got is None and recorded is None) or \
                    got == pytest.approx(recorded, rel=1e-9, abs=1e-12)


def test_a_case_whose_model_error_was_changed_does_not_replay_the_same(campaign, tmp_path):
    document = json.loads((campaign['out'] / 'cases.json').read_text())
    case = next(c for c in document['cases'] if c['status'] == 'ok')
    case['model_error']['inertia_scale'] *= 1.5
    path = tmp_path / 'tampered.json'
    path.write_text(json.dumps(document))
    assert montecarlo_app.main(['--replay', str(path), '--case', str(case['case']),
                                '--json', str(tmp_path / 'r.json')]) == 1
    assert json.loads((tmp_path / 'r.json').read_text())['same_as_campaign'] is False


def test_report_figures_and_tables_are_written(campaign):
    names = sorted(os.listdir(campaign['out']))
    assert names == sorted(['cases.json', 'montecarlo.json', 'report.md', 'report.html',
                            'runs.npy'] + [f'{key}.png' for key in montecarlo.METRICS])
    rows = np.load(campaign['out'] / 'runs.npy')    # every run's row (campaigns.run_store)
    assert rows.shape == (4 * RUNS,) and rows['done'].all()
    diverged = [r['diverged'] for r in campaign['document']['results']]
    assert [int(np.count_nonzero(rows['status'][p * RUNS:(p + 1) * RUNS]))
            for p in range(4)] == diverged
    report = (campaign['out'] / 'report.md').read_text()
    first = campaign['document']['results'][0]
    row = next(line for line in report.splitlines()
               if line.startswith(f"| {first['config']} | {first['controller']} | {RUNS} |"))
    p95 = first['metrics']['rms_error']['p95']
    assert ', '.join(f'{v:.4f}' for v in p95) in row


def _small(*extra):
    assert montecarlo_app.main(['--controller', 'cnf_af2', '--runs', '3', '--duration', '0.3',
                                *extra, '--json', 'mc.json']) == 0
    with open('mc.json', encoding='utf-8') as stream:
        document = json.load(stream)
    document['campaign'].pop('wall_time_s')     # a measurement of the machine
    return document


def test_same_seed_same_json_whatever_the_chunking_and_another_seed_other_samples(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)     # the same command line each time
    first = _small('--seed', '11', '--chunk-size', '1')
    again = _small('--seed', '11', '--chunk-size', '1')
    assert first == again
    chunked = _small('--seed', '11', '--chunk-size', '3')
    assert chunked['results'] == first['results']
    other = _small('--seed', '12')
    assert other['results'] != first['results']
    distribution = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path())
    assert [distribution.sample_one(11, i) for i in range(3)] != \
        [distribution.sample_one(12, i) for i in range(3)]


def test_six_joint_arm_has_one_entry_per_joint(tmp_path):
    path = tmp_path / 'ur5e.json'
    assert montecarlo_app.main(['--urdf', os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf'),
                                '--config', 'defaults', '--controller', 'cnf_af2', '--runs',
                                '2', '--duration', '0.2', '--json', str(path)]) == 0
    document = json.loads(path.read_text())
    assert len(document['campaign']['joints']) == 6
    assert document['campaign']['configs'][0]['path'] is None     # 'defaults': no file
    assert document['results'][0]['config'] == 'defaults'
    for stats in document['results'][0]['metrics'].values():
        assert all(len(values) == 6 for values in stats.values())


@pytest.fixture()
def no_run(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError('a run started despite the bad input')
    monkeypatch.setattr(montecarlo, 'run_campaign', refuse)


@pytest.mark.parametrize('text, words', [
    ('inertia_scale: {uniform: [1.2, 0.8]}\n', ["'inertia_scale'", 'low <= high']),
    ('inertia_mass: {uniform: [0.8, 1.2]}\n', ["'inertia_mass'", 'unknown field']),
    ('viscous_scale: {gauss: [1, 0.1]}\n', ["'viscous_scale'", "unknown distribution 'gauss'"]),
    ('coulomb_scale: {uniform: [-0.5, 1.5]}\n', ["'coulomb_scale'", '>= 0']),
    ('inertia_scale: [0.8\n', ['not valid YAML']),
])
def test_bad_distribution_is_refused_with_one_line_before_any_run(tmp_path, capsys, no_run,
                                                                  text, words):
    distribution = _write(tmp_path / 'bad.yaml', text)
    code = montecarlo_app.main(['--runs', '2', '--distribution', distribution,
                                '--json', str(tmp_path / 'mc.json')])
    assert code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('cnf_fuzzy_montecarlo: '), lines
    assert all(word in lines[0] for word in words), lines[0]
    assert not (tmp_path / 'mc.json').exists()


@pytest.mark.parametrize('arguments, words', [
    (['--runs', '0'], ['--runs 0', '>= 1']),
    (['--duration', '-1'], ['--duration -1', '> 0']),
    (['--controller', 'pid'], ["--controller 'pid'", 'cnf_af2']),
    (['--chunk-size', '0'], ['--chunk-size 0', '>= 1']),
    (['--seed', '-3'], ['--seed -3', '>= 0']),
    (['--config', 'no/such/file.yaml'], ['no/such/file.yaml']),
    (['--distribution', 'no/such/distribution.yaml'], ['no/such/distribution.yaml']),
    (['--case', '2'], ['--case', '--replay']),
    (['--replay', 'no/such/cases.json', '--case', '1'], ['--replay no/such/cases.json']),
])
def test_bad_options_are_refused_with_one_line(capsys, no_run, arguments, words):
    assert montecarlo_app.main(arguments) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and all(word in lines[0] for word in words), lines


@pytest.mark.parametrize('out_dir, arguments', regenerate_docs.MONTECARLO_CAMPAIGNS)
def test_committed_campaign_is_current_and_its_worst_case_replays(out_dir, arguments,
                                                                  monkeypatch, tmp_path):
    """docs/montecarlo*: made by regenerate_docs' command from today's files, and reproducible."""
    monkeypatch.chdir(ROOT)     # the campaign names its files by the paths given
    with open(os.path.join(out_dir, 'montecarlo.json'), encoding='utf-8') as stream:
        document = json.load(stream)
    assert document['campaign']['command'] == ' '.join(
        ['cnf_fuzzy_montecarlo', *regenerate_docs.montecarlo_args(out_dir, arguments)])
    for source in document['campaign']['configs']:
        if source['path']:      # a changed file (e.g. a re-tuned config/tuned.yaml): rerun
            with open(source['path'], 'rb') as stream:
                digest = hashlib.sha256(stream.read()).hexdigest()
            assert digest == source['sha256'], \
                f"{source['path']} changed: python -m cnf_fuzzy_ros.apps.regenerate_docs " \
                '--montecarlo'
    path = tmp_path / 'replayed.json'
    assert montecarlo_app.main(['--replay', os.path.join(out_dir, 'cases.json'), '--case', '1',
                                '--json', str(path)]) == 0
    assert json.loads(path.read_text())['same_as_campaign'] is True
