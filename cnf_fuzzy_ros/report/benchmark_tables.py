"""
The benchmark tables of the docs pages, each rendered from a stored benchmark record.

The performance table (docs/benchmarks/record.json, cnf_fuzzy_bench), its DDS rows, the
batch simulator's throughput (docs/benchmarks/campaign_throughput.json), the bag
measurements of docs/bags.md and the MuJoCo plant's speed (docs/benchmarks/mujoco.json,
benchmarks/mujoco_bench.py); each is a renderer ``render(root) -> str`` of
report.generated_docs.
"""

from cnf_fuzzy_ros.report.result_tables import load_json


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
    record = load_json(root, 'docs/benchmarks/record.json')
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


def campaign_throughput_table(root):
    """Render the batch simulator's throughput from docs/benchmarks/campaign_throughput.json."""
    record = load_json(root, 'docs/benchmarks/campaign_throughput.json')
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
    rows += _campaign_scale_rows(record.get('campaign_scale'))
    lines = ['| measurement | target | wall time | CPU time |', '|---|---|---|---|']
    lines += [f'| {name} | {target} | {wall} | {cpu} |' for name, target, wall, cpu in rows]
    lines += ['', f"{record['what']}; {batch['diverged']} diverged; sampled single runs equal "
              f"to their batch entries: {record['sampled_runs_equal_to_simulate']}. Record: "
              f"`docs/benchmarks/campaign_throughput.json`, {machine.get('date', 'undated')}, "
              f"commit {machine.get('git_commit', '?')}, {machine.get('cpus', '?')} CPUs, "
              f"load average {machine.get('load_average_start', '?')} at the start and "
              f"{machine.get('load_average_end', '?')} at the end."]
    verdict = _campaign_verdict(record.get('campaign_scale'))
    lines += ['', verdict] if verdict else []
    return '\n'.join(lines) + '\n'


def _campaign_verdict(scale):
    """Return the sentence on the whole-campaign targets (the record's ``met``), or ''."""
    parts = [f"the {label} campaign {'met' if scale['met'][arm] else 'did not meet'} its "
             f"target ({scale[arm]['wall_s']:.1f} s for {scale[arm]['runs']} runs, target "
             f"{scale['targets'][arm]['wall_s']:g} s for {scale['targets'][arm]['runs']})"
             for arm, label in (('paper', 'paper-arm'), ('ur5e', 'UR5e'))
             if (scale or {}).get('met', {}).get(arm) is not None and scale.get(arm)]
    return ("Whole-campaign targets (the record's `campaign_scale.met`): "
            + '; '.join(parts) + '.') if parts else ''


def _campaign_scale_rows(scale):
    """Return the rows of the record's whole campaigns (campaign_bench.scale_runs)."""
    if not scale:
        return []
    rows = []
    floor = scale.get('paper_floor')
    if floor and scale.get('paper'):
        calls = ', '.join(f'{count} {name}' for name, count in
                          floor['libm_calls_per_tick'].items())
        per_run = floor['libm_cpu_s_per_run'] + floor['noise_cpu_s_per_run']
        rows.append((f"floor of the paper-arm campaign: a run's libm calls ({calls} a tick) "
                     f"and its noise draw, for {scale['paper']['runs']} runs on "
                     f"{floor['cores']} cores", '', f"{floor['wall_s_for_runs']:.1f} s",
                     f'{1e3 * per_run:.2f} ms a run'))
    for arm, label in (('paper', 'paper-arm'), ('paper_in_process', 'paper-arm'),
                       ('ur5e', 'UR5e')):
        block, target = scale.get(arm), scale['targets'][arm.split('_')[0]]
        if not block:
            continue
        where = ('in this process' if block['processes'] == 1 else
                 f"in {block['processes']} local processes")
        cpu = block['cpu_s'] + block.get('children_cpu_s', 0.0)
        judged, wall = f"<= {target['wall_s']:g} s for {target['runs']} runs", ''
        if arm not in scale['targets']:      # the comparison: its time scaled to the target
            judged = 'compared, in this process'
            wall = (f" ({block['wall_s'] * target['runs'] / block['runs']:.0f} s scaled to "
                    f"{target['runs']} runs)")
        rows.append((f"campaign of {block['runs']} {label} runs of {block['duration_s']:g} s "
                     f"({where}, {block['diverged']} diverged)", judged,
                     f"{block['wall_s']:.1f} s{wall}", f'{cpu:.1f} s'))
        points = ' / '.join(f'{mb:.0f} MB at {runs}' for runs, mb in
                            block['rss_mb_at_runs'].items())
        rows.append((f'{label} campaign ({where}): resident memory as the runs pass (peak)',
                     'flat', f"{points} (peak {block['peak_rss_mb']:.0f} MB)", ''))
        if block.get('pool_rss_mb_at_runs'):
            points = ' / '.join(f'{mb:.0f} MB at {runs}' for runs, mb in
                                block['pool_rss_mb_at_runs'].items())
            rows.append((f"{label} campaign: the pool processes' resident memory, summed "
                         '(largest peak of one)', 'flat',
                         f"{points} (peak {block['pool_peak_rss_mb']:.0f} MB)", ''))
    return rows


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
    record = load_json(root, 'docs/benchmarks/record.json')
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


def mujoco_speed_table(root):
    """Render docs/mujoco.md's speed table from docs/benchmarks/mujoco.json (mujoco_bench)."""
    record = load_json(root, 'docs/benchmarks/mujoco.json')
    step, offline = record['plant_step_us'], record['offline_ur5e']
    lockstep, targets = record.get('lockstep_ur5e', {}), record['targets']
    met = record['summary']['met']

    def us(engine, label):
        entry = _get(step, engine, label)
        return '-' if entry is None else (f"{entry['us_median']:.3f} "
                                          f"({min(entry['us_rounds']):.3f}-"
                                          f"{max(entry['us_rounds']):.3f})")

    def verdict(name, goal):
        return f"{goal} ({'met' if met.get(name) else 'not met'})" if name in met else goal
    rows = [
        ('plant step on the UR5e, with the any-arm F [µs]', us('mujoco', 'with_f'),
         us('rk4', 'with_f'),
         verdict('mujoco_plant_step_us', f"≤ {targets['mujoco_plant_step_us']:g}")),
        ('plant step on the UR5e, without F [µs]', us('mujoco', 'without_f'),
         us('rk4', 'without_f'), ''),
        ("MuJoCo's own `mj_step` on the same model, no F [µs]", us('mujoco', 'mj_step_alone'),
         '', 'the floor'),
        ('offline UR5e 20 s, real-time factor', f"{offline['mujoco']['real_time_factor']:g}",
         f"{offline['rk4']['real_time_factor']:g}",
         verdict('mujoco_offline_real_time_factor',
                 f"≥ {targets['mujoco_offline_real_time_factor']:g}")),
    ]
    if lockstep:
        rows.append(('lockstep UR5e over DDS [steps/s]',
                     f"{lockstep['mujoco']['steps_per_s']:g}",
                     f"{lockstep['rk4']['steps_per_s']:g}",
                     verdict('mujoco_lockstep_steps_per_s',
                             f"≥ {targets['mujoco_lockstep_steps_per_s']:g}")))
    machine = record['machine']
    lines = ['| measurement (median, range of the rounds) | MuJoCo | rk4 plant | goal |',
             '|---|---|---|---|']
    lines += [f'| {name} | {a} | {b} | {goal} |' for name, a, b, goal in rows]
    lines += ['', f"Record: `docs/benchmarks/mujoco.json` (`{record['command']}`), "
              f"{machine.get('date', 'undated')}, commit {machine.get('git_commit', '?')}, "
              f"{machine.get('processor', '?')}, {machine.get('cpus', '?')} CPUs, load "
              f"average {machine.get('load_average_start', '?')} at the start and "
              f"{machine.get('load_average_end', '?')} at the end."]
    return '\n'.join(lines) + '\n'


def sim_speed_table(root):
    """Render issue 22's speed table from docs/benchmarks/sim_speed.json (benchmarks/sim_speed)."""
    record = load_json(root, 'docs/benchmarks/sim_speed.json')
    block, machine = record['sim_speed'], record['provenance']['machine']
    summary, targets, met = block['summary'], block['targets'], block['summary']['met']

    def verdict(name, sign):
        return f"{sign} {targets[name]:g} ({'met' if met.get(name) else 'not met'})"
    floor = block['start_floor']
    rows = [
        (f"`cnf_fuzzy_sim` cnf_af2 {block['duration_s']:g} s run, whole process: real-time "
         'factor', f"{summary['sim_real_time_factor']:g}",
         verdict('sim_real_time_factor', '≥')),
        ('the same, over the naive numpy loop of the same run', f"{summary['sim_over_naive']:g}",
         verdict('sim_over_naive', '≥')),
        ("the ROS controller's step (slowest of the four controllers) [µs]",
         f"{summary['controller_step_us_median']:g}",
         verdict('controller_step_us_median', '≤')),
        ('`cnf_fuzzy_sim --json` start, warm [s]', f"{summary['start_warm_s_median']:g}",
         verdict('start_warm_s_median', '≤')),
        ('the same, cold (a fresh Numba cache) [s]', f"{summary['start_cold_s']:g}", ''),
        ('floor: the interpreter alone [s]', f"{floor['interpreter']['wall_s_median']:g}", ''),
        ('floor: `import numpy` [s]', f"{floor['import_numpy']['wall_s_median']:g}", ''),
        ('floor: `import numba` [s]', f"{floor['import_numba']['wall_s_median']:g}", ''),
        ('floor: a one-line cached `@njit` called once [s]',
         f"{floor['cached_njit_call']['wall_s_median']:g}", 'the floor of a Numba start'),
    ]
    lines = ['| measurement | median | target |', '|---|---|---|']
    lines += [f'| {name} | {value} | {target} |' for name, value, target in rows]
    lines += ['', f"Medians of {block['rounds']} rounds. "
              'Record: `docs/benchmarks/sim_speed.json`, '
              f"{machine.get('date', '?')}, commit {machine.get('git_commit', '?')}, "
              f"{machine.get('processor', '?')}, {machine.get('cpus', '?')} CPUs, load average "
              f"{machine.get('load_average_start', '?')} at the start and "
              f"{machine.get('load_average_end', '?')} at the end."]
    return '\n'.join(lines) + '\n'
