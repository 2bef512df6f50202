"""Smoke test of scripts/simulate_control.py: table, JSON keys, plots, on small sizes."""

from __future__ import annotations

import json
import math

import numpy as np
from _scripts import load_script

import exo_ctrl


def _load():
    return load_script("simulate_control")


def test_main_writes_table_json_and_plots(tmp_path, capsys):
    """main() on small sizes prints the table and writes the issue's JSON keys and PNGs."""
    mod = _load()
    out = tmp_path / "report.json"
    rc = mod.main(["--quick", "--no-progress", "--configs", "1", "--duration-s", "0.2",
                   "--faults-per-kind", "10", "--json", str(out), "--plots", str(tmp_path)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "settling to 1 deg" in text and "NaN torques" in text
    report = json.loads(out.read_text())
    for dotted in ("gravity.max_qdd", "passive.energy_drift_rel", "swivel.settling_time_s",
                   "swivel.final_error_deg", "swivel.hand_drift_m", "faults.injected",
                   "faults.nan_torques", "faults.limit_violations"):
        node = report
        for key in dotted.split("."):
            node = node[key]
        assert isinstance(node, (int, float)), dotted
    assert report["faults"]["nan_torques"] == 0
    assert report["faults"]["limit_violations"] == 0
    assert min(report["faults"]["injected_per_kind"].values()) >= 10
    assert report["gravity"]["max_qdd"] < 1e-9
    for name in ("swivel_regulation.png", "tracking.png", "faults.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_reaching_poses_sit_at_the_reference_swivel():
    """The reaching scenario starts and ends at phi_ref of its wrist, with the wrist in place."""
    mod = _load()
    from exo_ctrl.estimation.reference import reference_swivel

    arm = exo_ctrl.load_arm()
    qa, Ta, Tb = mod.reaching_motion(arm)
    np.testing.assert_allclose(exo_ctrl.forward_kinematics(arm, qa), Ta, atol=1e-9)
    c = exo_ctrl.joint_centers(arm, qa)
    np.testing.assert_allclose(c.wrist, arm.p_world_shoulder + mod.P_REACH_START, atol=1e-9)
    phi_ref = float(reference_swivel(c.shoulder, c.wrist, mod.head_target(arm),
                                     arm.upper_arm_length, arm.forearm_length, arm.down))
    assert abs(math.remainder(float(exo_ctrl.swivel_angle(arm, qa)) - phi_ref, 2 * math.pi)) \
        < 1e-9
    assert bool(arm.within_limits(qa))


def test_settling_time_definition():
    """Settling time is the first time after which the error stays inside the band."""
    mod = _load()
    t = np.arange(6) * 0.1
    assert mod.settling_time(t, np.array([5.0, 2.0, 0.5, 1.5, 0.2, 0.1])) == 0.4
    assert mod.settling_time(t, np.zeros(6)) == 0.0
    assert math.isinf(mod.settling_time(t, np.array([0.0, 0, 0, 0, 0, 2.0])))
