"""
MuJoCo as the plant engine: speed beside the RK4 plant in the same run, and agreement.

    python -m cnf_fuzzy_ros.benchmarks.mujoco_bench                 # step, offline run, oracle
    python -m cnf_fuzzy_ros.benchmarks.mujoco_bench --ros           # and lockstep over DDS
    python -m cnf_fuzzy_ros.benchmarks.mujoco_bench --ros --out docs/benchmarks/mujoco.json

Prints one JSON document (medians; both engines measured in the same run):

* ``plant_step_us``: one plant step (1 ms, one substep) on the UR5e of
  config/robots/ur5e.urdf held near its initial position, with the any-arm F and
  without F, for plant.engine mujoco (sim/mujoco_plant.py) and rk4 (sim/plant.py);
  the median over rounds of the mean step time of a round; ``mj_step_alone``, MuJoCo's
  own ``mj_step`` on the same model and data (no F), the floor of the mujoco step.
* ``offline_ur5e``: simulate() of cnf_af2 on the UR5e for simulation.duration (20 s),
  wall time of the loop and its real-time factor (simulated / wall), each engine.
* ``lockstep_ur5e`` (``--ros``): the UR5e lockstep run over DDS of
  benchmarks/ros_bench.py (plant here, trajectory generator and controller as
  processes), steps per second, each engine.
* ``oracle``: the measurements test/unit/test_mujoco_plant.py bounds: the largest
  |M_mujoco - M_pinocchio| and |qfrc_bias - nonLinearEffects| over 200 random states,
  and the largest |q_mujoco - q_rk4| of the 20 s closed loop (cnf, rho = 0, no F, no
  drive, an initial error of 0.2 rad and 0.3 rad/s), on the UR5e and paper_arm.urdf.
* ``with_f``: the same comparison with F (no Coulomb term) on the paper arm and the
  UR5e, and the paper scenario (cnf_af2, all of F) on both engines (with_f_agreement).

``machine`` is evaluation.provenance.machine_block() (platform, processor, commit),
``command`` the command line, ``targets`` the goals and ``met`` which were met.
"""

import argparse
import gc
import math
import os
import statistics
import sys
import time

from cnf_fuzzy_ros.benchmarks.bench import emit_record, out_problem
from cnf_fuzzy_ros.evaluation.provenance import machine_block
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_files import robot_file, SOURCE_ROOT
from cnf_fuzzy_ros.sim.mujoco_plant import plant_for
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np

ENGINES = ('mujoco', 'rk4')
#: Goals of issue 20, item 1: a ceiling for the step, floors for the rates.
TARGETS = {'mujoco_plant_step_us': 10.0, 'mujoco_offline_real_time_factor': 20.0,
           'mujoco_lockstep_steps_per_s': 1000.0,
           'oracle_max_abs_dq_rad': 1e-8, 'oracle_max_abs_dm': 1e-9,
           'oracle_max_abs_dbias': 1e-9}
AT_LEAST = frozenset({'mujoco_offline_real_time_factor', 'mujoco_lockstep_steps_per_s'})
NO_F = {'uncertainty.viscous': 0.0, 'uncertainty.coulomb': 0.0,
        'uncertainty.disturbance_amplitude': 0.0}
ARMS = {'ur5e': 'ur5e.urdf', 'paper_arm': 'paper_arm.urdf'}


def arm_config(arm='ur5e', **values):
    """Return the Config of a shipped URDF (any-arm defaults) with ``values``."""
    return make_config({'model.source': 'urdf', 'model.urdf': robot_file(ARMS[arm]), **values})


def timed_rounds(reset, step, arguments, steps, rounds):
    """
    Return {us_median, us_rounds, steps_per_round}: ``steps`` calls ``step(*arguments)``.

    ``reset()`` puts the state back before each round; the collector is off while timing,
    and the loop calls ``step`` directly (no wrapper in the timed call).
    """
    means = []
    collecting = gc.isenabled()
    gc.disable()
    try:
        for _ in range(rounds):
            reset()
            begin = time.perf_counter()
            for _ in range(steps):
                step(*arguments)
            means.append((time.perf_counter() - begin) / steps * 1e6)
    finally:
        if collecting:
            gc.enable()
    return {'us_median': round(statistics.median(means), 3),
            'us_rounds': [round(m, 3) for m in means], 'steps_per_round': steps}


def bench_plant_step(engine, with_f, steps=2000, rounds=7):
    """Return the median over ``rounds`` of the mean step time [us] of one plant."""
    cfg = arm_config(**{'plant.engine': engine, **({} if with_f else NO_F)})
    plant = plant_for(cfg, cfg.model, FrictionDisturbance.from_config(cfg, cfg.n_joints))
    start = plant.state
    hold = tuple(cfg.model.gravity(start[:cfg.n_joints]).tolist())   # G(q0): it stays near q0
    plant.step(hold, 1e-3)         # warm up (the rk4 plant's compiled kernels)

    def reset():
        plant.state, plant.time = start, 0.0
    return timed_rounds(reset, plant.step, (hold, 1e-3), steps, rounds)


def bench_mj_step(steps=2000, rounds=7):
    """
    Return the median step time [us] of MuJoCo's own ``mj_step`` on the plant's model.

    The floor of the mujoco plant step: the same MjModel and MjData (RK4, one substep of
    1 ms, no F), ctrl = G(q0), nothing of the plant's own (clamp, F, state read-back).
    """
    import mujoco
    cfg = arm_config(**{'plant.engine': 'mujoco', **NO_F})
    plant = plant_for(cfg, cfg.model, FrictionDisturbance.from_config(cfg, cfg.n_joints))
    m, d = plant.mj_model, plant.mj_data
    d.ctrl[:] = cfg.model.gravity(plant.state[:cfg.n_joints])
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    m.opt.timestep = 1e-3
    mujoco.mj_step(m, d)

    def reset():
        d.qpos[:], d.qvel[:], d.time = qpos, qvel, 0.0
    return timed_rounds(reset, mujoco.mj_step, (m, d), steps, rounds)


def bench_offline(engine, repeats=3, controller='cnf_af2'):
    """Return the offline UR5e run's loop wall time and real-time factor (median of repeats)."""
    cfg = arm_config(**{'plant.engine': engine})
    duration = float(cfg['simulation.duration'])
    results = [simulate(cfg, controller, duration) for _ in range(repeats)]
    walls = [r.wall_time for r in results]
    median = statistics.median(walls)
    return {'controller': controller, 'duration_s': duration, 'status': results[-1].status,
            'wall_s_median': round(median, 4), 'wall_s_runs': [round(w, 4) for w in walls],
            'real_time_factor': round(duration / median, 1)}


def bench_lockstep(engine, duration=20.0):
    """Return ros_bench's UR5e lockstep run over DDS with ``plant.engine`` (needs rclpy)."""
    from cnf_fuzzy_ros.benchmarks import ros_bench
    import tempfile
    env = ros_bench.environment()
    model = dict(ros_bench.ur5e_model(), **{'plant.engine': engine})
    with tempfile.TemporaryDirectory(prefix='mujoco_bench_') as logs:
        run = ros_bench.run_plant(None, 'lockstep', duration, env,
                                  os.path.join(logs, engine), model=model)
    keep = ('joints', 'duration_s', 'periods', 'answered', 'missed', 'wall_s', 'steps_per_s',
            'simulated_per_wall', 'state_to_command_ms')
    return {key: run[key] for key in keep}


def oracle_terms(arm, states=200, seed=20):
    """Return the largest |dM| and |dbias| of MuJoCo against Pinocchio over random states."""
    import mujoco
    import pinocchio
    cfg = arm_config(arm, **{'plant.engine': 'mujoco'})
    plant = plant_for(cfg, cfg.model, FrictionDisturbance.from_config(cfg, cfg.n_joints))
    m, d = plant.mj_model, plant.mj_data
    model = pinocchio.buildModelFromUrdf(robot_file(ARMS[arm]))
    data = model.createData()
    rng = np.random.default_rng(seed)
    inertia = np.zeros((m.nv, m.nv))
    worst_m = worst_bias = 0.0
    for _ in range(states):
        q = rng.uniform(-math.pi, math.pi, m.nv)
        qdot = rng.uniform(-3.0, 3.0, m.nv)
        d.qpos[:], d.qvel[:] = q, qdot
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, inertia)
        configuration = []
        for joint, angle in zip(model.joints[1:], q):
            configuration += [math.cos(angle), math.sin(angle)] if joint.nq == 2 else [angle]
        configuration = np.array(configuration)
        upper = np.triu(pinocchio.crba(model, data, configuration))
        worst_m = max(worst_m, float(np.abs(inertia - upper - np.triu(upper, 1).T).max()))
        bias = pinocchio.nonLinearEffects(model, data, configuration, qdot)
        worst_bias = max(worst_bias, float(np.abs(d.qfrc_bias - bias).max()))
    return worst_m, worst_bias


def oracle_closed_loop(arm, duration=20.0):
    """Return the largest |q_mujoco - q_rk4| [rad] of the smooth closed loop, and its walls."""
    base = arm_config(arm)
    start = [x + 0.2 for x in base['simulation.initial_position']]
    series, walls = {}, {}
    for engine in ENGINES:
        cfg = arm_config(arm, **NO_F, **{
            'plant.engine': engine, 'control.rho_amplitude': 0.0,
            'simulation.initial_position': start, 'simulation.initial_velocity': 0.3})
        result = simulate(cfg, 'cnf', duration)
        series[engine], walls[engine] = result.series, round(result.wall_time, 4)
    return float(np.abs(series['mujoco'].q - series['rk4'].q).max()), walls


def with_f_agreement(duration=20.0):
    """
    Return how far MuJoCo's F (viscous as damping, the rest sampled) moves q from the rk4's.

    cnf with rho = 0 and the configured F but no Coulomb term (a smooth run: sgn() would
    make the two runs part at the first zero crossing of a rate), 20 s, on the paper arm
    (model.source paper: printed G through the reading correction) and the UR5e; and
    the paper scenario itself (cnf_af2, every term of F) as the RMS errors of each engine.
    """
    out = {}
    for arm, values in (('paper', {}), ('ur5e', {'model.source': 'urdf',
                                                 'model.urdf': robot_file(ARMS['ur5e'])})):
        q = {}
        for engine in ENGINES:
            cfg = make_config(dict(values, **{'plant.engine': engine,
                                              'control.rho_amplitude': 0.0,
                                              'uncertainty.coulomb': 0.0}))
            q[engine] = simulate(cfg, 'cnf', duration).series.q
        out[arm] = {'max_abs_dq_rad': float(np.abs(q['mujoco'] - q['rk4']).max())}
    scenario = {}
    for engine in ENGINES:
        cfg = make_config({'plant.engine': engine})
        entry = simulate(cfg, 'cnf_af2', duration).summary(cfg)
        scenario[engine] = {key: entry['metrics'][key] for key in (
            'rms_error', 'max_abs_error_after_5s', 'rms_compensation_error')}
        scenario[engine]['status'] = entry['status']
    out['paper_scenario_cnf_af2'] = scenario
    return out


def oracle():
    """Return the agreement measurements of both arms."""
    out = {'states': 200, 'closed_loop': {'controller': 'cnf', 'rho_amplitude': 0.0,
                                          'duration_s': 20.0, 'initial_error_rad': 0.2,
                                          'initial_velocity_rad_s': 0.3}}
    for arm in ARMS:
        dm, dbias = oracle_terms(arm)
        dq, walls = oracle_closed_loop(arm)
        out[arm] = {'max_abs_dm': dm, 'max_abs_dbias': dbias, 'max_abs_dq_rad': dq,
                    'closed_loop_wall_s': walls}
    return out


def run(ros=False, quick=False):
    """Measure everything; returns the JSON document."""
    steps, rounds = (500, 3) if quick else (2000, 7)
    document = {'machine': machine_block(),
                'command': 'python -m cnf_fuzzy_ros.benchmarks.mujoco_bench '
                           + ' '.join(sys.argv[1:]),
                'urdf': os.path.relpath(robot_file(ARMS['ur5e']), SOURCE_ROOT),
                'targets': TARGETS}
    document['plant_step_us'] = {
        engine: {label: bench_plant_step(engine, with_f, steps, rounds)
                 for label, with_f in (('with_f', True), ('without_f', False))}
        for engine in ENGINES}
    document['plant_step_us']['mujoco']['mj_step_alone'] = bench_mj_step(steps, rounds)
    document['offline_ur5e'] = {engine: bench_offline(engine, 1 if quick else 3)
                                for engine in ENGINES}
    if ros:
        document['lockstep_ur5e'] = {engine: bench_lockstep(engine, 3.0 if quick else 20.0)
                                     for engine in ENGINES}
    document['oracle'] = oracle()
    document['with_f'] = with_f_agreement()
    step, offline = document['plant_step_us'], document['offline_ur5e']
    summary = {
        'mujoco_plant_step_us': step['mujoco']['with_f']['us_median'],
        'mujoco_plant_step_without_f_us': step['mujoco']['without_f']['us_median'],
        'mujoco_mj_step_alone_us': step['mujoco']['mj_step_alone']['us_median'],
        'rk4_plant_step_us': step['rk4']['with_f']['us_median'],
        'rk4_plant_step_without_f_us': step['rk4']['without_f']['us_median'],
        'mujoco_offline_real_time_factor': offline['mujoco']['real_time_factor'],
        'rk4_offline_real_time_factor': offline['rk4']['real_time_factor'],
        'oracle_max_abs_dq_rad': max(document['oracle'][arm]['max_abs_dq_rad'] for arm in ARMS),
        'oracle_max_abs_dm': max(document['oracle'][arm]['max_abs_dm'] for arm in ARMS),
        'oracle_max_abs_dbias': max(document['oracle'][arm]['max_abs_dbias'] for arm in ARMS),
    }
    if ros:
        summary['mujoco_lockstep_steps_per_s'] = document['lockstep_ur5e']['mujoco'][
            'steps_per_s']
        summary['rk4_lockstep_steps_per_s'] = document['lockstep_ur5e']['rk4']['steps_per_s']
    summary['met'] = {name: (summary[name] >= goal if name in AT_LEAST else summary[name] <= goal)
                      for name, goal in TARGETS.items() if name in summary}
    document['summary'] = summary
    document['machine']['load_average_end'] = [round(v, 2) for v in os.getloadavg()]
    return document


def main(argv=None):
    parser = argparse.ArgumentParser(prog='mujoco_bench', description=__doc__.split('\n')[1])
    parser.add_argument('--ros', action='store_true', help='also the UR5e lockstep over DDS')
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke run)')
    parser.add_argument('--out', metavar='PATH', help='also write the JSON record here')
    args = parser.parse_args(argv)
    problem = out_problem(args.out) if args.out else None
    if problem:
        print(f'mujoco_bench: {problem}', file=sys.stderr)
        return 2
    document = run(args.ros, args.quick)
    return emit_record(document, args.out, 'mujoco_bench')


if __name__ == '__main__':
    sys.exit(main())
