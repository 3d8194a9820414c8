"""
A self-contained HTML page of plotly figures: opens from a file, offline.

plotly.js is inlined once (``include_plotlyjs=True`` on the first figure), so the page
loads nothing from the network.  The only hand-written JavaScript is :data:`LINK_AXES`,
a few lines that give every figure's time axes the range of the one just zoomed (the
figures of a page whose x axis is time).  Every report kind (report.interactive_run,
report.interactive_campaigns) is a title, HTML tables and a list of figures put
together by :func:`page`.
"""

import html

__all__ = ['figure_div', 'LINK_AXES', 'page', 'table_html']

#: Zooming one time axis zooms every figure marked data-time-axis to the same range.
LINK_AXES = """
<script>
(function () {
  var plots = Array.prototype.slice.call(
    document.querySelectorAll('[data-time-axis] .js-plotly-plot'));
  function rangeOf(change) {
    var lo, hi, auto = false;
    Object.keys(change).forEach(function (key) {
      var m = /^xaxis\\d*\\.(range|autorange)(\\[(\\d)\\])?$/.exec(key);
      if (!m) { return; }
      if (m[1] === 'autorange') { auto = true; }
      else if (m[3] === undefined) { lo = change[key][0]; hi = change[key][1]; }
      else if (m[3] === '0') { lo = change[key]; } else { hi = change[key]; }
    });
    return auto ? 'auto' : (lo === undefined || hi === undefined ? null : [lo, hi]);
  }
  plots.forEach(function (source) {
    source.on('plotly_relayout', function (change) {
      var range = rangeOf(change);
      if (range === null) { return; }
      plots.forEach(function (target) {
        if (target === source) { return; }
        var now = target._fullLayout.xaxis;
        if (range === 'auto' ? now.autorange === true
            : now.range[0] === range[0] && now.range[1] === range[1]) { return; }
        Plotly.relayout(target, range === 'auto' ? {'xaxis.autorange': true}
                                                 : {'xaxis.range': range});
      });
    });
  });
})();
</script>
"""

STYLE = """
<style>
body { font-family: sans-serif; margin: 1em 2em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }
td.number { text-align: right; }
th { background: #f0f0f0; }
td:first-child, th:first-child { text-align: left; }
.note { color: #555; font-size: 0.9em; }
</style>
"""


def table_html(header, rows, caption=''):
    """Return an HTML table: ``header`` a list of cells, ``rows`` lists of cells (escaped)."""
    lines = ['<table>']
    if caption:
        lines.append(f'<caption>{html.escape(caption)}</caption>')
    lines.append('<tr>' + ''.join(f'<th>{html.escape(str(h))}</th>' for h in header) + '</tr>')
    for row in rows:
        lines.append('<tr>' + ''.join(_cell(c) for c in row) + '</tr>')
    lines.append('</table>')
    return '\n'.join(lines)


def _cell(value):
    """One <td>; numbers (and 'a / b' lists of them) right-aligned."""
    text = str(value)
    number = all(part.strip().lstrip('-').replace('.', '', 1).replace('e', '', 1)
                 .replace('+', '').replace('-', '').isdigit()
                 for part in text.split('/')) if text.strip() else False
    kind = ' class="number"' if number else ''
    return f'<td{kind}>{html.escape(text)}</td>'


def figure_div(figure, first, time_axis=False):
    """
    Return one plotly figure as a <div>; ``first`` inlines plotly.js (once per page).

    ``time_axis``: its x axes are time, linked to the page's other time axes.
    """
    body = figure.to_html(full_html=False, include_plotlyjs=bool(first),
                          config={'displaylogo': False, 'responsive': True})
    mark = ' data-time-axis' if time_axis else ''
    return f'<div class="figure"{mark}>{body}</div>'


def page(title, sections, figures):
    """
    Return the whole page.

    ``sections``: HTML fragments before the figures (notes, tables); ``figures``: a list
    of (plotly Figure, time_axis) in page order.
    """
    divs = [figure_div(figure, i == 0, time_axis) for i, (figure, time_axis)
            in enumerate(figures)]
    return '\n'.join([
        '<!DOCTYPE html>', '<html><head><meta charset="utf-8">',
        f'<title>{html.escape(title)}</title>', STYLE, '</head><body>',
        f'<h1>{html.escape(title)}</h1>', *sections, *divs, LINK_AXES, '</body></html>'])
