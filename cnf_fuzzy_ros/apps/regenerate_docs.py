"""
Regenerate the committed results under docs/ and the README tables made from them.

    python -m cnf_fuzzy_ros.apps.regenerate_docs                 # offline reports, README
    python -m cnf_fuzzy_ros.apps.regenerate_docs --bench         # also the benchmark record
    python -m cnf_fuzzy_ros.apps.regenerate_docs --faults        # also the fault-injection report
    python -m cnf_fuzzy_ros.apps.regenerate_docs --campaign-bench  # also the batch throughput
    python -m cnf_fuzzy_ros.apps.regenerate_docs --montecarlo    # also the Monte Carlo campaigns
    python -m cnf_fuzzy_ros.apps.regenerate_docs --torque-bound  # also the torque witness
    python -m cnf_fuzzy_ros.apps.regenerate_docs --readme-only   # only re-render the README

Run from a source checkout (the repository root is found next to the package, or
given with ``--root``).  What it writes:

* ``report.md`` and the plots of ``docs/tuning``, ``docs/tuning_ur5e`` and
  ``docs/tuning_torque_limit``, re-rendered
  from their committed ``results.json`` (:data:`TUNING_REPORTS`).  The tuner itself
  (cnf_fuzzy_tune, which wrote those and ``config/tuned.yaml``, ``config/tuned_ur5e.yaml``)
  is not rerun here: it searches for up to 15 minutes; its command is in each file;
* ``docs/offline_paper``, ``docs/offline_tuned``, ``docs/offline_paper_per_joint`` and the
  UR5e's ``docs/offline_ur5e`` and
  ``docs/offline_ur5e_per_joint`` (cnf_fuzzy_sim --out, without the ``.npz`` series,
  which are large and not read by anything committed);
* ``docs/cnf_design`` (cnf_fuzzy_design for config/paper.yaml) and ``docs/step_study``
  (cnf_fuzzy_sim --scenario steps on the paper arm and the UR5e);
* with ``--bench``: ``docs/benchmarks/record.json`` (cnf_fuzzy_bench --ros --bags; several
  minutes, and machine dependent);
* with ``--faults``: ``docs/faults`` (test/support/fault_scenarios.py; realtime DDS runs);
* with ``--campaign-bench``: ``docs/benchmarks/campaign_throughput.json``
  (benchmarks/campaign_bench.py: 1000 batch runs against single runs; machine dependent);
* with ``--torque-bound``: ``docs/tuning_torque_bound`` (campaigns/torque_bound.py, the
  exact-model witness of the paper start; deterministic);
* with ``--montecarlo``: ``docs/montecarlo``, ``docs/montecarlo_ur5e`` and
  ``docs/tuning_torque_limit/montecarlo``
  (cnf_fuzzy_montecarlo, :data:`MONTECARLO_CAMPAIGNS`; minutes, in-process);
* the generated blocks of the README and docs/bags.md (report.generated_docs), from
  the files above.

The offline parts are deterministic: test/unit/test_generated_docs.py reruns them and
fails when a committed file or README table differs from what the code produces.
"""

import argparse
import glob
import json
import os
import subprocess
import sys

from cnf_fuzzy_ros.apps import design, simulate
from cnf_fuzzy_ros.campaigns.tuning import write_report
from cnf_fuzzy_ros.core.schema import SOURCE_ROOT
from cnf_fuzzy_ros.report.generated_docs import DOC_BLOCKS, render_blocks, replace_blocks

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
    """Return the cnf_fuzzy_sim arguments that produce one committed offline report."""
    return [*arguments, '--controller', 'all', '--out', out_dir]


def regenerate_offline(root):
    """Rewrite docs/offline_*: run cnf_fuzzy_sim in ``root``, drop the series files."""
    for out_dir, arguments in OFFLINE_REPORTS:
        code = simulate.main(offline_report_args(out_dir, arguments))
        if code:
            raise SystemExit(f'regenerate_docs: cnf_fuzzy_sim failed for {out_dir} ({code})')
        for path in glob.glob(os.path.join(root, out_dir, '*.npz')):
            os.remove(path)


#: The committed cnf_fuzzy_tune results (their commands are in results.json).
TUNING_REPORTS = ('docs/tuning', 'docs/tuning_ur5e', 'docs/tuning_torque_limit')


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


def regenerate_set_point_design(root):
    """Rewrite docs/cnf_design (cnf_fuzzy_design) and docs/step_study (--scenario steps)."""
    for out_dir in ('docs/cnf_design', *(out for out, _ in STEP_STUDIES)):
        os.makedirs(os.path.join(root, out_dir), exist_ok=True)
    code = design.main(['--config', 'config/paper.yaml', '--json', 'docs/cnf_design/paper.json',
                        '--out', 'docs/cnf_design'])
    if code:
        raise SystemExit(f'regenerate_docs: cnf_fuzzy_design failed ({code})')
    for out_dir, arguments in STEP_STUDIES:
        code = simulate.main(['--scenario', 'steps', *arguments, '--out', out_dir, '--json',
                              os.path.join(out_dir, 'steps.json')])
        if code:
            raise SystemExit(f'regenerate_docs: the step study failed for {out_dir} ({code})')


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


def regenerate_montecarlo(root):
    """Rerun the committed Monte Carlo campaigns in ``root`` (the working directory)."""
    from cnf_fuzzy_ros.apps import montecarlo
    for out_dir, arguments in MONTECARLO_CAMPAIGNS:
        os.makedirs(os.path.join(root, out_dir), exist_ok=True)
        code = montecarlo.main(montecarlo_args(out_dir, arguments))
        if code:
            raise SystemExit(f'regenerate_docs: cnf_fuzzy_montecarlo failed for {out_dir} '
                             f'({code})')


def regenerate_bench(root):
    """Run the full benchmark and store it as docs/benchmarks/record.json."""
    os.makedirs(os.path.join(root, 'docs', 'benchmarks'), exist_ok=True)
    subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bench', '--ros', '--bags',
                    '--out', os.path.join('docs', 'benchmarks', 'record.json')],
                   check=True, stdout=subprocess.DEVNULL, cwd=root)


def regenerate_campaign_bench(root):
    """Run the batch simulation benchmark into docs/benchmarks/campaign_throughput.json."""
    os.makedirs(os.path.join(root, 'docs', 'benchmarks'), exist_ok=True)
    subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.campaign_bench', '--out',
                    os.path.join('docs', 'benchmarks', 'campaign_throughput.json')],
                   check=True, stdout=subprocess.DEVNULL, cwd=root)


def regenerate_torque_bound(root):
    """Rerun campaigns.torque_bound into docs/tuning_torque_bound (deterministic, seconds)."""
    from cnf_fuzzy_ros.campaigns import torque_bound
    out_dir = 'docs/tuning_torque_bound'
    code = torque_bound.main(['--json', f'{out_dir}/witness.json', '--report',
                              f'{out_dir}/report.md'])
    if code:
        raise SystemExit(f'regenerate_docs: the torque-bound witness failed ({code})')


def regenerate_faults(root):
    """Run the fault-injection scenarios into docs/faults."""
    subprocess.run([sys.executable, os.path.join('test', 'support', 'fault_scenarios.py'),
                    '--out', os.path.join('docs', 'faults')], check=True, cwd=root)


def regenerate_readme(root):
    """Re-render every generated block (README.md, DOC_BLOCKS) from the committed files."""
    changed = False
    for name, blocks in (('README.md', None), *DOC_BLOCKS.items()):
        path = os.path.join(root, name)
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
        updated = replace_blocks(text, render_blocks(root, blocks=blocks))
        if updated != text:
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(updated)
            changed = True
    return changed


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='regenerate_docs',
                                     description=__doc__.splitlines()[1])
    parser.add_argument('--root', default=SOURCE_ROOT,
                        help='repository root (default: the checkout next to the package)')
    parser.add_argument('--bench', action='store_true',
                        help='also rerun the benchmarks (several minutes)')
    parser.add_argument('--faults', action='store_true',
                        help='also rerun the fault-injection scenarios (realtime, DDS)')
    parser.add_argument('--campaign-bench', action='store_true',
                        help='also rerun the batch simulation throughput benchmark')
    parser.add_argument('--montecarlo', action='store_true',
                        help='also rerun the Monte Carlo campaigns (minutes)')
    parser.add_argument('--torque-bound', action='store_true',
                        help='also rerun the exact-model torque witness (seconds)')
    parser.add_argument('--readme-only', action='store_true',
                        help='only re-render the README tables from the committed files')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    root = os.path.abspath(args.root)
    if not os.path.isfile(os.path.join(root, 'README.md')):
        print(f'regenerate_docs: --root {root}: no README.md there (run from a source '
              'checkout)', file=sys.stderr)
        return 2
    os.chdir(root)
    if not args.readme_only:
        regenerate_tuning_reports(root)
        regenerate_offline(root)
        regenerate_set_point_design(root)
        if args.bench:
            regenerate_bench(root)
        if args.faults:
            regenerate_faults(root)
        if args.montecarlo:
            regenerate_montecarlo(root)
        if args.campaign_bench:
            regenerate_campaign_bench(root)
        if args.torque_bound:
            regenerate_torque_bound(root)
    changed = regenerate_readme(root)
    print(f"regenerate_docs: README tables {'updated' if changed else 'unchanged'}",
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
