"""campaign_bench: the single-run sample covers every controller; its scaled time is unbiased."""

import math

from cnf_fuzzy_ros.benchmarks import campaign_bench
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
import numpy as np
import pytest

NAMES = list(CONTROLLERS)


def in_turn(runs):
    """Return the benchmark's controllers, one run each in turn."""
    return [NAMES[i % len(NAMES)] for i in range(runs)]


def shuffled(runs, seed=5):
    """Return a random controller per run (any order the batch might have)."""
    return [NAMES[k] for k in np.random.default_rng(seed).integers(0, len(NAMES), runs)]


@pytest.mark.parametrize('order', [in_turn, shuffled])
@pytest.mark.parametrize('runs', [1, 3, 4, 5, 7, 50, 200, 999, 1000, 1001])
@pytest.mark.parametrize('size', [1, 3, 4, 20, 21])
def test_the_sample_takes_runs_of_every_controller_spread_over_its_runs(order, runs, size):
    names = order(runs)
    sample = campaign_bench.sample_per_controller(names, size)
    assert set(sample) == set(names)                  # no controller left out
    for name, indices in sample.items():
        own = [i for i, other in enumerate(names) if other == name]
        assert indices == sorted(set(indices)) and all(names[i] == name for i in indices)
        # as many as its share of size (at least one), or all it has
        assert len(indices) == min(len(own), max(1, math.ceil(size / len(sample))))
        # evenly spread: no gap between picks (or after the last) above ceil(own / picks)
        positions = [own.index(i) for i in indices] + [len(own)]
        assert max(np.diff(positions)) <= math.ceil(len(own) / len(indices))
    assert sum(map(len, sample.values())) >= min(size, runs)


@pytest.mark.parametrize('runs, size', [(1000, 20), (1001, 20), (7, 3), (50, 1), (2, 20)])
def test_the_scaled_time_equals_the_total_when_each_controller_costs_its_own(runs, size):
    # each controller's runs cost the same, the controllers differ by a factor up to 7:
    # the estimate must then be the exact total, whatever the sample
    cost = dict(zip(NAMES, [1.0, 2.0, 3.0, 7.0]))
    names = in_turn(runs)
    sample = campaign_bench.sample_per_controller(names, size)
    blocks = {name: {'runs': names.count(name), 'runs_timed': len(indices),
                     'wall_s': sum(cost[names[i]] for i in indices)}
              for name, indices in sample.items()}
    total = sum(cost[name] for name in names)
    assert campaign_bench.scaled_to_batch(blocks, 'wall_s') == pytest.approx(total, rel=1e-12)


def test_a_tiny_record_compares_every_controller_with_its_batch_runs():
    record = campaign_bench.run(runs=8, duration=0.05, single_sample=4)
    single = record['single']
    assert single['controllers_compared'] == NAMES
    assert record['sampled_runs_equal_to_simulate'] == '4 of 4'
    for name, block in single['per_controller'].items():
        assert block['runs'] == 2 and block['runs_timed'] == 1
        assert block['equal_to_batch'] == '1 of 1'
        assert [in_turn(8)[i] for i in block['runs_timed_indices']] == [name]
    assert single['scaled_wall_s'] == pytest.approx(
        sum(block['scaled_wall_s'] for block in single['per_controller'].values()))


def test_the_whole_campaign_block_times_the_campaign_it_says():
    """Oracle: the same runs through run_batch with the sampled errors, numpy's p95."""
    import numpy as np
    from cnf_fuzzy_ros.campaigns import montecarlo
    from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
    from cnf_fuzzy_ros.model.robot_model import make_config
    from cnf_fuzzy_ros.sim.batch_simulation import run_batch
    block = campaign_bench.scale_runs(20, 0.5, 0, 10.0, 1)
    paper = block['paper']
    assert (paper['runs'], paper['duration_s'], paper['processes']) == (20, 0.5, 1)
    assert list(paper['rss_mb_at_runs']) == ['2', '10', '20']
    assert all(mb > 0 for mb in paper['rss_mb_at_runs'].values())
    assert paper['peak_rss_mb'] >= max(paper['rss_mb_at_runs'].values())
    assert block['met'] == {'paper': None, 'ur5e': None} and 'ur5e' not in block
    distribution = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path())
    errors = distribution.sample(campaign_bench.SEED, 20)
    cfg = make_config()
    entries = run_batch([cfg] * 20, 'cnf_af2', 0.5, errors)
    ok = np.array([e['metrics']['rms_error'] for e in entries if e['status'] == 'ok'])
    assert paper['diverged'] == 20 - len(ok)
    assert paper['rms_error_p95'] == pytest.approx(np.percentile(ok, 95, axis=0), rel=1e-12)


def test_the_pooled_paper_campaign_and_its_in_process_twin_agree():
    """The same campaign in 2 pool processes and here: the same p95; the pool's memory kept."""
    block = campaign_bench.scale_runs(8, 0.3, 0, 10.0, 2, in_process_runs=8)
    pooled, here = block['paper'], block['paper_in_process']
    assert (pooled['processes'], here['processes']) == (2, 1)
    assert pooled['rms_error_p95'] == here['rms_error_p95']
    assert pooled['diverged'] == here['diverged']
    assert list(pooled['pool_rss_mb_at_runs']) == list(pooled['rss_mb_at_runs'])
    assert all(mb > 50 for mb in pooled['pool_rss_mb_at_runs'].values())   # numpy, numba
    assert pooled['pool_peak_rss_mb'] > 50 and here['pool_peak_rss_mb'] is None
    assert pooled['children_cpu_s'] > 0.0
