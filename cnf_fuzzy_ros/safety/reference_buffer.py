"""
Pairing a joint state with the reference at its stamp (ROS-free).

The reference arrives as JointTrajectory messages: windows of points on a time grid
(trajectory_generator's default) or one point per message (MoveIt Servo style).  Each
point is (q_d, qdot_d, qddot_d) at its time (header.stamp + time_from_start).
:class:`ReferenceBuffer` keeps the points known so far in time order:

- :meth:`ReferenceBuffer.add_window`: a message's points replace every stored point at
  or after the message's first point (the joint_trajectory_controller rule: the newest
  trajectory wins from its start on); a one-point message is a window of one point;
- :meth:`ReferenceBuffer.at`: the reference at a state's stamp t: the stored point
  itself when one is at t, else the quintic (:func:`quintic`) between the two points
  that bracket t.  Where only one side is known: in lockstep nothing until a point at
  or after t is known (one may still come), which keeps the run deterministic; in
  realtime the newest point before t is held (no later point yet), or the oldest known
  point when every point is later.

Points before the one that starts the bracketing interval are dropped (states come in
time order), and beyond the capacity the oldest go.  :func:`step_dt` is the
controller's dt rule.  Times are integer nanoseconds.
"""

import bisect

__all__ = ['MAX_REFERENCES', 'ReferenceBuffer', 'quintic', 'step_dt', 'DT_SPAN_PERIODS']

#: Reference points kept at least (a window is kept whole whatever its length).
MAX_REFERENCES = 256
#: A stamp difference up to this many nominal periods is taken as the step's dt.
DT_SPAN_PERIODS = 10.0


def quintic(start, end, h, s):
    """
    Return (q, qdot, qddot) at s in [0, 1] of the interval [t0, t0 + h] (reference_buffer R1).

    Eq. (R1) of docs/ros_interface.md: per joint the polynomial of degree five with
    q, qdot, qddot of ``start`` at s = 0 and of ``end`` at s = 1 (time t = t0 + s h, h in
    seconds), written in the Hermite basis

        q(s) = H0 q0 + H1 h v0 + H2 h^2 a0 + H3 h^2 a1 + H4 h v1 + H5 q1,
        H0 = 1 - 10 s^3 + 15 s^4 - 6 s^5,   H5 = 1 - H0,
        H1 = s - 6 s^3 + 8 s^4 - 3 s^5,     H4 = -4 s^3 + 7 s^4 - 3 s^5,
        H2 = (s^2 - 3 s^3 + 3 s^4 - s^5) / 2,  H3 = (s^3 - 2 s^4 + s^5) / 2,

    and its first and second time derivatives (d/dt = (1/h) d/ds).  ``start`` and
    ``end`` are (q, qdot, qddot) tuples per joint.  Plain floats: it runs once per
    control step between grid points.
    """
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5
    h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5
    h2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5)
    h3 = 0.5 * (s3 - 2.0 * s4 + s5)
    h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5
    # d/ds of the basis
    d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4
    d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4
    d2 = 0.5 * (2.0 * s - 9.0 * s2 + 12.0 * s3 - 5.0 * s4)
    d3 = 0.5 * (3.0 * s2 - 8.0 * s3 + 5.0 * s4)
    d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4
    # d2/ds2 of the basis
    e0 = -60.0 * s + 180.0 * s2 - 120.0 * s3
    e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3
    e2 = 0.5 * (2.0 - 18.0 * s + 36.0 * s2 - 20.0 * s3)
    e3 = 0.5 * (6.0 * s - 24.0 * s2 + 20.0 * s3)
    e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3
    hh = h * h
    q, v, a = [], [], []
    for q0, v0, a0, q1, v1, a1 in zip(*start, *end):
        dq, hv0, hv1, ha0, ha1 = q1 - q0, h * v0, h * v1, hh * a0, hh * a1
        # H5 = 1 - H0: q0 H0 + q1 H5 = q0 + (q1 - q0) H5
        q.append(q0 + dq * (1.0 - h0) + h1 * hv0 + h2 * ha0 + h3 * ha1 + h4 * hv1)
        v.append((-d0 * dq + d1 * hv0 + d2 * ha0 + d3 * ha1 + d4 * hv1) / h)
        a.append((-e0 * dq + e1 * hv0 + e2 * ha0 + e3 * ha1 + e4 * hv1) / hh)
    return tuple(q), tuple(v), tuple(a)


class ReferenceBuffer:
    """Reference points by their time [ns], ascending; at least ``capacity`` kept."""

    def __init__(self, lockstep, capacity=MAX_REFERENCES):
        self.lockstep = bool(lockstep)
        self.capacity = int(capacity)
        self.stamps = []   # time [ns] of each point, ascending
        self.points = []   # (q, qdot, qddot) of each point

    def __len__(self):
        return len(self.stamps)

    @property
    def newest(self):
        """Return the time [ns] of the newest known point, or None."""
        return self.stamps[-1] if self.stamps else None

    def add_window(self, stamps, points):
        """
        Take one message's points: ``stamps`` [ns] ascending, ``points`` (q, qdot, qddot).

        Every stored point at or after ``stamps[0]`` is replaced by the window (a newer
        trajectory wins from its start on).  Beyond the capacity (or twice the window's
        length, if more) the oldest points go.
        """
        if not stamps:
            return
        stored = self.stamps
        if stored and stored[-1] >= stamps[0]:
            cut = bisect.bisect_left(stored, stamps[0])
            del stored[cut:], self.points[cut:]
        stored.extend(stamps)
        self.points.extend(points)
        excess = len(stored) - max(self.capacity, 2 * len(stamps))
        if excess > 0:
            del stored[:excess], self.points[:excess]

    def add(self, stamp_ns, point):
        """Take a one-point message: ``point`` at ``stamp_ns`` replaces any at or after it."""
        self.add_window((stamp_ns,), (point,))

    def at(self, stamp_ns):
        """Return (q, qdot, qddot) at ``stamp_ns``, or None if it is not known yet."""
        stamps = self.stamps
        if not stamps:
            return None
        if stamps[-1] < stamp_ns:
            if self.lockstep:
                return None   # a point for (stamps[-1], stamp_ns] may still come
            where = len(stamps) - 1   # hold the newest point
        else:
            where = bisect.bisect_right(stamps, stamp_ns) - 1
            if where < 0:
                # every point is later (a trajectory that starts ahead of the state):
                # its first point, in both modes; no earlier point will come, so a
                # lockstep wait would stall the loop for good
                return self.points[0]
        if where:
            del stamps[:where], self.points[:where]   # no later state needs them
        if stamps[0] == stamp_ns or len(stamps) == 1:
            return self.points[0]
        h_ns = stamps[1] - stamps[0]
        return quintic(self.points[0], self.points[1], h_ns * 1e-9,
                       (stamp_ns - stamps[0]) / h_ns)

    def clear(self):
        """Forget every point (the state timeline restarted)."""
        self.stamps.clear()
        self.points.clear()


def step_dt(stamp_ns, last_step_ns, nominal_dt):
    """
    Return dt [s] of the control step for the state at ``stamp_ns``.

    The stamp difference to the previous step's state when it lies in
    (0, DT_SPAN_PERIODS * nominal_dt], else ``nominal_dt`` (1 / control_rate): the
    first step, the first after a watchdog gap and a stamp jump use the nominal period.
    """
    if last_step_ns is None:
        return nominal_dt
    gap = stamp_ns - last_step_ns
    if 0 < gap <= round(DT_SPAN_PERIODS * nominal_dt * 1e9):
        return gap / 1e9
    return nominal_dt
