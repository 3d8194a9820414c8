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


def test_the_bag_page_of_cnf_fuzzy_analyze_opens_offline_with_its_runs(tmp_path):
    from cnf_fuzzy_ros.apps import analyze
    from cnf_fuzzy_ros.bags.run_writing import write_run_series
    from cnf_fuzzy_ros.model.robot_model import load_config
    from cnf_fuzzy_ros.sim.simulation import simulate
    cfg = load_config(None, node='sim')
    bags = []
    for controller in ('cnf', 'cnf_af2'):
        result = simulate(cfg, controller, 2.0)
        bags.append(str(tmp_path / controller))
        write_run_series(bags[-1], result.series, cfg.dt, cfg.joints, controller=controller)
    assert analyze.main([*bags, '--out', str(tmp_path / 'out'), '--quiet']) == 0
    entries = json.loads((tmp_path / 'out' / 'metrics.json').read_text())['runs']
    labels = [e.get('label', e['controller']) for e in entries]
    with open_report(os.path.abspath(tmp_path / 'out' / 'report.html')) as report:
        assert report.errors == [] and report.blocked == []
        traces = report.traces()
        assert len(traces[1]) == 2 * len(labels)                 # e per joint and run
        assert {group for _, group, _ in traces[1]} == set(labels)
        report.click_legend(1, labels[0])
        assert [v for _, g, v in report.traces()[1] if g == labels[0]] == ['legendonly'] * 2
        report.click_legend(1, labels[0])
        report.zoom(1, 0.25, 1.5)
        assert report.x_range(0) == pytest.approx([0.25, 1.5])
        assert report.screenshot_variance() > 100.0
