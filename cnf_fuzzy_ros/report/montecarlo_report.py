"""
The report of a Monte Carlo campaign (campaigns/montecarlo.py): tables, figures, report.md.

Everything here is drawn from the campaign JSON (and, for the figures, the runs' results
per pair), so a committed campaign renders again without rerunning it.
"""

import io
import os

from cnf_fuzzy_ros.campaigns.montecarlo import DIVERGED_CASES, METRICS, PERCENTILES
from cnf_fuzzy_ros.campaigns.montecarlo import WORST_CASES
from cnf_fuzzy_ros.report.figures import load_pyplot, run_color
from cnf_fuzzy_ros.report.markdown import cell
import numpy as np

#: Metric -> (label, unit) in tables and figures.
METRIC_LABELS = {'rms_error': ('RMS e', 'rad'),
                 'max_abs_error_after_5s': ('max |e| after 5 s', 'rad'),
                 'torque_total_variation': ('TV(tau)', 'N*m'),
                 'torque_limit_fraction_after_start': ('at the torque limit after the start '
                                                       'window (fraction)', ''),
                 'torque_limit_ticks_in_start': ('ticks at the torque limit in the start '
                                                 'window', ''),
                 'torque_limit_fraction': ('at the torque limit, whole run (old measure)',
                                           '')}


def shown_metrics(document):
    """Return the METRICS the campaign's record holds (an older record has fewer)."""
    results = document['results']
    return [key for key in METRICS if all(key in r['metrics'] for r in results)]


def result_label(result, several_configs):
    """Return a result's name: its controller, 'config [controller]' with several configs."""
    return (f"{result['config']} [{result['controller']}]" if several_configs
            else result['controller'])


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
            cells = [cell(stats[name][j] if stats[name] else None) for name, _ in PERCENTILES]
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
            return ', '.join(cell(v, '.4f') for v in rms[name]) if rms[name] else '-'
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
    for key in shown_metrics(document):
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
    pyplot = load_pyplot()
    from matplotlib.ticker import NullFormatter
    joints = document['campaign']['joints']
    configs = sorted({r['config'] for r in document['results']},
                     key=[r['config'] for r in document['results']].index)
    styles = ('-', '--', ':', '-.')
    names = []
    for key in shown_metrics(document):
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
                color = run_color(name, p)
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
        per_joint = bool(spec.get('per_joint'))
        (kind, params), = ((k, v) for k, v in spec.items() if k != 'per_joint')
        shown = ', '.join(f'{v:g}' for v in params) if isinstance(params, list) else f'{params:g}'
        text = (f'{name} {kind} [{shown}]' if isinstance(params, list)
                else f'{name} {kind} {shown}')
        parts.append(text + (' per joint' if per_joint else ''))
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
