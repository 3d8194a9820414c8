"""
A campaign's per-run results on disk: one ``.npy`` file, written chunk by chunk.

A Monte Carlo campaign of 100 000 runs kept as Python dicts holds about 1.5 kB per run
(campaigns.montecarlo's run results); here each run is one fixed-width row of a numpy
structured array in a ``.npy`` file (``numpy.lib.format``), so the memory stays flat
with the run count:

* rows are pair-major, row ``pair * runs + run`` (:class:`Items`), so a chunk of
  consecutive campaign items is one contiguous row range, written with one ``seek`` +
  ``write`` as the chunk finishes (chunks finish in any order on a cluster or a
  process pool; each lands at its own rows);
* a row holds the status (a code into :attr:`RunStore.statuses`), the divergence time
  and reason (a code into :attr:`RunStore.reasons`), and :data:`METRICS` per joint with
  a presence mask (a metric that does not exist, e.g. after 5 s of a 3 s run, is None);
* the file is a plain ``.npy`` (``numpy.load(path, mmap_mode='r')``), with no further
  dependency (Parquet would need pyarrow), read back one column at a time.

Why ``.npy`` rather than JSON lines: the rows are fixed-width numbers, a column is read
without parsing every row, and a row is written at its own offset whatever order the
chunks finish in.  Exact percentiles need the whole column of one (pair, metric, joint)
(:meth:`RunStore.column`, 8 bytes per run); nothing else is held per run.
"""

import os
import tempfile

import numpy as np

#: What is kept of every run (evaluation.metrics names, one value per joint).
METRICS = ('rms_error', 'max_abs_error_after_5s', 'torque_total_variation',
           'torque_limit_fraction_after_start', 'torque_limit_ticks_in_start',
           'torque_limit_fraction')


def row_dtype(n_joints, metrics=METRICS):
    """Return the structured dtype of one run's row for an arm of ``n_joints`` joints."""
    shape = (len(metrics), int(n_joints))
    return np.dtype([('done', 'u1'), ('status', 'u1'), ('reason', 'i2'),
                     ('diverged_at', 'f8'), ('present', 'u1', shape),
                     ('metrics', 'f8', shape)])


def _position(index, length):
    """Return sequence index ``index`` (negative from the end) of ``length`` items, or raise."""
    position = index + length if index < 0 else index
    if not 0 <= position < length:
        raise IndexError(index)
    return position


class Items:
    """
    The (pair index, run index) of a campaign, pair by pair, as a sequence built on demand.

    Item k is (k // runs, k % runs): row k of the campaign's :class:`RunStore`.
    """

    def __init__(self, pairs, runs):
        self.pairs, self.runs = pairs, runs

    def __len__(self):
        return self.pairs * self.runs

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(len(self)))]
        return divmod(_position(index, len(self)), self.runs)

    def __eq__(self, other):
        return list(self) == list(other)


class RunStore:
    """
    The rows of ``pairs x runs`` runs in the ``.npy`` file ``path`` (module docstring).

    :meth:`write` is called with each finished chunk (campaigns.scale_out.map_runs'
    ``sink``); :meth:`runs` gives one pair's runs as the run dicts campaigns.montecarlo
    returned before (a read-only sequence, built row by row).
    """

    def __init__(self, path, pairs, runs, n_joints, metrics=METRICS):
        self.temporary = path is None
        if self.temporary:
            handle, path = tempfile.mkstemp(prefix='cnf_fuzzy_runs_', suffix='.npy')
            os.close(handle)
        self.path, self.pairs, self.runs = path, int(pairs), int(runs)
        self.metrics = tuple(metrics)
        self.n_joints = int(n_joints)
        self.dtype = row_dtype(n_joints, metrics)
        self.statuses, self.reasons = ['ok'], []
        array = np.lib.format.open_memmap(path, mode='w+', dtype=self.dtype,
                                          shape=(self.pairs * self.runs,))
        self.offset = array.offset          # bytes of the .npy header
        del array
        self._stream = open(path, 'r+b')

    def flush(self):
        """Flush what was written to the file."""
        if not self._stream.closed:
            self._stream.flush()

    def close(self):
        """Close the file (its rows stay readable with numpy.load); a temporary one goes."""
        if not self._stream.closed:
            self._stream.close()
        if self.temporary and os.path.exists(self.path):
            os.remove(self.path)

    def __del__(self):
        stream = getattr(self, '_stream', None)
        if stream is not None:
            self.close()

    def _code(self, table, text):
        if text not in table:
            table.append(text)
        return table.index(text)

    def write(self, first, results):
        """
        Write the results of consecutive rows ``first``, ``first + 1``, ...

        Each result is a campaigns.montecarlo run result: ``status``, ``metrics`` (name
        -> one value or None per joint) and, when diverged, ``diverged_at`` and ``reason``.
        """
        rows = np.zeros(len(results), dtype=self.dtype)
        for row, result in zip(rows, results):
            row['done'] = 1
            row['status'] = self._code(self.statuses, result['status'])
            reason = result.get('reason')
            row['reason'] = -1 if reason is None else self._code(self.reasons, reason)
            at = result.get('diverged_at')
            row['diverged_at'] = np.nan if at is None else at
            for m, key in enumerate(self.metrics):
                for j, value in enumerate(result['metrics'][key]):
                    if value is not None:
                        row['present'][m, j] = 1
                        row['metrics'][m, j] = value
        self._stream.seek(self.offset + first * self.dtype.itemsize)
        self._stream.write(rows.tobytes())

    def row_index(self, pair, run):
        """Return the row of run ``run`` of pair ``pair``."""
        return pair * self.runs + run

    def _array(self):
        self.flush()
        return np.load(self.path, mmap_mode='r')

    def missing(self):
        """Return the number of rows no chunk has written (0 after a whole campaign)."""
        array = self._array()
        return int(array.size - np.count_nonzero(array['done']))

    def ok(self, pair):
        """Return the boolean mask of pair ``pair``'s runs that did not diverge."""
        array = self._array()
        block = array[pair * self.runs:(pair + 1) * self.runs]
        return np.asarray(block['status'] == self.statuses.index('ok'))

    def column(self, pair, metric, joint, mask=None):
        """
        Return (values, all present) of one metric of one joint over pair ``pair``'s runs.

        ``mask`` selects runs (e.g. :meth:`ok`); ``all present`` is False when one of the
        selected runs has no value (then those values are NaN).
        """
        array = self._array()
        m = self.metrics.index(metric)
        block = array[pair * self.runs:(pair + 1) * self.runs]
        values = np.array(block['metrics'][:, m, joint])
        present = np.array(block['present'][:, m, joint], dtype=bool)
        if mask is not None:
            values, present = values[mask], present[mask]
        values[~present] = np.nan
        return values, bool(present.all())

    def result(self, pair, run):
        """Return run ``run`` of pair ``pair`` as the run dict it was written from."""
        return self._result(self._array()[self.row_index(pair, run)])

    def _result(self, row):
        result = {'status': self.statuses[int(row['status'])],
                  'metrics': {key: [float(v) if p else None for v, p in
                                    zip(row['metrics'][m], row['present'][m])]
                              for m, key in enumerate(self.metrics)}}
        if result['status'] != 'ok':
            at = float(row['diverged_at'])
            result['diverged_at'] = None if np.isnan(at) else at
            code = int(row['reason'])
            result['reason'] = '' if code < 0 else self.reasons[code]
        return result

    def runs_of(self, pair):
        """Return pair ``pair``'s runs as a read-only sequence of run dicts."""
        return StoredRuns(self, pair)

    def by_pair(self):
        """Return {pair index: its runs} (:meth:`runs_of`), like run_campaign's mapping."""
        return {p: self.runs_of(p) for p in range(self.pairs)}

    def size_bytes(self):
        """Return the size of the file [bytes]."""
        return os.path.getsize(self.path)


class StoredRuns:
    """One pair's runs, read from a :class:`RunStore` as they are asked for."""

    #: Rows read from the file at a time when iterating.
    BLOCK = 4096

    def __init__(self, store, pair):
        self.store, self.pair = store, pair

    def __len__(self):
        return self.store.runs

    def __getitem__(self, run):
        if isinstance(run, slice):
            return [self[i] for i in range(*run.indices(len(self)))]
        return self.store.result(self.pair, _position(run, len(self)))

    def __iter__(self):
        array = self.store._array()
        start = self.pair * self.store.runs
        for first in range(0, self.store.runs, self.BLOCK):
            block = np.array(array[start + first:start + min(first + self.BLOCK,
                                                             self.store.runs)])
            for row in block:
                yield self.store._result(row)

    def __eq__(self, other):
        try:
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        except TypeError:
            return NotImplemented
