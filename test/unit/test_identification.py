"""
cnf_fuzzy_identify (issue 20, item 3): the drive found from bags of a plant whose drive is known.

The bags are offline runs written by the package's own writer (test/support/
simulated_bag.py, bags.writer.BagWriter), with the excitation reference.  The truths
are the plants' own parameters, not the fit's: the project's RK4 plant with the paper's
friction F (uncertainty.viscous 15, uncertainty.coulomb 6, no disturbance; errata E2: F
opposes motion, so the drive's viscous and Coulomb terms are 15 and 6 and the armature
0) on the paper arm, whose closed form with the textbook G (model.gravity_first_angle q1,
errata E9) is what config/robots/paper_arm.urdf describes; the UR5e with the any-arm
friction (its values in the config); the MuJoCo plant with plant.armature.  The bad
inputs go through the command line: one stderr line, exit 2.
"""

import json
import math
import os
import re

from cnf_fuzzy_ros.apps import identify as cli
from cnf_fuzzy_ros.bags.run_writing import internals_rows
from cnf_fuzzy_ros.bags.writer import BagWriter, JOINTS_KEY
from cnf_fuzzy_ros.model import identification, identification_fit, identification_regressor
from cnf_fuzzy_ros.model import identification_signals
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.robot_model import load_config, make_config
from cnf_fuzzy_ros.model.urdf_model import UrdfArm
from cnf_fuzzy_ros.sim.simulation import simulate
from cnf_fuzzy_ros.wire import topic_contract
import numpy as np
import pytest
from simulated_bag import write_simulated_run

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAPER_URDF = os.path.join(ROOT, 'config', 'robots', 'paper_arm.urdf')
UR5E_URDF = os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf')
#: The paper arm's plant as its URDF describes it: the textbook G (E9), no disturbance.
PAPER_PLANT = {'model.gravity_first_angle': 'q1', 'uncertainty.disturbance_amplitude': 0.0}
EXCITATION = {'reference.mode': 'excitation'}
DURATION = 10.0      # one period of the default excitation (0.1 Hz)
#: [rad] the paper arm's link moments m1 r1 and m2 r2 (docs/robots.md's table)
PAPER_MOMENTS = {'joint1.mcx': -1.70716, 'joint2.mcx': 2 * 0.611621}
PAPER_A2 = 0.96      # M22 = a2 = I2 + m2 r2^2, link 2's inertia about its joint


def _bag(tmp_path_factory, name, overrides, controller='cnf_af2'):
    cfg = make_config(overrides)
    result = simulate(cfg, controller, duration=DURATION)
    assert result.status == 'ok'
    path = tmp_path_factory.mktemp('identification') / name
    write_simulated_run(path, cfg, result)
    return path, cfg, result


@pytest.fixture(scope='module')
def paper(tmp_path_factory):
    return _bag(tmp_path_factory, 'paper', dict(PAPER_PLANT, **EXCITATION))


@pytest.fixture(scope='module')
def ur5e(tmp_path_factory):
    return _bag(tmp_path_factory, 'ur5e', dict(EXCITATION, **{
        'model.source': 'urdf', 'model.urdf': UR5E_URDF,
        'uncertainty.disturbance_amplitude': 0.0}))


def _identify(tmp_path, bag, *options):
    out, report = tmp_path / 'drive.yaml', tmp_path / 'drive.json'
    code = cli.main([os.fspath(bag), '--out', os.fspath(out), '--json', os.fspath(report),
                     '--quiet', *options])
    assert code == 0
    with open(report, encoding='utf-8') as stream:
        return json.load(stream), out


def _refused(capsys, argv):
    code = cli.main([os.fspath(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('cnf_fuzzy_identify: error: '), err
    assert 'Traceback' not in err
    return lines[0]


def _smallest_inertia(cfg, q):
    """Return each joint's least M_ii [kg m^2] over the run (the plant's model)."""
    model = cfg.model
    return np.min([np.diag(model.inertia(row)) for row in q[::200]], axis=0)


def _assert_drive(report, viscous, coulomb, armature, inertia):
    """Within 10 % of the truth; the armature within 10 % plus 1 % of the joint's M_ii."""
    drive = report['drive']
    np.testing.assert_allclose(drive['viscous']['estimate'], viscous, rtol=0.1)
    np.testing.assert_allclose(drive['coulomb']['estimate'], coulomb, rtol=0.1)
    error = np.abs(np.array(drive['armature']['estimate']) - armature)
    assert (error <= 0.1 * np.asarray(armature) + 0.01 * inertia).all(), (error, inertia)
    for name in ('viscous', 'coulomb', 'armature'):
        assert all(s is not None and s >= 0 for s in drive[name]['std_error'])


def test_the_paper_urdf_gives_the_closed_form_arm_through_pinocchio():
    """Eq. (I1)'s rigid-body part: paper_arm.urdf through Pinocchio is Section 3.1's arm."""
    arm = UrdfArm(urdf_path=PAPER_URDF)
    closed = TwoLinkArm(gravity_first_angle='q1')
    rng = np.random.default_rng(3)
    q, qdot, qddot = (rng.uniform(-3, 3, (50, 2)) for _ in range(3))
    expected = np.array([closed.inertia(a) @ c + closed.coriolis(a, b) @ b + closed.gravity(a)
                         for a, b, c in zip(q, qdot, qddot)])
    regressor = identification_regressor.torque_regressor(arm, q, qdot, qddot)
    _, pi = identification_regressor.inertial_parameters(arm)
    np.testing.assert_allclose(regressor @ pi, expected, rtol=0, atol=1e-9)


def test_the_acceleration_is_the_kernel_mean_of_a_held_input():
    """Eq. (I2) on a double integrator driven by a held input: qddot_k = dt sum K_p u_(k+p)."""
    dt, width = 1e-3, 21
    rng = np.random.default_rng(0)
    u = rng.standard_normal((400, 2)) * 50      # chattering: a new value every period
    qdot = np.vstack([np.zeros((1, 2)), np.cumsum(u[:-1] * dt, axis=0)])
    q = np.vstack([np.zeros((1, 2)), np.cumsum(0.5 * (qdot[:-1] + qdot[1:]) * dt, axis=0)])
    torque, _, qddot, kernels, _ = identification_signals.filtered_signals(q, qdot, u, dt, width)
    assert len(kernels) == 1 and abs(kernels[0].sum() * dt - 1.0) < 1e-12
    inside = np.isfinite(qddot).all(axis=1) & np.isfinite(torque).all(axis=1)
    assert inside.sum() == 400 - 2 * (width // 2)
    np.testing.assert_allclose(qddot[inside], torque[inside], rtol=0, atol=1e-9)


def test_the_samples_near_a_reversal_or_at_low_speed_are_left_out():
    t = np.arange(0, 2.0, 1e-3)
    qdot = np.cos(2 * np.pi * t)[:, None]            # reversals at 0.25 s and 0.75 s ...
    kept = identification_signals.kept_samples(qdot, np.ones(len(t), dtype=bool), 10, 0.05)[:, 0]
    floor = 0.05 * np.percentile(np.abs(qdot), 99)
    slow_or_edge = np.zeros(len(t), dtype=bool)
    for k in range(len(t)):
        window = qdot[max(0, k - 10):k + 11, 0]
        slow_or_edge[k] = k < 10 or k > len(t) - 11 or (np.abs(window) < floor).any() \
            or len(set(np.sign(window))) > 1
    np.testing.assert_array_equal(kept, ~slow_or_edge)


def test_the_standard_errors_are_the_spread_of_the_estimates():
    """Eq. (I4) on a linear model with white noise: sigma^2 (A^T A)^-1 against 400 draws."""
    rng = np.random.default_rng(7)
    a = np.column_stack([rng.standard_normal(300), np.sin(np.arange(300) / 9.0),
                         np.ones(300)])
    truth = np.array([2.0, -1.0, 0.5])
    draws = [identification_fit.least_squares(a, a @ truth + 0.3 * rng.standard_normal(300))
             for _ in range(400)]
    spread = np.std([fit.estimate for fit in draws], axis=0)
    reported = np.mean([fit.std_error for fit in draws], axis=0)
    np.testing.assert_allclose(reported, spread, rtol=0.15)
    expected = 0.3 * np.sqrt(np.diag(np.linalg.inv(a.T @ a)))
    np.testing.assert_allclose(reported, expected, rtol=0.05)
    scaled = a / np.linalg.norm(a, axis=0)
    assert draws[0].condition == pytest.approx(np.linalg.cond(scaled), rel=1e-12)


def test_the_paper_arm_drive_is_found(paper, tmp_path):
    bag, cfg, result = paper
    report, out = _identify(tmp_path, bag)
    _assert_drive(report, 15.0, 6.0, 0.0, _smallest_inertia(cfg, result.series.q))
    assert report['torque_source'] == 'effort'
    # the excitation excites every joint: each condition number below the threshold
    assert all(j['condition_number'] < identification.DEFAULT_MAX_CONDITION
               for j in report['per_joint'])
    # the parameter file is one the controller takes, and holds what the report wrote
    values = load_config(os.fspath(out), overrides={'control.controller': 'cnf'})
    for name, entry in report['drive'].items():
        assert values[entry['parameter']] == pytest.approx(entry['written'], rel=1e-12)
        assert all(w == max(0.0, e) for w, e in zip(entry['written'], entry['estimate']))
    header = out.read_text().split('/**:')[0]
    assert 'cnf_fuzzy_identify' in header and os.fspath(bag) in header
    # the legend and each joint's line: 3 estimates with their errors, its cond number
    assert header.count('condition number') == 1 + 2 and header.count(' +- ') == 1 + 6


def test_the_ur5e_drive_is_found_alone_and_with_the_inertial_parameters(ur5e, tmp_path):
    bag, cfg, result = ur5e
    inertia = _smallest_inertia(cfg, result.series.q)
    viscous, coulomb = cfg['uncertainty.viscous'], cfg['uncertainty.coulomb']
    report, _ = _identify(tmp_path, bag, '--urdf', UR5E_URDF)
    _assert_drive(report, viscous, coulomb, 0.0, inertia)
    both, _ = _identify(tmp_path, bag, '--urdf', UR5E_URDF, '--inertial')
    _assert_drive(both, viscous, coulomb, 0.0, inertia)
    assert both['inertial']['condition_number'] < identification.DEFAULT_MAX_CONDITION
    # the base's rotation is the armature's column: link 1 is not identifiable at all
    unidentifiable = set(both['inertial']['unidentifiable'])
    assert {f'shoulder_pan_joint.{p}' for p in identification_regressor.INERTIAL} <= unidentifiable


def test_the_paper_arm_inertial_parameters_are_the_urdf_s(paper, tmp_path):
    bag, cfg, result = paper
    report, _ = _identify(tmp_path, bag, '--inertial')
    _assert_drive(report, 15.0, 6.0, 0.0, _smallest_inertia(cfg, result.series.q))
    found = {p['name']: p['estimate'] for p in report['inertial']['parameters']}
    for name, value in dict(PAPER_MOMENTS, **{'joint2.Iyy': PAPER_A2}).items():
        assert found[name] == pytest.approx(value, rel=0.01), name
    # link 1 turns about its joint only: its inertia there is the armature's column
    assert 'joint1.Iyy' in report['inertial']['unidentifiable']


def test_the_mujoco_armature_is_found(tmp_path_factory, tmp_path):
    pytest.importorskip('mujoco')
    armature = [0.05, 0.02]
    bag, cfg, result = _bag(tmp_path_factory, 'mujoco', dict(PAPER_PLANT, **EXCITATION, **{
        'plant.engine': 'mujoco', 'plant.armature': armature}))
    report, _ = _identify(tmp_path, bag)
    _assert_drive(report, 15.0, 6.0, armature, _smallest_inertia(cfg, result.series.q))


def _joint_state_bag(path, cfg, series, effort=False, commands=False, internals=False,
                     velocity=True):
    """Write a bag of the run's joint states and, if asked, its commands or internals."""
    bag = BagWriter(path)
    types = bag.typestore.types
    names, dt_ns = list(cfg['joints']), int(round(cfg.dt * 1e9))
    bag.add_topic(topic_contract.JOINT_STATES, topic_contract.TOPIC_TYPES[
        topic_contract.JOINT_STATES])
    if commands:
        bag.add_topic(topic_contract.EFFORT_COMMANDS, topic_contract.TOPIC_TYPES[
            topic_contract.EFFORT_COMMANDS])
    if internals:
        bag.add_topic(topic_contract.CONTROLLER_INTERNALS, topic_contract.TOPIC_TYPES[
            topic_contract.CONTROLLER_INTERNALS])
        rows = internals_rows(series, [k * dt_ns for k in range(len(series))], cfg.dt)
    bag.set_custom_data(JOINTS_KEY, ','.join(names))
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
    for k in range(len(series)):
        sec, nanosec = topic_contract.split_ns(k * dt_ns)
        head = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id='')
        applied = series.tau[k - 1] if k else np.zeros(len(names))
        state = types['sensor_msgs/msg/JointState'](
            header=head, name=names, position=series.q[k].copy(),
            velocity=series.qdot[k].copy() if velocity else np.zeros(0),
            effort=applied.copy() if effort else np.zeros(0))
        received = 10**18 + k * dt_ns
        bag.write(topic_contract.JOINT_STATES, received, bag.typestore.serialize_cdr(
            state, state.__msgtype__))
        if commands:    # answering the state 0.3 ms after it arrived
            command = types['std_msgs/msg/Float64MultiArray'](layout=layout,
                                                              data=series.tau[k].copy())
            bag.write(topic_contract.EFFORT_COMMANDS, received + 300_000,
                      bag.typestore.serialize_cdr(command, command.__msgtype__))
        if internals:
            row = types['std_msgs/msg/Float64MultiArray'](layout=layout, data=rows[k].copy())
            bag.write(topic_contract.CONTROLLER_INTERNALS, received + 300_000,
                      bag.typestore.serialize_cdr(row, row.__msgtype__))
    bag.close()
    return path


@pytest.mark.parametrize('source', ['commands', 'internals'])
def test_without_effort_the_commands_give_the_same_drive(paper, tmp_path, source):
    bag, cfg, result = paper
    from_effort, _ = _identify(tmp_path, bag)
    plain = _joint_state_bag(tmp_path / f'no_effort_{source}', cfg, result.series,
                             **{source: True})
    from_commands, _ = _identify(tmp_path, plain)
    assert from_commands['torque_source'] == source
    for name in ('armature', 'viscous', 'coulomb'):
        np.testing.assert_allclose(from_commands['drive'][name]['estimate'],
                                   from_effort['drive'][name]['estimate'], rtol=1e-9, atol=1e-12)


def test_positions_alone_still_give_the_friction(paper, tmp_path):
    """No velocity in the states: qdot from q, every term averaged twice (less exact)."""
    bag, cfg, result = paper
    positions = _joint_state_bag(tmp_path / 'positions', cfg, result.series, effort=True,
                                 velocity=False)
    report, _ = _identify(tmp_path, positions)
    drive = report['drive']
    np.testing.assert_allclose(drive['viscous']['estimate'], 15.0, rtol=0.1)
    np.testing.assert_allclose(drive['coulomb']['estimate'], 6.0, rtol=0.1)
    inertia = _smallest_inertia(cfg, result.series.q)
    assert (np.abs(drive['armature']['estimate']) <= 0.05 * inertia).all()


def test_the_paper_sine_is_rich_enough_for_the_drive(tmp_path_factory, tmp_path):
    """Found, not assumed: the paper's 1 rad/s sine excites 3 parameters per joint well."""
    bag, cfg, result = _bag(tmp_path_factory, 'sine', PAPER_PLANT)
    report, _ = _identify(tmp_path, bag)
    assert max(j['condition_number'] for j in report['per_joint']) < 10
    _assert_drive(report, 15.0, 6.0, 0.0, _smallest_inertia(cfg, result.series.q))


def test_a_bag_at_constant_velocity_is_refused_with_its_condition_number(
        tmp_path_factory, tmp_path, capsys):
    """Joint 1 at 0.5 rad/s throughout: its viscous and Coulomb terms are one column."""
    bag, _, _ = _bag(tmp_path_factory, 'constant_velocity', dict(PAPER_PLANT, **{
        'reference.amplitude': 1000.0, 'reference.frequency': 0.0005,
        'simulation.initial_velocity': [0.5, 0.5]}), controller='cnf')
    line = _refused(capsys, [bag, '--out', tmp_path / 'x.yaml'])
    found = re.search(r"joint 'joint1': the regressor's condition number (\S+) is above "
                      r'(\S+) ', line)
    assert found, line
    assert float(found.group(1)) > float(found.group(2)) == \
        identification.DEFAULT_MAX_CONDITION
    assert 'reference.mode: excitation' in line
    assert not (tmp_path / 'x.yaml').exists()


def test_a_bag_whose_joints_are_not_the_urdf_s_is_refused(ur5e, tmp_path, capsys):
    bag, _, _ = ur5e
    line = _refused(capsys, [bag, '--out', tmp_path / 'x.yaml'])    # the paper arm's URDF
    assert 'not the joints of the URDF' in line and "missing ['joint1', 'joint2']" in line
    assert 'shoulder_pan_joint' in line


def test_a_bag_with_no_effort_and_no_commands_is_refused(paper, tmp_path, capsys):
    _, cfg, result = paper
    bare = _joint_state_bag(tmp_path / 'bare', cfg, result.series)
    line = _refused(capsys, [bare, '--out', tmp_path / 'x.yaml'])
    assert 'no torque' in line and topic_contract.EFFORT_COMMANDS in line


def test_a_missing_bag_is_refused_in_one_line(tmp_path, capsys):
    line = _refused(capsys, [tmp_path / 'nowhere', '--out', tmp_path / 'x.yaml'])
    assert 'no such bag' in line


@pytest.mark.parametrize('option, words', [
    (['--max-condition', '0.5'], '--max-condition 0.5: must be >= 1'),
    (['--window', '0'], '--window 0: must be > 0'),
    (['--urdf', 'nowhere.urdf'], "'model.urdf' (nowhere.urdf): no such file"),
])
def test_bad_options_are_refused_in_one_line(paper, tmp_path, capsys, option, words):
    bag, _, _ = paper
    line = _refused(capsys, [bag, '--out', tmp_path / 'x.yaml', *option])
    assert words in line, line


def test_the_threshold_is_finite_and_the_paper_excitation_far_below_it(paper, tmp_path):
    bag, _, _ = paper
    report, _ = _identify(tmp_path, bag)
    assert math.isfinite(report['max_condition'])
    assert report['condition_number'] < report['max_condition'] / 10


@pytest.mark.parametrize('overrides', [{}, {'model.source': 'urdf', 'model.urdf': UR5E_URDF}])
def test_the_recording_file_gives_the_excitation_on_either_arm(overrides):
    path = os.path.join(ROOT, 'config', 'identification.yaml')
    cfg = load_config(path, overrides=overrides)
    assert cfg['reference.mode'] == 'excitation'
    assert cfg['model.gravity_first_angle'] == 'q1'     # the paper arm's URDF G (E9)


def test_a_garbled_bag_is_refused_in_one_line(paper, tmp_path, capsys):
    bag, _, _ = paper
    (mcap,) = [name for name in os.listdir(bag) if name.endswith('.mcap')]
    data = open(os.path.join(bag, mcap), 'rb').read()
    garbled = tmp_path / 'garbled.mcap'
    # zeros in the middle of the chunks: the records before them still read
    garbled.write_bytes(data[:len(data) // 3] + bytes(200) + data[len(data) // 3 + 200:])
    line = _refused(capsys, [garbled, '--out', tmp_path / 'x.yaml'])
    assert 'garbled.mcap is corrupt' in line, line
    assert not (tmp_path / 'x.yaml').exists()
