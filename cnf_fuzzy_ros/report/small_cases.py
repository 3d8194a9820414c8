"""
The small cases: each costly committed record's command, rerun at a small size.

A record too costly to rerun in a test (a Monte Carlo campaign, a tuner session, a
benchmark) has a *small case*: the same command at a small size (a few runs, a few
trials with the same seed and space, a short benchmark), rerun by
test/unit/test_drift_small_cases.py and compared with the committed small case, so a
change in the code that made a record is noticed although the record itself is not
rerun.  A small case file names its command, the machine and the commit that made it;
the command's output folder is a fresh temporary one, written ``OUT`` in the file.
The command lines that run them are above this layer: apps.regenerate_docs gives them
(``runners``).
"""

import contextlib
from dataclasses import dataclass
import json
import os
import shlex
import shutil
import sys
import tempfile
import time

from cnf_fuzzy_ros.report.generated_docs import COMMAND
from cnf_fuzzy_ros.report.regeneration import MONTECARLO_CAMPAIGNS


#: How a small case names its (temporary) output folder in its command and record.
OUT = 'OUT'


def resized(argv, sizes):
    """
    Return the words ``argv`` with each option of ``sizes`` given its new value.

    ``sizes``: option -> value (a string), or None to drop the option.  Each resized
    option takes one value (``--runs 1000`` or ``--runs=1000``); the new ones are
    appended in the order of ``sizes``.
    """
    kept, skip = [], False
    for word in argv:
        if skip:
            skip = False
            continue
        option = word.split('=', 1)[0]
        if option in sizes:
            skip = '=' not in word
            continue
        kept.append(word)
    for option, value in sizes.items():
        if value is not None:
            kept += [option, value]
    return kept


def record_command(root, path, keys):
    """Return the words of the command a committed record names (its program left out)."""
    with open(os.path.join(root, path), encoding='utf-8') as stream:
        document = json.load(stream)
    for key in keys:
        document = document[key]
    return shlex.split(document)[1:]


def _tuning_args(record, sizes):
    """Return a small case's cnf_fuzzy_tune arguments: the record's command, resized."""
    def arguments(root):
        return resized(record_command(root, record, ('command',)), {
            '--timeout': None, '--storage': None, '--write': None, '--out': OUT, **sizes})
    return arguments


def _montecarlo_args(out_dir, sizes):
    """Return a small case's cnf_fuzzy_montecarlo arguments: the campaign's, resized."""
    def arguments(root):
        campaign = dict(MONTECARLO_CAMPAIGNS)[out_dir]
        return resized(list(campaign), {**sizes, '--json': f'{OUT}/montecarlo.json'})
    return arguments


def _fixed_args(*words):
    return lambda root: list(words)


@dataclass(frozen=True)
class SmallCase:
    """
    The small version of one committed record: its command at a small size.

    ``record``: the committed record (under the root); ``path``: the small case file
    beside it; ``program``: the command's name as a user types it; ``arguments(root)``:
    its arguments, output paths under :data:`OUT`; ``tool``: the name of the runner that
    runs it in this process (``runners[tool](argv, out)`` returns the exit code and the
    path of the record it wrote; apps.regenerate_docs has them); ``wrap``: the key
    the output is stored under in a record of that shape (None: the output is one);
    ``timing``: the record's numbers are machine measurements (benchmarks).
    """

    record: str
    path: str
    program: str
    arguments: object
    tool: str
    wrap: str = None
    timing: bool = False
    why: str = ''


#: Generated block -> its small case (regenerate_small_cases; test_drift_small_cases).
SMALL_CASES = {
    'campaign_throughput': SmallCase(
        'docs/benchmarks/campaign_throughput.json',
        'docs/benchmarks/small_case_campaign_throughput.json',
        'python -m cnf_fuzzy_ros.benchmarks.campaign_bench',
        _fixed_args('--runs', '8', '--duration', '5', '--single-sample', '8',
                    '--scale-runs', '20', '--scale-duration', '2', '--in-process-runs', '8',
                    '--ur5e-runs', '2', '--ur5e-duration', '0.5', '--processes', '2',
                    '--out', f'{OUT}/campaign_throughput.json'),
        'campaign_bench', timing=True,
        why='8 runs of 5 s (two of each controller), every one also singly; whole '
        'campaigns of 20 paper-arm runs of 2 s and 2 UR5e runs of 0.5 s in 2 processes, '
        'and 8 of the paper-arm runs in this process'),
    'tuning': SmallCase(
        'docs/tuning/results.json', 'docs/tuning/small_case.json', 'cnf_fuzzy_tune',
        _tuning_args('docs/tuning/results.json',
                     {'--trials': '8', '--batch': '4', '--startup-trials': '4'}),
        'tune', why='the same command, 8 trials (4 random, 4 by TPE) instead of a '
        '840 s session'),
    'tuning_ur5e': SmallCase(
        'docs/tuning_ur5e/results.json', 'docs/tuning_ur5e/small_case.json',
        'cnf_fuzzy_tune',
        _tuning_args('docs/tuning_ur5e/results.json',
                     {'--trials': '8', '--batch': '4', '--startup-trials': '4'}),
        'tune', why='the same command, 8 trials (4 random, 4 by TPE)'),
    'tuning_torque_limit': SmallCase(
        'docs/tuning_torque_limit/results.json', 'docs/tuning_torque_limit/small_case.json',
        'cnf_fuzzy_tune',
        _tuning_args('docs/tuning_torque_limit/results.json',
                     {'--trials': '12', '--batch': '4', '--startup-trials': '4'}),
        'tune', why='the same command, 12 trials (4 random, then two CMA-ES '
        'generations of 4)'),
    'tuning_front': SmallCase(
        'docs/tuning_front/results.json', 'docs/tuning_front/small_case.json',
        'cnf_fuzzy_tune',
        _tuning_args('docs/tuning_front/results.json',
                     {'--trials': '8', '--batch': '4', '--population': '4',
                      '--rescore': '10'}),
        'tune', why='the same command, 8 trials (NSGA-II, population 4) instead of a '
        '540 s session, the front and the reference re-scored on 10 fresh model errors '
        'instead of 200'),
    'montecarlo_paper': SmallCase(
        'docs/montecarlo/montecarlo.json', 'docs/montecarlo/small_case.json',
        'cnf_fuzzy_montecarlo',
        _montecarlo_args('docs/montecarlo', {'--runs': '10', '--chunk-size': '25'}),
        'montecarlo', why='the same campaign, 10 runs per pair in 4 chunks'),
    'montecarlo_ur5e': SmallCase(
        'docs/montecarlo_ur5e/montecarlo.json', 'docs/montecarlo_ur5e/small_case.json',
        'cnf_fuzzy_montecarlo',
        _montecarlo_args('docs/montecarlo_ur5e', {'--runs': '3', '--chunk-size': '5'}),
        'montecarlo', why='the same campaign, 3 runs per pair in 3 chunks'),
    'montecarlo_torque_limit': SmallCase(
        'docs/tuning_torque_limit/montecarlo/montecarlo.json',
        'docs/tuning_torque_limit/montecarlo/small_case.json', 'cnf_fuzzy_montecarlo',
        _montecarlo_args('docs/tuning_torque_limit/montecarlo',
                         {'--runs': '10', '--chunk-size': '4'}),
        'montecarlo', why='the same campaign, 10 runs in 3 chunks'),
    'benchmarks': SmallCase(
        'docs/benchmarks/record.json', 'docs/benchmarks/small_case_benchmarks.json',
        'cnf_fuzzy_bench', _fixed_args('--quick', '--out', f'{OUT}/record.json'),
        'bench', timing=True,
        why='--quick (fewer repeats, 2 s UR5e runs); without --ros (DDS rounds, over 30 s '
        'even with --quick) and --bags (its own small case, bag_measurements)'),
    'bag_measurements': SmallCase(
        'docs/benchmarks/record.json', 'docs/benchmarks/small_case_bag_measurements.json',
        'python -m cnf_fuzzy_ros.benchmarks.bag_bench',
        _fixed_args('--duration', '1', '--rate', '200'), 'bag_bench', wrap='bags',
        timing=True, why="bag_bench's run (cnf_fuzzy_bench --bags) with the recorder at "
        '200 Hz for 1 s (its burst: 1 kHz for 2 s); the analysis bag stays 20 s'),
}


def _placeholder(value, out):
    """Return ``value`` with the temporary folder ``out`` written as :data:`OUT`."""
    if isinstance(value, str):
        return value.replace(out, OUT)
    if isinstance(value, dict):
        return {k: _placeholder(v, out) for k, v in value.items()}
    if isinstance(value, list):
        return [_placeholder(v, out) for v in value]
    return value


def small_case_command(name, root):
    """Return the command of small case ``name`` as text, its output folder ``OUT``."""
    case = SMALL_CASES[name]
    return ' '.join([case.program, *map(shlex.quote, case.arguments(root))])


def run_small_case(name, root, runners):
    """
    Rerun small case ``name`` from the code in ``root``; return (command, record, seconds).

    ``runners``: tool name -> ``runner(argv, out)`` (:class:`SmallCase`).

    The command runs in this process with ``root`` the working directory and its output
    in a fresh temporary folder, written :data:`OUT` in the command and the record.  The
    record has its full record's shape (``wrap``), so generated_docs renders it.
    """
    case = SMALL_CASES[name]
    out = tempfile.mkdtemp(prefix=f'cnf_fuzzy_small_case_{name}_')
    try:
        argv = [out + word[len(OUT):] if word == OUT or word.startswith(OUT + '/') else word
                for word in case.arguments(root)]
        start = time.perf_counter()
        with contextlib.chdir(root):
            code, path = runners[case.tool](argv, out)
        seconds = time.perf_counter() - start
        if code:
            raise SystemExit(f'regenerate_docs: small case {name}: {case.program} exited '
                             f'with {code}')
        with open(path, encoding='utf-8') as stream:
            record = _placeholder(json.load(stream), out)
        if case.wrap:
            record = {case.wrap: record}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return small_case_command(name, root), record, seconds


def small_case_document(name, command, record, seconds):
    """Return the small case file of ``name``: what it is, who made it, where, the record."""
    from cnf_fuzzy_ros.evaluation.provenance import load_average, machine_block
    case = SMALL_CASES[name]
    machine = machine_block()
    machine['load_average_end'] = load_average()
    return {'small_case_of': case.record, 'block': name, 'size': case.why,
            'command': command, 'made_by': f'{COMMAND} --small-cases {name}',
            'machine': machine, 'rerun_s': round(seconds, 1),
            'record': record}


def regenerate_small_cases(root, runners, names=None):
    """Rerun the small cases ``names`` (default all) and write each beside its record."""
    for name in names or SMALL_CASES:
        command, record, seconds = run_small_case(name, root, runners)
        document = small_case_document(name, command, record, seconds)
        with open(os.path.join(root, SMALL_CASES[name].path), 'w', encoding='utf-8') as stream:
            json.dump(document, stream, indent=1, allow_nan=False)
            stream.write('\n')
        print(f'regenerate_docs: small case {name}: {seconds:.1f} s -> '
              f'{SMALL_CASES[name].path}', file=sys.stderr)
