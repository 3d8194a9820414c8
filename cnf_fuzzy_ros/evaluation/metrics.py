"""
Tracking metrics of one closed-loop run, computed from its time series alone.

The same function serves the offline simulator, the bringup (from what crossed the
topics) and the bag analysis.  Units: rad for errors, rad*s for IAE, s for times,
N*m for torques.  Nothing here returns NaN: a quantity that does not exist is None.

Ticks at the torque limit are counted in two parts (:func:`torque_limit_split`): the
ticks of the start window, the first :data:`TORQUE_START_WINDOW` seconds after the
series' first sample (the start, or the activation for a series that begins there), and
the fraction of the ticks after it.  A bound on the second part does not move with the
run length.  ``torque_limit_fraction``, the old measure over the whole run, is kept for
comparison.
"""

from dataclasses import dataclass, field

import numpy as np

#: Start window of the torque-limit count [s]: the paper arm's start transient (the arm
#: at rest while q_d = sin t moves at 1 rad/s) holds the torque at its limit for ~0.1 s;
#: 0.5 s covers five times that, for a slower loop or a perturbed plant, and leaves 97.5 %
#: of a 20 s run to the fraction.  (The 5 s of max_abs_error_after_5s is the adaptive
#: law's learning time; torque at the limit at 1-5 s is no start transient.)
TORQUE_START_WINDOW = 0.5
#: Arrays of a :class:`RunSeries`, each (N,) or (N, n) for n joints.
SERIES_FIELDS = ('t', 'q', 'qdot', 'q_ref', 'qdot_ref', 'tau', 'uncertainty',
                 'compensation', 'theta_norm', 'rho', 'accel_saturated', 'torque_saturated')


@dataclass
class RunSeries:
    """
    Time series of one run, one row per control tick; per-joint arrays are (N, n).

    ``tau`` is the commanded torque, ``uncertainty`` the true F [N*m] and
    ``compensation`` the torque the compensator cancels, M(q) fhat [N*m].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_ref: np.ndarray
    qdot_ref: np.ndarray
    tau: np.ndarray
    uncertainty: np.ndarray
    compensation: np.ndarray
    theta_norm: np.ndarray
    rho: np.ndarray
    accel_saturated: np.ndarray
    torque_saturated: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def error(self):
        """Tracking error e = q - q_d, (N, n) [rad]."""
        return self.q - self.q_ref

    @property
    def n_joints(self):
        """Joint count n: the columns of q."""
        return np.shape(self.q)[1]

    def __len__(self):
        return len(self.t)

    def arrays(self):
        return {name: getattr(self, name) for name in SERIES_FIELDS}


def tracking_error(q, q_ref):
    """Return e = q - q_d (the paper's sign)."""
    return np.asarray(q, dtype=float) - np.asarray(q_ref, dtype=float)


def overshoot(t, e):
    """
    Overshoot of one joint's tracking error [rad] over the samples given.

    The error's first excursion sets the side it approaches from; the overshoot is the
    largest excursion to the other side after the first zero crossing (0 if none).
    compute_metrics applies it to the transient, t < error_window_start.
    """
    nonzero = np.flatnonzero(np.abs(e) > 1e-12)
    if nonzero.size == 0:
        return 0.0
    side = np.sign(e[nonzero[0]])
    crossed = np.flatnonzero(side * e < 0.0)
    if crossed.size == 0:
        return 0.0
    return float(max(0.0, np.max(-side * e[crossed[0]:])))


def settling_time(t, e, band):
    """Time after which |e| stays within ``band`` [s]; None if it never settles."""
    outside = np.flatnonzero(np.abs(e) > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= len(t):
        return None
    return float(t[last + 1])


def at_torque_limit(tau, limit):
    """Return |tau| >= limit (1 - 1e-12), per tick: the ticks the torque sits at its limit."""
    return np.abs(np.asarray(tau, dtype=float)) >= float(limit) * (1.0 - 1e-12)


def torque_limit_split(t, at_limit, window=TORQUE_START_WINDOW):
    """
    Split one joint's ticks at the torque limit at ``t[0] + window``.

    Returns ``(ticks_in_start, fraction_after_start, fraction_whole_run)``: the number of
    ticks at the limit with t - t[0] < window, the fraction of the ticks with
    t - t[0] >= window that are at the limit (None when the run ends inside the window),
    and the old measure, the fraction of all ticks.
    """
    t = np.asarray(t, dtype=float)
    at_limit = np.asarray(at_limit, dtype=bool)
    start = (t - t[0]) < window
    after = ~start
    return (int(np.count_nonzero(at_limit[start])),
            float(np.mean(at_limit[after])) if after.any() else None,
            float(np.mean(at_limit)))


def compute_metrics(series, torque_limit, error_window_start=5.0, settling_band=0.02,
                    has_compensator=True, torque_start_window=TORQUE_START_WINDOW):
    """
    Per-joint metrics of a :class:`RunSeries` as a JSON-ready dict (lists of n per joint).

    rms_error, iae, max_abs_error_after_5s (after ``error_window_start``), overshoot,
    settling_time, torque_total_variation = sum |tau(k+1) - tau(k)|,
    torque_limit_ticks_in_start and torque_limit_fraction_after_start
    (:func:`torque_limit_split` at ``torque_start_window``), torque_limit_fraction (the
    old whole-run fraction, for comparison), rms_compensation_error = RMS(F - M(q) fhat),
    accel_saturation_fraction, theta_norm_final / _max / _mid (at half the run; None
    without a compensator).  ``torque_limit`` has one entry per joint.
    """
    t = np.asarray(series.t, dtype=float)
    n = len(t)
    if n == 0:
        raise ValueError('no samples to compute metrics from')
    e = tracking_error(series.q, series.q_ref)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if n > 1 else 0.0))
    late = t >= error_window_start
    tau = np.asarray(series.tau, dtype=float)
    limit = np.asarray(torque_limit, dtype=float)
    if e.ndim != 2 or limit.shape != (e.shape[1],):
        raise ValueError(f'torque_limit has {limit.size} entries for a series of '
                         f'{e.shape[1] if e.ndim == 2 else "no"} joints: need one per joint')
    comp_err = np.asarray(series.uncertainty, float) - np.asarray(series.compensation, float)
    theta = np.asarray(series.theta_norm, dtype=float)
    has_f = series.extra.get('has_uncertainty', True)

    def per_joint(fn):
        return [fn(j) for j in range(e.shape[1])]
    split = per_joint(lambda j: torque_limit_split(t, at_torque_limit(tau[:, j], limit[j]),
                                                   torque_start_window))

    metrics = {
        'samples': n,
        'duration': float(t[-1] - t[0] + (dt[-1] if n > 1 else 0.0)),
        'rms_error': per_joint(lambda j: float(np.sqrt(np.mean(e[:, j] ** 2)))),
        'iae': per_joint(lambda j: float(np.sum(np.abs(e[:, j]) * dt))),
        'max_abs_error_after_5s': per_joint(
            lambda j: float(np.max(np.abs(e[late, j]))) if late.any() else None),
        'rms_error_after_5s': per_joint(
            lambda j: float(np.sqrt(np.mean(e[late, j] ** 2))) if late.any() else None),
        'overshoot': per_joint(lambda j: overshoot(t[~late], e[~late, j])),
        'settling_time': per_joint(lambda j: settling_time(t, e[:, j], settling_band)),
        'torque_total_variation': per_joint(
            lambda j: float(np.sum(np.abs(np.diff(tau[:, j]))))),
        'torque_limit_ticks_in_start': [part[0] for part in split],
        'torque_limit_fraction_after_start': [part[1] for part in split],
        'torque_limit_fraction': [part[2] for part in split],
        'accel_saturation_fraction': per_joint(
            lambda j: float(np.mean(np.asarray(series.accel_saturated)[:, j]))),
        'rms_compensation_error': per_joint(
            lambda j: float(np.sqrt(np.mean(comp_err[:, j] ** 2))) if has_f else None),
        'theta_norm_final': float(theta[-1]) if has_compensator else None,
        'theta_norm_max': float(np.max(theta)) if has_compensator else None,
        'theta_norm_mid': float(theta[n // 2]) if has_compensator else None,
    }
    return metrics


def assert_finite_metrics(metrics):
    """Raise ValueError if any metric is NaN or inf (None is allowed and means 'none')."""
    for key, value in metrics.items():
        for item in (value if isinstance(value, list) else [value]):
            if item is not None and not np.isfinite(item):
                raise ValueError(f'metric {key} is not finite: {value}')
