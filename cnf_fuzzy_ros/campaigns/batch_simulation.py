"""
Batch simulation: many closed-loop runs of core.simulation, one entry per run.

:func:`run_batch` returns for each run what ``simulation.simulate(cfg, controller,
duration, model_error=me).summary(cfg)`` returns (controller, joints, status, every
metric of core.metrics.compute_metrics, and diverged_at / reason for a diverged run),
to 1e-9 (docs/campaigns.md, "Batch equivalence").  Runs the compiled kernel does not
cover go through simulate itself; a caller never depends on which path ran.
"""

from cnf_fuzzy_ros.core.controllers import CONTROLLERS
from cnf_fuzzy_ros.core.simulation import simulate

__all__ = ['run_batch']


def _per_run(value, runs, what):
    """Return ``value`` as a list of ``runs`` entries (one given for each run)."""
    values = list(value)
    if len(values) != runs:
        raise ValueError(f'run_batch: {len(values)} {what} for {runs} configurations '
                         '(rule: one per run)')
    return values


def run_batch(configs, controller=None, duration=None, model_errors=None):
    """
    Run every configuration's closed loop; returns one run entry (a dict) per run.

    ``configs``: core.schema Config objects, one per run (gains, gamma, rho ... may
    differ; the same arm, joints and control rate for all).  ``controller``: None (each
    config's ``control.controller``), a name, or one name per run.  ``duration`` [s]:
    None for each config's ``simulation.duration``.  ``model_errors``: None or one
    core.model_error.ModelError (or None) per run.
    """
    configs = list(configs)
    runs = len(configs)
    if controller is None or isinstance(controller, str):
        names = [controller or cfg['control.controller'] for cfg in configs]
    else:
        names = _per_run(controller, runs, 'controller names')
    unknown = sorted({name for name in names if name not in CONTROLLERS})
    if unknown:
        raise ValueError(f'run_batch: unknown controller(s) {", ".join(unknown)} (rule: one '
                         f'of {", ".join(CONTROLLERS)})')
    if model_errors is None:
        errors = [None] * runs
    else:
        errors = _per_run(model_errors, runs, 'model errors')
    return [simulate(cfg, name, duration, model_error=error).summary(cfg)
            for cfg, name, error in zip(configs, names, errors)]
