"""
Set-point design of the CNF law (``cnf_fuzzy_design``): invariant ellipsoid, admissible step.

    cnf_fuzzy_design --config config/paper.yaml --json design.json --out out/design
    cnf_fuzzy_design --urdf config/robots/ur5e.urdf --delta 0.2

Per joint (control/cnf_design.py, derivations in docs/cnf_design.md): the closed-loop linear
part and P, the invariant ellipsoid level c_delta, the largest step from rest inside it,
the rho function and its sampled-loop limit.  ``--out`` draws each joint's ellipsoid
against its linear region |F x| <= h (report/design_figures.py).
"""

import argparse
import math
import sys

from cnf_fuzzy_ros.apps.overrides import overrides_of
from cnf_fuzzy_ros.control import cnf_design
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.report.design_figures import draw_ellipsoids
from cnf_fuzzy_ros.report.interactive_campaigns import design_page, write_page
from cnf_fuzzy_ros.report.outputs import output_problems, write_json


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='cnf_fuzzy_design',
        description='Set-point design of the CNF law: invariant ellipsoid and admissible step.')
    parser.add_argument('--config', help='ROS 2 parameter file (default: the paper values)')
    parser.add_argument('--urdf', metavar='FILE',
                        help='design for the arm of this URDF (model.source urdf); per-joint '
                        'parameters not given take the any-arm defaults')
    parser.add_argument('--delta', default=cnf_design.DEFAULT_DELTA,
                        help='margin delta of c_delta, 0 < delta < 1 (default '
                        f'{cnf_design.DEFAULT_DELTA:g})')
    parser.add_argument('--json', metavar='PATH', help='write the design JSON here')
    parser.add_argument('--out', metavar='DIR',
                        help='draw the ellipsoid figures here, and report.html')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override one parameter (YAML value)')
    return parser.parse_args(argv)


def run(args):
    """Compute the design; returns the JSON document."""
    delta = cnf_design.check_delta(args.delta)
    cfg = load_config(args.config, node='sim', overrides=overrides_of(args.set, args.urdf))
    problems = output_problems(args.json, args.out)
    if problems:
        raise ConfigError(problems)
    document = cnf_design.design_from_config(cfg, delta)
    if args.json:
        write_json(document, args.json)
    if args.out:
        draw_ellipsoids(document, args.out)
        write_page(design_page(document), args.out)
    return document


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        document = run(args)
    except ConfigError as error:
        print(f'cnf_fuzzy_design: {error}', file=sys.stderr)
        return 2
    print(cnf_design.design_table(document), end='')
    for j in document['joints']:
        if not math.isfinite(j['max_step']):
            print(f"{j['joint']}: no finite admissible step", file=sys.stderr)
    if not args.json and not args.out:
        sys.stderr.write('(--json PATH writes the design, --out DIR draws the ellipsoids)\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
