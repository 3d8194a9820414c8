"""
Reference trajectories q_d(t), qdot_d(t), qddot_d(t).

``sine``: q_d = offset + amplitude sin(frequency t + phase), per joint; the paper's task
is amplitude 1, frequency 1 rad/s, phase 0, offset 0 on both joints (errata E8).
``step``: a set point, CNF's home task: q_d = offset before ``step_time``, then
``step_target``; its derivatives are zero.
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
                'step_time': 'reference.step_time'}

    def __init__(self, **given):
        value = settings.resolve(self.SETTINGS, given, 'Reference')
        mode = value['mode']
        if mode not in ('sine', 'step'):
            raise ValueError(f"reference mode must be 'sine' or 'step', not {mode!r}")
        self.mode = mode
        self.amplitude = tuple(float(v) for v in value['amplitude'])
        self.frequency = tuple(float(v) for v in value['frequency'])
        self.phase = tuple(float(v) for v in value['phase'])
        self.offset = tuple(float(v) for v in value['offset'])
        self.step_target = tuple(float(v) for v in value['step_target'])
        self.step_time = float(value['step_time'])

    @classmethod
    def from_config(cls, cfg):
        return cls(**settings.from_config(cls.SETTINGS, cfg))

    def sample(self, t):
        """Return (q_d, qdot_d, qddot_d) at time ``t`` [s], each a tuple per joint."""
        if self.mode == 'step':
            q = self.step_target if t >= self.step_time else self.offset
            return q, (0.0,) * len(q), (0.0,) * len(q)
        pos, vel, acc = [], [], []
        for a, w, ph, off in zip(self.amplitude, self.frequency, self.phase, self.offset):
            s = math.sin(w * t + ph)
            c = math.cos(w * t + ph)
            pos.append(off + a * s)
            vel.append(a * w * c)
            acc.append(-a * w * w * s)
        return tuple(pos), tuple(vel), tuple(acc)

    def series(self, t):
        """Vectorised :meth:`sample` for an array ``t`` (N,); returns three (N, 2) arrays."""
        t = np.asarray(t, dtype=float)
        if self.mode == 'step':
            pos = np.where((t >= self.step_time)[:, None], self.step_target, self.offset)
            return pos, np.zeros_like(pos), np.zeros_like(pos)
        a, w = np.array(self.amplitude), np.array(self.frequency)
        arg = w[None, :] * t[:, None] + np.array(self.phase)[None, :]
        s, c = np.sin(arg), np.cos(arg)
        return np.array(self.offset) + a * s, a * w * c, -a * w * w * s
