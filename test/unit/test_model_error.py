"""ModelError: the plant's perturbation by its properties, the nominal run unchanged."""

import math
import os

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.evaluation.metrics import SERIES_FIELDS
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UR5E_URDF = os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf')
RNG = np.random.default_rng(7)


def _same_series(a, b):
    return all(np.array_equal(getattr(a.series, name), getattr(b.series, name))
               for name in SERIES_FIELDS)


@pytest.mark.parametrize('name', ['cnf', 'cnf_af2'])
def test_none_and_nominal_model_errors_give_the_same_run_bit_for_bit(name):
    cfg = make_config()
    plain = simulate(cfg, name, 0.5)
    for error in (ModelError(), ModelError(seed=5, initial_position_offset=(0.0, 0.0))):
        assert error.is_nominal()
        assert _same_series(plain, simulate(cfg, name, 0.5, model_error=error))


def test_paper_arm_scales_m_and_c_by_inertia_and_g_by_mass():
    arm = TwoLinkArm()
    error = ModelError(inertia_scale=1.3, mass_scale=0.6)
    plant = error.plant_model(arm)
    assert arm.a1 == TwoLinkArm().a1 and plant is not arm      # the nominal model is kept
    for q, qd in RNG.uniform(-3.0, 3.0, size=(20, 2, 2)):
        assert np.allclose(plant.inertia(q), 1.3 * arm.inertia(q), rtol=1e-14)
        assert np.allclose(plant.coriolis(q, qd), 1.3 * arm.coriolis(q, qd), rtol=1e-14)
        assert np.allclose(plant.gravity(q), 0.6 * arm.gravity(q), rtol=1e-14)


@pytest.fixture(scope='module')
def ur5e():
    from cnf_fuzzy_ros.model.urdf_model import UrdfArm
    return UrdfArm(urdf_path=UR5E_URDF)


def test_urdf_arm_scales_m_and_c_by_inertia_and_g_by_mass(ur5e):
    total = sum(inertia.mass for inertia in ur5e.model.inertias)
    plant = ModelError(inertia_scale=1.25, mass_scale=0.7).plant_model(ur5e)
    assert math.isclose(sum(i.mass for i in plant.model.inertias), 1.25 * total)
    assert math.isclose(sum(i.mass for i in ur5e.model.inertias), total)   # nominal kept
    for q, qd in RNG.uniform(-2.0, 2.0, size=(5, 2, 6)):
        m, c, g = ur5e.inertia(q), ur5e.coriolis(q, qd), ur5e.gravity(q)
        assert np.allclose(plant.inertia(q), 1.25 * m, rtol=1e-12, atol=1e-12)
        assert np.allclose(plant.coriolis(q, qd), 1.25 * c, rtol=1e-12, atol=1e-12)
        assert np.allclose(plant.gravity(q), 0.7 * g, rtol=1e-12, atol=1e-12)


def test_urdf_arm_with_every_mass_and_inertia_scaled_needs_scaled_torque(ur5e):
    s = 1.7
    plant = ModelError(inertia_scale=s, mass_scale=s).plant_model(ur5e)
    for q, qd, tau in RNG.uniform(-2.0, 2.0, size=(5, 3, 6)):
        assert np.allclose(plant.forward_dynamics(q, qd, s * tau),
                           ur5e.forward_dynamics(q, qd, tau), rtol=1e-10, atol=1e-10)


def test_friction_and_disturbance_scales_act_on_their_own_terms():
    nominal = FrictionDisturbance()
    error = ModelError(viscous_scale=2.0, coulomb_scale=0.0, disturbance_amplitude_scale=3.0,
                       disturbance_frequency_scale=0.5)
    scaled = error.plant_uncertainty(nominal)
    for t, qd1, qd2 in RNG.uniform(-2.0, 2.0, size=(20, 3)):
        at_rest = np.array(nominal.torque(0.5 * t, 0, 0, 0.0, 0.0))     # d(w t) alone
        moving = np.array(nominal.torque(0.0, 0, 0, qd1, qd2))           # friction alone
        coulomb = -np.array(nominal.coulomb) * np.sign([qd1, qd2])
        expected = 3.0 * at_rest + 2.0 * (moving - coulomb)
        assert np.allclose(scaled.torque(t, 0, 0, qd1, qd2), expected, rtol=1e-12)
    assert scaled.sign == nominal.sign == -1.0       # the errata E2 reading stays
    zero = ModelError(viscous_scale=0.0, coulomb_scale=0.0, disturbance_amplitude_scale=0.0)
    assert zero.plant_uncertainty(nominal).torque(1.0, 0, 0, 0.3, -0.2) == (0.0, 0.0)


def test_initial_offsets_move_the_plant_and_the_controller_keeps_its_model():
    cfg = make_config()
    error = ModelError(inertia_scale=1.5, initial_position_offset=(0.1, -0.05),
                       initial_velocity_offset=(0.0, 0.2))
    run = simulate(cfg, 'cnf_af1', 0.01, model_error=error)
    assert np.allclose(run.series.q[0], [0.1, -0.05], rtol=0, atol=0)
    assert np.allclose(run.series.qdot[0], [0.0, 0.2], rtol=0, atol=0)
    ctrl = TrackingController.from_config(cfg, 'cnf_af1')     # the nominal model
    tau = ctrl.step((0.1, -0.05), (0.0, 0.2), run.series.q_ref[0], run.series.qdot_ref[0],
                    (0.0, 0.0), cfg.dt)
    assert tuple(run.series.tau[0]) == tau


def test_noise_reaches_the_controller_not_the_plant_and_is_reproducible_by_seed():
    cfg = make_config()
    error = ModelError(position_noise=0.01, velocity_noise=0.1, seed=11)
    a = simulate(cfg, 'cnf_af2', 0.3, model_error=error)
    assert _same_series(a, simulate(cfg, 'cnf_af2', 0.3, model_error=error))
    other = simulate(cfg, 'cnf_af2', 0.3, model_error=ModelError(
        position_noise=0.01, velocity_noise=0.1, seed=12))
    assert not np.array_equal(a.series.tau, other.series.tau)
    assert np.array_equal(a.series.q[0], [0.0, 0.0])     # the logged state is the plant's
    # the documented stream: one (ticks, 2n) standard normal array, times the std
    z = np.random.default_rng(11).standard_normal((300, 4))
    ctrl = TrackingController.from_config(cfg, 'cnf_af2')
    ref = a.series
    for k in range(3):
        seen_q = tuple(ref.q[k] + 0.01 * z[k, :2])
        seen_qd = tuple(ref.qdot[k] + 0.1 * z[k, 2:])
        qddr = Reference.from_config(cfg).sample(ref.t[k])[2]
        tau = ctrl.step(seen_q, seen_qd, ref.q_ref[k], ref.qdot_ref[k], qddr, cfg.dt)
        assert np.allclose(tau, a.series.tau[k], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('joints, ticks', [(2, 20000), (6, 1000), (1, 1)])
def test_noise_is_numpys_documented_stream_to_the_bit(joints, ticks):
    error = ModelError(position_noise=0.002, velocity_noise=0.05, seed=17)
    deviations = np.array([0.002] * joints + [0.05] * joints)
    expected = np.random.default_rng(17).standard_normal((ticks, 2 * joints)) * deviations
    np.testing.assert_array_equal(error.measurement_noise(ticks, joints), expected)


def test_noise_has_the_given_standard_deviations():
    noise = ModelError(position_noise=0.002, velocity_noise=0.05, seed=3) \
        .measurement_noise(20000, 2)
    assert noise.shape == (20000, 4)
    assert np.allclose(noise.std(axis=0), [0.002, 0.002, 0.05, 0.05], rtol=0.03)
    assert np.abs(np.corrcoef(noise.T) - np.eye(4)).max() < 0.05
    assert ModelError(seed=3).measurement_noise(10, 2) is None


@pytest.mark.parametrize('given, field', [
    ({'inertia_scale': 0.0}, 'inertia_scale'), ({'mass_scale': math.inf}, 'mass_scale'),
    ({'viscous_scale': -0.1}, 'viscous_scale'), ({'position_noise': -1e-3}, 'position_noise'),
    ({'seed': -1}, 'seed'), ({'initial_position_offset': (0.1, math.nan)},
                             'initial_position_offset'),
    ({'coulomb_scale': 'big'}, 'coulomb_scale')])
def test_bad_model_errors_are_refused_in_one_line(given, field):
    with pytest.raises(ConfigError) as raised:
        ModelError(**given)
    assert len(str(raised.value).splitlines()) == 1 and repr(field) in str(raised.value)


def test_offsets_of_the_wrong_length_are_refused_by_name():
    with pytest.raises(ConfigError, match='initial_velocity_offset.*3 values for 2 joints'):
        simulate(make_config(), 'cnf', 0.01,
                 model_error=ModelError(initial_velocity_offset=(0.0, 0.0, 0.1)))


def test_as_dict_round_trips():
    error = ModelError(inertia_scale=0.9, initial_position_offset=(0.01, 0.02), seed=4)
    assert ModelError.from_dict(error.as_dict()) == error
    with pytest.raises(ConfigError, match="'stiffness'"):
        ModelError.from_dict({'stiffness': 2.0})


def assert_every_tick_is_a_textbook_rk4_step(run, h, acceleration):
    """Check each logged tick of ``run`` against one classical RK4 step of qdd = acceleration."""
    n = len(run.series.q[0])
    for k in range(len(run.series) - 1):
        tau = np.asarray(run.series.tau[k])

        def f(t, x):
            return np.concatenate([x[n:], acceleration(t, x[:n], x[n:], tau)])
        t, x = run.series.t[k], np.concatenate([run.series.q[k], run.series.qdot[k]])
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        expected = np.concatenate([run.series.q[k + 1], run.series.qdot[k + 1]])
        assert np.allclose(x, expected, rtol=0.0, atol=1e-12), k


def test_the_scaled_urdf_plant_is_what_simulate_integrates():
    """Each tick of a perturbed UR5e run equals a textbook RK4 step of the scaled arm."""
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E_URDF})
    error = ModelError(inertia_scale=1.3, mass_scale=0.8, viscous_scale=2.0,
                       disturbance_frequency_scale=1.5)
    run = simulate(cfg, 'cnf_af2', 0.02, model_error=error)
    arm = error.plant_model(cfg.model)
    friction = error.plant_uncertainty(FrictionDisturbance.from_config(cfg, 6))
    assert_every_tick_is_a_textbook_rk4_step(
        run, cfg.dt, lambda t, q, w, tau: arm.forward_dynamics(
            q, w, tau + friction.joint_torque(t, q, w)))
    nominal = simulate(cfg, 'cnf_af2', 0.02)
    assert not np.allclose(nominal.series.q[-1], run.series.q[-1], rtol=0.0, atol=1e-9)


def test_the_scaled_paper_plant_is_what_simulate_integrates():
    """Each tick of a perturbed paper-arm run equals a textbook RK4 step of the scaled arm."""
    from cnf_fuzzy_ros.model.manipulator import forward_dynamics
    cfg = make_config()
    error = ModelError(inertia_scale=0.85, mass_scale=1.2, coulomb_scale=0.5,
                       disturbance_amplitude_scale=1.5)
    run = simulate(cfg, 'cnf_af1', 0.05, model_error=error)
    arm = error.plant_model(cfg.model)
    friction = error.plant_uncertainty(FrictionDisturbance.from_config(cfg, 2))
    assert_every_tick_is_a_textbook_rk4_step(
        run, cfg.dt, lambda t, q, w, tau: forward_dynamics(
            arm, q, w, tau + np.asarray(friction.joint_torque(t, q, w))))
