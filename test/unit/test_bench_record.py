"""
``cnf_fuzzy_bench --out``: the stored record names the machine, the date and the code.

It also measures the 6-DOF UR5e beside the paper arm and judges issue 9's targets, and
the README's benchmark table shows the UR5e rows only for a record that has them.
"""

from datetime import datetime, timedelta, timezone
import json
import os
from pathlib import Path
import subprocess
import sys

from cnf_fuzzy_ros.report.generated_docs import benchmark_table
import pytest

REPO = Path(__file__).resolve().parents[2]
BENCH = [sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bench']
#: The UR5e's actuated joints, in URDF order (read from config/robots/ur5e.urdf by hand).
UR5E_JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint']
#: Issue 9's benchmark targets, written out here: (summary key, bound, True for >=).
TARGETS = [('controller_step_us_median', 10.0, False), ('paper_run_wall_s_median', 0.2, False),
           ('ur5e_controller_step_us_median', 40.0, False),
           ('ur5e_run_real_time_factor', 20.0, True)]


@pytest.fixture(scope='module')
def quick_run(tmp_path_factory):
    """Run ``cnf_fuzzy_bench --quick --out`` once: (start time, process, record path)."""
    path = tmp_path_factory.mktemp('bench') / 'bench.json'
    started = datetime.now(timezone.utc)
    proc = subprocess.run(BENCH + ['--quick', '--out', str(path)], capture_output=True,
                          text=True, timeout=300)
    return started, proc, path


def test_the_record_has_a_machine_block_and_equals_what_is_printed(quick_run):
    started, proc, path = quick_run
    assert proc.returncode == 0, proc.stderr
    record = json.loads(path.read_text())
    assert record == json.loads(proc.stdout)
    machine = record['machine']
    assert machine['cpus'] == os.cpu_count()
    assert len(machine['load_average_start']) == len(machine['load_average_end']) == 3
    when = datetime.fromisoformat(machine['date'])
    assert started - timedelta(seconds=2) <= when <= datetime.now(timezone.utc)
    head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=REPO, capture_output=True,
                          text=True).stdout.strip()
    assert machine['git_commit'].split('+')[0] == head
    assert machine['python'] == '.'.join(str(v) for v in sys.version_info[:3])
    assert record['summary']['controller_step_us_median'] > 0


def test_the_quick_record_measures_the_ur5e_under_both_structures_and_judges_targets(quick_run):
    _, proc, _ = quick_run
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    ur5e, summary = record['ur5e'], record['summary']
    assert ur5e['joints'] == UR5E_JOINTS and ur5e['run_duration_s'] == 2.0
    controllers = {'cnf', 'af', 'cnf_af1', 'cnf_af2'}
    for block in ('controller_step', 'run'):
        assert set(ur5e[block]) == {'paper', 'per_joint'}
        assert all(set(per) == controllers for per in ur5e[block].values())
    # a 2 s run of every controller on the UR5e tracks (none diverges)
    assert {r['status'] for per in ur5e['run'].values() for r in per.values()} == {'ok'}
    steps = [s['fast_us_median'] for per in ur5e['controller_step'].values()
             for s in per.values()]
    factors = [2.0 / r['wall_s_median'] for per in ur5e['run'].values() for r in per.values()]
    assert summary['ur5e_controller_step_us_median'] == max(steps) > 0
    assert abs(summary['ur5e_run_real_time_factor'] - min(factors)) <= 0.05 + 0.01 * min(factors)
    assert record['targets'] == {key: bound for key, bound, _ in TARGETS}
    assert summary['met'] == {key: summary[key] >= bound if at_least else summary[key] <= bound
                              for key, bound, at_least in TARGETS}


def _table(tmp_path, record):
    (tmp_path / 'docs' / 'benchmarks').mkdir(parents=True, exist_ok=True)
    (tmp_path / 'docs' / 'benchmarks' / 'record.json').write_text(json.dumps(record))
    return benchmark_table(str(tmp_path))


def test_the_table_adds_ur5e_rows_only_for_a_record_that_has_them(tmp_path):
    stored = json.loads((REPO / 'docs' / 'benchmarks' / 'record.json').read_text())
    old = json.loads(json.dumps(stored))
    for summary in (old.get('summary', {}), old.get('ros', {}).get('summary', {})):
        for key in [k for k in summary if k.startswith('ur5e_')]:
            del summary[key]
    old_table = _table(tmp_path, old)
    assert 'UR5e' not in old_table and '| - |' not in old_table
    new = json.loads(json.dumps(old))
    new['summary'].update(ur5e_controller_step_us_median=31.25, ur5e_run_real_time_factor=22.5,
                          ur5e_run_duration_s=20.0)
    new_lines = _table(tmp_path, new).splitlines()
    # the old rows stay, in their order; the UR5e's come after the paper arm's
    assert [line for line in new_lines if 'UR5e' not in line] == old_table.splitlines()
    ur5e_rows = [line for line in new_lines if 'UR5e' in line]
    assert ur5e_rows == [
        '| 6-DOF UR5e controller step, worst of the four x both fuzzy structures (median) '
        '| <= 40 us | 31.25 us |',
        '| 6-DOF UR5e 20 s / 1 kHz offline run, worst: real-time factor (median) '
        '| >= 20 x | 22.5 x |',
        '| 6-DOF UR5e lockstep over DDS, plant + trajectory + controller '
        '| >= 1000 steps/s | - |']
    assert new_lines.index(ur5e_rows[0]) == 4 and new_lines.index(ur5e_rows[2]) == 7


def test_an_unwritable_out_is_refused_before_any_measurement(tmp_path):
    for bad, words in ((tmp_path / 'missing' / 'bench.json', 'does not exist'),
                       (tmp_path, 'is a directory')):
        proc = subprocess.run(BENCH + ['--out', str(bad)], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith('cnf_fuzzy_bench: --out ') and words in proc.stderr
        assert 'Traceback' not in proc.stderr and proc.stdout == ''


def _issue11_ros(**summary):
    """Return a ``ros`` block of issue 11's shape (ros_bench.run) with these summary values."""
    return {'repeats': 3, 'summary': summary}


def test_a_record_from_before_issue_11_renders_its_dds_rows_as_not_measured(tmp_path):
    stored = json.loads((REPO / 'docs' / 'benchmarks' / 'record.json').read_text())
    stored.get('ros', {}).pop('repeats', None)
    rows = [line for line in _table(tmp_path, stored).splitlines()
            if line.startswith('| ') and ('DDS' in line or 'realtime' in line
                                          or 'bringup' in line or 'floor' in line)]
    assert rows and all(line.endswith('| not measured |') for line in rows
                        if 'UR5e' not in line)


def test_issue_11_rows_show_the_summary_medians_and_the_floor_bound(tmp_path):
    record = {'ros': _issue11_ros(
        lockstep_steps_per_s=3120.0, pair_lockstep_steps_per_s=3400.0,
        bringup_lockstep_steps_per_s=2100.0, bringup_no_bag_lockstep_steps_per_s=2050.0,
        realtime_on_time_fraction=0.9985, realtime_state_to_command_ms={'p50': 0.31, 'p99': None},
        pair_realtime_on_time_fraction=0.9991, floor_round_trips_over_1ms_fraction=0.0008,
        realtime_late_fraction_bound=0.0016, realtime_bags_complete=True,
        bringup_bags_complete=False)}
    table = _table(tmp_path, record)
    expected = [
        '| lockstep over DDS, plant + trajectory + controller (three nodes) '
        '| >= 3000 steps/s | 3120 steps/s |',
        '| lockstep, the plant-controller pair alone (reference sent once) |  | 3400 steps/s |',
        '| bringup in lockstep with the recorder (and its monitor) | >= 2000 steps/s '
        '| 2100 steps/s |',
        '| the same without recording |  | 2050 steps/s |',
        # late = 1 - 0.9985; the bound is max(0.1 %, 2 x 0.08 %)
        '| realtime 1 kHz, 60 s, trajectory + controller + recorder: commands late '
        '| <= max(0.1 %, 2 x floor) = 0.16 % | 0.15 % |',
        # a p99 that falls among commands later than one period
        '| realtime state -> command p50 / p99 (every period) | p99 <= 1 ms | 0.31 / > 1 ms |',
        '| realtime 1 kHz, the pair alone: commands on time |  | 99.91 % |',
        '| floor: bare rclpy ping-pong, round trips over 1 ms |  | 0.08 % |',
        '| bags of the realtime runs: every topic complete at its rate | yes | yes |',
        '| bags of the bringup runs: complete | yes | no |']
    lines = table.splitlines()
    assert [line for line in lines if line in expected] == expected
    assert 'SCHED_FIFO' not in table and 'medians of 3 rounds' in table
    record['ros']['extended'] = {'realtime_sched_fifo': {'on_time_fraction': 0.995}}
    assert '| the same with SCHED_FIFO 50: commands on time |  | 99.50 % |' in _table(
        tmp_path, record).splitlines()


def test_ros_bench_percentiles_count_late_commands_above_every_value():
    from cnf_fuzzy_ros.orchestration.plant_probe import percentiles
    values = [i * 1e-5 for i in range(1, 99)]   # 98 on time, 0.01 .. 0.98 ms
    # the 99th and 100th of 100 periods came late: p50 in the values, p99 among the late
    got = percentiles(values, points=(50, 99), over=2)
    assert got['p50'] == pytest.approx(sorted(values)[50] * 1e3) and got['p99'] is None
    assert percentiles(values, points=(99,))['p99'] == pytest.approx(0.97)
    assert percentiles([], over=3)['p50'] is None


def test_ros_bench_judges_issue_11_targets_with_the_floor_rule():
    from cnf_fuzzy_ros.benchmarks.ros_bench import late_bound, medians, targets_met
    assert late_bound(None) == 0.001 and late_bound(0.0004) == 0.001
    assert late_bound(0.0009) == pytest.approx(0.0018)
    summary = {'lockstep_steps_per_s': 3000.0, 'bringup_lockstep_steps_per_s': 1999.0,
               'realtime_on_time_fraction': 0.9983,
               'realtime_state_to_command_ms': {'p50': 0.3, 'p99': 0.95},
               'realtime_late_fraction_bound': late_bound(0.0009),
               'ur5e_lockstep_steps_per_s': None}
    assert targets_met(summary) == {
        'lockstep_steps_per_s': True, 'bringup_lockstep_steps_per_s': False,
        'realtime_late_fraction': True,   # 0.17 % late against 0.18 %
        'realtime_state_to_command_p99_ms': True, 'ur5e_lockstep_steps_per_s': None}
    summary['realtime_state_to_command_ms']['p99'] = None   # among the late commands
    summary['realtime_late_fraction_bound'] = late_bound(0.0)
    met = targets_met(summary)
    assert not met['realtime_state_to_command_p99_ms'] and not met['realtime_late_fraction']
    rounds = [{'lockstep': {'steps_per_s': v}} for v in (2900.0, 3100.0, 3050.0)]
    rounds.append({'lockstep': {'error': 'a peer exited'}})
    assert medians(rounds)['lockstep_steps_per_s'] == {
        'median': 3050.0, 'runs': [2900.0, 3100.0, 3050.0, None]}
