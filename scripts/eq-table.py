#!/usr/bin/env python3
"""Print the ARCHITECTURE.md table of thesis equations cited in the doc
comment of a function (crates/*/src), as `| eq. N | functions |` rows.
Test functions (inside `mod tests`-style modules) are left out."""
import collections, glob, re

rows = collections.defaultdict(set)
for f in sorted(glob.glob('crates/*/src/**/*.rs', recursive=True)):
    crate = f.split('/src/')[0].split('/')[-1]
    module = f.split('/src/')[1][:-3].replace('/', '::')
    doc, in_tests = [], False
    for line in open(f).read().split('\n'):
        t = line.strip()
        if re.match(r'mod \w*tests\b', t):
            in_tests = True
        if t.startswith('///'):
            doc.append(t)
            continue
        m = re.match(r'(pub(\(crate\))? )?(const )?fn (\w+)', t)
        if m and doc and not in_tests:
            for eq in re.findall(r'eqs?\. ?(\d+\.\d+)', ' '.join(doc)):
                rows[eq].add(f'`{crate}::{module}::{m.group(4)}`')
        if not t.startswith('#['):
            doc = []

def key(e):
    a, b = e.split('.')
    return int(a), int(b)

print('| equation | functions whose doc cites it |')
print('|---|---|')
for eq in sorted(rows, key=key):
    print(f"| eq. {eq} | {', '.join(sorted(rows[eq]))} |")
