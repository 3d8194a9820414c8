"""
The documentation stands alone: README.md and docs/**/*.md point only inside the repository.

A clone has no ../shared/ and no /work, so every Markdown link or image must resolve to a
file of the repository (and an #anchor to a heading of the target), and no text may refer
to a path outside it.  docs/paper.md and docs/errata.md must also name only modules,
functions, parameters, files and tests that exist.
"""

import glob
import importlib
import os
import re

from cnf_fuzzy_ros.params.schema import SPECS
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DOCUMENTS = sorted(['README.md'] + [
    os.path.relpath(path, ROOT)
    for path in glob.glob(os.path.join(ROOT, 'docs', '**', '*.md'), recursive=True)])

# '../' not preceded by a dot ('.../config' is an ellipsis), absolute paths of the
# machine the project was written on, and the project's shared folder.
OUTSIDE = re.compile(r'(?<![\w.])\.\./|(?<![\w./-])/(?:work|home|tmp|root|mnt)/'
                     r'|shared/(?:paper|errata|style)')
# where an Optuna study was stored when it ran (--storage PATH in a recorded command, a
# report's "Storage: PATH"): provenance of the run's machine, not a reference to follow
STUDY_STORAGE = re.compile(r'(?:--storage[ =]|Storage: )\S+')
FENCE = re.compile(r'^(`{3,}|~{3,}).*?^\1[ \t]*$', re.M | re.S)
INLINE_CODE = re.compile(r'`[^`\n]*`')
LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
REFERENCE_LINK = re.compile(r'^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)', re.M)
HTML_LINK = re.compile(r'<(?:a|img)\b[^>]*?\b(?:href|src)=["\']([^"\']+)["\']', re.I)
HEADING = re.compile(r'^#{1,6}[ \t]+(.+?)[ \t#]*$', re.M)
HTML_ANCHOR = re.compile(r'<a\b[^>]*\b(?:id|name)=["\']([^"\']+)["\']', re.I)


def prose(text):
    """Return ``text`` without fenced code blocks and inline code (links there are not links)."""
    return INLINE_CODE.sub('', FENCE.sub('', text))


def link_targets(text):
    """Return every link and image target of a Markdown text, outside code."""
    body = prose(text)
    return (LINK.findall(body) + REFERENCE_LINK.findall(body) + HTML_LINK.findall(body))


def heading_anchors(text):
    """Return the anchors GitHub gives the headings of ``text`` (repeats get -1, -2, ...)."""
    seen, anchors = {}, set(HTML_ANCHOR.findall(text))
    for title in HEADING.findall(FENCE.sub('', text)):
        title = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', title)
        slug = re.sub(r'[^\w\- ]', '', title.strip().lower()).replace(' ', '-')
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f'{slug}-{count}')
    return anchors


def link_problems(document, text, root=ROOT):
    """One line per outside reference or broken link in ``text`` (``document`` is its path)."""
    problems = []
    for number, line in enumerate(text.splitlines(), 1):
        for match in OUTSIDE.finditer(STUDY_STORAGE.sub('--storage', line)):
            problems.append(f'{document}:{number}: refers outside the repository: '
                            f'{line.strip()[:100]!r}')
    base = os.path.dirname(os.path.join(root, document))
    for target in link_targets(text):
        if re.match(r'[a-z][a-z0-9+.-]*:', target, re.I) and not target.startswith('file:'):
            continue                                   # http(s), mailto: not a file
        path, _, anchor = target.partition('#')
        if target.startswith('file:') or os.path.isabs(path):
            problems.append(f'{document}: link to an absolute path: {target}')
            continue
        resolved = os.path.normpath(os.path.join(base, path)) if path else \
            os.path.join(root, document)
        if os.path.relpath(resolved, root).startswith('..'):
            problems.append(f'{document}: link leaves the repository: {target}')
        elif not os.path.exists(resolved):
            problems.append(f'{document}: link to a missing file: {target}')
        elif anchor and resolved.endswith('.md'):
            with open(resolved, encoding='utf-8') as stream:
                if anchor not in heading_anchors(stream.read()):
                    problems.append(f'{document}: no heading for the anchor: {target}')
    return problems


def read(document):
    with open(os.path.join(ROOT, document), encoding='utf-8') as stream:
        return stream.read()


def test_the_checker_finds_outside_references_and_broken_links(tmp_path):
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'docs' / 'there.md').write_text('# A heading\n', encoding='utf-8')
    (tmp_path / 'docs' / 'fig.png').write_bytes(b'')
    good = ('See [there](there.md#a-heading), ![fig](fig.png), [web](https://ros.org)\n'
            '```\nros2 run x --params-file .../config/paper.yaml [no](link.md)\n```\n'
            'Storage: /tmp/study.journal; `cnf_fuzzy_tune --storage /tmp/study.journal`\n')
    assert link_problems('docs/good.md', good, str(tmp_path)) == []
    bad = {'the paper is `../shared/paper/x.txt`': 'refers outside',
           'read /work/shared/errata.md': 'refers outside',
           'the study in /tmp/study.journal': 'refers outside',
           'the file shared/errata.md': 'refers outside',
           '[gone](missing.md)': 'missing file',
           '![gone](img/none.png)': 'missing file',
           '[up](../../README.md)': 'leaves the repository',
           '[abs](/etc/passwd)': 'absolute path',
           '[anchor](there.md#no-such-heading)': 'no heading',
           '<img src="nothing.png">': 'missing file'}
    for text, words in bad.items():
        problems = link_problems('docs/bad.md', text + '\n', str(tmp_path))
        assert any(words in problem for problem in problems), (text, problems)


def test_heading_anchors_follow_github():
    text = '# E1: Coriolis entry C21\n## The claims, as we judge them\n## Notes\n## Notes\n'
    assert heading_anchors(text) == {'e1-coriolis-entry-c21', 'the-claims-as-we-judge-them',
                                     'notes', 'notes-1'}


@pytest.mark.parametrize('document', DOCUMENTS)
def test_document_links_stay_inside_the_repository_and_resolve(document):
    problems = link_problems(document, read(document))
    assert not problems, '\n'.join(problems)


def test_readme_points_to_the_paper_summary_and_the_errata():
    targets = {target.partition('#')[0] for target in link_targets(read('README.md'))}
    assert {'docs/paper.md', 'docs/errata.md'} <= targets


CORE_MODULES = ('model.manipulator', 'model.uncertainty', 'control.cnf_law', 'control.fuzzy',
                'control.controllers', 'model.reference', 'sim.plant', 'sim.simulation',
                'evaluation.claims', 'evaluation.metrics', 'params.schema')
CODE_SPAN = re.compile(r'`([^`\n]+)`')


def core_names():
    """{name: object} of the core modules and of the classes defined in them."""
    names = {}
    for module_name in CORE_MODULES:
        module = importlib.import_module(f'cnf_fuzzy_ros.{module_name}')
        names[module_name.rpartition('.')[2]] = module
        for attribute, value in vars(module).items():
            if isinstance(value, type) and value.__module__ == module.__name__:
                names[attribute] = value
    return names


def unresolved_code_names(text, names):
    """Code spans of ``text`` naming a file, test, parameter or core object that does not exist."""
    problems = []
    for span in CODE_SPAN.findall(text):
        token = span.split(':', 1)[0] if ': ' in span else span
        if '::' in span and span.split('::', 1)[0].endswith('.py'):
            path, test = span.split('::', 1)
            full = os.path.join(ROOT, path)
            if not os.path.isfile(full) or f'def {test}(' not in read(path):
                problems.append(span)
        elif re.fullmatch(r'(cnf_fuzzy_ros|config|docs|test)/[\w/.]*', token):
            if not os.path.exists(os.path.join(ROOT, token)):
                problems.append(span)
        elif re.fullmatch(r'\w+\.[\w*]+(\.\w+)?', token):
            head, rest = token.split('.', 1)
            if rest.endswith('*'):
                known = any(name.startswith(token[:-1]) for name in SPECS)
            else:
                known = token in SPECS
            if not known and head in names:
                obj = names[head]
                for part in rest.split('.'):
                    obj = getattr(obj, part, None)
                known = obj is not None
            if not known and (head in names or head in {n.split('.')[0] for n in SPECS}):
                problems.append(span)
    return problems


@pytest.mark.parametrize('document', ['docs/paper.md', 'docs/errata.md'])
def test_paper_and_errata_name_only_things_that_exist(document):
    problems = unresolved_code_names(read(document), core_names())
    assert not problems, f'{document} names what does not exist: {problems}'


def test_the_name_checker_refuses_what_does_not_exist():
    names = core_names()
    assert unresolved_code_names('`fuzzy.adaptive_law_gradient` `fuzzy.gamma` `reference.*` '
                                 '`TrackingController.step` `config/paper.yaml` '
                                 '`control.controller: af` '
                                 '`test/unit/test_docs_links.py::test_heading_anchors_follow_'
                                 'github`', names) == []
    for span in ('`fuzzy.no_such_law`', '`control.no_such_gain`', '`simulation.nothing_*`',
                 '`TrackingController.no_step`', '`docs/no_such.md`',
                 '`test/unit/test_docs_links.py::test_nothing`'):
        assert unresolved_code_names(span, names) == [span.strip('`')], span
