"""
A campaign on real Dask workers: `dask scheduler` and two `dask worker` processes.

Started with the CLIs of ``distributed`` on 127.0.0.1, as on a cluster.  Both workers run
chunks (the campaign JSON says which ran each), the results equal an in-process run, and
a worker killed mid-campaign loses nothing: Dask runs its chunks again on the other one,
and the JSON names the lost worker.  Every process started here is killed at the end.
"""

import contextlib
import json
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

from cnf_fuzzy_ros.apps import montecarlo as montecarlo_app

DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
#: A campaign of many short chunks (seconds in all), so a worker dies with chunks to do.
CAMPAIGN = ['--controller', 'cnf_af2', '--runs', '60', '--duration', '2', '--seed', '11',
            '--chunk-size', '1']


@contextlib.contextmanager
def dask_cluster(tmp_path, workers=2, timeout=40.0):
    """Start `dask scheduler` and ``workers`` `dask worker` processes; yield (address, pids)."""
    scheduler_file = tmp_path / 'scheduler.json'
    logs = []
    processes = []

    def start(*arguments, name):
        log = open(tmp_path / f'{name}.log', 'w')
        logs.append(log)
        processes.append(subprocess.Popen(
            [DASK, *arguments], stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            env={**os.environ, 'DASK_DISTRIBUTED__WORKER__DAEMON': 'False'}))
        return processes[-1]
    try:
        start('scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
              '--scheduler-file', str(scheduler_file), name='scheduler')
        deadline = time.monotonic() + timeout
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert time.monotonic() < deadline, 'the scheduler wrote no address'
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())['address']
        worker_pids = [start('worker', '--scheduler-file', str(scheduler_file),
                             '--host', '127.0.0.1', '--nthreads', '1', '--no-nanny',
                             '--no-dashboard', name=f'worker{k}').pid
                       for k in range(workers)]
        from distributed import Client
        with Client(address, timeout=timeout, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=timeout)
        yield address, worker_pids
    finally:
        for process in processes:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)
        for log in logs:
            log.close()


def _worker_of_pid(client, pid):
    """Return the address of the worker in process ``pid`` (each worker says its pid)."""
    return next(address for address, worker_pid in client.run(os.getpid).items()
                if worker_pid == pid)


def _campaign(arguments, json_path):
    assert montecarlo_app.main([*arguments, '--json', str(json_path)]) == 0
    return json.loads(json_path.read_text())


def _two_workers_then_one_killed(tmp_dir):
    tmp_path = pathlib.Path(tmp_dir)
    here = _campaign(CAMPAIGN, tmp_path / 'here.json')    # compiles the batch kernel if cold
    assert here['campaign']['placement']['chunks_per_worker'] == {'this process': 60}
    start = time.monotonic()
    with dask_cluster(tmp_path) as (address, pids):
        both = _campaign([*CAMPAIGN, '--scheduler', address], tmp_path / 'both.json')
        placement = both['campaign']['placement']
        assert both['results'] == here['results']
        assert len(placement['workers_at_start']) == 2 and placement['lost_workers'] == []
        assert set(placement['chunks_per_worker']) == set(placement['workers_at_start'])
        assert all(n > 0 for n in placement['chunks_per_worker'].values())
        assert sum(placement['chunks_per_worker'].values()) == 60

        # the second campaign: kill one worker once it is running a chunk of it
        from distributed import Client
        done = {}
        runner = threading.Thread(target=lambda: done.update(document=_campaign(
            [*CAMPAIGN, '--scheduler', address], tmp_path / 'killed.json')))
        with Client(address, timeout=20, set_as_default=False) as client:
            victim = _worker_of_pid(client, pids[1])
            runner.start()
            deadline = time.monotonic() + 40
            while not any(str(key).startswith('map_runs-')
                          for key in client.processing().get(victim, ())):
                assert runner.is_alive() and time.monotonic() < deadline, \
                    'the campaign ended before the worker got a chunk'
                time.sleep(0.01)
            os.kill(pids[1], signal.SIGKILL)
            runner.join(60)
        assert not runner.is_alive() and 'document' in done
        killed = done['document']
        assert killed['results'] == here['results']
        placement = killed['campaign']['placement']
        assert placement['lost_workers'] == [victim]
        assert victim in placement['workers_at_start']
        assert placement['workers_at_end'] == [w for w in placement['workers_at_start']
                                               if w != victim]
        assert sum(placement['chunks_per_worker'].values()) == 60
    elapsed = time.monotonic() - start
    assert elapsed < 60, f'issue 23: the worker tests take under 60 s (took {elapsed:.0f} s)'


def test_real_dask_workers_both_run_chunks_and_a_killed_one_loses_nothing(tmp_path):
    # in a fresh interpreter, as a user's cnf_fuzzy_montecarlo --scheduler starts (see
    # test_scale_out: Dask's IO loop inside the whole suite's process)
    child = multiprocessing.get_context('spawn').Process(
        target=_two_workers_then_one_killed, args=(str(tmp_path),))
    child.start()
    child.join(300)           # a cold Numba cache compiles the batch kernel first
    if child.is_alive():
        child.kill()
        child.join()
    assert child.exitcode == 0, f'the worker check exited with {child.exitcode} (stderr above)'
