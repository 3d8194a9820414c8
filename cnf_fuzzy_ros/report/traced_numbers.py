"""
Every number in the prose of README.md and docs/*.md, and where it comes from.

A figure in the hand-written documents either sits in a generated block
(report/generated_docs.py) or names the record file it comes from.  This module finds
the numbers of the prose and judges each one; ``test/unit/test_traced_numbers.py``
fails on any that is untraced.  The rule:

* Not prose: generated blocks, fenced and indented code blocks, inline code spans,
  link targets, HTML comments and tags.
* Not a figure: references (Eq. (10), Figs. 1, 4, Section 3.1, issue 11, claims 4 and
  7, law 2, joint 1, E4, the year of a citation), ordinal list markers, version strings
  (Python 3.11, ROS 2, pin 4.1) and digits inside names (q2, UR5e, float64, ur5e.yaml).
* A constant: a number equal to a value of ``config/paper.yaml`` or of the schema
  (``params/schema.py``: ``default``, ``any_arm``, ``minimum``, ``maximum``), a bound the
  tuner and the Monte Carlo goal are given in the code, a number in the code of a
  Python file the same unit of prose names (a literal, or a string that is one: a
  test's tolerance, a scenario's rate; not a comment), or a phrase or pattern of the
  allow-list (``docs/paper_constants.yaml``: the paper's and the units' constants, each
  with its reason).
* Traced: a number of a unit of prose (a paragraph, list item, table row or heading)
  that names one or more record files (an existing path under ``docs/<dir>/`` or
  ``config/``, or such a directory: its files) held by one of them at the printed
  precision.  The items of a list and the rows of a table also have what the paragraph
  they follow names (their caption).  A value v of the record matches the printed p
  with d decimals when |v - p| <= 10^-d / 2; a percentage also matches the fraction
  (97.4 % and 0.974), a figure in ms or us also the record's seconds, one in s also
  the record's ms.  A date (2026-12-15) matches a string of the record that contains it.
* Anything else is untraced.
"""

import glob
import inspect
import json
import math
import os
import re
import tokenize
import unicodedata

import yaml

ALLOW_LIST = 'docs/paper_constants.yaml'
#: The repository this module belongs to: where the source files a document names are.
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def hand_written_documents(root=SOURCE_ROOT):
    """Return README.md and every docs/*.md (the tools write into docs/<folder>/ only)."""
    return ('README.md', *sorted(os.path.relpath(p, root).replace(os.sep, '/')
                                 for p in glob.glob(os.path.join(root, 'docs', '*.md'))))


#: The documents the rule covers, relative to the repository root.
DOCUMENTS = hand_written_documents()

_SUPERSCRIPTS = '⁰¹²³⁴⁵⁶⁷⁸⁹'
_NUMBER = re.compile(r'\d{4}-\d{2}-\d{2}(?:T[\d:+]+)?'            # a date
                     r'|\d+(?:\.\d+)?(?:[eE][-+]?\d+|[' + _SUPERSCRIPTS + r']+)?')
_UNIT = re.compile(r'\s*(%|ms\b|µs\b|us\b|s\b)')
_FOLLOWER = re.compile(r'(?:\s*(?:[-–/]|,|\bto\b|\band\b|\bor\b)\s*[-−]?'
                       r'\d+(?:\.\d+)?)+')
#: A word before a number that makes it a reference, a version or a name, not a figure.
_REFERENCE = re.compile(
    r'(?<![\w])(?:Eqs?\.|Equations?|Figs?\.|Figures?|Sections?|Sec\.|Tables?|[Ii]ssues?'
    r'|[Ii]tems?|[Cc]laims?|[Ll]aws?|[Jj]oints?|[Cc]ontrollers?|[Rr]ules?|Python|ROS'
    r'|License|[Vv]ersions?|Ubuntu|Jazzy|Humble|Rolling|pin|Pinocchio|REP)'
    r'(?:\s|&nbsp;|-)*(?P<numbers>\(?\d+(?:\.\d+)*\)?(?:(?:\s*,\s*|\s+and\s+|\s+or\s+'
    r'|\s*[-–]\s*)\(?\d+(?:\.\d+)*\)?)*)')
_ORDINAL = re.compile(r'^(\s*)(\d+)([.)]\s)', re.M)
#: The year of a cited publication: "Lin, Pachter & Banda (1998)", "..., 2003."
_YEAR = re.compile(r'(?<=\()(?:19|20)\d\d(?=\))|(?:(?<=, )|(?<=^  ))(?:19|20)\d\d(?=\.(?:\s|$))',
                   re.M)
_GENERATED = re.compile(r'<!-- generated: (?P<name>[a-z0-9_]+) .*?-->.*?'
                        r'<!-- end generated: (?P=name) -->', re.S)
_COMMENT = re.compile(r'<!--.*?-->', re.S)
_CODE_SPAN = re.compile(r'(?<!`)(`+)(?!`).+?(?<!`)\1(?!`)', re.S)
_LINK_TARGET = re.compile(r'\]\([^)\s]*(?:\s+"[^"]*")?\)')
_REFERENCE_DEFINITION = re.compile(r'^\s*\[[^\]]+\]:\s*\S+.*$', re.M)
_URL = re.compile(r'<?https?://[^\s>)]+>?')
_TAG = re.compile(r'</?[A-Za-z][^>\n]*>')
_PATH = re.compile(r'(?:\.\./)?[\w.-]+(?:/[\w.-]+)*(?:\.(?:json|md|yaml|yml|urdf)|/)')
_LIST_ITEM = re.compile(r'^\s*(?:[-*+]|\d+[.)])\s')
_SOURCE = re.compile(r'(?<![\w/.])(?:[\w.-]+/)+[\w.-]+\.py\b')


class Number:
    """One number of the prose: its text, value, printed precision, unit and place."""

    def __init__(self, text, line, unit='', position=0):
        self.text, self.line, self.unit, self.position = text, line, unit, position
        self.date = bool(re.match(r'\d{4}-\d{2}-', text))
        if self.date:
            self.value, self.quantum = None, None
            return
        if text[-1] in _SUPERSCRIPTS:   # 10⁶
            base = text.rstrip(_SUPERSCRIPTS)
            power = int(''.join(str(_SUPERSCRIPTS.index(c)) for c in text[len(base):]))
            self.value, self.quantum = float(base) ** power, 0.0
            return
        mantissa, _, exponent = text.lower().partition('e')
        decimals = len(mantissa.partition('.')[2])
        self.value = float(text)
        self.quantum = 10.0 ** ((int(exponent) if exponent else 0) - decimals)

    def scales(self):
        """Return the factors that turn a record's value into this number's unit."""
        return {'%': (1.0, 100.0), 'ms': (1.0, 1e3), 'µs': (1.0, 1e6), 'us': (1.0, 1e6),
                's': (1.0, 1e-3)}.get(self.unit, (1.0,))

    def matches(self, value):
        """Say whether a record's value, rounded to the printed digits, is this number."""
        if self.date:
            return isinstance(value, str) and self.text in value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if not math.isfinite(value):
            return False
        tolerance = self.quantum / 2.0 * (1.0 + 1e-9) + 1e-12 * abs(self.value)
        return any(abs(abs(value) * f - self.value) <= tolerance for f in self.scales())

    def equals(self, value):
        """Say whether a constant of the configuration is this number, exactly."""
        if self.date or isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        # the configuration holds fractions and seconds: 10 % is 0.1, 50 ms is 0.05
        scale = {'%': 100.0, 'ms': 1e3, 'µs': 1e6, 'us': 1e6}.get(self.unit, 1.0)
        return math.isclose(abs(value) * scale, self.value, rel_tol=1e-9, abs_tol=1e-15)

    def __repr__(self):
        return f'{self.text}{" " + self.unit if self.unit else ""} (line {self.line})'


def _blank(text, span):
    """Return ``text`` with the characters of ``span`` replaced by spaces, newlines kept."""
    start, end = span
    return text[:start] + re.sub(r'[^\n]', ' ', text[start:end]) + text[end:]


def _blank_all(text, pattern, group=0):
    for match in reversed(list(pattern.finditer(text))):
        if match.group(group):
            text = _blank(text, match.span(group))
    return text


def _blank_code_blocks(text):
    """Blank fenced code blocks and indented code blocks (4 spaces, after a blank line)."""
    lines = text.split('\n')
    fence, indented, previous_blank, in_list = None, False, True, False
    for i, line in enumerate(lines):
        stripped = line.lstrip()
        if fence:
            if stripped.startswith(fence):
                fence = None
            lines[i] = ''
            continue
        if stripped.startswith(('```', '~~~')):
            fence = stripped[:3]
            lines[i] = ''
            continue
        if not line.strip():
            previous_blank = True
            continue
        if _LIST_ITEM.match(line) and not indented:
            in_list = True
        elif not line.startswith(' '):
            in_list = False
        indented = (line.startswith('    ') and not in_list
                    and (previous_blank or indented))
        if indented:
            lines[i] = ''
        previous_blank = False
    return '\n'.join(lines)


def prose(text):
    """Return ``text`` with everything that is not prose blanked; line numbers are kept."""
    text = _blank_all(text, _GENERATED)
    text = _blank_all(text, _COMMENT)
    return _blank_code_blocks(text)


def units(text):
    """Return the units of prose of a document as (first line, raw text) pairs."""
    found, current, start = [], [], 0
    for number, line in enumerate(prose(text).split('\n'), 1):
        new_unit = (not line.strip() or _LIST_ITEM.match(line) or line.startswith(('|', '#'))
                    or (current and current[0].startswith(('|', '#'))))
        if new_unit and current:
            found.append((start, '\n'.join(current)))
            current = []
        if line.strip():
            if not current:
                start = number
            current.append(line)
    if current:
        found.append((start, '\n'.join(current)))
    return found


def _masked(raw):
    """Return a unit's text with code spans, link targets, URLs and tags blanked."""
    text = _blank_all(raw, _CODE_SPAN)
    text = _blank_all(text, _LINK_TARGET)
    text = _blank_all(text, _REFERENCE_DEFINITION)
    text = _blank_all(text, _URL)
    text = _blank_all(text, _TAG)
    text = _blank_all(text, _REFERENCE, 'numbers')
    text = _blank_all(text, _YEAR)
    return _blank_all(text, _ORDINAL, 2)


def _word_char(c):
    return c.isalnum() or c == '_' or unicodedata.category(c).startswith('M')


def numbers(raw, first_line=1):
    """Return the figures (:class:`Number`) of one unit of prose."""
    text = _masked(raw)
    found = []
    for match in _NUMBER.finditer(text):
        start, end = match.span()
        before = text[start - 1] if start else ' '
        after = text[end] if end < len(text) else ' '
        if _word_char(before) or before in '.)]' or (_word_char(after) and after != 'x') \
                or (after == 'x' and end + 1 < len(text) and _word_char(text[end + 1])):
            continue   # part of a name (q2, UR5e, v1.2, 2n) or an index ((M⁻¹)22)
        if after == '.' and end + 1 < len(text) and text[end + 1].isdigit():
            continue   # a version (1.2.3) or an address
        tail = text[end:]
        follower = _FOLLOWER.match(tail)
        unit = _UNIT.match(tail[follower.end():] if follower else tail)
        found.append(Number(match.group(0), first_line + text.count('\n', 0, start),
                            unit.group(1) if unit else '', start))
    return found


def allowed_spans(text, entries):
    """Return the spans of ``text`` that an allow-list entry (phrase or pattern) covers."""
    spans = []
    for entry in entries:
        phrase = entry.get('phrase')
        if phrase is None:
            pattern = entry['pattern']
        else:
            words = [re.escape(w) for w in phrase.split()]
            pattern = (r'(?<![\w.])' if phrase[0].isalnum() else '') + r'\s+'.join(words) + (
                r'(?![\w])' if phrase[-1].isalnum() else '')
        spans += [m.span() for m in re.finditer(pattern, text)]
    return spans


def named_sources(raw):
    """Return the Python files of this repository a unit of prose names (evaluation/claims.py)."""
    found = []
    for match in _SOURCE.finditer(raw):
        for base in ('', 'cnf_fuzzy_ros'):
            path = os.path.join(base, match.group(0)).replace(os.sep, '/')
            if os.path.isfile(os.path.join(SOURCE_ROOT, path)):
                found.append(path)
                break
    return list(dict.fromkeys(found))


def source_values(path):
    """Return the numeric literals of a Python file's code (not its comments or strings)."""
    with open(path, 'rb') as stream:
        tokens = list(tokenize.tokenize(stream.readline))
    values = []
    for token in tokens:
        text = token.string
        if token.type == tokenize.STRING:   # '0.002', an argument given as text
            text = text.strip('\'"')
            if not re.fullmatch(r'\d+(?:\.\d*)?(?:[eE][-+]?\d+)?', text):
                continue
        elif token.type != tokenize.NUMBER or text.endswith(('j', 'J')):
            continue
        values.append(float(int(text, 0)) if text[:2].lower() in ('0x', '0o', '0b')
                      else float(text.replace('_', '')))
    return values


def _walk(document):
    if isinstance(document, dict):
        for value in document.values():
            yield from _walk(value)
    elif isinstance(document, list):
        for value in document:
            yield from _walk(value)
    else:
        yield document


def _values_of_text(text):
    values = [m.group(0) for m in _NUMBER.finditer(text) if re.match(r'\d{4}-\d{2}-', m.group(0))]
    for match in _NUMBER.finditer(text):
        token = match.group(0)
        if re.match(r'\d{4}-\d{2}-', token) or token[-1] in _SUPERSCRIPTS:
            continue
        values.append(float(token))
    return values


def record_values(path):
    """Return every value a record file holds: its numbers, and its strings' numbers."""
    with open(path, encoding='utf-8') as stream:
        text = stream.read()
    if not path.endswith('.json'):
        return [text] + _values_of_text(text)
    values = []
    for value in _walk(json.loads(text)):
        values.append(value)
        if isinstance(value, str):
            values += _values_of_text(value)
    return values


def is_record(root, path):
    """Say whether a path (relative to the root) is a record: a tool's output or config."""
    full = os.path.join(root, path)
    parts = path.split('/')
    inside = len(parts) >= (2 if os.path.isdir(full) else 3)
    return ((inside and parts[0] == 'docs') or parts[0] == 'config') and os.path.exists(full)


def named_records(root, document, raw):
    """Return the record files a unit of prose names (directories give their files)."""
    found = []
    for match in _PATH.finditer(raw):
        name = match.group(0)
        for base in ('', os.path.dirname(document)):
            path = os.path.normpath(os.path.join(base, name)).replace(os.sep, '/')
            if not is_record(root, path):
                continue
            full = os.path.join(root, path)
            if os.path.isdir(full):
                found += sorted(os.path.relpath(p, root).replace(os.sep, '/')
                                for p in glob.glob(os.path.join(full, '*'))
                                if p.endswith(('.json', '.md', '.yaml', '.yml', '.urdf')))
            else:
                found.append(path)
            break
    return list(dict.fromkeys(found))


def _numbers_in(value):
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, str):
        return [v for v in _values_of_text(value) if not isinstance(v, str)]
    if isinstance(value, (list, tuple)):
        return [v for item in value for v in _numbers_in(item)]
    if isinstance(value, dict):
        return [v for item in value.values() for v in _numbers_in(item)]
    return []


def configuration_constants(root):
    """
    Return the constants of the configuration, taken from the repository.

    The values of config/paper.yaml, the schema's defaults, any-arm defaults and bounds, the
    tuner's four bounds (campaigns/torque_bound.BOUNDS) and the Monte Carlo goal
    (report/montecarlo_report.robustness_markdown's ``goal_rms``).
    """
    from cnf_fuzzy_ros.report.montecarlo_report import robustness_markdown
    from cnf_fuzzy_ros.campaigns.torque_bound import BOUNDS
    from cnf_fuzzy_ros.params.schema import SCHEMA
    with open(os.path.join(root, 'config', 'paper.yaml'), encoding='utf-8') as stream:
        values = _numbers_in(yaml.safe_load(stream))
    for spec in SCHEMA:
        values += _numbers_in([spec.default, spec.any_arm, spec.minimum, spec.maximum])
    values += _numbers_in(BOUNDS)
    values.append(inspect.signature(robustness_markdown).parameters['goal_rms'].default)
    return sorted(set(values))


def load_allow_list(root):
    """Return the allow-list of docs/paper_constants.yaml: [{'phrase' or 'pattern', 'reason'}]."""
    with open(os.path.join(root, ALLOW_LIST), encoding='utf-8') as stream:
        entries = yaml.safe_load(stream)['constants']
    for entry in entries:
        what = entry.get('phrase', entry.get('pattern'))
        if not what or not entry.get('reason') or ('phrase' in entry) == ('pattern' in entry):
            raise ValueError(f'{ALLOW_LIST}: {what!r} needs a phrase or a pattern, and a reason')
    return entries


class Finding:
    """One number of a document and its verdict: why it passes, or that it is untraced."""

    def __init__(self, document, number, verdict, records=()):
        self.document, self.number, self.verdict = document, number, verdict
        self.records = tuple(records)

    @property
    def untraced(self):
        return self.verdict == 'untraced'

    def __str__(self):
        named = f' (names {", ".join(self.records)}, none holds it)' if self.records else ''
        return (f'{self.document}:{self.number.line}: {self.number.text}'
                f'{" " + self.number.unit if self.number.unit else ""} is {self.verdict}'
                f'{named}')


def check_text(root, document, text, constants=None, allow_list=None):
    """Return a :class:`Finding` for every figure of a document's prose."""
    constants = configuration_constants(root) if constants is None else constants
    allow_list = load_allow_list(root) if allow_list is None else allow_list
    cache, findings = {}, []
    caption = ([], [])   # what the paragraph a list or a table follows names
    for first, raw in units(text):
        records = named_records(root, document, raw)
        sources = named_sources(raw)
        if raw.startswith('#'):
            caption = ([], [])
        elif _LIST_ITEM.match(raw) or raw.startswith('|'):
            records, sources = records + caption[0], sources + caption[1]
        else:
            caption = (records, sources)
        masked = _masked(raw)
        spans = allowed_spans(masked, allow_list)
        for number in numbers(raw, first):
            if any(s <= number.position < e for s, e in spans):
                findings.append(Finding(document, number, 'allowed'))
                continue
            if any(number.equals(c) for c in constants):
                findings.append(Finding(document, number, 'a constant'))
                continue
            source = next((path for path in sources if any(
                number.equals(v) for v in cache.setdefault(
                    path, source_values(os.path.join(SOURCE_ROOT, path))))), None)
            if source:
                findings.append(Finding(document, number, f'a constant of {source}'))
                continue
            holder = None
            for record in records:
                if record not in cache:
                    cache[record] = record_values(os.path.join(root, record))
                if any(number.matches(v) for v in cache[record]):
                    holder = record
                    break
            findings.append(Finding(document, number, f'traced to {holder}', ())
                            if holder else Finding(document, number, 'untraced', records))
    return findings


def check(root, documents=DOCUMENTS):
    """Return the findings of every document under ``root``."""
    constants, allow_list = configuration_constants(root), load_allow_list(root)
    findings = []
    for document in documents:
        with open(os.path.join(root, document), encoding='utf-8') as stream:
            text = stream.read()
        findings += check_text(root, document, text, constants, allow_list)
    return findings
