"""
The tracking controller behind its guards: what cnf_controller does between messages.

ROS-free.  The node hands in message fields and publishes what comes back:

- :meth:`GuardedController.take_state` and :meth:`take_reference` check the inputs
  (input_validation; a refused one is counted and reported) and feed the watchdog and
  the reference buffer;
- :meth:`activate` and :meth:`deactivate` are the lifecycle's transitions: only an
  active controller commands, and deactivate returns the safe output to send once;
- :meth:`step` pairs the pending state with the reference point that applies at its
  stamp (reference_buffer), runs TrackingController.step with the dt rule
  (reference_buffer.step_dt) and returns the command (within control.torque_limit,
  always finite) and the internals row (topic_contract.internals_row), or the output
  that safety.lifecycle_outputs.OUTPUT_TABLE gives for the state;
- :meth:`tick` is the watchdog timer: the safe output while the joint states are stale
  (realtime; lockstep only reports, the plant waits for the controller there).

Times ``now`` are seconds on a steady clock; stamps are integer nanoseconds.  Log lines
go to ``report(level, text, throttle)`` (level 'info', 'warn' or 'error'; ``throttle``
None or one of the THROTTLE_* periods), watchdog switches also to ``on_change()``.
"""

import time

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.safety.adaptive_state import ThetaFile
from cnf_fuzzy_ros.safety.input_validation import JointStateInput, ReferenceInput, RejectedInput
from cnf_fuzzy_ros.safety.input_validation import RejectionCounter
from cnf_fuzzy_ros.safety.lifecycle_outputs import output_rule, safe_torque, start_fraction
from cnf_fuzzy_ros.safety.reference_buffer import ReferenceBuffer, step_dt
from cnf_fuzzy_ros.safety.watchdog import change_message, diagnostic_status, limit_output
from cnf_fuzzy_ros.safety.watchdog import RAMP_KEY, STATE_STAMP_KEY, Watchdog
from cnf_fuzzy_ros.wire.topic_contract import internals_row, JOINT_REFERENCE, JOINT_STATES
from cnf_fuzzy_ros.wire.topic_contract import stamp_ns
import numpy as np

__all__ = ['GuardedController', 'THROTTLE_REJECTED', 'THROTTLE_SAVE_FAILED']

THROTTLE_REJECTED = 1.0      # [s] between two rejected-input lines
THROTTLE_SAVE_FAILED = 10.0  # [s] between two failed theta saves
COUNTERS = ('steps', 'safe_outputs', 'non_finite_torque', 'non_finite_safe_output',
            'timeline_restarts', 'theta_saves', 'theta_resets', 'activations')


class GuardedController:
    """TrackingController + input checks + reference pairing + watchdog + theta file."""

    def __init__(self, cfg, report, on_change=lambda: None):
        self.report, self.on_change = report, on_change
        self.lockstep = cfg['simulation.mode'] == 'lockstep'
        self.watchdog_acts = not self.lockstep   # lockstep: report only (module doc)
        self.nominal_dt = cfg.dt
        self.controller = TrackingController.from_config(cfg)
        self.joints = list(cfg['joints'])
        self.state_input = JointStateInput(self.joints, cfg['input.plausible_limit'])
        self.reference_input = ReferenceInput(self.joints, cfg['input.plausible_limit'])
        self.references = ReferenceBuffer(self.lockstep)
        self.rejections = RejectionCounter()
        self.theta_file = ThetaFile(cfg['adaptive.theta_file'])
        loaded = self.theta_file.load(self.controller, self.joints)   # ConfigError if unusable
        if loaded:
            report('info', loaded)
        self.watchdog = Watchdog(cfg['watchdog.timeout'], cfg['watchdog.resume_ramp_time'])
        self.safe_kind = cfg['watchdog.safe_output']
        self.torque_limit = tuple(cfg['control.torque_limit'])
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.last_command = (0.0,) * self.n_joints   # the command last returned
        self.last_q = None               # q of the last accepted joint state
        self.pending = None              # (stamp_ns, (sec, nanosec), q, qdot) awaiting a step
        self.last_step_ns = None         # stamp of the state the last step answered
        self.last_state_ns = None        # stamp of the last accepted state
        self.active = False              # the lifecycle state is active: commanding
        self.start_ns = None             # stamp of the first state of the activation blend

    # -- lifecycle (safety.lifecycle_outputs) --------------------------------------------
    def activate(self):
        """Start commanding; the next fresh inputs blend from the safe output to the law."""
        self.active, self.start_ns = True, None
        self.watchdog.restart(blend=self.watchdog_acts)
        self.counters['activations'] += 1
        ramp = (f'blending from the {self.safe_kind} safe output to the law over '
                f'{self.watchdog.ramp_time:g} s' if self.watchdog_acts
                else 'lockstep: the law from the first step')
        self.report('info', f'activated: commanding from the next joint state, {ramp}')

    def deactivate(self):
        """Stop commanding; return the safe output to send once (the state's last command)."""
        self.active, self.pending = False, None
        return self.safe_command()

    def state_rule(self):
        """Return the OUTPUT_TABLE row that applies now (the node is configured)."""
        mode = self.watchdog.mode if self.watchdog_acts else 'active'
        return output_rule('active' if self.active else 'inactive', mode, True,
                           self.last_q is not None, self.references.newest is not None)

    @property
    def n_joints(self):
        return len(self.joints)

    def configure(self, cfg):
        """
        Apply accepted runtime parameters between two steps: a new law that keeps theta.

        The model is rebuilt from ``cfg`` too (a URDF received again).  theta is kept
        when it fits the new fuzzy system (rules x joints); otherwise it starts from
        theta(0), and the report says so.
        """
        controller = TrackingController.from_config(cfg)
        if np.shape(controller.theta) == np.shape(self.controller.theta):
            controller.theta = self.controller.theta
        else:
            self.report('warn', f'theta is {np.shape(self.controller.theta)} and the new '
                        f'fuzzy system needs {np.shape(controller.theta)}: starting from '
                        'theta(0)')
        if len(cfg['joints']) != self.n_joints:
            self.last_command = (0.0,) * len(cfg['joints'])
            self.last_q = self.pending = None
        self.watchdog.configure(cfg['watchdog.timeout'], cfg['watchdog.resume_ramp_time'])
        self.joints = list(cfg['joints'])
        self.state_input.configure(self.joints, cfg['input.plausible_limit'])
        self.reference_input.configure(self.joints, cfg['input.plausible_limit'])
        self.controller = controller
        self.torque_limit = tuple(cfg['control.torque_limit'])
        self.safe_kind = cfg['watchdog.safe_output']
        self.theta_file.path = cfg['adaptive.theta_file']

    # -- inputs ------------------------------------------------------------------------
    def take_state(self, stamp, names, position, velocity, now):
        """Accept one joint state (``stamp`` = (sec, nanosec)) as the pending one."""
        key = stamp_ns(*stamp)
        try:
            q, qdot = self.state_input.select(key, names, position, velocity,
                                              restart=self.watchdog.mode == 'engaged')
        except RejectedInput as error:
            return self.reject(JOINT_STATES, error)
        self.watchdog.observe_state(now)
        self.last_q = q
        self.last_state_ns = key
        if self.state_input.restarted:   # older stamps after a gap: a restarted driver
            self.counters['timeline_restarts'] += 1
            self.references.clear()
            self.pending = self.last_step_ns = None
            self.report('warn', f'joint state stamps restarted at {key / 1e9:.3f} s after a '
                        'gap: reference points dropped, stamps checked from here')
        if self.pending is not None and self.active:   # inactive: only q is kept
            self.reject(JOINT_STATES, RejectedInput(
                'superseded', f'state at {self.pending[0]} ns never got its reference'))
        self.pending = (key, tuple(stamp), q, qdot)

    def take_reference(self, names, points, now):
        """
        Store one message's points: (time [ns], positions, velocities, accelerations).

        The message is one window (ReferenceBuffer.add_window: it replaces the stored
        points from its first on); a point that fails the checks, or times that do not
        increase, refuse the whole message, as joint_trajectory_controller refuses a
        trajectory.
        """
        if not points:
            return self.reject(JOINT_REFERENCE, RejectedInput('reference_values',
                                                              'reference has no points'))
        select = self.reference_input.select
        stamps, samples = [], []
        try:
            for applies_from, positions, velocities, accelerations in points:
                if stamps and applies_from <= stamps[-1]:
                    raise RejectedInput('reference_values',
                                        f'reference point times do not increase: '
                                        f'{applies_from} ns after {stamps[-1]} ns')
                samples.append(select(names, positions, velocities, accelerations))
                stamps.append(applies_from)
        except RejectedInput as error:
            return self.reject(JOINT_REFERENCE, error)
        self.store_reference(stamps, samples, now)

    def store_reference(self, stamps, samples, now):
        """
        Store one message's points that passed the checks: times [ns], (q, qdot, qddot).

        take_reference ends here; the node calls it directly for a window that
        input_validation.checked_points checked at once.
        """
        self.references.add_window(stamps, samples)
        self.watchdog.observe_reference(now)

    def reject(self, topic, error):
        """Count a refused input and report it (throttled) with the reason and the counts."""
        self.rejections.add(topic, error.reason)
        self.report('error' if error.reason == 'missing_joint' else 'warn',
                    f'rejected {topic} input ({error.reason}): {error}; '
                    f'rejected so far: {self.rejections.summary()}', THROTTLE_REJECTED)

    # -- outputs -----------------------------------------------------------------------
    def step(self, now):
        """
        Return (command, internals row or None) for the pending state, or None.

        None: nothing to publish (not active, no state pending, or in lockstep its
        reference not known yet).  Otherwise the output of the state's OUTPUT_TABLE row:
        the safe output (no reference yet, or an input is stale), the activation blend,
        the law, or the resume blend.  A torque that is not finite gives the safe output.
        """
        if self.pending is None or not self.active:
            return None
        key, stamp, q, qdot = self.pending
        reference = self.references.at(key)
        if reference is None and self.lockstep:
            return None
        self.pending = None
        if reference is None:
            self.reject(JOINT_REFERENCE, RejectedInput(
                'no_reference', 'no reference received yet; safe output'))
            return self.safe_result()
        self.check_watchdog(now)
        rule = self.state_rule().output
        if rule in ('safe', 'nothing'):
            return self.safe_result()   # an input is stale: the safe output
        if rule == 'start_blend':
            if self.start_ns is None:
                self.start_ns = key
            fraction = start_fraction(key, self.start_ns, self.watchdog.ramp_time)
            if fraction >= 1.0:   # the ramp is over: the law, adapting again
                self.watchdog.mode, rule = 'active', 'law'
        dt = step_dt(key, self.last_step_ns, self.nominal_dt)
        q_ref, qdot_ref, qddot_ref = reference
        # While blending, the plant gets a blend, not the law's torque: its error says
        # nothing about theta, so theta is held (dt only enters the adaptive update).
        blending = rule in ('start_blend', 'resume_blend')
        started = time.perf_counter()
        try:
            tau = self.controller.step(q, qdot, q_ref, qdot_ref, qddot_ref,
                                       0.0 if blending else dt)
        except FloatingPointError as error:
            return self.on_non_finite_torque(error)
        compute_us = (time.perf_counter() - started) * 1e6
        self.last_step_ns = key
        self.counters['steps'] += 1
        if self.counters['steps'] == 1:
            self.report('info', f'first command, for the joint state at {key / 1e9:.3f} s')
        if rule == 'start_blend':
            shaped = self.start_blend(fraction, tau)
        elif rule == 'resume_blend':
            shaped = self.watchdog.shape(now, tau)
        else:
            shaped = tau
        command = limit_output(shaped, self.torque_limit)
        if command is None:
            return self.on_non_finite_torque(FloatingPointError(f'torque {tau} is not finite'))
        self.last_command = command
        return command, internals_row(stamp, self.controller, command, compute_us, dt,
                                      q_ref, qdot_ref)

    def start_blend(self, s, tau):
        """
        Return the activation blend (1 - s) safe + s tau, s = (t_k - t_0) / resume_ramp_time.

        lifecycle_outputs.start_fraction gives s from the stamps, t_0 the stamp of the
        first state commanded after activate; the safe output is the one at this q.
        """
        safe = self.safe_command(count=False)
        return tuple((1.0 - s) * a + s * b for a, b in zip(safe, tau))

    def tick(self, now):
        """Watchdog timer: the safe output while active and the joint states are stale."""
        if not self.active:
            return None
        self.check_watchdog(now)
        last = self.watchdog.last_state
        if (self.watchdog_acts and self.state_rule().output == 'safe'
                and (last is None or now - last > self.watchdog.timeout)):
            return self.safe_result()[0]
        return None

    def check_watchdog(self, now):
        """Update the watchdog; on a switch report it and restart dt after the gap."""
        # the reference rule counts in state stamps (watchdog.py)
        newest, state = self.references.newest, self.last_state_ns
        self.watchdog.observe_coverage(None if newest is None or state is None
                                       else (state - newest) * 1e-9)
        change = self.watchdog.check(now, self.last_command)
        if change:
            if change == 'engaged':
                self.last_step_ns = None   # the first step after the gap: nominal dt
                self.controller.restart_model_error()   # the plant gets the safe output
            self.report('error' if change == 'engaged' else 'info', change_message(
                change, self.watchdog, now, self.safe_kind, self.watchdog_acts))
            self.on_change()

    def safe_command(self, count=True):
        """
        Return the safe output (zero, or G(q) at the last good q), limited and finite.

        A non-finite G(q) gives zero effort, counted (non_finite_safe_output) and
        logged (lifecycle_outputs.safe_torque).  ``count``: count it as a safe output.
        """
        command, problem = safe_torque(self.safe_kind, self.controller, self.last_q,
                                       self.torque_limit)
        if problem:
            self.counters['non_finite_safe_output'] += 1
            count_so_far = self.counters['non_finite_safe_output']
            self.report('error', f'{problem} (non-finite safe outputs so far: '
                        f'{count_so_far})', THROTTLE_REJECTED)
        if count:
            self.counters['safe_outputs'] += 1
        return command

    def safe_result(self):
        """Return (safe output, None): what step returns when the law does not command."""
        command = self.last_command = self.safe_command()
        return command, None

    def on_non_finite_torque(self, error):
        """Count a non-finite torque of the law, keep theta finite; return the safe output."""
        self.counters['non_finite_torque'] += 1
        self.reject(JOINT_STATES, RejectedInput('non_finite_torque', str(error)))
        if not np.all(np.isfinite(self.controller.theta)):
            self.controller.reset()
            self.report('error', 'theta became non-finite: reset to theta(0)')
        return self.safe_result()

    # -- theta, diagnostics ------------------------------------------------------------
    def reset_theta(self):
        """Set theta back to theta(0); return the sentence saying so."""
        before = float(np.linalg.norm(self.controller.theta))
        self.controller.reset()
        self.counters['theta_resets'] += 1
        return (f'theta reset to theta(0) (norm {before:.4g} -> '
                f'{np.linalg.norm(self.controller.theta):.4g})')

    def save_theta(self, only_if_stepped=False):
        """Write theta to adaptive.theta_file; a write error is reported, never raised."""
        if not self.theta_file.path or (only_if_stepped
                                        and not self.theta_file.due(self.counters['steps'])):
            return False
        failed = self.theta_file.save(
            self.controller, self.joints, self.counters['steps'],
            time=self.last_step_ns / 1e9 if self.last_step_ns else None)
        if failed:
            self.report('error', failed, THROTTLE_SAVE_FAILED)
        self.counters['theta_saves'] = self.theta_file.saves
        return not failed

    def diagnostics(self, now):
        """
        Return (level, message, [(key, value), ...]) for /diagnostics.

        Besides watchdog.diagnostic_status's values: the stamp of the newest joint state
        taken and the resume blend's length (0 in lockstep, where the watchdog only
        reports), which place each switch on the joint states' time axis in a bag.
        """
        level, message, values = diagnostic_status(self.watchdog, self.rejections,
                                                   self.counters, now)
        ramp = self.watchdog.ramp_time if self.watchdog_acts else 0.0
        values += [(STATE_STAMP_KEY, '' if self.last_state_ns is None
                    else str(self.last_state_ns)), (RAMP_KEY, f'{ramp:g}')]
        return level, message, values

    def summary(self):
        """Return the counts of the run, for the shutdown line."""
        return (f"{self.counters['steps']} steps, {self.counters['safe_outputs']} safe outputs, "
                f'{self.watchdog.engagements} watchdog engagements; rejected inputs: '
                f'{self.rejections.summary()}')
