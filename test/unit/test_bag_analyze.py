"""cnf_fuzzy_analyze: metrics JSON, figures, claims and report from bags; bad input."""

import json
import os
import shutil
import subprocess
import sys

from cnf_fuzzy_ros.apps import analyze
from cnf_fuzzy_ros.bags import run_analysis
from cnf_fuzzy_ros.bags.writer import BagWriter
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.report.figures import FIGURES
from cnf_fuzzy_ros.sim.simulation import simulate
import pytest
from simulated_bag import write_simulated_run

DURATION = 6.0  # past metrics.error_window_start, so every metric exists


@pytest.fixture(scope='module')
def cfg():
    return make_config()


@pytest.fixture(scope='module')
def four_bags(tmp_path_factory, cfg):
    """One bag per controller (cnf's without custom_data: named by its directory)."""
    root = tmp_path_factory.mktemp('four')
    bags, offline = [], {}
    for name in CONTROLLERS:
        result = simulate(cfg, name, DURATION)
        offline[name] = result.summary(cfg)
        path = root / f'20260101_120000_{name}'
        write_simulated_run(path, cfg, result, 'sqlite3' if name == 'af' else 'mcap',
                            controller=None if name == 'cnf' else name)
        bags.append(str(path))
    return bags, offline


def assert_metrics_close(actual, expected, tol=1e-9):
    """Assert two metrics dicts agree to ``tol`` (None only where the other is None)."""
    assert actual.keys() == expected.keys()
    for key, value in expected.items():
        pairs = zip(actual[key], value) if isinstance(value, list) else [(actual[key], value)]
        for got, want in pairs:
            assert (got is None) == (want is None), key
            assert want is None or got == pytest.approx(want, rel=tol, abs=tol), key


def analyze_cli(*args):
    """Run the CLI as a user would; returns (exit code, stdout, stderr)."""
    proc = subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.apps.analyze', *map(str, args)],
                          capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_four_bags_give_offline_metrics_figures_claims_and_report(four_bags, tmp_path):
    bags, offline = four_bags
    out = tmp_path / 'report'
    code, _, err = analyze_cli(*bags, '--out', out, '--json', tmp_path / 'm.json')
    assert code == 0, err
    assert 'Traceback' not in err
    document = json.loads((tmp_path / 'm.json').read_text())
    assert json.loads((out / 'metrics.json').read_text())['runs'] == document['runs']
    assert [e['controller'] for e in document['runs']] == list(CONTROLLERS)
    for entry in document['runs']:
        expected = offline[entry['controller']]
        assert entry['status'] == expected['status'] == 'ok'
        assert_metrics_close(entry['metrics'], expected['metrics'])
        assert entry['joints'] == ['joint1', 'joint2']
        assert entry['bag']['joints_from'] == 'custom_data'
    sources = {e['controller']: e['bag']['controller_from'] for e in document['runs']}
    assert sources == {'cnf': 'bag name', 'af': 'bag metadata', 'cnf_af1': 'bag metadata',
                       'cnf_af2': 'bag metadata'}
    assert 'claims' in json.loads((out / 'metrics.json').read_text())
    report = (out / 'report.md').read_text()
    assert '## Claims of Section 3' in report and '## Metrics' in report
    for name in FIGURES:
        assert (out / f'{name}.png').stat().st_size > 10_000
        assert f'![{name}]({name}.png)' in report
    assert '[4/4]' in err and 'rms_error' in err
    assert '## Metrics (joint 1 / joint 2)' in report


def test_one_bag_no_claims_and_duplicate_controllers_get_labels(four_bags, tmp_path):
    bags, _ = four_bags
    out = tmp_path / 'two'
    assert analyze.main([bags[3], bags[3], '--out', str(out), '--quiet']) == 0
    document = json.loads((out / 'metrics.json').read_text())
    assert 'claims' not in document
    assert [e['label'] for e in document['runs']] == [
        f'{os.path.basename(bags[3])} [cnf_af2]'] * 2
    assert 'needs runs of all four controllers' in (out / 'report.md').read_text()


def test_controller_flag_overrides_and_is_checked(four_bags, tmp_path, capsys):
    bags, _ = four_bags
    anonymous = tmp_path / 'anonymous'
    shutil.copytree(bags[0], anonymous)  # cnf, no custom_data, name without a controller
    assert analyze.main([str(anonymous), '--out', str(tmp_path / 'a'), '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'does not say which controller ran' in err and '--controller' in err
    assert analyze.main([str(anonymous), '--out', str(tmp_path / 'a'), '--quiet',
                         '--controller', 'cnf']) == 0
    assert analyze.main([str(anonymous), '--out', str(tmp_path / 'a'), '--quiet',
                         '--controller', 'pid']) == 2
    assert "--controller 'pid': must be one of" in capsys.readouterr().err


def test_controller_from_bag_name():
    assert run_analysis.controller_from_name('bags/20260101_120000_cnf_af1') == 'cnf_af1'
    assert run_analysis.controller_from_name('bags/run-af/') == 'af'
    assert run_analysis.controller_from_name('x/cnf.mcap') == 'cnf'
    assert run_analysis.controller_from_name('bags/run_cnf_af3') is None


def test_config_joints_and_topic_overrides(four_bags, tmp_path, capsys):
    bags, _ = four_bags
    config = tmp_path / 'elbow.yaml'
    config.write_text('/**:\n  ros__parameters:\n    joints: [shoulder, elbow]\n')
    assert analyze.main([bags[3], '--out', str(tmp_path / 'c'), '--config', str(config),
                         '--quiet']) == 2
    err = capsys.readouterr().err
    assert "missing configured joint(s) ['shoulder', 'elbow']" in err
    assert analyze.main([bags[3], '--out', str(tmp_path / 'c'), '--quiet',
                         '--topic-internals', '/other/internals']) == 2
    assert 'no messages on /other/internals' in capsys.readouterr().err


def test_diverged_run_is_reported_as_such(cfg, tmp_path):
    wild = make_config({'simulation.divergence_position': 0.5})
    result = simulate(cfg, 'cnf_af2', 3.0)
    bag = tmp_path / 'wild_cnf_af2'
    write_simulated_run(bag, cfg, result, 'mcap', controller='cnf_af2')
    config = tmp_path / 'wild.yaml'
    config.write_text('/**:\n  ros__parameters:\n    simulation:\n'
                      f"      divergence_position: {wild['simulation.divergence_position']}\n")
    assert analyze.main([str(bag), '--out', str(tmp_path / 'w'), '--config', str(config),
                         '--json', str(tmp_path / 'w.json'), '--quiet']) == 0
    (entry,) = json.loads((tmp_path / 'w.json').read_text())['runs']
    assert entry['status'] == 'diverged' and entry['reason'].startswith('|q| > 0.5 rad')
    assert 0 < entry['diverged_at'] < 3.0


# -- bad input: one clear line, non-zero exit, no traceback ---------------------------------
def _assert_clean_error(code, err, *needles):
    assert code == 2, err
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('cnf_fuzzy_analyze: error: '), err
    for needle in needles:
        assert needle in lines[0], err


def test_not_a_bag(tmp_path):
    (tmp_path / 'photos').mkdir()
    (tmp_path / 'photos' / 'cat.jpg').write_bytes(b'\xff\xd8')
    _assert_clean_error(*analyze_cli(tmp_path / 'photos', '--out', tmp_path / 'o')[::2],
                        'photos is not a rosbag2 bag', 'no .mcap or .db3')
    _assert_clean_error(*analyze_cli(tmp_path / 'nothing', '--out', tmp_path / 'o')[::2],
                        'nothing: no such bag')


def test_truncated_and_corrupt_bags(four_bags, tmp_path):
    bags, _ = four_bags
    mcap = os.path.join(bags[3], os.path.basename(bags[3]) + '.mcap')
    data = open(mcap, 'rb').read()
    stub = tmp_path / 'stub.mcap'
    stub.write_bytes(data[:30])
    _assert_clean_error(*analyze_cli(stub, '--out', tmp_path / 'o')[::2],
                        'stub.mcap is corrupt or truncated')
    garbled = tmp_path / 'garbled.mcap'
    garbled.write_bytes(data[:len(data) // 3] + bytes(200) + data[len(data) // 3 + 200:])
    _assert_clean_error(*analyze_cli(garbled, '--out', tmp_path / 'o')[::2],
                        'garbled.mcap is corrupt')
    db = os.path.join(bags[1], os.path.basename(bags[1]) + '.db3')
    broken = tmp_path / 'broken.db3'
    broken.write_bytes(open(db, 'rb').read()[:5000])
    _assert_clean_error(*analyze_cli(broken, '--out', tmp_path / 'o')[::2], 'broken.db3')


def test_bag_missing_a_topic(tmp_path):
    bag = BagWriter(tmp_path / 'states_only', 'mcap')
    bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    bag.close()
    _assert_clean_error(*analyze_cli(tmp_path / 'states_only', '--out', tmp_path / 'o')[::2],
                        'no messages on', '/cnf_controller/internals', '--topic-internals')


def test_bad_config_and_unwritable_out(four_bags, tmp_path):
    bags, _ = four_bags
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    control:\n      torque_limit: [-1, 5]\n')
    _assert_clean_error(*analyze_cli(bags[3], '--out', tmp_path / 'o', '--config', bad)[::2],
                        'control.torque_limit')
    (tmp_path / 'file').write_text('')
    _assert_clean_error(*analyze_cli(bags[3], '--out', tmp_path / 'file' / 'sub',
                                     '--quiet')[::2], 'cannot create the directory')
    _assert_clean_error(*analyze_cli(bags[3], '--out', tmp_path / 'o', '--json',
                                     tmp_path / 'no_dir' / 'm.json')[::2], '--json')
