"""
Set-point design of the CNF law (``cnf_fuzzy_design``): invariant ellipsoid, admissible step.

    cnf_fuzzy_design --config config/paper.yaml --json design.json --out out/design
    cnf_fuzzy_design --urdf config/robots/ur5e.urdf --delta 0.2

Per joint (control/cnf_design.py, derivations in docs/cnf_design.md): the closed-loop linear
part and P, the invariant ellipsoid level c_delta, the largest step from rest inside it,
the rho function and its sampled-loop limit.  ``--out`` draws each joint's ellipsoid
against its linear region |F x| <= h.  This module also draws the step study's figures
(``cnf_fuzzy_sim --scenario steps``).
"""

import argparse
import math
import os
import sys

from cnf_fuzzy_ros.apps.simulate import set_overrides
from cnf_fuzzy_ros.control import cnf_design
from cnf_fuzzy_ros.params.schema import ConfigError, load_config
from cnf_fuzzy_ros.report.outputs import output_problems, write_json
import numpy as np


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
    parser.add_argument('--out', metavar='DIR', help='draw the ellipsoid figures here')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override one parameter (YAML value)')
    return parser.parse_args(argv)


def overrides_of(pairs, urdf=None):
    """``--set`` pairs and ``--urdf`` as schema overrides (ConfigError on a bad pair)."""
    values = set_overrides(pairs)
    if urdf is not None:
        values.update({'model.source': 'urdf', 'model.urdf': urdf})
    return values


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    return pyplot


def draw_ellipsoids(document, out_dir):
    """Draw each joint's ellipsoid x^T P x = c_delta against |F x| = h and (1 - delta) h."""
    plt = _pyplot()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for j in document['joints']:
        p, c, f, h = np.array(j['P']), j['c_delta'], np.array(j['F']), j['h']
        boundary = cnf_design.ellipsoid_boundary(p, c)
        fig, ax = plt.subplots(figsize=(6, 5))
        ax.plot(boundary[:, 0], boundary[:, 1], 'tab:blue',
                label=f'x^T P x = c_delta = {c:.4g}')
        span = 1.3 * np.abs(boundary).max(axis=0)
        e = np.linspace(-span[0], span[0], 3)
        for level, style, text in ((h, 'tab:red', '|F x| = h'),
                                   ((1 - document['delta']) * h, 'tab:orange',
                                    '|F x| = (1 - delta) h')):
            for sign in (1.0, -1.0):
                # F x = f0 e + f1 edot = +-level  ->  edot = (+-level - f0 e) / f1
                ax.plot(e, (sign * level - f[0] * e) / f[1], color=style, ls='--',
                        label=text if sign > 0 else None)
        r = j['max_step']
        ax.plot([-r, r], [0.0, 0.0], 'ko', label=f'rest, step +-{r:.4g} rad')
        ax.set_xlim(-span[0], span[0])
        ax.set_ylim(-span[1], span[1])
        ax.set_xlabel('e [rad]')
        ax.set_ylabel('edot [rad/s]')
        ax.set_title(f"{j['joint']}: invariant ellipsoid and linear region")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='upper right')
        path = os.path.join(out_dir, f"ellipsoid_{j['joint']}.png")
        fig.tight_layout()
        fig.savefig(path, dpi=64)
        plt.close(fig)
        paths.append(path)
    return paths


def draw_step_figure(document, kept, path, multiple=1.0, joints=None):
    """
    Draw one arm's step responses at ``multiple`` x r_max.

    One row per joint: (q - q0) / r of every variant, without F (solid) and with F
    (dashed).
    """
    plt = _pyplot()
    names = document['joints']
    joints = list(range(len(names))) if joints is None else list(joints)
    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 1.2 + 1.8 * len(joints)),
                             sharex=True, squeeze=False)
    colors = {'linear': 'k', 'cnf': 'tab:red', 'cnf_af1': 'tab:blue', 'cnf_af2': 'tab:green',
              'cnf_set_point': 'tab:purple'}
    for row, j in enumerate(joints):
        ax = axes[row, 0]
        for (variant, with_f, m), series in kept.items():
            if m != multiple:
                continue
            q = np.asarray(series.q)[:, j]
            r = np.asarray(series.q_ref)[-1, j] - q[0]
            ax.plot(series.t, (q - q[0]) / r if r else q, color=colors.get(variant, 'C7'),
                    ls='--' if with_f else '-', lw=1.0,
                    label=f"{variant}{' with F' if with_f else ''}")
        ax.axhline(1.0, color='0.6', lw=0.8)
        ax.set_ylabel(f'{names[j]}\n(q - q0) / r')
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=4, loc='lower right')
    axes[-1, 0].set_xlabel('time t [s]')
    fig.suptitle(f"{document['arm']}: steps of {multiple:g} x the admissible step")
    fig.tight_layout()
    fig.savefig(path, dpi=64)
    plt.close(fig)
    return path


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
