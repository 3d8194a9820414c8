"""
Benchmarks of bag recording and analysis; ``run()`` returns them as a dict.

* analysis: a 20 s / 1 kHz bag of an offline cnf_af2 run (all six default topics,
  written with bags.run_writing.write_run_series) read into metrics (target <= 2 s),
  and the same plus figures and report.md (what ``cnf_fuzzy_analyze`` does:
  report.bag_report.analyse_bags);
* recorder: ``bag_recorder`` recording a load publisher (ros/load_publisher.py) that
  publishes every default
  topic at 1 kHz for 10 s, and a 5 kHz burst of 2 s after which the recorder is stopped
  at once; the counts recorded are compared with the counts published (drops).

    python -m cnf_fuzzy_ros.benchmarks.bag_bench                 # print the JSON
    python -m cnf_fuzzy_ros.benchmarks.bag_bench publish --duration 5 --rate 1000
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from cnf_fuzzy_ros.bags.run_analysis import AnalysisError
from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.bags.run_writing import write_run_series
from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.writer import DEFAULT_TOPICS, recorder_command
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.report.bag_report import analyse_bags
from cnf_fuzzy_ros.ros.environment import child_environment, ros_environment
from cnf_fuzzy_ros.ros.load_publisher import publish_load
from cnf_fuzzy_ros.sim.simulation import run_entry, simulate

ANALYSIS_TARGET_S = 2.0


def bag_size(path):
    """Bytes of every file in the bag directory ``path``."""
    return sum(os.path.getsize(os.path.join(path, name)) for name in os.listdir(path))


def bench_analysis(scratch, duration=20.0, storage='mcap', repeats=3):
    """Time reading a ``duration`` s, 1 kHz bag into metrics, and the full report."""
    cfg = make_config()
    result = simulate(cfg, 'cnf_af2', duration)
    bag = os.path.join(scratch, f'analysis_{storage}')
    start = time.perf_counter()
    counts = write_run_series(bag, result.series, cfg.dt, cfg['joints'], storage,
                              controller='cnf_af2')
    write_s = time.perf_counter() - start
    metrics_s = []
    for _ in range(repeats):
        start = time.perf_counter()
        run = read_run(bag)
        series, _ = run.series()
        entry = run_entry(run.controller, series, cfg)
        metrics_s.append(time.perf_counter() - start)
    offline = result.summary(cfg)['metrics']
    start = time.perf_counter()
    try:
        analyse_bags([bag], os.path.join(scratch, 'report'), quiet=True)
        code = 0
    except (AnalysisError, BagError, ConfigError):
        code = 2            # what cnf_fuzzy_analyze exits with
    report_s = time.perf_counter() - start
    return {'bag_duration_s': duration, 'storage': storage, 'messages': sum(counts.values()),
            'bag_bytes': bag_size(bag), 'write_s': round(write_s, 3),
            'bag_to_metrics_s': round(min(metrics_s), 3),
            'bag_to_metrics_runs_s': [round(s, 3) for s in metrics_s],
            'bag_to_report_s': round(report_s, 3), 'analyze_exit_code': code,
            'target_s': ANALYSIS_TARGET_S,
            'metrics_max_rel_diff_offline': max_relative_difference(entry['metrics'], offline)}


def max_relative_difference(metrics, reference):
    """
    Return the largest |a - b| / max(|b|, 1e-12) over two metrics dicts (None: both None).

    The bag's time axis is k dt_ns / 1e9 from the integer stamps, the offline one k dt, so
    sums over time (iae, duration) differ in the last bits.  inf when a metric is None
    on one side only.
    """
    worst = 0.0
    for key, want in reference.items():
        got = metrics[key]
        pairs = zip(got, want) if isinstance(want, list) else [(got, want)]
        for a, b in pairs:
            if (a is None) != (b is None):
                return float('inf')
            if b is not None:
                worst = max(worst, abs(a - b) / max(abs(b), 1e-12))
    return worst


def process_cpu_seconds(pid):
    """User + system CPU time of process ``pid`` so far [s] (Linux /proc), or None."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
        return round((int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK'), 2)
    except (OSError, ValueError, IndexError):
        return None


def isolated_ros_env():
    """Return os.environ limited to localhost, on a domain of its own unless one is set."""
    return ros_environment(default_domain_id=101 + os.getpid() % 100)


def bench_recorder(scratch, duration=10.0, rate=1000.0, storage='mcap', env=None,
                   settle=0.5):
    """
    Record the load publisher at ``rate`` Hz with bag_recorder; compare the counts.

    The recorder is stopped ``settle`` s after the publisher's last message.
    """
    env = env or isolated_ros_env()
    bag = os.path.join(scratch, f'recorded_{storage}_{rate:g}')
    log_path = bag + '.log'
    with open(log_path, 'wb') as log:
        recorder = subprocess.Popen(recorder_command(bag, storage=storage),
                                    env=child_environment(env),
                                    stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        try:
            publisher = subprocess.run(
                [sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bag_bench', 'publish',
                 '--duration', str(duration), '--rate', str(rate)],
                env=env, capture_output=True, text=True, timeout=duration + 120)
            if publisher.returncode != 0:
                raise RuntimeError(f'load publisher failed: {publisher.stderr[-2000:]}')
            published = json.loads(publisher.stdout.strip().splitlines()[-1])
            time.sleep(settle)
            recorder_cpu = process_cpu_seconds(recorder.pid)
        finally:
            recorder.send_signal(signal.SIGINT)
            code = recorder.wait(timeout=30)
    run = read_run(bag)
    recorded = {topic: run.counts.get(topic, 0) for topic in DEFAULT_TOPICS}
    drops = {topic: published['published'][topic] - recorded[topic] for topic in DEFAULT_TOPICS}
    return {'rate_hz': rate, 'duration_s': duration, 'storage': storage,
            'published': published['published'], 'recorded': recorded, 'drops': drops,
            'total_drops': sum(drops.values()), 'publisher_late_ticks': published['late_ticks'],
            'recorder_exit_code': code, 'bag_bytes': bag_size(bag),
            'recorder_cpu_s': recorder_cpu,
            'recorder_cpu_fraction': round(recorder_cpu / published['publish_wall_s'], 3)
            if recorder_cpu is not None else None}


def run(duration=10.0, rate=1000.0):
    """Both benchmarks; returns a JSON-ready dict."""
    scratch = tempfile.mkdtemp(prefix='cnf_fuzzy_bag_bench_')
    try:
        report = {'analysis': bench_analysis(scratch)}
        try:
            report['recorder'] = bench_recorder(scratch, duration, rate)
            # faster than the recorder writes, stopped at once: the stop must drain
            report['recorder_burst'] = bench_recorder(scratch, 2.0, 5 * rate, settle=0.0)
        except (ImportError, RuntimeError, OSError, subprocess.SubprocessError) as error:
            report['recorder'] = {'error': f'{type(error).__name__}: {error}'}
        return report
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='bag_bench', description=__doc__.split('\n\n')[0])
    parser.add_argument('mode', nargs='?', default='bench', choices=('bench', 'publish'))
    parser.add_argument('--duration', type=float, default=10.0, help='seconds (default 10)')
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz (default 1000)')
    parser.add_argument('--payload', type=int, default=0,
                        help='publish: doubles per /controller_internals message '
                             "(default 0: the nodes' 25)")
    args = parser.parse_args(argv)
    if args.mode == 'publish':
        print(json.dumps(publish_load(args.duration, args.rate, payload=args.payload)))
    else:
        print(json.dumps(run(args.duration, args.rate), indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
