"""
A report page driven in Debian's chromium through playwright, offline.

:func:`open_report` loads an HTML file with every request that is not a file:// URL
aborted (and recorded), and collects console errors and uncaught exceptions.  The
helpers read what the page shows: the traces and shapes of each plotly figure, a legend click,
an axis range, and a screenshot's pixel variance.  Used by test/browser/.
"""

import contextlib
import io
import shutil

CHROMIUM = shutil.which('chromium') or shutil.which('chromium-browser')
#: True once plotly.js is loaded and the page has drawn its first figure.
PLOTTED = ('window.Plotly !== undefined && '
           'document.querySelectorAll(".js-plotly-plot").length > 0')


class ReportPage:
    """An open page: ``page`` (playwright), ``errors`` and ``blocked`` requests."""

    def __init__(self, page):
        self.page, self.errors, self.blocked = page, [], []

    def traces(self):
        """Return, per figure in page order, the list of (name, legendgroup, visible)."""
        return self.page.evaluate(
            "Array.from(document.querySelectorAll('.js-plotly-plot')).map(g => g.data.map("
            "d => [d.name, d.legendgroup || '', d.visible === undefined ? true : d.visible]))")

    def shapes(self):
        """Return, per figure in page order, its layout shapes as (name or '', x0, x1)."""
        return self.page.evaluate(
            "Array.from(document.querySelectorAll('.js-plotly-plot')).map(g => "
            "(g.layout.shapes || []).map(s => [s.name || '', s.x0, s.x1]))")

    def click_legend(self, figure, name):
        """Click the legend entry ``name`` of figure ``figure`` (index in page order)."""
        plot = self.page.locator('.js-plotly-plot').nth(figure)
        plot.locator('.legend .traces', has=self.page.locator(
            f'text.legendtext:text-is("{name}")')).first.locator('.legendtoggle').click()
        self.page.wait_for_timeout(800)      # plotly waits 300 ms for a double click

    def x_range(self, figure, axis='xaxis'):
        """Return figure ``figure``'s x range [lo, hi] as the page holds it."""
        return self.page.evaluate(
            f"document.querySelectorAll('.js-plotly-plot')[{figure}]._fullLayout"
            f"['{axis}'].range")

    def zoom(self, figure, lo, hi, axis='xaxis'):
        """Zoom figure ``figure``'s x axis to [lo, hi] as a drag does (plotly relayout)."""
        self.page.evaluate(
            f"Plotly.relayout(document.querySelectorAll('.js-plotly-plot')[{figure}], "
            f"{{'{axis}.range': [{lo}, {hi}]}})")
        self.page.wait_for_timeout(300)

    def screenshot_variance(self):
        """Return the pixel variance of a screenshot of the viewport (0: blank)."""
        from PIL import Image, ImageStat
        image = Image.open(io.BytesIO(self.page.screenshot())).convert('L')
        return ImageStat.Stat(image).var[0]


@contextlib.contextmanager
def open_report(path, timeout_ms=60_000):
    """Open ``path`` in headless chromium with the network blocked; yield a ReportPage."""
    from playwright.sync_api import sync_playwright
    assert CHROMIUM, ('chromium is not installed (Debian package chromium; .ci/test '
                      'installs it through .ci/install-chromium)')
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM,
                                             args=['--no-sandbox', '--disable-gpu'])
        try:
            page = browser.new_page(viewport={'width': 1280, 'height': 900})
            page.set_default_timeout(timeout_ms)
            report = ReportPage(page)
            page.on('console', lambda m: report.errors.append(m.text)
                    if m.type == 'error' else None)
            page.on('pageerror', lambda e: report.errors.append(str(e)))

            def route(request_route):
                url = request_route.request.url
                if url.startswith('file://'):
                    request_route.continue_()
                else:
                    report.blocked.append(url)
                    request_route.abort()
            page.route('**/*', route)
            page.goto(f'file://{path}', wait_until='load')
            page.wait_for_function(PLOTTED)
            yield report
        finally:
            browser.close()
