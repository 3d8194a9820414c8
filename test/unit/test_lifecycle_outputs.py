"""
What cnf_controller publishes in each lifecycle state, row by row, and non-finite values.

Every row of safety.lifecycle_outputs.OUTPUT_TABLE is put in place on a ROS-free
ControllerSession and its output compared with an oracle computed another way: the law
by a second TrackingController on the same inputs, G(q) by TrackingController.gravity_hold,
the blends by their formulas here.  docs/real_robot.md must hold the generated table.
"""

import math
import os

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.safety import lifecycle_outputs
from cnf_fuzzy_ros.safety.controller_session import ControllerSession
from cnf_fuzzy_ros.safety.lifecycle_outputs import output_rule, OUTPUT_TABLE
from cnf_fuzzy_ros.wire.joint_state_cdr import JointStateFields
import numpy as np
import pytest

MS = 1_000_000
JOINTS = ['joint1', 'joint2']
RAMP = 0.01      # [s] resume_ramp_time: 10 states of 1 ms
TIMEOUT = 0.05
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Parameters:
    """What ControllerSession.configure reads of ros.parameters.SchemaParameters."""

    def __init__(self, cfg):
        self.cfg = cfg

    def configure(self):
        return self.cfg


def q_at(k):
    return (0.3 + 0.01 * k, 0.2 - 0.005 * k)


def session(kind='gravity', configure=True, activate=True):
    cfg = make_config({'simulation.mode': 'realtime', 'control.controller': 'cnf_af2',
                       'watchdog.timeout': TIMEOUT, 'watchdog.resume_ramp_time': RAMP,
                       'watchdog.safe_output': kind})
    lines = []
    s = ControllerSession(cfg, lambda level, text, throttle=None: lines.append((level, text)))
    if configure:
        assert s.configure(Parameters(cfg)) == ''
    if activate:
        s.activate()
    return s, lines


def state(k):
    sec, nanosec = divmod(k * MS, 1_000_000_000)
    return JointStateFields(sec, nanosec, list(JOINTS), list(q_at(k)), [0.1, -0.1], [])


def feed(s, k, now, reference=True):
    if reference:
        s.core.take_reference(JOINTS, [(k * MS, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])], now)
    s.take_state(state(k), now)
    return s.step(now)


def rule_key(row):
    return row[:5]


def gravity(k):
    return TrackingController('cnf_af2').gravity_hold(q_at(k))


def check_unconfigured():
    s, _ = session(configure=False, activate=False)
    assert not s.take_state(state(0), 0.0) and s.tick(1.0) is None
    assert s.model_counts['states_without_model'] == 1
    return output_rule(s.lifecycle, '-', s.core is not None, True, False)


def check_inactive():
    s, _ = session(activate=False)
    assert feed(s, 0, 0.0) is None and s.tick(1.0) is None
    return s.core.state_rule()


def check_waiting_without_state():
    s, _ = session()
    assert s.tick(1.0) is None     # no q: nothing
    return s.core.state_rule()


def check_waiting_with_state():
    s, _ = session()
    command, internals = feed(s, 0, 0.0, reference=False)
    assert np.allclose(command, gravity(0)) and internals is None
    return s.core.state_rule()


def run_start(s, oracle, ticks):
    """Feed ``ticks`` states from k = 0; check each against the blend of the oracle's law."""
    for k in range(ticks):
        s_k = min(1.0, k * MS * 1e-9 / RAMP)
        blending = s_k < 1.0
        law = oracle.step(q_at(k), (0.1, -0.1), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                          0.0 if blending else 0.001)
        expected = [(1.0 - s_k) * g + s_k * t for g, t in zip(gravity(k), law)]
        command, _ = feed(s, k, k * 1e-3)
        assert np.allclose(command, expected, rtol=1e-12, atol=1e-12), (k, command, expected)


def check_starting():
    s, _ = session()
    run_start(s, TrackingController('cnf_af2'), 5)
    return s.core.state_rule()


def check_active():
    s, _ = session()
    run_start(s, TrackingController('cnf_af2'), 14)   # the ramp ends at k = 10
    return s.core.state_rule()


def engaged():
    s, _ = session()
    run_start(s, TrackingController('cnf_af2'), 14)
    command = s.tick(0.013 + 2 * TIMEOUT)            # the states stopped
    assert np.allclose(command, gravity(13))
    return s


def check_engaged():
    return engaged().core.state_rule()


def check_resuming():
    s = engaged()
    now = 0.2
    oracle = TrackingController('cnf_af2')
    oracle.theta = s.core.controller.theta
    release_from = s.core.last_command
    s.core.take_reference(JOINTS, [(20 * MS, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])], now)
    s.take_state(state(20), now)
    command, _ = s.step(now)   # released at this now: frac 0, the last safe output
    law = oracle.step(q_at(20), (0.1, -0.1), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0)
    assert np.allclose(command, release_from)
    s.core.take_reference(JOINTS, [(21 * MS, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])], now)
    s.take_state(state(21), now + RAMP / 2)
    command, _ = s.step(now + RAMP / 2)
    law = oracle.step(q_at(21), (0.1, -0.1), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0)
    assert np.allclose(command, [a + 0.5 * (b - a) for a, b in zip(release_from, law)])
    return s.core.state_rule()


def check_reference_dropped():
    s, _ = session()
    run_start(s, TrackingController('cnf_af2'), 14)
    s.core.references.clear()     # as at a restarted state timeline
    command, internals = feed(s, 14, 0.014, reference=False)
    assert np.allclose(command, gravity(14)) and internals is None
    assert s.tick(0.014) is None  # the states are fresh: each one is answered
    return s.core.state_rule()


def check_finalized():
    s, _ = session()
    s.deactivate()
    s.shutdown()
    assert s.tick(1.0) is None or s.lifecycle == 'finalized'
    return output_rule(s.lifecycle, '-', True, True, True)


CHECKS = (check_unconfigured, check_inactive, check_waiting_without_state,
          check_waiting_with_state, check_starting, check_active, check_engaged,
          check_resuming, check_reference_dropped, check_finalized)


@pytest.mark.parametrize('check', CHECKS, ids=lambda c: c.__name__)
def test_each_check_lands_on_its_row(check):
    assert check() in OUTPUT_TABLE


def test_every_row_of_the_table_is_checked():
    assert sorted(map(rule_key, (check() for check in CHECKS))) == \
        sorted(map(rule_key, OUTPUT_TABLE))


def test_deactivate_gives_the_safe_output_once_then_nothing():
    s, _ = session()
    run_start(s, TrackingController('cnf_af2'), 3)
    assert np.allclose(s.deactivate(), gravity(2))
    assert feed(s, 3, 0.003) is None and s.tick(1.0) is None
    zero, _ = session(kind='zero')
    assert zero.deactivate() == (0.0, 0.0)


def test_the_doc_holds_the_generated_table():
    # report.generated_docs renders it there (test_generated_docs compares every block)
    with open(os.path.join(REPO, 'docs', 'real_robot.md'), encoding='utf-8') as stream:
        assert lifecycle_outputs.table_markdown() in stream.read()


def test_an_infinite_torque_of_the_fast_path_is_not_clamped_to_the_limit():
    # C(q, qdot) qdot overflows: before, the kernel clamped +-inf to +-limit
    controller = TrackingController('cnf_af2')
    with pytest.raises(FloatingPointError):
        controller.step((0.3, 0.2), (1e200, 1e200), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.001)


@pytest.mark.parametrize('bad', [math.inf, -math.inf, math.nan])
def test_non_finite_torques_and_safe_outputs_give_finite_counted_commands_every_period(bad):
    s, lines = session()
    run_start(s, TrackingController('cnf_af2'), 12)
    core = s.core
    law = core.controller.step
    core.controller.step = lambda *args: (bad, 1.0)           # the law's torque
    for k in range(12, 15):
        command, internals = feed(s, k, k * 1e-3)
        assert np.allclose(command, gravity(k)) and internals is None
    assert core.counters['non_finite_torque'] == 3
    core.controller.model.gravity = lambda q: (bad, 0.0)      # and the safe output too
    for k in range(15, 18):
        command, _ = feed(s, k, k * 1e-3)
        assert command == (0.0, 0.0)
    assert core.counters['non_finite_safe_output'] == 3
    assert core.counters['non_finite_torque'] == 6
    assert any(level == 'error' and 'not finite' in text for level, text in lines)
    core.controller.step = law                               # the law again: law torque
    command = s.tick(0.017 + 2 * TIMEOUT)                     # stale: the (zero) safe output
    assert command == (0.0, 0.0) and all(map(math.isfinite, command))


def test_every_situation_of_a_managed_controller_has_a_row():
    """A configured controller has a model, an unconfigured one none; the rest is free."""
    import itertools
    for state, mode, has_state, has_reference in itertools.product(
            lifecycle_outputs.STATES, lifecycle_outputs.MODES, (True, False), (True, False)):
        has_model = state in ('inactive', 'active')
        assert output_rule(state, mode, has_model, has_state, has_reference) in OUTPUT_TABLE
