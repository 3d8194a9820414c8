"""
The watchdog's engagements of a recorded run, from the controller's /diagnostics.

ROS-free.  cnf_controller publishes its input watchdog's status
('<node>: input watchdog', safety.watchdog.STATUS_NAME) on /diagnostics once a second
and at every switch, when it happens (GuardedController.diagnostics).  Each status
carries the watchdog's ``mode`` and ``engagements`` count, the stamp of the newest joint
state the controller had taken (safety.watchdog.STATE_STAMP_KEY) and the resume blend's
length (RAMP_KEY, 0 in lockstep, where the watchdog only reports).  The stamp puts a
switch on the joint states' time axis, the one of every figure, whatever clock the
controller's node runs on (the bringup's controller runs on wall time, the plant's
states on simulated time), so a span is placed to one control period although the
periodic status comes only once a second.

:func:`engagement_spans` turns the statuses, in the order they were published (the
bag's), into spans (start, end, mode):

* an ``engaged`` span begins at the first status in mode 'engaged' (or at one whose
  engagement count is higher than the open span's: the release between was not
  recorded) and ends at the next status in another mode;
* when that status is 'resuming', a ``resuming`` span (the blend back to the law) runs
  from it for the resume ramp, or up to the next engagement;
* a span still open at the end ends at the run's last joint state (``released``
  False).  One that begins there began after the joint states stopped (the plant
  stopped at the end of the run: the watchdog engages, as it should): it is counted
  apart (``after_last_state``), not as an engagement of the run.
"""

import dataclasses
from dataclasses import dataclass

from cnf_fuzzy_ros.safety.watchdog import RAMP_KEY, STATE_STAMP_KEY, STATUS_NAME

__all__ = ['engagement_spans', 'not_recorded', 'Span', 'watchdog_statuses',
           'watchdog_summary', 'WatchdogStatus']

#: Modes of a span: the safe output, and the blend back to the law after a release.
ENGAGED, RESUMING = 'engaged', 'resuming'


@dataclass(frozen=True)
class WatchdogStatus:
    """One input watchdog status: joint-state stamp [ns], mode, engagements, ramp [s]."""

    stamp_ns: int
    mode: str
    engagements: int
    ramp_s: float


@dataclass(frozen=True)
class Span:
    """One stretch of the watchdog: [start_ns, end_ns] on the joint states' stamps."""

    start_ns: int
    end_ns: int
    mode: str
    released: bool = True

    @property
    def duration_s(self):
        return (self.end_ns - self.start_ns) / 1e9


def watchdog_statuses(arrays):
    """
    Return ([WatchdogStatus], statuses seen) of DiagnosticArray messages, in order.

    ``arrays``: deserialized diagnostic_msgs/DiagnosticArray messages (anything with
    ``status`` entries of ``name`` and ``values`` of ``key`` / ``value``).  Only the
    input watchdog's statuses count; those without a joint-state stamp (before the
    first joint state, or a controller older than the stamp key) are seen but not kept.
    """
    kept, seen = [], 0
    for array in arrays:
        for status in array.status:
            if not status.name.endswith(': ' + STATUS_NAME):
                continue
            seen += 1
            values = {kv.key: kv.value for kv in status.values}
            stamp = values.get(STATE_STAMP_KEY, '')
            if not stamp:
                continue
            kept.append(WatchdogStatus(int(stamp), values.get('mode', ''),
                                       int(values.get('engagements') or 0),
                                       float(values.get(RAMP_KEY) or 0.0)))
    return kept, seen


def engagement_spans(statuses, end_ns):
    """
    Return the [Span] of ``statuses`` (WatchdogStatus in publish order), by the module's rules.

    ``end_ns``: the stamp of the run's last joint state, where an open span ends.
    """
    spans = []
    engaged = None      # (start, count) of the open engaged span
    resuming = None     # (start, planned end) of the open resuming span

    def close_resuming(at):
        nonlocal resuming
        if resuming is not None:
            start, planned = resuming
            end = max(start, min(planned, at))
            if end > start:
                spans.append(Span(start, end, RESUMING))
            resuming = None

    for status in statuses:
        if status.mode == ENGAGED:
            if engaged is not None and status.engagements > engaged[1]:
                spans.append(Span(engaged[0], max(engaged[0], status.stamp_ns), ENGAGED))
                engaged = None
            if engaged is None:
                close_resuming(status.stamp_ns)
                engaged = (status.stamp_ns, status.engagements)
            continue
        if engaged is not None:
            spans.append(Span(engaged[0], max(engaged[0], status.stamp_ns), ENGAGED))
            engaged = None
            if status.mode == RESUMING and status.ramp_s > 0:
                resuming = (status.stamp_ns, status.stamp_ns + int(round(status.ramp_s * 1e9)))
    close_resuming(end_ns)
    if engaged is not None:
        spans.append(Span(engaged[0], max(engaged[0], end_ns), ENGAGED, released=False))
    return spans


def not_recorded(why):
    """Return the watchdog entry of a run whose bag does not give its engagements."""
    return {'recorded': False, 'why': why}


def watchdog_summary(spans, end_ns, source):
    """
    Return the run entry's ``watchdog`` block of ``spans`` (:func:`engagement_spans`).

    Only the spans that begin before the last joint state ``end_ns`` belong to the run
    (cut there: a bag analysed up to a divergence): ``engagements`` and ``engaged_s``
    count its engaged ones, ``resuming_s`` its blends, ``spans`` lists them (times [s] on
    the joint states' stamps); ``after_last_state`` counts the engagements that begin
    at or after it (the joint states stopped: the end of a run).
    """
    during = [dataclasses.replace(s, end_ns=min(s.end_ns, end_ns))
              for s in spans if s.start_ns < end_ns]
    engaged = [s for s in during if s.mode == ENGAGED]
    return {'recorded': True, 'source': source,
            'engagements': len(engaged),
            'engaged_s': round(sum(s.duration_s for s in engaged), 6),
            'resuming_s': round(sum(s.duration_s for s in during if s.mode == RESUMING), 6),
            'after_last_state': sum(1 for s in spans
                                    if s.mode == ENGAGED and s.start_ns >= end_ns),
            'spans': [{'start': s.start_ns / 1e9, 'end': s.end_ns / 1e9, 'mode': s.mode,
                       'released': s.released} for s in during]}
