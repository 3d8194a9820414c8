"""
The floor under a paper-arm campaign's run (benchmarks/campaign_floor.py).

Oracles: the call counts from the paper configuration (one exp per fuzzy set, per
joint's rho, the leakage's e^c) and from the RK4 (four stages and the law's own terms);
the wall time of N runs on k cores recomputed from the per-run CPU times.
"""

from cnf_fuzzy_ros.benchmarks import campaign_floor
from cnf_fuzzy_ros.model.robot_model import make_config
import pytest


def test_the_call_counts_are_the_paper_arms():
    cfg = make_config()
    joints = len(cfg['joints'])
    assert campaign_floor.EXPS_PER_TICK == joints + len(cfg['fuzzy.centers']) + 1
    assert campaign_floor.ARM_TERMS_PER_TICK == 1 + 4


def test_the_floor_is_timed_and_scaled_to_the_campaign():
    from cnf_fuzzy_ros.campaigns import montecarlo
    from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
    errors = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path()).sample(
        0, 3, n_joints=2)
    floor = campaign_floor.measure(200, errors, rounds=2)
    assert floor['runs_timed'] == 3
    assert floor['libm_cpu_s_per_run'] > 0.0 and floor['noise_cpu_s_per_run'] > 0.0
    assert floor['libm_calls_per_tick'] == {'sincos': 5, 'cos': 5, 'exp': 8}
    per_run = floor['libm_cpu_s_per_run'] + floor['noise_cpu_s_per_run']
    assert campaign_floor.floor_wall_s(floor, 1000, 2) == pytest.approx(per_run * 500)
