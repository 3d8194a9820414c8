"""
The URDF arm's compiled offline loop (simulation._run_compiled) against its oracles.

Two oracles, each computed another way: the loop of TrackingController.step and
ArmPlant.step (what the nodes run; the same kernels and Pinocchio calls, so equal bit
for bit), and the numpy equations (controllers.equation_step and plant.rk4 on
Pinocchio's ABA, equal to round-off).
"""

import math
import os

from cnf_fuzzy_ros.control.controllers import CONTROLLERS, equation_step, TrackingController
from cnf_fuzzy_ros.evaluation.metrics import compute_metrics, RunSeries
from cnf_fuzzy_ros.model.model_error import ModelError, NoisyMeasurement
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance, Uncertainty
from cnf_fuzzy_ros.sim import simulation
from cnf_fuzzy_ros.sim.plant import ArmPlant, Diverged, rk4
import numpy as np
import pytest

UR5E_URDF = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots',
                         'ur5e.urdf')
DURATION = 2.0


def ur5e_config(**given):
    return make_config({'model.source': 'urdf', 'model.urdf': UR5E_URDF, **given})


def build(cfg, name, plant_model=None):
    """Return (controller, plant, uncertainty, times, ref_q, ref_qd, ref_qdd) as simulate."""
    model = cfg.model
    uncertainty = FrictionDisturbance.from_config(cfg, model.n_joints)
    ctrl = TrackingController.from_config(cfg, name, model)
    plant = ArmPlant.from_config(cfg, plant_model or model, uncertainty)
    times = np.arange(int(round(DURATION / cfg.dt))) * cfg.dt
    ref_q, ref_qd, ref_qdd = (a.tolist() for a in Reference.from_config(cfg).series(times))
    return ctrl, plant, uncertainty, times.tolist(), ref_q, ref_qd, ref_qdd


def step_loop(ctrl, plant, times, ref_q, ref_qd, ref_qdd, dt, noise=None):
    """Tick by tick through the step methods (the nodes' calls); returns (rows, error)."""
    rows, n = [], plant.n_joints
    if noise is not None:
        ctrl = NoisyMeasurement(ctrl, noise)
    try:
        for k in range(len(times)):
            q, w = plant.state[:n], plant.state[n:]
            tau = ctrl.step(q, w, ref_q[k], ref_qd[k], ref_qdd[k], dt)
            rows.append((times[k], *q, *w, *ref_q[k], *ref_qd[k], *tau, *ctrl.compensation,
                         ctrl.theta_norm, *ctrl.rho, *ctrl.accel_saturated,
                         *ctrl.torque_saturated))
            plant.step(tau, dt)
    except (Diverged, FloatingPointError) as error:
        return np.array(rows, dtype=float).reshape(-1, 9 * n + 2), error
    return np.array(rows, dtype=float).reshape(-1, 9 * n + 2), None


def compiled_loop(ctrl, plant, times, ref_q, ref_qd, ref_qdd, dt, noise=None):
    """simulation._run_n_joints on the compiled path; returns (rows, error)."""
    parts = simulation._compiled_parts(ctrl, plant)
    assert parts is not None
    blocks = []
    try:
        simulation._run_n_joints(ctrl, plant, times, ref_q, ref_qd, ref_qdd, dt, blocks.append,
                                 parts, noise)
        error = None
    except (Diverged, FloatingPointError) as raised:
        error = raised
    rows = np.array(blocks, dtype=float).reshape(-1, 9 * plant.n_joints + 2)
    return rows, error


def assert_same_run(cfg, name, plant_model=None, prepare=None, noise=None):
    """Both loops from the same start; rows, error, plant and controller bit for bit."""
    ends = []
    for loop in (step_loop, compiled_loop):
        ctrl, plant, _, times, ref_q, ref_qd, ref_qdd = build(cfg, name, plant_model)
        if prepare is not None:
            prepare(plant)
        rows, error = loop(ctrl, plant, times, ref_q, ref_qd, ref_qdd, cfg.dt, noise)
        ends.append((rows, error, plant, ctrl))
    (rows_a, error_a, plant_a, ctrl_a), (rows_b, error_b, plant_b, ctrl_b) = ends
    assert rows_a.shape == rows_b.shape
    assert np.array_equal(rows_a, rows_b), np.max(np.abs(rows_a - rows_b))
    assert type(error_a) is type(error_b) and str(error_a) == str(error_b)
    assert np.array_equal(plant_a.state, plant_b.state, equal_nan=True)
    assert plant_a.applied == plant_b.applied
    assert plant_a.time_ns == plant_b.time_ns
    assert np.array_equal(ctrl_a.theta, ctrl_b.theta, equal_nan=True)
    for attribute in ('error', 'v', 'fhat', 'compensation', 'rho', 'accel_saturated',
                      'torque_saturated', 'theta_norm'):
        assert getattr(ctrl_a, attribute) == getattr(ctrl_b, attribute), attribute
    return rows_b, error_b


@pytest.mark.parametrize('structure', ['paper', 'per_joint'])
@pytest.mark.parametrize('name', list(CONTROLLERS))
def test_compiled_loop_equals_the_step_methods_bit_for_bit(name, structure):
    rows, error = assert_same_run(ur5e_config(**{'fuzzy.structure': structure}), name)
    assert error is None and len(rows) == 2000
    assert np.abs(rows[:, 1:7]).max() > 0.1             # the arm moved
    if CONTROLLERS[name].adaptive_law:
        assert rows[-1, 1 + 6 * 6] > 0.0                 # theta adapted


@pytest.mark.parametrize('bound, reason', [('simulation.divergence_position', '|q| >'),
                                           ('simulation.divergence_velocity', '|qdot| >')])
def test_a_diverging_run_stops_at_the_same_tick_with_the_same_reason(bound, reason):
    rows, error = assert_same_run(ur5e_config(**{bound: 0.2}), 'cnf_af2')
    assert isinstance(error, Diverged) and reason in error.reason
    assert 0 < len(rows) < 2000
    assert error.time == pytest.approx(len(rows) * 1e-3, abs=1e-12)


def test_a_non_finite_torque_is_refused_before_anything_is_logged():
    def nan_state(plant):
        plant.state = (math.nan,) * 12
    rows, error = assert_same_run(ur5e_config(), 'cnf_af1', prepare=nan_state)
    assert isinstance(error, FloatingPointError) and len(rows) == 0


def test_rk4_substeps_and_a_perturbed_plant_model_take_the_compiled_loop_too():
    assert_same_run(ur5e_config(**{'simulation.plant_substeps': 3}), 'cnf_af2')
    cfg = ur5e_config()
    heavier = ModelError(inertia_scale=1.2, mass_scale=0.9).plant_model(cfg.model)
    assert heavier.model is not cfg.model.model
    assert_same_run(cfg, 'af', plant_model=heavier)


def test_measurement_noise_and_per_joint_gravity_take_the_compiled_loop_too():
    """
    Noise and a JointGravityArm plant on the compiled loop, bit for bit as the step loop.

    The loop adds the noise itself (crba, nonLinearEffects and the law at q + n), as a
    NoisyMeasurement around the step loop does; a plant of model_error's JointGravityArm
    (per-joint mass scales) runs on its own ABA, as its RK4 does.
    """
    cfg = ur5e_config()
    error = ModelError(position_noise=1e-4, velocity_noise=0.01, seed=3)
    noise = error.measurement_noise(int(round(DURATION / cfg.dt)), 6)
    rows, _ = assert_same_run(cfg, 'cnf_af2', noise=noise)
    quiet, _ = assert_same_run(cfg, 'cnf_af2')
    assert not np.array_equal(rows[:, 25:31], quiet[:, 25:31])   # the noise moved tau
    per_joint = ModelError(inertia_scale=(1.1, 0.9, 1.2, 0.8, 1.0, 1.05),
                           mass_scale=(0.9, 1.1, 0.95, 1.05, 1.0, 0.92))
    plant_model = per_joint.plant_model(cfg.model)
    assert plant_model.pinocchio_arguments() is None           # the JointGravityArm
    ctrl, plant, *_ = build(cfg, 'cnf_af2', plant_model)
    assert simulation._compiled_parts(ctrl, plant) is not None
    assert_same_run(cfg, 'cnf_af2', plant_model=plant_model, noise=noise)


def test_simulate_takes_the_compiled_loop_with_noise_and_a_per_joint_plant(monkeypatch):
    """simulate() with the default campaign's kind of model error runs the compiled loop."""
    taken = []
    original = simulation._run_compiled

    def spy(*args):
        taken.append(args[4] is not None)                   # the noise it was given
        return original(*args)
    monkeypatch.setattr(simulation, '_run_compiled', spy)
    error = ModelError(inertia_scale=(1.1, 0.9, 1.2, 0.8, 1.0, 1.05),
                       mass_scale=(0.9, 1.1, 0.95, 1.05, 1.0, 0.92),
                       position_noise=1e-4, velocity_noise=0.01, seed=5)
    result = simulation.simulate(ur5e_config(), 'cnf_af2', duration=0.2, model_error=error)
    assert result.status == 'ok' and taken == [True]
    delayed = ModelError(position_noise=1e-4, measurement_delay=1, seed=5)
    simulation.simulate(ur5e_config(), 'cnf_af2', duration=0.2, model_error=delayed)
    assert taken == [True]                                   # a delay keeps the step loop


def test_a_wrapped_controller_or_another_uncertainty_keeps_the_step_loop():
    cfg = ur5e_config()
    ctrl, plant, *_ = build(cfg, 'cnf_af2')
    assert simulation._compiled_parts(ctrl, plant) is not None
    noisy = NoisyMeasurement(ctrl, np.zeros((10, 12)))
    assert simulation._compiled_parts(noisy, plant) is None
    coulomb_on_joint1 = FrictionDisturbance(n_joints=6, viscous=0.1, coulomb=0.1,
                                            disturbance_amplitude=0.1,
                                            coulomb_velocity='joint1')
    # F's kernel (model/arm_kernels.py) has the joint-1 Coulomb term: compiled too
    assert simulation._compiled_parts(ctrl, ArmPlant(cfg.model, coulomb_on_joint1)) is not None

    class Other(Uncertainty):
        n_joints = 6

        def joint_torque(self, t, q, qdot):
            return np.zeros(6)
    assert simulation._compiled_parts(ctrl, ArmPlant(cfg.model, Other())) is None


@pytest.mark.parametrize('structure', ['paper', 'per_joint'])
@pytest.mark.parametrize('name', list(CONTROLLERS))
def test_simulate_equals_the_numpy_equations_to_round_off(name, structure):
    """simulate() (compiled) against equation_step + plant.rk4: states, torques, metrics."""
    cfg = ur5e_config(**{'fuzzy.structure': structure})
    result = simulation.simulate(cfg, name, DURATION)
    ctrl, plant, uncertainty, times, ref_q, ref_qd, ref_qdd = build(cfg, name)
    dt, n = cfg.dt, plant.n_joints
    acc = plant._acceleration                    # ABA(q, qdot, tau + F), numpy arrays
    limit = np.array(plant.torque_limit)
    period_ns = int(round(dt * 1e9))
    q, w = plant.state[:n], plant.state[n:]
    theta = ctrl.theta_initial.copy()
    states, torques = [], []
    for k in range(len(times)):
        states.append(q + w)
        tau, theta = equation_step(ctrl, theta, q, w, ref_q[k], ref_qd[k], ref_qdd[k], dt)
        torques.append(tau)
        q, w = rk4(acc, k * period_ns / 1e9, dt, 1, q, w, np.clip(tau, -limit, limit))
    states, torques = np.array(states), np.array(torques)
    series = result.series
    assert result.status == 'ok'
    assert np.allclose(np.hstack([series.q, series.qdot]), states, rtol=0.0, atol=1e-9)
    assert np.allclose(series.tau, torques, rtol=0.0, atol=1e-6)
    metrics = result.summary(cfg)['metrics']
    oracle = RunSeries(
        t=series.t, q=states[:, :n], qdot=states[:, n:], q_ref=np.array(ref_q),
        qdot_ref=np.array(ref_qd), tau=torques,
        uncertainty=uncertainty.torque_series(series.t, states[:, :n], states[:, n:]),
        compensation=series.compensation, theta_norm=series.theta_norm, rho=series.rho,
        accel_saturated=series.accel_saturated, torque_saturated=series.torque_saturated)
    expected = compute_metrics(oracle, cfg['control.torque_limit'],
                               cfg['metrics.error_window_start'], cfg['metrics.settling_band'],
                               CONTROLLERS[name].adaptive_law is not None)
    for key in ('rms_error', 'torque_total_variation'):
        assert np.allclose(metrics[key], expected[key], rtol=1e-9, atol=1e-12), key
