"""
Offline reproduction of the paper's Section 3 (no ROS needed), on the paper arm or any URDF.

    python -m cnf_fuzzy_ros.apps.simulate --controller all --json metrics.json --out out/
    python -m cnf_fuzzy_ros.apps.simulate --urdf config/robots/ur5e.urdf --controller all

With ``--urdf`` the arm is that URDF's (``model.source: urdf``, through Pinocchio) and
every per-joint parameter not given takes the any-arm default (docs/robots.md), so the
URDF alone is enough.
"""

import argparse
import json
import sys

from cnf_fuzzy_ros.apps.overrides import overrides_of
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.evaluation.claims import theta_envelope, THETA_RUNS
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.report.outputs import output_problems, write_json, write_outputs
from cnf_fuzzy_ros.sim.simulation import simulate


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='cnf_fuzzy_sim', description='Offline closed-loop reproduction of Section 3.')
    parser.add_argument('--config', help='ROS 2 parameter file (default: the paper values)')
    parser.add_argument('--urdf', metavar='FILE',
                        help='simulate the arm of this URDF (model.source urdf, model.urdf '
                        'FILE); per-joint parameters not given take the any-arm defaults')
    parser.add_argument('--controller', default=None,
                        help='one of ' + ', '.join(CONTROLLERS) + ', or all '
                        '(default: control.controller of the config)')
    parser.add_argument('--duration', type=float, help='simulated time [s] (default 20)')
    parser.add_argument('--dt', type=float, help='control period [s] (default 0.001)')
    parser.add_argument('--json', metavar='PATH', help='write the metrics JSON here')
    parser.add_argument('--out', metavar='DIR',
                        help='write time series (npz), figures (PNG), report.md and the '
                        'interactive report.html here')
    parser.add_argument('--no-html', action='store_true',
                        help='with --out: leave report.html out (the committed docs/ reports)')
    parser.add_argument('--theta-horizon', type=float, default=200.0, metavar='SECONDS',
                        help='with --out: also run cnf_af1 and cnf_af2 this long to judge '
                        'whether theta stays bounded (0: skip; at least 100 to be judged; '
                        'default 200)')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='override one parameter, e.g. --set fuzzy.gamma=40 (YAML value)')
    parser.add_argument('--scenario', choices=('tracking', 'steps'), default='tracking',
                        help='tracking: the configured reference (default); steps: the '
                        'set-point step study of campaigns/step_response.py (steps of 0.25-3 x '
                        'the admissible step, every CNF variant, with and without F; '
                        '--duration is per step, default 4 s)')
    return parser.parse_args(argv)


def run_steps(args, overrides):
    """``--scenario steps``: the step-response study on the configured arm."""
    # imported here: the tracking scenario's start-up stays as light as before
    from cnf_fuzzy_ros.report.design_figures import draw_step_figure
    from cnf_fuzzy_ros.campaigns import step_response
    import os
    if args.controller is not None:
        raise ConfigError([f'--controller {args.controller!r}: --scenario steps runs every '
                           'variant (leave --controller out)'])
    if args.dt is not None:
        raise ConfigError(['--dt: --scenario steps uses simulation.control_rate '
                           '(--set simulation.control_rate=HZ)'])
    if args.duration is not None and not args.duration > 0:
        raise ConfigError([f'--duration {args.duration}: must be > 0'])
    problems = output_problems(args.json, args.out)
    if problems:
        raise ConfigError(problems)
    label = os.path.splitext(os.path.basename(args.urdf))[0] if args.urdf else (
        os.path.splitext(os.path.basename(args.config))[0] if args.config else 'paper')
    document, kept = step_response.run_study(
        args.config, overrides, label, duration=args.duration or step_response.STEP_DURATION,
        keep_series=(1.0, 3.0) if args.out else ())
    document['claims'] = step_response.study_claims(document)
    document['guarantee_checks'] = step_response.guarantee_checks(document)
    document['config'] = args.config or 'paper defaults'
    for row in document['claims']:
        print(f"{row['verdict']:14s} {row['claim']}", file=sys.stderr)
    if args.json:
        write_json(document, args.json)
    if args.out:
        write_json(document, os.path.join(args.out, 'steps.json'))
        for multiple in (1.0, 3.0):
            draw_step_figure(document, kept, os.path.join(args.out, f'steps_{multiple:g}x.png'),
                             multiple)
        with open(os.path.join(args.out, 'report.md'), 'w', encoding='utf-8') as stream:
            stream.write(step_response.report_markdown(document))
        print(f"report: {os.path.join(args.out, 'report.md')}", file=sys.stderr)
    return 0, document


def run(args):
    """Run the requested controllers; returns (exit code, JSON document)."""
    overrides = overrides_of(args.set, args.urdf)
    if args.scenario == 'steps':
        return run_steps(args, overrides)
    cfg = load_config(args.config, node='sim', overrides=overrides)
    problems = output_problems(args.json, args.out)
    if problems:
        raise ConfigError(problems)
    if args.duration is not None and not args.duration > 0:
        raise ConfigError([f'--duration {args.duration}: must be > 0'])
    if args.dt is not None and not (0 < args.dt <= 0.1):
        raise ConfigError([f'--dt {args.dt}: must be in (0, 0.1] s'])
    names = list(CONTROLLERS) if args.controller == 'all' else [
        args.controller or cfg['control.controller']]
    for name in names:
        if name not in CONTROLLERS:
            raise ConfigError([f'--controller {name!r}: must be one of '
                               + ', '.join(CONTROLLERS) + ', all'])
    entries, runs = [], []
    for name in names:
        result = simulate(cfg, name, args.duration, args.dt)
        entry = result.summary(cfg)
        entry['wall_time_s'] = round(result.wall_time, 4)
        entries.append(entry)
        runs.append((name, result.series, CONTROLLERS[name].adaptive_law is not None))
        m = entry['metrics']
        status = 'ok' if result.status == 'ok' else \
            f'DIVERGED at t = {result.diverged_at:.3f} s ({result.reason})'
        rms = ', '.join(f'{value:.4f}' for value in m['rms_error'])
        print(f'{name:8s} {status:10s} rms_error = [{rms}] rad  wall {result.wall_time:.2f} s',
              file=sys.stderr)
    if args.out and args.theta_horizon > 0:
        for entry in entries:
            if entry['controller'] in THETA_RUNS.values():
                long_run = simulate(cfg, entry['controller'], args.theta_horizon, args.dt)
                entry['theta_long_run'] = theta_envelope(
                    long_run.series.t, long_run.series.theta_norm, long_run.status)
    path = write_outputs(entries, runs, args.json, args.out, cfg['control.torque_limit'],
                         'Offline reproduction of Section 3',
                         f'Config: {args.config or "paper defaults"}'
                         + (f'; arm: {args.urdf} ({", ".join(cfg.joints)})'
                            if args.urdf else '') + '; '
                         f'{entries[0]["metrics"]["duration"]:.3g} s at '
                         f'{1.0 / (args.dt or cfg.dt):.0f} Hz.', html=not args.no_html)
    if path:
        print(f'report: {path}', file=sys.stderr)
    return 0, {'runs': entries}


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        code, document = run(args)
    except ConfigError as error:
        print(f'cnf_fuzzy_sim: {error}', file=sys.stderr)
        return 2
    if not args.json:
        json.dump(document, sys.stdout, indent=2)
        sys.stdout.write('\n')
    return code


if __name__ == '__main__':
    sys.exit(main())
