"""The watchdog's reference rules with trajectory windows, on fake times (no ROS)."""

from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController

MS = 1_000_000   # [ns]
JOINTS = ['joint1', 'joint2']
TIMEOUT = 0.05   # watchdog.timeout, set explicitly
SPAN_MS, EVERY_MS = 100, 50   # the default windows: 0.1 s of points at 20 Hz


def make():
    cfg = make_config({'simulation.mode': 'realtime', 'watchdog.timeout': TIMEOUT,
                       'control.controller': 'cnf_af2'})
    core = GuardedController(cfg, lambda level, text, throttle=None: None)
    core.activate()   # the lifecycle's activate, as the node's spawner asks
    return core


def window(first_ms, span_ms, reference=Reference()):
    """Return the message's points on the 1 ms grid: first_ms .. first_ms + span_ms."""
    return [(j * MS, *reference.sample(j * 1e-3)) for j in range(first_ms, first_ms + span_ms + 1)]


def run(core, until_ms, window_at, span_ms=SPAN_MS, start_ms=0):
    """
    Step 1 kHz states with stamps = wall time [ms]; windows where ``window_at(k)`` says.

    ``window_at(k)`` returns the first grid index of the window published at k ms, or
    None.  Return the time [ms] the watchdog first engaged, or None.
    """
    for k in range(start_ms, until_ms):
        now = k * 1e-3
        first = window_at(k)
        if first is not None:
            core.take_reference(JOINTS, window(first, span_ms), now)
        core.take_state(divmod(k * MS, 1_000_000_000), JOINTS, [0.0, 0.0], [0.0, 0.0], now)
        core.step(now)
        if k % 10 == 0:   # the watchdog timer: control_rate / 10
            core.tick(now)
        if core.watchdog.mode == 'engaged':
            return k
    return None


def test_windows_keep_the_reference_fresh_between_them():
    core = make()
    assert run(core, 1000, lambda k: k if k % EVERY_MS == 0 else None) is None
    assert core.watchdog.mode == 'active' and core.counters['steps'] == 1000


def test_a_gap_between_windows_engages_within_the_span_plus_the_timeout():
    core = make()
    stop = 500   # the last window goes out at 500 ms, then the generator stops
    engaged = run(core, 2000, lambda k: k if k % EVERY_MS == 0 and k <= stop else None)
    # its points end at 600 ms: stale once a state is more than the timeout past them
    assert engaged == stop + SPAN_MS + 50 + 1
    assert 'reference points end' in core.watchdog.reason
    # the windows come back: released, the law drives again
    steps = core.counters['steps']
    assert run(core, 3000, lambda k: k if k % EVERY_MS == 0 else None,
               start_ms=2000) is None
    assert core.watchdog.mode == 'active' and core.counters['steps'] > steps


def test_single_points_engage_after_the_timeout_as_before_windows():
    core = make()
    engaged = run(core, 1000, lambda k: k + 1 if k < 300 else None, span_ms=0)
    # the last point, for 300 ms, came at 299 ms; every state checks the watchdog
    assert engaged == 300 + 50 + 1


def test_windows_that_arrive_but_lie_in_the_past_engage_when_the_points_run_out():
    """A generator whose clock froze at 200 ms: fresh messages, no points for the states."""
    core = make()
    engaged = run(core, 1000, lambda k: min(k, 200) if k % EVERY_MS == 0 else None)
    assert engaged == 200 + SPAN_MS + 50 + 1
    assert 'reference points end' in core.watchdog.reason
