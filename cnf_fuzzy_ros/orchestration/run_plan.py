"""
What every run of one bringup shares, and the command lines of its node processes.

No ROS here.  :class:`RunPlan` is made by apps/bringup.py from its arguments;
:func:`node_specs` and :func:`extra_specs` are the process specs of one run (the
benchmarks start the nodes with the same command lines); :func:`default_jobs` and
:func:`base_domain` say how many runs go at a time and on which ROS domains; a run that
fails raises :class:`RunFailed`, one asked to stop :class:`RunInterrupted`.
"""

from dataclasses import dataclass
import os

from cnf_fuzzy_ros.bags.writer import recorder_command, recorder_environment
from cnf_fuzzy_ros.orchestration.node_processes import node_command, ProcessSpec, RECORDER
from cnf_fuzzy_ros.orchestration.node_processes import ros_value
from cnf_fuzzy_ros.params.parameter_spec import ConfigError, CONTROLLER, PLANT, TRAJECTORY

MODES = ('lockstep', 'realtime')
#: The largest ROS domain id whose DDS ports fit in 16 bits (7400 + 250 * id + offsets).
MAX_DOMAIN_ID = 232
LOCKSTEP_TIMEOUT_S = 5.0
#: A run on a URDF arm (the bringup's --urdf): the nodes take it from /robot_description.
FROM_TOPIC = {'model.source': 'urdf', 'model.urdf': '', 'robot_description': ''}


@dataclass(frozen=True)
class RunPlan:
    """
    What every run of one bringup shares (apps/bringup.py makes it from its arguments).

    ``config``: the nodes' parameter file (None: none, the schema's and the arm's
    defaults); ``mode``: one of MODES; ``duration``: simulated time per run [s];
    ``node_configs``: {node name: Config} of PLANT, TRAJECTORY and CONTROLLER (the rates
    a bag is counted against); ``bag_root``: record each run to a bag under it (None:
    no bag); ``urdf_text``: the arm's URDF, published on /robot_description for the
    nodes (None: the arm of ``config``); ``jobs`` runs at a time, run slot k on ROS
    domain ``base_domain + k``.
    """

    config: str
    mode: str
    duration: float
    node_configs: dict
    bag_root: str = None
    urdf_text: str = None
    jobs: int = 1
    base_domain: int = 0


def node_specs(config, controller, mode, duration, recording=False, model=None):
    """
    Return the process specs of the three nodes of one run.

    ``config``: the parameter file (None: none, the schema's and the arm's defaults);
    ``model``: parameters that select the arm, for every node (FROM_TOPIC with --urdf).
    """
    # the plant waits for the controller and the monitor, plus the recorder when recording
    listeners = 3 if recording else 2
    model = dict(model or {})
    return [
        ProcessSpec(PLANT, node_command('plant_node', config, {
            **model, 'simulation.mode': mode, 'simulation.stop_time': float(duration),
            # the trajectory generator follows the plant's simulated time, so the plant
            # publishes /clock in realtime too (in lockstep it always does)
            'use_sim_time': True,
            # the bringup releases it once its monitor listens (see run_one)
            'simulation.paused': True, 'simulation.wait_for_subscribers': listeners,
            # a slow answer on a busy machine must not become a miss (a dead node ends
            # the run anyway)
            'simulation.lockstep_timeout': LOCKSTEP_TIMEOUT_S})),
        ProcessSpec(TRAJECTORY, node_command('trajectory_node', config, {
            **model, 'use_sim_time': True})),
        ProcessSpec(CONTROLLER, node_command('controller_node', config, {
            **model, 'control.controller': controller, 'simulation.mode': mode,
            # the monitor (without a bag) or the recorder gets the internals of the first
            # step too
            'simulation.wait_for_internals_subscribers': 1,
            # the law runs on the stamps and the watchdog on the steady clock: wall time
            # spares the controller a /clock callback per period
            'use_sim_time': False})),
    ]


def extra_specs(controller, bag_dir, joints=None):
    """
    Return the specs of processes started alongside the three nodes of a run.

    The bag recorder, writing to ``bag_dir`` (None: --no-bag, nothing); ``joints`` (the
    run's, in the controller's order) go into the bag's custom_data.  The recorder's
    process runs on UDP only (bags.writer.recorder_environment; docs/bags.md says why).
    """
    if bag_dir is None:
        return []
    extra = ['-p', 'joints:=' + ros_value(list(joints))] if joints else []
    return [ProcessSpec(RECORDER, recorder_command(bag_dir, controller=controller,
                                                   extra_ros_args=extra),
                        recorder_environment('udp'))]


class RunFailed(RuntimeError):
    """A node exited or the run stopped making progress; the message says which."""


class RunInterrupted(Exception):
    """The bringup was asked to stop (Ctrl-C, SIGTERM) while a run was under way."""


def default_jobs(mode):
    """Return how many runs go at a time: lockstep min(2, CPUs we may use), realtime 1."""
    if mode == 'realtime':
        return 1   # a concurrent run would take the CPU a 1 kHz deadline needs
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:   # not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def base_domain(domain_id=None, environ=None):
    """
    Return the ROS domain of run slot 0: ``domain_id``, else ROS_DOMAIN_ID, else 0.

    Raises ConfigError for a ROS_DOMAIN_ID that is not an integer in 0..MAX_DOMAIN_ID.
    """
    if domain_id is not None:
        return domain_id
    value = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not value:
        return 0   # rmw's default domain
    try:
        domain = int(value)
    except ValueError:
        domain = -1
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise ConfigError([f'ROS_DOMAIN_ID {value!r}: must be an integer in 0..{MAX_DOMAIN_ID}'])
    return domain
