"""
Input watchdog of the controller: safe output when inputs go stale, bumpless resume.

ROS-free.  Times are seconds on whatever clock the caller uses (the node's clock).
States: 'waiting' (no input yet), 'starting' (after :meth:`Watchdog.restart`, the
lifecycle's activate: the controller blends from the safe output to the law over
``ramp_time``, safety.lifecycle_outputs), 'active', 'engaged' (safe output), 'resuming'
(blending from the last safe output to the controller's torque over ``ramp_time``).

Stale means: no joint state for more than ``timeout`` (wall time), no reference yet,
or the newest joint state's stamp more than ``timeout`` past the newest known reference
point.  The newest window replaces the stored points from its start on, so the newest
point is the end of the last message: a window of 0.1 s stays good until 0.1 s +
``timeout`` after its start, a streamed single point (one period ahead) for about
``timeout``, as before windows.  When the generator stops, the points run out and the
watchdog engages.  The reference rule counts in the states' stamps, the time the
reference is for: in lockstep, or when simulated time lags wall time, windows 50 ms of
simulated time apart may be far more than 50 ms of wall time apart.
"""

import math

SAFE_OUTPUTS = ('zero', 'gravity')
#: Diagnostic levels, as diagnostic_msgs/DiagnosticStatus numbers them.
OK, WARN, ERROR = 0, 1, 2
#: The watchdog's /diagnostics status is named '<node name>: input watchdog'.
STATUS_NAME = 'input watchdog'
#: Its values that place a switch on the joint states' time axis (bags.watchdog_marks):
#: the stamp [ns] of the newest joint state taken, and the resume blend's length [s]
#: (0 where the watchdog only reports, in lockstep).
STATE_STAMP_KEY = 'joint_state_stamp_ns'
RAMP_KEY = 'resume_ramp_s'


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
        self.reference_lag = None   # [s] newest state stamp - newest reference point
        self.reason = 'no joint state or reference yet'
        self._release_time = None
        self._release_from = (0.0, 0.0)
        self.engagements = 0
        self.engaged_since = None   # when the last engagement began
        self.start_pending = False  # restart(): the next fresh inputs go to 'starting'

    def restart(self, blend=True):
        """Go back to 'waiting' (activate); with ``blend`` fresh inputs then go to 'starting'."""
        self.mode, self.reason = 'waiting', 'activated: no fresh joint state and reference yet'
        self.start_pending = bool(blend)

    def observe_state(self, now):
        """Record that a valid joint state arrived at ``now``."""
        self.last_state = now

    def observe_reference(self, now):
        """Record that a valid reference arrived at ``now``."""
        self.last_reference = now

    def observe_coverage(self, lag):
        """Record how far [s of stamps] the newest state lies past the newest reference point."""
        self.reference_lag = lag

    def configure(self, timeout, ramp_time):
        """Change the timeout and ramp time (runtime parameters), keeping the mode."""
        if not timeout > 0:
            raise ValueError(f'watchdog timeout must be > 0, got {timeout!r}')
        self.timeout, self.ramp_time = float(timeout), float(ramp_time)

    def ages(self, now):
        """Return the age [s] of the last joint state and reference (None: never seen)."""
        return tuple(None if last is None else now - last
                     for last in (self.last_state, self.last_reference))

    def _stale(self, now):
        if self.last_state is None:
            return 'no joint states yet'
        if now - self.last_state > self.timeout:
            return f'joint states older than {self.timeout:g} s ({now - self.last_state:.3f} s)'
        if self.last_reference is None:
            return 'no reference yet'
        lag = self.reference_lag
        if lag is not None and lag > self.timeout:
            return (f'reference points end {lag:.3f} s before the joint state (more than '
                    f'{self.timeout:g} s)')
        return None

    def check(self, now, last_output=(0.0, 0.0)):
        """
        Update the mode; return 'engaged', 'released' or None (no change).

        ``last_output`` is the torque last sent, from which a release blends.
        """
        stale = self._stale(now)
        if stale and self.mode in ('active', 'resuming', 'starting'):
            self.mode, self.reason = 'engaged', stale
            self.engagements += 1
            self.engaged_since = now
            return 'engaged'
        if stale and self.mode in ('waiting', 'engaged'):
            self.reason = stale   # the current cause, for /diagnostics
            return None
        if not stale and self.mode in ('waiting', 'engaged'):
            was_engaged = self.mode == 'engaged'
            self.mode, self.reason = ('resuming', '') if was_engaged else (
                'starting' if self.start_pending else 'active', '')
            self.start_pending = False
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


def change_message(change, watchdog, now, safe_kind, acts=True):
    """
    Return the log line of a watchdog switch, ``change`` from :meth:`Watchdog.check`.

    ``acts`` False: the watchdog only reports (lockstep, where the plant waits for the
    controller), which the line says.
    """
    if change == 'engaged':
        action = f'publishing {safe_kind} effort' if acts else 'lockstep: output unchanged'
        return (f'watchdog engaged: {watchdog.reason}; {action} '
                f'(engagement {watchdog.engagements})')
    since = watchdog.engaged_since
    gap = now - since if since is not None else 0.0
    then = (f'blending to the control law over {watchdog.ramp_time:g} s' if acts
            else 'lockstep: output was unchanged')
    return f'watchdog released after {gap:.3f} s: inputs fresh again; {then}'


def safe_output(kind, controller, last_q):
    """Return the safe torque: zero, or gravity hold G(q) at the last known q."""
    if kind == 'gravity' and last_q is not None:
        return controller.gravity_hold(last_q)
    return (0.0,) * controller.n_joints


def limit_output(tau, torque_limit):
    """
    Return ``tau`` clamped to +-``torque_limit``, or None if an entry is not finite.

    The last guard before a command is published: whatever produced ``tau`` (the law,
    the resume blend, a safe output computed with older limits), the command respects
    the current limits and is never NaN or inf.
    """
    out = []
    for value, limit in zip(tau, torque_limit):
        if not math.isfinite(value):
            return None
        out.append(min(limit, max(-limit, float(value))))
    return tuple(out)


def diagnostic_status(watchdog, rejections, counters, now):
    """
    Return (level, message, [(key, value), ...]) of the controller's input watchdog.

    Level OK while the law drives the output, WARN while waiting for the first inputs or
    resuming, ERROR while engaged (the message names the stale input).  ``rejections``
    is an input_validation.RejectionCounter (one key per topic and reason),
    ``counters`` a dict of further counts (steps, safe outputs, ...).  Values are text,
    as diagnostic_msgs/KeyValue carries them.
    """
    mode = watchdog.mode
    if mode == 'engaged':
        level, message = ERROR, f'safe output: {watchdog.reason}'
    elif mode == 'waiting':
        level, message = WARN, f'waiting for inputs: {watchdog.reason}'
    elif mode == 'starting':
        level, message = WARN, 'activated: blending from the safe output to the control law'
    elif mode == 'resuming':
        level, message = WARN, 'inputs fresh again; blending back to the control law'
    else:
        level, message = OK, 'control law active'
    if rejections.total():
        message += f'; {rejections.total()} inputs rejected'
    state_age, reference_age = watchdog.ages(now)
    values = [('mode', mode), ('reason', watchdog.reason),
              ('engagements', str(watchdog.engagements)),
              ('timeout_s', f'{watchdog.timeout:g}'),
              ('joint_state_age_s', '' if state_age is None else f'{state_age:.4f}'),
              ('reference_age_s', '' if reference_age is None else f'{reference_age:.4f}')]
    values += [(name, str(value)) for name, value in counters.items()]
    values.append(('rejected_total', str(rejections.total())))
    values += [(f'rejected {topic} {reason}', str(n))
               for (topic, reason), n in sorted(rejections.items())]
    return level, message, values
