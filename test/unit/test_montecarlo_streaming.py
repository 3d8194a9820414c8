"""
Campaign results streamed to disk (campaigns.run_store), in a process pool, with progress.

Oracles: the rows read back are the dicts written (in any chunk order); the percentiles
from the file are numpy's on the whole in-memory array; a campaign in two processes
equals the same campaign in this process and the runs of sim.simulation.simulate one by
one; tracemalloc shows the streamed path holding nothing per run.
"""

import io
import os
import random
import tracemalloc

from cnf_fuzzy_ros.apps import montecarlo as montecarlo_app
from cnf_fuzzy_ros.campaigns import montecarlo, run_store, scale_out
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.params.parameter_files import robot_file, UR5E_URDF
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np
import pytest


def _fake_result(rng, n_joints, run):
    """Return a run result as run_chunk gives: some diverged, some metrics missing."""
    diverged = rng.random() < 0.2
    result = {'status': 'diverged' if diverged else 'ok', 'metrics': {
        key: [None if (key == 'max_abs_error_after_5s' and run % 7 == 0) else
              rng.lognormvariate(0.0, 1.0) for _ in range(n_joints)]
        for key in run_store.METRICS}}
    if diverged:
        result['diverged_at'] = float(rng.uniform(0, 5))
        result['reason'] = rng.choice(['|q| > 100 rad or not finite',
                                       '|qdot| > 1000 rad/s or not finite'])
    return result


def test_rows_written_in_any_chunk_order_read_back_as_written(tmp_path):
    rng = random.Random(5)
    pairs, runs, n = 3, 41, 6
    results = [_fake_result(rng, n, k % runs) for k in range(pairs * runs)]
    store = run_store.RunStore(str(tmp_path / 'runs.npy'), pairs, runs, n)
    chunks = list(scale_out.iter_chunks(montecarlo.Items(pairs, runs), 9))
    rng.shuffle(chunks)                  # as chunks finish on a cluster
    assert store.missing() == pairs * runs
    for first, chunk in chunks:
        store.write(first, results[first:first + len(chunk)])
    assert store.missing() == 0
    by_pair = store.by_pair()
    assert [list(by_pair[p]) for p in range(pairs)] == \
        [results[p * runs:(p + 1) * runs] for p in range(pairs)]
    assert by_pair[1][5] == results[runs + 5] and by_pair[2][-1] == results[-1]
    store.close()
    assert np.load(tmp_path / 'runs.npy').shape == (pairs * runs,)    # a plain .npy


def test_percentiles_from_the_file_are_numpys_on_the_whole_array(tmp_path):
    rng = random.Random(9)
    pairs, runs, n = 2, 300, 2
    results = [_fake_result(rng, n, k % runs) for k in range(pairs * runs)]
    store = run_store.RunStore(None, pairs, runs, n)           # a temporary file
    for first, chunk in scale_out.iter_chunks(montecarlo.Items(pairs, runs), 64):
        store.write(first, results[first:first + len(chunk)])
    for p in range(pairs):
        mine = results[p * runs:(p + 1) * runs]
        ok = [r for r in mine if r['status'] == 'ok']
        _, diverged, stats = montecarlo.pair_statistics(store.runs_of(p))
        assert diverged == len(mine) - len(ok)
        for key in run_store.METRICS:
            whole = np.array([[np.nan if v is None else v for v in r['metrics'][key]]
                              for r in ok])
            for name, q in montecarlo.PERCENTILES:
                for j in range(n):
                    column = whole[:, j]
                    expected = None if np.isnan(column).any() else \
                        float(np.percentile(column, q))
                    assert stats[key][name][j] == expected       # exactly numpy's
            # and the in-memory path of summarise gives the same
            assert stats[key] == montecarlo.percentiles([r['metrics'][key] for r in ok])
    path = store.path
    store.close()
    assert not os.path.exists(path)      # a temporary store removes its file


def _rows(chunk):
    return [{'status': 'ok', 'metrics': {key: [float(i), float(i) + 0.5]
                                         for key in run_store.METRICS}} for i in chunk]


def test_streamed_results_hold_nothing_per_run_while_the_list_does(tmp_path):
    items = range(20000)
    tracemalloc.start()
    try:
        store = run_store.RunStore(str(tmp_path / 'runs.npy'), 1, len(items), 2)
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        scale_out.map_runs(_rows, items, 500,
                           sink=lambda first, chunk, results: store.write(first, results))
        streamed = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        kept = scale_out.map_runs(_rows, items, 500)
        listed = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert len(kept) == len(items) and store.missing() == 0
    # a chunk's dicts at a time, against every run's dict (~ 1 kB each)
    assert streamed < 2e6 and listed > 10e6, (streamed, listed)


def _pid(chunk):
    return [(x, os.getpid()) for x in chunk]


def test_a_process_pool_returns_every_chunk_in_order_from_other_processes():
    placement = scale_out.Placement()
    seen = []
    results = scale_out.map_runs(_pid, range(23), 4, processes=2, placement=placement,
                                 progress=lambda done, total, eta: seen.append(done))
    assert [x for x, _ in results] == list(range(23))
    assert os.getpid() not in {pid for _, pid in results}
    assert sum(placement.chunks_per_worker().values()) == 6 and seen[-1] == 23
    assert all(worker.startswith('local process ') for worker in placement.chunks_per_worker())


def _threads(chunk):
    import numba
    return [(numba.get_num_threads(), os.environ.get('OPENBLAS_NUM_THREADS')) for _ in chunk]


def test_a_pool_process_runs_one_numba_and_one_blas_thread():
    """N processes are the parallelism: none of them starts a pool of threads of its own."""
    import numba
    results = scale_out.map_runs(_threads, range(4), 1, processes=2)
    assert results == [(1, '1')] * 4
    assert numba.get_num_threads() == numba.config.NUMBA_NUM_THREADS   # this one untouched


def test_a_pool_process_that_imported_numba_first_still_compiles_on_one_thread():
    """A spawned process imports the parent's main module first: numba may be loaded."""
    import subprocess
    import sys
    code = ('import numba, numpy\n'
            'from cnf_fuzzy_ros.campaigns.scale_out import one_thread_per_process\n'
            'one_thread_per_process()\n'
            'total = numba.njit(parallel=True)(lambda a: a.sum())(numpy.ones(1000))\n'
            'print(numba.get_num_threads(), total)\n')
    env = {k: v for k, v in os.environ.items() if not k.endswith('_NUM_THREADS')}
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ['1', '1000.0']


def test_paper_arm_campaign_in_two_processes_equals_in_process():
    """The batch kernel (Numba threads here, one thread a process there): the same results."""
    distribution = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path())
    campaign = montecarlo.make_campaign([montecarlo.config_source(None)], 'cnf_af2', 6, 0.5,
                                        3, distribution)
    pooled = montecarlo.run_campaign(campaign, 2, processes=2)
    here = montecarlo.run_campaign(campaign, 6)
    assert list(pooled[0]) == list(here[0])


@pytest.mark.parametrize('bad', [0, -2, 1.5])
def test_bad_process_count_is_refused(bad):
    with pytest.raises(Exception, match='--processes'):
        scale_out.map_runs(_pid, range(3), 1, processes=bad)


def test_ur5e_campaign_in_two_processes_equals_in_process_and_single_runs():
    """The per-run (Pinocchio) path: same results in a pool; oracle: simulate one by one."""
    distribution = ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path())
    source = montecarlo.config_source(None, robot_file(UR5E_URDF))
    campaign = montecarlo.make_campaign([source], 'cnf_af2', 4, 0.3, 2, distribution)
    pooled = montecarlo.run_campaign(campaign, 1, processes=2)
    here = montecarlo.run_campaign(campaign, 3)
    assert list(pooled[0]) == list(here[0])
    cfg = source.config()
    for run, result in enumerate(here[0]):
        single = simulate(cfg, 'cnf_af2', 0.3,
                          model_error=campaign.model_error(run)).summary(cfg)
        assert result['status'] == single['status']
        for key in montecarlo.METRICS:
            assert result['metrics'][key] == single['metrics'][key]
    assert montecarlo.summarise(campaign, pooled) == montecarlo.summarise(campaign, here)


class _Log(io.StringIO):
    def isatty(self):
        return False


def test_progress_gives_rate_and_eta_and_is_throttled_in_a_log(monkeypatch):
    now = [1000.0]
    monkeypatch.setattr(montecarlo_app.time, 'monotonic', lambda: now[0])
    stream = _Log()
    report = montecarlo_app._progress_printer(stream)
    for second in range(1, 101):         # 100 s, 10 runs a second, one call a second
        now[0] = 1000.0 + second
        report(10 * second, 1000, 100.0 - second)
    lines = stream.getvalue().splitlines()
    # the first, then one every 30 s in a log, and the last
    assert len(lines) == 5, lines
    assert lines[0].endswith('runs 10/1000 (1 %), 10.0 runs/s, ETA 1 min 39 s')
    assert lines[-1].endswith('runs 1000/1000 (100 %), 10.0 runs/s, ETA 0 s')
    assert scale_out.format_progress(120, 1000, 65.2, 1234.4) == \
        'runs 120/1000 (12 %), 1234 runs/s, ETA 1 min 5 s'


def test_items_index_as_a_sequence_does():
    """Items against the list of (pair, run) tuples it stands for, indices and slices."""
    items, listed = run_store.Items(2, 3), [(p, r) for p in range(2) for r in range(3)]
    assert [items[k] for k in range(-6, 6)] == [listed[k] for k in range(-6, 6)]
    assert items[1:5] == listed[1:5] and items[::-2] == listed[::-2]
    for bad in (6, -7):
        with pytest.raises(IndexError):
            items[bad]
