"""
Identify an arm's drive from a recorded bag into a ROS 2 parameter file (no ROS needed).

    cnf_fuzzy_identify BAG [--urdf FILE] --out params.yaml [--json PATH] [--inertial]

A least-squares fit of armature, viscous and Coulomb friction per joint, the rigid-body
part from the URDF through Pinocchio (model/identification.py, Eq. (I1)); with
--inertial also of the links' inertial parameters (Eq. (I1')).  The data are the bag's
/joint_states, the torque their effort when it is finite, else the controller's commands
(bags/identification_reading.py).  The parameter file holds model.armature,
model.viscous_friction and model.coulomb_friction, its header the command, the bag and
every estimate with its standard error, the condition number and the residual; --json
writes them as a report.  Record the bag with reference.mode: excitation
(docs/identification.md).  Bad input: one line, exit 2.
"""

import argparse
import json
import os
import shlex
import sys

from cnf_fuzzy_ros.apps.error_exit import exit_status
from cnf_fuzzy_ros.bags.identification_reading import BagError, read_identification_data
from cnf_fuzzy_ros.bags.run_reading import ROLE_BY_KEY
from cnf_fuzzy_ros.model import identification
from cnf_fuzzy_ros.params.parameter_files import shipped_file
from cnf_fuzzy_ros.report.identification_outputs import parameter_file_text, report_document
from cnf_fuzzy_ros.report.identification_outputs import summary_lines

PROG = 'cnf_fuzzy_identify'
#: The topics the identification reads (bags.run_reading roles).
TOPIC_ROLES = ('joint_states', 'internals', 'commands')
#: The URDF without --urdf: the paper's arm (Section 3.1 with the textbook G, errata E9).
DEFAULT_URDF = 'config/robots/paper_arm.urdf'


class UsageError(Exception):
    """An option is unusable; the message names it and the rule."""


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog=PROG, description='Identify armature, viscous and Coulomb friction per joint '
        'from a recorded bag into a ROS 2 parameter file.')
    parser.add_argument('bag', metavar='BAG', help='bag directory, or a .mcap / .db3 file')
    parser.add_argument('--urdf', metavar='FILE',
                        help=f"the arm's URDF (default: {DEFAULT_URDF}, the paper's arm)")
    parser.add_argument('--out', required=True, metavar='PATH',
                        help='write the ROS 2 parameter file here')
    parser.add_argument('--json', metavar='PATH', help='also write the JSON report here')
    parser.add_argument('--inertial', action='store_true',
                        help="also fit the links' inertial parameters "
                        '(pinocchio.computeJointTorqueRegressor)')
    parser.add_argument('--window', type=float, default=identification.DEFAULT_WINDOW,
                        metavar='S', help='Savitzky-Golay window of the acceleration [s] '
                        f'(default {identification.DEFAULT_WINDOW:g})')
    parser.add_argument('--max-condition', type=float,
                        default=identification.DEFAULT_MAX_CONDITION, metavar='K',
                        help='refuse a regressor whose column-scaled condition number is '
                        f'above K (default {identification.DEFAULT_MAX_CONDITION:g})')
    parser.add_argument('--speed-floor', type=float,
                        default=identification.DEFAULT_SPEED_FLOOR, metavar='SHARE',
                        help="leave out samples slower than this share of the joint's peak "
                        f'speed (default {identification.DEFAULT_SPEED_FLOOR:g})')
    for key in TOPIC_ROLES:
        role = ROLE_BY_KEY[key]
        parser.add_argument(role.option, metavar='TOPIC', dest=f'topic_{key}',
                            help=f'topic of {role.description} (default {role.default})')
    parser.add_argument('--quiet', action='store_true', help='no summary on stdout')
    parser.add_argument('--debug', action='store_true',
                        help='show a traceback for unexpected errors')
    return parser.parse_args(argv)


def _check_options(args):
    if not args.window > 0:
        raise UsageError(f'--window {args.window:g}: must be > 0 [s]')
    if not args.max_condition >= 1:
        raise UsageError(f'--max-condition {args.max_condition:g}: must be >= 1 (a condition '
                         'number is at least 1)')
    if not 0 <= args.speed_floor < 1:
        raise UsageError(f'--speed-floor {args.speed_floor:g}: must be in [0, 1) (a share of '
                         "the joint's peak speed)")
    for option, path in (('--out', args.out), ('--json', args.json)):
        if path is None:
            continue
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise UsageError(f'{option} {path}: no directory {folder}')
        if os.path.isdir(path):
            raise UsageError(f'{option} {path}: is a directory (rule: a file path)')


def run(args, argv):
    """Identify the bag of ``args``; returns the JSON report."""
    _check_options(args)
    from cnf_fuzzy_ros.model.urdf_model import UrdfArm
    path = args.urdf or shipped_file('config', 'robots', 'paper_arm.urdf', option='--urdf')
    urdf = args.urdf or DEFAULT_URDF     # as the user named it, for the outputs
    arm = UrdfArm(urdf_path=path)
    topics = {key: getattr(args, f'topic_{key}') for key in TOPIC_ROLES}
    data = read_identification_data(args.bag, arm.joints, topics,
                                    joints_source=f'the URDF {urdf}')
    try:
        result = identification.identify(
            arm, data.t, data.q, data.qdot, data.tau, window=args.window,
            inertial=args.inertial, max_condition=args.max_condition,
            speed_floor=args.speed_floor)
    except identification.IdentificationError as error:
        raise BagError(f'{args.bag}: {error}') from None
    command = ' '.join([PROG] + [shlex.quote(a) for a in argv])
    text = parameter_file_text(result, command, args.bag, urdf, data.torque_source)
    document = report_document(result, command, args.bag, urdf, data.torque_source, args.out)
    try:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text)
        if args.json:
            with open(args.json, 'w', encoding='utf-8') as stream:
                json.dump(document, stream, indent=2)
                stream.write('\n')
    except OSError as error:
        raise UsageError(f'cannot write the outputs: {error}') from None
    if not args.quiet:
        for line in summary_lines(result, data.torque_source):
            print(f'{PROG}: {line}')
        print(f'{PROG}: wrote {args.out}' + (f' and {args.json}' if args.json else ''))
    return document


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    return exit_status(PROG, lambda: run(args, argv), (BagError, UsageError), args.debug)


if __name__ == '__main__':
    sys.exit(main())
