"""
The bringup over DDS, with the real node processes on this test run's own domain.

The paper run of all four controllers in lockstep equals the offline simulator exactly
(every metric, every series: float64 on the wire and the same arithmetic), realtime tracks
as well as the offline loop (within a factor, and far better than an arm at rest), and
Ctrl-C or a dead node stop everything cleanly.  Every run names its --mode: the default
is not this test's to assume.
"""

import json
import os
import signal
import subprocess
import sys
import time

from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest
from run_comparison import assert_series_equal, differing_metrics, same_to_1e9

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BRINGUP = [sys.executable, '-m', 'cnf_fuzzy_ros.apps.bringup']
#: [s] of each lockstep run: the equality is tick by tick, so 8000 ticks of every
#: controller test it as well as the paper's 20 s (which the README demo runs), at 40 %
#: of the suite's time; 3 s after metrics.error_window_start remain for the tracking check
LOCKSTEP_S = 8.0
PAPER_TICKS = 8000
REALTIME_S = 3.0
#: realtime RMS <= factor * offline RMS + slack, per joint.  Measured here: 0.0637 /
#: 0.332 rad realtime (also with two CPU hogs running), 0.0643 / 0.330 offline; at rest
#: 0.723 / 0.723.
REALTIME_FACTOR = 1.5
REALTIME_SLACK = 0.02   # [rad]


@pytest.fixture(scope='module')
def offline_runs():
    cfg = make_config()
    return {name: simulate(cfg, name, duration=LOCKSTEP_S) for name in CONTROLLERS}


@pytest.fixture(scope='module')
def offline(offline_runs):
    cfg = make_config()
    return {name: run.summary(cfg) for name, run in offline_runs.items()}


@pytest.fixture(scope='module')
def lockstep_run(tmp_path_factory, ros_env):
    """All four controllers, LOCKSTEP_S each, lockstep, two at a time (--jobs 2)."""
    out = tmp_path_factory.mktemp('bringup')
    started = time.monotonic()
    # (no bag: test_bag_bringup covers recording; this one is about the run itself)
    proc = subprocess.run(BRINGUP + ['--mode', 'lockstep', '--duration', str(LOCKSTEP_S),
                                     '--jobs', '2',
                                     '--json', str(out / 'bringup.json'),
                                     '--out', str(out / 'report'), '--no-bag'],
                          env=ros_env, capture_output=True, text=True, timeout=900)
    wall = time.monotonic() - started
    assert proc.returncode == 0, proc.stdout + proc.stderr
    print(f'bringup, 4 x {LOCKSTEP_S:g} s lockstep, --jobs 2: {wall:.1f} s wall')
    return json.loads((out / 'bringup.json').read_text()), out / 'report', proc


def test_lockstep_equals_offline_exactly_for_all_four_controllers(lockstep_run, offline):
    """Two runs at a time, each on its own domain, as one after the other: the offline loop."""
    document, _, _ = lockstep_run
    runs = {entry['controller']: entry for entry in document['runs']}
    assert list(runs) == list(CONTROLLERS)
    for name, entry in runs.items():
        assert entry['status'] == 'ok'
        assert entry['metrics']['samples'] == PAPER_TICKS, entry['transport']
        assert entry['transport']['unmatched_internals'] == 0
        assert entry['joints'] == ['joint1', 'joint2']
        differing = differing_metrics(entry['metrics'], offline[name]['metrics'])
        assert not differing, (name, differing)


def test_runs_two_at_a_time_use_two_domains(lockstep_run, ros_domain_id):
    document, _, _ = lockstep_run
    domains = [entry['transport']['domain_id'] for entry in document['runs']]
    assert sorted(set(domains)) == [ros_domain_id, ros_domain_id + 1], domains


def test_the_exact_comparison_tells_the_two_adaptive_laws_apart(offline):
    """cnf_af1 and cnf_af2 differ by 0.15-0.46 %, which a 1 % tolerance cannot see."""
    af1, af2 = (offline[name]['metrics']['rms_error'] for name in ('cnf_af1', 'cnf_af2'))
    assert not same_to_1e9(af1, af2), (af1, af2)


def test_lockstep_series_equal_the_offline_series(lockstep_run, offline_runs):
    _, report, _ = lockstep_run
    for name, run in offline_runs.items():
        assert_series_equal(report / f'{name}.npz', run.series, name)


def test_bringup_json_has_the_offline_schema(lockstep_run, offline):
    document, _, _ = lockstep_run
    for entry in document['runs']:
        assert entry['metrics'].keys() == offline[entry['controller']]['metrics'].keys()
        assert entry['metrics']['rms_compensation_error'][0] is not None or \
            not CONTROLLERS[entry['controller']].adaptive_law


def test_closed_loop_tracks_the_reference_over_dds(lockstep_run):
    document, report, proc = lockstep_run
    for name in CONTROLLERS:
        series = np.load(report / f'{name}.npz')
        late = series['t'] >= 5.0
        for joint in (0, 1):
            q, q_ref = series['q'][late, joint], series['q_ref'][late, joint]
            assert np.corrcoef(q, q_ref)[0, 1] > 0.8, (name, joint)
            assert np.max(np.abs(q - q_ref)) < 1.0, (name, joint)
    # the compensated controllers track better than the original CNF (Section 3)
    rms = {entry['controller']: entry['metrics']['rms_error'] for entry in document['runs']}
    assert all(a < b for a, b in zip(rms['cnf_af2'], rms['cnf']))
    assert (report / 'report.md').is_file() and (report / 'metrics.json').is_file()
    assert '| cnf_af2 | ok |' in proc.stdout


def test_realtime_run_tracks_like_the_offline_loop(ros_env, ros_domain_id, tmp_path):
    path = tmp_path / 'realtime.json'
    proc = subprocess.run(BRINGUP + ['--mode', 'realtime', '--controller', 'cnf_af2',
                                     '--duration', str(REALTIME_S), '--json', str(path),
                                     '--no-bag', '--out', str(tmp_path / 'out')],
                          env=ros_env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (entry,) = json.loads(path.read_text())['runs']
    assert entry['status'] == 'ok' and entry['transport']['mode'] == 'realtime'
    assert entry['transport']['domain_id'] == ros_domain_id   # one run: the base domain
    # The plant steps on a wall-clock timer whether or not the command came in time: 3 s
    # of states in about 3 s of wall time.  On a busy machine late commands are held
    # for another period (ros_bench measures how often), a delay the paper's discrete
    # loop does not have: the RMS error may exceed the offline loop's by a factor.
    transport = entry['transport']
    assert transport['states'] >= 2990 and 2.5 < transport['wall_s'] < 6.0, transport
    # realtime: the internals (the metrics' samples) of every N-th period only
    decimation = max(1, transport['diagnostics_decimation'])
    assert entry['metrics']['samples'] >= 0.3 * 3000 / decimation, transport
    cfg = make_config()
    run = simulate(cfg, 'cnf_af2', duration=REALTIME_S)
    offline_rms = run.summary(cfg)['metrics']['rms_error']
    # the same window with the arm held at its initial position: e = q_d - q(0)
    at_rest = np.sqrt(np.mean((run.series.q_ref - cfg['simulation.initial_position']) ** 2,
                              axis=0))
    bound = [REALTIME_FACTOR * low + REALTIME_SLACK for low in offline_rms]
    got = entry['metrics']['rms_error']
    print(f'realtime rms_error {got}, offline {offline_rms}, at rest {at_rest.tolist()}, '
          f'bound {bound}, {transport}')
    # the bound must fail an arm at rest, or the comparison says nothing
    assert all(b < 0.75 * rest for b, rest in zip(bound, at_rest)), (bound, at_rest)
    assert all(g <= b for g, b in zip(got, bound)), (got, bound, offline_rms)


def test_bad_arguments_and_config_are_refused_before_any_node_starts(ros_env, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    control:\n      alpha: -3.0\n')
    for args, words in ((['--config', str(bad)], "'control.alpha'"),
                        (['--controller', 'pid'], '--controller'),
                        (['--duration', '0'], '--duration'),
                        (['--out', str(tmp_path / 'bad.yaml' / 'sub')], '--out'),
                        (['--json', str(tmp_path / 'no_dir' / 'run.json')], '--json')):
        proc = subprocess.run(BRINGUP + args, env=ros_env, capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert words in proc.stderr and 'Traceback' not in proc.stderr


def test_a_diverging_arm_is_reported_as_offline_does(ros_env, tmp_path):
    """The plant exits on divergence; the run is 'diverged' at the offline time."""
    config = tmp_path / 'tight.yaml'
    config.write_text('/**:\n  ros__parameters:\n    simulation:\n'
                      '      divergence_position: 0.5\n')
    path = tmp_path / 'diverged.json'
    proc = subprocess.run(BRINGUP + ['--mode', 'lockstep', '--controller', 'cnf',
                                     '--duration', '3', '--config',
                                     str(config), '--json', str(path), '--no-bag',
                                     '--out', str(tmp_path / 'out')],
                          env=ros_env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (entry,) = json.loads(path.read_text())['runs']
    cfg = make_config({'simulation.divergence_position': 0.5})
    offline = simulate(cfg, 'cnf', duration=3.0)
    assert offline.status == entry['status'] == 'diverged'
    assert entry['diverged_at'] == pytest.approx(offline.diverged_at, abs=1e-9)
    assert '|q| > 0.5 rad' in entry['reason']
    assert entry['metrics']['samples'] == len(offline.series)


def _children(pid):
    """Return the pids whose parent is ``pid``."""
    found = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stream:
                fields = stream.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(entry))
    return found


def _alive(pid):
    try:
        with open(f'/proc/{pid}/stat') as stream:
            return stream.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def _start_bringup(spawn, ros_env, out):
    # records a bag too (the default), so the recorder must stop cleanly as well
    proc = spawn(BRINGUP + ['--mode', 'lockstep', '--controller', 'cnf', '--duration', '20',
                            '--out', str(out)], ros_env)
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 4 or 't = ' not in spawn.read_log(proc):
        assert proc.poll() is None, spawn.read_log(proc)
        assert time.monotonic() < deadline, spawn.read_log(proc)
        time.sleep(0.1)
    time.sleep(2.0)
    return proc, _children(proc.pid)


def test_ctrl_c_stops_every_node_and_leaves_no_orphan(ros_env, spawn, tmp_path):
    proc, children = _start_bringup(spawn, ros_env, tmp_path)
    os.kill(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=30) == 130, spawn.read_log(proc)
    assert not [pid for pid in children if _alive(pid)]
    log = spawn.read_log(proc)
    assert 'interrupted; nodes stopped' in log and 'Traceback' not in log
    assert 'killed' not in log, log


def test_a_node_that_dies_fails_the_run(ros_env, spawn, tmp_path):
    proc, children = _start_bringup(spawn, ros_env, tmp_path)
    names = {pid: open(f'/proc/{pid}/cmdline').read() for pid in children}
    (controller,) = [pid for pid, cmd in names.items() if 'controller_node' in cmd]
    os.kill(controller, signal.SIGKILL)
    assert proc.wait(timeout=30) == 1, spawn.read_log(proc)
    assert 'cnf_controller exited with status -9' in spawn.read_log(proc)
    assert not [pid for pid in children if _alive(pid)]
