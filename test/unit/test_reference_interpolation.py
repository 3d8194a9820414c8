"""The quintic between reference points (reference_buffer R1) against other oracles."""

import math

from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.safety.reference_buffer import quintic, ReferenceBuffer
import numpy as np
import pytest

MS = 1_000_000   # [ns]


def test_the_quintic_reproduces_any_polynomial_of_degree_five():
    """Oracle: numpy's polyval of random quintics and of their derivatives."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        coefficients = rng.normal(size=(3, 6))         # three joints
        h = float(rng.uniform(1e-3, 2.0))
        polys = [np.poly1d(c) for c in coefficients]

        def at(tau):
            return tuple(tuple(float(p.deriv(m)(tau)) if m else float(p(tau)) for p in polys)
                         for m in range(3))
        start, end = at(0.0), at(h)
        for s in rng.uniform(0.0, 1.0, size=5):
            got = quintic(start, end, h, float(s))
            expected = at(s * h)
            for m in range(3):
                scale = max(1.0, max(abs(v) for v in expected[m]))
                assert np.allclose(got[m], expected[m], rtol=0, atol=1e-9 * scale)


def test_the_quintic_meets_both_end_points_with_their_derivatives():
    start = ((0.3, -1.0), (2.0, 0.5), (-4.0, 7.0))
    end = ((1.3, 0.25), (-1.0, 0.0), (3.0, -2.0))
    for s, expected in ((0.0, start), (1.0, end)):
        got = quintic(start, end, 0.02, s)
        assert np.allclose(np.array(got), np.array(expected), rtol=0, atol=1e-9)


@pytest.mark.parametrize('publish_rate', [1000.0, 100.0, 20.0])
def test_windows_of_the_sine_interpolate_to_the_analytic_reference(publish_rate):
    """
    A window on the grid j / publish_rate, states between its points: <= 1e-6 rad.

    Oracle: math.sin and its derivatives at the state's time; 1000 Hz is the default grid
    of the windows trajectory_generator publishes; 100 and 20 Hz show the margin.
    """
    reference = Reference(amplitude=[1.0, 0.5], frequency=[1.0, 3.0], phase=[0.0, 0.4],
                          offset=[0.0, -0.2])
    period_ns = round(1e9 / publish_rate)
    grid = list(range(0, 21))
    buffer = ReferenceBuffer(lockstep=True)
    buffer.add_window([j * period_ns for j in grid],
                      [reference.sample(j * period_ns * 1e-9) for j in grid])
    worst = 0.0
    for k in range(1, 20 * 7):
        stamp = k * period_ns // 7 + 13        # off the grid
        q, qdot, qddot = buffer.at(stamp)
        t = stamp * 1e-9
        for i, (a, w, ph, off) in enumerate(((1.0, 1.0, 0.0, 0.0), (0.5, 3.0, 0.4, -0.2))):
            worst = max(worst, abs(q[i] - (off + a * math.sin(w * t + ph))))
            assert qdot[i] == pytest.approx(a * w * math.cos(w * t + ph), abs=1e-4)
            assert qddot[i] == pytest.approx(-a * w * w * math.sin(w * t + ph), abs=1e-2)
    assert worst <= 1e-6
    if publish_rate == 1000.0:
        assert worst <= 1e-12


def test_at_a_grid_point_the_sample_is_returned_exactly():
    reference = Reference()
    buffer = ReferenceBuffer(lockstep=True)
    stamps = [j * MS for j in range(100)]
    buffer.add_window(stamps, [reference.sample(s * 1e-9) for s in stamps])
    for j in range(100):
        assert buffer.at(j * MS) == reference.sample(j * MS * 1e-9)
