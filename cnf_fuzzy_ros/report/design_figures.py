"""
The set-point design's figures: each joint's invariant ellipsoid, and the step study.

``cnf_fuzzy_design --out`` draws the ellipsoids (control/cnf_design.py computes them);
``cnf_fuzzy_sim --scenario steps --out`` the step responses (campaigns/step_response.py).
"""

import os

from cnf_fuzzy_ros.control import cnf_design
from cnf_fuzzy_ros.report.figures import load_pyplot
import numpy as np


def draw_ellipsoids(document, out_dir):
    """Draw each joint's ellipsoid x^T P x = c_delta against |F x| = h and (1 - delta) h."""
    plt = load_pyplot()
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
    plt = load_pyplot()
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
