"""
One offline closed-loop run per (configuration, controller, duration, dt) in a test session.

Several tests read the same deterministic run: test_claims' 200 s theta runs of the paper
configuration are the long runs of the committed docs/offline_paper report, which
test_generated_docs reproduces.  ``simulate`` here is sim.simulation.simulate with the
result kept under a key of every configuration value, so the second test reads the
first one's result instead of running the 200 s again.  A run with another uncertainty
or a model error is not kept (its objects are not part of the key).
"""

import json

from cnf_fuzzy_ros.sim import simulation

_RUNS = {}


def run_key(cfg, controller=None, duration=None, dt=None):
    """Return the key of a run: every configuration value, the controller, duration, dt."""
    name = controller or cfg['control.controller']
    dt = float(dt if dt is not None else cfg.dt)
    duration = float(duration if duration is not None else cfg['simulation.duration'])
    values = json.dumps(sorted(cfg.items()), default=repr)
    return values, name, duration, dt


def simulate(cfg, controller=None, duration=None, dt=None, uncertainty=None,
             model_error=None):
    """Run sim.simulation.simulate once per key in this process; return its result."""
    if uncertainty is not None or model_error is not None:
        return simulation.simulate(cfg, controller, duration, dt, uncertainty, model_error)
    key = run_key(cfg, controller, duration, dt)
    if key not in _RUNS:
        _RUNS[key] = simulation.simulate(cfg, controller, duration, dt)
    return _RUNS[key]
