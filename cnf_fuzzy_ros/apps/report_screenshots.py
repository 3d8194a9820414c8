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
"""

import argparse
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


def screenshot(page_path, png_path):
    """Save the first screen of ``page_path`` from its first figure on as ``png_path``."""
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
        finally:
            browser.close()


def main(argv=None):
    parser = argparse.ArgumentParser(prog='report_screenshots',
                                     description=__doc__.split('\n')[1])
    parser.add_argument('--out', default='docs/screenshots', metavar='DIR')
    parser.add_argument('--only', nargs='*', choices=sorted(PAGES), metavar='KIND')
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='report_screenshots_') as scratch:
        for kind in args.only or PAGES:
            tool, arguments, _ = PAGES[kind]
            out = os.path.join(scratch, kind)
            if tool([out if a == 'OUT' else a for a in arguments]) != 0:
                print(f'report_screenshots: the {kind} tool failed', file=sys.stderr)
                return 1
            screenshot(os.path.join(out, 'report.html'), os.path.join(args.out, f'{kind}.png'))
            print(f'report_screenshots: {os.path.join(args.out, kind + ".png")}',
                  file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
