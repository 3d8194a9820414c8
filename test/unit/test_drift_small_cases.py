"""
Drift tests that rerun the code: each generated table's record, at a small size.

A Monte Carlo campaign, a tuner session or a benchmark takes minutes, so the README's
tables made from them (in docs/results_*.md) are not rerun whole.  Each has a *small case* instead
(report.small_cases.SMALL_CASES, written by ``python -m
cnf_fuzzy_ros.apps.regenerate_docs --small-cases`` beside its record): the same command
at a small size (a few runs, a few tuner trials with the same seed and space, a short
benchmark).  Here each small case is rerun from the code and compared with the committed
one by evaluation.result_tolerance.assert_matches: smooth runs to 1e-9, chattering runs per
quantity, strings, counts, statuses and verdicts exactly.  The exact-model torque witness
(campaigns.torque_bound) takes seconds: it is rerun whole against its committed record.

The benchmark records (campaign throughput, the performance table, the bag
measurements) are machine measurements: their timings cannot be compared.  There the
small case compares everything that is not a timing (run and message counts, diverged
runs, drops, bag sizes, statuses, the "equal to the single runs" flags, the record's
structure) and renders the docs table from the fresh small record with
report.generated_docs' renderer: its rows (measurement names) and targets must be those
rendered from the committed small record.  The keys left out are
:data:`MACHINE_MEASUREMENTS`.

Not rerun here: the fault-injection table (docs/faults): realtime runs over DDS whose
numbers all depend on the machine's timing; test/ros/test_faults.py runs the scenarios
and checks their verdicts.
"""

import json
import os

from cnf_fuzzy_ros.apps import regenerate_docs
from cnf_fuzzy_ros.apps.regenerate_docs import SMALL_CASES
from cnf_fuzzy_ros.evaluation.result_tolerance import assert_matches, MACHINE_KEYS
from cnf_fuzzy_ros.report import generated_docs
from cnf_fuzzy_ros.report.generated_docs import BLOCKS, blocks_in, DOC_BLOCKS
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: Per small case, the keys (at any depth) whose values measure the machine, not the
#: code: never compared.  Besides result_tolerance.MACHINE_KEYS (wall_time_s):
#: ``machine`` (platform, date, commit, load averages), every wall and CPU time and what
#: is computed from them (rates, speed-ups, real-time factors, medians of step times),
#: the verdicts on timing targets (``met``), the publisher's late ticks, the recorder's
#: CPU and the size of a bag it recorded (its chunks close on a timer: the same messages
#: made 245803 and 246075 bytes in two runs).  A key that is a measurement in one place
#: and not in another is compared apart: :data:`COMPARED_APART`.
MACHINE_MEASUREMENTS = {
    'campaign_throughput': frozenset({
        'machine', 'wall_s', 'cpu_s', 'runs_per_s', 'scaled_wall_s', 'scaled_cpu_s',
        'speedup_wall', 'speedup_cpu', 'met', 'children_cpu_s', 'rss_mb_at_start',
        'rss_mb_at_runs', 'peak_rss_mb', 'pool_rss_mb_at_runs', 'pool_peak_rss_mb',
        'load_average_start', 'load_average_end', 'libm_cpu_s_per_run', 'noise_cpu_s_per_run',
        'wall_s_for_runs', 'warm_up_wall_s'}),
    'benchmarks': frozenset({
        'machine', 'fast_us_median', 'fast_us_runs', 'numpy_equations_us_median', 'speedup',
        'wall_s_median', 'wall_s_runs', 'cpu_s_median', 'real_time_factor', 'met',
        'targets', 'controller_step_us_median', 'paper_run_wall_s_median',
        'paper_run_cpu_s_median', 'ur5e_controller_step_us_median',
        'ur5e_numpy_equations_us_median', 'ur5e_run_wall_s_median', 'ur5e_run_cpu_s_median',
        'ur5e_run_real_time_factor'}),
    'bag_measurements': frozenset({
        'write_s', 'bag_to_metrics_s', 'bag_to_metrics_runs_s', 'bag_to_report_s',
        'publisher_late_ticks', 'recorder_cpu_s', 'recorder_cpu_fraction', 'bag_bytes'}),
}
#: Per small case, the paths of what is compared exactly although its key is in
#: MACHINE_MEASUREMENTS: the benchmark's targets (named as the summary's timings), the
#: size of the analysis bag (written from a simulated run, not recorded).
COMPARED_APART = {
    'benchmarks': [('targets',)],
    'bag_measurements': [('bags', 'analysis', 'bag_bytes')],
}
#: Blocks whose record is rerun whole by another test (test -> blocks).
RERUN_ELSEWHERE = {
    'test_generated_docs.test_committed_offline_report_equals_a_fresh_run': {
        'summary', 'offline_paper_metrics', 'offline_paper_claims', 'offline_tuned_metrics',
        'offline_paper_structures', 'offline_ur5e'},
    'test_step_response': {'cnf_design_paper', 'step_study_guarantee', 'step_study_verdicts',
                           'step_study_runs'},
    'test_the_torque_witness_reruns_whole_to_its_record (here)': {'torque_bound'},
    'test_generated_docs (rendered from the code, no record)': {'lifecycle_outputs'},
}
#: Blocks not rerun: block -> why.
NOT_RERUN = {'faults': 'realtime DDS runs; every number depends on the timing of the '
             'machine (test/ros/test_faults.py checks the verdicts)',
             'drive_study': 'a study of minutes over DDS (an excitation bag, its identification, '
             'twelve lockstep runs and a realtime one); test_drive_study_record renders the '
             'block from its record and recomputes every verdict from the numbers',
             'sim_speed': 'timings of the machine (benchmarks/sim_speed.py: whole processes, '
             'the naive loop, the start floor); test_one_kernel checks the equalities',
             'mujoco_speed': 'timings of the machine (benchmarks/mujoco_bench.py); '
             'test_mujoco_bench checks what it measures, test_mujoco_plant the oracle',
             'adaptation_sag': 'the adaptation study, minutes of UR5e runs on MuJoCo '
             '(apps/adaptation_study.py); test_harmless_adaptation reruns the must-show runs '
             '(cnf, the chosen cnf_af2, the paper law) and asserts the bound',
             'adaptation_wrong_model': 'the same study (friction, light_wrist); '
             'not rerun by a test (minutes); its command is in the record'}
#: Small cases that need rclpy and DDS.
ROS_CASES = {'bag_measurements'}
NON_TIMING = [name for name, case in SMALL_CASES.items() if not case.timing]
TIMING = [pytest.param(name, marks=[pytest.mark.ros] if name in ROS_CASES else [])
          for name, case in SMALL_CASES.items() if case.timing]


def _load(path):
    with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
        return json.load(stream)


def _at(document, path):
    for key in path:
        document = document[key]
    return document


def _ignored(name):
    return MACHINE_KEYS | MACHINE_MEASUREMENTS.get(name, frozenset())


def _rerun(name):
    """Rerun small case ``name``; check the command; return (committed, fresh) records."""
    committed = _load(SMALL_CASES[name].path)
    command, fresh, _ = regenerate_docs.run_small_case(name, ROOT)
    assert committed['command'] == command, (
        f'{name}: the small case was made by another command; run '
        f'{regenerate_docs.COMMAND} --small-cases {name}')
    return committed['record'], fresh


def _renderer(name):
    return BLOCKS.get(name) or next(blocks[name] for blocks in DOC_BLOCKS.values()
                                    if name in blocks)


def _names_and_targets(name, record, root):
    """Render block ``name`` from ``record`` (placed as its record under ``root``)."""
    path = os.path.join(root, SMALL_CASES[name].record)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(record, stream)
    rows = [[cell.strip() for cell in line.strip().strip('|').split('|')]
            for line in _renderer(name)(root).splitlines()
            if line.startswith('|') and not line.startswith('|---')]
    header = rows[0]
    keep = [header.index('measurement'), header.index('target')]
    return [[row[i] for i in keep] for row in rows]


def test_every_generated_block_is_rerun_by_a_drift_test_or_says_why_not():
    blocks = set(BLOCKS) | {name for per in DOC_BLOCKS.values() for name in per}
    covered = set(SMALL_CASES) | set(NOT_RERUN)
    for names in RERUN_ELSEWHERE.values():
        covered |= names
    assert blocks == covered


@pytest.mark.parametrize('name', sorted(SMALL_CASES))
def test_a_small_case_file_says_what_it_is_and_who_made_it(name):
    case, document = SMALL_CASES[name], _load(SMALL_CASES[name].path)
    assert os.path.dirname(case.path) == os.path.dirname(case.record)
    assert document['small_case_of'] == case.record and document['block'] == name
    assert document['made_by'] == f'{regenerate_docs.COMMAND} --small-cases {name}'
    assert document['command'] == regenerate_docs.small_case_command(name, ROOT)
    assert document['machine']['git_commit'] and document['machine']['date']


@pytest.mark.parametrize('name', NON_TIMING)
def test_a_small_case_reruns_to_its_committed_numbers(name):
    committed, fresh = _rerun(name)
    assert_matches(committed, fresh, name, ignore=_ignored(name))


@pytest.mark.parametrize('name', TIMING)
def test_timing_small_case_reruns_to_its_counts_flags_and_table_rows(name, tmp_path):
    """Everything but the timings agrees; the table has the same rows and targets."""
    committed, fresh = _rerun(name)
    assert_matches(committed, fresh, name, ignore=_ignored(name))
    for path in COMPARED_APART.get(name, []):
        assert _at(committed, path) == _at(fresh, path), f"{name}: {'.'.join(path)}"
    assert _names_and_targets(name, committed, str(tmp_path / 'committed')) == \
        _names_and_targets(name, fresh, str(tmp_path / 'fresh'))


#: The parts of a small case's record that say which case it is: they must be its full
#: record's (the small case is of the same campaign or study, only smaller).
SAME_CASE = {
    'montecarlo': ('campaign', {'runs', 'chunk_size', 'command', 'wall_time_s', 'placement'}),
    'tuning': ('setup', {'startup_trials', 'batch_size'}),
}


@pytest.mark.parametrize('name', NON_TIMING)
def test_a_small_case_is_of_the_same_campaign_or_study_as_its_record(name):
    case = SMALL_CASES[name]
    key, sizes = SAME_CASE[name.split('_')[0]]
    small, full = _load(case.path)['record'][key], _load(case.record)[key]
    assert {k: v for k, v in small.items() if k not in sizes} == \
        {k: v for k, v in full.items() if k not in sizes}, (
        f"{case.record} is not of the {key} its small case reruns from today's files: "
        'regenerate the record (its command is in it; regenerate_docs --montecarlo for a '
        'campaign)')


#: The lists of witness runs in campaigns.torque_bound's document.
WITNESS_RUNS = ('entries', 'bisection')


def test_the_torque_witness_reruns_whole_to_its_record(tmp_path, monkeypatch):
    """Every witness run of docs/tuning_torque_bound (seconds) and its docs table."""
    from cnf_fuzzy_ros.campaigns import torque_bound
    monkeypatch.chdir(ROOT)
    out = tmp_path / regenerate_docs.TORQUE_BOUND_DIR
    assert torque_bound.main(regenerate_docs.torque_bound_args(str(out))) == 0
    fresh = json.loads((out / 'witness.json').read_text(encoding='utf-8'))
    fresh['command'] = fresh['command'].replace(str(out), regenerate_docs.TORQUE_BOUND_DIR)
    committed = _load(generated_docs.TORQUE_BOUND_JSON)
    # each witness run is one run (smooth or chattering by itself); the bounds apart: a
    # bound named torque_limit_fraction would make the whole document look chattering
    assert committed['bounds'] == fresh['bounds']
    for key in WITNESS_RUNS:
        assert len(committed[key]) == len(fresh[key]), key
        for i, (a, b) in enumerate(zip(committed[key], fresh[key])):
            assert_matches(a, b, f'torque witness.{key}[{i}]')
    assert_matches({k: v for k, v in committed.items() if k not in (*WITNESS_RUNS, 'bounds')},
                   {k: v for k, v in fresh.items() if k not in (*WITNESS_RUNS, 'bounds')},
                   'torque witness')
    page = generated_docs.document_of('torque_bound')
    with open(os.path.join(ROOT, page), encoding='utf-8') as stream:
        blocks = blocks_in(stream.read())
    assert generated_docs.torque_bound_table(str(tmp_path)) == blocks['torque_bound']
