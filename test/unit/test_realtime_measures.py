"""benchmarks.realtime_measures: medians, the paired difference to baseline, the bound."""

from cnf_fuzzy_ros.benchmarks.realtime_measures import MEASURES, preallocation, summarize


def round_of(floor, baseline, gc):
    return {'floor': {'fraction_over_1ms': floor},
            'runs': {'baseline': {'late_fraction': baseline, 'p50_ms': 0.3, 'p99_ms': None,
                                  'bag_complete': True},
                     'gc_freeze': {'late_fraction': gc, 'p50_ms': 0.2, 'p99_ms': 0.9,
                                   'bag_complete': True}}}


def test_the_summary_pairs_each_measure_with_the_baseline_of_its_round():
    rounds = [round_of(0.0002, 0.010, 0.004), round_of(0.0010, 0.050, 0.060),
              round_of(0.0004, 0.020, 0.0005)]
    out = summarize(rounds, ['baseline', 'gc_freeze'])
    # floor median 0.0004 -> bound max(0.001, 2 x 0.0004) = 0.001
    assert out['floor_fraction_over_1ms'] == 0.0004
    assert out['late_fraction_bound'] == 0.001
    gc = out['gc_freeze']
    assert gc['late_fraction'] == 0.004           # median of 0.004, 0.06, 0.0005
    # paired: -0.006, +0.01, -0.0195 -> median -0.006 (not 0.004 - 0.02)
    assert abs(gc['late_minus_baseline'] - (-0.006)) < 1e-12
    assert gc['met'] is False and out['baseline']['late_minus_baseline'] == 0.0
    assert gc['p99_ms'] == 0.9 and out['baseline']['p99_ms'] is None
    assert gc['bags_complete'] is True


def test_a_floor_over_half_the_bound_raises_it():
    rounds = [round_of(0.002, 0.003, 0.0035)]
    out = summarize(rounds, ['baseline', 'gc_freeze'])
    assert out['late_fraction_bound'] == 0.004
    assert out['baseline']['met'] is True and out['gc_freeze']['met'] is True


def test_every_measure_has_an_environment_and_a_priority():
    assert 'baseline' in MEASURES and MEASURES['baseline'] == ({}, 0)
    assert all(isinstance(env, dict) and priority >= 0 for env, priority in MEASURES.values())
    times = preallocation(200)
    assert times['fresh_us'] > 0 and times['preallocated_us'] > 0
