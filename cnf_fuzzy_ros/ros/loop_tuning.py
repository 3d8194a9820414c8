"""
Realtime measures of a node's loop: Python's garbage collector and the CPUs it runs on.

ROS-free.  Chosen per process through two environment variables, so that the
benchmarks (benchmarks/realtime_measures.py) can measure each with and without in one
run and a deployment can set them for the nodes it starts:

* ``CNF_FUZZY_GC=freeze``: once the node is built, a full collection, ``gc.freeze()``
  (everything alive moves to the permanent generation, which no collection scans) and
  ``gc.disable()``; the loop then collects the young generations itself at a safe
  point, after a callback returned (:meth:`LoopTuning.safe_point`), never inside one.
  Unset or ``default``: CPython's automatic collection.
* ``CNF_FUZZY_CPU_AFFINITY=plant_sim:0,cnf_controller:1``: the CPUs of each node by its
  executable's node name (``name:cpu`` or ``name:cpu+cpu``); a node not named keeps
  every CPU.

SCHED_FIFO is the nodes' ``thread_priority`` parameter (ros.transport).
"""

import gc
import os

__all__ = ['AFFINITY_VARIABLE', 'GC_VARIABLE', 'LoopTuning', 'parse_affinity']

GC_VARIABLE = 'CNF_FUZZY_GC'
AFFINITY_VARIABLE = 'CNF_FUZZY_CPU_AFFINITY'
GC_MODES = ('default', 'freeze')
#: CPython's default thresholds: a young collection every 700 allocations net, the
#: middle generation every 10 young ones.
YOUNG_THRESHOLD = 700
MIDDLE_EVERY = 10


def parse_affinity(text):
    """
    Return {node name: set of CPUs} of a CNF_FUZZY_CPU_AFFINITY value.

    Raises ValueError naming the variable and the rule for a malformed entry.
    """
    out = {}
    for entry in filter(None, (e.strip() for e in (text or '').split(','))):
        name, sep, cpus = entry.partition(':')
        try:
            chosen = {int(c) for c in cpus.split('+')} if sep and name else None
        except ValueError:
            chosen = None
        if not chosen or min(chosen) < 0:
            raise ValueError(f'{AFFINITY_VARIABLE} entry {entry!r}: must be '
                             'node_name:cpu or node_name:cpu+cpu (CPUs >= 0)')
        out[name.strip()] = chosen
    return out


class LoopTuning:
    """
    The measures of one node's loop: ``gc_mode`` (GC_MODES) and its ``cpus`` (None: all).

    :meth:`apply` once the node is built, :meth:`safe_point` after every turn of the loop.
    """

    def __init__(self, gc_mode='default', cpus=None):
        if gc_mode not in GC_MODES:
            raise ValueError(f'{GC_VARIABLE} {gc_mode!r}: must be one of ' + ', '.join(GC_MODES))
        self.gc_mode = gc_mode
        self.cpus = None if cpus is None else set(cpus)
        self.frozen = False
        self.collections = 0
        self._previous_cpus = None

    @classmethod
    def from_environment(cls, node_name, environ=None):
        """Return the tuning the environment gives node ``node_name`` (ValueError if bad)."""
        environ = os.environ if environ is None else environ
        gc_mode = environ.get(GC_VARIABLE, '').strip() or 'default'
        cpus = parse_affinity(environ.get(AFFINITY_VARIABLE, '')).get(node_name)
        return cls(gc_mode, cpus)

    def apply(self):
        """
        Freeze the heap and disable the collector (gc 'freeze'), pin the process's CPUs.

        Returns the lines to log: what was applied, or why not (a CPU this process may
        not use).
        """
        lines = []
        if self.cpus is not None:
            try:
                previous = os.sched_getaffinity(0)
                os.sched_setaffinity(0, self.cpus)
                self._previous_cpus = previous
                lines.append('CPU affinity ' + '+'.join(map(str, sorted(self.cpus))))
            except (OSError, AttributeError) as error:
                lines.append(f'CPU affinity {sorted(self.cpus)} not applied: {error}')
        if self.gc_mode == 'freeze':
            gc.collect()
            gc.freeze()
            gc.disable()
            self.frozen = True
            lines.append(f'garbage collector frozen ({gc.get_freeze_count()} objects) and '
                         'disabled; young generations collected between callbacks')
        return lines

    def safe_point(self):
        """
        Between two callbacks: collect the young generation(s) when CPython would have.

        As CPython's thresholds do: generation 0 once YOUNG_THRESHOLD allocations are
        net outstanding, generation 1 every MIDDLE_EVERY of those.  Returns the
        generation collected, or None.
        """
        if not self.frozen:
            return None
        young, middle, _ = gc.get_count()
        if young < YOUNG_THRESHOLD:
            return None
        generation = 1 if middle >= MIDDLE_EVERY else 0
        gc.collect(generation)
        self.collections += 1
        return generation

    def release(self):
        """Give the collector back (unfreeze, enable) and the CPUs: the loop is over."""
        if self._previous_cpus is not None:
            os.sched_setaffinity(0, self._previous_cpus)
            self._previous_cpus = None
        if self.frozen:
            gc.unfreeze()
            gc.enable()
            self.frozen = False
