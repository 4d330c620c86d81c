"""
The suite waits on what it waits for: a fixed wait says, on its line, what kind of wait it is.

The rule (doc/tests-and-benchmarks.md): a test waits on the event it needs -- a message, a
state, a frame -- with a deadline only a failure reaches. A fixed wait (``time.sleep``, a spin
``until(lambda: False, ...)``) is only one of four kinds, named on its line: ``# pace:`` the
rate of a loop that has its own deadline, ``# duration:`` how long something lasts, which is
what the test is about, ``# window:`` a span watched for what must not happen, ``# backoff:``
the pause between retries.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KINDS = ('pace', 'duration', 'window', 'backoff')
FIXED = ('time.sleep(', 'until(lambda: False')


def test_every_fixed_wait_in_the_tests_and_benchmarks_says_its_kind():
    unsaid = []
    for path in sorted([*ROOT.glob('test/**/*.py'), *ROOT.glob('bench/*.py')]):
        if path.name == Path(__file__).name:
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if any(fixed in line for fixed in FIXED) and \
                    not any(f'# {kind}:' in line for kind in KINDS):
                unsaid.append(f'{path.relative_to(ROOT)}:{number}: {line.strip()}')
    assert not unsaid, 'fixed waits that do not say their kind:\n' + '\n'.join(unsaid)
