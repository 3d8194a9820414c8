"""What cnf_controller does between messages, without ROS: safety.guarded_controller."""

import math
import os

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController, THROTTLE_REJECTED
from cnf_fuzzy_ros.wire.topic_contract import internals_fields, INTERNALS_INDEX, JOINT_STATES
import numpy as np
import pytest

MS = 1_000_000   # [ns]
JOINTS = ['joint1', 'joint2']
TIMEOUT = 0.05   # the schema's watchdog.timeout, set explicitly here


def make(mode, active=True, **overrides):
    """Return (core, the report lines) for ``mode`` and schema overrides, activated."""
    lines = []
    # no activation blend unless a test asks for one (test_lifecycle_outputs tests it)
    overrides.setdefault('watchdog.resume_ramp_time', 0.0)
    cfg = make_config({'simulation.mode': mode, 'watchdog.timeout': TIMEOUT,
                       'control.controller': 'cnf_af2', **overrides})
    core = GuardedController(cfg, lambda level, text, throttle=None:
                             lines.append((level, text, throttle)))
    if active:
        core.activate()   # the lifecycle's activate, as the node's spawner asks
    return core, lines


def feed(core, k, now, q=(0.3, 0.2), reference=True):
    """One reference point and one joint state for t_k = k ms; return core.step(now)."""
    if reference:
        core.take_reference(JOINTS, [(k * MS, [0.0, 0.0], [], [])], now)
    core.take_state(divmod(k * MS, 1_000_000_000), JOINTS, list(q), [0.0, 0.0], now)
    return core.step(now)


def test_realtime_steps_then_sends_zero_effort_once_the_states_stop():
    core, lines = make('realtime')
    for k in range(5):
        command, internals = feed(core, k, now=k * 0.001)
        assert command != (0.0, 0.0)
    assert core.tick(0.004 + TIMEOUT / 2) is None          # fresh: the law drives
    assert core.tick(0.004 + 1.01 * TIMEOUT) == (0.0, 0.0)  # stale: zero effort
    assert core.counters['safe_outputs'] == 1 and core.watchdog.engagements == 1
    assert any(level == 'error' and 'publishing zero effort' in text
               for level, text, _ in lines)


def test_gravity_hold_is_the_model_gravity_at_the_last_good_q():
    core, _ = make('realtime', **{'watchdog.safe_output': 'gravity'})
    feed(core, 0, now=0.0, q=(0.4, -0.1))
    expected = TrackingController('cnf_af2').gravity_hold((0.4, -0.1))
    assert np.allclose(core.tick(1.0), expected)


def test_lockstep_waits_for_the_reference_and_the_watchdog_only_reports():
    core, lines = make('lockstep')
    assert feed(core, 0, now=0.0) is not None
    core.take_state((0, 1 * MS), JOINTS, [0.3, 0.2], [0.0, 0.0], 0.001)
    assert core.step(0.001) is None                      # the point for 1 ms is not known
    core.take_reference(JOINTS, [(1 * MS, [0.0, 0.0], [], [])], 0.001)
    assert core.step(0.001) is not None
    assert core.tick(10.0) is None                       # stale, but lockstep: no output
    assert core.watchdog.mode == 'engaged' and core.counters['safe_outputs'] == 0
    assert any('lockstep: output unchanged' in text for _, text, _ in lines)


def test_realtime_without_any_reference_computes_no_command():
    core, _ = make('realtime')
    # the law computes nothing; the state is answered with the safe output (zero here)
    assert feed(core, 0, now=0.0, reference=False) == ((0.0, 0.0), None)
    assert core.rejections[('/joint_reference', 'no_reference')] == 1
    assert core.counters['steps'] == 0 and core.counters['safe_outputs'] == 1


def test_dt_of_the_internals_is_the_stamp_difference():
    core, _ = make('realtime')
    feed(core, 0, now=0.0)
    _, row = feed(core, 3, now=0.001)   # two states lost: 3 ms
    assert row[INTERNALS_INDEX['dt']] == pytest.approx(0.003)
    _, row = feed(core, 4, now=0.002)
    assert row[INTERNALS_INDEX['dt']] == pytest.approx(0.001)


def test_theta_is_held_while_the_output_blends_back():
    core, lines = make('realtime', **{'watchdog.resume_ramp_time': 0.2})
    for k in range(20):
        feed(core, k, now=k * 0.001)
    assert core.tick(1.0) == (0.0, 0.0)                 # engaged
    theta = core.controller.theta.copy()
    command, _ = feed(core, 1000, now=1.05)             # fresh again: resuming
    assert core.watchdog.mode == 'resuming'
    assert np.array_equal(core.controller.theta, theta)
    # the blend starts at the last safe output (zero): a small fraction of the law's torque
    law = TrackingController('cnf_af2')
    law.theta = theta
    tau = law.step((0.3, 0.2), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0)
    assert all(abs(c) <= abs(t) + 1e-12 for c, t in zip(command, tau))
    assert any('watchdog released' in text for _, text, _ in lines)


def test_a_restarted_driver_after_a_gap_starts_a_new_timeline():
    core, lines = make('realtime')
    feed(core, 5000, now=0.0)
    assert core.tick(1.0) == (0.0, 0.0)                 # the driver went quiet
    # older stamps: a restart; the points of the old timeline (and any that came just
    # before the first new state) are dropped, the next pair is stepped
    assert feed(core, 1, now=1.1) == ((0.0, 0.0), None)   # the safe output, no law
    assert core.counters['timeline_restarts'] == 1 and len(core.references) == 0
    assert feed(core, 2, now=1.101) is not None
    assert any(level == 'warn' and 'restarted' in text for level, text, _ in lines)


def test_a_missing_joint_is_an_error_line_and_a_superseded_state_a_warning():
    core, lines = make('lockstep')
    core.take_state((0, 0), ['joint1'], [0.0], [0.0], 0.0)
    assert lines[-1][0] == 'error' and lines[-1][2] == THROTTLE_REJECTED
    assert "'joint2'" in lines[-1][1]
    core.take_state((0, 1), JOINTS, [0.0, 0.0], [0.0, 0.0], 0.0)
    core.take_state((0, 2), JOINTS, [0.0, 0.0], [0.0, 0.0], 0.0)   # no reference came
    assert lines[-1][0] == 'warn' and 'superseded' in lines[-1][1]
    assert core.rejections.total() == 2
    assert core.rejections[(JOINT_STATES, 'missing_joint')] == 1


def test_runtime_change_keeps_theta_and_takes_the_new_limits():
    core, _ = make('realtime')
    for k in range(50):
        feed(core, k, now=k * 0.001)
    theta = core.controller.theta.copy()
    assert np.linalg.norm(theta) != pytest.approx(math.sqrt(20.0))   # it learnt
    core.configure(make_config({'simulation.mode': 'realtime', 'watchdog.timeout': TIMEOUT,
                                'control.controller': 'cnf_af2',
                                'control.torque_limit': [0.01, 0.01]}))
    assert np.array_equal(core.controller.theta, theta)
    command, _ = feed(core, 50, now=0.05)
    assert max(abs(c) for c in command) <= 0.01


def test_theta_file_round_trip_and_an_unusable_file_names_the_parameter(tmp_path):
    path = tmp_path / 'theta.json'
    core, lines = make('realtime', **{'adaptive.theta_file': str(path)})
    assert 'starting from theta(0)' in lines[0][1]
    for k in range(30):
        feed(core, k, now=k * 0.001)
    assert core.save_theta() and core.counters['theta_saves'] == 1
    assert not core.save_theta(only_if_stepped=True)    # no step since
    again, lines = make('realtime', **{'adaptive.theta_file': str(path)})
    assert 'theta loaded' in lines[0][1]
    assert np.array_equal(again.controller.theta, core.controller.theta)
    path.write_text('{')
    with pytest.raises(ConfigError, match="'adaptive.theta_file'.*not valid JSON"):
        make('realtime', **{'adaptive.theta_file': str(path)})


# -- n joints: an arm from its URDF ----------------------------------------------------
UR5E = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots', 'ur5e.urdf')
UR5E_JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint']
UR5E_EFFORT = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)   # <limit effort> in the file
#: joint_state_broadcaster's own order, plus a gripper joint
BROADCAST = ['wrist_3_joint', 'gripper_joint', 'elbow_joint', 'shoulder_pan_joint',
             'wrist_1_joint', 'shoulder_lift_joint', 'wrist_2_joint']


def make_ur5e(**overrides):
    lines = []
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E, 'simulation.mode': 'realtime',
                       'watchdog.timeout': TIMEOUT, 'watchdog.resume_ramp_time': 0.0,
                       **overrides})
    core = GuardedController(cfg, lambda level, text, throttle=None:
                             lines.append((level, text, throttle)))
    core.activate()
    return core, lines


def feed_ur5e(core, k, now, q):
    """Send a reference (q_d = 0) and a broadcaster-ordered state (q by name) at k ms."""
    core.take_reference(UR5E_JOINTS, [(k * MS, [0.0] * 6, [], [])], now)
    core.take_state(divmod(k * MS, 1_000_000_000), BROADCAST,
                    [q.get(name, 9.0) for name in BROADCAST],
                    [0.0 if name in q else math.nan for name in BROADCAST], now)
    return core.step(now)


def test_a_urdf_arm_steps_by_name_and_its_safe_outputs_have_one_entry_per_joint():
    import pinocchio
    core, _ = make_ur5e(**{'watchdog.safe_output': 'gravity'})
    q = {name: 0.2 * (i + 1) for i, name in enumerate(UR5E_JOINTS)}
    command, row = feed_ur5e(core, 0, 0.0, q)
    assert len(command) == 6 and len(row) == len(internals_fields(6))
    assert all(abs(c) <= limit for c, limit in zip(command, UR5E_EFFORT))
    # gravity hold: G(q) of Pinocchio on the file itself, in URDF order, clamped
    model = pinocchio.buildModelFromUrdf(UR5E)
    gravity = pinocchio.computeGeneralizedGravity(
        model, model.createData(), np.array([q[name] for name in UR5E_JOINTS]))
    expected = [min(limit, max(-limit, g)) for g, limit in zip(gravity, UR5E_EFFORT)]
    assert np.allclose(core.tick(1.0), expected, rtol=1e-9, atol=1e-9)
    zero, _ = make_ur5e()
    feed_ur5e(zero, 0, 0.0, q)
    assert zero.tick(1.0) == (0.0,) * 6


def test_a_state_without_a_model_joint_is_refused_naming_it_and_the_model_joints():
    core, lines = make_ur5e()
    names = [name for name in BROADCAST if name != 'elbow_joint']
    core.take_state((0, 0), names, [0.0] * 6, [0.0] * 6, 0.0)
    assert core.rejections[(JOINT_STATES, 'missing_joint')] == 1
    level, text, _ = lines[-1]
    assert level == 'error' and "has no joint 'elbow_joint'" in text
    assert str(names) in text and f"the controller's joints are {UR5E_JOINTS}" in text


def test_configure_keeps_theta_when_it_fits_and_restarts_it_when_the_rules_change():
    core, lines = make_ur5e()
    q = dict.fromkeys(UR5E_JOINTS, 0.3)
    for k in range(30):
        feed_ur5e(core, k, k * 0.001, q)
    theta = core.controller.theta.copy()
    assert theta.shape == (5, 6) and not np.allclose(theta, core.controller.theta_initial)
    base = {'model.source': 'urdf', 'model.urdf': UR5E, 'simulation.mode': 'realtime',
            'watchdog.timeout': TIMEOUT}
    core.configure(make_config({**base, 'control.alpha': 4.0}))
    assert np.array_equal(core.controller.theta, theta)
    core.configure(make_config({**base, 'fuzzy.structure': 'per_joint'}))   # 25 rules
    assert core.controller.theta.shape == (25, 6)
    assert np.array_equal(core.controller.theta, core.controller.theta_initial)
    assert lines[-1][0] == 'warn' and 'starting from theta(0)' in lines[-1][1]
