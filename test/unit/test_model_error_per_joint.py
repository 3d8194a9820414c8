"""
Per-joint model error and the measurement delay (issue 23, item 4).

Oracles computed another way: M's eigenvalues on a grid of q (not the closed-form test
the code uses), an independent closed loop that delays by hand, and the scalar runs.
"""

import dataclasses
import os

from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
from cnf_fuzzy_ros.sim.plant import ArmPlant
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest

ROBUSTNESS = 'config/campaigns/robustness.yaml'
GRID = np.linspace(-np.pi, np.pi, 73)


def _min_eigenvalue(arm):
    return min(np.linalg.eigvalsh(arm.inertia((0.3, q2))).min() for q2 in GRID)


def test_every_accepted_draw_keeps_m_positive_definite():
    arm = TwoLinkArm()
    dist = ModelErrorDistribution.from_dict(
        {'inertia_scale': {'uniform': [0.3, 3.0], 'per_joint': True}})
    accepted = refused = 0
    for error in dist.sample(7, 300):
        try:
            scaled = error.plant_model(arm)
        except ConfigError as problem:
            assert 'positive definite' in str(problem)
            refused += 1
            # refused only where M really loses definiteness somewhere on the grid
            s1, s2 = error.inertia_scale
            loose = TwoLinkArm(a1=s1 * arm.a1, a2=s2 * arm.a2,
                               a3=np.sqrt(s1 * s2) * arm.a3)
            assert _min_eigenvalue(loose) < 1e-3 * s2
            continue
        accepted += 1
        assert _min_eigenvalue(scaled) > 0.0
    assert accepted > 50 and refused > 0          # both branches were exercised


def test_the_default_distribution_is_per_joint_and_always_accepted():
    dist = ModelErrorDistribution.from_yaml(ROBUSTNESS)
    errors = dist.sample(0, 200)
    assert len({e.inertia_scale for e in errors}) == 200
    assert all(len(e.inertia_scale) == 2 and e.inertia_scale[0] != e.inertia_scale[1]
               for e in errors)
    assert all(e.position_noise > 0.0 for e in errors)
    for e in errors:
        assert _min_eigenvalue(e.plant_model(TwoLinkArm())) > 0.0


def test_sampling_is_the_same_whatever_the_chunking():
    dist = ModelErrorDistribution.from_yaml(ROBUSTNESS)
    assert dist.sample(3, 10) == dist.sample(3, 4) + dist.sample(3, 6, start=4)


def test_a_per_joint_scale_of_one_is_no_error_bit_for_bit():
    cfg = load_config(None)
    ones = ModelError(inertia_scale=(1.0, 1.0), mass_scale=(1.0, 1.0),
                      viscous_scale=(1.0, 1.0), coulomb_scale=[1.0, 1.0])
    assert ones.is_nominal()
    a = simulate(cfg, 'cnf_af2', 1.0, model_error=ones).summary(cfg)
    b = simulate(cfg, 'cnf_af2', 1.0).summary(cfg)
    assert a == b


def test_equal_per_joint_values_are_the_scalar_bit_for_bit():
    cfg = load_config(None)
    scalar = ModelError(inertia_scale=1.1, mass_scale=0.95, viscous_scale=1.3)
    vector = ModelError(inertia_scale=(1.1, 1.1), mass_scale=(0.95, 0.95),
                        viscous_scale=(1.3, 1.3))
    assert (simulate(cfg, 'cnf_af2', 1.0, model_error=scalar).summary(cfg)
            == simulate(cfg, 'cnf_af2', 1.0, model_error=vector).summary(cfg))


def test_per_joint_scales_reach_the_right_parameters():
    arm = TwoLinkArm()
    scaled = ModelError(inertia_scale=(0.9, 1.2), mass_scale=(1.1, 0.8)).plant_model(arm)
    assert (scaled.a1, scaled.a2) == (0.9 * arm.a1, 1.2 * arm.a2)
    assert scaled.a3 == pytest.approx(np.sqrt(0.9 * 1.2) * arm.a3, rel=1e-15)
    assert (scaled.g1, scaled.g2) == (1.1 * arm.g1, 0.8 * arm.g2)
    f = FrictionDisturbance(2)
    g = ModelError(viscous_scale=(0.5, 2.0), coulomb_scale=(1.5, 0.0)).plant_uncertainty(f)
    np.testing.assert_array_equal(g.viscous, f.viscous * [0.5, 2.0])
    np.testing.assert_array_equal(g.coulomb, f.coulomb * [1.5, 0.0])


def test_single_run_equals_the_batch_entry_with_per_joint_errors_and_delay():
    cfg = load_config(None)
    errors = ModelErrorDistribution.from_yaml(ROBUSTNESS).sample(11, 3)
    errors.append(dataclasses.replace(errors[0], measurement_delay=2))
    batch = run_batch([cfg] * 4, 'cnf_af2', 1.0, errors)
    for error, entry in zip(errors, batch):
        single = simulate(cfg, 'cnf_af2', 1.0, model_error=error).summary(cfg)
        for key, value in single['metrics'].items():
            want = value if isinstance(value, list) else [value]
            got = entry['metrics'][key]
            got = got if isinstance(got, list) else [got]
            for a, b in zip(got, want):
                assert (a is None and b is None) or a == pytest.approx(b, rel=1e-12,
                                                                       abs=1e-300), key


def _hand_delayed_loop(cfg, delay, ticks):
    """Return the torques of an independent loop whose controller reads tick k - delay."""
    model = TwoLinkArm.from_config(cfg)
    ctrl = TrackingController.from_config(cfg, 'cnf_af2', model, warm_up=False)
    plant = ArmPlant.from_config(cfg, model, FrictionDisturbance.from_config(cfg, 2))
    reference = Reference.from_config(cfg)
    dt = float(cfg.dt)
    states, torques = [], []
    for k in range(ticks):
        states.append(tuple(plant.state))
        q, qdot = np.array(states[max(0, k - delay)][:2]), np.array(states[max(0, k - delay)][2:])
        q_ref, qdot_ref, qddot_ref = reference.sample(k * dt)
        tau = ctrl.step(tuple(q), tuple(qdot), tuple(q_ref), tuple(qdot_ref),
                        tuple(qddot_ref), dt)
        torques.append(tuple(tau))
        plant.step(tau, dt)
    return np.array(torques)


@pytest.mark.parametrize('delay', [1, 2])
def test_the_delay_shifts_what_the_controller_reads(delay):
    cfg = load_config(None)
    ticks = 300
    run = simulate(cfg, 'cnf_af2', ticks * cfg.dt,
                   model_error=ModelError(measurement_delay=delay))
    want = _hand_delayed_loop(cfg, delay, ticks)
    np.testing.assert_allclose(run.series.tau, want, rtol=1e-12, atol=1e-12)
    # and it is not the undelayed run (the test can fail)
    assert not np.allclose(simulate(cfg, 'cnf_af2', ticks * cfg.dt).series.tau, want,
                           rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize('mapping, words', [
    ({'inertia_scale': {'uniform': [0.8, 1.2], 'per_joint': 'yes'}}, ['per_joint', 'true']),
    ({'position_noise': {'constant': 0.1, 'per_joint': True}}, ['position_noise', 'only for']),
    ({'measurement_delay': {'constant': 1.5}}, ['measurement_delay', 'integer']),
    ({'measurement_delay': {'uniform': [0, 2]}}, ['measurement_delay', 'constant']),
])
def test_distribution_errors_name_the_field_and_rule(mapping, words):
    with pytest.raises(ConfigError) as problem:
        ModelErrorDistribution.from_dict(mapping)
    assert all(word in str(problem.value) for word in words)


@pytest.mark.parametrize('given, words', [
    ({'inertia_scale': (1.0, -0.5)}, ['inertia_scale', '> 0']),
    ({'viscous_scale': ('a', 1.0)}, ['viscous_scale', 'one per joint']),
    ({'measurement_delay': -1}, ['measurement_delay', '>= 0']),
    ({'damping_scale': -1.0}, ['damping_scale', '>= 0']),
])
def test_model_error_values_name_the_field_and_rule(given, words):
    with pytest.raises(ConfigError) as problem:
        ModelError(**given)
    assert all(word in str(problem.value) for word in words)


def test_a_wrong_joint_count_and_a_mujoco_scale_on_rk4_are_refused():
    cfg = load_config(None)
    with pytest.raises(ConfigError, match="'inertia_scale' has 3 values for 2 joints"):
        simulate(cfg, 'cnf_af2', 0.01, model_error=ModelError(inertia_scale=(1.1, 1, 1)))
    with pytest.raises(ConfigError, match="'armature_scale'.*only with plant.engine: mujoco"):
        simulate(cfg, 'cnf_af2', 0.01, model_error=ModelError(armature_scale=2.0))


@pytest.fixture(scope='module')
def ur5e():
    from cnf_fuzzy_ros.model.urdf_model import UrdfArm
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return UrdfArm(urdf_path=os.path.join(root, 'config', 'robots', 'ur5e.urdf'))


def test_a_urdf_arm_scales_each_body_by_its_joint(ur5e):
    # M is linear in the bodies' inertias: M(s) - M(1) = sum_j (s_j - 1) (M(1 + e_j) - M(1))
    q = np.array([0.3, -1.1, 0.7, 0.2, -0.4, 0.9])
    n = ur5e.n_joints
    s = np.array([0.8, 1.2, 0.9, 1.1, 1.05, 0.85])
    base = ur5e.inertia(q)
    want = base.copy()
    for j in range(n):
        bump = np.ones(n)
        bump[j] = 2.0
        want += (s[j] - 1.0) * (ModelError(inertia_scale=tuple(bump)).plant_model(ur5e)
                                .inertia(q) - base)
    got = ModelError(inertia_scale=tuple(s)).plant_model(ur5e).inertia(q)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    assert not np.allclose(got, 1.0 * base, rtol=1e-3)


def test_a_urdf_arm_with_per_joint_masses_has_g_i_times_its_own_scale(ur5e):
    q = np.array([0.3, -1.1, 0.7, 0.2, -0.4, 0.9])
    qdot = np.array([0.5, -0.2, 0.1, 0.3, -0.6, 0.2])
    tau = np.array([10.0, -20.0, 5.0, 1.0, -0.5, 0.2])
    s_m = (0.9, 1.1, 0.95, 1.05, 1.0, 0.92)
    plant = ModelError(mass_scale=s_m).plant_model(ur5e)
    # another way: M and the velocity terms of the nominal arm (no inertia scale), the
    # nominal gravity from the bias at rest, each joint's G times its scale
    gravity = ur5e.bias(q, np.zeros(6))
    velocity_terms = ur5e.bias(q, qdot) - gravity
    want = np.linalg.solve(ur5e.inertia(q), tau - velocity_terms - np.array(s_m) * gravity)
    np.testing.assert_allclose(plant.forward_dynamics(q, qdot, tau), want, rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(plant.gravity(q), np.array(s_m) * ur5e.gravity(q), rtol=1e-12)


def test_the_mujoco_joint_scales_multiply_armature_damping_and_friction_loss():
    from cnf_fuzzy_ros.model.robot_model import make_config
    from cnf_fuzzy_ros.sim.mujoco_plant import MujocoPlant
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    paper = open(os.path.join(root, 'config', 'robots', 'paper_arm.urdf'),
                 encoding='utf-8').read()
    text = paper.replace('<limit effort="50" velocity="1000"/>',
                         '<limit effort="50" velocity="1000"/><dynamics damping="0.7"/>')
    assert text != paper
    viscous = [0.4, 0.6]
    cfg = make_config({'model.source': 'urdf', 'robot_description': text,
                       'plant.engine': 'mujoco', 'plant.damping': [1.5, 0.25],
                       'plant.armature': [0.02, 0.3], 'plant.friction_loss': [0.1, 0.2],
                       'uncertainty.viscous': viscous, 'uncertainty.coulomb': 0.0,
                       'uncertainty.disturbance_amplitude': 0.0})

    def joints(error):
        f = FrictionDisturbance.from_config(cfg, 2)
        m = MujocoPlant.from_config(cfg, cfg.model, f, error).mj_model
        return (np.array(m.dof_armature), np.array(m.dof_damping),
                np.array(m.dof_frictionloss))
    armature, damping, loss = joints(None)
    # the sums as the URDF and the drive give them (F's viscous b_i in the damping)
    np.testing.assert_allclose(armature, [0.02, 0.3], atol=1e-15)
    np.testing.assert_allclose(damping, [1.5 + 0.0 + 0.4, 0.25 + 0.7 + 0.6], atol=1e-12)
    scaled = joints(ModelError(armature_scale=(2.0, 0.5), damping_scale=(0.5, 3.0),
                               frictionloss_scale=1.5))
    np.testing.assert_allclose(scaled[0], [0.04, 0.15], atol=1e-15)
    np.testing.assert_allclose(scaled[1], [1.5 * 0.5 + 0.4, (0.25 + 0.7) * 3.0 + 0.6],
                               atol=1e-12)
    np.testing.assert_allclose(scaled[2], [0.15, 0.3], atol=1e-12)
    with pytest.raises(ConfigError, match='one value for every body'):
        joints(ModelError(inertia_scale=(0.9, 1.1)))
