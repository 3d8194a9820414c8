"""
Fault injection over DDS: driver swap, disturbed inputs, restarts, garbage, torque limits.

The scenarios live in fault_scenarios.py (also a script that writes the README's table
and figures); each test here runs one of them on this run's own ROS domain, bounded in
time, and checks what the bag (or the in-process subscriber) received.  Every test also
checks every effort command it saw: one entry per joint, finite and within
control.torque_limit.

The clean loop, the driver swap and the garbage run also run on the UR5e from its URDF
(fault_scenarios.ARMS): the nodes take the URDF from /robot_description, the stand-in
driver broadcasts the URDF's joints in another order with extra joints padded with NaN.
The disturbed inputs and the restarts are the controller's input checks and state
handling, the same code for any n: they run on the paper arm only, to keep the suite
short on two cores.
"""

import functools
import json
import re

from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.sim.simulation import simulate
import fault_scenarios as fs
import numpy as np
import pytest

pytestmark = pytest.mark.ros

DURATION = 6.0   # [s] of realtime closed loop per tracking scenario


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp('faults')


@pytest.fixture(scope='module')
def results(workdir):
    """Results of the scenarios run so far in this module, saved as JSON at the end."""
    found = {}
    yield found
    table = fs.results_table(found)
    print('\n' + table)
    (workdir / 'results.json').write_text(json.dumps(fs.jsonable(found), indent=1,
                                                     default=str))
    (workdir / 'table.md').write_text(table + '\n')


def assert_commands_safe(result):
    """
    Every command: one finite entry per joint, within the torque limits.

    Only leading all-zero commands may have another size: the zero effort of a controller
    whose URDF has not come yet, sized to the joint states (fs.check_commands).
    """
    assert result['commands'] > result['zero_before_model']
    assert result['sizes'] == [len(result['torque_limit'])]
    assert result['non_finite'] == 0
    assert result['over_limit'] == 0
    assert all(peak <= limit for peak, limit in zip(result['max_abs_command'],
                                                    result['torque_limit']))


#: a run must make this fraction of its control steps; fs.RATE is chosen so that a loaded
#: two-core machine does (a loop that loses more is a failure, not a skip)
MIN_STEP_FRACTION = 0.6


def assert_kept_up(steps, seconds, what):
    """Assert that the loop made MIN_STEP_FRACTION of its steps in ``seconds``."""
    expected = int(round(seconds * fs.RATE))
    assert steps >= MIN_STEP_FRACTION * expected, (
        f'{what}: {steps} of {expected} control steps at {fs.RATE:g} Hz: the loop did not '
        'keep up (a machine this loaded fails the run; see fault_scenarios.RATE)')


def assert_tracks(result, reference=None, factor=1.6, slack=0.05, arm='paper'):
    """
    Bounded error (no divergence), the loop kept up, and RMS near the reference run's.

    The bound on joint 1 must fail an arm held at rest (RMS of q_d - q(0) over the
    window: 0.69 rad on the paper arm, 0.35 rad on the UR5e); the paper arm's joint 2
    tracks too loosely (0.41 rad offline) for such a bound.
    """
    rms = result['rms_error']
    assert result['steps'] > 0 and all(np.isfinite(rms)) and max(rms) < 5.0, rms
    assert_kept_up(result['steps'], DURATION, 'this run')
    assert max(rms) < 1.0, rms
    if reference is not None:
        assert_kept_up(reference['steps'], DURATION, 'the clean run')
        # The clean realtime run is one noisy sample of the loop (0.06-0.16 rad on joint 1
        # over runs here); a lucky one must not fail the others, so the comparison is
        # with the larger of it and the deterministic offline loop at the same rate.
        floor, at_rest = offline_rms(arm)
        bound = [factor * max(ref, low) + slack
                 for ref, low in zip(reference['rms_error'], floor)]
        assert bound[0] < at_rest[0], ('the bound would pass an arm at rest', bound, at_rest)
        assert all(got <= b for got, b in zip(rms, bound)), \
            (rms, bound, reference['rms_error'], floor)


@functools.lru_cache(maxsize=None)
def offline_rms(arm='paper'):
    """
    Return the RMS error of cnf_af2 offline at fs.RATE, and of an arm at rest.

    Both over the window the realtime runs use; at rest, e = q_d - q(0).
    """
    cfg = fs.ARMS[arm].cfg
    n = cfg.n_joints
    series = simulate(cfg, 'cnf_af2', fs.SETTLE_S + DURATION, 1.0 / fs.RATE).series
    keep = (series.t >= fs.SETTLE_S) & (series.t < fs.SETTLE_S + DURATION)
    at_rest = series.q_ref[keep] - np.asarray(cfg['simulation.initial_position'])
    return tuple(fs.rms(series.error[keep], n)), tuple(fs.rms(at_rest, n))


def test_the_tracking_bound_fails_an_arm_at_rest_on_both_arms():
    """The offline floor of assert_tracks is far below an arm that does not move."""
    assert make_config()['simulation.initial_position'] == [0.0, 0.0]
    for arm in fs.ARMS:
        floor, at_rest = offline_rms(arm)
        assert len(floor) == fs.ARMS[arm].n_joints
        assert 1.6 * floor[0] + 0.05 < at_rest[0], (arm, floor, at_rest)


@pytest.fixture(scope='module')
def clean_runs(ros_env, workdir, results, tmp_path_factory):
    """Return clean(arm): the clean run on that arm, run once per module."""
    from ros_isolation import ProcessSpawner

    def clean(arm):
        arm = fs.ARMS[arm]
        key = 'clean' + arm.suffix()
        if key not in results:
            spawn = ProcessSpawner(tmp_path_factory.mktemp('clean_logs'))
            try:
                results[key] = fs.run_clean(spawn, ros_env, workdir, DURATION, arm=arm)
            finally:
                spawn.close()
        return results[key]
    return clean


@pytest.fixture(scope='module')
def clean(clean_runs):
    return clean_runs('paper')


# One rerun, reported by pytest-rerunfailures (a colcon-core dependency): a realtime run
# on this shared two-core VM is one noisy sample.  A fresh-clone CI run at e0a383e lost the
# UR5e's (wrist 2 at 2.6 rad RMS: a late period under the stiff rho term of a light joint)
# and the restart scenario's (the restarted plant got no command in 30 s) once each; the
# same checks passed in the working tree's full run before it.  The failing sample is
# dropped, so a rerun runs the scenario again.
@pytest.mark.flaky(reruns=1)
@pytest.mark.parametrize('arm', list(fs.ARMS))
def test_clean_realtime_run_tracks(clean_runs, results, arm):
    result = clean_runs(arm)
    try:
        assert_commands_safe(result)
        assert_tracks(result, arm=arm)
        assert result['joints'] == list(fs.ARMS[arm].joints)
        # (the watchdog may engage on a scheduling hiccup of this two-core machine:
        # reported in the table, not a failure)
        assert 'Traceback' not in result['logs']['controller']
    except AssertionError:
        results.pop('clean' + fs.ARMS[arm].suffix(), None)
        raise


@pytest.mark.parametrize('arm', list(fs.ARMS))
def test_driver_standin_is_tracked_as_well_as_the_built_in_plant(clean_runs, ros_env, spawn,
                                                                 workdir, results, arm):
    reference = clean_runs(arm)
    driver = results['driver' + fs.ARMS[arm].suffix()] = fs.run_driver(
        spawn, ros_env, workdir, DURATION, fs.ARMS[arm])
    assert_commands_safe(driver)
    # On the UR5e the wall-clock reference meets the held arm at a random phase: a
    # transient up to the 0.5 rad amplitude, while plant_sim's run starts on q_d(0).
    # Measured here over 8 runs, joint 1: 0.027-0.075 rad (offline floor 0.028).
    assert_tracks(driver, reference, factor=1.6 if arm == 'paper' else 2.0, arm=arm)
    # the broadcaster-shaped states (other order, extra joints padded with NaN) were all
    # usable: nothing refused as non-finite or as lacking a joint
    assert not any(key.startswith('rejected /joint_states') and (
        'non_finite' in key or 'missing_joint' in key) for key in driver['rejected']), \
        driver['rejected']
    joints = list(fs.ARMS[arm].joints)
    order = fs.broadcast_order(joints)
    assert order != joints and set(order) > set(joints)
    assert f'broadcasting {order}' in driver['logs']['driver']
    assert f'joints {joints}' in driver['logs']['controller']
    assert 'Traceback' not in driver['logs']['controller']


@pytest.mark.parametrize('name', list(fs.DISTURBED))
def test_disturbed_inputs_keep_the_loop_stable(clean, ros_env, spawn, workdir, results, name):
    result = results[name] = fs.run_disturbed(spawn, ros_env, workdir, DURATION, name)
    assert_commands_safe(result)
    assert_tracks(result, clean)
    counts = result['relay_counts']
    assert counts and counts['received'] > 0.6 * DURATION * fs.RATE
    if name == 'drop10':
        assert 0.07 < counts['dropped'] / counts['received'] < 0.13
    if name == 'dup_reorder':
        assert counts['duplicated'] > 50 and counts['reordered'] > 50
        # duplicates and late (reordered) states are refused by their stamps
        rejected = result['rejected']
        assert rejected.get('rejected /joint_states duplicate', 0) > 0
        assert rejected.get('rejected /joint_states stamp_backwards', 0) > 0
    assert 'Traceback' not in result['logs']['controller']


@pytest.mark.flaky(reruns=1)      # see test_clean_realtime_run_tracks
def test_restarts_engage_and_release_the_watchdog_and_tracking_recovers(ros_env, spawn,
                                                                        workdir, results):
    r = results['restarts'] = fs.run_restarts(spawn, ros_env, workdir)
    assert_commands_safe(r)
    # plant killed: the watchdog engages within its timeout (plus a check period and
    # delivery), sends zero effort, and releases once the restarted plant publishes
    assert r['engaged_after_kill_s'] is not None and r['engaged_after_kill_s'] < 0.3
    # ... and releases once states and the reference flow again: a second or so after
    # the new plant process set t = 0 (the reference follows the plant's /clock)
    assert r['released_after_plant_up_s'] is not None
    assert 0.0 < r['released_after_plant_up_s'] < 3.0
    assert r['outage_commands'] > 0 and r['outage_commands_zero']
    # the controller restarted from the theta it saved (not from theta(0))
    loaded = re.search(r'theta loaded from .* \(norm ([0-9.e+]+)\)',
                       r['logs']['second_controller'])
    assert loaded, r['logs']['second_controller']
    assert float(loaded.group(1)) == pytest.approx(r['theta_norm_saved'], rel=1e-3)
    # its first step (theta after one update, with the error the outage left) is close
    assert abs(r['theta_norm_after_restart'] - r['theta_norm_saved']) < \
        0.15 * r['theta_norm_saved']
    assert abs(r['theta_norm_saved'] - r['theta0_norm']) > 1.0
    # controller killed: the plant's command timeout turns the torque off (instead of
    # holding the dead controller's last command), and the new controller's commands
    # are applied again
    plant_log = r['logs']['second_plant']
    assert 'applying zero effort until the next one' in plant_log, plant_log
    assert 'commands again at t =' in plant_log, plant_log
    # tracking recovers: over the last 2 s of the 5 s after each restart the error is
    # back within the band of a running loop (the restarted plant starts at rest, the
    # torque-off arm falls; each time the controller brings it back to the reference)
    for log in r['logs'].values():
        assert 'Traceback' not in log
    phases = r['rms_last_2s_of_each_phase']
    assert all(np.isfinite(phase).all() and max(phase) < 5.0 for phase in phases), phases
    for steps in r['steps_last_2s_of_each_phase']:
        assert_kept_up(steps, 2.0, 'the last 2 s of a restart phase')
    for phase in phases:
        assert max(phase) < 0.8, phases


@pytest.mark.parametrize('arm', list(fs.ARMS))
def test_garbage_inputs_never_give_a_bad_command(ros_env, spawn, workdir, results, arm):
    g = results['garbage' + fs.ARMS[arm].suffix()] = fs.run_garbage(
        spawn, ros_env, workdir, arm=fs.ARMS[arm])
    assert_commands_safe(g)
    assert g['exit_code'] == 0 and not g['traceback']
    # the shutdown deactivates: the safe output once (zero on the paper arm, G(q) on the
    # UR5e, which holds gravity), the last command, as its log line gives it
    found = re.search(r'deactivated: safe output \(([^)]*)\) sent once', g['deactivated_line'])
    assert found, g['deactivated_line']
    assert np.allclose(g['last_command'], [float(v) for v in found.group(1).split(',') if v])
    if arm == 'paper':
        assert g['last_command'] == [0.0] * fs.ARMS[arm].n_joints
    for key, sent in g['sent_garbage'].items():
        got = g['rejected'].get(f'rejected {key}', 0)
        assert 0 < got <= sent, (key, got, sent, g['rejected'])
    # the shutdown log reports the counts too
    assert 'rejected inputs:' in g['shutdown_line']
    assert 'non_finite=' in g['shutdown_line'] and 'reference_values=' in g['shutdown_line']


def test_every_command_of_every_fault_run_respects_the_torque_limits(results):
    """Summary over all the runs above (each test checked its own as well)."""
    assert results, 'no fault run happened'
    for name, result in results.items():
        assert_commands_safe(result)
