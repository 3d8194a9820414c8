"""
The generated tables of the README and docs/: each rendered from a stored result file.

A block in README.md (or a document of :data:`DOC_BLOCKS`) sits between two markers::

    <!-- generated: NAME (python -m cnf_fuzzy_ros.apps.regenerate_docs) -->
    ...
    <!-- end generated: NAME -->

and :data:`BLOCKS` says which file under the repository root it comes from and how it is
rendered.  ``apps.regenerate_docs`` rewrites the files and then the blocks; the drift
test renders every block from the committed files and compares it with the README.
"""

import json
import os
import re

from cnf_fuzzy_ros.campaigns.torque_bound import BOUNDS as TUNER_TARGET
from cnf_fuzzy_ros.evaluation.claims import claims_markdown
from cnf_fuzzy_ros.report.outputs import metrics_markdown

COMMAND = 'python -m cnf_fuzzy_ros.apps.regenerate_docs'
_BLOCK = re.compile(r'(<!-- generated: (?P<name>[a-z0-9_]+) \([^)]*\) -->\n)(?P<body>.*?)'
                    r'(<!-- end generated: (?P=name) -->)', re.S)


def _load_json(root, path):
    with open(os.path.join(root, path), encoding='utf-8') as stream:
        return json.load(stream)


def offline_metrics(path):
    """Render the metrics table of an offline report's metrics.json."""
    def render(root):
        return metrics_markdown(_load_json(root, path)['runs'])
    return render


def offline_claims(path):
    """Render the claims table of an offline report's metrics.json."""
    def render(root):
        return claims_markdown(_load_json(root, path)['claims'])
    return render


def arm_structures_table(paths):
    """
    Render one arm's offline runs under each fuzzy structure: one row per controller.

    ``paths`` maps a structure name to its report's metrics.json; per-joint cells list
    one value per joint, in the order of the run's ``joints``.
    """
    def render(root):
        lines, joints = [], None
        for structure, path in paths.items():
            for run in _load_json(root, path)['runs']:
                joints = joints or run.get('joints')
                m = run['metrics']
                cells = [', '.join(f'{v:{spec}}' for v in m[key]) for key, spec in
                         (('rms_error', '.4f'), ('torque_total_variation', '.4g'),
                          ('torque_limit_fraction', '.3f'))]
                lines.append(f"| {run['controller']} | {structure} | {run['status']} | "
                             + ' | '.join(cells) + ' |')
        head = [f"Joints, in each cell's order: {', '.join(joints or [])}.", '',
                '| controller | fuzzy.structure | status | RMS e [rad] | TV(tau) [N*m] | '
                'torque-limit fraction |', '|---|---|---|---|---|---|']
        return '\n'.join(head + lines) + '\n'
    return render


#: The metrics of a tuning table: (key, header, number format).
TUNING_COLUMNS = (('rms_error', 'RMS e [rad]', '.4g'),
                  ('max_abs_error_after_5s', 'max|e| t>5s [rad]', '.4g'),
                  ('torque_total_variation', 'TV(tau) [N*m]', '.4g'),
                  ('torque_limit_fraction', 'at limit', '.3g'))


def _space_text(space):
    parts = []
    for name, entry in space['parameters'].items():
        if 'choices' in entry:
            text = 'one of ' + ', '.join(map(str, entry['choices']))
        else:
            text = f"[{entry['low']:g}, {entry['high']:g}]" + (' log' if entry['log'] else '')
        parts.append(f'`{name}` {text}' + (' per joint' if entry.get('per_joint') else ''))
    return '; '.join(parts)


def tuning_table(results_path, reference_path, reference_label, targets=None):
    """
    Render a cnf_fuzzy_tune result beside reference runs, against the tuner's bounds.

    ``results_path``: the tuner's results.json; ``reference_path``: an offline report's
    metrics.json whose cnf_af1 and cnf_af2 runs are shown above the tuned one.  A row
    meets the target when every joint is within every bound the tuner was given.
    ``targets`` ({metric: bound}), when given, adds a column judging every row against
    them too (e.g. the issue's four bounds, one of them the study's objective).
    """
    def within(metrics, bounds):
        return all(v is not None and v <= bound for key, bound in bounds.items()
                   for v in metrics.get(key, [None]))

    def mark(met):
        return '**yes**' if met else 'no'

    def render(root):
        document = _load_json(root, results_path)
        setup, study, best = document['setup'], document['study'], document['best']
        bounds = {b['term']: b['bound'] for b in setup['constraint_bounds']}

        def row(label, metrics):
            cells = [' / '.join('-' if v is None else f'{v:{spec}}' for v in metrics[key])
                     for key, _, spec in TUNING_COLUMNS]
            cells.append(mark(within(metrics, bounds)))
            if targets:
                cells.append(mark(within(metrics, targets)))
            return f'| {label} | ' + ' | '.join(cells) + ' |'
        lines = ['| run | ' + ' | '.join(h for _, h, _ in TUNING_COLUMNS)
                 + ' | within every bound' + (' | within the target' if targets else '')
                 + ' |',
                 '|---' * (len(TUNING_COLUMNS) + 2 + bool(targets)) + '|']
        for run in _load_json(root, reference_path)['runs']:
            if run['controller'] in ('cnf_af1', 'cnf_af2'):
                lines.append(row(f"{reference_label} {run['controller']} "
                                 f"({run['metrics']['duration']:g} s, {run['status']})",
                                 run['metrics']))
        if best is not None:
            controller = best['overrides'].get('control.controller', setup['controller'])
            lines.append(row(f"**tuned** {controller} ({setup['duration']:g} s, trial "
                             f"{best['trial']})", best['metrics']))
        lines.append('| bound given to the tuner | ' + ' | '.join(
            f'<= {bounds[key]:g}' if key in bounds else '' for key, _, _ in TUNING_COLUMNS)
            + ' | |' + (' |' if targets else ''))
        if targets:
            lines.append('| the target | ' + ' | '.join(
                f'<= {targets[key]:g}' if key in targets else ''
                for key, _, _ in TUNING_COLUMNS) + ' | | |')
        runs = (f"{setup['duration']:g} s runs" + (
            '' if not setup['model_errors'] else
            f", each trial the {setup['aggregate']} of {setup['model_errors']} sampled model "
            'errors'))
        session = document['session']
        head = (f"Study `{study['name']}`: {study['trials']} trials ({study['feasible']} "
                f"within every bound), the last session {session['trials']} trials in "
                f"{session['wall_time_s']:.0f} s; {runs}; objective "
                f"{' + '.join(setup['objective_labels'])}. Chosen: trial {best['trial']}"
                + (' (within every bound)' if best and best['feasible'] else
                   ' (NOT within every bound: the least violation)') + '. Produced by '
                f"`{document['command']}`.\n\nSearch space: {_space_text(setup['space'])}."
                '\n\n')
        return head + '\n'.join(lines) + '\n'
    return render


def fault_table(root):
    """Return the scenario table of docs/faults/table.md (written by fault_scenarios)."""
    with open(os.path.join(root, 'docs/faults/table.md'), encoding='utf-8') as stream:
        lines = stream.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith('|')),
               len(lines))
    return '\n'.join(lines[start:end]) + '\n'


def torque_bound_table(root):
    """Return the witness table of docs/tuning_torque_bound (campaigns.torque_bound)."""
    from cnf_fuzzy_ros.campaigns.torque_bound import report_markdown
    lines = report_markdown(_load_json(root, TORQUE_BOUND_JSON)).splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    return '\n'.join(line for line in lines[start:] if line) + '\n'


#: The committed sweep of campaigns.torque_bound (regenerate_docs.regenerate_torque_bound).
TORQUE_BOUND_JSON = 'docs/tuning_torque_bound/witness.json'


def _get(document, *keys):
    for key in keys:
        if not isinstance(document, dict) or key not in document:
            return None
        document = document[key]
    return document


def _fmt(value, unit='', digits=4):
    if value is None:
        return 'not measured'
    if isinstance(value, float):
        value = f'{value:.{digits}g}'
    return f'{value}{unit}'


def _percent(value):
    return 'not measured' if value is None else f'{100.0 * value:.2f} %'


def benchmark_table(root):
    """
    Render the performance table from the stored benchmark record.

    The 6-DOF UR5e rows appear once the record has any UR5e measurement (a record from
    before them renders as it did); a UR5e value the record lacks is '-'.
    """
    record = _load_json(root, 'docs/benchmarks/record.json')
    ros = record.get('ros', {})
    ur5e = {**{k: v for k, v in record.get('summary', {}).items() if k.startswith('ur5e_')},
            **{k: v for k, v in ros.get('summary', {}).items() if k.startswith('ur5e_')}}

    def ur5e_cell(key, unit):
        value = ur5e.get(key)
        return '-' if value is None else _fmt(value, unit)
    run_s = ur5e.get('ur5e_run_duration_s')
    run_s = 20 if run_s is None else run_s
    ur5e_offline = [
        ('6-DOF UR5e controller step, worst of the four x both fuzzy structures (median)',
         '<= 40 us', ur5e_cell('ur5e_controller_step_us_median', ' us')),
        (f'6-DOF UR5e {run_s:g} s / 1 kHz offline run, worst: real-time factor (median)',
         '>= 20 x', ur5e_cell('ur5e_run_real_time_factor', ' x')),
    ] if ur5e else []
    ur5e_dds = [
        ('6-DOF UR5e lockstep over DDS, plant + trajectory + controller', '>= 1000 steps/s',
         ur5e_cell('ur5e_lockstep_steps_per_s', ' steps/s')),
    ] if ur5e else []
    rows = [
        ('controller step, worst of the four (median)', '<= 10 us',
         _fmt(_get(record, 'summary', 'controller_step_us_median'), ' us')),
        ('one 20 s / 1 kHz offline run, worst of the four (median)', '<= 0.2 s',
         _fmt(_get(record, 'summary', 'paper_run_wall_s_median'), ' s')),
        *ur5e_offline,
        *ros_rows(ros, ur5e_dds),
        ('a 20 s / 1 kHz bag read into metrics (best of 3)', '<= 2 s',
         _fmt(_get(record, 'bags', 'analysis', 'bag_to_metrics_s'), ' s')),
        ('the same with the report and figures', '',
         _fmt(_get(record, 'bags', 'analysis', 'bag_to_report_s'), ' s')),
        ('recorder at 1 kHz on the six default topics: messages lost', 'none',
         _fmt(_get(record, 'bags', 'recorder', 'total_drops'))),
        ('recorder at 1 kHz on the six default topics: CPU, cores (start-up included)', '',
         _fmt(_get(record, 'bags', 'recorder', 'recorder_cpu_fraction'))),
    ]
    machine = record.get('machine', {})
    lines = ['| measurement | target | measured |', '|---|---|---|']
    lines += [f'| {name} | {target} | {value} |' for name, target, value in rows]
    repeats = ros.get('repeats')
    how = (f'DDS rows: medians of {repeats} rounds, the floor measured in each round; '
           'other rows: medians within one run.' if repeats else
           'One run, medians within it.')
    lines += ['', f'{how} Record: `docs/benchmarks/record.json`, '
              f"{machine.get('date', 'undated')}, commit {machine.get('git_commit', '?')}, "
              f"{machine.get('cpus', '?')} CPUs ({machine.get('platform', 'unknown platform')}, "
              f"Python {machine.get('python', '?')}), load average "
              f"{machine.get('load_average_start', '?')} at the start and "
              f"{machine.get('load_average_end', '?')} at the end."]
    return '\n'.join(lines) + '\n'


def ros_rows(ros, ur5e_dds=()):
    """
    Return the DDS rows of the performance table: issue 11's set (ros_bench.run).

    A record from before issue 11 lacks these keys: its cells read 'not measured'.
    ``ur5e_dds`` (rows) follow the three-node lockstep row.  SCHED_FIFO appears only
    for a record made with --ros-extended.
    """
    # before issue 11 the keys meant other runs (the bringup without a bag, say)
    summary = ros.get('summary', {}) if 'repeats' in ros else {}
    on_time = summary.get('realtime_on_time_fraction')
    latency = summary.get('realtime_state_to_command_ms')
    bound = summary.get('realtime_late_fraction_bound')

    def flag(key):
        value = summary.get(key)
        return 'not measured' if value is None else ('yes' if value else 'no')

    def over_period(value):   # a p99 among the late commands: over one period
        return '> 1' if value is None and on_time is not None else _fmt(value)
    fifo = _get(ros, 'extended', 'realtime_sched_fifo', 'on_time_fraction')
    return [
        ('lockstep over DDS, plant + trajectory + controller (three nodes)',
         '>= 3000 steps/s', _fmt(summary.get('lockstep_steps_per_s'), ' steps/s')),
        *ur5e_dds,
        ('lockstep, the plant-controller pair alone (reference sent once)', '',
         _fmt(summary.get('pair_lockstep_steps_per_s'), ' steps/s')),
        ('bringup in lockstep with the recorder (and its monitor)', '>= 2000 steps/s',
         _fmt(summary.get('bringup_lockstep_steps_per_s'), ' steps/s')),
        ('the same without recording', '',
         _fmt(summary.get('bringup_no_bag_lockstep_steps_per_s'), ' steps/s')),
        ('realtime 1 kHz, 60 s, trajectory + controller + recorder: commands late',
         '<= max(0.1 %, 2 x floor)' + ('' if bound is None else f' = {_percent(bound)}'),
         _percent(None if on_time is None else 1.0 - on_time)),
        ('realtime state -> command p50 / p99 (every period)', 'p99 <= 1 ms',
         f"{over_period(latency.get('p50'))} / {over_period(latency.get('p99'))} ms"
         if latency else 'not measured'),
        *([('the same with SCHED_FIFO 50: commands on time', '', _percent(fifo))]
          if fifo is not None else []),
        ('realtime 1 kHz, the pair alone: commands on time', '',
         _percent(summary.get('pair_realtime_on_time_fraction'))),
        ('floor: bare rclpy ping-pong, round trips over 1 ms', '',
         _percent(summary.get('floor_round_trips_over_1ms_fraction'))),
        ('bags of the realtime runs: every topic complete at its rate', 'yes',
         flag('realtime_bags_complete')),
        ('bags of the bringup runs: complete', 'yes', flag('bringup_bags_complete')),
    ]


def set_point_design_table(path):
    """Render the set-point design table of a cnf_fuzzy_design JSON (control/cnf_design.py)."""
    def render(root):
        from cnf_fuzzy_ros.control.cnf_design import design_table
        return design_table(_load_json(root, path))
    return render


def step_study_verdicts(paths):
    """Render the step study's verdict table of each arm's steps.json, arm after arm."""
    def render(root):
        from cnf_fuzzy_ros.campaigns.step_response import claims_markdown
        return claims_markdown([row for path in paths
                                for row in _load_json(root, path)['claims']])
    return render


def step_study_runs(paths, multiples=(1.0,)):
    """Render each arm's step measurements at ``multiples`` x r_max, one table per arm."""
    def render(root):
        from cnf_fuzzy_ros.campaigns.step_response import runs_markdown
        parts = []
        for path in paths:
            document = _load_json(root, path)
            parts.append(f"**{document['arm']}** ({', '.join(document['joints'])}; each cell "
                         'spans the joints):\n\n' + runs_markdown(document, multiples))
        return '\n'.join(parts)
    return render


def step_study_guarantee(paths):
    """Render, per arm and variant, how the joint-steps inside the guarantee ended."""
    def render(root):
        lines = ['| arm | variant | joint-steps inside | left the ellipsoid | missed the target '
                 '| sat_h active | outside the guarantee |', '|---|---|---|---|---|---|---|']
        for path in paths:
            document = _load_json(root, path)
            for key, row in document['guarantee_checks'].items():
                lines.append(f"| {document['arm']} | {key} | {row['inside_steps']} | "
                             f"{row['left_ellipsoid']} | {row['missed_target']} | "
                             f"{row['sat_h_active']} | {row['outside_steps']} |")
        return '\n'.join(lines) + '\n'
    return render


STEP_STUDY_JSON = ('docs/step_study/paper/steps.json', 'docs/step_study/ur5e/steps.json')


def montecarlo_table(path):
    """Render a cnf_fuzzy_montecarlo campaign JSON: what ran, then RMS p50 / p95 / max."""
    def render(root):
        from cnf_fuzzy_ros.report.montecarlo_report import campaign_caption, robustness_markdown
        document = _load_json(root, path)
        return campaign_caption(document) + '\n' + robustness_markdown(document)
    return render


def campaign_throughput_table(root):
    """Render the batch simulator's throughput from docs/benchmarks/campaign_throughput.json."""
    record = _load_json(root, 'docs/benchmarks/campaign_throughput.json')
    batch, single, machine = record['batch'], record['single'], record['machine']
    targets = record['targets']
    runs = batch['runs']
    rows = [
        (f'{runs} runs through run_batch', f"<= {targets['batch_wall_s']:g} s",
         f"{batch['wall_s']:.1f} s", f"{batch['cpu_s']:.1f} s"),
        (f"{runs} single runs through simulate ({single['runs_timed']} timed, scaled)", '',
         f"{single['scaled_wall_s']:.0f} s", f"{single['scaled_cpu_s']:.0f} s"),
        ('throughput, batch / single', f">= {targets['speedup']:g} x",
         f"{record['speedup_wall']:.0f} x", f"{record['speedup_cpu']:.0f} x"),
    ]
    lines = ['| measurement | target | wall time | CPU time |', '|---|---|---|---|']
    lines += [f'| {name} | {target} | {wall} | {cpu} |' for name, target, wall, cpu in rows]
    lines += ['', f"{record['what']}; {batch['diverged']} diverged; sampled single runs equal "
              f"to their batch entries: {record['sampled_runs_equal_to_simulate']}. Record: "
              f"`docs/benchmarks/campaign_throughput.json`, {machine.get('date', 'undated')}, "
              f"commit {machine.get('git_commit', '?')}, {machine.get('cpus', '?')} CPUs, "
              f"load average {machine.get('load_average_start', '?')} at the start and "
              f"{machine.get('load_average_end', '?')} at the end."]
    return '\n'.join(lines) + '\n'


def _recorder_rows(run, label):
    if not run:
        return []
    published = sum(run.get('published', {}).values())
    topics = len(run.get('published', {}))
    what = (f"{label}, {topics} topics at {run['rate_hz']:g} Hz for {run['duration_s']:g} s "
            f"({run['storage']})")
    return [(f'{what}: messages lost', f"{run['total_drops']} of {published}", 'none'),
            (f'{what}: recorder CPU (start-up included)',
             f"{run['recorder_cpu_s']:g} s, {run['recorder_cpu_fraction']:g} of a core", ''),
            (f'{what}: bag size', f"{run['bag_bytes'] / 1e6:.1f} MB", '')]


def bag_measurement_table(root):
    """Render docs/bags.md's measurements from the benchmark record's ``bags`` entry."""
    record = _load_json(root, 'docs/benchmarks/record.json')
    bags = record.get('bags', {})
    analysis = bags.get('analysis', {})
    rows = []
    if analysis:
        runs = analysis.get('bag_to_metrics_runs_s') or [analysis['bag_to_metrics_s']]
        what = (f"{analysis['bag_duration_s']:g} s / 1 kHz bag ({analysis['messages']} "
                f"messages, {analysis['storage']}, {analysis['bag_bytes'] / 1e6:.1f} MB)")
        target = analysis['target_s']
        rows += [(f'{what} read into metrics', f'{min(runs):g}-{max(runs):g} s '
                  f'({len(runs)} runs)', f'<= {target:g} s'),
                 ('the same plus the figures, series and report.md (whole CLI, in-process)',
                  f"{analysis['bag_to_report_s']:g} s", ''),
                 ("metrics from that bag against the offline simulator's",
                  f"largest relative difference {analysis['metrics_max_rel_diff_offline']:g}",
                  '')]
    rows += _recorder_rows(bags.get('recorder'), 'recorder')
    rows += _recorder_rows(bags.get('recorder_burst'), 'recorder, burst')
    machine = record.get('machine', {})
    lines = ['| measurement | result | target |', '|---|---|---|']
    lines += [f'| {name} | {value} | {target} |' for name, value, target in rows]
    lines += ['', 'Record: `docs/benchmarks/record.json` (`cnf_fuzzy_bench --ros --bags`), '
              f"{machine.get('date', 'undated')}, commit {machine.get('git_commit', '?')}, "
              f"{machine.get('cpus', '?')} CPUs, load average "
              f"{machine.get('load_average_start', '?')} at the start."]
    return '\n'.join(lines) + '\n'


#: name -> renderer(root); the order is the README's.
BLOCKS = {
    'offline_paper_metrics': offline_metrics('docs/offline_paper/metrics.json'),
    'offline_paper_claims': offline_claims('docs/offline_paper/metrics.json'),
    'offline_tuned_metrics': offline_metrics('docs/offline_tuned/metrics.json'),
    'offline_paper_structures': arm_structures_table({
        'paper': 'docs/offline_paper/metrics.json',
        'per_joint': 'docs/offline_paper_per_joint/metrics.json'}),
    'offline_ur5e': arm_structures_table({
        'paper': 'docs/offline_ur5e/metrics.json',
        'per_joint': 'docs/offline_ur5e_per_joint/metrics.json'}),
    'faults': fault_table,
    'cnf_design_paper': set_point_design_table('docs/cnf_design/paper.json'),
    'step_study_guarantee': step_study_guarantee(STEP_STUDY_JSON),
    'step_study_verdicts': step_study_verdicts(STEP_STUDY_JSON),
    'step_study_runs': step_study_runs(STEP_STUDY_JSON),
    'campaign_throughput': campaign_throughput_table,
    'tuning': tuning_table('docs/tuning/results.json', 'docs/offline_paper/metrics.json',
                           'paper'),
    'tuning_ur5e': tuning_table('docs/tuning_ur5e/results.json',
                                'docs/offline_ur5e/metrics.json', 'any-arm defaults'),
    'tuning_torque_limit': tuning_table('docs/tuning_torque_limit/results.json',
                                        'docs/offline_paper/metrics.json', 'paper',
                                        targets=TUNER_TARGET),
    'torque_bound': torque_bound_table,
    'montecarlo_paper': montecarlo_table('docs/montecarlo/montecarlo.json'),
    'montecarlo_ur5e': montecarlo_table('docs/montecarlo_ur5e/montecarlo.json'),
    'montecarlo_torque_limit': montecarlo_table(
        'docs/tuning_torque_limit/montecarlo/montecarlo.json'),
    'benchmarks': benchmark_table,
}


#: Generated blocks of other documents: path under the root -> {name: renderer(root)}.
DOC_BLOCKS = {
    'docs/bags.md': {'bag_measurements': bag_measurement_table},
    'docs/real_robot.md': {'faults': fault_table},
}


def blocks_in(text):
    """Return {name: body} of the generated blocks in a README text."""
    return {m.group('name'): m.group('body') for m in _BLOCK.finditer(text)}


def render_blocks(root, names=None, blocks=None):
    """Return {name: body} rendered from the committed result files under ``root``."""
    blocks = BLOCKS if blocks is None else blocks
    return {name: blocks[name](root) for name in (names or blocks)}


def replace_blocks(text, bodies):
    """Return ``text`` with each named block's body replaced; unknown names raise KeyError."""
    missing = set(bodies) - set(blocks_in(text))
    if missing:
        raise KeyError('README has no generated block ' + ', '.join(sorted(missing)))

    def sub(match):
        name = match.group('name')
        if name not in bodies:
            return match.group(0)
        return match.group(1) + bodies[name] + match.group(4)
    return _BLOCK.sub(sub, text)
