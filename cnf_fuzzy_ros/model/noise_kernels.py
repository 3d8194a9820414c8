"""
The measurement noise's draw compiled (Numba): numpy's stream, drawn faster.

model/model_error.py's ModelError.measurement_noise imports this module when a run has
noise (importing Numba loads SciPy, which a CLI's start-up leaves for later).
"""

from numba import njit
import numpy as np

__all__ = ['scaled_normals']


@njit(cache=True)
def scaled_normals(generator, ticks, deviations):
    """
    Return ``generator.standard_normal((ticks, columns))`` times each column's deviation.

    Drawn row by row: Numba's Generator gives the same numbers as numpy's (a test compares
    the two to the bit), about 4 times faster on a 20 s run's 80 000 draws (commit d896908).
    """
    table = np.empty((ticks, deviations.shape[0]))
    for k in range(ticks):
        for j in range(deviations.shape[0]):
            table[k, j] = generator.standard_normal() * deviations[j]
    return table
