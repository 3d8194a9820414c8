"""ros.loop_tuning: the garbage collector frozen with collection at safe points, CPU affinity."""

import gc
import os

from cnf_fuzzy_ros.ros.loop_tuning import AFFINITY_VARIABLE, GC_VARIABLE, LoopTuning
from cnf_fuzzy_ros.ros.loop_tuning import MIDDLE_EVERY, parse_affinity, YOUNG_THRESHOLD
import pytest


def test_affinity_is_read_per_node_name():
    assert parse_affinity('plant_sim:0, cnf_controller:1+0') == {
        'plant_sim': {0}, 'cnf_controller': {0, 1}}
    assert parse_affinity('') == {}
    env = {AFFINITY_VARIABLE: 'plant_sim:0', GC_VARIABLE: 'freeze'}
    assert LoopTuning.from_environment('plant_sim', env).cpus == {0}
    other = LoopTuning.from_environment('cnf_controller', env)
    assert other.cpus is None and other.gc_mode == 'freeze'
    assert LoopTuning.from_environment('x', {}).gc_mode == 'default'


@pytest.mark.parametrize('text', ['plant_sim', 'plant_sim:', ':1', 'plant_sim:a', 'p:-1'])
def test_a_malformed_affinity_names_the_variable_and_the_rule(text):
    with pytest.raises(ValueError, match=f'{AFFINITY_VARIABLE} entry .*node_name:cpu'):
        parse_affinity(text)


def test_an_unknown_gc_mode_is_refused():
    with pytest.raises(ValueError, match=f'{GC_VARIABLE} .*default, freeze'):
        LoopTuning.from_environment('plant_sim', {GC_VARIABLE: 'off'})


def test_freeze_disables_the_collector_and_collects_only_at_safe_points():
    tuning = LoopTuning('freeze')
    assert gc.isenabled()
    try:
        tuning.apply()
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        assert tuning.safe_point() is None or gc.get_count()[0] < YOUNG_THRESHOLD
        # cycles that only a collection frees: CPython's automatic one does not run
        junk = []
        for _ in range(3 * YOUNG_THRESHOLD):
            a = []
            a.append(a)
            junk.append(a)
        assert gc.get_count()[0] >= YOUNG_THRESHOLD
        del junk, a
        assert tuning.safe_point() in (0, 1)
        assert gc.get_count()[0] < YOUNG_THRESHOLD
        # the middle generation every MIDDLE_EVERY young collections, as CPython does
        # (the count is net: objects still alive)
        generations, held = [], []
        for _ in range(MIDDLE_EVERY + 1):
            held.append([[] for _ in range(2 * YOUNG_THRESHOLD)])
            generations.append(tuning.safe_point())
        assert None not in generations, generations
        assert generations.count(1) == 1, generations
    finally:
        tuning.release()
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_default_leaves_the_collector_alone():
    tuning = LoopTuning()
    assert tuning.apply() == [] and gc.isenabled()
    assert tuning.safe_point() is None


def test_affinity_is_applied_and_given_back():
    before = os.sched_getaffinity(0)
    cpu = min(before)
    tuning = LoopTuning(cpus={cpu})
    try:
        (line,) = tuning.apply()
        assert os.sched_getaffinity(0) == {cpu} and line == f'CPU affinity {cpu}'
    finally:
        tuning.release()
    assert os.sched_getaffinity(0) == before
