"""
The run report page at its largest: file size and the time it takes to open.

    python -m cnf_fuzzy_ros.benchmarks.report_page_bench --out docs/benchmarks/report_page.json

A 200 s run at 1 kHz of each of the four controllers on the 6-joint UR5e
(config/robots/ur5e.urdf, the any-arm defaults), offline (sim.simulation.simulate);
report.html written by report.interactive_run.write_run_page, as ``cnf_fuzzy_sim --out``
writes it.  Then the page is opened ``--opens`` times in Debian's chromium (headless,
through playwright, the network blocked), each in a fresh page: the open time is from
the navigation's start to the document loaded and every figure drawn (as many
``.js-plotly-plot`` as figure divs).  Prints one JSON document: the size [MB], the open
times and their median [s], the traces and the samples shown against the samples of
the run, the targets (issue 24: <= 10 MB, <= 2 s) and which were met, and the machine.
"""

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

from cnf_fuzzy_ros.benchmarks.bench import emit_record, out_problem
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.evaluation.provenance import machine_block
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import robot_file
from cnf_fuzzy_ros.report.interactive_run import write_run_page
from cnf_fuzzy_ros.report.outputs import TABLE_METRICS
from cnf_fuzzy_ros.sim.simulation import simulate

TARGETS = {'size_mb': 10.0, 'open_s': 2.0}
CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
#: [traces, points] the page's figures hold (after plotly's own processing).
SHOWN = ('Array.from(document.querySelectorAll(".js-plotly-plot")).reduce('
         '(a, g) => [a[0] + g._fullData.length, a[1] + g._fullData.reduce('
         '(n, d) => n + (d._length || 0), 0)], [0, 0])')


def make_page(out_dir, duration):
    """Simulate the four controllers on the UR5e for ``duration`` s; write report.html."""
    cfg = make_config({'model.source': 'urdf', 'model.urdf': robot_file('ur5e.urdf')})
    entries, runs = [], []
    for name in CONTROLLERS:
        result = simulate(cfg, name, duration)
        entries.append(result.summary(cfg))
        runs.append((name, result.series, name != 'cnf'))
    path = write_run_page(entries, runs, out_dir, TABLE_METRICS,
                          cfg['control.torque_limit'], 'UR5e, 200 s, four controllers')
    return path, sum(len(s.t) for _, s, _ in runs), cfg.n_joints


def open_times(path, opens):
    """Return the open times [s] of ``path`` and what the page shows (traces, points)."""
    from playwright.sync_api import sync_playwright
    if CHROMIUM is None:
        raise SystemExit('report_page_bench: chromium is not installed (.ci/install-chromium)')
    times, shown = [], None
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM,
                                             args=['--no-sandbox', '--disable-gpu'])
        try:
            for _ in range(opens):
                page = browser.new_page(viewport={'width': 1280, 'height': 900})
                page.route('**/*', lambda r: r.continue_() if r.request.url.startswith(
                    'file://') else r.abort())
                begin = time.perf_counter()
                page.goto(f'file://{os.path.abspath(path)}', wait_until='commit')
                page.wait_for_function(
                    "document.readyState === 'complete' && "
                    "document.querySelectorAll('.js-plotly-plot').length === "
                    "document.querySelectorAll('div.figure').length", timeout=120_000)
                times.append(time.perf_counter() - begin)
                shown = page.evaluate(SHOWN)
                page.close()
        finally:
            browser.close()
    return times, shown


def run(duration=200.0, opens=3):
    """Measure; returns the JSON document."""
    with tempfile.TemporaryDirectory(prefix='report_page_') as out_dir:
        begin = time.perf_counter()
        path, samples, n_joints = make_page(out_dir, duration)
        written = time.perf_counter() - begin
        size_mb = os.path.getsize(path) / 1e6
        times, (traces, points) = open_times(path, opens)
    document = {
        'command': 'python -m cnf_fuzzy_ros.benchmarks.report_page_bench '
                   + ' '.join(sys.argv[1:]),
        'machine': machine_block(), 'case': {
            'arm': 'config/robots/ur5e.urdf', 'joints': n_joints, 'duration_s': duration,
            'controllers': list(CONTROLLERS), 'samples_per_run': samples // len(CONTROLLERS)},
        'simulate_and_write_s': round(written, 2), 'size_mb': round(size_mb, 3),
        'open_s': [round(t, 3) for t in times], 'open_s_median': round(
            statistics.median(times), 3),
        'traces': traces, 'points_shown': points,
        'targets': TARGETS}
    document['met'] = {'size_mb': size_mb <= TARGETS['size_mb'],
                       'open_s': document['open_s_median'] <= TARGETS['open_s']}
    document['machine']['load_average_end'] = [round(v, 2) for v in os.getloadavg()]
    return document


def main(argv=None):
    parser = argparse.ArgumentParser(prog='report_page_bench',
                                     description=__doc__.split('\n')[1])
    parser.add_argument('--duration', type=float, default=200.0, help='seconds per run')
    parser.add_argument('--opens', type=int, default=3, help='page opens timed')
    parser.add_argument('--out', metavar='PATH', help='also write the JSON record here')
    args = parser.parse_args(argv)
    problem = out_problem(args.out) if args.out else None
    if problem:
        print(f'report_page_bench: {problem}', file=sys.stderr)
        return 2
    document = run(args.duration, args.opens)
    return emit_record(document, args.out, 'report_page_bench')


if __name__ == '__main__':
    sys.exit(main())
