"""Smoke test of the IK benchmark module through the scripts/bench.py driver."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_bench_ik_quick_prints_the_table(tmp_path, capsys):
    """`bench.py --only ik --quick --json` runs, prints the IK rows and writes them as JSON."""
    spec = importlib.util.spec_from_file_location("bench", ROOT / "scripts" / "bench.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench"] = bench
    spec.loader.exec_module(bench)  # type: ignore[union-attr]
    out = tmp_path / "ik.json"
    assert bench.main(["--only", "ik", "--quick", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "solve_ik, one pose, all 8 branches" in text
    rows = json.loads(out.read_text())["rows"]
    names = {r["name"] for r in rows}
    assert any(n.startswith("solve_ik_batch N=") for n in names)
    acc = [r for r in rows if r["name"].startswith("exo_ctrl accuracy")]
    assert acc and all(r["value"] < 100.0 for r in acc)  # pm / prad: below 1e-10
