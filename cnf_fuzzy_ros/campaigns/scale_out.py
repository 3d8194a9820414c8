"""
Scale a campaign out: apply a function to chunks of runs, in-process or on a Dask cluster.

    results = map_runs(run_chunk, items, chunk_size=50)                        # this process
    results = map_runs(run_chunk, items, 50, processes=2)                      # 2 processes
    results = map_runs(run_chunk, items, 50, scheduler='tcp://10.0.0.5:8786')  # a cluster
    map_runs(run_chunk, items, 50, sink=store_chunk)    # each chunk handed on, none kept

``run_chunk(chunk) -> list`` gets a list of consecutive items and returns one result per
item.  It must be a pure function of its chunk (each run carries its own seed), so the
results are the same whatever the chunking, the number of workers or the order in which
they finish; :func:`map_runs` returns them in item order, or hands each chunk's results
to a ``sink`` as the chunk finishes (campaigns.run_store writes them to disk, so a long
campaign keeps nothing per run).  On a cluster the function and its chunks are pickled
(cloudpickle) to the workers, which must have this package; in a local process pool
(pickle, spawned processes) likewise.

Where the chunks ran is recorded when a :class:`Placement` is given: the worker that
returned each chunk, the workers the scheduler knew at the start and at the end, and
those lost in between (a killed worker's chunks are run again by Dask on another one,
with the same results, since a chunk is a pure function of its items).
"""

import contextlib
import os
import time
import uuid

from cnf_fuzzy_ros.params.parameter_spec import ConfigError


def connect_timeout():
    """
    Return Dask's connect timeout [s]: ``distributed.comm.timeouts.connect`` (30 s default).

    Set it like any Dask setting, e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``.
    """
    import dask
    from dask.utils import parse_timedelta
    return float(parse_timedelta(dask.config.get('distributed.comm.timeouts.connect'), 's'))


class SchedulerUnreachable(ConfigError):
    """No Dask scheduler answered at the address within the timeout (a bad ``--scheduler``)."""

    def __init__(self, address, timeout, detail=''):
        self.address, self.timeout = address, timeout
        super().__init__([f'--scheduler {address}: no Dask scheduler reachable within '
                          f'{timeout:g} s' + (f' ({detail})' if detail else '')])


def connect(address, timeout=None):
    """
    Return a ``distributed.Client`` connected to the scheduler at ``address``.

    ``timeout`` [s]: None for :func:`connect_timeout`.  Raises
    :class:`SchedulerUnreachable` when the address is malformed or no scheduler answers
    within ``timeout`` seconds (Dask raises OSError 'Timed out trying to connect').
    """
    from distributed import Client
    timeout = connect_timeout() if timeout is None else float(timeout)
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except ValueError as error:     # e.g. "missing port number in address"
        raise SchedulerUnreachable(address, timeout, f'not an address: {error}') from None
    except (OSError, TimeoutError) as error:
        raise SchedulerUnreachable(address, timeout, str(error).split('\n')[0]) from None


@contextlib.contextmanager
def local_cluster(n_workers=2):
    """
    Start a LocalCluster on 127.0.0.1 only; yields its scheduler address, then shuts it down.

    One single-threaded worker process per worker (the simulations hold the GIL), no
    dashboards; the scheduler's HTTP routes (health, metrics), which Dask starts even
    without a dashboard and would put on port 8787, go on a free localhost port.
    """
    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None,
                           worker_dashboard_address=None,
                           scheduler_kwargs={'dashboard_address': '127.0.0.1:0'})
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def chunks_of(items, chunk_size):
    """Split ``items`` into consecutive lists of at most ``chunk_size`` items."""
    return list(iter_chunks(items, chunk_size))


def _checked_size(chunk_size):
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise ConfigError([f'--chunk-size {chunk_size}: must be an integer >= 1'])
    return int(chunk_size)


def iter_chunks(items, chunk_size):
    """
    Yield (first item index, list of at most ``chunk_size`` consecutive items).

    ``items`` is a sequence (a list, a range, campaigns.montecarlo's lazy items): only
    the chunk being yielded is built, so a long campaign is never one list of items.
    """
    size = _checked_size(chunk_size)
    for first in range(0, len(items), size):
        yield first, list(items[first:first + size])


class ProgressClock:
    """Done/total counts with the elapsed time, the rate and a linear ETA, for progress."""

    def __init__(self, total, callback):
        self.total, self.done, self.callback = total, 0, callback
        self.start = time.perf_counter()

    @property
    def rate(self):
        """Return the items done per second so far (None before the first)."""
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if self.done and elapsed > 0.0 else None

    def advance(self, count):
        """Count ``count`` more items done and tell the callback (done, total, eta [s])."""
        self.done += count
        if self.callback is None:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed * (self.total - self.done) / self.done if self.done else None
        self.callback(self.done, self.total, eta)


def format_progress(done, total, eta, rate=None):
    """
    Return one progress line: 'runs 120/1000 (12 %), 85.3 runs/s, ETA 1 min 5 s'.

    ``rate`` [runs/s]: None leaves it out.
    """
    if eta is None:
        when = 'ETA unknown'
    elif eta >= 60.0:
        when = f'ETA {int(eta // 60)} min {int(eta % 60)} s'
    else:
        when = f'ETA {eta:.0f} s'
    speed = '' if rate is None else f'{rate:.{1 if rate < 100 else 0}f} runs/s, '
    return f'runs {done}/{total} ({100.0 * done / max(total, 1):.0f} %), {speed}{when}'


class Placement:
    """
    Where the chunks of one :func:`map_runs` call ran (its ``placement`` argument).

    ``chunks``: one {'runs', 'worker'} per chunk in chunk order ('this process' without a
    scheduler); ``workers_at_start`` / ``workers_at_end``: the scheduler's workers when
    the call began and ended; ``lost_workers``: workers known at the start or that ran a
    chunk, gone at the end.
    """

    IN_PROCESS = 'this process'

    def __init__(self):
        self.chunks, self.workers_at_start, self.workers_at_end = [], [], []

    @property
    def lost_workers(self):
        """Return the workers that were there (or ran a chunk) and are gone at the end."""
        seen = set(self.workers_at_start) | {c['worker'] for c in self.chunks}
        seen.discard(self.IN_PROCESS)
        return sorted(seen - set(self.workers_at_end))

    def chunks_per_worker(self):
        """Return {worker: number of chunks it returned}."""
        counts = {}
        for chunk in self.chunks:
            counts[chunk['worker']] = counts.get(chunk['worker'], 0) + 1
        return dict(sorted(counts.items()))

    def as_dict(self):
        """Return the record of the campaign JSON (``campaign.placement``)."""
        return {'chunks_per_worker': self.chunks_per_worker(),
                'workers_at_start': list(self.workers_at_start),
                'workers_at_end': list(self.workers_at_end),
                'lost_workers': self.lost_workers, 'chunks': list(self.chunks)}


class _OnWorker:
    """``function`` run as a task, returning (the worker's address, its results)."""

    def __init__(self, function):
        self.function = function

    def __call__(self, chunk):
        from distributed import get_worker
        return get_worker().address, self.function(chunk)


def map_runs(function, items, chunk_size, scheduler=None, progress=None, timeout=None,
             placement=None, sink=None, processes=1):
    """
    Apply ``function(chunk) -> list`` to chunks of ``items``; return the results in item order.

    ``scheduler``: None runs the chunks on this machine; an address
    ('tcp://host:port') connects a client for this call (closed afterwards, raising
    :class:`SchedulerUnreachable` after ``timeout`` s, see :func:`connect`); a
    ``distributed.Client`` is used as it is.  ``processes`` (without a scheduler): 1 runs
    the chunks here, one after the other; N > 1 in a pool of N worker processes (spawned,
    so nothing of this process's threads is inherited; ``function`` and its chunks are
    pickled), at most 2 N chunks under way.  ``progress(done, total, eta_s)`` is called
    as chunks finish.  ``placement``: a :class:`Placement` that gets where each chunk ran.

    ``sink(first, chunk, results)``: called with each chunk's results as the chunk
    finishes (``first`` is the index of its first item; chunks finish in any order on a
    cluster or a pool); then nothing is kept here and None is returned, so the memory
    does not grow with the number of items (campaigns.run_store writes them to disk).
    """
    if not isinstance(processes, int) or isinstance(processes, bool) or processes < 1:
        raise ConfigError([f'--processes {processes}: must be an integer >= 1'])
    size = _checked_size(chunk_size)
    if not hasattr(items, '__getitem__'):
        items = list(items)
    clock = ProgressClock(len(items), progress)
    placement = Placement() if placement is None else placement
    kept = {}
    worker_of = {}

    def take(first, chunk, results, worker):
        results = _checked(results, chunk)
        worker_of[first] = {'runs': len(chunk), 'worker': worker}
        if sink is None:
            kept[first] = results
        else:
            sink(first, chunk, results)
        clock.advance(len(chunk))
    chunks = iter_chunks(items, size)
    if scheduler is not None:
        client = connect(scheduler, timeout) if isinstance(scheduler, str) else scheduler
        try:
            _map_on_cluster(client, function, list(chunks), take, placement)
        finally:
            if client is not scheduler:
                client.close()
    elif processes > 1:
        _map_on_pool(function, chunks, processes, take)
    else:
        for first, chunk in chunks:
            take(first, chunk, function(chunk), Placement.IN_PROCESS)
    placement.chunks.extend(worker_of[first] for first in sorted(worker_of))
    if sink is not None:
        return None
    return [result for first in sorted(kept) for result in kept[first]]


def _workers(client):
    return sorted(client.scheduler_info()['workers'])


def _map_on_cluster(client, function, chunks, take, placement):
    """Run every chunk as one task of ``client.map``; hand each to ``take`` as it finishes."""
    from distributed import as_completed
    placement.workers_at_start = _workers(client)
    # one key per chunk: two equal chunks stay two tasks (each counted by the progress)
    campaign = uuid.uuid4().hex
    futures = client.map(_OnWorker(function), [chunk for _, chunk in chunks],
                         key=[f'map_runs-{campaign}-{i}' for i in range(len(chunks))])
    by_key = {future.key: chunk for future, chunk in zip(futures, chunks)}
    try:
        for future in as_completed(futures, loop=client.loop):
            if future.status == 'error':
                future.result()       # raises the task's exception here
            worker, results = future.result()
            first, chunk = by_key.pop(future.key)
            take(first, chunk, results, worker)
            future.release()          # its results leave the cluster's memory now
    finally:
        client.cancel(futures)
    placement.workers_at_end = _workers(client)


#: Thread pools a pool process keeps to one thread (Numba's, OpenMP's, the BLAS').
ONE_THREAD = ('NUMBA_NUM_THREADS', 'OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS')


def one_thread_per_process():
    """
    Pool initializer: this process runs one thread of Numba and of BLAS.

    N processes are the N cores' parallelism: a process's own Numba threads would
    oversubscribe them and, worse, share the reference counts of the batch kernel's
    arrays between threads (atomic updates on one cache line every tick).  The variables
    are set before numpy and numba are imported (the pool's processes are spawned; this
    module imports neither).  A spawned process may have imported numba already, with
    the parent's main module: its NUMBA_NUM_THREADS is then left as numba read it (numba
    refuses a new value once its threads run, when it reloads its configuration to
    compile) and numba.set_num_threads(1) takes its place.
    """
    import sys
    numba = sys.modules.get('numba')
    for name in ONE_THREAD:
        if name != 'NUMBA_NUM_THREADS' or numba is None:
            os.environ[name] = '1'
    if numba is not None:
        numba.set_num_threads(1)


def _run_in_pool(function, chunk):
    """Run one chunk in a pool process; return (its label, the results)."""
    return f'local process {os.getpid()}', function(chunk)


def _map_on_pool(function, chunks, processes, take):
    """Run the chunks in ``processes`` spawned processes, at most 2 per process queued."""
    import concurrent.futures as cf
    import multiprocessing
    pending = {}
    with cf.ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context('spawn'),
                                initializer=one_thread_per_process) as pool:
        try:
            for first, chunk in chunks:
                while len(pending) >= 2 * processes:
                    _take_done(pending, take, cf.FIRST_COMPLETED)
                pending[pool.submit(_run_in_pool, function, chunk)] = (first, chunk)
            while pending:
                _take_done(pending, take, cf.ALL_COMPLETED)
        finally:
            for future in pending:
                future.cancel()


def _take_done(pending, take, when):
    import concurrent.futures as cf
    done, _ = cf.wait(list(pending), return_when=when)
    for future in sorted(done, key=lambda f: pending[f][0]):
        first, chunk = pending.pop(future)
        worker, results = future.result()
        take(first, chunk, results, worker)


def _checked(results, chunk):
    results = list(results)
    if len(results) != len(chunk):
        raise ValueError(f'a chunk of {len(chunk)} items gave {len(results)} results')
    return results
