"""The README's worked example runs as written (doctest)."""

import doctest
from pathlib import Path

README = Path(__file__).resolve().parents[1] / 'README.md'


def test_worked_example():
    text = README.read_text()
    example = text.split('### Worked example', 1)[1].split('```python', 1)[1].split('```', 1)[0]
    test = doctest.DocTestParser().get_doctest(example, {}, 'README worked example', None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.summarize(verbose=False).failed == 0
    assert len(test.examples) >= 8
