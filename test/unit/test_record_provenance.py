"""Every committed record under docs/ names the command that made it, the commit, the machine."""

import glob
import json
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: Records made before records named their commit and machine, each with why they are
#: not remade here: their command is in them, the commit and the machine are not known.
LEGACY = {
    'docs/tuning/results.json': 'a 15-minute tuner session (cnf_fuzzy_tune), not rerun',
    'docs/tuning_ur5e/results.json': 'a 15-minute tuner session, not rerun',
    'docs/tuning_torque_limit/tpe/results.json': 'an earlier session of that study, kept',
    'docs/tuning_torque_limit/cmaes_seed1/results.json': 'an earlier session, kept',
    'docs/tuning_torque_limit/cmaes_summed_penalty/results.json': 'an earlier session, kept',
}


def _records():
    return sorted(os.path.relpath(p, ROOT) for p in
                  glob.glob(os.path.join(ROOT, 'docs', '**', '*.json'), recursive=True))


def _what_made_it(document):
    """Return (command, commit, processor) of a record, from either way records say it."""
    if 'provenance' in document:
        block = document['provenance']
        return block.get('command'), block.get('commit'), block['machine'].get('processor')
    machine = document.get('machine') or {}
    return document.get('command'), machine.get('git_commit'), machine.get('processor')


@pytest.mark.parametrize('path', _records())
def test_a_record_names_its_command_commit_and_machine(path):
    with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
        document = json.load(stream)
    command, commit, processor = _what_made_it(document)
    if path in LEGACY:
        assert document.get('command'), f'{path}: a legacy record still names its command'
        assert not (commit and processor), f'{path}: it names its machine now: not legacy'
        return
    assert command, f'{path}: no command'
    assert commit, f'{path}: no commit'
    assert processor, f'{path}: no machine (processor)'


def test_every_legacy_record_exists():
    assert set(LEGACY) <= set(_records())
