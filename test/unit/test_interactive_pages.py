"""The figures of the report pages hold what they say (their browser side: test/browser/)."""

import json
import os

from cnf_fuzzy_ros.report.interactive_campaigns import design_figures
from cnf_fuzzy_ros.report.interactive_page import page
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_design_figure_draws_the_ellipsoid_its_linear_region_and_the_step():
    with open(os.path.join(ROOT, 'docs', 'cnf_design', 'paper.json'), encoding='utf-8') as f:
        design = json.load(f)
    figures = design_figures(design)
    assert len(figures) == len(design['joints'])
    for (figure, _), joint in zip(figures, design['joints']):
        p, level = np.asarray(joint['P']), joint['c_delta']
        ellipse, upper, lower, step = figure.data
        x = np.vstack([ellipse.x, ellipse.y])
        np.testing.assert_allclose(np.einsum('in,ij,jn->n', x, p, x), level, rtol=1e-9)
        gain = np.asarray(joint['F'])
        for line, sign in ((upper, 1.0), (lower, -1.0)):
            np.testing.assert_allclose(gain[0] * np.asarray(line.x)
                                       + gain[1] * np.asarray(line.y), sign * joint['h'])
        x0 = np.array([step.x[1], step.y[1]])
        assert step.x[1] == joint['max_step'] and x0 @ p @ x0 <= level * (1 + 1e-9)


def test_a_page_inlines_plotly_once_and_requests_nothing_from_the_network():
    import plotly.graph_objects as go
    text = page('t', ['<p>x</p>'], [(go.Figure(go.Scatter(x=[0, 1], y=[1, 2])), True),
                                    (go.Figure(go.Scatter(x=[0, 1], y=[2, 3])), False)])
    assert text.count('plotly.js v') == 1                # one inlined copy of the library
    assert '<script src' not in text and '<link' not in text      # nothing loaded by URL
    assert text.count('data-time-axis') == 1 + text.count('[data-time-axis]')
