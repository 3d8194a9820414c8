"""The screenshots the docs show are the report pages' own, one per kind, none stale by name."""

import os
import re

from cnf_fuzzy_ros.apps.report_screenshots import PAGES
from PIL import Image, ImageStat

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHOTS = os.path.join(ROOT, 'docs', 'screenshots')


def _shown(path):
    with open(os.path.join(ROOT, path), encoding='utf-8') as stream:
        return set(re.findall(r'screenshots/([a-z_]+)\.png', stream.read()))


def test_every_kind_has_a_screenshot_and_there_is_no_other():
    assert sorted(f[:-4] for f in os.listdir(SHOTS) if f.endswith('.png')) == sorted(PAGES)


def test_the_reports_page_shows_every_kind_and_the_readme_only_those():
    assert _shown('docs/reports.md') == set(PAGES)
    assert _shown('README.md') <= set(PAGES) and _shown('README.md')


def test_each_screenshot_is_a_page_at_the_size_it_is_taken_and_not_blank():
    for kind in PAGES:
        image = Image.open(os.path.join(SHOTS, f'{kind}.png'))
        assert image.size == (1280, 900), kind
        assert ImageStat.Stat(image.convert('L')).var[0] > 100.0, kind
