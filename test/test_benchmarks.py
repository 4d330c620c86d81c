"""
Every benchmark runs to its end in its quick mode, and prints each figure with a verdict.

The figures of a quick run mean nothing (a few samples on whatever the machine is doing), so
nothing here compares them with their targets: this holds the benchmarks to running against
the code as it is now, and to the form every benchmark's output takes
(test/crossstrip_testing/verdicts.py): a figure with its target and verdict, a detail under
one (indented), a markdown table whose rows carry a verdict (or say they are the baseline),
a heading, or a blank line.
"""

import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted(path.name for path in (ROOT / 'bench').glob('*.py')
                    if not path.name.startswith('_'))      # _source_tree: a helper
VERDICT = re.compile(r'\b(PASS|MISS)\b')
FIGURE = re.compile(r'\[target .+: (PASS|MISS)\]$')
TABLE_RULE = re.compile(r'^\|(-+\|)+$')


def malformed(lines):
    """Return the lines that are none of the forms a benchmark may print."""
    bad, header = [], False
    for line in lines:
        if not line.strip() or line.startswith('#') or line.startswith('  '):
            header = False
        elif line.startswith('|'):
            if TABLE_RULE.match(line):
                continue
            if not header:
                header = True          # the first row of a table names its columns
                continue
            if not (VERDICT.search(line) or '(baseline)' in line or '(no target)' in line):
                bad.append(line)
        elif not FIGURE.search(line):
            bad.append(line)
        else:
            header = False
    return bad


def test_the_form_check_tells_figures_from_stray_lines():
    good = ['forward kinematics: 1e7 /s [target >= 5e6 /s: PASS]', '  detail 3 ms', '',
            '| a | b |', '|---|---|', '| x | 1 ms: MISS |', '| y | (baseline) |', '# heading']
    assert malformed(good) == []
    assert malformed(['SDO round trip: 0.2 ms']) == ['SDO round trip: 0.2 ms']
    assert malformed(['| a | b |', '|---|---|', '| x | 1 ms |']) == ['| x | 1 ms |']


@pytest.mark.slow
@pytest.mark.parametrize('benchmark', BENCHMARKS)
def test_benchmark_runs_in_its_quick_mode(benchmark):
    # This tree first; the rest (crossstrip_interfaces, sourced by make test) after it.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT), os.environ.get('PYTHONPATH', '')) if p))
    done = subprocess.run([sys.executable, str(ROOT / 'bench' / benchmark), '--quick'],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f'{benchmark} exited {done.returncode}:\n{done.stderr[-4000:]}'
    lines = done.stdout.splitlines()
    assert any(FIGURE.search(line) or VERDICT.search(line) for line in lines), done.stdout
    assert malformed(lines) == [], done.stdout
