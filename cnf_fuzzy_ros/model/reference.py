"""
Reference trajectories q_d(t), qdot_d(t), qddot_d(t).

``sine``: q_d = offset + amplitude sin(frequency t + phase), per joint; the paper's task
is amplitude 1, frequency 1 rad/s, phase 0, offset 0 on both joints (errata E8).
``step``: a set point, CNF's home task: q_d = offset before ``step_time``, then
``step_target``; its derivatives are zero.
``excitation``: a periodic multisine per joint for identification (docs/identification.md),
Eq. (X1):

    q_d,i(t) = offset_i + s_i sum_{k=1..K} sin(2 pi k f0 t + phi_ik),
    phi_ik = -pi k (k - 1) / K - 2 pi k i / n        (i = 0 .. n-1)

K harmonics of the base frequency f0 (period 1 / f0), Schroeder's phases (a low crest
factor) with joint i delayed by i / n of the period, so that no two joints move alike.
The scale s_i is the largest that keeps, for every t, Eq. (X2):

    s_i P_0 <= amplitude_i,   s_i P_1 <= the joint's velocity limit,
    s_i P_2 <= max_acceleration_i

where P_d is the peak over one period of |d^d/dt^d sum_k sin(2 pi k f0 t + phi_ik)| (the
same for every joint: a time shift), taken on a grid of 200 K points per period plus the
most the signal can rise between grid points (:func:`excitation_peaks`): the position
band of the sine (offset +- amplitude, inside the URDF's limits), the URDF's <limit
velocity> (none on the paper arm) and reference.excitation_max_acceleration.
"""

import math

from cnf_fuzzy_ros.params import settings
import numpy as np


class Reference:
    """
    A per-joint reference; :meth:`sample` returns (q_d, qdot_d, qddot_d) as tuples.

    Settings (:data:`SETTINGS`) left out take their schema defaults.
    """

    #: Keyword -> the schema parameter that gives its value and default.
    SETTINGS = {'mode': 'reference.mode', 'amplitude': 'reference.amplitude',
                'frequency': 'reference.frequency', 'phase': 'reference.phase',
                'offset': 'reference.offset', 'step_target': 'reference.step_target',
                'step_time': 'reference.step_time',
                'base_frequency': 'reference.excitation_base_frequency',
                'harmonics': 'reference.excitation_harmonics',
                'max_acceleration': 'reference.excitation_max_acceleration'}
    #: The modes :meth:`sample` knows.
    MODES = ('sine', 'step', 'excitation')

    def __init__(self, velocity_limit=None, **given):
        value = settings.resolve(self.SETTINGS, given, 'Reference')
        mode = value['mode']
        if mode not in self.MODES:
            raise ValueError(f"reference mode must be one of {', '.join(self.MODES)}, "
                             f'not {mode!r}')
        self.mode = mode
        self.amplitude = tuple(float(v) for v in value['amplitude'])
        self.frequency = tuple(float(v) for v in value['frequency'])
        self.phase = tuple(float(v) for v in value['phase'])
        self.offset = tuple(float(v) for v in value['offset'])
        self.step_target = tuple(float(v) for v in value['step_target'])
        self.step_time = float(value['step_time'])
        if mode == 'excitation':
            self._excitation(value, velocity_limit)

    def _excitation(self, value, velocity_limit):
        """Set the multisine of Eq. (X1): frequencies, phases and the scale of Eq. (X2)."""
        n, harmonics = len(self.offset), int(value['harmonics'])
        base = float(value['base_frequency'])
        if not (base > 0.0 and math.isfinite(base)) or harmonics < 1:
            raise ValueError(f'Reference: excitation needs base_frequency > 0 (got {base!r}) '
                             f'and harmonics >= 1 (got {harmonics!r})')
        velocity = np.full(n, math.inf) if velocity_limit is None \
            else np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,))
        accel = np.broadcast_to(np.asarray(value['max_acceleration'], dtype=float), (n,))
        k = np.arange(1, harmonics + 1, dtype=float)
        w0 = 2.0 * math.pi * base
        #: (K,) angular frequencies [rad/s] and (n, K) phases of Eq. (X1)
        self.excitation_frequencies = w0 * k
        self.excitation_phases = (-math.pi * k * (k - 1.0) / harmonics)[None, :] \
            - 2.0 * math.pi * k[None, :] * np.arange(n)[:, None] / n
        peaks = excitation_peaks(base, harmonics)
        with np.errstate(divide='ignore'):
            scale = np.minimum.reduce([np.abs(self.amplitude) / peaks[0],
                                       velocity / peaks[1], accel / peaks[2]])
        #: (n,) the scale s_i of Eq. (X2)
        self.excitation_scale = scale

    @classmethod
    def from_config(cls, cfg):
        arm = getattr(cfg, 'arm', None)
        return cls(velocity_limit=None if arm is None else velocity_limits(arm),
                   **settings.from_config(cls.SETTINGS, cfg))

    def sample(self, t):
        """Return (q_d, qdot_d, qddot_d) at time ``t`` [s], each a tuple per joint."""
        if self.mode == 'step':
            q = self.step_target if t >= self.step_time else self.offset
            return q, (0.0,) * len(q), (0.0,) * len(q)
        if self.mode == 'excitation':
            pos, vel, acc = self.series(np.array([float(t)]))
            return tuple(pos[0].tolist()), tuple(vel[0].tolist()), tuple(acc[0].tolist())
        pos, vel, acc = [], [], []
        for a, w, ph, off in zip(self.amplitude, self.frequency, self.phase, self.offset):
            s = math.sin(w * t + ph)
            c = math.cos(w * t + ph)
            pos.append(off + a * s)
            vel.append(a * w * c)
            acc.append(-a * w * w * s)
        return tuple(pos), tuple(vel), tuple(acc)

    def series(self, t):
        """Vectorised :meth:`sample` for an array ``t`` (N,); returns three (N, n) arrays."""
        t = np.asarray(t, dtype=float)
        if self.mode == 'step':
            pos = np.where((t >= self.step_time)[:, None], self.step_target, self.offset)
            return pos, np.zeros_like(pos), np.zeros_like(pos)
        if self.mode == 'excitation':
            return self._excitation_series(t)
        a, w = np.array(self.amplitude), np.array(self.frequency)
        arg = w[None, :] * t[:, None] + np.array(self.phase)[None, :]
        s, c = np.sin(arg), np.cos(arg)
        return np.array(self.offset) + a * s, a * w * c, -a * w * w * s

    def _excitation_series(self, t):
        """Eq. (X1) and its two time derivatives at the times ``t`` (N,): three (N, n)."""
        w = self.excitation_frequencies
        arg = t[:, None, None] * w[None, None, :] + self.excitation_phases[None, :, :]
        s, c = np.sin(arg), np.cos(arg)
        scale = self.excitation_scale[None, :]
        return (np.array(self.offset) + scale * s.sum(axis=2), scale * (c * w).sum(axis=2),
                -scale * (s * w * w).sum(axis=2))


#: Grid points per harmonic and period on which :func:`excitation_peaks` looks.
PEAK_GRID_PER_HARMONIC = 200


def excitation_peaks(base_frequency, harmonics):
    """
    Return (P_0, P_1, P_2) of Eq. (X2): the peaks of a unit-scale multisine and its rates.

    The signal x(t) = sum_{k=1..K} sin(k w0 t + phi_k) with Schroeder's phases (joint 0
    of Eq. (X1); the other joints are time shifts of it, with the same peaks).  Each
    peak is the largest |x^(d)| on a grid of 200 K points over one period plus the most
    |x^(d)| can exceed its value at the nearest grid point, (dt / 2)^2 / 2 sum_k
    (k w0)^(d + 2) (at an extremum the slope is zero): an upper bound for every t.
    """
    k = np.arange(1, harmonics + 1, dtype=float)
    w = 2.0 * math.pi * base_frequency * k
    phase = -math.pi * k * (k - 1.0) / harmonics
    points = PEAK_GRID_PER_HARMONIC * harmonics
    step = 1.0 / (base_frequency * points)
    arg = np.arange(points)[:, None] * step * w[None, :] + phase[None, :]
    s, c = np.sin(arg), np.cos(arg)
    grid = (np.abs(s.sum(axis=1)).max(), np.abs((c * w).sum(axis=1)).max(),
            np.abs((s * w * w).sum(axis=1)).max())
    rise = 0.5 * (0.5 * step) ** 2
    return tuple(float(g + rise * (w ** (d + 2)).sum()) for d, g in enumerate(grid))


def velocity_limits(arm):
    """
    Return the velocity limit [rad/s] of each joint of a robot_model.Arm (inf where none).

    The URDF's <limit velocity> through Pinocchio's ``model.velocityLimit``; the paper's
    closed-form arm has none.
    """
    pinocchio_model = getattr(arm.model, 'model', None)
    if pinocchio_model is None:
        return np.full(arm.n_joints, math.inf)
    limits = np.array(pinocchio_model.velocityLimit, dtype=float)
    # Pinocchio's "none" is DBL_MAX (as for the position limits, urdf_model._NO_LIMIT)
    return np.where((limits > 0.0) & (limits < 1e300), limits, math.inf)
