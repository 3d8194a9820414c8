"""
The lifecycle of cnf_controller: its transitions, as a ros2_control controller has them.

A mixin of ros/controller_node.ControllerNode (an rclpy.lifecycle.LifecycleNode); what
each transition does to the core is safety.controller_session, what is published in
each state safety.lifecycle_outputs.  configure builds the model and loads theta (a
refusal is logged with its reason, the node stays unconfigured) and subscribes to the
reference; activate enables the
lifecycle publishers and starts commanding; deactivate sends the safe output once and
waits until every subscriber acknowledged it (a reliable publisher's
wait_for_all_acked), then the publishers are disabled; cleanup and shutdown save theta.
``autostart`` runs configure and activate at start (a URDF arm that waits for its URDF:
when it arrives).  On SIGINT or SIGTERM (transport.run_node's on_exit) the node takes
the shutdown transition, deactivating first when active.
"""

import time

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.ros.transport import multiarray, STATE_QOS
from cnf_fuzzy_ros.wire.topic_contract import internals_fields, internals_label
from cnf_fuzzy_ros.wire.topic_contract import JOINT_REFERENCE
from rclpy.duration import Duration
from rclpy.lifecycle import TransitionCallbackReturn
from trajectory_msgs.msg import JointTrajectory

__all__ = ['ACK_TIMEOUT', 'ControllerLifecycle']

ACK_TIMEOUT = 4.0   # [s] for the deactivate command to be acknowledged (< STOP_GRACE_S)
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class ControllerLifecycle:
    """The transition callbacks of ControllerNode (its session, publishers and timers)."""

    def autostart(self, refuse=False):
        """``autostart``: configure and activate; ``refuse``: a failed configure ends the start."""
        if self.session.lifecycle == 'unconfigured':
            if self.trigger_configure() != SUCCESS:
                if refuse:
                    raise ConfigError([self.session.model_problem])
                return
        if self.session.lifecycle == 'inactive':
            self.trigger_activate()

    def on_configure(self, state):
        """Build the model, take the parameters, load theta; refuse with the reason."""
        refused = self.session.configure(self.parameters)
        if refused:
            self.report('error', refused)
            return FAILURE
        n = self.session.core.n_joints
        self.command_msg = multiarray('joints', n)
        self.internals_msg = multiarray(internals_label(n), len(internals_fields(n)))
        self._make_timers(self.session.cfg)
        self.subscribe_reference(True)
        return SUCCESS

    def on_activate(self, state):
        """Start commanding (the lifecycle publishers send from now on)."""
        self.session.activate()
        result = super().on_activate(state)
        self.step_if_ready()   # a state that came while inactive is answered now
        return result

    def on_deactivate(self, state):
        """Send the safe output once, acknowledged, then nothing."""
        self.send_safe_once(self.session.deactivate())
        return super().on_deactivate(state)

    def send_safe_once(self, command):
        """Publish ``command`` and wait until every subscriber acknowledged it."""
        self.publish_command(command)
        started = time.monotonic()
        acked = self.command_publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        self.report('info' if acked else 'warn', f'deactivated: safe output {command} sent '
                    + (f'once, acknowledged after {time.monotonic() - started:.3f} s' if acked
                       else f'once, not acknowledged within {ACK_TIMEOUT:g} s'))

    def subscribe_reference(self, on):
        """
        Subscribe to the reference at configure, stop at cleanup.

        The generator sends its current window again to a new subscriber: the one it
        sent while there was no model to check it against reaches the controller.
        """
        if on and self.reference_subscription is None:
            self.reference_subscription = self.create_subscription(
                JointTrajectory, JOINT_REFERENCE.lstrip('/'), self.on_reference, STATE_QOS,
                raw=True)
        elif not on and self.reference_subscription is not None:
            self.destroy_subscription(self.reference_subscription)
            self.reference_subscription = None

    def on_cleanup(self, state):
        """Save theta and drop the model."""
        self.session.cleanup()
        self.subscribe_reference(False)
        return SUCCESS

    def on_shutdown(self, state):
        """Deactivate first if active, then save theta."""
        if self.session.lifecycle == 'active':
            self.send_safe_once(self.session.deactivate())
            super().on_deactivate(state)
        self.report('info', self.session.shutdown())
        return SUCCESS

    def shut_down(self, executor=None):
        """run_node's on_exit: the shutdown transition (deactivate first), theta saved."""
        if not self.context.ok():   # a second signal: rclpy is down, theta still saved
            self.session.save_theta()
        elif self.session.lifecycle != 'finalized':
            self.trigger_shutdown()
