"""
What cnf_controller holds between its messages besides the law: the arm model, or why not.

ROS-free (docs/nodes.md, "cnf_controller", states the behaviour).  The node is a
managed (lifecycle) node with ros2_control's controller states; :attr:`ControllerSession.lifecycle`
is its state.  :meth:`ControllerSession.configure` builds the node's
:class:`GuardedController` from a valid model (the parameters, the URDF, the theta file)
or returns why not; :meth:`activate` starts commanding, :meth:`deactivate` gives the
safe output to send once, :meth:`cleanup` and :meth:`shutdown` save theta.  Until
configured there is no model and nothing is published (lifecycle_outputs.OUTPUT_TABLE),
and the session keeps the reason there is none.  A later model must keep the joints of a
running URDF arm, and its torque limits may only go down or stay
(:meth:`ControllerSession.reconfigure`, :func:`raised_torque_limits`); a refused one is
counted and kept as a warning.  :meth:`ControllerSession.step` applies the internals decimation
(realtime: only the states with k mod simulation.realtime_diagnostics_decimation = 0,
0: none; lockstep: every step), and :meth:`ControllerSession.statuses` gives the two
/diagnostics entries (the input watchdog and the model) as plain tuples.
"""

from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController
from cnf_fuzzy_ros.safety.input_validation import checked_points, RejectedInput
from cnf_fuzzy_ros.safety.watchdog import ERROR, OK, STATUS_NAME, WARN
from cnf_fuzzy_ros.wire.topic_contract import JOINT_STATES

__all__ = ['ControllerSession', 'MODEL_PARAMETERS', 'one_line', 'raised_torque_limits']

#: Parameters whose runtime change may change the arm.
MODEL_PARAMETERS = ('robot_description', 'joints')
#: The watchdog runs at this fraction of the control rate (timer_periods).
WATCHDOG_RATE_DIVIDER = 10
MODEL_COUNTS = ('states_without_model', 'incompatible_joint_states_qos',
                'model_changes_refused', 'model_rebuilds')


def one_line(error):
    """Return a ConfigError's problems as one line (each already names its parameter)."""
    return '; '.join(error.problems)


def raised_torque_limits(joints, old, new):
    """
    Return why a runtime change of the torque limits is refused, or '' if it is not.

    The rule: at run time every joint's limit may only be lowered or stay the same
    (a raise could lift the clamp above what the hardware takes).  ``old`` and ``new``
    are the resolved per-joint ``control.torque_limit`` [N*m] of the running and of the
    proposed Config, in ``joints`` order; a new URDF that raises a limit is refused too.
    """
    raised = [f'{name!r} {before:g} -> {after:g} N*m'
              for name, before, after in zip(joints, old, new) if after > before]
    if not raised:
        return ''
    return (f"parameter 'control.torque_limit' would rise for joint {', '.join(raised)}: "
            'refused (rule: at run time the torque limit may only be lowered or stay the '
            'same; restart the controller for a higher one)')


class ControllerSession:
    """
    The controller node's state between messages: model, core, counts, decimation.

    Parameters
    ----------
    values : dict
        The node's parameter values at start (schema names): ``simulation.mode``,
        ``simulation.control_rate``, ``simulation.realtime_diagnostics_decimation``,
        ``input.joint_states_reliability``.
    report : callable
        ``report(level, text, throttle=None)``, as GuardedController's.
    on_change : callable
        Called when the watchdog switches or the model's status changes (the node
        publishes its diagnostics).
    configured_joints : callable
        Returns the node's ``joints`` parameter now (None or [] when not given).

    """

    def __init__(self, values, report, on_change=lambda: None, configured_joints=lambda: None):
        self.report, self.on_change = report, on_change
        self.configured_joints = configured_joints
        self.lockstep = values['simulation.mode'] == 'lockstep'
        self.decimation = 1 if self.lockstep else \
            values['simulation.realtime_diagnostics_decimation']
        self.period_ns = int(round(1e9 / values['simulation.control_rate']))
        self.reliability = values['input.joint_states_reliability']
        # lockstep: the first step waits for this many ~/internals subscribers too
        self.internals_listeners = \
            values['simulation.wait_for_internals_subscribers'] if self.lockstep else 0
        self.core = None            # GuardedController, once there is a valid model
        self.cfg = None             # its Config
        self.model_problem = ''     # why there is no valid model yet (ERROR)
        self.model_warning = ''     # the last refused change of the running model (WARN)
        self.state_size = None      # joint count of the last /joint_states (no model yet)
        self.held_state = None      # (fields, receive time) of the last one before configure
        self.model_counts = dict.fromkeys(MODEL_COUNTS, 0)
        self.lifecycle = 'unconfigured'   # lifecycle_msgs/State label

    # -- the model -----------------------------------------------------------------------
    # -- the lifecycle transitions ------------------------------------------------------
    def configure(self, parameters):
        """
        Build the core from the node's parameters (configure); return '' or why not.

        ``parameters`` is the node's ros.parameters.SchemaParameters: its current values
        and the URDF (parameter or topic) give the Config; the theta file is loaded.  A
        refusal names the parameter and the rule; the session stays unconfigured.
        """
        if self.lifecycle != 'unconfigured':
            return f'configure refused: the controller is {self.lifecycle}, not unconfigured'
        try:
            self.start(parameters.configure())
        except ConfigError as error:
            self.no_model(error)
            return f'configure refused: {one_line(error)}'
        self.lifecycle = 'inactive'
        if self.held_state is not None:   # a lockstep plant waits for this state's command
            self.take_state(*self.held_state)
            self.held_state = None
        return ''

    def activate(self):
        """Start commanding (activate): the first commands blend in from the safe output."""
        self.core.activate()
        self.lifecycle = 'active'
        self.on_change()

    def deactivate(self):
        """Stop commanding (deactivate); return the safe output to publish once."""
        self.lifecycle = 'inactive'
        command = self.core.deactivate()
        self.on_change()
        return command

    def cleanup(self):
        """Save theta and drop the model (cleanup): back to unconfigured."""
        saved = self.theta_line()
        self.core = self.cfg = None
        self.lifecycle = 'unconfigured'
        self.model_problem = 'cleaned up: configure builds the model again'
        self.report('info', f'cleaned up{saved}')
        self.on_change()

    def shutdown(self):
        """Save theta (shutdown) and return the shutdown line."""
        self.lifecycle = 'finalized'
        if self.core is None:
            return 'shutdown without a model: nothing to save'
        saved = self.theta_line()[2:] or 'theta not saved (no adaptive.theta_file)'
        return f'shutdown: {saved}; {self.core.summary()}'

    def theta_line(self):
        """Save theta; return '; theta saved to PATH' or '' (no file, or it failed)."""
        if self.core is not None and self.core.save_theta():
            return f'; theta saved to {self.core.theta_file.path}'
        return ''

    def start(self, cfg):
        """Build the core for a valid model (ConfigError: an unusable theta file)."""
        core = GuardedController(cfg, self.report, self.on_change)
        self.core, self.cfg = core, cfg
        self.model_problem = ''
        dog = core.watchdog
        arm = '' if cfg.arm.is_paper else f'{cfg.arm.source}: '
        self.report('info', f"{cfg['control.controller']} ({cfg['simulation.mode']}), "
                    f'{arm}joints {core.joints}; watchdog {dog.timeout:g} s -> '
                    f'{core.safe_kind} effort'
                    + ('' if core.watchdog_acts else ' (lockstep: report only)'))
        return core

    @staticmethod
    def timer_periods(values):
        """
        Return (watchdog period, theta save period or 0) [s] for these parameters.

        The watchdog checks (and publishes the safe output) at control_rate /
        WATCHDOG_RATE_DIVIDER, and at least twice per watchdog.timeout.
        """
        watchdog = min(WATCHDOG_RATE_DIVIDER / values['simulation.control_rate'],
                       0.5 * values['watchdog.timeout'])
        save = values['adaptive.save_period'] if values['adaptive.theta_file'] else 0.0
        return watchdog, max(save, 0.0)

    def reconfigure(self, cfg):
        """
        Take a new valid Config for the running core; return True if the URDF changed.

        The law is rebuilt with theta kept, and a lower torque limit clamps the next
        command.  ValueError if a URDF arm's joints would change or a joint's torque limit
        would rise (:func:`raised_torque_limits`; the caller refuses the change).
        """
        joints = tuple(self.core.joints)
        if not cfg.arm.is_paper and tuple(cfg.joints) != joints:
            raise ValueError(f'the joints would change from {list(joints)} to '
                             f'{list(cfg.joints)}: refused, the controller keeps its model '
                             '(restart it for another arm)')
        raised = raised_torque_limits(joints, self.core.torque_limit,
                                      cfg['control.torque_limit'])
        if raised:
            raise ValueError(raised)
        new_urdf = cfg['robot_description'] != self.cfg['robot_description']
        self.core.configure(cfg)
        self.cfg = cfg
        if new_urdf:
            self.model_counts['model_rebuilds'] += 1
            self.model_warning = ''
            self.report('info', f'new URDF with the same joints {list(joints)}: model '
                        'rebuilt, theta kept')
            self.on_change()
        return new_urdf

    def no_model(self, error):
        """Keep why there is no valid model (a ConfigError); report it when it changes."""
        reason = one_line(error)
        if reason != self.model_problem:
            self.report('error', f'no valid model: {reason}; nothing is published')
        self.model_problem = reason
        self.on_change()

    def refuse_model_change(self, what, reason):
        """Count and keep (WARN) a refused change of the running model."""
        self.model_counts['model_changes_refused'] += 1
        self.model_warning = (f'{what} refused: {reason}; keeping the model of '
                              f'{list(self.core.joints)}')
        self.report('warn', self.model_warning)
        self.on_change()

    def take_description(self, text, parameters, topic='robot_description'):
        """
        Take a URDF from the ``topic``: the first valid one starts the core, later ones must fit.

        ``parameters`` is the node's ros.parameters.SchemaParameters (its ``values``,
        ``topic_description`` and ``configure``).  A robot_description parameter wins
        over the topic; the same text again (a restarted robot_state_publisher) is
        ignored; a URDF that gives no valid model leaves none (no core yet) or is a
        refused change.
        """
        if parameters.values['robot_description']:
            self.report('info', 'robot_description topic ignored: the robot_description '
                        'parameter gives the URDF')
            return
        if self.core is not None and text == parameters.topic_description:
            return
        try:
            parameters.configure(robot_description=text, apply=True)
        except ConfigError as error:
            if self.core is None:
                self.no_model(error)
            else:
                self.refuse_model_change(f'URDF from the {topic} topic', one_line(error))

    def refuse_parameters(self, names, reason):
        """Report a refused parameter change; return True if it was a model change."""
        if self.core is not None and set(names) & set(MODEL_PARAMETERS):
            self.refuse_model_change(f"change of parameter {', '.join(names)}", reason)
            return True
        self.report('warn', f"change of {', '.join(names)} refused: {reason}")
        return False

    # -- inputs and steps ----------------------------------------------------------------
    def take_state(self, state, now):
        """Take a wire.joint_state_cdr.JointStateFields; False while there is no model."""
        if self.core is None:
            self.state_size = len(state.names)
            self.model_counts['states_without_model'] += 1
            self.held_state = (state, now)    # taken at configure, at its receive time
            return False
        self.core.take_state((state.sec, state.nanosec), state.names, state.position,
                             state.velocity, now)
        return True

    def malformed(self, topic, text):
        """Count a message of ``topic`` that could not be read (``text`` says why)."""
        if self.core is not None:
            self.core.reject(topic, RejectedInput('malformed', text))
        elif topic == JOINT_STATES:
            self.model_counts['states_without_model'] += 1

    def take_reference(self, window, points, now):
        """
        Store a reference message: a wire.trajectory_cdr.Window, or (names, points).

        A window whose points all pass is stored at once; otherwise (and for points)
        point by point, where the checks name the problem.
        """
        if window is None:
            self.core.take_reference(*points, now)
            return
        checked = checked_points(self.core.reference_input, window)
        if checked is not None:
            self.core.store_reference(*checked, now)
        else:
            self.core.take_reference(window.names, window.points(), now)

    def incompatible_states(self, total_count, policy):
        """Count and report /joint_states publishers whose QoS ``policy`` cannot match."""
        self.model_counts['incompatible_joint_states_qos'] = total_count
        hint = (' (a best-effort driver needs input.joint_states_reliability: best_effort)'
                if policy == 'RELIABILITY' else '')
        self.report('error', f'a {JOINT_STATES} publisher offers an incompatible QoS '
                    f'{policy}: its states never reach the controller{hint}')

    def step(self, now):
        """Return (command, internals or None) of the pending state, or None (not yet)."""
        result = self.core.step(now)
        if result is None:
            return None
        command, internals = result
        decimation = self.decimation
        if internals is not None and decimation and (
                decimation == 1 or self.core.last_step_ns // self.period_ns % decimation == 0):
            return command, internals
        return command, None

    def tick(self, now):
        """Return the watchdog timer's command (the safe output while active) or None."""
        return None if self.core is None else self.core.tick(now)

    # -- diagnostics, theta, shutdown ----------------------------------------------------
    def statuses(self, now, node_name):
        """
        Return the /diagnostics entries as (level, name, message, hardware_id, values).

        Named '<node_name>: input watchdog' (only with a core) and '<node_name>: model';
        values are (key, value) string pairs.
        """
        entries = []
        if self.core is not None:
            level, message, values = self.core.diagnostics(now)
            entries.append((level, f'{node_name}: {STATUS_NAME}', message,
                            ','.join(self.core.joints), values))
        if self.core is None:
            level, message = ERROR, (f'{self.lifecycle}, no model, nothing published: '
                                     f'{self.model_problem or "waiting for configure"}')
            joints = self.configured_joints() or []
        else:
            joints = self.core.joints
            level, message = ((WARN, self.model_warning) if self.model_warning else
                              (OK, f'{self.cfg.arm.source}: {len(joints)} joints'))
        values = [('lifecycle_state', self.lifecycle),
                  ('source', '' if self.cfg is None else self.cfg.arm.source),
                  ('joints', ','.join(joints)),
                  ('joint_states_reliability', self.reliability)]
        values += [(name, str(count)) for name, count in self.model_counts.items()]
        entries.append((level, f'{node_name}: model', message, ','.join(joints), values))
        return entries

    def reset_adaptation(self):
        """Return (success, message) of ~/reset_adaptation: theta back to theta(0)."""
        if self.core is None:
            return False, f'no valid model yet: {self.model_problem}'
        message = self.core.reset_theta()
        self.report('info', message)
        return True, message

    def save_theta(self, periodic=False):
        """Save theta (``periodic``: only if it has stepped since the last save)."""
        if self.core is not None:
            self.core.save_theta(only_if_stepped=periodic)
