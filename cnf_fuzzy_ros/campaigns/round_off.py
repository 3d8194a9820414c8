"""
How far round-off moves each quantity of a run: the measurement behind result_tolerance.

A processor other than the one that made a committed result changes the round-off of
every tick.  Its effect is measured here the way the issue of cross-processor drift
asks: the same run again with its initial state moved by one ulp, and the metrics of
the two runs compared.  Two sets of runs:

* the step study of the paper arm (campaigns/step_response.py: every variant, with and
  without F, every multiple), the initial error e(0) of one joint or both moved by
  +-1 ulp of the step (:data:`STEP_PERTURBATIONS`);
* the offline runs of config/paper.yaml and config/tuned.yaml (all four controllers,
  20 s), the initial position moved by one ulp of 1 rad on one joint.

:func:`measure` returns, per (quantity, regime), the largest absolute and relative
change seen and the run it was seen in; the regime is result_tolerance.chatters of the
unperturbed run.  ``python -m cnf_fuzzy_ros.apps.measure_round_off`` writes it as the
record docs/result_tolerance/sensitivity.json, which test_result_tolerance holds the
tolerances of evaluation/result_tolerance.py against.
"""

from cnf_fuzzy_ros.campaigns import step_response
from cnf_fuzzy_ros.control import cnf_design
from cnf_fuzzy_ros.evaluation.result_tolerance import chatters
from cnf_fuzzy_ros.model.robot_model import load_config
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np

__all__ = ['step_metrics_perturbed', 'measure']

#: Ulps added to e(0) of (joint 1, joint 2) in the step study; (0, 0) is the base run.
STEP_PERTURBATIONS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, -1))
#: The offline configurations measured, and the one-ulp moves of their initial q.
OFFLINE_CONFIGS = ('config/paper.yaml', 'config/tuned.yaml')
OFFLINE_PERTURBATIONS = ((1, 0), (0, -1))
CONTROLLERS = ('cnf', 'af', 'cnf_af1', 'cnf_af2')


def step_metrics_perturbed(variant, with_f, multiple, ulps, config='config/paper.yaml'):
    """
    Return step_response.step_metrics of one step-study run with e(0) moved by ``ulps``.

    ``ulps`` (one int per joint): the initial position moves by that many ulps of the
    joint's step (np.spacing), so e(0) = q(0) - q_target moves by as many of its ulps.
    """
    base = load_config(config, node='sim')
    design = cnf_design.design_from_config(base)
    offset = list(base['reference.offset'])
    steps, _ = step_response.step_sizes(design, multiple, offset)
    controller, extra = step_response.VARIANTS[variant]
    extra = {**extra, **({} if with_f else step_response.NO_UNCERTAINTY)}
    start = [o + k * float(np.spacing(s)) for o, s, k in zip(offset, steps, ulps)]
    cfg = step_response.step_config(config, {}, offset, steps,
                                    {**extra, 'simulation.initial_position': start})
    result = simulate(cfg, controller, step_response.STEP_DURATION)
    return step_response.step_metrics(result.series, design, steps,
                                      cfg['control.torque_limit'])


def _offline_metrics(config, controller, ulps):
    cfg = load_config(config, node='sim', overrides={
        'simulation.initial_position': [k * float(np.spacing(1.0)) for k in ulps]})
    return simulate(cfg, controller, 20.0).summary(cfg)['metrics']


def _flat(record):
    """Yield (key, float) of a metrics dict or step_metrics rows, per-joint lists unrolled."""
    rows = record if isinstance(record, list) else [record]
    for row in rows:
        for key, value in row.items():
            for v in (value if isinstance(value, list) else [value]):
                if isinstance(v, float):
                    yield key, v


def _record(worst, base, other, regime, where):
    for (key, a), (key_b, b) in zip(_flat(base), _flat(other)):
        assert key == key_b
        change = abs(a - b)
        relative = change / max(abs(a), abs(b)) if change else 0.0
        entry = worst.setdefault(f'{key} ({regime})', {'abs': 0.0, 'rel': 0.0})
        if change > entry['abs']:
            entry.update(abs=change, abs_seen_in=where)
        if relative > entry['rel']:
            entry.update(rel=relative, rel_seen_in=where)


def measure(step_multiples=step_response.MULTIPLES, offline=True):
    """
    Return {'quantity (regime)': {'abs', 'rel', 'abs_seen_in', 'rel_seen_in'}}.

    The largest change one ulp made to each quantity over the runs described in the
    module docstring (``offline`` False: the step study alone).
    """
    worst = {}
    for multiple in step_multiples:
        for with_f in (False, True):
            for variant in step_response.VARIANTS:
                base = step_metrics_perturbed(variant, with_f, multiple, (0, 0))
                regime = 'chattering' if chatters({'joints': base}) else 'smooth'
                for ulps in STEP_PERTURBATIONS:
                    other = step_metrics_perturbed(variant, with_f, multiple, ulps)
                    _record(worst, base, other, regime,
                            f'step study {variant}, F {with_f}, {multiple} r_max, '
                            f'e(0) + {ulps} ulp')
    for config in (OFFLINE_CONFIGS if offline else ()):
        for controller in CONTROLLERS:
            base = _offline_metrics(config, controller, (0, 0))
            regime = 'chattering' if chatters({'metrics': base}) else 'smooth'
            for ulps in OFFLINE_PERTURBATIONS:
                _record(worst, base, _offline_metrics(config, controller, ulps), regime,
                        f'{config} {controller} 20 s, q(0) + {ulps} ulp of 1 rad')
    return dict(sorted(worst.items()))
