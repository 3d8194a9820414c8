"""
Identification of an arm's drive from a recorded run: armature, viscous and Coulomb friction.

ROS-free (numpy, scipy, Pinocchio); docs/identification.md explains the choices.  The
model, Eq. (I1), per joint i of n:

    tau_i = [M(q) qddot + C(q, qdot) qdot + G(q)]_i + a_i qddot_i + b_i qdot_i + c_i sgn(qdot_i)

The rigid-body part comes from the URDF through Pinocchio (``rnea``); the drive
(a, b, c) = (armature, viscous, Coulomb) of each joint is unknown.  The default fit is one
least-squares problem of three unknowns per joint:

    y_i = tau_i - rnea(q, qdot, qddot)_i = [qddot_i, qdot_i, sgn(qdot_i)] (a_i, b_i, c_i)

With ``inertial`` the ten inertial parameters of each link enter too, Eq. (I1'):

    tau - rnea(q, qdot, qddot) = Y(q, qdot, qddot) dpi + D(qddot, qdot) (a, b, c)

with Y from ``pinocchio.computeJointTorqueRegressor`` (tau = Y pi exactly, pi the URDF's
parameters) and dpi the deviation from the URDF.  Not all of dpi can be told apart from
the torque (the regressor is rank deficient by the arm's structure): the identifiable set
is found on random states (:func:`base_columns`, the drive's columns first) and the rest
keep the URDF's value.

The samples, Eq. (I2).  ``torque[k]`` is the torque held over [t_k, t_(k+1)] (zero-order
hold: a command, or the effort of the next state).  The acceleration is the derivative of
the recorded velocity by a Savitzky-Golay filter (``scipy.signal.savgol_coeffs``, cubic,
a window of W = 2m + 1 samples, zero phase):

    qddot_k = sum_{j=-m..m} d_j qdot_(k+j) = integral K(s) qddot(s) ds,
    K = sum_{j > p} d_j on [t_(k+p), t_(k+p+1)]

so it is a weighted mean of the true acceleration with the kernel K (sum K dt = 1).  Every
other term of Eq. (I1) is averaged with the same K: the held torque exactly (dt sum_p K_p
torque_(k+p)), qdot and the bias C qdot + G by the trapezoid within each period, M(q)
qddot at the centre sample.  Both sides of Eq. (I1) are then the same mean, however much
the torque chatters (a low-pass of the torque alone would not match the acceleration's).
Without velocities in the states, qdot is first the filter's derivative of q, itself a
K-mean of the velocity: every term then takes K twice and Eq. (I3) the doubled window
(less exact: the centre-sample M(q) over a longer window).
Eq. (I3): sample k enters joint i's rows only if qdot_i keeps one sign over the whole
window k - m .. k + m, at a speed of at least a share (5 %) of the joint's peak speed, and
every signal is finite there: K never mixes the two Coulomb levels, and the slow motion
near a reversal, where a drive's friction is not Coulomb's, stays out.

The fit, Eq. (I4): x = argmin |A x - y| (``numpy.linalg.lstsq``), the residual r = y - A x,
sigma^2 = |r|^2 / (N - p), the covariance sigma^2 (A^T A)^-1 and each parameter's standard
error the root of its diagonal.  The condition number is that of A with each column scaled
to unit length (unit-free); above ``max_condition`` the data do not tell the parameters
apart and :func:`identify` refuses them (:class:`PoorExcitation`).
"""

from dataclasses import dataclass
import math

import numpy as np

__all__ = ['base_columns', 'condition_number', 'DEFAULT_MAX_CONDITION', 'DEFAULT_WINDOW',
           'DRIVE', 'filtered_signals', 'IdentificationError', 'identify',
           'inertial_parameters', 'kept_samples', 'least_squares', 'PoorExcitation']

#: The drive's parameters per joint: (name, schema parameter, unit).
DRIVE = (('armature', 'model.armature', 'kg*m^2'),
         ('viscous', 'model.viscous_friction', 'N*m*s/rad'),
         ('coulomb', 'model.coulomb_friction', 'N*m'))
#: Pinocchio's order of a body's ten inertial parameters (Inertia.toDynamicParameters):
#: the mass, the first moments m c and the inertia about the body frame's origin.
INERTIAL = ('m', 'mcx', 'mcy', 'mcz', 'Ixx', 'Ixy', 'Iyy', 'Ixz', 'Iyz', 'Izz')
#: Above this condition number of the column-scaled regressor the fit is refused.  To
#: first order the parameters' relative error is bounded by the condition number times
#: the data's relative error (Golub and Van Loan, the least-squares perturbation bound);
#: a drive's torque from its current and an acceleration from encoder counts are good to
#: 1e-3 at best, so 100 keeps that bound at the 10 % the identification is asked to meet.
#: A noise-free simulated run still fits well far above it (docs/identification.md).
DEFAULT_MAX_CONDITION = 100.0
#: [s] the Savitzky-Golay window of Eq. (I2) (51 samples at 1 kHz, cut-off near 25 Hz).
DEFAULT_WINDOW = 0.05
#: Eq. (I3): a sample enters a joint's rows only at a speed of at least this share of the
#: joint's peak speed (its 99th percentile) over the whole window: near rest friction is
#: not Coulomb's (stiction and the Stribeck dip on a real drive; on a simulated one the
#: integrator's stages flip the sign of a nearly stuck joint within a step).
DEFAULT_SPEED_FLOOR = 0.05
#: The polynomial order of the Savitzky-Golay filter (cubic: qddot from a quadratic).
POLYORDER = 3
#: A column whose distance from the span of the columns before it, on random states, is
#: below this share of its length is not identifiable (structural rank deficiency).
STRUCTURAL_TOLERANCE = 1e-8
#: Random states per unknown on which :func:`base_columns` finds the identifiable set.
STRUCTURAL_STATES_PER_UNKNOWN = 4


class IdentificationError(ValueError):
    """The data cannot be identified from; the message names the rule, in one line."""


class PoorExcitation(IdentificationError):
    """The regressor's condition number is above the threshold (the data excite too little)."""

    def __init__(self, message, condition):
        super().__init__(message)
        self.condition = condition


@dataclass
class Fit:
    """One least-squares fit, Eq. (I4)."""

    estimate: np.ndarray
    std_error: np.ndarray
    condition: float
    residual_rms: float
    residual_relative: float
    samples: int
    rank: int


@dataclass
class Identification:
    """
    What :func:`identify` found.

    ``drive``: {name: (n,) estimates} and ``drive_std_error`` likewise, for the names of
    :data:`DRIVE`; per joint the condition number, residual RMS [N*m], relative residual
    and kept samples (``joint_fits``: a Fit per joint; with ``inertial`` one Fit of the
    whole stack in ``stacked``).  ``inertial``: None, or {'names', 'urdf', 'estimate',
    'std_error', 'unidentifiable'}.
    """

    joints: tuple
    drive: dict
    drive_std_error: dict
    joint_fits: list
    samples: int
    window: int
    dt: float
    max_condition: float
    stacked: Fit = None
    inertial: dict = None

    @property
    def condition(self):
        """Return the condition number the refusal compares: the stack's, or the worst joint's."""
        if self.stacked is not None:
            return self.stacked.condition
        return max(fit.condition for fit in self.joint_fits)


def uniform_grid(t, signals):
    """
    Put samples on a uniform grid of the median stamp step (Eq. (I2) needs one).

    Returns (t_grid, dt, resampled signals): linear interpolation; a grid point farther
    than 1.5 dt from the nearest recorded stamp (a gap) is NaN in every signal, so that
    Eq. (I3) leaves its window out.  ``signals``: (N, n) arrays or None.
    """
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    if len(t) < 2 or not (steps > 0).all():
        raise IdentificationError(f'the joint states need distinct, increasing stamps (got '
                                  f'{len(t)} states)')
    dt = float(np.median(steps))
    if np.abs(steps - dt).max() <= 1e-6 * dt:
        return t, dt, signals
    grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    after = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    gap = (t[after] - t[after - 1]) > 1.5 * dt
    out = []
    for signal in signals:
        if signal is None:
            out.append(None)
            continue
        columns = [np.interp(grid, t, signal[:, j]) for j in range(signal.shape[1])]
        resampled = np.column_stack(columns)
        resampled[gap] = np.nan
        out.append(resampled)
    return grid, dt, out


def derivative_kernel(width, dt):
    """
    Return (d, K) of Eq. (I2) for a window of ``width`` = 2m + 1 samples ``dt`` apart.

    d_j (j = -m .. m) are the Savitzky-Golay derivative weights, K_p (p = -m .. m - 1)
    the kernel on each period that they average qddot with.
    """
    from scipy.signal import savgol_coeffs
    d = savgol_coeffs(width, POLYORDER, deriv=1, delta=dt, use='dot')
    return d, np.cumsum(d[::-1])[::-1][1:]


def held_mean(per_period, kernel, dt):
    """
    Return dt sum_p K_p x_(k+p) of a signal held over each period: (N, n), NaN at the ends.

    ``per_period[p]`` holds over [t_p, t_(p+1)]; ``kernel`` K_p for p = -m .. m - 1.
    """
    m = len(kernel) // 2
    out = np.full(per_period.shape, np.nan)
    if len(per_period) < 2 * m:
        return out
    windows = np.lib.stride_tricks.sliding_window_view(per_period, 2 * m, axis=0)
    out[m:len(per_period) - m + 1] = dt * (windows @ kernel)
    return out


def sampled_mean(sampled, kernel, dt):
    """Return the K-mean of a signal known at the samples, by the trapezoid in each period."""
    per_period = np.full(sampled.shape, np.nan)
    per_period[:-1] = 0.5 * (sampled[:-1] + sampled[1:])
    return held_mean(per_period, kernel, dt)


def kernel_mean(sampled, kernels, dt, held=False):
    """
    Return the mean of a signal with each of ``kernels`` in turn (Eq. (I2)), (N, n).

    ``held``: the signal holds over each period (the first kernel sums it exactly); else
    it is known at the samples (the trapezoid in each period).
    """
    out = sampled
    for i, kernel in enumerate(kernels):
        out = held_mean(out, kernel, dt) if held and i == 0 else sampled_mean(out, kernel, dt)
    return out


def filtered_signals(q, qdot, torque, dt, width):
    """
    Return Eq. (I2)'s means of the torque and qdot, qddot, the kernels and the velocity.

    Each (N, n) but the kernels: [K], or [K, K] when ``qdot`` is None and the velocity is
    the filter's derivative of q (itself a K-mean of the true velocity), so that every
    term is averaged as the acceleration is.
    """
    d, kernel = derivative_kernel(width, dt)
    kernels = [kernel]
    if qdot is None:
        qdot = _correlate(q, d)
        kernels = [kernel, kernel]
    qddot = _correlate(qdot, d)
    # the velocity from q is already one K-mean: it takes one fewer
    qdot_f = kernel_mean(qdot, kernels[1:] if len(kernels) > 1 else kernels, dt)
    return kernel_mean(torque, kernels, dt, held=True), qdot_f, qddot, kernels, qdot


def _correlate(x, weights):
    """Return sum_j w_j x_(k+j), j = -m .. m, at every sample k (NaN where x ends)."""
    m = len(weights) // 2
    out = np.full(x.shape, np.nan)
    if len(x) >= len(weights):
        windows = np.lib.stride_tricks.sliding_window_view(x, len(weights), axis=0)
        out[m:len(x) - m] = windows @ weights
    return out


def kept_samples(qdot, finite, half_window, speed_floor=DEFAULT_SPEED_FLOOR):
    """
    Eq. (I3): (N, n) mask of the samples that enter each joint's rows.

    Sample k is kept for joint i when, at every sample k - m .. k + m (m =
    ``half_window``), sgn(qdot_i) is the same and |qdot_i| is at least ``speed_floor``
    times the joint's peak speed (its 99th percentile), and ``finite`` (N,) holds.
    """
    n_samples = len(qdot)
    width = 2 * half_window + 1
    kept = np.zeros(qdot.shape, dtype=bool)
    if n_samples < width:
        return kept
    speed = np.abs(qdot)
    floor = speed_floor * np.percentile(speed[finite], 99, axis=0) if finite.any() \
        else np.full(qdot.shape[1], np.inf)
    fast = (speed >= floor) & (speed > 0)

    def whole_window(mask):
        total = np.concatenate([np.zeros((1,) + mask.shape[1:]), np.cumsum(mask, axis=0)])
        return total[width:] - total[:-width] == width
    same_sign = whole_window(fast & (qdot > 0)) | whole_window(fast & (qdot < 0))
    kept[half_window:n_samples - half_window] = same_sign & whole_window(finite)[:, None]
    return kept


def condition_number(a):
    """Return the condition number of ``a`` with unit-length columns (inf: rank-deficient)."""
    if a.shape[0] < a.shape[1]:
        return math.inf
    norms = np.linalg.norm(a, axis=0)
    if not (norms > 0).all():
        return math.inf
    singular = np.linalg.svd(a / norms, compute_uv=False)
    return math.inf if singular[-1] <= 0 else float(singular[0] / singular[-1])


def least_squares(a, y):
    """
    Eq. (I4): the least-squares fit of ``y`` (N,) by ``a`` (N, p); returns a :class:`Fit`.

    x from numpy.linalg.lstsq; sigma^2 = |r|^2 / (N - p); standard errors from the
    diagonal of sigma^2 (A^T A)^-1, computed through the SVD of A; the condition number
    of the column-scaled A (:func:`condition_number`).
    """
    n_rows, p = a.shape
    condition = condition_number(a)
    if n_rows <= p or not math.isfinite(condition):
        return Fit(np.full(p, np.nan), np.full(p, np.nan), math.inf, math.nan, math.nan,
                   n_rows, 0)
    x, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ x
    sigma2 = float(r @ r) / (n_rows - p)
    _, singular, vt = np.linalg.svd(a, full_matrices=False)
    covariance_diagonal = ((vt / singular[:, None]) ** 2).sum(axis=0) * sigma2
    norm_y = float(np.linalg.norm(y))
    return Fit(x, np.sqrt(covariance_diagonal), condition, math.sqrt(float(r @ r) / n_rows),
               float(np.linalg.norm(r)) / norm_y if norm_y > 0 else math.nan, n_rows, int(rank))


def _configurations(arm, q):
    return np.array([arm.configuration(row) for row in q])


def rigid_body_torque(arm, q, qdot, qddot, kernels, dt, rows):
    """
    Eq. (I2) of the rigid-body part at the ``rows`` samples, (N, n), NaN elsewhere.

    M(q_k) qddot_k (pinocchio.rnea at zero velocity minus G) plus the K-mean of the bias
    C qdot + G (rnea at zero acceleration at every sample, by the trapezoid).
    """
    import pinocchio as pin
    model, data = arm.model, arm.data
    config = _configurations(arm, q)
    zero = np.zeros(q.shape[1])
    finite = np.isfinite(q).all(axis=1) & np.isfinite(qdot).all(axis=1)
    bias = np.full(q.shape, np.nan)
    bias[finite] = [pin.rnea(model, data, c, v, zero) for c, v in zip(config[finite],
                                                                      qdot[finite])]
    out = kernel_mean(bias, kernels, dt)
    out[~rows] = np.nan
    out[rows] += [_inertia_times(pin, model, data, c, a)
                  for c, a in zip(config[rows], qddot[rows])]
    return out


def _inertia_times(pin, model, data, configuration, qddot):
    """Return M(q) qddot: rnea at zero velocity less the gravity."""
    zero = np.zeros(model.nv)
    return pin.rnea(model, data, configuration, zero, qddot) \
        - pin.computeGeneralizedGravity(model, data, configuration)


def inertial_parameters(arm):
    """Return (names, pi) of the URDF: ten parameters per moving body (:data:`INERTIAL`)."""
    names, values = [], []
    for joint in range(1, arm.model.njoints):
        names += [f'{arm.model.names[joint]}.{name}' for name in INERTIAL]
        values.append(np.asarray(arm.model.inertias[joint].toDynamicParameters()).ravel())
    return names, np.concatenate(values)


def torque_regressor(arm, q, qdot, qddot):
    """Y per sample, (N, n, 10 n_bodies): tau = Y pi (pinocchio.computeJointTorqueRegressor)."""
    import pinocchio as pin
    model, data = arm.model, arm.data
    config = _configurations(arm, q)
    return np.array([pin.computeJointTorqueRegressor(model, data, c, v, a).copy()
                     for c, v, a in zip(config, qdot, qddot)])


def averaged_regressor(arm, q, qdot, qddot, kernels, dt, rows):
    """
    Eq. (I2) of Y: Y(q_k, 0, qddot_k) - Y(q_k, 0, 0) plus the K-mean of Y(q, qdot, 0).

    (rows, n, 10 n_bodies) for the ``rows`` samples; Y is linear in the acceleration.
    """
    zero = np.zeros_like(q)
    finite = np.isfinite(q).all(axis=1) & np.isfinite(qdot).all(axis=1)
    bias = None
    for start, stop in _finite_runs(finite):
        part = torque_regressor(arm, q[start:stop], qdot[start:stop], zero[start:stop])
        if bias is None:
            bias = np.full((len(q),) + part.shape[1:], np.nan)
        bias[start:stop] = part
    flat = kernel_mean(bias.reshape(len(q), -1), kernels, dt).reshape(bias.shape)
    inertia = torque_regressor(arm, q[rows], zero[rows], qddot[rows]) \
        - torque_regressor(arm, q[rows], zero[rows], zero[rows])
    return flat[rows] + inertia


def _finite_runs(finite):
    """(start, stop) of each run of True in ``finite``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def _drive_columns(qddot, qdot_f, sign, joint):
    """Return joint ``joint``'s three drive columns: [qddot_i, qdot_i, sgn(qdot_i)]."""
    return np.column_stack([qddot[:, joint], qdot_f[:, joint], sign[:, joint]])


def _stacked(y_rows, inertial_rows, drive_blocks, n):
    """Stack rows of every joint: [D | Y] with D block-diagonal by joint (3 columns each)."""
    rows = []
    for i in range(n):
        block = np.zeros((len(drive_blocks[i]), 3 * n))
        block[:, 3 * i:3 * i + 3] = drive_blocks[i]
        rows.append(np.hstack([block, inertial_rows[i]]))
    return np.vstack(rows), np.concatenate(y_rows)


def base_columns(arm, seed=0):
    """
    Return the identifiable columns of [D | Y] (drive first, then the links' ten each).

    On random states (q uniform in the limits, or +-pi, qdot and qddot normal, seeded)
    the columns, scaled to unit length, are taken in order and one is kept when its
    distance from the span of the kept ones (the diagonal of R of an unpivoted QR) is
    at least :data:`STRUCTURAL_TOLERANCE`: the drive always, a link parameter only if
    the torque can tell it from the drive and the link parameters before it.
    """
    from scipy.linalg import qr
    n = len(arm.joints)
    p = 3 * n + 10 * (arm.model.njoints - 1)
    rng = np.random.default_rng(seed)
    states = max(STRUCTURAL_STATES_PER_UNKNOWN * p // n, 10)
    lower, upper = arm.position_limits
    low = np.where(np.isfinite(lower), lower, -math.pi)
    high = np.where(np.isfinite(upper), upper, math.pi)
    q = rng.uniform(low, high, size=(states, n))
    qdot = rng.standard_normal((states, n))
    qddot = rng.standard_normal((states, n))
    regressor = torque_regressor(arm, q, qdot, qddot)
    sign = np.sign(qdot)
    blocks = [_drive_columns(qddot, qdot, sign, i) for i in range(n)]
    a, _ = _stacked([np.zeros(states)] * n, [regressor[:, i, :] for i in range(n)], blocks, n)
    norms = np.linalg.norm(a, axis=0)
    # a column of round-off only (a first moment along a joint axis that moves nothing)
    zero = norms <= STRUCTURAL_TOLERANCE * norms.max()
    r = qr(a / np.where(zero, 1.0, norms), mode='r')[0]
    return np.flatnonzero((np.abs(np.diag(r)) >= STRUCTURAL_TOLERANCE) & ~zero)


def identify(arm, t, q, qdot, torque, window=DEFAULT_WINDOW, inertial=False,
             max_condition=DEFAULT_MAX_CONDITION, speed_floor=DEFAULT_SPEED_FLOOR,
             joint_names=None):
    """
    Fit Eq. (I1) (or (I1') with ``inertial``) to a recorded run; returns an Identification.

    ``arm``: a model.urdf_model.UrdfArm; ``t`` (N,) [s]; ``q`` (N, n), ``qdot`` (N, n) or
    None, ``torque`` (N, n) held over [t_k, t_(k+1)] (NaN where unknown), in the arm's
    joint order; ``window`` [s] the filter window of Eq. (I2) (rounded to 2m + 1 samples,
    m >= 2); ``speed_floor`` the share of Eq. (I3).  Raises PoorExcitation above
    ``max_condition`` (naming the joint and the number) and IdentificationError for data
    too short for the window.
    """
    n = len(arm.joints)
    names = tuple(joint_names or arm.joints)
    q = np.asarray(q, dtype=float).reshape(-1, n)
    torque = np.asarray(torque, dtype=float).reshape(-1, n)
    qdot = None if qdot is None else np.asarray(qdot, dtype=float).reshape(-1, n)
    t, dt, (q, qdot, torque) = uniform_grid(t, (q, qdot, torque))
    half = max(2, int(round(window / dt / 2.0)))
    width = 2 * half + 1
    if len(t) < 2 * width:
        raise IdentificationError(f'{len(t)} joint states are too few for the filter window '
                                  f'of {width} samples ({window:g} s at {dt:g} s; rule: at '
                                  'least two windows; a shorter --window, or a longer run)')
    tau_f, qdot_f, qddot, kernels, velocity = filtered_signals(q, qdot, torque, dt, width)
    finite = np.isfinite(tau_f).all(axis=1) & np.isfinite(qdot_f).all(axis=1) \
        & np.isfinite(qddot).all(axis=1) & np.isfinite(q).all(axis=1)
    # the kernels' whole reach: m samples each way per kernel
    kept = kept_samples(np.where(np.isfinite(velocity), velocity, 0.0), finite,
                        half * len(kernels), speed_floor)
    rows = kept.any(axis=1)
    residual_torque = np.full_like(tau_f, np.nan)
    if rows.any():
        residual_torque[rows] = tau_f[rows] - rigid_body_torque(
            arm, q, velocity, qddot, kernels, dt, rows)[rows]
    sign = np.sign(velocity)
    fits = []
    for i in range(n):
        k = kept[:, i]
        fits.append(least_squares(_drive_columns(qddot[k], qdot_f[k], sign[k], i),
                                  residual_torque[k, i]))
    result = Identification(names, {}, {}, fits, len(t), width, dt, max_condition)
    if inertial:
        _fit_inertial(arm, result, kept, rows, q, velocity, qdot_f, qddot, sign,
                      residual_torque, kernels)
    else:
        for j, (name, _, _) in enumerate(DRIVE):
            result.drive[name] = np.array([fit.estimate[j] for fit in fits])
            result.drive_std_error[name] = np.array([fit.std_error[j] for fit in fits])
    _refuse_poor_excitation(result, kept)
    return result


def _fit_inertial(arm, result, kept, rows, q, velocity, qdot_f, qddot, sign, residual_torque,
                  kernels):
    """Eq. (I1'): the stacked, per-joint weighted fit of the drive and the base inertial set."""
    n = len(arm.joints)
    names, urdf = inertial_parameters(arm)
    columns = base_columns(arm)
    regressor = np.zeros((len(kept), n, len(urdf)))
    if rows.any():
        regressor[rows] = averaged_regressor(arm, q, velocity, qddot, kernels, result.dt,
                                             rows)
    blocks = [_drive_columns(qddot[kept[:, i]], qdot_f[kept[:, i]], sign[kept[:, i]], i)
              for i in range(n)]
    y_rows = [residual_torque[kept[:, i], i] for i in range(n)]
    # rows of joint i weighted by 1 / sigma_i of its own drive fit (torques of a shoulder
    # and a wrist differ by orders of magnitude)
    weights = [1.0 / fit.residual_rms if fit.residual_rms > 0 else 1.0
               for fit in result.joint_fits]
    a, y = _stacked([w * y_i for w, y_i in zip(weights, y_rows)],
                    [w * regressor[kept[:, i], i, :] for i, w in enumerate(weights)],
                    [w * b for w, b in zip(weights, blocks)], n)
    fit = least_squares(a[:, columns], y)
    result.stacked = fit
    estimate = np.zeros(a.shape[1])
    std_error = np.full(a.shape[1], np.nan)
    estimate[columns], std_error[columns] = fit.estimate, fit.std_error
    for j, (name, _, _) in enumerate(DRIVE):
        result.drive[name] = estimate[j:3 * n:3]
        result.drive_std_error[name] = std_error[j:3 * n:3]
    link = columns[columns >= 3 * n] - 3 * n
    result.inertial = {
        'names': [names[c] for c in link], 'urdf': urdf[link],
        'estimate': urdf[link] + estimate[3 * n + link],
        'std_error': std_error[3 * n + link],
        'unidentifiable': [names[c] for c in range(len(names)) if c not in set(link)]}


def _refuse_poor_excitation(result, kept):
    """Raise PoorExcitation when a condition number is above the threshold (Eq. (I4))."""
    threshold = result.max_condition
    if result.stacked is None:
        worst = max(range(len(result.joints)), key=lambda i: result.joint_fits[i].condition)
        condition = result.joint_fits[worst].condition
        where = f'joint {result.joints[worst]!r}: '
        samples = f'{int(kept[:, worst].sum())} of {result.samples} samples'
    else:
        condition = result.stacked.condition
        where = 'the stacked inertial and drive regressor: '
        samples = f'{result.stacked.samples} rows'
    if condition <= threshold:
        return
    raise PoorExcitation(
        f"{where}the regressor's condition number {condition:.3g} is above {threshold:.3g} "
        f'({samples} kept by the velocity-sign rule; rule: the column-scaled regressor '
        'below --max-condition; record the bag with reference.mode: excitation)', condition)
