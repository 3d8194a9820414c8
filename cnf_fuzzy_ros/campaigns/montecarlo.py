"""
Monte Carlo over model error: N runs per controller and configuration, percentiles per joint.

Run i of a campaign (0-based) plays against the plant of ModelError sample i of the
seed (campaigns.distributions: ``default_rng([seed, i])``), the same for every
controller and configuration, so the comparison is paired: each controller meets the
same N perturbed arms.  The runs go through sim.batch_simulation.run_batch in
chunks, in-process, in a pool of local processes or on a Dask cluster
(campaigns.scale_out), and the results do not depend on the chunking or the number of
workers.  Each chunk's results are written to disk as it finishes (campaigns.run_store,
one ``.npy`` row per run), so a campaign's memory does not grow with its run count; the
percentiles and the cases are read back from that file.

Percentiles (p50, p95, p99, max; numpy's linear interpolation) are taken per joint over
the runs that did not diverge; the diverged runs are counted apart.  The worst runs
(highest worst-joint RMS error, and every diverged run) are kept as reproducible cases:
seed, run index, the sampled ModelError and the metrics, which ``--replay`` re-runs
singly through sim.simulation.simulate.
"""

from dataclasses import dataclass
import functools
import hashlib
import json
import math
import os

from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.campaigns.run_store import Items, METRICS, RunStore, StoredRuns
from cnf_fuzzy_ros.campaigns.scale_out import map_runs
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.evaluation.result_tolerance import chatters, tolerance_for
from cnf_fuzzy_ros.model.model_error import ModelError
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import read_parameter_file, shipped_file
from cnf_fuzzy_ros.params.parameter_spec import ConfigError
from cnf_fuzzy_ros.sim.simulation import simulate
import numpy as np

#: METRICS (campaigns.run_store): what is kept of every run, one value per joint.
#: Statistic name -> percentile over the non-diverged runs.
PERCENTILES = (('p50', 50.0), ('p95', 95.0), ('p99', 99.0), ('max', 100.0))
#: Worst non-diverged runs kept as cases per controller and configuration.
WORST_CASES = 5
#: Diverged runs kept as cases per controller and configuration (all are counted).
DIVERGED_CASES = 20


def default_distribution_path():
    """Return config/campaigns/robustness.yaml (parameter_files.shipped_file)."""
    return shipped_file('config', 'campaigns', 'robustness.yaml', option='--distribution')


def _file_digest(path):
    with open(path, 'rb') as stream:
        return hashlib.sha256(stream.read()).hexdigest()


@dataclass(frozen=True)
class ConfigSource:
    """
    One configuration of a campaign as flat parameter values, self-contained.

    ``values`` are the parameter file's values plus the overrides, a URDF file read
    into ``robot_description``, so a worker on another machine needs no file;
    ``label`` names it in the results, ``path`` / ``urdf`` are what the user gave.
    """

    label: str
    path: str
    urdf: str
    values: tuple     # sorted (name, value) pairs, hashable

    def config(self):
        """Return the validated params.schema Config (built once per process)."""
        return _config_of(self.values)

    def as_dict(self):
        """Return label, path, its sha256 and the URDF, for the campaign JSON and cases."""
        return {'label': self.label, 'path': self.path,
                'sha256': _file_digest(self.path) if self.path else None,
                'urdf': self.urdf}


@functools.lru_cache(maxsize=16)
def _config_of(values):
    return make_config({name: list(v) if isinstance(v, tuple) else v for name, v in values})


def _frozen(value):
    return tuple(value) if isinstance(value, list) else value


def config_source(path=None, urdf=None, label=None):
    """
    Read one configuration (parameter file ``path``, arm of ``urdf``); validate it.

    Raises ConfigError (one line per problem) before any run.  A URDF, given here or
    as the file's ``model.urdf``, is read into ``robot_description``.
    """
    values = read_parameter_file(path, node='sim') if path else {}
    if urdf is not None:
        values.update({'model.source': 'urdf', 'model.urdf': urdf})
    urdf_path = values.get('model.urdf') or ''
    if values.get('model.source') == 'urdf' and urdf_path:
        try:
            with open(urdf_path, encoding='utf-8') as stream:
                values['robot_description'] = stream.read()
        except OSError as error:
            given = '--urdf' if urdf is not None else f"{path}: 'model.urdf'"
            raise ConfigError([f'{given} {urdf_path}: cannot be read '
                               f'({error.strerror})']) from None
        values['model.urdf'] = ''
    source = ConfigSource(label or config_label(path), path, urdf_path or None,
                          tuple(sorted((k, _frozen(v)) for k, v in values.items())))
    source.config()     # validate now, before any work
    return source


#: The name of 'no parameter file' in ``--config`` and in the results.
DEFAULTS = 'defaults'


def config_label(path):
    """Return the name of a parameter file in the results: its base name, or 'defaults'."""
    return os.path.splitext(os.path.basename(path))[0] if path else DEFAULTS


@dataclass(frozen=True)
class Campaign:
    """
    What a Monte Carlo campaign runs: (configuration, controller) pairs x ``runs`` runs.

    ``pairs`` holds (index into ``sources``, controller name); ``duration`` [s] is None
    for each configuration's ``simulation.duration``.
    """

    sources: tuple
    pairs: tuple
    runs: int
    duration: float
    seed: int
    distribution: ModelErrorDistribution

    @property
    def n_joints(self):
        """Return the joint count shared by every configuration."""
        return self.sources[0].config().n_joints

    def model_error(self, run):
        """Return ModelError sample ``run`` of the seed (the same for every pair)."""
        return self.distribution.sample_one(self.seed, run, self.n_joints)

    def items(self):
        """Return every (pair index, run index), pair by pair (a lazy :class:`Items`)."""
        return Items(len(self.pairs), self.runs)


def make_campaign(sources, controller, runs, duration, seed, distribution):
    """
    Build and check a Campaign; raises ConfigError before any work.

    ``controller``: a name, several joined by commas ('cnf_af1,cnf_af2'), 'all', or None
    (each configuration's ``control.controller``).
    """
    problems = []
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        problems.append(f'--runs {runs}: must be an integer >= 1')
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        problems.append(f'--duration {duration}: must be > 0')
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f'--seed {seed}: must be an integer >= 0')
    names = list(CONTROLLERS) if controller == 'all' else (
        None if controller is None else [name.strip() for name in controller.split(',')])
    if names is not None and (not all(name in CONTROLLERS for name in names)
                              or len(set(names)) != len(names)):
        problems.append(f'--controller {controller!r}: must be one of '
                        + ', '.join(CONTROLLERS) + ', several of them joined by commas '
                        '(each once), or all')
    joints = {tuple(source.config().joints) for source in sources}
    if len(joints) > 1:
        problems.append('--config: the configurations describe different joints '
                        f'({"; ".join(", ".join(j) for j in sorted(joints))}); a campaign '
                        'compares configurations of one arm')
    labels = [source.label for source in sources]
    if len(set(labels)) != len(labels):
        problems.append(f'--config: two files share a name ({", ".join(labels)}); the '
                        'results name each configuration by its file name')
    if problems:
        raise ConfigError(problems)
    pairs = []
    for index, source in enumerate(sources):
        pairs.extend((index, name) for name in names or [source.config()['control.controller']])
    return Campaign(tuple(sources), tuple(pairs), runs, duration, seed, distribution)


def run_chunk(campaign, chunk):
    """
    Run one chunk of (pair index, run index) items with run_batch; one result per item.

    A result keeps the run's status, :data:`METRICS` and, when diverged, when and why.
    Pure: the same chunk gives the same results on any worker.
    """
    # imported here: the batch kernels compile when loaded, the tables below need none
    from cnf_fuzzy_ros.sim.batch_simulation import run_batch
    configs, names, errors = [], [], []
    for pair, run in chunk:
        source, name = campaign.pairs[pair]
        configs.append(campaign.sources[source].config())
        names.append(name)
        errors.append(campaign.model_error(run))
    entries = run_batch(configs, names, campaign.duration, errors)
    results = []
    for entry in entries:
        result = {'status': entry['status'],
                  'metrics': {key: entry['metrics'][key] for key in METRICS}}
        if entry['status'] != 'ok':
            result['diverged_at'] = entry.get('diverged_at')
            result['reason'] = entry.get('reason', '')
        results.append(result)
    return results


def run_campaign(campaign, chunk_size=50, scheduler=None, progress=None, placement=None,
                 processes=1, path=None):
    """
    Run every run of ``campaign``; returns {pair index: its runs, in run order}.

    Each chunk's results go to a campaigns.run_store.RunStore as the chunk finishes, in
    the ``.npy`` file ``path`` (None: a temporary file, removed with the store); a pair's
    runs are the store's read-only sequence of run dicts.  ``scheduler`` / ``progress`` /
    ``placement`` / ``processes`` as campaigns.scale_out.map_runs.
    """
    store = RunStore(path, len(campaign.pairs), campaign.runs, campaign.n_joints)
    map_runs(functools.partial(run_chunk, campaign), campaign.items(), chunk_size,
             scheduler=scheduler, progress=progress, placement=placement,
             sink=lambda first, chunk, results: store.write(first, results),
             processes=processes)
    store.flush()
    missing = store.missing()
    if missing:
        raise RuntimeError(f'run_campaign: {missing} runs have no result')
    return store.by_pair()


def percentiles(values):
    """
    Return {'p50', 'p95', 'p99', 'max'} -> one value per joint from (runs, n) ``values``.

    ``values`` is a list of per-run lists; a joint with no runs, or a None among its
    values (a metric that does not exist, e.g. after 5 s of a 3 s run), gives None.
    """
    if not values:
        return {name: None for name, _ in PERCENTILES}
    n_joints = len(values[0])
    columns = [[run[j] for run in values] for j in range(n_joints)]
    stats = {}
    for name, q in PERCENTILES:
        stats[name] = [None if any(v is None for v in column)
                       else float(np.percentile(np.asarray(column, dtype=float), q))
                       for column in columns]
    return stats


def pair_statistics(runs):
    """Return (runs, diverged, {metric: percentiles}) of one pair's runs."""
    if isinstance(runs, StoredRuns):
        store, pair = runs.store, runs.pair
        ok = store.ok(pair)
        stats = {}
        for key in METRICS:
            columns = [store.column(pair, key, j, ok) for j in range(store.n_joints)]
            stats[key] = column_percentiles(columns, int(ok.sum()))
        return len(runs), len(runs) - int(ok.sum()), stats
    ok = [run['metrics'] for run in runs if run['status'] == 'ok']
    return len(runs), len(runs) - len(ok), {key: percentiles([m[key] for m in ok])
                                            for key in METRICS}


def column_percentiles(columns, count):
    """
    Return :func:`percentiles` from per-joint columns: [(values, all present), ...].

    ``count`` is the number of runs (0: every statistic None); a joint with a missing
    value gives None, as in :func:`percentiles`.
    """
    if not count:
        return {name: None for name, _ in PERCENTILES}
    return {name: [float(np.percentile(values, q)) if present else None
                   for values, present in columns] for name, q in PERCENTILES}


def summarise(campaign, by_pair):
    """
    Return the ``results`` list of the campaign JSON, one entry per pair.

    ``by_pair``: run_campaign's mapping (read column by column from its file), or lists
    of run dicts.
    """
    results = []
    for p, (source, name) in enumerate(campaign.pairs):
        runs, diverged, stats = pair_statistics(by_pair[p])
        results.append({
            'controller': name, 'config': campaign.sources[source].label,
            'runs': runs, 'diverged': diverged, 'metrics': stats})
    return results


def worst_cases(campaign, by_pair, command_prefix):
    """
    Return the reproducible cases: per pair the worst non-diverged runs, then the diverged.

    Each case: its number, controller, configuration, run index, seed, the sampled
    ModelError (as_dict), status, metrics and the command that replays it.
    """
    cases = []
    for p, (source, name) in enumerate(campaign.pairs):
        runs = by_pair[p]
        ok = sorted((i for i, run in enumerate(runs) if run['status'] == 'ok'),
                    key=lambda i: (-max(runs[i]['metrics']['rms_error']), i))
        diverged = [i for i, run in enumerate(runs) if run['status'] != 'ok']
        chosen = [(i, f'worst RMS #{rank + 1}') for rank, i in enumerate(ok[:WORST_CASES])]
        chosen += [(i, 'diverged') for i in diverged[:DIVERGED_CASES]]
        for run, why in chosen:
            number = len(cases) + 1
            cases.append({
                'case': number, 'why': why, 'controller': name,
                'config': campaign.sources[source].as_dict(), 'duration': campaign.duration,
                'seed': campaign.seed, 'run': run,
                'model_error': campaign.model_error(run).as_dict(), **runs[run],
                'command': f'{command_prefix} --case {number}'})
    return cases


def replay_case(case):
    """
    Re-run one case singly (sim.simulation.simulate); returns its run entry.

    The configuration is read again from its file (and URDF); ``config_changed`` in the
    entry says whether the file's sha256 differs from the one recorded.
    """
    recorded = case['config']
    source = config_source(recorded.get('path'), recorded.get('urdf'), recorded.get('label'))
    cfg = source.config()
    error = ModelError.from_dict(case['model_error'])
    entry = simulate(cfg, case['controller'], case.get('duration'),
                     model_error=error).summary(cfg)
    entry['config_changed'] = source.as_dict()['sha256'] != recorded.get('sha256')
    return entry


def metric_differences(recorded, replayed):
    """
    Return the (metric, joint, recorded, replayed) that differ beyond their tolerance.

    The tolerance is evaluation/result_tolerance's for the recorded run's regime: 1e-9 for a
    smooth run, the measured round-off spread for a chattering one (a replay on another
    processor is not bit for bit).
    """
    chattering = chatters({'metrics': recorded})
    differences = []
    for key in (key for key in METRICS if key in recorded):   # (older records: fewer)
        tolerance = tolerance_for(key, chattering)
        for j, (a, b) in enumerate(zip(recorded[key], replayed[key])):
            same = (a is None and b is None) or (
                a is not None and b is not None and tolerance.holds(a, b))
            if not same:
                differences.append((key, j, a, b))
    return differences


def campaign_json(document):
    """Return the campaign JSON text (no NaN: a missing value is null)."""
    return json.dumps(document, indent=2, allow_nan=False) + '\n'
