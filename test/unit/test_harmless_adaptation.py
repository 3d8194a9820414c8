"""
Adaptation that does no harm (issue 20, item 4; docs/drive_and_adaptation.md).

The must-show: on the rigid MuJoCo UR5e with the exact nominal model and no F, the arm
let fall for 0.3 s before the first command (``simulation.command_delay``), cnf_af2 with
the chosen modification (``fuzzy.modification: dead_zone``, ``fuzzy.scaling: inertia``)
is within 10 % of cnf's max |e| after 5 s on every joint, or better; without it, it is
not (measured about 21x on wrist 1).  Then the modification's mathematics by its
properties, each against an oracle computed another way: the model error against M^-1 F
of the plant (the plant's own F and the model's M), the relaxation against its closed
form exp(-sigma t), the projection against the box and the non-expansiveness of a
projection onto a convex set, gamma's factors against Pinocchio's crba, the compiled law
against controllers.equation_step (the fuzzy and cnf_law functions composed), the
compiled offline loop against the step methods bit for bit; and the paper's
configuration unchanged, bit for bit, against torques recorded before the change.
"""

import hashlib
import math
import os

from cnf_fuzzy_ros.control import fuzzy
from cnf_fuzzy_ros.control.controllers import CONTROLLERS, equation_step, TrackingController
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController
from cnf_fuzzy_ros.sim import simulation
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
from cnf_fuzzy_ros.sim.plant import ArmPlant
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pinocchio
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UR5E = os.path.join(ROOT, 'config', 'robots', 'ur5e.urdf')
NO_F = {'uncertainty.viscous': 0.0, 'uncertainty.coulomb': 0.0,
        'uncertainty.disturbance_amplitude': 0.0}
#: The chosen modification (docs/drive_and_adaptation.md).
CHOSEN = {'fuzzy.modification': 'dead_zone', 'fuzzy.scaling': 'inertia'}
#: The rigid MuJoCo UR5e, exact nominal model, no F, let fall 0.3 s before the command.
SAG = {'model.source': 'urdf', 'model.urdf': UR5E, 'plant.engine': 'mujoco', **NO_F,
       'simulation.command_delay': 0.3}
RNG = np.random.default_rng(4)

#: sha256 (first 16 hex digits) of 2 s of torques, computed as this test computes them with
#: the code of commit 0279fb0, before issue 20 items 2 and 4: the defaults reproduce them.
# 'n_joint' is the paper arm stepped by TrackingController.step and ArmPlant.step: since the
# one kernel (issue 22) it is simulate's digest (it was the forced n-joint path's order).
# cnf_af2's digests are those of law 2's step by Eq. (D1) (issue 21, item 5: the Euler
# step's were b52b023476a8d6c7, 77b89fd30be3335e and e4cdb705197c1288); law 1's and cnf's
# did not move (c = 0: the Euler step to the bit).
BEFORE = {
    'paper/cnf/simulate': '162d418ae1c48c27', 'paper/cnf/n_joint': '162d418ae1c48c27',
    'paper/af/simulate': '2625660421fe0687', 'paper/af/n_joint': '2625660421fe0687',
    'paper/cnf_af1/simulate': '581572ed7eba10a3', 'paper/cnf_af1/n_joint': '581572ed7eba10a3',
    'paper/cnf_af2/simulate': '4c151ac420ef25aa', 'paper/cnf_af2/n_joint': '4c151ac420ef25aa',
    'ur5e/cnf/simulate': '5824b62d852b2aa8', 'ur5e/cnf_af2/simulate': 'c2217e7737fea3ff',
    'ur5e_mujoco/cnf/simulate': '4acaed7637a1b9d2',
    'ur5e_mujoco/cnf_af2/simulate': '02d170ac23909856',
}


def _late_error(cfg, name):
    result = simulate(cfg, name)
    assert result.status == 'ok'
    return np.array(result.summary(cfg)['metrics']['max_abs_error_after_5s'])


def test_after_a_sag_the_chosen_modification_tracks_within_10_percent_of_cnf():
    """The must-show of issue 20, item 4 (20 s on MuJoCo, three runs)."""
    cnf = _late_error(make_config(SAG), 'cnf')
    chosen = _late_error(make_config(dict(SAG, **CHOSEN)), 'cnf_af2')
    assert np.all(chosen <= 1.1 * cnf), f'max |e| after 5 s: {chosen} against cnf {cnf}'
    # without the modification theta learns the catch and keeps it (measured: 1.7x to 21x)
    paper_law = _late_error(make_config(SAG), 'cnf_af2')
    assert np.max(paper_law / cnf) > 5.0, paper_law / cnf


def _digest(values):
    return hashlib.sha256(np.ascontiguousarray(values, dtype=float).tobytes()).hexdigest()[:16]


def _n_joint_paper_arm_torques(cfg, name, ticks=2000):
    settings = {key: cfg[parameter] for key, parameter in TrackingController.SETTINGS.items()}
    ctrl = TrackingController(name, cfg.model, **settings)
    plant = ArmPlant.from_config(cfg, cfg.model, FrictionDisturbance.from_config(cfg, 2))
    reference = Reference.from_config(cfg)
    torques = []
    for k in range(ticks):
        q_ref, qdot_ref, qddot_ref = (a[0].tolist()
                                      for a in reference.series(np.array([k * cfg.dt])))
        state = plant.state
        tau = ctrl.step(state[:2], state[2:], q_ref, qdot_ref, qddot_ref, cfg.dt)
        torques.append(tau)
        plant.step(tau, cfg.dt)
    return torques


def test_the_options_at_their_defaults_give_the_torques_of_before_bit_for_bit():
    paper = make_config({})
    found = {}
    for name in CONTROLLERS:
        found[f'paper/{name}/simulate'] = _digest(simulate(paper, name, 2.0).series.tau)
        found[f'paper/{name}/n_joint'] = _digest(_n_joint_paper_arm_torques(paper, name))
    for key, engine in (('ur5e', 'rk4'), ('ur5e_mujoco', 'mujoco')):
        cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E, 'plant.engine': engine})
        for name in ('cnf', 'cnf_af2'):
            found[f'{key}/{name}/simulate'] = _digest(simulate(cfg, name, 2.0).series.tau)
    assert found == BEFORE


def test_cnf_has_no_compensator_to_modify_and_keeps_the_paper_law():
    cfg = make_config(dict(CHOSEN, **{'fuzzy.projection_bound': 1.0}))
    ctrl = TrackingController.from_config(cfg, 'cnf')
    assert ctrl.is_paper_law and ctrl.paper_arm_row is not None
    assert np.array_equal(simulate(cfg, 'cnf', 1.0).series.tau,
                          simulate(make_config({}), 'cnf', 1.0).series.tau)


def test_a_modified_law_runs_in_the_batch_kernel_and_equals_simulate():
    for given in (CHOSEN, {'fuzzy.projection_bound': 5.0}, {'fuzzy.scaling': 'inertia'}):
        cfg = make_config(given)
        ctrl = TrackingController.from_config(cfg, 'cnf_af2')
        assert not ctrl.is_paper_law and ctrl.paper_arm_row is not None
        entry, = run_batch([cfg], 'cnf_af2', duration=1.0)
        assert entry['metrics']['samples'] == 1000
        single = simulate(cfg, 'cnf_af2', 1.0).summary(cfg)['metrics']
        for key in ('rms_error', 'iae', 'theta_norm_final'):
            assert np.allclose(entry['metrics'][key], single[key], rtol=1e-12, atol=0.0), key
    cfg = make_config(dict(CHOSEN, **{'simulation.command_delay': 0.05}))   # simulate's
    entries = run_batch([cfg, make_config(CHOSEN)], 'cnf_af2', duration=1.0)
    assert entries[0] == simulate(cfg, 'cnf_af2', 1.0).summary(cfg)


def test_the_sag_runs_the_plant_without_torque_before_the_first_tick():
    cfg = make_config({'simulation.command_delay': 0.25,
                       'simulation.initial_position': [0.3, -0.2]})
    result = simulate(cfg, 'cnf', 1.0)
    plant = ArmPlant.from_config(cfg, cfg.model, FrictionDisturbance.from_config(cfg, 2))
    plant.time = -0.25
    for _ in range(250):                 # the oracle: zero torque stepped by hand
        plant.step((0.0, 0.0), cfg.dt)
    assert plant.time == 0.0
    assert np.array_equal(result.series.q[0], plant.state[:2])
    assert np.array_equal(result.series.qdot[0], plant.state[2:])
    assert result.series.t[0] == 0.0 and len(result.series.t) == 1000
    assert np.array_equal(simulate(make_config({}), 'cnf', 1.0).series.q[0], [0.0, 0.0])
    with pytest.raises(ConfigError, match=r"'simulation.command_delay' = -1.0: must be >= 0"):
        make_config({'simulation.command_delay': -1.0})


def test_on_mujoco_the_sag_is_not_recorded_as_a_run_row():
    cfg = make_config(dict(SAG, **{'simulation.command_delay': 0.1}))
    result = simulate(cfg, 'cnf', 0.5)
    assert len(result.series.t) == len(result.series.uncertainty) == 500
    # exact model, no F: the lumped uncertainty of every row is round-off
    assert np.max(np.abs(result.series.uncertainty)) < 1e-6
    assert np.max(np.abs(result.series.qdot[0])) > 0.5          # it did fall


def _closed_loop(cfg, name, seconds, uncertainty=None):
    """Step the controller and the rk4 plant; yield (k, ctrl, state before, F, reference)."""
    model = cfg.model
    uncertainty = uncertainty or FrictionDisturbance.from_config(cfg, model.n_joints)
    ctrl = TrackingController.from_config(cfg, name, model)
    plant = ArmPlant.from_config(cfg, model, uncertainty)
    times = np.arange(int(round(seconds / cfg.dt))) * cfg.dt
    ref_q, ref_qd, ref_qdd = Reference.from_config(cfg).series(times)
    n = model.n_joints
    for k, t in enumerate(times):
        state = np.array(plant.state)
        tau = ctrl.step(state[:n], state[n:], ref_q[k], ref_qd[k], ref_qdd[k], cfg.dt)
        yield (k, ctrl, state, np.asarray(uncertainty.joint_torque(t, state[:n], state[n:])),
               (ref_q[k], ref_qd[k], ref_qdd[k]))
        plant.step(tau, cfg.dt)


def test_the_model_error_is_zero_for_the_exact_model_and_m_inverse_f_otherwise():
    smooth = {'model.source': 'urdf', 'model.urdf': UR5E, 'uncertainty.coulomb': 0.0,
              'fuzzy.modification': 'dead_zone', 'fuzzy.model_error_time_constant': 0.0}
    exact = make_config(dict(smooth, **NO_F))
    for k, ctrl, _, _, _ in _closed_loop(exact, 'cnf_af2', 0.5):
        if k:     # the trapezoidal rule's error only (measured 1.0e-3 at most, on wrist 3)
            assert np.max(np.abs(ctrl.model_error)) < 0.1 * 0.1     # a tenth of the dead zone
    cfg = make_config(smooth)               # viscous friction and d(t): smooth F
    previous = None
    model = cfg.model
    for k, ctrl, state, force, _ in _closed_loop(cfg, 'cnf_af2', 0.5):
        if previous is not None:            # the last tick's f = M^-1 F, at its midpoint
            q_prev, f_prev = previous
            f_now = np.linalg.solve(model.inertia(state[:6]), force)
            assert np.allclose(ctrl.model_error, 0.5 * (f_prev + f_now), rtol=1e-3,
                               atol=1e-3 * (1.0 + np.abs(f_now)))
        previous = (state[:6], np.linalg.solve(model.inertia(state[:6]), force))


def test_inside_the_dead_zone_theta_relaxes_as_exp_of_minus_sigma_t():
    cfg = make_config(dict(NO_F, **CHOSEN, **{'fuzzy.relaxation_rate': 7.0}))
    theta0 = TrackingController.from_config(cfg, 'cnf_af2').theta
    for k, ctrl, _, _, _ in _closed_loop(cfg, 'cnf_af2', 0.3):
        # exact model: the model error is round-off, every joint inside the dead zone
        assert not any(ctrl.adapting)
        assert np.allclose(ctrl.theta, theta0 * math.exp(-7.0 * (k + 1) * cfg.dt),
                           rtol=1e-12, atol=0.0)


def test_the_projection_keeps_theta_in_its_box_in_rad_per_s2_from_the_torque_bound():
    bound = [4.0, 4.0, 2.0, 0.2, 0.2, 0.05]
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E,
                       'fuzzy.projection_bound': bound})
    reference = pinocchio.buildModelFromUrdf(UR5E)
    inertia = np.diag(pinocchio.crba(reference, reference.createData(),
                                     np.asarray(cfg['simulation.initial_position'])))
    box = np.array(bound) / inertia          # the oracle: Pinocchio's M_ii at the first state
    reached = np.zeros(6)
    for _, ctrl, _, _, _ in _closed_loop(cfg, 'cnf_af2', 2.0):
        theta = ctrl.theta
        assert np.all(np.abs(theta) <= box[None, :] * (1.0 + 1e-12))
        reached = np.maximum(reached, np.abs(theta).max(axis=0))
    assert np.any(reached >= box * (1.0 - 1e-12))        # the bound was reached and held


def test_the_projection_is_non_expansive_toward_any_point_of_the_box():
    for _ in range(200):
        bounds = RNG.uniform(0.1, 5.0, 3)
        theta = RNG.normal(0.0, 4.0, (5, 3))
        inside = RNG.uniform(-1.0, 1.0, (5, 3)) * bounds[None, :]
        projected = fuzzy.project_box(theta, bounds)
        assert np.all(np.abs(projected) <= bounds[None, :])
        assert np.linalg.norm(projected - inside) <= np.linalg.norm(theta - inside) + 1e-12
        assert np.array_equal(fuzzy.project_box(projected, bounds), projected)


def test_scaling_gives_each_joint_gamma_times_its_inertia_ratio():
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E, 'fuzzy.scaling': 'inertia',
                       'fuzzy.leakage_k1': 0.05})
    plain = make_config({'model.source': 'urdf', 'model.urdf': UR5E, 'fuzzy.leakage_k1': 0.05})
    reference = pinocchio.buildModelFromUrdf(UR5E)
    state = RNG.uniform(-0.5, 0.5, 30).reshape(5, 6)
    inertia = np.diag(pinocchio.crba(reference, reference.createData(), state[0]))
    scaled = TrackingController.from_config(cfg, 'cnf_af2')
    scaled.step(*state, 1e-3)
    factors = inertia.max() / inertia
    assert factors.max() > 100.0          # s_i c beyond 1 on the light joints: not linear
    # column i is the step of Eq. (10) (by Eq. (D1)) with gamma_i = s_i gamma: that of
    # an unscaled controller whose one gamma is gamma_i
    for i, factor in enumerate(factors):
        one = TrackingController.from_config(make_config({
            'model.source': 'urdf', 'model.urdf': UR5E, 'fuzzy.leakage_k1': 0.05,
            'fuzzy.gamma': plain['fuzzy.gamma'] * factor}), 'cnf_af2')
        one.step(*state, 1e-3)
        assert np.allclose(scaled.theta[:, i], one.theta[:, i], rtol=1e-9, atol=1e-15), i


@pytest.mark.parametrize('name', ['af', 'cnf_af1', 'cnf_af2'])
def test_the_modified_compiled_law_equals_its_equations_in_a_closed_loop(name):
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E, **CHOSEN,
                       'fuzzy.projection_bound': [8.0, 8.0, 4.0, 0.3, 0.3, 0.3],
                       'fuzzy.dead_zone': 1.0, 'model.armature': 0.05})
    oracle = TrackingController.from_config(cfg, name)
    theta, memory, inside, outside = oracle.theta, {}, 0, 0
    for _, ctrl, state, _, reference in _closed_loop(cfg, name, 1.0):
        _, theta = equation_step(oracle, theta, state[:6], state[6:], *reference, cfg.dt,
                                 memory=memory)
        assert np.allclose(ctrl.theta, theta, rtol=1e-8, atol=1e-10)
        assert np.allclose(ctrl.model_error, memory['model_error'], rtol=1e-6, atol=1e-8)
        inside += sum(not a for a in ctrl.adapting)
        outside += sum(ctrl.adapting)
    assert inside and outside           # both branches of the dead zone were taken


def test_the_compiled_offline_loop_with_the_modification_equals_the_step_methods():
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E, **CHOSEN,
                       'fuzzy.projection_bound': 1.0})
    result = simulate(cfg, 'cnf_af2', 1.0)          # the compiled loop (rk4, no drive)
    torques = []
    model = cfg.model
    ctrl = TrackingController.from_config(cfg, 'cnf_af2', model)
    plant = ArmPlant.from_config(cfg, model, FrictionDisturbance.from_config(cfg, 6))
    assert simulation._compiled_parts(ctrl, plant) is not None
    times = np.arange(1000) * cfg.dt
    ref_q, ref_qd, ref_qdd = (a.tolist() for a in Reference.from_config(cfg).series(times))
    for k in range(1000):
        state = plant.state
        tau = ctrl.step(state[:6], state[6:], ref_q[k], ref_qd[k], ref_qdd[k], cfg.dt)
        torques.append(tau)
        plant.step(tau, cfg.dt)
    assert np.array_equal(result.series.tau, np.array(torques))


@pytest.mark.parametrize('name, value, words', [
    ('fuzzy.modification', 'sigma', "'fuzzy.modification' = 'sigma': must be one of none, "
     'dead_zone'),
    ('fuzzy.dead_zone', [-0.1, 0.1], "parameter 'fuzzy.dead_zone'[0] = -0.1: must be >= 0"),
    ('fuzzy.relaxation_rate', 0.0, "parameter 'fuzzy.relaxation_rate' = 0.0: must be > 0"),
    ('fuzzy.projection_bound', [1.0, 2.0, 3.0],
     "parameter 'fuzzy.projection_bound' has 3 entries for 2 joints"),
    ('fuzzy.scaling', 'torque', "'fuzzy.scaling' = 'torque': must be one of none, inertia"),
    ('fuzzy.model_error_time_constant', -0.01,
     "parameter 'fuzzy.model_error_time_constant' = -0.01: must be >= 0"),
])
def test_a_bad_modification_is_refused_in_one_line_naming_the_parameter(name, value, words):
    with pytest.raises(ConfigError) as caught:
        make_config({name: value})
    assert words in str(caught.value) and '\n' not in str(caught.value)


def test_after_a_watchdog_engagement_the_model_error_starts_from_no_evidence():
    """The plant got the safe output, not the law's torque: no model error across the gap."""
    cfg = make_config({'simulation.mode': 'realtime', 'watchdog.timeout': 0.05,
                       'control.controller': 'cnf_af2', **CHOSEN})
    core = GuardedController(cfg, lambda level, text, throttle=None: None)
    core.activate()   # the lifecycle's activate, as the node's spawner asks
    restarts = []
    restart = core.controller.restart_model_error
    core.controller.restart_model_error = lambda: restarts.append(1) or restart()
    joints = list(cfg['joints'])
    for k in range(5):
        core.take_reference(joints, [(k * 1_000_000, [0.0, 0.0], [], [])], k * 1e-3)
        core.take_state((0, k * 1_000_000), joints, [0.3, 0.2], [0.0, 0.0], k * 1e-3)
        assert core.step(k * 1e-3) is not None
    assert core.tick(0.004 + 1.01 * 0.05) == (0.0, 0.0) and restarts == [1]   # engaged
    # the controller: a tick whose velocity the last torque did not make is measured,
    # unless the model error was restarted before it
    ctrl = TrackingController.from_config(cfg)
    for restarted in (False, True):
        ctrl.reset()
        ctrl.step((0.3, 0.2), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
        if restarted:
            ctrl.restart_model_error()
        ctrl.step((0.3, 0.2), (3.0, -2.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 1e-3)
        assert (ctrl.model_error == (0.0, 0.0)) == restarted
        assert any(ctrl.adapting) != restarted
