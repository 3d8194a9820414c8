"""
Input watchdog of the controller: safe output when inputs go stale, bumpless resume.

ROS-free.  Times are seconds on whatever clock the caller uses (the node's clock).
States: 'waiting' (no input yet), 'active', 'engaged' (safe output), 'resuming'
(blending from the last safe output to the controller's torque over ``ramp_time``).
"""

SAFE_OUTPUTS = ('zero', 'gravity')


class Watchdog:
    """Tracks the age of joint states and references against ``timeout``."""

    def __init__(self, timeout, ramp_time=0.2):
        if not timeout > 0:
            raise ValueError(f'watchdog timeout must be > 0, got {timeout!r}')
        self.timeout = float(timeout)
        self.ramp_time = float(ramp_time)
        self.mode = 'waiting'
        self.last_state = None
        self.last_reference = None
        self.reason = 'no joint state or reference yet'
        self._release_time = None
        self._release_from = (0.0, 0.0)
        self.engagements = 0

    def observe_state(self, now):
        self.last_state = now

    def observe_reference(self, now):
        self.last_reference = now

    def _stale(self, now):
        for name, last in (('joint states', self.last_state), ('reference', self.last_reference)):
            if last is None:
                return f'no {name} yet'
            if now - last > self.timeout:
                return f'{name} older than {self.timeout:g} s ({now - last:.3f} s)'
        return None

    def check(self, now, last_output=(0.0, 0.0)):
        """
        Update the mode; return 'engaged', 'released' or None (no change).

        ``last_output`` is the torque last sent, from which a release blends.
        """
        stale = self._stale(now)
        if stale and self.mode in ('active', 'resuming'):
            self.mode, self.reason = 'engaged', stale
            self.engagements += 1
            return 'engaged'
        if not stale and self.mode in ('waiting', 'engaged'):
            was_engaged = self.mode == 'engaged'
            self.mode, self.reason = ('resuming', '') if was_engaged else ('active', '')
            self._release_time, self._release_from = now, tuple(last_output)
            return 'released' if was_engaged else None
        return None

    @property
    def engaged(self):
        return self.mode in ('waiting', 'engaged')

    def shape(self, now, tau):
        """Torque to send for the controller's ``tau``: blended while resuming."""
        if self.mode != 'resuming':
            return tau
        frac = (now - self._release_time) / self.ramp_time if self.ramp_time > 0 else 1.0
        if frac >= 1.0:
            self.mode = 'active'
            return tau
        frac = max(0.0, frac)
        return tuple(a + frac * (b - a) for a, b in zip(self._release_from, tau))


def safe_output(kind, controller, last_q):
    """Return the safe torque: zero, or gravity hold G(q) at the last known q."""
    if kind == 'gravity' and last_q is not None:
        return controller.gravity_hold(last_q)
    return (0.0, 0.0)
