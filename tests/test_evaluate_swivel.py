"""Smoke test of scripts/evaluate_swivel.py: main() on one or two trials per task."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "evaluate_swivel.py"


def _module():
    spec = importlib.util.spec_from_file_location("evaluate_swivel", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["evaluate_swivel"] = mod  # dataclasses look their module up here
    spec.loader.exec_module(mod)
    return mod


def test_main_paper_protocol_writes_json_and_plots(data_dir, tmp_path, capsys):
    """One trial per task, first-fifth calibration: table, JSON keys and Fig. 8-like PNGs."""
    out = tmp_path / "r.json"
    rc = _module().main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL001",
                         "--trials", "2", "--json", str(out), "--plots", str(tmp_path / "p"),
                         "--save-params", str(tmp_path / "est.json")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "forward reach" in text and "3.98" in text and "3.77" in text
    r = json.loads(out.read_text())
    for task in ("forward_reach", "reach_across", "drinking", "comb_hair"):
        t = r["per_task"][task]
        assert t["frames"] > 0
        assert t["phi_ref_mae_deg"] >= 0 and t["phi_fin_mae_deg"] >= 0
    assert r["overall"]["phi_ref_mae_deg"] >= 0 and r["overall"]["phi_fin_mae_deg"] >= 0
    assert r["baseline"]["constant_mae_deg"] >= 0
    assert r["params"]["type"] == "SwivelEstimator"
    assert len(list((tmp_path / "p").glob("*.png"))) == 4
    assert (tmp_path / "est.json").exists()


def test_main_calibrate_on_other_trials(data_dir, capsys):
    """--calibrate-on-trials 1 fits on trial 1 and scores trial 2 only."""
    mod = _module()
    assert mod.main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL002",
                     "--trials", "1,2", "--tasks", "FA", "--calibrate-on-trials", "1"]) == 0
    assert "whole trial 1" in capsys.readouterr().out


def test_main_unknown_participant_fails_cleanly(data_dir):
    """A participant folder that does not exist raises the library's DataFormatError."""
    from exo_ctrl.exceptions import DataFormatError

    with pytest.raises(DataFormatError, match="not found"):
        _module().main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL999"])
