"""Smoke test of scripts/benchmark_estimators.py: two participants, cheap contenders."""

from __future__ import annotations

import json

from _scripts import load_script

from exo_ctrl.estimation.interface import load_model


def _module():
    return load_script("benchmark_estimators")


def test_main_tables_json_plots_and_refit(data_dir, tmp_path, capsys):
    """LOO over ADL002 and ADL004: tables per protocol, the JSON layout of the issue, plots,
    and --fit-out writes a loadable model with its provenance."""
    out = tmp_path / "loo.json"
    fitted = tmp_path / "m.json"
    rc = _module().main(["--data", str(data_dir / "ue_adl"), "--participants", "ADL002",
                         "ADL004", "--estimators", "person_constant", "person_linear",
                         "--json", str(out), "--plots", str(tmp_path / "p"),
                         "--fit-out", str(fitted)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "== trial1 ==" in text and "comb hair" in text and "person_linear" in text
    r = json.loads(out.read_text())
    for name in ("person_constant", "person_linear"):
        for proto in ("zero-shot", "trial1", "first-fifth"):
            e = r["estimators"][name][proto]
            assert e["overall_mae_deg"] > 0
            assert set(e["per_task"]) == {"forward_reach", "reach_across", "drinking",
                                          "comb_hair"}
            assert set(e["per_participant"]) == {"ADL002", "ADL004"}
    m = load_model(fitted)
    assert m.provenance["contender"] == r["fitted"]["name"]
    assert "ADL002 ADL004" in m.provenance["data"]
    assert len(list((tmp_path / "p").glob("*.png"))) == 3


def test_main_unknown_estimator_exits_2(data_dir, capsys):
    """An unknown contender name exits 2 listing the known ones."""
    assert _module().main(["--data", str(data_dir / "ue_adl"), "--participants", "ADL001",
                           "ADL002", "--estimators", "oracle"]) == 2
    assert "person_linear" in capsys.readouterr().err
