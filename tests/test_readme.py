"""The README's quickstart runs as written and prints what the README says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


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
    assert out.getvalue().strip() == expected.strip()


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
        assert out.getvalue().split("\n")[:len(expected)] == [e.strip() for e in expected]
    assert (tmp_path / "pose.html").stat().st_size > 100_000
