"""The set-point design (control/cnf_design.py, cnf_fuzzy_design): its quantities, its refusals."""

import json
import math

from cnf_fuzzy_ros.apps import design as design_cli
from cnf_fuzzy_ros.control import cnf_design, cnf_law
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
import numpy as np
import pytest
from scipy import linalg


def _boundary_max(p, c, f, samples=200_000):
    """Return max |F x| on x^T P x = c, sampling directions scaled onto the boundary."""
    angles = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    scale = np.sqrt(c / np.einsum('ni,ij,nj->n', u, p, u))
    return float(np.abs((u * scale[:, None]) @ f).max())


@pytest.mark.parametrize('alpha, q, h, delta', [
    (3.0, 50.0, 47.5, 0.1),                       # the paper's joint 1
    (3.0, 50.0, 30.0, 0.5),                       # the paper's joint 2, another delta
    (0.7, [2.0, 0.3, 0.3, 0.5], 5.0, 0.02),       # a slow joint, a Q with a cross term
    (25.0, [900.0, -40.0, -40.0, 3.0], 400.0, 0.9),
])
def test_c_delta_equals_brute_force_sampling_of_the_boundary(alpha, q, h, delta):
    out = cnf_design.design([alpha], [h], q, delta)['joints'][0]
    p = np.array(out['P'])
    # P by scipy directly (another route than cnf_law), and F of the law
    a = np.array([[0.0, 1.0], [-alpha ** 2, -2.0 * alpha]])
    q_matrix = np.reshape(q if isinstance(q, list) else [q, 0.0, 0.0, q], (2, 2))
    np.testing.assert_allclose(p, linalg.solve_continuous_lyapunov(a.T, -q_matrix), rtol=1e-10)
    f = np.array([-alpha ** 2, -2.0 * alpha])
    assert _boundary_max(p, out['c_delta'], f) == pytest.approx((1.0 - delta) * h, rel=1e-6)
    # the admissible step from rest lies on the boundary
    x0 = np.array([-out['max_step'], 0.0])
    assert x0 @ p @ x0 == pytest.approx(out['c_delta'], rel=1e-12)


def test_sampled_rho_limit_is_where_the_held_loop_gets_an_eigenvalue_at_minus_one():
    # Phi = I + [dt^2/2, dt]^T K: det(Phi + I) = 4 - 2 dt (kv + rho p22), so the crossing is
    # rho* = (2 / dt - kv) / p22 (derived by hand, not by the bisection under test)
    for alpha, dt in ((3.0, 1e-3), (10.0, 4e-3), (1.0, 1e-2)):
        out = cnf_design.design([alpha], [50.0], 50.0, dt=dt)['joints'][0]
        p22 = out['P'][1][1]
        assert out['rho_sampled_limit'] == pytest.approx((2.0 / dt - 2.0 * alpha) / p22,
                                                         rel=1e-7)


def test_paper_design_numbers_and_the_large_rho_pole():
    out = cnf_design.design_from_config(load_config(None, node='sim'))
    j1, j2 = out['joints']
    # alpha = 3, Q = 50 I: P = [[175/3, 25/9], [25/9, 125/27]] (solved by hand)
    np.testing.assert_allclose(j1['P'], [[175 / 3, 25 / 9], [25 / 9, 125 / 27]], rtol=1e-12)
    assert j1['high_rho_pole'] == pytest.approx(-0.6)
    # the paper's rho (600, 1500 at edot = 0) is above the 1 kHz limit on both joints (E11)
    assert not j1['rho_sampled_ok'] and not j2['rho_sampled_ok']
    # the paper's h cannot be applied through its torque limits from rest (sum |M_ij| h_j)
    assert not j1['torque_allows_h'] and not j2['torque_allows_h']


@pytest.mark.parametrize('kwargs, where', [
    ({'delta': 0.0}, '--delta'), ({'delta': 1.0}, '--delta'), ({'delta': -0.2}, '--delta'),
    ({'delta': float('nan')}, '--delta'), ({'alpha': [0.0]}, 'control.alpha'),
    ({'alpha': [-1.0]}, 'control.alpha'), ({'accel_limit': [math.inf]}, 'control.accel_limit'),
    ({'accel_limit': [float('nan')]}, 'control.accel_limit'),
    ({'accel_limit': [0.0]}, 'control.accel_limit'),
    ({'lyapunov_q': [1.0, 0.0, 0.0, -1.0]}, 'control.lyapunov_q'),
])
def test_bad_design_inputs_are_refused_with_one_line(kwargs, where):
    args = {'alpha': [3.0], 'accel_limit': [47.5], 'lyapunov_q': 50.0, **kwargs}
    with pytest.raises(ConfigError) as error:
        cnf_design.design(**args)
    assert len(str(error.value).splitlines()) == 1 and where in str(error.value)


@pytest.mark.parametrize('argv, where', [
    (['--delta', '1'], '--delta'), (['--delta', 'abc'], '--delta'),
    (['--set', 'control.alpha=0'], 'control.alpha'),
    (['--set', 'control.accel_limit=.inf'], 'control.accel_limit'),
    (['--set', 'control.printed_double_kp=true'], 'control.printed_double_kp'),
])
def test_cli_refuses_bad_input_with_exit_2_and_one_line(argv, where, capsys):
    assert design_cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and where in lines[0] and lines[0].startswith('cnf_fuzzy_design:')


def test_cli_writes_the_json_schema_and_the_figures(tmp_path, capsys):
    path = tmp_path / 'design.json'
    assert design_cli.main(['--json', str(path), '--out', str(tmp_path / 'fig'),
                            '--delta', '0.2']) == 0
    document = json.loads(path.read_text())
    assert set(document) == {'delta', 'joints'} and document['delta'] == 0.2
    assert [j['joint'] for j in document['joints']] == ['joint1', 'joint2']
    for joint in document['joints']:
        assert {'joint', 'P', 'c_delta', 'max_step'} <= set(joint)
        assert np.shape(joint['P']) == (2, 2)
    assert sorted(p.name for p in (tmp_path / 'fig').iterdir()) == \
        ['ellipsoid_joint1.png', 'ellipsoid_joint2.png', 'report.html']
    assert '| joint1 |' in capsys.readouterr().out


def test_set_point_gain_rises_from_beta_exp_minus_alpha_to_beta():
    beta, alpha = np.array([600.0, 40.0]), np.array([2.0, 0.5])
    start = np.array([1.5, -0.3])
    assert cnf_law.set_point_gain(start, start, beta, alpha) == \
        pytest.approx(beta * np.exp(-alpha))
    assert cnf_law.set_point_gain([0.0, 0.0], start, beta, alpha) == pytest.approx(beta)
    half = cnf_law.set_point_gain(start / 2, start, beta, alpha)
    assert half == pytest.approx(beta * np.exp(-alpha / 2))
    # no step (e(0) = 0): the gain sits at its target value
    assert cnf_law.set_point_gain([0.2], [0.0], [7.0], [3.0]) == pytest.approx([7.0])
