#!/usr/bin/env python3
"""One citation style for the thesis (issue #9, "Readable references").

The project writes "§6.12" for a section and "eq. 8.19" for an equation of
N. E. Pears' 1989 thesis. This script finds *bare* references ("(4.3, 6.12)",
"thesis 6.2", "8.7: ...", "per 5.6") in the comments of the Rust sources and
in the Markdown docs, and rewrites them in that style.

Usage (from anywhere; paths are relative to the repository root):

    scripts/cite-style.py              rewrite the files in place
    scripts/cite-style.py --dry-run    print a unified diff, write nothing
    scripts/cite-style.py --check      list file:line of every bare reference
                                       and exit 1 if there is one (tidy / CI)
    scripts/cite-style.py --report     list the ambiguous cases (a number that
                                       is both a section and an equation and
                                       whose context does not say which)
    --thesis PATH                      the thesis text (default
                                       ../shared/thesis/pears-1989-agv-guidance.txt
                                       relative to the repository root; from a
                                       git worktree, to its main checkout)
    --root DIR                         scan DIR instead of this repository
    --explain                          list every bare reference, kind and rule
    --write-index                      read the thesis, write its numbers to
                                       scripts/thesis-index.json (committed)

Without the thesis beside the repository (a CI clone) the committed
scripts/thesis-index.json gives the same numbers. Exit status: 0; 1 with
--check when there are bare references; 3 when neither the thesis text nor
the index can be read (the tidy test fails under CI, skips elsewhere).

Standard library only. Deterministic and idempotent: a second run changes
nothing, and `--check` after a run is clean.

What is scanned
  * `crates/**/*.rs` and `tests/**/*.rs`: the text of `//`, `///`, `//!`
    comments and of `/* */` comments. String and char literals and code are
    never touched; inside comments, `inline code` spans and ``` fenced ```
    blocks are left alone too.
  * `*.md` under `crates/`, `docs/`, `calibration/`, and `ARCHITECTURE.md`,
    `README.md`: the prose, without fenced code blocks, inline code spans and
    link targets.

What the thesis says (data read at run time from the thesis file)
  * sections: the numbers of the headings (`## 6.12 Data Processing ...`)
    and of the table of contents (`6.12<TAB>The data processing routine`);
  * equations: the labels at the right of the display equations
    (`$$ ... \\quad (4.3)$$`).
  The script stops with an error if either list comes out implausibly short
  (the file is not the thesis).

What a reference is
  A number N.M or N.M.K (N a digit 1-9) in scanned text, not glued to a
  word, a dot or another digit. Numbers joined by ",", ";", "/", "–", "-",
  "and", "or", "to" form a list ("(4.3, 6.12)", "7.1–7.6", "5.31 and 5.32");
  each member may carry its own prefix ("§5.7.1, eqs. 5.20–5.30").

  A whole list is left alone, as values and not references, when
  * a member is neither a real section nor a real equation (0.5, 1.01, 2.0,
    1.12–2.97: a range of values);
  * it is followed by a unit (m, mm, cm, km, s, ms, µs, ns, rad, °, %, Hz,
    kHz, V, mV, ...), by "×" or an operator, by a letter or by "-" + a letter
    (figure parts "8.10a", names "sample-8.10.3-x"), or by "–"/"-" and a
    plain number ("1.4–5×");
  * it is preceded by "=", "×", "±", "≈", "<", ">", "≤", "≥", "+", "*", "~",
    "/", a minus sign glued to it, a digit, or "digit –" (a value range).

  A member is already styled ("covered") when it, or an earlier member of
  its list that it is compatible with, carries a prefix: "§", "eq."/"eqs."
  (also "eq"/"eqs"/"equation(s)", optionally before "("), "Table(s)",
  "figure(s)"/"fig.", "chapter(s)", "plate(s)", "appendix", "section(s)".
  A prefix is inherited across a list but not across ";", and "eq." is only
  inherited by a real equation ("eq. 4.3, 6.12": 6.12 is no equation, so it
  is bare). Word prefixes ("equation 4.3", "section 5.7.2", "Table 4.2",
  "figure 3.1a") are left as written; they are not ambiguous.

  Styling (what the rewrite does):
  * a bare member that is only a section becomes "§N.M";
  * a bare member that is only an equation becomes "eq. N.M"; a run of
    consecutive bare equation members of one list is prefixed once with
    "eqs." ("(5.14–5.16)" -> "(eqs. 5.14–5.16)"), as in "eqs. 4.1 and 4.2";
  * section lists and ranges carry "§" on every member: "§7.1–§7.6",
    "§4.3, §6.12" (the style chosen for lists; "§§" and "§7.1–7.6" are
    rewritten to it, and "§ 4.3" to "§4.3");
  * "eq 4.3"/"eqs 5.1" get their dot ("eq. 4.3", "eqs. 5.1").

  A bare member that is both a real section and a real equation is decided
  by its context, by the first of these rules that speaks ("the thesis" is
  the thesis file: its headings, labels and where each equation is printed):
   0. "thesis 6.8, ..." (the module headers' form) cites sections;
   1. a range ("–", "to") has one kind: "5.5–5.16" (5.16 is only an
      equation), "7.1–7.6" after a section;
   2. it is the section that an equation cited with it is printed in:
      "(7.37, 7.38, 7.5)", "7.6 (7.39–7.43, table 7.1)" -> §7.5, §7.6;
   3. left bare before an explicit "eq." of its list, it is the contrast:
      "(8.7, eq. 4.3)", "(8.2, 8.3, eq. 8.1)" -> §8.7, §8.3;
   4. cited in a pair with the section its equation is printed in:
      "(4.4, 4.6.2)" (eq. 4.4, the speed of sound, is printed in §4.6.2);
   5. every other member of its list whose kind is known is a section:
      "(thesis 3.4.1, 4.4, 6.12, 8.1–8.7)", "(6.15, 7.6)";
   6. its comment block (a run of comment lines, a Markdown paragraph)
      writes it, or an equation range around it, with "eq." / "§" and only
      one of them ("eqs. 4.1 and 4.2" ... "put through 4.1 and 4.2");
   7. it labels a formula written next to it: a symbolic "=" shortly before
      it in the line ("`r = d̄ / Δθ` (5.5–5.7)", "`f(r) = 0` (6.1, A3.9)";
      not a value "α = 0 (8.3)"), after its parenthesis and a colon
      ("(7.6, 7.7): `ẏ = V θ'`"), or right after "N.M:" ("7.3: κ = −k_p
      k_pd y − k_p θ'"; but "7.6: k_p = 10" states the section's values),
      or it is a short comment after a line of code that assigns
      ("let y = y₁ + ...; // 4.2");
   8. the words say equation: "Equation 5.25 (inverse of 4.3)";
   9. it is cited for a statement of the section: "(4.2: 10 cm)",
      "(8.7: “about ±1 cm”)", "8.6's", "as 8.9 says", "the filter of 8.2",
      "the rig's 0.5 s, 8.1";
  10. its file writes it with "eq." / "§", and only one of them;
  11. its file cites it as a section in a "thesis ..." list (rule 0);
  12. otherwise "§" (sections are what prose cites most), and the case is
      listed by --report (file:line, both readings from the thesis, the line).
  `--explain` lists every bare reference with the kind and the rule chosen.
"""

import argparse
import json
import difflib
import os
import re
import sys

# ---------------------------------------------------------------- thesis ----

SECTION_HEADING = re.compile(r'^#{1,6}\s*(?:\*\*)?\s*(A?[1-9](?:\.\d+)+)\s+\S')
TOC_LINE = re.compile(r'^\s*([1-9](?:\.\d+)+)\s+\S')
EQ_LABEL = re.compile(r'\(\s*(?:\\text\{\s*)?(A?\d+\.\d+)\s*\}?\s*\)\s*\.?\s*\$\$\s*$')
FIGURE_LINE = re.compile(r'^\s*(?:-\s+)?(\d+\.\d+)[a-z]?\s+\S')
TABLE_LINE = re.compile(r'^\|\s*(\d+\.\d+)\s*\|')


class Thesis:
    """What the thesis numbers: sections (number -> title), equations
    (number -> (formula text, the section it is printed in)), the tables and
    the figures of its lists."""

    def __init__(self, text):
        self.sections, self.equations = {}, {}
        self.tables, self.figures = set(), set()
        part, current = None, None
        for line in text.split('\n'):
            head = re.match(r'^#+\s*(CONTENTS|LIST OF FIGURES|LIST OF TABLES|LIST OF PLATES'
                            r'|LIST OF SYMBOLS|CHAPTER 1)\b', line)
            if head:
                part = head.group(1)
            m = SECTION_HEADING.match(line)
            if m:
                current = m.group(1)
            elif part == 'CONTENTS':
                m = TOC_LINE.match(line)
            if m:
                title = re.sub(r'</?b>|\*\*|\(\*|\*\)|\t.*$|\.{3,}.*$', ' ',
                               line[m.end(1):].strip())
                self.sections.setdefault(m.group(1), ' '.join(title.split()).strip(' .'))
                continue
            if part == 'LIST OF FIGURES':
                f = FIGURE_LINE.match(line)
                if f:
                    self.figures.add(f.group(1))
            if part == 'LIST OF TABLES':
                t = TABLE_LINE.match(line)
                if t:
                    self.tables.add(t.group(1))
            if '$$' in line:
                e = EQ_LABEL.search(line)
                if e:
                    body = line[:e.start()].replace('$$', '').replace('\\quad', '')
                    self.equations.setdefault(
                        e.group(1), (' '.join(body.split())[:60], current))
        if len(self.sections) < 50 or len(self.equations) < 100 or not self.tables \
                or len(self.figures) < 50:
            sys.exit(f'cite-style: only {len(self.sections)} sections, '
                     f'{len(self.equations)} equations, {len(self.tables)} tables and '
                     f'{len(self.figures)} figures found; is this the thesis text?')

    @classmethod
    def from_index(cls, data):
        """The numbers as `to_index` wrote them (scripts/thesis-index.json)."""
        t = cls.__new__(cls)
        t.sections = dict(data['sections'])
        t.equations = {k: (v[0], v[1]) for k, v in data['equations'].items()}
        t.tables, t.figures = set(data['tables']), set(data['figures'])
        return t

    def to_index(self):
        return {'sections': self.sections,
                'equations': {k: list(v) for k, v in self.equations.items()},
                'tables': sorted(self.tables), 'figures': sorted(self.figures)}

    def kinds(self, num):
        """The kinds of reference `num` can be: {SEC, EQ}."""
        k = set()
        if num in self.sections:
            k.add(SEC)
        if num in self.equations:
            k.add(EQ)
        return k

    def known(self, num):
        return (num in self.sections or num in self.equations or num in self.tables
                or num in self.figures)

    def home(self, num):
        """The section equation `num` is printed in, or None."""
        return self.equations.get(num, (None, None))[1]


# ------------------------------------------------------- scanned text -------
#
# Every scanned file is turned into a "virtual" text of the same length in
# which the prose that may be rewritten is kept as it is, comment markers and
# whitespace outside it become blanks (so a list can run over a line break
# of a doc comment), and everything else (code, strings, inline code) becomes
# OPAQUE. Positions map one to one, so edits found in the virtual text apply
# to the file directly.

OPAQUE = '\x01'


def _mask_inline(chars, text, start, end):
    """Blank `code spans` and, for Markdown, link targets in text[start:end]."""
    seg = text[start:end]
    for m in re.finditer(r'(`+)(?:.+?)\1|\]\([^)\s]*\)', seg):
        for k in range(start + m.start(), start + m.end()):
            chars[k] = OPAQUE


def rust_virtual(src):
    n = len(src)
    keep = bytearray(n)          # 1: comment prose; 2: comment marker
    i = 0
    ident = re.compile(r'[A-Za-z0-9_]')
    raw = re.compile(r'(?:b|c)?r(#*)"')
    plain = re.compile(r'(?:b|c)?"')
    while i < n:
        c = src[i]
        if src.startswith('//', i):
            j = i + 2
            while j < n and src[j] in '/!':
                j += 1
            end = src.find('\n', i)
            end = n if end < 0 else end
            for k in range(i, j):
                keep[k] = 2
            for k in range(j, end):
                keep[k] = 1
            i = end
            continue
        if src.startswith('/*', i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith('/*', j):
                    depth, j = depth + 1, j + 2
                elif src.startswith('*/', j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            body_end = j - 2 if depth == 0 else j
            for k in range(i, j):
                keep[k] = 2
            k = i + 2
            if k < body_end and src[k] in '*!':
                k += 1
            line_start = True
            for k in range(k, body_end):
                ch = src[k]
                if ch == '\n':
                    line_start = True
                    keep[k] = 2
                elif line_start and ch in ' \t*':
                    keep[k] = 2
                else:
                    line_start = False
                    keep[k] = 1
            i = j
            continue
        if c in 'rbc"' and (i == 0 or not ident.match(src[i - 1])):
            m = raw.match(src, i)
            if m:
                close = '"' + m.group(1)
                e = src.find(close, m.end())
                i = n if e < 0 else e + len(close)
                continue
            m = plain.match(src, i)
            if m:
                j = m.end()
                while j < n and src[j] != '"':
                    j += 2 if src[j] == '\\' else 1
                i = j + 1
                continue
            if c == 'b' and src.startswith("b'", i):
                i += 1
                c = "'"
        if c == "'":
            if i + 1 < n and src[i + 1] == '\\':
                j = i + 2
                j += 1
                while j < n and src[j] != "'":
                    j += 1
                i = j + 1
                continue
            if i + 2 < n and src[i + 2] == "'":
                i += 3
                continue
            i += 1
            continue
        i += 1
    chars = [ch if keep[k] == 1 else (ch if ch.isspace() else (' ' if keep[k] == 2 else OPAQUE))
             for k, ch in enumerate(src)]
    # Fenced code in doc comments and inline code spans: opaque.
    pos, fence = 0, False
    for line in src.split('\n'):
        start, end = pos, pos + len(line)
        pos = end + 1
        kept = [k for k in range(start, end) if keep[k] == 1]
        if not kept:
            if line.strip() and not any(keep[k] == 2 for k in range(start, end)):
                fence = False
            continue
        prose = ''.join(src[k] for k in kept).strip()
        if prose.startswith('```'):
            fence = not fence
            for k in kept:
                chars[k] = OPAQUE
            continue
        if fence:
            for k in kept:
                chars[k] = OPAQUE
            continue
        _mask_inline(chars, src, kept[0], kept[-1] + 1)
        for k in range(start, end):
            if keep[k] == 0 and not src[k].isspace():
                chars[k] = OPAQUE
    return ''.join(chars)


def markdown_virtual(src):
    chars = list(src)
    pos, fence = 0, None
    for line in src.split('\n'):
        start, end = pos, pos + len(line)
        pos = end + 1
        m = re.match(r'\s*(```+|~~~+)', line)
        if fence is not None or m:
            if m and fence is None:
                fence = m.group(1)[0]
            elif m and m.group(1)[0] == fence:
                fence = None
            for k in range(start, end):
                chars[k] = OPAQUE
            continue
        _mask_inline(chars, src, start, end)
    return ''.join(chars)


# ---------------------------------------------------------- references ------

NUM = re.compile(r'(?<![\w.])(A?\d{1,3}\.\d{1,3}(?:\.\d{1,3})?)(?![\w])(?!\.\w)')
SEP = r'\s*(?:,\s*(?:and\s+|or\s+)?|;|/|–|—|-|\s(?:and|or|to|&)\s)\s*'
PREFIX = (r'(?P<pre>§§?\s*'
          r'|(?P<eqw>[Ee]qs?)(?P<eqdot>\.?)\s*\(?'
          r'|[Ee]quations?\s*\(?'
          r'|[Tt]ables?\s+|[Ff]igs?\.\s*|[Ff]igures?\s+|[Cc]hapters?\s+|[Cc]h\.\s*'
          r'|[Pp]lates?\s+|[Aa]ppendix\s+|[Ss]ections?\s+|[Ss]ect?\.\s*)')
BETWEEN = re.compile(r'(?P<sep>' + SEP + r')(?:' + PREFIX + r')?$', re.S)
LOOKBACK = re.compile(r'(?<![\w])' + PREFIX + r'$')
UNIT = re.compile(r'\s?(?:m/s²?|rad/s|mm|cm|km|m|s|ms|µs|us|ns|rad|mrad|°C?|%|Hz|kHz|MHz|'
                  r'mV|V|mA|A|W|kΩ|Ω|K|deg|dB|px|kg|g|N|k|M|G|[KMG]i?B|kB|x)(?![\w])')
AFTER_VALUE = re.compile(r'\s*(?:[×=<>±^+·]|\*(?!\*)|x(?!\w))|-[A-Za-z]|\s*[–—-]\s*\d|[/²³⁻]|\s*\.\.\.?\s*\d'
                         r'|\s+(?:to|and|or)\s+\d+(?![.\d])|\s+per\b|\s+times\b'
                         r'|\s*…\s*\d')
BEFORE_VALUE_SPACED = re.compile(r'(?:[=×±≈<>≤≥+~/·]|(?<!\*)\*)\s*$|\d\s*[–—-]\s*$|\d\s+$|\d\s*…\s*$')
BEFORE_VALUE_GLUED = re.compile(r'[-−+/\\:^$#@\'"~]$')
RANGE_SEP = re.compile(r'–|—|(?<![\w])-(?![\w])|\bto\b')

SEC, EQ = '§', 'eq'


def prefix_kind(pre):
    """(kind, restyle) of a prefix: kind SEC, EQ, 'table', 'figure', 'section'
    (the word), 'other'; restyle True for the styled forms "§", "eq."."""
    p = pre.strip().lower()
    if p.startswith('§'):
        return SEC
    if p.startswith('equation'):
        return 'equation'
    if p.startswith('eq'):
        return EQ
    if p.startswith('tab'):
        return 'table'
    if p.startswith('fig'):
        return 'figure'
    if p.startswith('sec'):
        return 'section'
    return 'other'


def compatible(kind, num, thesis):
    return {SEC: num in thesis.sections, 'section': num in thesis.sections,
            EQ: num in thesis.equations, 'equation': num in thesis.equations,
            'table': num in thesis.tables, 'figure': num in thesis.figures}.get(kind, True)


class Member:
    """One number of a list, with its own prefix (if any)."""

    def __init__(self, m, pre_match, off, group_prefix='pre'):
        self.num = m.group(1)
        self.start, self.end = m.start(1), m.end(1)
        self.pre = self.pre_span = self.eq_word = None
        if pre_match is not None and pre_match.group('pre'):
            self.pre = pre_match.group('pre')
            self.pre_span = (off + pre_match.start('pre'), off + pre_match.end('pre'))
            if pre_match.group('eqw'):
                self.eq_word = (off + pre_match.start('eqw'), off + pre_match.end('eqw'),
                                bool(pre_match.group('eqdot')))
        self.sep_before = None      # the separator before it (not for the first)
        self.covered = None         # kind of the prefix that covers it
        self.kind = None            # SEC or EQ, decided for a bare member
        self.rule = None            # the rule that decided it
        self.lst = None


def find_lists(virt):
    """Group the numbers of the virtual text into lists of members."""
    lists, cur, last_end = [], [], None
    for m in NUM.finditer(virt):
        if cur:
            b = BETWEEN.match(virt, last_end, m.start())
            if b and b.end() == m.start():
                mem = Member(m, b, 0)
                mem.sep_before = b.group('sep')
                cur.append(mem)
                last_end = m.end()
                continue
            lists.append(cur)
        back_start = max(0, m.start() - 30)
        lb = LOOKBACK.search(virt, back_start, m.start())
        cur = [Member(m, lb, 0)]
        last_end = m.end()
    if cur:
        lists.append(cur)
    for lst in lists:
        for mem in lst:
            mem.lst = lst
    return lists


def is_value_list(virt, lst, thesis):
    """A list of values (or names), not of references."""
    for mem in lst:
        if not thesis.known(mem.num):
            return True
        if UNIT.match(virt, mem.end) and (mem is lst[-1] or mem.pre is None):
            return True
    if AFTER_VALUE.match(virt, lst[-1].end):
        return True
    first = lst[0]
    if first.pre is None:
        head = virt[max(0, first.start - 12):first.start]
        if BEFORE_VALUE_GLUED.search(head) or BEFORE_VALUE_SPACED.search(head):
            return True
    return False


def block_of(virt, pos):
    """(start, end) of the comment block or paragraph around pos: the lines
    around it up to a blank line or a line without prose."""
    def stops(line):
        t = line.strip()
        return not t or t[0] == OPAQUE
    start = virt.rfind('\n', 0, pos) + 1
    while start > 0:
        p = virt.rfind('\n', 0, start - 1) + 1
        if stops(virt[p:start - 1]):
            break
        start = p
    end = virt.find('\n', pos)
    end = len(virt) if end < 0 else end
    while end < len(virt):
        q = virt.find('\n', end + 1)
        q = len(virt) if q < 0 else q
        if stops(virt[end + 1:q]):
            break
        end = q
    return start, end


def num_key(s):
    return tuple(int(x) for x in s.lstrip('A').split('.'))


def kind_of(mem):
    """The kind a member is known to have (its prefix, or a decision that is
    not a default), or None."""
    if mem.covered is not None:
        return {'equation': EQ, 'section': SEC}.get(mem.covered, mem.covered)
    if mem.rule not in (None, 'default'):
        return mem.kind
    return None


def explicit_kind(mem):
    """The kind its author wrote: "§", "eq.", "equation", "section" (own or
    inherited along the list), else None."""
    return {'equation': EQ, 'section': SEC, SEC: SEC, EQ: EQ}.get(mem.covered)


def mentions(members, num):
    """(written as an equation, written as a section) by the authors: `num`
    itself, or an explicit equation range of the same chapter around it."""
    as_eq = as_sec = False
    for a in members:
        k = explicit_kind(a)
        if a.num == num:
            as_eq |= k == EQ
            as_sec |= k == SEC
        i = a.lst.index(a)
        if k == EQ and i + 1 < len(a.lst):
            b = a.lst[i + 1]
            if explicit_kind(b) == EQ and RANGE_SEP.search(b.sep_before) \
                    and a.num.split('.')[0] == num.split('.')[0] == b.num.split('.')[0] \
                    and num_key(a.num) <= num_key(num) <= num_key(b.num):
                as_eq = True
    return as_eq, as_sec


FORMULA_AFTER = re.compile(r'[^:;.()]{0,30}\):\s*([^;]*)')
SYMBOLIC_EQUATION = re.compile(r':\s*`?([^\s=,;:]{1,12})\s*=(?!\s*[\d.−-]*\d)')
STATEMENT_AFTER = re.compile(r'(?::(?!\s*$)|\'s\b|’s\b|\s+(?:says|gives|calls|is\s+inconsistent))')
STATEMENT_BEFORE = re.compile(r'(?:(?<![\w])(?:as|of|in|by|see|per)\s+|\d\s?(?:cm|mm|m|s|ms|%|°),\s*)$')
WORDS_SAY_EQUATION = re.compile(r'(?:\b[Ee]quations?\b|\binverse of\b|\bformula\b)[^.;:]*$')
THESIS_BEFORE = re.compile(r'(?<![\w])thesis\s+$')


def formula_near(src, lst):
    """The list labels a formula written next to it: a "=" in the same line
    shortly before it (since the last ". ", ";" or ":"), or after its
    closing parenthesis and a colon ("(7.6, 7.7): ẏ = V θ', ..."), or a
    symbolic one right after "N.M:" ("7.3: κ = −k_p k_pd y − k_p θ'";
    "7.6: k_p = 10" states values of the section, not an equation)."""
    first, last = lst[0], lst[-1]
    line_start = src.rfind('\n', 0, first.start) + 1
    # a short comment after code on its line: "let y = ...; // 4.2"
    code = re.match(r'\s*([^/\s][^\n]*?)//[/!]?([^\n]*)$',
                    src[line_start:src.find('\n', first.start) % (len(src) + 1)])
    if code and '=' in code.group(1) and len(code.group(2).strip()) <= 25:
        return True
    before = src[max(line_start, first.start - 60):first.start]
    before = re.split(r'(?<![.\d])\.\s|;\s?|:\s', before)[-1]
    for m in re.finditer(r'(?<![=!<>])[=≈](?!=)', before):
        # "r = d̄ / Δθ", "f(r) = 0"; not a value "α = 0"
        if not re.match(r'\s*[\d.−-]*\d', before[m.end():]) or \
                re.search(r'\w\([^)]*\)\s*$', before[:m.start()]):
            return True
    line_end = src.find('\n', last.end)
    after = src[last.end:len(src) if line_end < 0 else line_end]
    m = FORMULA_AFTER.match(after)
    if m and re.search(r'(?<![=!<>])=(?!=)', m.group(1)) and \
            src[first.start - 1:first.start] == '(':
        return True
    return bool(SYMBOLIC_EQUATION.match(after))


def decide(src, virt, lists, thesis):
    """Decide SEC or EQ for every bare member of `lists` (one file)."""
    all_members = [m for lst in lists for m in lst]
    for mem in all_members:
        if mem.covered is None:
            k = thesis.kinds(mem.num)
            if len(k) == 1:
                mem.kind, mem.rule = next(iter(k)), 'only'
    blocks = {}

    def open_members():
        return [m for m in all_members if m.covered is None and m.kind is None]

    def block_members(mem):
        key = block_of(virt, mem.start)
        if key not in blocks:
            blocks[key] = [m for m in all_members if key[0] <= m.start < key[1]]
        return blocks[key]

    def in_section(eq, sec):
        h = thesis.home(eq)
        return h is not None and (h == sec or h.startswith(sec + '.'))

    def set_(mem, kind, rule):
        mem.kind, mem.rule = kind, rule

    def neighbours(mem):
        """The other members of its list, and of a parenthesised list right
        after it ("7.6 (7.39–7.43, table 7.1)")."""
        lst = mem.lst
        near = [m for m in lst if m is not mem]
        if re.match(r'\s*\(', virt[lst[-1].end:lst[-1].end + 3]):
            near += [m for l in lists if l[0].start > lst[-1].end
                     and re.fullmatch(r'\s*\([^()]*', virt[lst[-1].end:l[0].start])
                     for m in l]
        return near

    progress = True
    while progress:
        progress = False
        for mem in open_members():
            lst, i = mem.lst, mem.lst.index(mem)
            near = neighbours(mem)
            # 0. "thesis 6.8, ...": the module headers cite sections so
            if THESIS_BEFORE.search(virt, max(0, lst[0].start - 8), lst[0].start):
                set_(mem, SEC, 'thesis')
                progress = True
                continue
            # 1. a range has one kind
            for j in (i - 1, i + 1):
                if 0 <= j < len(lst) and RANGE_SEP.search(lst[max(i, j)].sep_before or ''):
                    k = kind_of(lst[j])
                    if k in (SEC, EQ):
                        set_(mem, k, 'range')
                        break
            # 2. the section that equations cited with it are printed in
            if mem.kind is None and any(kind_of(m) == EQ and m.num != mem.num
                                        and in_section(m.num, mem.num) for m in near):
                set_(mem, SEC, 'home')
            # 3. left bare before an explicit "eq." of the same list: a section
            if mem.kind is None and any(m.start > mem.start and m.pre is not None
                                        and explicit_kind(m) == EQ for m in lst):
                set_(mem, SEC, 'contrast')
            # 4. cited, in a pair, with the section its equation is printed in
            home = thesis.home(mem.num)
            pair = [m for m in lst if m is not mem]
            if mem.kind is None and len(lst) == 2 and home is not None \
                    and not in_section(mem.num, mem.num) \
                    and (lst[1].sep_before or '').strip() != ';' \
                    and any(m.num == home and kind_of(m) == SEC for m in pair):
                set_(mem, EQ, 'beside-home')
            # 5. a list of sections
            if mem.kind is None:
                known = {kind_of(m) for m in lst if m is not mem} - {None}
                if known == {SEC}:
                    set_(mem, SEC, 'list')
            progress |= mem.kind is not None
    for mem in open_members():
        # 6. the comment block writes it as one kind
        as_eq, as_sec = mentions(block_members(mem), mem.num)
        if as_eq != as_sec:
            set_(mem, EQ if as_eq else SEC, 'block')
            continue
        # 7. next to a formula
        if formula_near(src, mem.lst):
            set_(mem, EQ, 'formula')
            continue
        # 8. the words say equation: "Equation 5.25 (inverse of 4.3)"
        if WORDS_SAY_EQUATION.search(virt, max(0, mem.lst[0].start - 40), mem.lst[0].start):
            set_(mem, EQ, 'words')
            continue
        # 8b. a statement of the section: "N.M: 10 cm", "N.M's", "as N.M
        #    says", "the filter of N.M" (not followed by a formula, rule 7)
        if len(mem.lst) == 1 and (STATEMENT_AFTER.match(virt, mem.end) or
                                  STATEMENT_BEFORE.search(virt, max(0, mem.start - 12),
                                                          mem.start)):
            set_(mem, SEC, 'statement')
            continue
        # 9. the file writes it as one kind
        as_eq, as_sec = mentions(all_members, mem.num)
        if as_eq != as_sec:
            set_(mem, EQ if as_eq else SEC, 'file')
            continue
        # 11. the file's header ("thesis 8.8, 8.9") names it as a section
        if any(m.num == mem.num and m.rule == 'thesis' for m in all_members):
            set_(mem, SEC, 'header')
            continue
        set_(mem, SEC, 'default')
    # A range or list whose partner was settled only now follows it.
    for mem in all_members:
        if mem.rule == 'default':
            for other in mem.lst:
                if other is not mem and other.rule in ('block', 'formula', 'file') \
                        and RANGE_SEP.search((mem.lst[max(mem.lst.index(mem),
                                                          mem.lst.index(other))].sep_before
                                              or '')) and abs(mem.lst.index(mem)
                                                              - mem.lst.index(other)) == 1:
                    set_(mem, other.kind, 'range')


def analyse(src, virt, thesis):
    """Edits [(start, end, replacement)] for one file, and its members."""
    lists = [lst for lst in find_lists(virt) if not is_value_list(virt, lst, thesis)]
    # Coverage by prefixes, own or inherited along the list (not across ";").
    for lst in lists:
        inherited = None
        for mem in lst:
            if mem.sep_before is not None and mem.sep_before.strip() == ';':
                inherited = None
            if mem.pre is not None:
                inherited = mem.covered = prefix_kind(mem.pre)
                continue
            if inherited is not None and not compatible(inherited, mem.num, thesis):
                inherited = None
            mem.covered = inherited
    decide(src, virt, lists, thesis)

    edits, members = [], []
    for lst in lists:
        for i, mem in enumerate(lst):
            members.append(mem)
            if mem.covered == SEC:
                # "§§", "§ 4.3", an inherited "§": one "§" glued to every member.
                if mem.pre is None:
                    edits.append((mem.start, mem.start, '§'))
                    mem.rule = 'restyle'
                elif mem.pre != '§':
                    edits.append((mem.pre_span[0], mem.pre_span[1], '§'))
                    mem.rule = 'restyle'
                continue
            if mem.covered == EQ:
                if mem.eq_word is not None and not mem.eq_word[2]:
                    edits.append((mem.eq_word[1], mem.eq_word[1], '.'))
                    mem.rule = 'restyle'
                continue
            if mem.covered is not None:
                continue
            if mem.kind == SEC:
                edits.append((mem.start, mem.start, '§'))
                continue
            prev = lst[i - 1] if i > 0 else None
            nxt = lst[i + 1] if i + 1 < len(lst) else None
            if prev is not None and prev.covered is None and prev.kind == EQ \
                    and mem.sep_before.strip() != ';':
                continue    # a run of bare equations: "eqs." is written once
            plural = (nxt is not None and nxt.covered is None and nxt.kind == EQ
                      and nxt.sep_before.strip() != ';')
            edits.append((mem.start, mem.start, 'eqs. ' if plural else 'eq. '))
    return edits, members


def apply(src, edits):
    out, pos = [], 0
    for s, e, r in sorted(edits):
        out.append(src[pos:s])
        out.append(r)
        pos = e
    out.append(src[pos:])
    return ''.join(out)


# ---------------------------------------------------------------- files -----

def repo_root():
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# The thesis' numbers, derived by --write-index and committed: a clone
# without ../shared/thesis beside it (CI's) checks against the same data.
INDEX = os.path.join('scripts', 'thesis-index.json')


def default_thesis(root):
    """../shared/thesis/... beside the repository; in a `git worktree`,
    beside the main checkout that owns it."""
    rel = os.path.join('..', 'shared', 'thesis', 'pears-1989-agv-guidance.txt')
    first = os.path.join(root, rel)
    dot_git = os.path.join(root, '.git')
    if not os.path.exists(first) and os.path.isfile(dot_git):
        with open(dot_git, encoding='utf-8') as f:
            m = re.match(r'gitdir:\s*(.+)', f.read().strip())
        if m:
            gitdir = os.path.normpath(os.path.join(root, m.group(1)))
            # <main>/.git/worktrees/<name> -> <main>
            main = os.path.dirname(os.path.dirname(os.path.dirname(gitdir)))
            candidate = os.path.join(main, rel)
            if os.path.exists(candidate):
                return candidate
    return first


def scanned_files(root):
    files = []
    for top, exts in (('crates', ('.rs', '.md')), ('tests', ('.rs',)), ('docs', ('.md',)),
                      ('calibration', ('.md',))):
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, top)):
            dirnames[:] = sorted(d for d in dirnames if d not in ('target', '.git'))
            for f in sorted(filenames):
                if f.endswith(exts):
                    files.append(os.path.join(dirpath, f))
    for f in ('ARCHITECTURE.md', 'README.md'):
        if os.path.exists(os.path.join(root, f)):
            files.append(os.path.join(root, f))
    return files


def line_of(src, pos):
    return src.count('\n', 0, pos) + 1


def line_text(src, pos):
    s = src.rfind('\n', 0, pos) + 1
    e = src.find('\n', pos)
    return src[s:len(src) if e < 0 else e].strip()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument('--check', action='store_true',
                      help='list file:line of bare references; exit 1 if any')
    mode.add_argument('--dry-run', action='store_true', help='print a unified diff only')
    mode.add_argument('--report', action='store_true',
                      help='list the ambiguous cases (section and equation, context silent)')
    mode.add_argument('--explain', action='store_true',
                      help='list every bare reference with the kind chosen and the rule')
    ap.add_argument('--thesis', help='thesis text (default: ../shared/thesis/'
                    'pears-1989-agv-guidance.txt relative to the repository root)')
    ap.add_argument('--root', help='the tree to scan (default: this repository; the '
                    'default thesis is found from this repository either way)')
    ap.add_argument('--stats', action='store_true', help='print counts to stderr')
    ap.add_argument('--write-index', action='store_true',
                    help=f'read the thesis and write its numbers to {INDEX} (committed, so '
                    'that a clone without the thesis beside it checks the same way)')
    args = ap.parse_args()

    path = args.thesis or default_thesis(repo_root())
    root = os.path.abspath(args.root) if args.root else repo_root()
    index = os.path.join(repo_root(), INDEX)
    try:
        with open(path, encoding='utf-8') as f:
            thesis = Thesis(f.read())
    except OSError as e:
        if args.write_index or args.thesis:
            print(f'cite-style: cannot read the thesis: {e}', file=sys.stderr)
            sys.exit(3)
        try:
            with open(index, encoding='utf-8') as f:
                thesis = Thesis.from_index(json.load(f))
        except (OSError, ValueError, KeyError) as e2:
            print(f'cite-style: cannot read the thesis ({e}) nor {INDEX} ({e2})',
                  file=sys.stderr)
            sys.exit(3)
    if args.write_index:
        with open(index, 'w', encoding='utf-8') as f:
            json.dump(thesis.to_index(), f, ensure_ascii=False, indent=1, sort_keys=True)
            f.write('\n')
        print(f'wrote {INDEX}: {len(thesis.sections)} sections, {len(thesis.equations)} '
              f'equations, {len(thesis.tables)} tables, {len(thesis.figures)} figures')
        return

    counts = {'§': 0, 'eq.': 0, 'ambiguous': 0, 'restyled': 0}
    rules, bare_lines, changed_files = {}, [], 0
    for path in scanned_files(root):
        rel = os.path.relpath(path, root)
        with open(path, encoding='utf-8') as f:
            src = f.read()
        virt = rust_virtual(src) if path.endswith('.rs') else markdown_virtual(src)
        edits, members = analyse(src, virt, thesis)
        for mem in members:
            if mem.rule == 'restyle':
                counts['restyled'] += 1
            elif mem.covered is None:
                counts['§' if mem.kind == SEC else 'eq.'] += 1
                counts['ambiguous'] += mem.rule == 'default'
                rules[mem.rule] = rules.get(mem.rule, 0) + 1
                if args.explain:
                    print(f'{rel}:{line_of(src, mem.start)}: {mem.num} -> {mem.kind} '
                          f'({mem.rule})    {line_text(src, mem.start)}')
            if args.report and mem.covered is None and mem.rule == 'default':
                eq_text, eq_home = thesis.equations[mem.num]
                print(f'{rel}:{line_of(src, mem.start)}: {mem.num}: '
                      f'§{mem.num} "{thesis.sections[mem.num]}" or eq. {mem.num} '
                      f'(in §{eq_home}): {eq_text}\n    {line_text(src, mem.start)}')
        if not edits or args.report or args.explain:
            continue
        new = apply(src, edits)
        if args.check:
            for ln in sorted({line_of(src, s) for s, _, _ in edits}):
                start = [m.start() for m in re.finditer('^', src, re.M)][ln - 1]
                bare_lines.append(f'{rel}:{ln}: {line_text(src, start)}')
            continue
        changed_files += 1
        if args.dry_run:
            sys.stdout.writelines(difflib.unified_diff(
                src.splitlines(keepends=True), new.splitlines(keepends=True),
                'a/' + rel, 'b/' + rel))
        else:
            with open(path, 'w', encoding='utf-8') as f:
                f.write(new)
    if args.stats or not (args.check or args.dry_run or args.report or args.explain):
        by_rule = ', '.join(f'{k} {v}' for k, v in sorted(rules.items()))
        print(f'cite-style: {counts["§"]} bare reference(s) to §, {counts["eq."]} to eq. '
              f'({counts["ambiguous"]} ambiguous, § by default), {counts["restyled"]} '
              f'prefix(es) restyled, {changed_files} file(s) changed; decided by: {by_rule}',
              file=sys.stderr)
    if args.check and bare_lines:
        print('bare thesis references (scripts/cite-style.py restyles them as '
              '"§N.M" / "eq. N.M"):')
        print('\n'.join(bare_lines))
        sys.exit(1)


if __name__ == '__main__':
    main()
