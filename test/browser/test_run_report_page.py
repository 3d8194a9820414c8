"""The run report (report.html of cnf_fuzzy_sim --out) in a real browser, offline."""

import json
import os

from cnf_fuzzy_ros.apps import simulate
import pytest
from report_browser import open_report


@pytest.fixture(scope='module')
def run_report(tmp_path_factory):
    out = tmp_path_factory.mktemp('run_report')
    assert simulate.main(['--controller', 'all', '--duration', '3', '--out', str(out)]) == 0
    return out


def test_the_run_page_opens_offline_with_every_trace_and_no_error(run_report):
    entries = json.loads((run_report / 'metrics.json').read_text())['runs']
    runs = [e.get('label', e['controller']) for e in entries]
    compensated = [r for r in runs if r != 'cnf']        # af, cnf_af1, cnf_af2 adapt
    n = len(entries[0]['metrics']['rms_error'])
    with open_report(os.path.abspath(run_report / 'report.html')) as report:
        traces = report.traces()
        assert report.errors == [] and report.blocked == []
        # q_d and q, e, tau, F and M fhat, ||theta||: per joint and run
        assert [len(figure) for figure in traces] == [
            n * (1 + len(runs)), n * len(runs), n * len(runs), n * 2 * len(compensated),
            len(compensated)]
        assert {name for name, _, _ in traces[1]} == set(runs)

        # one controller off by its legend entry, then on again: all its curves
        report.click_legend(1, 'cnf_af1')
        hidden = [visible for _, group, visible in report.traces()[1] if group == 'cnf_af1']
        others = [visible for _, group, visible in report.traces()[1] if group != 'cnf_af1']
        assert hidden == ['legendonly'] * n and all(v is True for v in others)
        report.click_legend(1, 'cnf_af1')
        assert all(v is True for _, _, v in report.traces()[1])

        # zoom the time axis of one figure: it and every other time axis show the range
        report.zoom(0, 0.5, 1.25)
        assert report.x_range(0) == pytest.approx([0.5, 1.25])
        assert report.x_range(2) == pytest.approx([0.5, 1.25])
        assert report.screenshot_variance() > 100.0


def at_limit_intervals(flags):
    """Count the intervals where ``flags`` (one joint's ticks at the limit) stay true."""
    count, before = 0, False
    for flag in flags:
        count += bool(flag) and not before
        before = bool(flag)
    return count


def test_the_bag_page_of_cnf_fuzzy_analyze_opens_offline_with_its_runs(tmp_path):
    from cnf_fuzzy_ros.apps import analyze
    from cnf_fuzzy_ros.bags.run_writing import write_run_series
    from cnf_fuzzy_ros.model.robot_model import load_config
    from cnf_fuzzy_ros.report.interactive_run import LIMIT_SPANS
    from cnf_fuzzy_ros.sim.simulation import simulate
    import numpy as np
    cfg = load_config(None, node='sim')
    bags = []
    for controller in ('cnf', 'cnf_af2'):
        result = simulate(cfg, controller, 2.0)
        bags.append(str(tmp_path / controller))
        # cnf_af2's bag holds the controller's /diagnostics of a watchdog engaged over
        # t in [0.8, 1.1) s, then resuming: the spans on the page are these stretches
        modes = None
        if controller == 'cnf_af2':
            k = np.rint(result.series.t / cfg.dt)
            modes = np.where((k >= 800) & (k < 1100), 'engaged', np.where(
                (k >= 1100) & (k < 1150), 'resuming', 'active')).tolist()
        write_run_series(bags[-1], result.series, cfg.dt, cfg.joints, controller=controller,
                         watchdog=modes, resume_ramp=0.2)
    assert analyze.main([*bags, '--out', str(tmp_path / 'out'), '--quiet']) == 0
    entries = json.loads((tmp_path / 'out' / 'metrics.json').read_text())['runs']
    labels = [e.get('label', e['controller']) for e in entries]
    # the report says it: one engagement of 0.3 s, and the other bag does not record them
    markdown = (tmp_path / 'out' / 'report.md').read_text()
    assert '| cnf_af2 | 1 | 0.300 | 0.200 | 0.800-1.100 |' in markdown
    assert '| cnf | not recorded |' in markdown
    expected = [('watchdog engaged: cnf_af2', 0.8, 1.1),   # the stretch written above,
                ('watchdog resuming: cnf_af2', 1.1, 1.3)]  # then the 0.2 s resume ramp
    with open_report(os.path.abspath(tmp_path / 'out' / 'report.html')) as report:
        assert report.errors == [] and report.blocked == []
        traces = report.traces()
        assert len(traces[1]) == 2 * len(labels)                 # e per joint and run
        assert {group for _, group, _ in traces[1]} == set(labels)
        # every time axis shades the spans, on each of its joints' rows (||theta||: one)
        shapes = report.shapes()
        for figure, rows in zip(shapes, (2, 2, 2, 2, 1)):
            marks = sorted(tuple(s) for s in figure if s[0].startswith('watchdog'))
            assert [m[0] for m in marks] == sorted([name for name, _, _ in expected] * rows)
            for name, x0, x1 in marks:
                span = next(e for e in expected if e[0] == name)
                assert (x0, x1) == pytest.approx(span[1:], abs=1e-9)
        assert 'not recorded' in report.page.content()
        # the ticks at the limit stay shaded (the unnamed shapes besides the two limits
        # per joint), one interval per stretch of each run's torque_saturated
        limits = sum(min(LIMIT_SPANS, at_limit_intervals(column))
                     for label in labels
                     for column in np.load(tmp_path / 'out' / f'{label}.npz')[
                         'torque_saturated'].T)
        assert limits > 0 and sum(1 for s in shapes[2] if not s[0]) == limits + 2 * 2
        report.click_legend(1, labels[0])
        assert [v for _, g, v in report.traces()[1] if g == labels[0]] == ['legendonly'] * 2
        report.click_legend(1, labels[0])
        report.zoom(1, 0.25, 1.5)
        assert report.x_range(0) == pytest.approx([0.25, 1.5])
        assert report.screenshot_variance() > 100.0
