"""Smoke test of the QP IK benchmark module through scripts/bench.py (no speed asserted)."""

from __future__ import annotations

import json
import math

from _scripts import load_script


def test_bench_qp_runs_and_reports_rows(tmp_path, capsys):
    """bench.py --only qp --quick prints the QP and pink rows and writes them as JSON."""
    bench = load_script("bench")
    out = tmp_path / "bench.json"
    assert bench.main(["--only", "qp", "--quick", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    names = [r["name"] for r in rows]
    assert any("one iteration (marginal)" in n for n in names)
    assert any("pink" in n for n in names)
    marginal = next(r for r in rows if "marginal" in r["name"])
    assert math.isfinite(marginal["value"]) and marginal["value"] > 0.0
    assert "solve_ik_qp" in capsys.readouterr().out
