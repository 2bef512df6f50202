"""Smoke test of scripts/evaluate_swivel.py: main() on one or two trials per task."""

from __future__ import annotations

import json

import numpy as np
from _scripts import load_script


def _module():
    return load_script("evaluate_swivel")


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
    fw = r["body_frame"]["forward_world"]
    assert len(fw) == 3 and abs(np.linalg.norm(fw) - 1.0) < 1e-9 and fw[1] > 0.8  # faces lab +Y
    ha = r["human_angles"]
    assert len(ha["p001_deg"]) == len(ha["p999_deg"]) == 7
    assert all(lo <= hi for lo, hi in zip(ha["p001_deg"], ha["p999_deg"], strict=True))
    assert 0.0 <= ha["within_limits_fraction"] <= 1.0
    va = r["validation"]["vs_authors"]
    assert set(va) == {"elbow_flexion", "forearm_pronation", "shoulder_elevation",
                       "elbow_flexion_segments"}
    assert va["elbow_flexion"]["r"] > 0.99 and va["elbow_flexion_segments"]["r"] > 0.99
    assert all(set(v) >= {"r", "rms_deg", "offset_deg"} for v in va.values())
    assert len(list((tmp_path / "p").glob("*.png"))) == 4
    assert (tmp_path / "est.json").exists()


def test_main_calibrate_on_other_trials(data_dir, capsys):
    """--calibrate-on-trials 1 fits on trial 1 and scores trial 2 only."""
    mod = _module()
    assert mod.main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL002",
                     "--trials", "1,2", "--tasks", "FA", "--calibrate-on-trials", "1"]) == 0
    assert "whole trial 1" in capsys.readouterr().out


def test_main_unknown_participant_fails_cleanly(data_dir, capsys):
    """A participant folder that does not exist exits 2 with the DataFormatError's message."""
    assert _module().main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL999"]) == 2
    assert "not found" in capsys.readouterr().err


def test_main_default_and_earlier_choices(data_dir, tmp_path, capsys):
    """Defaults: head region, ||W|| <= 1, body frame and body chest; the earlier choices
    (lab frame, lab chest) and a marker chest frame are selectable, recorded in the JSON,
    and Po stays inside its search region."""
    mod = _module()
    base = ["--data", str(data_dir / "ue_adl"), "--participant", "ADL001", "--trials", "2"]
    out = tmp_path / "d.json"
    assert mod.main([*base, "--json", str(out)]) == 0
    fit = json.loads(out.read_text())["fit"]
    assert (fit["po_region"], fit["norm_rule"], fit["chest_frame"], fit["frame"]) == (
        "head", "at_most", "body", "body")
    po = json.loads(out.read_text())["params"]["head_target"]
    assert fit["po_search_y_m"][0] <= po["y"] <= fit["po_search_y_m"][1]
    assert fit["po_search_z_m"][0] <= po["z"] <= fit["po_search_z_m"][1]
    for w in ("below", "above"):
        assert np.linalg.norm(json.loads(out.read_text())["params"]["orientation"][w]
                              ["weights"]) <= 1.0 + 1e-9
    out2 = tmp_path / "o.json"
    assert mod.main([*base, "--po-region", "wide", "--norm-rule", "equal", "--chest-frame",
                     "tilt", "--json", str(out2)]) == 0
    r = json.loads(out2.read_text())
    assert (r["fit"]["po_region"], r["fit"]["chest_frame"]) == ("wide", "tilt")
    assert r["fit"]["po_search_y_m"] == [-0.30, 0.10]
    assert "chest frame tilt" in capsys.readouterr().out
    out3 = tmp_path / "l.json"
    assert mod.main([*base, "--frame", "lab", "--chest-frame", "lab", "--json", str(out3)]) == 0
    r = json.loads(out3.read_text())
    assert (r["fit"]["frame"], r["fit"]["chest_frame"]) == ("lab", "lab")


def test_main_without_both_regions_fits_phi_ref_only(data_dir, tmp_path, capsys):
    """Calibration frames all on one side of phi_ref: delta_phi is skipped and said so."""
    out = tmp_path / "n.json"
    assert _module().main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL001",
                           "--trials", "2", "--tasks", "FA", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["params"]["orientation"] is None
    assert "has 0 samples" in r["fit"]["delta_phi_note"]
    assert r["overall"]["phi_fin_mae_deg"] == r["overall"]["phi_ref_mae_deg"]
    assert "delta_phi not fitted" in capsys.readouterr().out


def test_main_with_the_default_estimator_and_protocols(data_dir, tmp_path, capsys):
    """--estimator default --protocol trial1 / zero-shot on one task, trials 1-2: the estimate
    column and its JSON figures; zero-shot scores the same frames as trial1."""
    mod = _module()
    out = {}
    for proto in ("trial1", "zero-shot"):
        path = tmp_path / f"{proto}.json"
        assert mod.main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL003",
                         "--trials", "1,2", "--tasks", "A", "--protocol", proto,
                         "--estimator", "default", "--json", str(path)]) == 0
        out[proto] = json.loads(path.read_text())
    text = capsys.readouterr().out
    assert "estimate" in text and "IN-SAMPLE" in text
    t1, zs = out["trial1"], out["zero-shot"]
    assert zs["protocol"] == "zero_shot" and t1["protocol"] == "calibrate_on_trial_1"
    for r in (t1, zs):
        assert r["overall"]["estimate_mae_deg"] >= 0
        assert r["per_task"]["reach_across"]["estimate_mae_deg"] >= 0
        assert r["estimator"]["kind"] == exo_ctrl_kind()
    assert t1["overall"]["estimate_frames"] == zs["overall"]["estimate_frames"] > 0
    assert t1["overall"]["estimate_frames"] == t1["overall"]["frames"]
    assert t1["baseline"]["constant_mae_deg"] == zs["baseline"]["constant_mae_deg"]


def exo_ctrl_kind() -> str:
    """The kind of the shipped default."""
    import exo_ctrl

    return exo_ctrl.load_estimator("default").kind


def test_main_rejects_an_unknown_estimator(data_dir, capsys):
    """An estimator that is neither shipped nor a file exits 2 naming the shipped ones."""
    assert _module().main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL001",
                           "--estimator", "oracle"]) == 2
    assert "default" in capsys.readouterr().err
