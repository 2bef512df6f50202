"""Smoke test of the IK benchmark module through the scripts/bench.py driver."""

from __future__ import annotations

import json

from _scripts import load_script


def test_bench_ik_quick_prints_the_table(tmp_path, capsys):
    """`bench.py --only ik --quick --json` runs, prints the IK rows and writes them as JSON."""
    bench = load_script("bench")
    out = tmp_path / "ik.json"
    assert bench.main(["--only", "ik", "--quick", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "solve_ik, one pose, all 8 branches" in text
    rows = json.loads(out.read_text())["rows"]
    names = {r["name"] for r in rows}
    assert any(n.startswith("solve_ik_batch N=") for n in names)
    acc = [r for r in rows if r["name"].startswith("exo_ctrl accuracy")]
    assert acc and all(r["value"] < 100.0 for r in acc)  # pm / prad: below 1e-10
