"""cnf_controller's state between messages, without ROS: safety.controller_session."""

import os

from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.safety.controller_session import ControllerSession
from cnf_fuzzy_ros.safety.watchdog import ERROR, OK, WARN
from cnf_fuzzy_ros.wire.joint_state_cdr import JointStateFields
from cnf_fuzzy_ros.wire.topic_contract import JOINT_REFERENCE, JOINT_STATES
import pytest

MS = 1_000_000   # [ns]
JOINTS = ['joint1', 'joint2']
UR5E = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots', 'ur5e.urdf')
UR5E_JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint']


def session_for(values, joints=None):
    """Return (session, report lines, on_change calls) for the parameter ``values``."""
    lines, changes = [], []
    session = ControllerSession(values, lambda level, text, throttle=None:
                                lines.append((level, text)), lambda: changes.append(1),
                                lambda: joints)
    return session, lines, changes


class Parameters:
    """What ControllerSession.configure reads of ros.parameters.SchemaParameters."""

    def __init__(self, cfg):
        self.cfg = cfg

    def configure(self):
        if isinstance(self.cfg, ConfigError):
            raise self.cfg
        return self.cfg


def started(mode='realtime', **overrides):
    """Return a configured and activated session (no activation blend: ramp 0)."""
    cfg = make_config({'simulation.mode': mode, 'control.controller': 'cnf_af2',
                       'watchdog.resume_ramp_time': 0.0, **overrides})
    session, lines, changes = session_for(cfg)
    assert session.configure(Parameters(cfg)) == ''
    session.activate()
    return session, lines, changes


def state(k, names=JOINTS, q=(0.3, 0.2)):
    sec, nanosec = divmod(k * MS, 1_000_000_000)
    return JointStateFields(sec, nanosec, list(names), list(q), [0.0] * len(q), [])


def step_at(session, k):
    session.core.take_reference(JOINTS, [(k * MS, [0.0, 0.0], [], [])], k * 1e-3)
    assert session.take_state(state(k), k * 1e-3)
    return session.step(k * 1e-3)


def test_unconfigured_publishes_nothing_and_configure_refuses_with_the_reason():
    values = make_config({})
    session, lines, changes = session_for(values)
    assert session.lifecycle == 'unconfigured' and session.tick(0.0) is None
    assert not session.take_state(state(0, names=['a', 'b', 'c'], q=(0, 0, 0)), 0.0)
    assert session.tick(0.0) is None                     # no model: nothing, whatever came
    assert session.model_counts['states_without_model'] == 1
    session.no_model(ConfigError(['robot_description: no URDF yet']))
    session.no_model(ConfigError(['robot_description: no URDF yet']))
    assert [level for level, _ in lines] == ['error']     # reported once, when it changes
    assert len(changes) == 2                              # diagnostics each time
    (level, name, message, _, pairs), = session.statuses(0.0, 'cnf_controller')
    assert level == ERROR and name == 'cnf_controller: model'
    assert message == ('unconfigured, no model, nothing published: robot_description: no '
                       'URDF yet')
    assert dict(pairs)['states_without_model'] == '1'
    assert dict(pairs)['lifecycle_state'] == 'unconfigured'
    assert session.reset_adaptation() == (False, 'no valid model yet: robot_description: '
                                                 'no URDF yet')
    refusal = ConfigError(["parameter 'adaptive.theta_file' = x.json: not valid JSON"])
    assert session.configure(Parameters(refusal)) == (
        "configure refused: parameter 'adaptive.theta_file' = x.json: not valid JSON")
    assert session.lifecycle == 'unconfigured'
    assert session.configure(Parameters(values)) == '' and session.lifecycle == 'inactive'
    assert session.configure(Parameters(values)).startswith('configure refused: the '
                                                            'controller is inactive')
    assert session.shutdown().startswith('shutdown: ') and session.lifecycle == 'finalized'


def test_realtime_internals_go_out_for_the_states_with_k_mod_decimation_zero():
    session, _, _ = started(**{'simulation.realtime_diagnostics_decimation': 4})
    with_internals = [k for k in range(12) if step_at(session, k)[1] is not None]
    assert with_internals == [0, 4, 8]   # k = stamp / period, the plant's rule
    lockstep, _, _ = started('lockstep', **{'simulation.realtime_diagnostics_decimation': 4})
    assert all(step_at(lockstep, k)[1] is not None for k in range(5))   # every step
    never, _, _ = started(**{'simulation.realtime_diagnostics_decimation': 0})
    assert all(step_at(never, k)[1] is None for k in range(5))


def test_the_timer_periods_are_a_tenth_of_the_rate_and_at_most_half_the_timeout():
    values = make_config({'watchdog.timeout': 0.05, 'simulation.control_rate': 1000.0})
    assert ControllerSession.timer_periods(values) == (0.01, 0.0)   # no theta file: no saves
    values = make_config({'watchdog.timeout': 0.01, 'adaptive.save_period': 2.0,
                          'adaptive.theta_file': '/tmp/theta.json'})
    assert ControllerSession.timer_periods(values) == (0.005, 2.0)


def test_a_refused_model_change_is_counted_and_reported_as_warn_until_a_new_urdf():
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E})
    session, lines, changes = session_for(cfg)
    session.start(cfg)
    subset = make_config({'model.source': 'urdf', 'model.urdf': UR5E,
                          'joints': UR5E_JOINTS[:3]})
    with pytest.raises(ValueError, match='the joints would change'):
        session.reconfigure(subset)
    assert session.refuse_parameters(['joints'], 'the joints would change') is True
    assert session.refuse_parameters(['control.alpha'], 'below 0') is False
    assert session.model_counts['model_changes_refused'] == 1
    (_, watchdog, *_), (level, model, message, hardware, _) = session.statuses(0.0, 'c')
    assert (watchdog, model, level) == ('c: input watchdog', 'c: model', WARN)
    assert message.startswith('change of parameter joints refused') and \
        hardware == ','.join(UR5E_JOINTS)
    with open(UR5E, encoding='utf-8') as stream:
        text = stream.read()
    same = make_config({'model.source': 'urdf', 'robot_description': text + '\n'})
    assert session.reconfigure(same) is True          # a new URDF, the same joints
    assert session.model_counts['model_rebuilds'] == 1
    assert session.statuses(0.0, 'c')[1][0] == OK
    assert any('model rebuilt, theta kept' in text for _, text in lines) and changes


class FakeParameters:
    """The part of ros.parameters.SchemaParameters that take_description uses."""

    def __init__(self, session, parameter_urdf=''):
        self.session = session
        self.values = {'robot_description': parameter_urdf}
        self.topic_description = None
        self.configured = []

    def configure(self, robot_description, apply):
        self.configured.append(robot_description)
        cfg = make_config({'model.source': 'urdf', 'robot_description': robot_description})
        self.topic_description = robot_description
        if self.session.core is None:
            self.session.start(cfg)
        else:
            self.session.reconfigure(cfg)


def test_a_urdf_from_the_topic_starts_the_core_and_a_bad_one_is_a_refused_change():
    session, lines, _ = session_for(make_config({}))
    parameters = FakeParameters(session)
    session.take_description('<robot name="x"/>', parameters)
    assert session.core is None and 'no valid model' in lines[-1][1]
    with open(UR5E, encoding='utf-8') as stream:
        text = stream.read()
    session.take_description(text, parameters)
    assert session.core is not None and session.core.joints == UR5E_JOINTS
    session.take_description(text, parameters)       # the same text again: ignored
    assert parameters.configured == ['<robot name="x"/>', text]
    session.take_description('<robot name="x"/>', parameters)
    assert session.model_counts['model_changes_refused'] == 1
    assert session.model_warning.startswith('URDF from the robot_description topic refused')
    given = FakeParameters(session, parameter_urdf=text)
    session.take_description('<robot name="y"/>', given)
    assert given.configured == [] and 'parameter gives the URDF' in lines[-1][1]


def test_a_malformed_message_is_counted_as_the_core_counts_rejections():
    session, _, _ = session_for(make_config({}))
    session.malformed(JOINT_STATES, 'short')
    session.malformed(JOINT_REFERENCE, 'short')         # no core: nothing to count it on
    assert session.model_counts['states_without_model'] == 1
    session, _, _ = started()
    session.malformed(JOINT_REFERENCE, 'short')
    assert session.core.rejections[(JOINT_REFERENCE, 'malformed')] == 1


# -- the torque limit only goes down at run time (issue 21, item 3) ------------------------
def test_raised_torque_limits_names_each_joint_that_would_rise():
    from cnf_fuzzy_ros.safety.controller_session import raised_torque_limits
    assert raised_torque_limits(JOINTS, (100.0, 50.0), [100.0, 50.0]) == ''   # the same
    assert raised_torque_limits(JOINTS, (100.0, 50.0), [60.0, 10.0]) == ''    # lower
    reason = raised_torque_limits(JOINTS, (100.0, 50.0), [60.0, 50.5])
    assert "parameter 'control.torque_limit'" in reason and "'joint2' 50 -> 50.5 N*m" in reason
    assert 'joint1' not in reason
    assert 'rule: at run time the torque limit may only be lowered or stay the same' in reason


def test_a_runtime_raise_of_the_torque_limit_is_refused_and_a_lowering_clamps_the_next_step():
    session, lines, _ = started(**{'control.torque_limit': [20.0, 10.0]})
    k = 0
    command, _ = step_at(session, k)
    # e = q = (0.3, 0.2) with the paper's gains: the law saturates both joints
    assert [abs(c) for c in command] == [20.0, 10.0]
    higher = make_config({'simulation.mode': 'realtime', 'control.controller': 'cnf_af2',
                          'control.torque_limit': [20.0, 10.5]})
    with pytest.raises(ValueError) as caught:
        session.reconfigure(higher)
    assert "'joint2' 10 -> 10.5 N*m" in str(caught.value)
    assert session.core.torque_limit == (20.0, 10.0)     # nothing changed
    k += 2
    command, _ = step_at(session, k)
    assert [abs(c) for c in command] == [20.0, 10.0]
    lower = make_config({'simulation.mode': 'realtime', 'control.controller': 'cnf_af2',
                         'control.torque_limit': [15.0, 4.0]})
    session.reconfigure(lower)
    k += 2
    command, _ = step_at(session, k)
    assert [abs(c) for c in command] == [15.0, 4.0]      # the very next command
