"""
The Monte Carlo sampler by its distribution, and the committed campaigns' runs replayed.

The sampler (campaigns.distributions) on the default distribution, over many draws:
bounds, moments and the shape of the uniform law docs/campaigns.md claims (per joint:
+-20 % inertia, +-10 % mass, +-50 % friction; encoder noise), independence of fields,
joints, runs and seeds, the documented seeding rule, reproducibility.  The statistical
checks share one false-alarm probability (:data:`FALSE_ALARM`, split over them by the
union bound), so they hold for any seed on any machine but a wrong range or law fails
them.

The committed campaigns (regenerate_docs.MONTECARLO_CAMPAIGNS): every stored case's
model error is the sampler's draw for its run, every stored case (the worst runs of
each controller and configuration, not only case 1) replays to its committed metrics
(evaluation.result_tolerance), and runs that are not stored lie within the committed
statistics: below the maximum, below the fifth-worst, and about half of them below p50.
"""

import contextlib
import json
import math
import os

from cnf_fuzzy_ros.apps import regenerate_docs
from cnf_fuzzy_ros.campaigns import montecarlo
from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.evaluation import result_tolerance
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.sim.batch_simulation import run_batch
import numpy as np
import pytest
from scipy import stats

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: The default's ranges as docs/campaigns.md states them: per joint, +-20 % inertia,
#: +-10 % mass, +-50 % friction (viscous and Coulomb), uniform and independent.
CLAIMED = {'inertia_scale': (0.8, 1.2), 'mass_scale': (0.9, 1.1),
           'viscous_scale': (0.5, 1.5), 'coulomb_scale': (0.5, 1.5)}
#: Its constant encoder noise [rad], [rad/s].
NOISE = {'position_noise': 1.0e-4, 'velocity_noise': 0.01}
JOINTS = 2
#: The sampled columns: (field, joint).
COLUMNS = [(name, j) for name in CLAIMED for j in range(JOINTS)]
DRAWS, SEED = 20000, 2027
#: Probability that the statistical checks of the sampler fail on a correct sampler.
FALSE_ALARM = 1e-6
#: Those checks: per column mean, variance, KS, min, max (5 x 8), and the correlations
#: between columns (28), between consecutive runs (8) and between two seeds (8).
CHECKS = 84
ALPHA = FALSE_ALARM / CHECKS
#: Two-sided normal quantile of ALPHA: sample means and correlations are normal to
#: well within this at 20000 draws of a bounded law (Berry-Esseen).
Z = stats.norm.isf(ALPHA / 2)
#: The minimum of N uniform draws exceeds low + eps (high - low) with probability
#: (1 - eps)^N; this eps makes that ALPHA (and so for the maximum).
EDGE = 1.0 - ALPHA ** (1.0 / DRAWS)
CAMPAIGNS = [out_dir for out_dir, _ in regenerate_docs.MONTECARLO_CAMPAIGNS]
#: Runs replayed beyond the stored cases, per controller and configuration (the UR5e
#: runs cost 10 times more).
BEYOND = {'docs/montecarlo': 50, 'docs/tuning_torque_limit/montecarlo': 50,
          'docs/montecarlo_ur5e': 6}


def default_distribution():
    return ModelErrorDistribution.from_yaml(montecarlo.default_distribution_path())


@pytest.fixture(scope='module')
def draws():
    """Return {field: array of DRAWS values} of seed SEED, and the errors themselves."""
    errors = default_distribution().sample(SEED, DRAWS, n_joints=JOINTS)
    return {(name, j): np.array([getattr(e, name)[j] for e in errors])
            for name, j in COLUMNS}, errors


def test_the_default_distribution_is_the_documented_one():
    claimed = {name: {'uniform': list(bounds), 'per_joint': True}
               for name, bounds in CLAIMED.items()}
    claimed.update({name: {'constant': value} for name, value in NOISE.items()})
    assert default_distribution().as_dict() == claimed
    for out_dir in CAMPAIGNS:     # the committed campaigns ran on it
        with open(os.path.join(ROOT, out_dir, 'montecarlo.json'), encoding='utf-8') as stream:
            assert json.load(stream)['campaign']['distribution'] == claimed, out_dir


def test_every_draw_is_within_its_range_reaches_its_ends_and_nothing_else_varies(draws):
    values, errors = draws
    for (name, j), x in values.items():
        low, high = CLAIMED[name]
        assert low <= x.min() and x.max() <= high, name
        assert x.min() < low + EDGE * (high - low) and x.max() > high - EDGE * (high - low)
    nominal = ModelError()
    for error in errors[:2000]:
        for name in ('disturbance_amplitude_scale', 'disturbance_frequency_scale',
                     'initial_position_offset', 'initial_velocity_offset',
                     'measurement_delay', 'armature_scale', 'damping_scale',
                     'frictionloss_scale'):
            assert getattr(error, name) == getattr(nominal, name), name
        for name, value in NOISE.items():
            assert getattr(error, name) == value, name


def test_each_field_has_the_mean_and_variance_of_its_uniform_law(draws):
    values, _ = draws
    for (name, j), x in values.items():
        low, high = CLAIMED[name]
        width = high - low
        # U(low, high): mean (low + high) / 2, variance w^2 / 12, fourth central
        # moment w^4 / 80, so the sample variance has variance (w^4/80 - w^4/144) / N
        assert abs(x.mean() - (low + high) / 2) <= Z * width / math.sqrt(12 * DRAWS), name
        spread = width ** 2 * math.sqrt((1 / 80 - 1 / 144) / DRAWS)
        assert abs(x.var(ddof=1) - width ** 2 / 12) <= Z * spread, name


def test_each_field_passes_kolmogorov_smirnov_against_its_uniform_law(draws):
    values, _ = draws
    for (name, j), x in values.items():
        low, high = CLAIMED[name]
        assert stats.kstest(x, 'uniform', args=(low, high - low)).pvalue > ALPHA, (name, j)


def test_fields_consecutive_runs_and_two_seeds_are_uncorrelated(draws):
    values, _ = draws
    other = default_distribution().sample(SEED + 1, DRAWS, n_joints=JOINTS)
    bound = Z / math.sqrt(DRAWS - 1)      # sqrt(N) r is standard normal when independent
    for i, a in enumerate(COLUMNS):      # fields and joints
        for b in COLUMNS[i + 1:]:
            assert abs(np.corrcoef(values[a], values[b])[0, 1]) <= bound, (a, b)
        x = values[a]
        assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) <= bound, a
        y = np.array([getattr(e, a[0])[a[1]] for e in other])
        assert abs(np.corrcoef(x, y)[0, 1]) <= bound, a


def test_run_i_draws_from_default_rng_of_seed_and_i_field_by_field(draws):
    _, errors = draws
    # the rule of campaigns/distributions.py, written out: the fields in ModelError's
    # order, then the noise seed
    for i in list(range(200)) + [DRAWS - 1]:
        rng = np.random.default_rng([SEED, i])
        expected = ModelError(inertia_scale=tuple(rng.uniform(0.8, 1.2, JOINTS)),
                              mass_scale=tuple(rng.uniform(0.9, 1.1, JOINTS)),
                              viscous_scale=tuple(rng.uniform(0.5, 1.5, JOINTS)),
                              coulomb_scale=tuple(rng.uniform(0.5, 1.5, JOINTS)),
                              position_noise=1.0e-4, velocity_noise=0.01,
                              seed=int(rng.integers(0, 2 ** 63)))
        assert errors[i] == expected, i
    seeds = [e.seed for e in errors]
    assert len(set(seeds)) == DRAWS and 0 <= min(seeds) and max(seeds) < 2 ** 63


def test_the_same_seed_gives_the_same_draws_and_another_seed_others(draws):
    _, errors = draws
    distribution = default_distribution()
    assert distribution.sample(SEED, 50) == errors[:50]
    assert distribution.sample(SEED, 30, start=20) == errors[20:50]
    assert distribution.sample_one(SEED, 12345) == errors[12345]
    for mine, theirs in zip(errors[:50], distribution.sample(SEED + 1, 50)):
        for name in (*CLAIMED, 'seed'):
            assert getattr(mine, name) != getattr(theirs, name), name
        for name in CLAIMED:      # every joint its own value
            assert getattr(mine, name)[0] != getattr(mine, name)[1], name


def committed(out_dir):
    """Return the committed campaign document and its stored cases."""
    with open(os.path.join(ROOT, out_dir, 'montecarlo.json'), encoding='utf-8') as stream:
        document = json.load(stream)
    with open(os.path.join(ROOT, out_dir, 'cases.json'), encoding='utf-8') as stream:
        cases = json.load(stream)['cases']
    return document, cases


def replay(header, runs):
    """
    Run (config label, controller, ModelError) triples as the campaign did; one entry each.

    The configurations are read again from the files the header names (from the root,
    as the campaign was run).
    """
    with contextlib.chdir(ROOT):
        configs = {c['label']: montecarlo.config_source(c['path'], c['urdf'], c['label'])
                   .config() for c in header['configs']}
    entries = run_batch([configs[label] for label, _, _ in runs],
                        [name for _, name, _ in runs], header['duration'],
                        [error for _, _, error in runs])
    return [{'status': entry['status'],
             'metrics': {key: entry['metrics'][key] for key in montecarlo.METRICS},
             **({} if entry['status'] == 'ok' else
                {'diverged_at': entry['diverged_at'], 'reason': entry['reason']})}
            for entry in entries]


@pytest.mark.parametrize('out_dir', CAMPAIGNS)
def test_every_stored_case_is_the_sampler_draw_of_its_run(out_dir):
    document, cases = committed(out_dir)
    header = document['campaign']
    distribution = ModelErrorDistribution.from_dict(header['distribution'])
    for case in cases:
        assert case['seed'] == header['seed']
        drawn = distribution.sample_one(header['seed'], case['run'], len(header['joints']))
        assert case['model_error'] == drawn.as_dict(), case['case']


@pytest.mark.parametrize('out_dir', CAMPAIGNS)
def test_every_stored_case_replays_to_its_committed_metrics(out_dir):
    document, cases = committed(out_dir)
    fresh = replay(document['campaign'], [
        (case['config']['label'], case['controller'], ModelError.from_dict(case['model_error']))
        for case in cases])
    problems = []
    for case, entry in zip(cases, fresh):
        record = {key: case[key] for key in ('status', 'metrics', 'diverged_at', 'reason')
                  if key in case}
        problems += result_tolerance.mismatches(record, entry, f"case {case['case']}")
    assert not problems, problems[:10]
    # the stored worst cases and the committed statistics are the same runs' numbers
    for result in document['results']:
        mine = [c for c in cases if (c['config']['label'], c['controller'])
                == (result['config'], result['controller']) and c['status'] == 'ok']
        assert len(mine) == min(montecarlo.WORST_CASES, result['runs'] - result['diverged'])
        for key, column in result['metrics'].items():
            for case in mine:
                assert all(v <= top for v, top in zip(case['metrics'][key], column['max']))
        assert max(mine[0]['metrics']['rms_error']) == max(result['metrics']['rms_error']['max'])


def at_most(value, bound, key, chattering):
    """Return True if ``value`` <= ``bound``, or equal to it within the replay tolerance."""
    return value <= bound or result_tolerance.tolerance_for(key, chattering).holds(value, bound)


@pytest.mark.parametrize('out_dir', CAMPAIGNS)
def test_runs_beyond_the_stored_cases_lie_within_the_committed_statistics(out_dir):
    document, cases = committed(out_dir)
    header, results = document['campaign'], document['results']
    count, joints = BEYOND[out_dir], len(header['joints'])
    distribution = ModelErrorDistribution.from_dict(header['distribution'])
    errors = [distribution.sample_one(header['seed'], i, joints) for i in range(count)]
    fresh = replay(header, [(result['config'], result['controller'], error)
                            for result in results for error in errors])
    checks = len(results) * joints          # the median counts below share FALSE_ALARM
    for p, result in enumerate(results):
        pair = (result['config'], result['controller'])
        stored = {c['run']: c for c in cases if (c['config']['label'], c['controller']) == pair}
        worst = [c for c in stored.values() if c['status'] == 'ok']
        fifth = min(max(c['metrics']['rms_error']) for c in worst)
        entries = fresh[p * count:(p + 1) * count]
        for run, entry in enumerate(entries):
            if run in stored:
                continue
            # every diverged run (up to DIVERGED_CASES) is stored: this one did not diverge
            assert entry['status'] == 'ok' or result['diverged'] > montecarlo.DIVERGED_CASES
            chattering = result_tolerance.chatters(entry)
            for key, column in result['metrics'].items():
                for j, (value, top) in enumerate(zip(entry['metrics'][key], column['max'])):
                    assert at_most(value, top, key, chattering), (pair, run, key, j)
            assert at_most(max(entry['metrics']['rms_error']), fifth, 'rms_error', chattering)
        # of the campaign's M runs that did not diverge, M // 2 lie below p50 (distinct
        # values); the first runs are a sample of them without replacement
        ok = [entry for entry in entries if entry['status'] == 'ok']
        population = result['runs'] - result['diverged']
        law = stats.hypergeom(population, population // 2, len(ok))
        low, high = law.ppf(FALSE_ALARM / checks / 2), law.isf(FALSE_ALARM / checks / 2)
        if (low, high) == (0, len(ok)):
            continue            # too few runs for the count to tell (the UR5e's 6)
        for j, median in enumerate(result['metrics']['rms_error']['p50']):
            below = sum(entry['metrics']['rms_error'][j] < median for entry in ok)
            assert low <= below <= high, (pair, j, below, (low, high))
