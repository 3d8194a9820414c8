"""
MuJoCo as the plant engine (sim/mujoco_plant.py, ``plant.engine: mujoco``).

The oracles are independent of the code under test: Pinocchio's crba and
nonLinearEffects on its own model of the same URDF, Section 3.1's M, C, G typed from
the paper, the project's RK4 plant (sim/plant.py, another integrator of Eq. (1)),
the drive laws written out here (-c qdot, M + armature on the diagonal) and MuJoCo's
own mj_step.  The 20 s closed-loop runs (one per arm) use cnf with rho = 0, no F, no
drive and an initial error, so both plants integrate a smooth, moving trajectory.
"""

import math
import os
import sys

from cnf_fuzzy_ros.apps.simulate import main as simulate_main
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim import batch_simulation
from cnf_fuzzy_ros.sim.mujoco_plant import MujocoPlant, plant_for
from cnf_fuzzy_ros.sim.plant import ArmPlant, Diverged
from cnf_fuzzy_ros.sim.simulation import simulate
import mujoco
import numpy as np
import pinocchio
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UR5E = os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf')
PAPER_ARM = os.path.join(ROOT, 'config', 'robots', 'paper_arm.urdf')
NO_F = {'uncertainty.viscous': 0.0, 'uncertainty.coulomb': 0.0,
        'uncertainty.disturbance_amplitude': 0.0}


def config(urdf=UR5E, **overrides):
    values = {'plant.engine': 'mujoco'}
    if urdf is not None:
        values.update({'model.source': 'urdf', 'model.urdf': urdf})
    values.update({name.replace('__', '.'): value for name, value in overrides.items()})
    return make_config(values)


def mujoco_plant(cfg, log=None, record=False, model_error=None):
    uncertainty = FrictionDisturbance.from_config(cfg, cfg.n_joints)
    return MujocoPlant.from_config(cfg, cfg.model, uncertainty, model_error, log, record)


def pinocchio_terms(model, data, q, qdot):
    """Return M (crba's upper triangle mirrored) and the bias C qdot + G of Pinocchio."""
    configuration = []
    for joint, angle in zip(model.joints[1:], q):
        configuration += [math.cos(angle), math.sin(angle)] if joint.nq == 2 else [angle]
    configuration = np.array(configuration)
    inertia = np.triu(pinocchio.crba(model, data, configuration))
    inertia = inertia + np.triu(inertia, 1).T
    return inertia, pinocchio.nonLinearEffects(model, data, configuration, np.asarray(qdot))


def mujoco_terms(plant, q, qdot):
    """Return MuJoCo's M (mj_fullM) and qfrc_bias at (q, qdot)."""
    m, d = plant.mj_model, plant.mj_data
    d.qpos[:], d.qvel[:] = q, qdot
    mujoco.mj_forward(m, d)
    inertia = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, inertia)
    return inertia, d.qfrc_bias.copy()


@pytest.mark.parametrize('urdf', [UR5E, PAPER_ARM], ids=['ur5e', 'paper_arm'])
def test_mass_matrix_and_bias_equal_pinocchio_at_200_random_states(urdf):
    plant = mujoco_plant(config(urdf))
    model = pinocchio.buildModelFromUrdf(urdf)
    data = model.createData()
    rng = np.random.default_rng(20)
    worst_m = worst_bias = 0.0
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, plant.n_joints)
        qdot = rng.uniform(-3.0, 3.0, plant.n_joints)
        m_mujoco, bias_mujoco = mujoco_terms(plant, q, qdot)
        m_pin, bias_pin = pinocchio_terms(model, data, q, qdot)
        worst_m = max(worst_m, np.abs(m_mujoco - m_pin).max())
        worst_bias = max(worst_bias, np.abs(bias_mujoco - bias_pin).max())
    assert worst_m <= 1e-9 and worst_bias <= 1e-9, (worst_m, worst_bias)


def test_the_paper_arm_urdf_is_section_3_1s_arm_with_g1_on_q1():
    plant = mujoco_plant(config(PAPER_ARM))
    rng = np.random.default_rng(31)
    for _ in range(50):
        q1, q2 = rng.uniform(-math.pi, math.pi, 2)
        w1, w2 = rng.uniform(-3.0, 3.0, 2)
        inertia, bias = mujoco_terms(plant, (q1, q2), (w1, w2))
        c2, s2 = math.cos(q2), math.sin(q2)
        typed_m = [[3.46 + 2.4 * c2, 0.96 + 1.2 * c2], [0.96 + 1.2 * c2, 0.96]]
        coriolis = [[-1.2 * s2 * w2, -1.2 * s2 * (w1 + w2)], [1.2 * s2 * w1, 0.0]]
        # errata E9: a URDF can only hold G1 = g1 cos q1 + g2 cos(q1 + q2)
        gravity = [2.5 * math.cos(q1) + 12.0 * math.cos(q1 + q2), 12.0 * math.cos(q1 + q2)]
        np.testing.assert_allclose(inertia, typed_m, rtol=0, atol=1e-9)
        np.testing.assert_allclose(bias, np.dot(coriolis, (w1, w2)) + gravity, rtol=0,
                                   atol=1e-9)


def closed_loop_pair(urdf, duration, **overrides):
    """Run cnf (rho = 0, no F, an initial error) on both engines; returns the results."""
    base = make_config({'model.source': 'urdf', 'model.urdf': urdf})
    start = [x + 0.2 for x in base['simulation.initial_position']]
    results = {}
    for engine in ('rk4', 'mujoco'):
        cfg = make_config(dict(NO_F, **{
            'model.source': 'urdf', 'model.urdf': urdf, 'plant.engine': engine,
            'control.rho_amplitude': 0.0, 'simulation.initial_position': start,
            'simulation.initial_velocity': 0.3},
            **({name.replace('__', '.'): value for name, value in overrides.items()}
               if engine == 'mujoco' else {})))
        results[engine] = simulate(cfg, 'cnf', duration)
    return results


@pytest.mark.parametrize('urdf', [UR5E, PAPER_ARM], ids=['ur5e', 'paper_arm'])
def test_mujoco_rk4_and_the_project_plant_agree_over_a_20_s_closed_loop(urdf):
    runs = closed_loop_pair(urdf, 20.0)
    ours, theirs = runs['rk4'].series, runs['mujoco'].series
    assert runs['rk4'].status == runs['mujoco'].status == 'ok'
    assert len(ours) == len(theirs) == 20000
    # a moving arm and a decaying error: the comparison is not of two resting arms
    assert np.ptp(ours.q, axis=0).min() > 0.3 and np.abs(ours.error[0]).min() > 0.19
    assert np.abs(ours.error[-1]).max() < 0.01
    assert np.abs(ours.q - theirs.q).max() <= 1e-8
    # no drive, no F, the nominal model MuJoCo's: the lumped uncertainty is 0
    assert np.abs(theirs.uncertainty).max() <= 1e-9


def test_the_20_s_comparison_sees_a_small_drive():
    # the oracle above can fail: 1e-3 kg m^2 of armature moves q by far more than 1e-8
    runs = closed_loop_pair(PAPER_ARM, 1.0, plant__armature=[1e-3, 0.0])
    assert np.abs(runs['rk4'].series.q - runs['mujoco'].series.q).max() > 1e-6


def test_the_lumped_uncertainty_is_f_with_no_drive():
    cfg = config(UR5E)       # the any-arm F: viscous, Coulomb and d(t) on every joint
    plant = mujoco_plant(cfg)
    friction = FrictionDisturbance.from_config(cfg, 6)
    rng = np.random.default_rng(4)
    for k in range(20):
        state = (*rng.uniform(-2.0, 2.0, 6), *rng.uniform(-2.0, 2.0, 6))
        plant.state, plant.time = state, 0.013 * k
        plant.step(rng.uniform(-20.0, 20.0, 6), 0.001)
        expected = friction.joint_torque(0.013 * k, state[:6], state[6:])
        np.testing.assert_allclose(plant.last_uncertainty(), expected, rtol=0, atol=1e-9)


def test_the_paper_scenario_runs_with_the_printed_gravity_and_f():
    cfg = config(None)       # model.source paper: G1 with cos q2 as printed (errata E9)
    plant = mujoco_plant(cfg)
    state, tau = (0.4, -0.9, 1.1, -0.6), (20.0, -7.0)
    plant.state = state
    plant.step(tau, 0.001)
    q1, q2, w1, w2 = state
    f = FrictionDisturbance.from_config(cfg, 2).torque(0.0, q1, q2, w1, w2)
    np.testing.assert_allclose(plant.last_uncertainty(), f, rtol=0, atol=1e-9)
    # MuJoCo's acceleration is Eq. (1) with the printed G, typed from the paper
    c2, s2 = math.cos(q2), math.sin(q2)
    m = np.array([[3.46 + 2.4 * c2, 0.96 + 1.2 * c2], [0.96 + 1.2 * c2, 0.96]])
    h = np.array([-1.2 * s2 * w2 * w1 - 1.2 * s2 * (w1 + w2) * w2
                  + 2.5 * c2 + 12.0 * math.cos(q1 + q2),
                  1.2 * s2 * w1 * w1 + 12.0 * math.cos(q1 + q2)])
    qddot = np.linalg.solve(m, np.add(tau, f) - h)
    np.testing.assert_allclose(plant._last[1], qddot, rtol=1e-12, atol=1e-9)
    result = simulate(cfg, 'cnf_af2', 1.0)
    assert result.status == 'ok' and np.abs(result.series.error[-1]).max() < 0.5


def test_a_paper_arm_the_urdf_does_not_hold_is_refused():
    with pytest.raises(ValueError, match="'model.inertia_a1' = 4: plant.engine mujoco builds"):
        mujoco_plant(config(None, model__inertia_a1=4.0))


def test_the_drive_damping_armature_and_friction_loss():
    urdf_damping = 0.7
    text = open(PAPER_ARM, encoding='utf-8').read().replace(
        '<limit effort="50" velocity="1000"/>',
        f'<limit effort="50" velocity="1000"/><dynamics damping="{urdf_damping}"/>')
    damping, armature = [1.5, 0.25], [0.02, 0.3]
    cfg = make_config(dict(NO_F, **{'model.source': 'urdf', 'robot_description': text,
                                    'plant.engine': 'mujoco', 'plant.damping': damping,
                                    'plant.armature': armature}))
    plant = mujoco_plant(cfg)
    state = (0.3, -1.1, 2.0, -1.5)
    inertia, _ = mujoco_terms(plant, state[:2], state[2:])
    bare = mujoco_plant(config(PAPER_ARM))
    inertia_bare, _ = mujoco_terms(bare, state[:2], state[2:])
    np.testing.assert_allclose(inertia - inertia_bare, np.diag(armature), rtol=0, atol=1e-12)
    plant.state = state
    plant.step((0.0, 0.0), 0.001)
    # F_lumped = M_nominal qddot + h - tau, with qddot = (M + A)^-1 (-c qdot - h)
    m_nominal = inertia_bare
    _, h = mujoco_terms(bare, state[:2], state[2:])
    c = np.array(damping) + [0.0, urdf_damping]
    qddot = np.linalg.solve(m_nominal + np.diag(armature), -c * state[2:] - h)
    np.testing.assert_allclose(plant.last_uncertainty(), m_nominal @ qddot + h, atol=1e-9)
    without_armature = mujoco_plant(make_config(dict(NO_F, **{
        'model.source': 'urdf', 'robot_description': text, 'plant.engine': 'mujoco',
        'plant.damping': damping})))
    without_armature.state = state
    without_armature.step((0.0, 0.0), 0.001)
    np.testing.assert_allclose(without_armature.last_uncertainty(), -c * state[2:], atol=1e-9)
    # dry friction beyond the gravity torque holds the UR5e up; MuJoCo's friction loss
    # is a soft constraint (default solimp 0.9): a tenth of the free acceleration remains
    held = mujoco_plant(config(UR5E, **NO_F, plant__friction_loss=400.0))
    free = mujoco_plant(config(UR5E, **NO_F))
    for plant in (held, free):
        plant.state = (0.0, -1.0, 0.5, 0.0, 0.0, 0.0) + (0.0,) * 6
        plant.step((0.0,) * 6, 0.001)
    ratio = np.linalg.norm(held._last[1]) / np.linalg.norm(free._last[1])
    assert 0.05 < ratio < 0.15, ratio


def test_joint_limits_when_asked_for():
    start = (0.0, -1.0, 3.0, 0.0, 0.0, 0.0) + (0.0, 0.0, 5.0, 0.0, 0.0, 0.0)
    elbow = {}
    for limits in (False, True):
        plant = mujoco_plant(config(UR5E, **NO_F, plant__joint_limits=limits))
        plant.state = start
        for _ in range(100):
            plant.step((0.0,) * 6, 0.001)
        elbow[limits] = plant.position[2]
    assert elbow[False] > math.pi + 0.2        # the URDF's elbow limit is pi
    assert elbow[True] < math.pi + 0.05


def test_self_collision_and_package_meshes(capsys):
    box = '<collision>%s<geometry><box size="0.1 0.1 0.1"/></geometry></collision>'
    mesh = '<collision><geometry><mesh filename="package://arm/link2.stl"/></geometry></collision>'
    text = open(PAPER_ARM, encoding='utf-8').read()
    # a box on the base, and one on link 2 a link length back: they meet at q2 = 0
    text = text.replace('<link name="base_link"/>',
                        '<link name="base_link">' + box % '' + '</link>')
    text = text.replace('<link name="link2">', '<link name="link2">'
                        + box % '<origin xyz="-0.981 0 0"/>' + mesh)
    lines = []
    cfg = make_config({'model.source': 'urdf', 'robot_description': text,
                       'plant.engine': 'mujoco', 'plant.self_collision': True})
    plant = mujoco_plant(cfg, log=lines.append)
    assert len(lines) == 1 and 'dropped 1 package:// mesh(es)' in lines[0]
    assert plant.mj_model.ngeom == 2          # the boxes stay, the mesh is gone
    contact = mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not plant.mj_model.opt.disableflags & contact
    no_contact = mujoco_plant(make_config({'model.source': 'urdf', 'robot_description': text,
                                           'plant.engine': 'mujoco'}), log=lines.append)
    assert no_contact.mj_model.opt.disableflags & contact
    # link 2 folded back onto the base (q2 = 0) touches it; stretched (q2 = pi) it does not
    for target, q2, expected in ((plant, 0.0, True), (plant, math.pi, False),
                                 (no_contact, 0.0, False)):
        d = target.mj_data
        d.qpos[:], d.qvel[:] = (0.0, q2), 0.0
        mujoco.mj_forward(target.mj_model, d)
        assert (d.ncon > 0) is expected, (q2, d.ncon)


def test_the_reported_effort_is_the_clamped_force_applied():
    cfg = config(UR5E)
    plant = mujoco_plant(cfg)
    plant.state = (0.1, -0.5, 0.3, 0.0, 0.2, 0.0) + (0.2,) * 6
    command = (400.0, -400.0, float('nan'), 10.0, -30.0, float('inf'))
    limit = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    plant.step(command, 0.001)
    assert plant.applied == (150.0, -150.0, 0.0, 10.0, -28.0, 0.0)
    assert plant.applied == plant.clamp(command) and plant.torque_limit == limit
    np.testing.assert_array_equal(plant.mj_data.qfrc_actuator, plant.applied)
    state = plant.state
    plant.step((0.0,) * 6, 0.001)       # the lumped F uses the effort applied, not asked
    friction = FrictionDisturbance.from_config(cfg, 6)
    np.testing.assert_allclose(plant.last_uncertainty(),
                               friction.joint_torque(0.001, state[:6], state[6:]), atol=1e-9)


@pytest.mark.parametrize('command', [
    (400.0, -400.0, 150.0, 28.000001, -30.0, 1e300),     # finite: the motors' ctrlrange
    (1e308, 1e308, 0.0, 0.0, 0.0, 0.0),                  # sum overflows: ArmPlant.clamp
    (-151.0, 149.999, -1e-300, -28.0, 5e-324, -1e10)])
def test_a_finite_command_is_clamped_as_the_rk4_plant_clamps_it(command):
    plant = mujoco_plant(config(UR5E))
    plant.state = (0.1, -0.5, 0.3, 0.0, 0.2, 0.0) + (0.2,) * 6
    plant.step(command, 0.001)
    expected = tuple(min(limit, max(-limit, t)) for t, limit in zip(command, plant.torque_limit))
    assert plant.applied == expected
    np.testing.assert_array_equal(plant.mj_data.qfrc_actuator, expected)
    with pytest.raises(ValueError, match='6 joints'):
        plant.step(command[:5], 0.001)


@pytest.mark.parametrize('integrator', ['rk4', 'euler', 'implicitfast'])
def test_a_step_is_mujocos_mj_step_with_the_configured_integrator(integrator):
    cfg = config(UR5E, plant__mujoco_integrator=integrator, simulation__plant_substeps=2,
                 plant__damping=0.5, **NO_F)
    plant = mujoco_plant(cfg)
    name = {'rk4': 'mjINT_RK4', 'euler': 'mjINT_EULER', 'implicitfast': 'mjINT_IMPLICITFAST'}
    assert plant.mj_model.opt.integrator == getattr(mujoco.mjtIntegrator, name[integrator])
    state = (0.1, -0.5, 0.3, 0.0, 0.2, 0.0) + (0.2,) * 6
    plant.state = state
    new = plant.step((5.0,) * 6, 0.002)
    m = plant.mj_model
    assert m.opt.timestep == 0.001
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = state[:6], state[6:], 5.0
    mujoco.mj_step(m, d, 2)
    np.testing.assert_array_equal(new, (*d.qpos, *d.qvel))


def test_a_diverging_arm_is_reported_not_reset():
    cfg = config(PAPER_ARM, **NO_F, simulation__divergence_position=2.0)
    plant = mujoco_plant(cfg)
    with pytest.raises(Diverged, match=r'\|q\| > 2 rad'):
        for _ in range(2000):
            plant.step((100.0, 50.0), 0.001)
    assert 0.0 < plant.time < 2.0


def test_a_model_error_scales_the_mujoco_arm_as_the_rk4_plants():
    cfg = config(UR5E, **NO_F)
    error = ModelError(inertia_scale=1.3, mass_scale=0.8,
                       initial_position_offset=[0.01] * 6)
    plant = mujoco_plant(cfg, model_error=error)
    scaled = error.plant_model(cfg.model)          # Pinocchio's scaled model
    assert plant.position == pytest.approx([q + 0.01 for q in cfg['simulation.initial_position']])
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qdot = rng.uniform(-2.0, 2.0, 6), rng.uniform(-2.0, 2.0, 6)
        inertia, bias = mujoco_terms(plant, q, qdot)
        np.testing.assert_allclose(inertia, scaled.inertia(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(bias, scaled.bias(q, qdot), rtol=0, atol=1e-9)


def test_run_batch_sends_mujoco_runs_through_simulate():
    cfg = config(None)
    assert batch_simulation._kernel_run(cfg, 'cnf_af2', 0.5, None) is None
    error = ModelError(inertia_scale=1.1, viscous_scale=0.5)
    entries = batch_simulation.run_batch([cfg, cfg], 'cnf_af2', 0.5, [None, error])
    assert entries[0] == simulate(cfg, 'cnf_af2', 0.5).summary(cfg)
    assert entries[1] == simulate(cfg, 'cnf_af2', 0.5, model_error=error).summary(cfg)
    assert entries[0] != entries[1]
    rk4 = make_config({})
    assert isinstance(plant_for(rk4, rk4.model, FrictionDisturbance.from_config(rk4)),
                      ArmPlant)


def run_cli(argv, capsys):
    code = simulate_main(argv + ['--duration', '0.01', '--controller', 'cnf'])
    err = capsys.readouterr().err.strip()
    return code, err


def test_bad_input_mujoco_missing(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, 'mujoco', None)      # import mujoco raises ImportError
    code, err = run_cli(['--set', 'plant.engine=mujoco'], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "pip install -e '.[mujoco]'" in err and "'plant.engine'" in err


def test_bad_input_a_urdf_mujoco_cannot_compile(tmp_path, capsys):
    path = tmp_path / 'massless_tip.urdf'
    text = open(PAPER_ARM, encoding='utf-8').read()
    start = text.index('<link name="link2">')
    end = text.index('</link>', start) + len('</link>')
    path.write_text(text[:start] + '<link name="link2"/>' + text[end:], encoding='utf-8')
    assert simulate_main(['--urdf', str(path), '--duration', '0.01', '--controller',
                          'cnf']) == 0          # Pinocchio takes it, MuJoCo does not
    capsys.readouterr()
    code, err = run_cli(['--urdf', str(path), '--set', 'plant.engine=mujoco'], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert str(path) in err and 'MuJoCo cannot compile it' in err
    assert 'mass and inertia of moving bodies must be larger than mjMINVAL' in err


def test_bad_input_an_unknown_engine(capsys):
    code, err = run_cli(['--set', 'plant.engine=ode'], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "'plant.engine' = 'ode': must be one of rk4, mujoco" in err


@pytest.mark.parametrize('setting, words', [
    ('plant.damping=[1.0, 2.0]', "'plant.damping' has 2 entries for 6 joints"),
    ('plant.armature=[0.1, 0.1, 0.1, 0.1, 0.1, -0.1]', "'plant.armature'[5] = -0.1: must be >= 0"),
    ('plant.friction_loss=-1', "'plant.friction_loss' = -1: must be >= 0"),
])
def test_bad_input_a_drive_parameter_of_the_wrong_length_or_negative(setting, words, capsys):
    code, err = run_cli(['--urdf', UR5E, '--set', 'plant.engine=mujoco', '--set', setting],
                        capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert words in err


def test_bad_input_the_drive_with_the_rk4_plant(capsys):
    code, err = run_cli(['--set', 'plant.damping=0.5'], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "'plant.damping' = 0.5: the rk4 plant does not model it" in err


@pytest.mark.parametrize('given', [
    {'viscous': [1.0, 2.0, 3.0], 'coulomb': [0.5, 0.0, 2.0], 'disturbance_amplitude': 1.0},
    {'viscous': 0.0, 'coulomb': [1.0, 2.0, 3.0], 'disturbance_amplitude': [0.1, 0.2, 0.3]},
    {'viscous': 0.0, 'coulomb': 0.0, 'disturbance_amplitude': 0.2, 'friction_sign': 'printed'},
])
def test_the_in_place_f_is_friction_disturbances(given):
    from cnf_fuzzy_ros.sim.mujoco_forces import friction_in_place
    friction = FrictionDisturbance(3, **given)
    in_place = friction_in_place(friction, 3, np.empty(3))
    rng = np.random.default_rng(5)
    for _ in range(10):
        t, qdot = rng.uniform(0.0, 5.0), rng.uniform(-1.0, 1.0, 3)
        qdot[0] = 0.0            # sgn(0) = 0
        np.testing.assert_array_equal(in_place(t, None, qdot),
                                      friction.joint_torque(t, None, qdot))
