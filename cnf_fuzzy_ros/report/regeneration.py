"""
The committed records under docs/: which command made each, and rerunning them.

Each record names the command that made it (``provenance``, :func:`stamp`).  The tables
here (:data:`OFFLINE_REPORTS`, :data:`STEP_STUDIES`, :data:`MONTECARLO_CAMPAIGNS`,
:data:`TUNING_REPORTS`, :data:`TORQUE_BOUND_DIR`) say which folder holds which record and
with which arguments it is made.  The command lines are above this layer, so a function
that reruns one is given ``run(program, argv) -> exit code``: apps.regenerate_docs passes
its in-process runner (cnf_fuzzy_sim, cnf_fuzzy_design, cnf_fuzzy_montecarlo); the
benchmarks and the fault scenarios run as their own processes.
"""

import glob
import json
import os
import shlex
import subprocess
import sys

from cnf_fuzzy_ros.report.tuning_report import write_report


#: (output folder, cnf_fuzzy_sim arguments) of the committed offline reports.  The UR5e
#: runs use only its URDF (the any-arm defaults) and skip the paper's 200 s theta runs.
OFFLINE_REPORTS = (
    ('docs/offline_paper', ('--config', 'config/paper.yaml')),
    ('docs/offline_tuned', ('--config', 'config/tuned.yaml')),
    ('docs/offline_paper_per_joint', ('--config', 'config/paper.yaml', '--theta-horizon', '0',
                                      '--set', 'fuzzy.structure=per_joint')),
    ('docs/offline_ur5e', ('--urdf', 'config/robots/ur5e.urdf', '--theta-horizon', '0')),
    ('docs/offline_ur5e_per_joint', ('--urdf', 'config/robots/ur5e.urdf', '--theta-horizon',
                                     '0', '--set', 'fuzzy.structure=per_joint')),
)


def offline_report_args(out_dir, arguments):
    """
    Return the cnf_fuzzy_sim arguments that produce one committed offline report.

    Without report.html: it holds plotly.js (megabytes per report); the series files are
    left out too (regenerate_offline).
    """
    return [*arguments, '--controller', 'all', '--out', out_dir, '--no-html']


def stamp(path, command, dump=None):
    """
    Add to the JSON record ``path`` what made it: ``provenance`` {command, commit, machine}.

    The commit and the machine (platform, processor, CPUs, Python, date) are those of this
    run (evaluation.provenance.machine_block); drift tests ignore the block
    (result_tolerance.MACHINE_KEYS): it describes the run, not the result.  ``dump``
    (document -> text), when given, writes the record in its own layout (e.g. a tuner's
    results, one line per trial: campaigns.tuning_results.dump_results).
    """
    from cnf_fuzzy_ros.evaluation.provenance import git_commit, machine_block
    with open(path, encoding='utf-8') as stream:
        document = json.load(stream)
    document['provenance'] = {'command': command, 'commit': git_commit(),
                              'machine': machine_block()}
    with open(path, 'w', encoding='utf-8') as stream:
        if dump is not None:
            stream.write(dump(document))
            return
        json.dump(document, stream, indent=2, allow_nan=False)
        stream.write('\n')


def regenerate_offline(root, run):
    """Rewrite docs/offline_*: run cnf_fuzzy_sim in ``root``, drop the series files."""
    for out_dir, arguments in OFFLINE_REPORTS:
        argv = offline_report_args(out_dir, arguments)
        code = run('cnf_fuzzy_sim', argv)
        if code:
            raise SystemExit(f'regenerate_docs: cnf_fuzzy_sim failed for {out_dir} ({code})')
        stamp(os.path.join(root, out_dir, 'metrics.json'), 'cnf_fuzzy_sim ' + shlex.join(argv))
        for path in glob.glob(os.path.join(root, out_dir, '*.npz')):
            os.remove(path)


#: The committed cnf_fuzzy_tune results (their commands are in results.json).
TUNING_REPORTS = ('docs/tuning', 'docs/tuning_ur5e', 'docs/tuning_torque_limit',
                  'docs/tuning_front')


def regenerate_tuning_reports(root):
    """Re-render report.md and the plots of each tuning result from its results.json."""
    for out_dir in TUNING_REPORTS:
        with open(os.path.join(root, out_dir, 'results.json'), encoding='utf-8') as stream:
            write_report(json.load(stream), os.path.join(root, out_dir))


#: (output folder, cnf_fuzzy_sim arguments) of the committed step studies (--scenario steps).
STEP_STUDIES = (
    ('docs/step_study/paper', ('--config', 'config/paper.yaml')),
    ('docs/step_study/ur5e', ('--urdf', 'config/robots/ur5e.urdf')),
)


def regenerate_set_point_design(root, run):
    """Rewrite docs/cnf_design (cnf_fuzzy_design) and docs/step_study (--scenario steps)."""
    for out_dir in ('docs/cnf_design', *(out for out, _ in STEP_STUDIES)):
        os.makedirs(os.path.join(root, out_dir), exist_ok=True)
    argv = ['--config', 'config/paper.yaml', '--json', 'docs/cnf_design/paper.json', '--out',
            'docs/cnf_design']
    code = run('cnf_fuzzy_design', argv)
    if code:
        raise SystemExit(f'regenerate_docs: cnf_fuzzy_design failed ({code})')
    stamp(os.path.join(root, 'docs/cnf_design/paper.json'), 'cnf_fuzzy_design '
          + shlex.join(argv))
    drop_page(root, 'docs/cnf_design')
    for out_dir, arguments in STEP_STUDIES:
        argv = ['--scenario', 'steps', *arguments, '--out', out_dir, '--json',
                os.path.join(out_dir, 'steps.json')]
        code = run('cnf_fuzzy_sim', argv)
        if code:
            raise SystemExit(f'regenerate_docs: the step study failed for {out_dir} ({code})')
        stamp(os.path.join(root, out_dir, 'steps.json'), 'cnf_fuzzy_sim ' + shlex.join(argv))


#: (output folder, cnf_fuzzy_montecarlo arguments) of the committed campaigns.  The UR5e:
#: its any-arm defaults beside config/tuned_ur5e.yaml, fewer and shorter runs (each goes
#: through the single-run simulator).  The torque-limit study's file: the same campaign
#: as docs/montecarlo on its own controller.
MONTECARLO_CAMPAIGNS = (
    ('docs/montecarlo', ('--config', 'config/paper.yaml', 'config/tuned.yaml', '--controller',
                         'all', '--runs', '1000', '--duration', '20', '--chunk-size', '100')),
    ('docs/tuning_torque_limit/montecarlo', ('--config', 'config/tuned_torque_limit.yaml',
                                             '--runs', '1000', '--duration', '20',
                                             '--chunk-size', '100')),
    ('docs/montecarlo_ur5e', ('--urdf', 'config/robots/ur5e.urdf', '--config', 'defaults',
                              'config/tuned_ur5e.yaml', '--controller', 'cnf_af1,cnf_af2',
                              '--runs', '100', '--duration', '10', '--chunk-size', '10')),
)


def montecarlo_args(out_dir, arguments):
    """Return the cnf_fuzzy_montecarlo arguments that produce one committed campaign."""
    return [*arguments, '--json', f'{out_dir}/montecarlo.json', '--out', out_dir]


def regenerate_montecarlo(root, run):
    """Rerun the committed Monte Carlo campaigns in ``root`` (the working directory)."""
    for out_dir, arguments in MONTECARLO_CAMPAIGNS:
        os.makedirs(os.path.join(root, out_dir), exist_ok=True)
        argv = montecarlo_args(out_dir, arguments)
        code = run('cnf_fuzzy_montecarlo', argv)
        if code:
            raise SystemExit(f'regenerate_docs: cnf_fuzzy_montecarlo failed for {out_dir} '
                             f'({code})')
        for name in ('montecarlo.json', 'cases.json'):
            stamp(os.path.join(root, out_dir, name), 'cnf_fuzzy_montecarlo '
                  + shlex.join(argv))
        drop_page(root, out_dir)


def drop_page(root, out_dir):
    """Remove the report.html a tool wrote into a committed folder (plotly.js: megabytes)."""
    path = os.path.join(root, out_dir, 'report.html')
    if os.path.exists(path):
        os.remove(path)


def regenerate_bench(root):
    """Run the full benchmark and store it as docs/benchmarks/record.json."""
    os.makedirs(os.path.join(root, 'docs', 'benchmarks'), exist_ok=True)
    argv = ['--ros', '--bags', '--out', os.path.join('docs', 'benchmarks', 'record.json')]
    subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bench', *argv],
                   check=True, stdout=subprocess.DEVNULL, cwd=root)
    stamp(os.path.join(root, argv[-1]), 'cnf_fuzzy_bench ' + shlex.join(argv))


def regenerate_campaign_bench(root):
    """Run the batch simulation benchmark into docs/benchmarks/campaign_throughput.json."""
    os.makedirs(os.path.join(root, 'docs', 'benchmarks'), exist_ok=True)
    argv = ['--out', os.path.join('docs', 'benchmarks', 'campaign_throughput.json')]
    subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.campaign_bench', *argv],
                   check=True, stdout=subprocess.DEVNULL, cwd=root)
    stamp(os.path.join(root, argv[-1]), 'python -m cnf_fuzzy_ros.benchmarks.campaign_bench '
          + shlex.join(argv))


#: The folder of the committed torque witness (campaigns.torque_bound).
TORQUE_BOUND_DIR = 'docs/tuning_torque_bound'


def torque_bound_args(out_dir):
    """Return the campaigns.torque_bound arguments that write the witness into ``out_dir``."""
    return ['--json', f'{out_dir}/witness.json', '--report', f'{out_dir}/report.md']


def regenerate_torque_bound(root):
    """Rerun campaigns.torque_bound into docs/tuning_torque_bound (deterministic, seconds)."""
    from cnf_fuzzy_ros.campaigns import torque_bound
    argv = torque_bound_args(TORQUE_BOUND_DIR)
    code = torque_bound.main(argv)
    if code:
        raise SystemExit(f'regenerate_docs: the torque-bound witness failed ({code})')
    stamp(os.path.join(root, TORQUE_BOUND_DIR, 'witness.json'),
          'python -m cnf_fuzzy_ros.campaigns.torque_bound ' + shlex.join(argv))


def regenerate_faults(root):
    """Run the fault-injection scenarios into docs/faults."""
    argv = ['--out', os.path.join('docs', 'faults')]
    subprocess.run([sys.executable, os.path.join('test', 'support', 'fault_scenarios.py'),
                    *argv], check=True, cwd=root)
    stamp(os.path.join(root, 'docs', 'faults', 'results.json'),
          'python test/support/fault_scenarios.py ' + shlex.join(argv))
