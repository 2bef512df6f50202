"""The README's quickstart runs as written and prints what the README says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _last_place(token: str) -> float:
    """One unit in the last printed place of a number token: '7.59' -> 0.01, '6e-05' -> 1e-05."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (-decimals + (int(exponent) if exponent else 0))


def same_output(got: str, expected: str) -> bool:
    """Printed lines equal as text between the numbers, and as numbers to one unit in the last
    printed place (a value on a rounding boundary may print either way on another CPU)."""
    a, b = got.strip().splitlines(), expected.strip().splitlines()
    if len(a) != len(b):
        return False
    for la, lb in zip(a, b, strict=True):
        if _NUMBER.sub("#", la) != _NUMBER.sub("#", lb):
            return False
        for x, y in zip(_NUMBER.findall(la), _NUMBER.findall(lb), strict=True):
            if abs(float(x) - float(y)) > 1.000001 * max(_last_place(x), _last_place(y)):
                return False
    return True


def test_same_output_compares_numbers_not_digits():
    """same_output: text must match; numbers may differ by one unit in their last place only."""
    assert same_output("7.59 ('a',) True", "7.6 ('a',) True")
    assert same_output("prints 6e-05", "prints 7e-05")
    assert not same_output("prints 6e-05", "prints 8e-05")
    assert not same_output("7.59 True", "7.62 True")
    assert not same_output("7.59 True", "7.59 False")
    assert not same_output("1\n2", "1")


def test_quickstart_prints_what_the_readme_states():
    """Execute the Quickstart code block and compare its output with the block after it."""
    text = README.read_text()
    section = text.split("## Quickstart", 1)[1]
    blocks = re.findall(r"```(\w*)\n(.*?)```", section, flags=re.S)
    code = next(body for lang, body in blocks if lang == "python")
    expected = next(body for lang, body in blocks if lang == "")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README quickstart", "exec"), {})
    assert same_output(out.getvalue(), expected), out.getvalue()


def test_readme_commands_match_ci():
    """The README's test command is the one .ci/run runs."""
    ci = (README.parent / ".ci" / "run").read_text()
    assert 'pip install -e ".[dev]"' in README.read_text()
    assert "python -m pytest -q" in README.read_text() and "python -m pytest -q" in ci


def test_library_tour_blocks_run(tmp_path, monkeypatch):
    """Every Python block of the Library tour runs and prints what its '# prints:' comments say."""
    text = README.read_text()
    section = text.split("## Library tour", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        expected = re.findall(r"# prints: (.+)$", code, flags=re.M)
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(code, "README library tour", "exec"), {})
        got = out.getvalue().split("\n")[:len(expected)]
        assert same_output("\n".join(got), "\n".join(e.strip() for e in expected)), got
    assert (tmp_path / "pose.html").stat().st_size > 100_000
