"""
The committed screenshots show what the docs command makes today (issue 24).

This test runs the docs command itself (``python -m cnf_fuzzy_ros.apps.report_screenshots``,
what ``regenerate_docs --screenshots`` runs) into a scratch folder, in chromium, and
compares the digest of the data each page shows with docs/screenshots/screenshots.json,
the digests recorded when the committed pictures were taken.  A change of the data a
screenshot shows (a tool's output, the page's figures) makes it fail: retake them.
"""

import json
import os

from cnf_fuzzy_ros.apps import report_screenshots
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHOTS = os.path.join(ROOT, 'docs', 'screenshots')


def test_the_docs_command_retakes_the_committed_screenshots(tmp_path):
    with open(os.path.join(SHOTS, report_screenshots.DIGESTS), encoding='utf-8') as stream:
        committed = json.load(stream)['pages']
    assert sorted(committed) == sorted(report_screenshots.PAGES)
    assert report_screenshots.main(['--out', str(tmp_path)]) == 0
    with open(tmp_path / report_screenshots.DIGESTS, encoding='utf-8') as stream:
        retaken = json.load(stream)['pages']
    stale = [kind for kind in committed
             if retaken[kind]['shown_data_sha256'] != committed[kind]['shown_data_sha256']]
    assert stale == [], (f'stale screenshots {stale}: python -m cnf_fuzzy_ros.apps.'
                         'regenerate_docs --screenshots')
    for kind in committed:
        assert retaken[kind]['made_by'] == committed[kind]['made_by']
        with Image.open(tmp_path / f'{kind}.png') as new, \
                Image.open(os.path.join(SHOTS, f'{kind}.png')) as old:
            assert new.size == old.size


def test_the_digest_follows_the_shown_numbers_to_three_digits():
    """Oracle: digests of hand-built figure data, equal where only unseen digits differ."""
    digest = report_screenshots.shown_data_digest
    base = [[['q1', [[0.0, 0.001, 0.002], [1.23449, -2.5, 3.0], []]]]]
    unseen = [[['q1', [[0.0, 0.001, 0.002], [1.23401, -2.5000001, 3.0], []]]]]
    seen = [[['q1', [[0.0, 0.001, 0.002], [1.25, -2.5, 3.0], []]]]]
    renamed = [[['q2', [[0.0, 0.001, 0.002], [1.23449, -2.5, 3.0], []]]]]
    assert digest(base) == digest(unseen)
    assert len({digest(base), digest(seen), digest(renamed)}) == 3
    assert digest([[['e', [[float('nan'), None], [], []]]]]) != digest([[['e', [[0.0], [], []]]]])
