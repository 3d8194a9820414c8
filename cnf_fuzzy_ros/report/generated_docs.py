"""
The generated tables of README.md and docs/: which document holds which, and their markers.

A block in a document of :data:`DOC_BLOCKS` sits between two markers::

    <!-- generated: NAME (python -m cnf_fuzzy_ros.apps.regenerate_docs) -->
    ...
    <!-- end generated: NAME -->

and :data:`DOC_BLOCKS` says, per document, which blocks it holds and how each is
rendered from the committed record files under the repository root (the renderers are
report.result_tables' and report.benchmark_tables').  ``apps.regenerate_docs`` rewrites
the records and then the blocks; test/unit/test_generated_docs.py renders every block
from the committed files and compares it with the document.
"""

import os
import re

from cnf_fuzzy_ros.campaigns.torque_bound import BOUNDS as TUNER_TARGET
from cnf_fuzzy_ros.report.adaptation_tables import sag_table, wrong_model_table
from cnf_fuzzy_ros.report.benchmark_tables import bag_measurement_table, benchmark_table
from cnf_fuzzy_ros.report.benchmark_tables import campaign_throughput_table, mujoco_speed_table
from cnf_fuzzy_ros.report.benchmark_tables import sim_speed_table
from cnf_fuzzy_ros.report.drive_study_report import drive_study_block
from cnf_fuzzy_ros.report.result_tables import arm_structures_table, fault_table
from cnf_fuzzy_ros.report.result_tables import montecarlo_table, offline_claims
from cnf_fuzzy_ros.report.result_tables import offline_metrics, set_point_design_table
from cnf_fuzzy_ros.report.result_tables import step_study_guarantee, step_study_runs
from cnf_fuzzy_ros.report.result_tables import STEP_STUDY_JSON, step_study_verdicts
from cnf_fuzzy_ros.report.result_tables import summary_table, torque_bound_table
from cnf_fuzzy_ros.report.result_tables import TORQUE_BOUND_JSON, tuning_front_table
from cnf_fuzzy_ros.report.result_tables import tuning_table
from cnf_fuzzy_ros.safety.lifecycle_outputs import table_markdown

COMMAND = 'python -m cnf_fuzzy_ros.apps.regenerate_docs'
_BLOCK = re.compile(r'(<!-- generated: (?P<name>[a-z0-9_]+) \([^)]*\) -->\n)(?P<body>.*?)'
                    r'(<!-- end generated: (?P=name) -->)', re.S)

#: The records the README's and the offline results' tables are made from.
OFFLINE_PAPER = 'docs/offline_paper/metrics.json'
OFFLINE_TUNED = 'docs/offline_tuned/metrics.json'

#: Generated blocks per document: path under the root -> {name: renderer(root)}, in the
#: document's order.  A name may appear in two documents (the same table twice).
DOC_BLOCKS = {
    'README.md': {
        'summary': summary_table({'paper': OFFLINE_PAPER, 'tuned': OFFLINE_TUNED}),
    },
    'docs/results_offline.md': {
        'offline_paper_metrics': offline_metrics(OFFLINE_PAPER),
        'offline_paper_claims': offline_claims(OFFLINE_PAPER),
        'offline_tuned_metrics': offline_metrics(OFFLINE_TUNED),
    },
    'docs/own_robot.md': {
        'offline_paper_structures': arm_structures_table({
            'paper': OFFLINE_PAPER,
            'per_joint': 'docs/offline_paper_per_joint/metrics.json'}),
        'offline_ur5e': arm_structures_table({
            'paper': 'docs/offline_ur5e/metrics.json',
            'per_joint': 'docs/offline_ur5e_per_joint/metrics.json'}),
    },
    'docs/real_robot.md': {'faults': fault_table, 'lifecycle_outputs': table_markdown},
    'docs/results_set_point.md': {
        'cnf_design_paper': set_point_design_table('docs/cnf_design/paper.json'),
        'step_study_guarantee': step_study_guarantee(STEP_STUDY_JSON),
        'step_study_verdicts': step_study_verdicts(STEP_STUDY_JSON),
        'step_study_runs': step_study_runs(STEP_STUDY_JSON),
    },
    'docs/results_tuning.md': {
        'tuning': tuning_table('docs/tuning/results.json', OFFLINE_PAPER, 'paper'),
        'tuning_torque_limit': tuning_table('docs/tuning_torque_limit/results.json',
                                            OFFLINE_PAPER, 'paper', targets=TUNER_TARGET),
        'montecarlo_torque_limit': montecarlo_table(
            'docs/tuning_torque_limit/montecarlo/montecarlo.json'),
        'torque_bound': torque_bound_table,
        'tuning_ur5e': tuning_table('docs/tuning_ur5e/results.json',
                                    'docs/offline_ur5e/metrics.json', 'any-arm defaults'),
    },
    'docs/tuning.md': {
        'tuning_front': tuning_front_table('docs/tuning_front/results.json'),
    },
    'docs/results_montecarlo.md': {
        'montecarlo_paper': montecarlo_table('docs/montecarlo/montecarlo.json'),
        'montecarlo_ur5e': montecarlo_table('docs/montecarlo_ur5e/montecarlo.json'),
    },
    'docs/results_benchmarks.md': {
        'benchmarks': benchmark_table,
        'campaign_throughput': campaign_throughput_table,
        'sim_speed': sim_speed_table,
    },
    'docs/bags.md': {'bag_measurements': bag_measurement_table},
    'docs/drive_study.md': {'drive_study': drive_study_block},
    'docs/mujoco.md': {'mujoco_speed': mujoco_speed_table},
    'docs/drive_and_adaptation.md': {'adaptation_sag': sag_table,
                                     'adaptation_wrong_model': wrong_model_table},
}

#: Every block by name: name -> renderer(root), whichever document holds it.
BLOCKS = {name: render for blocks in DOC_BLOCKS.values() for name, render in blocks.items()}

__all__ = ['BLOCKS', 'COMMAND', 'DOC_BLOCKS', 'TORQUE_BOUND_JSON', 'benchmark_table',
           'blocks_in', 'document_of', 'regenerate_blocks', 'render_blocks',
           'replace_blocks', 'torque_bound_table', 'tuning_table']


def document_of(name):
    """Return the first document of :data:`DOC_BLOCKS` that holds block ``name``."""
    return next(path for path, blocks in DOC_BLOCKS.items() if name in blocks)


def blocks_in(text):
    """Return {name: body} of the generated blocks in a document's text."""
    return {m.group('name'): m.group('body') for m in _BLOCK.finditer(text)}


def render_blocks(root, names=None, blocks=None):
    """Return {name: body} rendered from the committed result files under ``root``."""
    blocks = BLOCKS if blocks is None else blocks
    return {name: blocks[name](root) for name in (names or blocks)}


def replace_blocks(text, bodies):
    """Return ``text`` with each named block's body replaced; unknown names raise KeyError."""
    missing = set(bodies) - set(blocks_in(text))
    if missing:
        raise KeyError('no generated block ' + ', '.join(sorted(missing)))

    def sub(match):
        name = match.group('name')
        if name not in bodies:
            return match.group(0)
        return match.group(1) + bodies[name] + match.group(4)
    return _BLOCK.sub(sub, text)


def regenerate_blocks(root):
    """Re-render every generated block of every document of :data:`DOC_BLOCKS` in place."""
    changed = False
    for name, blocks in DOC_BLOCKS.items():
        path = os.path.join(root, name)
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
        updated = replace_blocks(text, render_blocks(root, blocks=blocks))
        if updated != text:
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(updated)
            changed = True
    return changed
