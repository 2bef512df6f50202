"""Smoke test of the estimator benchmark module through the scripts/bench.py driver."""

from __future__ import annotations

import json

from _scripts import load_script


def test_bench_estimators_quick_prints_the_rows(tmp_path, capsys):
    """`bench.py --only estimators --quick` times predict_one and batches of both models."""
    bench = load_script("bench")
    out = tmp_path / "est.json"
    assert bench.main(["--only", "estimators", "--quick", "--json", str(out)]) == 0
    assert "predict_one" in capsys.readouterr().out
    rows = json.loads(out.read_text())["rows"]
    names = [r["name"] for r in rows]
    for model in ("default", "paper"):
        for state in ("zero-shot", "calibrated"):
            assert sum(n.startswith(model) and state in n for n in names) == 2
    assert all(r["value"] > 0 for r in rows)
