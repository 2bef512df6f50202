"""Smoke test of the QP IK benchmark module through scripts/bench.py (no speed asserted)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_bench_qp_runs_and_reports_rows(tmp_path, capsys):
    """bench.py --only qp --quick prints the QP and pink rows and writes them as JSON."""
    spec = importlib.util.spec_from_file_location("bench", ROOT / "scripts" / "bench.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench"] = bench
    spec.loader.exec_module(bench)
    out = tmp_path / "bench.json"
    assert bench.main(["--only", "qp", "--quick", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    names = [r["name"] for r in rows]
    assert any("one iteration (marginal)" in n for n in names)
    assert any("pink" in n for n in names)
    marginal = next(r for r in rows if "marginal" in r["name"])
    assert math.isfinite(marginal["value"]) and marginal["value"] > 0.0
    assert "solve_ik_qp" in capsys.readouterr().out
