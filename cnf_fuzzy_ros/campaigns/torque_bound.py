"""
How much torque the paper's start needs: an exact-model witness against the tuner's bound.

The tuner's fourth bound (torque at its limit in at most 0.5 % of the ticks) was missed
by every trial that met the other three, until the tuner ran five times the trials per
session (docs/tuning.md): the arm starts at rest while q_d = sin t moves at 1 rad/s.
This module asks whether the *arm* forbids it, or the controllers' structure.

The witness is no controller of the paper: it knows the plant exactly (M, C, G and the
true F, disturbance included) and commands the computed torque of Eq. (1) solved for tau,

    tau = sat_b[M(q)(qdd_d - kv edot - kp e) + C qdot + G - F(q, qdot, t)],

with kp = alpha^2, kv = 2 alpha and an outer saturation at ``b`` = ``fraction`` x the
torque limit.  For a fraction < 1 it never reaches the limit, so its torque-at-limit
fraction is 0 by construction; its RMS and max|e| then say whether a motion that meets
the error bounds with that torque budget exists on this arm, from this start.  It is an
achievable point (an upper bound of the least torque the start needs), not a proof of a
floor: a better-timed motion may need less.  The runs use the paper's arm, friction,
torque limit, reference and initial state unchanged (sim.plant.ArmPlant with the
config's model and F, model.reference.Reference, evaluation.metrics.compute_metrics).

    python -m cnf_fuzzy_ros.campaigns.torque_bound --json docs/tuning_torque_bound/witness.json
"""

import argparse
import json
import math
import os
import sys

from cnf_fuzzy_ros.evaluation.metrics import compute_metrics
from cnf_fuzzy_ros.model.manipulator import TwoLinkArm
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.model.uncertainty import FrictionDisturbance
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.plant import ArmPlant, Diverged
from cnf_fuzzy_ros.sim.simulation import build_series

PROG = 'cnf_fuzzy_torque_bound'
#: Torque budgets (fractions of the torque limit) and loop gains the sweep runs.
FRACTIONS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.99)
ALPHAS = (10.0, 30.0, 100.0)
#: The issue's bounds (rms_error, max_abs_error_after_5s, torque_total_variation, and the
#: fraction of ticks at the limit after the start window, evaluation.metrics
#: .torque_limit_split: a bound that does not move with the run length).
BOUNDS = {'rms_error': 0.02, 'max_abs_error_after_5s': 0.02,
          'torque_total_variation': 1000.0, 'torque_limit_fraction_after_start': 0.005}
#: Metrics of a witness run kept in the JSON (one value per joint each);
#: torque_limit_fraction is the old whole-run measure, kept for comparison.
KEPT = ('rms_error', 'max_abs_error_after_5s', 'torque_total_variation',
        'torque_limit_fraction_after_start', 'torque_limit_ticks_in_start',
        'torque_limit_fraction', 'max_abs_torque', 'budget_fraction')


def witness_torque(model, friction, t, q, qdot, q_ref, qdot_ref, qddot_ref, kp, kv, budget):
    """
    Return the witness's torque: Eq. (1) solved for tau at the PD acceleration, clamped.

    ``model`` is the plant's TwoLinkArm, ``friction`` its F (the plant adds F to tau,
    so the witness subtracts it); ``budget`` is the per-joint bound of the clamp [N*m].
    """
    e1, e2 = q[0] - q_ref[0], q[1] - q_ref[1]
    ed1, ed2 = qdot[0] - qdot_ref[0], qdot[1] - qdot_ref[1]
    a1 = qddot_ref[0] - kv * ed1 - kp * e1
    a2 = qddot_ref[1] - kv * ed2 - kp * e2
    m11, m12, m22, h1, h2 = model.terms(q[0], q[1], qdot[0], qdot[1])
    f1, f2 = friction.torque(t, q[0], q[1], qdot[0], qdot[1])
    tau = (m11 * a1 + m12 * a2 + h1 - f1, m12 * a1 + m22 * a2 + h2 - f2)
    return tuple(max(-b, min(b, x)) for x, b in zip(tau, budget))


def run_witness(cfg, alpha, fraction, duration=None):
    """
    Run the witness on the config's arm, F, reference and start; return its metrics entry.

    The entry has ``alpha``, ``fraction``, ``status`` and each of :data:`KEPT` per joint
    (evaluation.metrics.compute_metrics against the config's torque limit; ``max_abs_torque``
    from the series).
    """
    model = TwoLinkArm.from_config(cfg)
    friction = FrictionDisturbance.from_config(cfg, 2)
    plant = ArmPlant.from_config(cfg, model, friction)
    reference = Reference.from_config(cfg)
    dt = float(cfg.dt)
    ticks = int(round(float(duration or cfg['simulation.duration']) / dt))
    limit = list(cfg['control.torque_limit'])
    budget = [fraction * x for x in limit]
    kp, kv = alpha * alpha, 2.0 * alpha
    rows, status = [], 'ok'
    state = plant.state
    try:
        for k in range(ticks):
            t = k * dt
            q_ref, qdot_ref, qddot_ref = reference.sample(t)
            q, qdot = state[:2], state[2:]
            tau = witness_torque(model, friction, t, q, qdot, q_ref, qdot_ref, qddot_ref,
                                 kp, kv, budget)
            at_budget = [abs(x) >= b for x, b in zip(tau, budget)]
            # build_series' row: comp (2), ||theta||, rho (2), 'sat_h' (2), 'sat' (2)
            rows.append((t, *q, *qdot, *q_ref, *qdot_ref, *tau, 0.0, 0.0, 0.0, 0.0, 0.0,
                         *at_budget, False, False))
            state = plant.step(tau, dt)
    except Diverged:
        status = 'diverged'
    series = build_series(friction, rows, 2)
    metrics = compute_metrics(series, limit, cfg['metrics.error_window_start'],
                              cfg['metrics.settling_band'], False)
    metrics['max_abs_torque'] = [float(abs(series.tau[:, j]).max()) for j in range(2)]
    # the rows log 'at the budget' where a controller logs sat_h: ticks the clamp held
    metrics['budget_fraction'] = metrics['accel_saturation_fraction']
    entry = {'alpha': alpha, 'fraction': fraction, 'status': status}
    # unrounded: meets_bounds judges these values (rounded to 6 digits, a value just
    # above a bound would pass), and the record keeps what was judged
    entry.update({name: [None if v is None else float(v) for v in metrics[name]]
                  for name in KEPT})
    return entry


def meets_bounds(entry):
    """
    Tell whether a witness entry meets every bound of :data:`BOUNDS` on every joint.

    The entry's values are the metrics unrounded (:func:`run_witness`); an entry without
    a bounded metric (a record made before it existed) does not meet it.
    """
    return entry['status'] == 'ok' and all(
        v is not None and v <= bound for name, bound in BOUNDS.items()
        for v in entry.get(name, [None]))


def sweep(cfg, fractions=FRACTIONS, alphas=ALPHAS, duration=None, resolution=0.01):
    """
    Run the witness for every (fraction, alpha); return the entries and the verdict.

    Where a grid point meets every bound, the least budget is then bisected between the
    grid's last failing and first meeting fraction (at that point's alpha) to
    ``resolution``; the bisection's runs are listed too.
    """
    entries = [run_witness(cfg, alpha, fraction, duration)
               for fraction in fractions for alpha in alphas]
    meeting = [e for e in entries if meets_bounds(e)]
    least = min(meeting, key=lambda e: (e['fraction'], e['alpha'])) if meeting else None
    bisection = []
    if least is not None:
        below = [f for f in fractions if f < least['fraction']]
        low, high = (max(below) if below else 0.0), least['fraction']
        while high - low > resolution:
            middle = round(0.5 * (low + high), 6)
            entry = run_witness(cfg, least['alpha'], middle, duration)
            bisection.append(entry)
            if meets_bounds(entry):
                high, least = middle, entry
            else:
                low = middle
    return {'entries': entries, 'bisection': bisection,
            'least_fraction_meeting_bounds': None if least is None else least['fraction'],
            'least_case': least}


def report_markdown(document):
    """Return the report of a sweep document: one table row per witness run."""
    least = document['least_fraction_meeting_bounds']
    lines = [
        '# Torque the paper start needs: the exact-model witness',
        '',
        f"Generated by `{document['command']}` (campaigns/torque_bound.py); "
        f"{document['duration']:g} s runs on the paper arm, reference, friction, torque "
        'limit and start unchanged.  The witness knows the plant exactly and clamps its '
        'torque at *fraction* x the limit (docs/tuning.md explains why it is asked).',
        '',
        '| fraction of limit | alpha | RMS e [rad] | max abs e after 5 s [rad] | TV(tau) '
        '[N*m] | at the limit after the start | at the limit in the start [ticks] | '
        'at the limit, whole run (old) | at the budget | max abs tau [N*m] | all four bounds |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]

    def pair(values, fmt):
        return ' / '.join('-' if v is None else format(v, fmt) for v in values or [None])
    for e in document['entries'] + document['bisection']:
        lines.append(
            f"| {e['fraction']:g} | {e['alpha']:g} | {pair(e['rms_error'], '.4f')} | "
            f"{pair(e['max_abs_error_after_5s'], '.4f')} | "
            f"{pair(e['torque_total_variation'], '.0f')} | "
            f"{pair(e.get('torque_limit_fraction_after_start'), '.4f')} | "
            f"{pair(e.get('torque_limit_ticks_in_start'), 'g')} | "
            f"{pair(e['torque_limit_fraction'], '.4f')} | {pair(e['budget_fraction'], '.4f')} | "
            f"{pair(e['max_abs_torque'], '.1f')} | "
            f"{'yes' if meets_bounds(e) else 'no'} |")
    lines += ['', 'Least torque budget meeting all four bounds: '
              + ('none of the sweep' if least is None else
                 f'{least:g} x the limit (every tick below the limit).'), '']
    return '\n'.join(lines)


def parse_args(argv):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--config', help='parameter file (default: the paper values)')
    parser.add_argument('--duration', type=float, help='simulated time [s] (default 20)')
    parser.add_argument('--json', metavar='PATH', required=True, help='write the sweep here')
    parser.add_argument('--report', metavar='PATH', help='also write the markdown table here')
    return parser.parse_args(argv)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        print(f'{PROG}: --duration {args.duration}: must be > 0', file=sys.stderr)
        return 2
    try:
        cfg = load_config(args.config)
    except ConfigError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2
    if cfg['model.source'] != 'paper':
        print(f'{PROG}: --config: model.source must be paper (the two-joint arm)',
              file=sys.stderr)
        return 2
    duration = args.duration or cfg['simulation.duration']
    document = {'command': ' '.join(['python -m cnf_fuzzy_ros.campaigns.torque_bound', *argv]),
                'duration': duration, 'bounds': BOUNDS, **sweep(cfg, duration=duration)}
    for path in (args.json, args.report):
        if path and os.path.dirname(path):
            os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(args.json, 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=1)
        stream.write('\n')
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            stream.write(report_markdown(document))
    return 0


if __name__ == '__main__':
    sys.exit(main())
