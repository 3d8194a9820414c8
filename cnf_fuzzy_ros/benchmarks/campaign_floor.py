"""
The floor under a paper-arm campaign's run: its libm calls and its noise draw, timed.

A run of the batch kernel (sim/batch_kernels.py) makes, per tick, calls into the C math
library that no arithmetic around them can remove without changing the results:

* the nominal model at the measured state (model/arm_kernels.py's paper_arm_terms_of):
  sin and cos of q_2 (one ``sincos``) and cos(q_1 + q_2);
* the same at each of the four RK4 stages of the plant (paper_arm_rk4_step);
* the law (control/joint_space_kernels.py's control_law): exp of rho_i per joint (2),
  one exp per fuzzy set of Eq. (4) (``fuzzy.centers``: 5 on the paper arm) and the
  leakage's e^c of Eq. (D1) (1).

The disturbance's sine is tabulated once per batch (plant_kernels.wave_table), so it is
not among them.  :func:`measure` times these calls, in a compiled loop of the same
counts over a run's ticks, and the draw of the run's measurement noise
(model/model_error.py's ModelError.measurement_noise); the campaign cannot go
faster per core than their sum, whatever the rest of the kernel costs.
"""

import math
import time

from numba import njit
import numpy as np

#: Per tick: (sincos, cos) pairs of the arm's terms (the law's one and four RK4 stages).
ARM_TERMS_PER_TICK = 5
#: Per tick on the paper arm with cnf_af2: exp of rho (2), of the 5 fuzzy sets, e^c (1).
EXPS_PER_TICK = 8
#: Runs timed per round.
RUNS_TIMED = 20


@njit(cache=True, error_model='numpy')
def _libm_calls(ticks, runs, exps):
    """Make a run's libm calls ``runs`` times; return their sum (kept, so none is dropped)."""
    total = 0.0
    for r in range(runs):
        q1, q2 = 0.1 + 1e-3 * r, -0.2
        for k in range(ticks):
            for stage in range(ARM_TERMS_PER_TICK):
                total += math.cos(q2) + math.sin(q2) + math.cos(q1 + q2)
                q1 += 1e-7
                q2 -= 1e-7
            for e in range(exps):
                total += math.exp(-(q1 + 1e-3 * e))
    return total


def measure(ticks, errors, rounds=3):
    """
    Return the floor per run [s of CPU]: its libm calls and its noise draw, medians.

    ``ticks`` per run; each round times one run per ModelError of ``errors`` (drawn from
    the campaign's distribution): its libm calls, timed once compiled (a first call
    loads them), and its noise, ModelError.measurement_noise as the campaign draws it.
    """
    _libm_calls(2, 1, EXPS_PER_TICK)
    runs = len(errors)
    libm, noise = [], []
    for _ in range(rounds):
        start = time.process_time()
        _libm_calls(ticks, runs, EXPS_PER_TICK)
        libm.append((time.process_time() - start) / runs)
        start = time.process_time()
        for error in errors:
            error.measurement_noise(ticks, 2)
        noise.append((time.process_time() - start) / runs)
    return {'libm_calls_per_tick': {'sincos': ARM_TERMS_PER_TICK, 'cos': ARM_TERMS_PER_TICK,
                                    'exp': EXPS_PER_TICK},
            'libm_cpu_s_per_run': float(np.median(libm)),
            'noise_cpu_s_per_run': float(np.median(noise)),
            'ticks': ticks, 'runs_timed': runs, 'rounds': rounds}


def floor_wall_s(floor, runs, cores):
    """Return the wall time [s] of ``runs`` runs at the floor on ``cores`` busy cores."""
    return (floor['libm_cpu_s_per_run'] + floor['noise_cpu_s_per_run']) * runs / cores
