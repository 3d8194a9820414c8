"""The Monte Carlo, tuning-study and design pages (report.html) in a real browser, offline."""

import json
import os

from cnf_fuzzy_ros.apps import design as design_app
from cnf_fuzzy_ros.apps import montecarlo as montecarlo_app
from cnf_fuzzy_ros.apps import tune as tune_app
import pytest
from report_browser import open_report


@pytest.fixture(scope='module')
def pages(tmp_path_factory):
    root = tmp_path_factory.mktemp('campaign_pages')
    # 6 s: every metric exists (max |e| is taken after 5 s)
    assert montecarlo_app.main(['--controller', 'cnf,cnf_af2', '--runs', '12', '--duration',
                                '6', '--out', str(root / 'mc')]) == 0
    assert tune_app.main(['--trials', '6', '--duration', '2', '--out', str(root / 'tune')]) == 0
    assert design_app.main(['--out', str(root / 'design')]) == 0
    return root


def _checked_page(path, expected_traces, legend, zoom=(0.0, 0.5)):
    """Load, count, toggle ``legend`` (figure, name, its group), zoom figure 0; return traces."""
    with open_report(os.path.abspath(path)) as report:
        assert report.errors == [] and report.blocked == []
        traces = report.traces()
        assert [len(figure) for figure in traces] == expected_traces
        figure, name, group = legend        # group None: the one trace of that name

        def toggled(trace):
            return trace[1] == group if group else trace[0] == name
        report.click_legend(figure, name)
        after = report.traces()[figure]
        assert [t[2] for t in after if toggled(t)] == \
            ['legendonly'] * sum(toggled(t) for t in after) != []
        assert all(t[2] is True for t in after if not toggled(t))
        report.click_legend(figure, name)
        assert all(v is True for _, _, v in report.traces()[figure])
        report.zoom(0, *zoom)
        assert report.x_range(0) == pytest.approx(list(zoom))
        assert report.screenshot_variance() > 100.0
        return traces


def test_the_montecarlo_page_has_an_ecdf_and_a_histogram_per_pair_and_joint(pages):
    document = json.loads((pages / 'mc' / 'montecarlo.json').read_text())
    pairs, joints = len(document['results']), len(document['campaign']['joints'])
    metrics = len(document['results'][0]['metrics'])
    traces = _checked_page(pages / 'mc' / 'report.html', [2 * pairs * joints] * metrics,
                           (0, 'cnf_af2', 'cnf_af2'))
    assert {name for name, _, _ in traces[0]} == {'cnf', 'cnf_af2'}


def test_the_study_page_has_optunas_history_and_importances(pages):
    document = json.loads((pages / 'tune' / 'results.json').read_text())
    study = document['study']
    assert study['trials'] == 6
    # one objective: Optuna's history (each trial, the best so far, the infeasible
    # trials, an empty trace when there are none) and the importances
    traces = _checked_page(pages / 'tune' / 'report.html', [3, 1],
                           (0, 'Best Value', None), zoom=(1.0, 4.0))
    assert [name for name, _, _ in traces[0]] == ['Objective Value', 'Best Value',
                                                  'Infeasible Trial']


def test_the_design_page_has_each_joints_ellipsoid_and_admissible_step(pages):
    with open_report(os.path.abspath(pages / 'design' / 'report.html')) as report:
        joints = len(report.traces())
    assert joints == 2                                    # the paper arm
    _checked_page(pages / 'design' / 'report.html', [4] * joints,
                  (0, 'x^T P x = c_delta', None), zoom=(-1.0, 1.0))
