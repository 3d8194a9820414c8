"""
What cnf_controller publishes in each lifecycle state: the one table, and the safe output.

ROS-free.  cnf_controller is a managed node with ros2_control's controller states
(unconfigured, inactive, active, finalized).  :data:`OUTPUT_TABLE` is the code's own
table of what goes on /effort_controller/commands in each state, with the watchdog's
mode inside ``active`` (safety.watchdog: waiting, starting, active, engaged, resuming),
with and without a model, a joint state and a reference; :func:`output_rule` picks the
row that applies and GuardedController.step and tick act on its ``output``:

- ``nothing``: no command (the lifecycle publisher is disabled outside ``active``);
- ``safe``: the safe output of :func:`safe_torque`, zero effort or, with
  ``watchdog.safe_output: gravity``, G(q) at the last joint state;
- ``start_blend``: (1 - s) safe + s tau_law, s = (t_k - t_0) / resume_ramp_time from
  the stamp t_0 of the first state commanded after activate (:func:`start_fraction`);
- ``law``: the control law's torque;
- ``resume_blend``: from the last safe output to the law over resume_ramp_time
  (watchdog.Watchdog.shape, after an engagement).

Every command is limited to +-control.torque_limit and finite: a non-finite law torque
is counted (non_finite_torque) and replaced by the safe output; a non-finite safe
output is counted (non_finite_safe_output), logged and replaced by zero effort
(:func:`safe_torque`).  :func:`table_markdown` is the table of docs/real_robot.md, a
generated block of report.generated_docs (``python -m cnf_fuzzy_ros.apps.regenerate_docs``).
"""

from collections import namedtuple

from cnf_fuzzy_ros.safety.watchdog import limit_output

__all__ = ['MODES', 'OUTPUT_TABLE', 'output_rule', 'OutputRow', 'safe_torque',
           'start_fraction', 'STATES', 'table_markdown']

#: The lifecycle states of a managed node (lifecycle_msgs/State labels).
STATES = ('unconfigured', 'inactive', 'active', 'finalized')
#: The watchdog's modes while active; 'starting' is the activation blend.
MODES = ('waiting', 'starting', 'active', 'engaged', 'resuming')
ANY = 'any'

OutputRow = namedtuple('OutputRow', 'state mode model joint_state reference output when')

#: The code's table: (lifecycle state, watchdog mode, model, joint state, reference) ->
#: output.  ``ANY`` matches either; '-' means the column does not apply.
OUTPUT_TABLE = (
    OutputRow('unconfigured', '-', 'no', ANY, ANY, 'nothing',
              'no model (configure builds it, cleanup drops it); states are counted'),
    OutputRow('inactive', '-', 'yes', ANY, ANY, 'nothing',
              'configured; on entry (deactivate) the safe output once, acknowledged'),
    OutputRow('active', ANY, 'yes', 'no', ANY, 'nothing',
              'no joint state since configure: no q to hold and no period to answer'),
    OutputRow('active', 'waiting', 'yes', 'yes', ANY, 'safe',
              'a joint state, but no fresh reference yet: every state and watchdog period'),
    OutputRow('active', 'starting', 'yes', 'yes', 'yes', 'start_blend',
              'inputs fresh after activate: (1 - s) safe + s law over resume_ramp_time'),
    OutputRow('active', 'active', 'yes', 'yes', 'yes', 'law',
              'the control law'),
    OutputRow('active', 'engaged', 'yes', 'yes', ANY, 'safe',
              'an input went stale: every state and watchdog period'),
    OutputRow('active', ANY, 'yes', 'yes', 'no', 'safe',
              'no reference stored (dropped when the state timeline restarted): every state'),
    OutputRow('active', 'resuming', 'yes', 'yes', 'yes', 'resume_blend',
              'inputs fresh again: from the last safe output to the law over '
              'resume_ramp_time'),
    OutputRow('finalized', '-', ANY, ANY, ANY, 'nothing',
              'after shutdown (theta saved): the process ends'),
)


def _matches(cell, value):
    return cell == ANY or cell == value


def output_rule(state, mode, has_model, has_state, has_reference):
    """
    Return the OUTPUT_TABLE row for this situation (the first that matches).

    ``mode`` is the watchdog's (MODES; ignored outside 'active'); the flags say whether
    there is a model, an accepted joint state since configure and a stored reference.
    Raises ValueError for a situation the table does not cover (a bug).
    """
    values = (state, mode if state == 'active' else '-', 'yes' if has_model else 'no',
              'yes' if has_state else 'no', 'yes' if has_reference else 'no')
    for row in OUTPUT_TABLE:
        if all(_matches(cell, value) for cell, value in zip(row[:5], values)):
            return row
    raise ValueError(f'no output rule for {values}')


def safe_torque(kind, controller, last_q, torque_limit):
    """
    Return (safe output, problem): zero effort, or G(q) at ``last_q`` with 'gravity'.

    ``controller`` is a control.controllers.TrackingController (its model's gravity
    G(q)); the result is limited to +-``torque_limit``.  A G(q) that is not finite gives
    zero effort and ``problem`` says why ('' otherwise); zero is also the output while
    no q is known.
    """
    zero = (0.0,) * len(torque_limit)
    if kind != 'gravity' or last_q is None:
        return zero, ''
    try:
        gravity = [float(g) for g in controller.model.gravity(last_q)]
    except (ArithmeticError, ValueError) as error:
        return zero, f'gravity hold G(q) failed at q={tuple(last_q)}: {error}; zero effort'
    command = limit_output(gravity, torque_limit)
    if command is None:
        return zero, (f'gravity hold G(q) = {gravity} is not finite at q={tuple(last_q)}; '
                      'zero effort')
    return command, ''


def start_fraction(stamp_ns, start_ns, ramp_time):
    """
    Return the activation blend's s = (t_k - t_0) / resume_ramp_time, or 1.0 once done.

    ``stamp_ns``: the stamp of the state answered; ``start_ns``: that of the first state
    commanded after activate.  The ramp counts in the states' stamps, the plant's time.
    """
    if ramp_time <= 0.0:
        return 1.0
    return min(1.0, max(0.0, (stamp_ns - start_ns) * 1e-9 / ramp_time))


_OUTPUT_WORDS = {
    'nothing': 'nothing',
    'safe': 'safe output: zero, or G(q) with `watchdog.safe_output: gravity`',
    'start_blend': '(1 - s) safe + s law, s rising linearly from 0 to 1',
    'law': 'the control law',
    'resume_blend': 'blend from the last safe output to the law',
}


def table_markdown(root=None):
    """
    Return the Markdown table of OUTPUT_TABLE (docs/real_robot.md's generated block).

    ``root`` is unused: the table comes from the code, not from a record (the renderer
    signature of report.generated_docs).
    """
    lines = ['| lifecycle state | watchdog | model | joint state | reference | command | '
             'when |', '|---|---|---|---|---|---|---|']
    for row in OUTPUT_TABLE:
        lines.append(f'| {row.state} | {row.mode} | {row.model} | {row.joint_state} | '
                     f'{row.reference} | {_OUTPUT_WORDS[row.output]} | {row.when} |')
    return '\n'.join(lines) + '\n'
