"""The MuJoCo benchmark's step measurements run and report what docs/mujoco.md renders."""

import math

from cnf_fuzzy_ros.benchmarks.mujoco_bench import arm_config
from cnf_fuzzy_ros.benchmarks.mujoco_bench import bench_mj_step, bench_plant_step
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.sim.mujoco_plant import plant_for
import mujoco
import numpy as np


def test_the_step_measurements_have_a_median_of_their_rounds():
    for entry in (bench_plant_step('mujoco', True, steps=20, rounds=3),
                  bench_plant_step('rk4', False, steps=20, rounds=3),
                  bench_mj_step(steps=20, rounds=3)):
        assert len(entry['us_rounds']) == 3 and entry['steps_per_round'] == 20
        assert sorted(entry['us_rounds'])[1] == entry['us_median']
        assert all(0.0 < us < math.inf for us in entry['us_rounds'])


def test_the_floor_steps_the_plants_own_model_as_the_plant_does_without_f():
    cfg = arm_config(**{'plant.engine': 'mujoco', 'uncertainty.viscous': 0.0,
                        'uncertainty.coulomb': 0.0, 'uncertainty.disturbance_amplitude': 0.0})
    plant = plant_for(cfg, cfg.model, FrictionDisturbance.from_config(cfg, cfg.n_joints))
    hold = tuple(cfg.model.gravity(plant.state[:6]).tolist())
    m, d = plant.mj_model, plant.mj_data
    start = plant.state
    plant.step(hold, 1e-3)
    after = plant.state
    d.qpos[:], d.qvel[:], d.time = start[:6], start[6:], 0.0
    d.ctrl[:] = hold
    m.opt.timestep = 1e-3
    mujoco.mj_step(m, d)                 # what bench_mj_step times, step for step
    np.testing.assert_array_equal(np.concatenate([d.qpos, d.qvel]), after)
