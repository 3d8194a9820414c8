"""
Screenshots of the interactive report pages, taken from the real pages in chromium.

    python -m cnf_fuzzy_ros.apps.report_screenshots --out docs/screenshots
    python -m cnf_fuzzy_ros.apps.regenerate_docs --screenshots      # the same, with the rest

Each kind of report.html (:data:`PAGES`) is made by its own tool on a small case in a
scratch folder, opened in Debian's chromium (headless, through playwright, the network
blocked) at 1280 x 900, scrolled to its first figure, and saved as ``<kind>.png``
(``cnf_fuzzy_analyze`` writes the run page for a bag: it is not shown twice).  The
README and docs/reports.md show them; test/unit/test_report_screenshots.py checks that
every screenshot they show is one of these.

Beside the pictures, ``screenshots.json`` records (under ``pages``) per kind a digest of
the data the page shows (:func:`shown_data_digest`: every trace's name and numbers, read
back from the page's plotly figures in the browser, the numbers to 3 significant digits,
as a figure shows them), and its ``provenance``.  test/browser/test_screenshots_fresh.py
runs this command itself and compares the digests: a change of the data a screenshot
shows makes it stale.
"""

import argparse
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile

from cnf_fuzzy_ros.apps import design, montecarlo, simulate, tune

#: kind -> (the tool's main, its arguments with OUT for the scratch folder, what it shows)
PAGES = {
    'run': (simulate.main, ['--controller', 'all', '--duration', '8', '--theta-horizon', '0',
                            '--out', 'OUT'], 'a run of the four controllers (cnf_fuzzy_sim)'),
    'montecarlo': (montecarlo.main, ['--controller', 'cnf,cnf_af2', '--runs', '200',
                                     '--duration', '6', '--out', 'OUT'],
                   'a Monte Carlo campaign (cnf_fuzzy_montecarlo)'),
    'study': (tune.main, ['--trials', '40', '--duration', '4', '--out', 'OUT'],
              'a tuning study (cnf_fuzzy_tune)'),
    'design': (design.main, ['--out', 'OUT'], 'a set-point design (cnf_fuzzy_design)'),
}


#: the figures' data as the page holds it: per figure, per trace its name and numbers
SHOWN_DATA = """Array.from(document.querySelectorAll('.js-plotly-plot')).map(gd =>
    gd.data.map(t => [t.name || '', ['x', 'y', 'z'].map(k => Array.from(t[k] || []))]))"""
#: file beside the pictures: kind -> digest of the data shown, and what made it
DIGESTS = 'screenshots.json'


def _rounded(value):
    """Return a number of the page to 3 significant digits (text and null as they are)."""
    if isinstance(value, list):                  # a 2-D array (a heatmap's z)
        return [_rounded(v) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return value
    if not math.isfinite(value) or value == 0.0:
        return repr(float(value))
    return f'{value:.3g}'


def shown_data_digest(shown):
    """Return the sha256 of the page's figure data (:data:`SHOWN_DATA`), numbers rounded."""
    text = json.dumps([[[name, [[_rounded(v) for v in axis] for axis in axes]]
                        for name, axes in figure] for figure in shown], separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def screenshot(page_path, png_path):
    """
    Save the first screen of ``page_path`` from its first figure on as ``png_path``.

    Returns the digest of the data the page shows (:func:`shown_data_digest`).
    """
    from playwright.sync_api import sync_playwright
    chromium = shutil.which('chromium') or shutil.which('chromium-browser')
    if chromium is None:
        raise SystemExit('report_screenshots: chromium is not installed (.ci/install-chromium)')
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium,
                                             args=['--no-sandbox', '--disable-gpu'])
        try:
            page = browser.new_page(viewport={'width': 1280, 'height': 900})
            page.route('**/*', lambda r: r.continue_() if r.request.url.startswith(
                'file://') else r.abort())
            page.goto(f'file://{os.path.abspath(page_path)}', wait_until='load')
            page.wait_for_function("document.readyState === 'complete' && "
                                   "document.querySelectorAll('.js-plotly-plot').length === "
                                   "document.querySelectorAll('div.figure').length")
            page.evaluate("document.querySelector('div.figure').scrollIntoView()")
            page.wait_for_timeout(500)
            page.screenshot(path=png_path)
            return shown_data_digest(page.evaluate(SHOWN_DATA))
        finally:
            browser.close()


def main(argv=None):
    parser = argparse.ArgumentParser(prog='report_screenshots',
                                     description=__doc__.split('\n')[1])
    parser.add_argument('--out', default='docs/screenshots', metavar='DIR')
    parser.add_argument('--only', nargs='*', choices=sorted(PAGES), metavar='KIND')
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    record_path = os.path.join(args.out, DIGESTS)
    record = {}
    if os.path.exists(record_path):
        with open(record_path, encoding='utf-8') as stream:
            record = json.load(stream).get('pages', {})
    with tempfile.TemporaryDirectory(prefix='report_screenshots_') as scratch:
        for kind in args.only or PAGES:
            tool, arguments, _ = PAGES[kind]
            out = os.path.join(scratch, kind)
            if tool([out if a == 'OUT' else a for a in arguments]) != 0:
                print(f'report_screenshots: the {kind} tool failed', file=sys.stderr)
                return 1
            digest = screenshot(os.path.join(out, 'report.html'),
                                os.path.join(args.out, f'{kind}.png'))
            record[kind] = {'shown_data_sha256': digest,
                            'made_by': ' '.join(['python -m cnf_fuzzy_ros.apps.'
                                                 + tool.__module__.rsplit('.', 1)[1],
                                                 *arguments])}
            print(f'report_screenshots: {os.path.join(args.out, kind + ".png")}',
                  file=sys.stderr)
    from cnf_fuzzy_ros.evaluation.provenance import git_commit, machine_block
    command = 'python -m cnf_fuzzy_ros.apps.report_screenshots ' + ' '.join(
        sys.argv[1:] if argv is None else argv)
    document = {'provenance': {'command': command.strip(), 'commit': git_commit(),
                               'machine': machine_block()},
                'pages': dict(sorted(record.items()))}
    with open(record_path, 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=1)
        stream.write('\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
