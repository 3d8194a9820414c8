"""
Monte Carlo over model error: N runs per controller and configuration, percentiles per joint.

Run i of a campaign (0-based) plays against the plant of ModelError sample i of the
seed (campaigns.distributions: ``default_rng([seed, i])``), the same for every
controller and configuration, so the comparison is paired: each controller meets the
same N perturbed arms.  The runs go through campaigns.batch_simulation.run_batch in
chunks, in-process or on a Dask cluster (campaigns.scale_out), and the results do not
depend on the chunking or the number of workers.

Percentiles (p50, p95, p99, max; numpy's linear interpolation) are taken per joint over
the runs that did not diverge; the diverged runs are counted apart.  The worst runs
(highest worst-joint RMS error, and every diverged run) are kept as reproducible cases:
seed, run index, the sampled ModelError and the metrics, which ``--replay`` re-runs
singly through core.simulation.simulate.
"""

from dataclasses import dataclass
import functools
import hashlib
import io
import json
import math
import os

from cnf_fuzzy_ros.campaigns.distributions import ModelErrorDistribution
from cnf_fuzzy_ros.campaigns.scale_out import map_runs
from cnf_fuzzy_ros.core.controllers import CONTROLLERS
from cnf_fuzzy_ros.core.model_error import ModelError
from cnf_fuzzy_ros.core.result_tolerance import chatters, tolerance_for
from cnf_fuzzy_ros.core.schema import ConfigError, make_config, read_parameter_file
from cnf_fuzzy_ros.core.schema import shipped_file
from cnf_fuzzy_ros.core.simulation import simulate
import numpy as np

#: Metrics of every run kept by a campaign (core.metrics names, one value per joint).
METRICS = ('rms_error', 'max_abs_error_after_5s', 'torque_total_variation',
           'torque_limit_fraction')
#: Statistic name -> percentile over the non-diverged runs.
PERCENTILES = (('p50', 50.0), ('p95', 95.0), ('p99', 99.0), ('max', 100.0))
#: Worst non-diverged runs kept as cases per controller and configuration.
WORST_CASES = 5
#: Diverged runs kept as cases per controller and configuration (all are counted).
DIVERGED_CASES = 20


def default_distribution_path():
    """Return config/campaigns/robustness.yaml (schema.shipped_file)."""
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
        """Return the validated core.schema Config (built once per process)."""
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
        """Return every (pair index, run index), pair by pair."""
        return [(p, i) for p in range(len(self.pairs)) for i in range(self.runs)]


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
    from cnf_fuzzy_ros.campaigns.batch_simulation import run_batch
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


def run_campaign(campaign, chunk_size=50, scheduler=None, progress=None):
    """
    Run every run of ``campaign``; returns {pair index: [run result, ...]} in run order.

    ``scheduler`` / ``progress`` as campaigns.scale_out.map_runs.
    """
    items = campaign.items()
    results = map_runs(functools.partial(run_chunk, campaign), items, chunk_size,
                       scheduler=scheduler, progress=progress)
    by_pair = {p: [] for p in range(len(campaign.pairs))}
    for (pair, _), result in zip(items, results):
        by_pair[pair].append(result)
    return by_pair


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


def summarise(campaign, by_pair):
    """Return the ``results`` list of the campaign JSON, one entry per pair."""
    results = []
    for p, (source, name) in enumerate(campaign.pairs):
        runs = by_pair[p]
        ok = [run['metrics'] for run in runs if run['status'] == 'ok']
        results.append({
            'controller': name, 'config': campaign.sources[source].label,
            'runs': len(runs), 'diverged': len(runs) - len(ok),
            'metrics': {key: percentiles([m[key] for m in ok]) for key in METRICS}})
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
    Re-run one case singly (core.simulation.simulate); returns its run entry.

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

    The tolerance is core/result_tolerance's for the recorded run's regime: 1e-9 for a
    smooth run, the measured round-off spread for a chattering one (a replay on another
    processor is not bit for bit).
    """
    chattering = chatters({'metrics': recorded})
    differences = []
    for key in METRICS:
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


# ---- report: tables and figures ---------------------------------------------------------

#: Metric -> (label, unit) in tables and figures.
METRIC_LABELS = {'rms_error': ('RMS e', 'rad'),
                 'max_abs_error_after_5s': ('max |e| after 5 s', 'rad'),
                 'torque_total_variation': ('TV(tau)', 'N*m'),
                 'torque_limit_fraction': ('torque-limit fraction', '')}


def result_label(result, several_configs):
    """Return a result's name: its controller, 'config [controller]' with several configs."""
    return (f"{result['config']} [{result['controller']}]" if several_configs
            else result['controller'])


def _cell(value, spec='.4g'):
    return '-' if value is None else f'{value:{spec}}'


def percentile_markdown(document, key):
    """Markdown table of one metric: a row per result and joint, p50 / p95 / p99 / max."""
    joints = document['campaign']['joints']
    label, unit = METRIC_LABELS[key]
    label = label.replace('|', '\\|')
    lines = [f'| config | controller | runs ok | joint | {label} p50 | p95 | p99 | max'
             + (f' [{unit}]' if unit else '') + ' |', '|---|---|---|---|---|---|---|---|']
    for result in document['results']:
        stats = result['metrics'][key]
        for j, joint in enumerate(joints):
            first = j == 0
            cells = [_cell(stats[name][j] if stats[name] else None) for name, _ in PERCENTILES]
            lines.append(f"| {result['config'] if first else ''} | "
                         f"{result['controller'] if first else ''} | "
                         f"{result['runs'] - result['diverged'] if first else ''} | {joint} | "
                         + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def robustness_markdown(document, goal_rms=0.03):
    """
    Markdown summary of a campaign: a row per result, RMS p50 / p95 / max per joint.

    Cells list one value per joint, in the campaign's joint order; the last column says
    whether p95 RMS <= ``goal_rms`` [rad] on every joint with no diverged run.
    """
    lines = ['| config | controller | runs | diverged | RMS e p50 [rad] | RMS e p95 [rad] | '
             f'RMS e max [rad] | p95 <= {goal_rms:g} rad, 0 diverged |',
             '|---|---|---|---|---|---|---|---|']
    for result in document['results']:
        rms = result['metrics']['rms_error']

        def joints(name):
            return ', '.join(_cell(v, '.4f') for v in rms[name]) if rms[name] else '-'
        met = (result['diverged'] == 0 and rms['p95'] is not None
               and all(v is not None and v <= goal_rms for v in rms['p95']))
        lines.append(f"| {result['config']} | {result['controller']} | {result['runs']} | "
                     f"{result['diverged']} | {joints('p50')} | {joints('p95')} | "
                     f"{joints('max')} | {'yes' if met else 'no'} |")
    return '\n'.join(lines) + '\n'


def cases_markdown(cases):
    """Markdown table of the reproducible cases, with the command that replays each."""
    lines = ['| case | config | controller | run | why | worst-joint RMS e [rad] | replay |',
             '|---|---|---|---|---|---|---|']
    for case in cases:
        worst = max(case['metrics']['rms_error'])
        lines.append(f"| {case['case']} | {case['config']['label']} | {case['controller']} | "
                     f"{case['run']} | {case['why']} | {worst:.4g} | `{case['command']}` |")
    return '\n'.join(lines) + '\n'


def report_markdown(document, cases, figures):
    """Return report.md of a campaign: the setting, the tables, the cases, the figures."""
    lines = ['# Monte Carlo over model error', '', campaign_caption(document),
             'Run i of every controller and configuration meets the same sampled model '
             "error (paired). Percentiles use numpy's linear interpolation; the diverged "
             'runs are counted in "diverged".', '',
             '## Summary', '', robustness_markdown(document)]
    for key in METRICS:
        lines += [f'## {METRIC_LABELS[key][0]}', '', percentile_markdown(document, key)]
    lines += ['## Reproducible cases (cases.json)', '',
              f'Per controller and configuration the {WORST_CASES} runs of highest '
              f'worst-joint RMS error and the diverged runs (at most {DIVERGED_CASES}).', '',
              cases_markdown(cases), '## Figures', '',
              'ECDF (left) and histogram (right) of each metric over the non-diverged '
              'runs, one row per joint.', '']
    lines += [f'![{name}]({name})' + '\n' for name in figures]
    return '\n'.join(lines)


def _duration_text(campaign):
    duration = campaign['duration']
    return "each configuration's duration" if duration is None else f'{duration:g} s each'


def draw_figures(document, by_pair, out_dir):
    """
    Draw ECDF and histogram figures, one PNG per metric (rows: joints); returns the names.

    Each (configuration, controller) is one line, the controller's colour of the paper
    figures, a line style per configuration; log axes where a metric spans > 20x.
    """
    from cnf_fuzzy_ros.report.figures import _color, _pyplot
    pyplot = _pyplot()
    from matplotlib.ticker import NullFormatter
    joints = document['campaign']['joints']
    configs = sorted({r['config'] for r in document['results']},
                     key=[r['config'] for r in document['results']].index)
    styles = ('-', '--', ':', '-.')
    names = []
    for key in METRICS:
        label, unit = METRIC_LABELS[key]
        fig, axes = pyplot.subplots(len(joints), 2, figsize=(10, 0.8 + 2.1 * len(joints)),
                                    squeeze=False)
        fig.suptitle(f'{label} over {document["campaign"]["runs"]} runs (non-diverged)')
        for j, joint in enumerate(joints):
            samples = []
            for p, result in enumerate(document['results']):
                values = [run['metrics'][key][j] for run in by_pair[p]
                          if run['status'] == 'ok' and run['metrics'][key][j] is not None]
                samples.append(np.sort(np.asarray(values, dtype=float)))
            present = [s for s in samples if s.size]
            low = min((s[0] for s in present), default=0.0)
            high = max((s[-1] for s in present), default=1.0)
            log = low > 0.0 and high > 20.0 * low
            edges = (np.geomspace(low, high, 31) if log else
                     np.linspace(low, high if high > low else low + 1.0, 31))
            for p, (result, values) in enumerate(zip(document['results'], samples)):
                if not values.size:
                    continue
                name = result_label(result, len(configs) > 1)
                color = _color(name, p)
                style = styles[configs.index(result['config']) % len(styles)]
                axes[j, 0].step(np.concatenate([values[:1], values]),
                                np.arange(values.size + 1) / values.size, where='post',
                                color=color, ls=style, lw=1.1, label=name)
                axes[j, 1].hist(values, bins=edges, histtype='step', color=color, ls=style,
                                lw=1.1)
            for ax in axes[j]:
                ax.grid(True, alpha=0.3)
                if log:
                    ax.set_xscale('log')
                    ax.xaxis.set_minor_formatter(NullFormatter())   # labels would overlap
            axes[j, 0].set_ylim(0.0, 1.02)
            axes[j, 0].set_ylabel(f'{joint}: ECDF')
            axes[j, 1].set_ylabel('runs')
        for ax in axes[-1]:
            ax.set_xlabel(f'{label}' + (f' [{unit}]' if unit else ''))
        if axes[0, 0].get_legend_handles_labels()[0]:
            axes[0, 0].legend(fontsize=7, loc='lower right')
        fig.tight_layout()
        name = f'{key}.png'
        _save_small_png(fig, os.path.join(out_dir, name))
        pyplot.close(fig)
        names.append(name)
    return names


def _save_small_png(fig, path):
    """Save ``fig`` as a 64-colour PNG: line plots lose nothing, the file a third the size."""
    from PIL import Image       # matplotlib's own dependency
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=72)
    buffer.seek(0)
    with Image.open(buffer) as image:
        image.convert('RGB').quantize(colors=64).save(path, optimize=True)


def distribution_text(distribution):
    """Return a distribution mapping as text: 'inertia_scale uniform [0.8, 1.2]; ...'."""
    parts = []
    for name, spec in distribution.items():
        (kind, params), = spec.items()
        shown = ', '.join(f'{v:g}' for v in params) if isinstance(params, list) else f'{params:g}'
        parts.append(f'{name} {kind} [{shown}]' if isinstance(params, list)
                     else f'{name} {kind} {shown}')
    return '; '.join(parts) or 'none (nominal plant)'


def campaign_caption(document):
    """Return one Markdown paragraph saying what a campaign ran, from its JSON."""
    campaign = document['campaign']
    return (f"{campaign['runs']} runs per controller and configuration, "
            f"{_duration_text(campaign)}, seed {campaign['seed']}, arm {campaign['arm']} "
            f"(joints {', '.join(campaign['joints'])}); model error: "
            f"{distribution_text(campaign['distribution'])}; configurations: "
            + '; '.join(_config_text(c) for c in campaign['configs'])
            + '. Percentiles over the non-diverged runs; cells list one value per joint. '
            f"Produced by `{campaign['command']}`: ran {_where(campaign)}.\n")


def _where(campaign):
    """Where and how long the campaign ran, as its JSON says (ran_on, wall_time_s)."""
    wall = campaign.get('wall_time_s')
    return f"{campaign.get('ran_on', 'where not recorded')}" + (
        '' if wall is None else f', {wall:.1f} s wall')


def _config_text(config):
    if not config['path']:
        return f"{config['label']} = no parameter file (the defaults)"
    return f"{config['label']} = {config['path']} (sha256 {config['sha256'][:12]})"
