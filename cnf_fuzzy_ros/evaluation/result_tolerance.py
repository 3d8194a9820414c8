"""
How close a fresh run must come to a committed result: one rule per quantity.

A committed result (docs/**/*.json) was made on one processor; a test reruns it on
another.  Round-off differs between processors (SIMD widths, fused multiply-add in
compiled code, library kernels), so the question is how much a quantity moves under
round-off, and that depends on the run:

* **smooth**: no saturation acts in the run.  The loop is a smooth map of its initial
  state; a round-off change stays a round-off change, and every number is held to
  :data:`SMOOTH` (1e-9 relative).
* **chattering**: sat_h or the torque limit is active on some tick (the record says so:
  an ``accel_saturation_fraction`` or ``torque_limit_fraction`` above zero, or
  ``sat_h_active``), or the record cannot show that sat_h stayed idle.  A switching
  saturation, and above all the high-gain rho term switching sat_h every tick (errata
  E11), turns a round-off change into another switching sequence, and the run's
  metrics move by far more than round-off.

How far, is measured (campaigns/round_off.py; the record docs/result_tolerance/
sensitivity.json, made by ``python -m cnf_fuzzy_ros.apps.measure_round_off``): the
same runs with the initial state moved by one ulp.  Each quantity of a chattering run
is held to :data:`FACTOR` times the largest change one ulp made to it there
(:data:`CHATTERING`, absolute for tick fractions, times and a final state, relative for
integrals and extremes); test_result_tolerance checks the table against the record.
Any other number of a chattering run gets :data:`CHATTERING_DEFAULT`.  These are wide:
one ulp moved the torque total variation of config/tuned.yaml's cnf_af1 run by a
quarter, so a chattering run's value is a weak check of the code, and its verdicts
(exact) and the smooth runs (1e-9) carry the rest.

Strings, booleans, integers and None (statuses, verdicts, counts, flags) are compared
exactly in both regimes: a verdict is what carries a chattering result across
processors.
"""

from dataclasses import dataclass
import math

__all__ = ['Tolerance', 'SMOOTH', 'FACTOR', 'CHATTERING', 'CHATTERING_DEFAULT', 'MACHINE_KEYS',
           'chatters', 'tolerance_for', 'mismatches', 'assert_matches']


@dataclass(frozen=True)
class Tolerance:
    """``|a - b| <= max(abs, rel * max(|a|, |b|))``; ``why`` says where it comes from."""

    rel: float = 0.0
    abs: float = 0.0  # noqa: A003 (the tolerance's name in numpy and pytest)
    why: str = ''

    def holds(self, a, b):
        """Return True if ``a`` and ``b`` agree within this tolerance (inf == inf)."""
        if a == b:
            return True
        if not (math.isfinite(a) and math.isfinite(b)):
            return False
        return abs(a - b) <= max(self.abs, self.rel * max(abs(a), abs(b)))


#: Every number of a run in which no saturation acts.
SMOOTH = Tolerance(rel=1e-9, abs=1e-12, why='no saturation switches: round-off stays '
                   'round-off')

#: Tolerance over the largest change one ulp made (docs/result_tolerance/sensitivity.json).
FACTOR = 3.0


def _measured(rel=0.0, abs=0.0):   # noqa: A002 (the Tolerance field's name)
    return Tolerance(rel=FACTOR * rel, abs=FACTOR * abs,
                     why=f'{FACTOR:g} x the largest change one ulp made to it')


#: Numbers of a chattering run: quantity -> FACTOR x its measured one-ulp change.
CHATTERING = {
    'accel_saturation_fraction': _measured(abs=0.02),
    'torque_limit_fraction': _measured(abs=0.0015),
    'final_error': _measured(abs=4e-4),
    'rise_time': _measured(abs=0.009),
    'settling_time': _measured(abs=0.022),
    'iae': _measured(rel=0.046),
    'rms_error': _measured(rel=0.055),
    'rms_error_after_5s': _measured(rel=0.052),
    'max_abs_error_after_5s': _measured(rel=0.062),
    'overshoot': _measured(rel=0.097),
    'overshoot_fraction': _measured(rel=0.016),
    'rms_compensation_error': _measured(rel=0.036),
    'theta_norm_final': _measured(rel=0.0028),
    'theta_norm_max': _measured(rel=0.0018),
    'theta_norm_mid': _measured(rel=0.0042),
    'torque_total_variation': _measured(rel=0.28),
}

#: Numbers of a chattering run not in the sensitivity record, derived from one that is:
#: the two parts of the torque-limit count (evaluation.metrics.torque_limit_split) from the
#: whole-run fraction's one-ulp change, 0.0005 (10 ticks of a 20 s run): the start's
#: count changes by no more ticks, and the ticks after the start window are >= 97.5 %
#: of a 20 s run, so their fraction changes by <= 0.0005 / 0.975.
DERIVED = {
    'torque_limit_fraction_after_start': Tolerance(
        abs=FACTOR * 0.0005 / 0.975, why='derived from torque_limit_fraction (a 20 s run)'),
    'torque_limit_ticks_in_start': Tolerance(
        abs=FACTOR * 10.0, why='derived from torque_limit_fraction: 10 ticks of a 20 s run'),
}

#: Any other number of a chattering run (levels of the invariant ellipsoid, the step).
CHATTERING_DEFAULT = Tolerance(
    rel=1e-6, abs=1e-9, why='one ulp moved no other quantity above 1e-12 relative; 1e-6 '
    'leaves room for another processor')

#: Keys whose values measure the machine, not the code (where a campaign's chunks ran
#: included): never compared.
MACHINE_KEYS = frozenset({'wall_time_s', 'provenance', 'placement'})

_ACTIVITY_KEYS = ('accel_saturation_fraction', 'torque_limit_fraction',
                  'torque_limit_fraction_after_start', 'torque_limit_ticks_in_start')


def chatters(record):
    """
    Return True unless ``record`` (a run's dict or list) shows that no saturation acts.

    A run is smooth only if its record says so: an ``accel_saturation_fraction`` (or a
    ``sat_h_active``) is there and every activity value is zero.  A record that keeps
    only the torque-limit fraction (a Monte Carlo case, a tuner trial) cannot show that
    sat_h stayed idle, and is taken as chattering.
    """
    return _active(record) or not _knows_sat_h(record)


def _active(record):
    if isinstance(record, dict):
        for key, value in record.items():
            if key == 'sat_h_active' and value is True:
                return True
            if key in _ACTIVITY_KEYS and any(v > 0 for v in _numbers(value)):
                return True
            if isinstance(value, (dict, list)) and _active(value):
                return True
    elif isinstance(record, list):
        return any(_active(item) for item in record if isinstance(item, (dict, list)))
    return False


def _knows_sat_h(record):
    if isinstance(record, dict):
        return any(key in ('accel_saturation_fraction', 'sat_h_active')
                   or (isinstance(value, (dict, list)) and _knows_sat_h(value))
                   for key, value in record.items())
    if isinstance(record, list):
        return any(_knows_sat_h(item) for item in record)
    return False


def _numbers(value):
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [value]
    if isinstance(value, list):
        return [v for item in value for v in _numbers(item)]
    return []


def tolerance_for(key, chattering):
    """Return the :class:`Tolerance` of quantity ``key`` in a smooth or chattering run."""
    if not chattering:
        return SMOOTH
    return CHATTERING.get(key) or DERIVED.get(key, CHATTERING_DEFAULT)


#: Keys under which one run's record sits: the regime is decided there, per run.
RUN_KEYS = ('runs', 'results', 'cases')


def mismatches(committed, fresh, where='document', ignore=MACHINE_KEYS, chattering=None,
               key=None):
    """
    Return the differences between a committed result and a fresh one, as text lines.

    Structure, strings, booleans, integers and None must be equal; floats must agree
    within :func:`tolerance_for` their key.  The regime (smooth or chattering) is
    decided per run, from the committed record: each item of a ``runs`` (or
    ``results``, ``cases``) list is one run; a document with no such list is one run.
    ``ignore``: keys not compared at any depth (machine measurements).
    """
    if chattering is None:
        chattering = chatters(committed)
    out = []
    if isinstance(committed, dict):
        if not isinstance(fresh, dict):
            return [f'{where}: committed a dict, now {type(fresh).__name__}']
        keys = set(committed) - set(ignore)
        if keys != set(fresh) - set(ignore):
            return [f'{where}: keys differ: committed only {sorted(keys - set(fresh))}, '
                    f'now only {sorted(set(fresh) - set(ignore) - keys)}']
        for name in sorted(keys):
            out += mismatches(committed[name], fresh[name], f'{where}.{name}', ignore,
                              chattering, name)
    elif isinstance(committed, list):
        if not isinstance(fresh, list) or len(committed) != len(fresh):
            return [f'{where}: committed {len(committed)} items, now '
                    f'{len(fresh) if isinstance(fresh, list) else type(fresh).__name__}']
        per_run = key in RUN_KEYS
        for i, (a, b) in enumerate(zip(committed, fresh)):
            regime = chatters(a) if per_run else chattering
            out += mismatches(a, b, f'{where}[{i}]', ignore, regime, key)
    elif _is_float(committed) or _is_float(fresh):
        if not (_is_number(committed) and _is_number(fresh)):
            return [f'{where}: committed {committed!r}, now {fresh!r}']
        tolerance = tolerance_for(key, chattering)
        if not tolerance.holds(float(committed), float(fresh)):
            regime = 'chattering' if chattering else 'smooth'
            out.append(f'{where}: committed {committed!r}, now {fresh!r} (beyond the '
                       f'{regime} tolerance of {key}: rel {tolerance.rel:g}, abs '
                       f'{tolerance.abs:g})')
    elif committed != fresh:
        out.append(f'{where}: committed {committed!r}, now {fresh!r}')
    return out


def _is_float(value):
    return isinstance(value, float)


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def assert_matches(committed, fresh, where='document', ignore=MACHINE_KEYS):
    """Raise AssertionError listing :func:`mismatches` (the first 20), if there are any."""
    found = mismatches(committed, fresh, where, ignore)
    if found:
        raise AssertionError(f'{len(found)} difference(s) from the committed result:\n'
                             + '\n'.join(found[:20]))
