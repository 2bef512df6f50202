"""Smoke test of scripts/interaction_energy.py on a short piece of one real trial."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _scripts import load_script


def _load():
    return load_script("interaction_energy")


def test_main_writes_table_and_json(data_dir, tmp_path, capsys):
    """main() on 0.3 s of one trial prints the table and writes the issue's JSON keys."""
    mod = _load()
    out = tmp_path / "ie.json"
    rc = mod.main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL002", "--tasks", "F",
                   "--trials", "2", "--laws", "null_space", "--max-duration-s", "0.3",
                   "--json", str(out), "--plots", str(tmp_path)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "transp. J" in text and "10.84" in text and "energy balance" in text
    doc = json.loads(out.read_text())
    assert doc["conditions"]["transparent"]["energy_J"] > 0.0
    for name in ("transparent", "paper", "ideal"):
        assert doc["conditions"][name]["per_task"]["F"]["energy_J"] >= 0.0
    assert set(doc["reduction_pct"]) == {"paper", "default", "ideal"}
    assert doc["energy_balance"]["max_rel_residual"] < 0.01
    assert {"strap", "plant", "controller_gains", "safety"} <= set(doc["params"])
    assert any(Path(p).is_file() for p in doc["plots"])


def test_bad_participant_exits_2(tmp_path, capsys):
    """A participant folder that does not exist is a one-line error and exit status 2."""
    mod = _load()
    rc = mod.main(["--data", str(tmp_path), "--participant", "NOPE"])
    assert rc == 2
    assert capsys.readouterr().err.startswith("error:")


@pytest.mark.parametrize("gains", ["abc", "10", "1/2/3", "-5/10"])
def test_bad_swivel_gains_exit_2(data_dir, gains, capsys):
    """--swivel-gains that is not k_p/k_d with both >= 0: one-line error naming it, status 2."""
    mod = _load()
    rc = mod.main(["--data", str(data_dir / "ue_adl"), "--participant", "ADL002", "--tasks", "F",
                   "--trials", "2", "--conditions", "ideal", "--laws", "null_space",
                   "--max-duration-s", "0.05", f"--swivel-gains={gains}"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "swivel" in err
