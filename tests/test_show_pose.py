"""Smoke tests of scripts/show_pose.py: joint angles, IK target, trajectory, live server."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import exo_ctrl
from exo_ctrl.viz import page_commands

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "show_pose.py"


@pytest.fixture(scope="module")
def show_pose():
    """The script as a module."""
    spec = importlib.util.spec_from_file_location("show_pose", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _objects(page: Path) -> set[str]:
    return {c["path"] for c in page_commands(page.read_text()) if c["type"] == "set_object"}


def test_q_writes_page_and_json(show_pose, tmp_path, capsys):
    """--q in degrees: the page has the arm and overlays; JSON has q [rad] and the swivel."""
    q_deg = [20.0, 30.0, 10.0, 70.0, 0.0, 10.0, 0.0]
    page, js = tmp_path / "p.html", tmp_path / "p.json"
    assert show_pose.main(["--q", *map(str, q_deg), "--html", str(page), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "swivel" in out and "head target Pm" in out
    objs = _objects(page)
    assert "/meshcat/arm/visuals/upper_arm_0" in objs
    assert "/meshcat/overlays/head_target" in objs and "/meshcat/overlays/ellipsoid" in objs
    summary = json.loads(js.read_text())
    arm = exo_ctrl.load_arm()
    (row,) = summary["configurations"]
    np.testing.assert_allclose(row["q_rad"], np.radians(q_deg), atol=1e-12)
    assert row["swivel_rad"] == pytest.approx(float(exo_ctrl.swivel_angle(arm, np.radians(q_deg))))
    S = arm.p_world_shoulder
    np.testing.assert_allclose(summary["head_target"], S + [-0.05, 0.15, 0.25], atol=1e-12)


def test_target_solves_every_branch_and_shows_ghosts(show_pose, tmp_path):
    """--target/--swivel-deg: every branch puts the wrist on target at the swivel; ghosts drawn."""
    page, js = tmp_path / "ik.html", tmp_path / "ik.json"
    target, swivel_deg = [0.35, -0.15, -0.1], -30.0
    assert show_pose.main(["--target", *map(str, target), "--swivel-deg", str(swivel_deg),
                           "--html", str(page), "--json", str(js), "--no-head-target"]) == 0
    arm = exo_ctrl.load_arm()
    rows = json.loads(js.read_text())["configurations"]
    assert len(rows) >= 2 and rows[0]["label"].endswith("(cmd)") and rows[0]["within_limits"]
    for r in rows:
        q = np.array(r["q_rad"])
        c = exo_ctrl.joint_centers(arm, q)
        np.testing.assert_allclose(c.wrist, target, atol=1e-9)
        assert math.degrees(float(exo_ctrl.swivel_angle(arm, q))) == pytest.approx(swivel_deg,
                                                                                   abs=1e-6)
    objs = _objects(page)
    ghosts = {p.split("/")[3] for p in objs if p.startswith("/meshcat/ghosts/")}
    assert len(ghosts) == len(rows) - 1
    assert "/meshcat/overlays/head_target" not in objs
    summary = json.loads(js.read_text())
    cmd_branch = rows[0]["label"].removesuffix(" (cmd)")
    arcs = summary["feasible_swivel_deg"][cmd_branch]
    assert any(lo <= swivel_deg <= hi for lo, hi in arcs)  # the commanded q is within limits
    drawn = {p for p in objs if p.startswith("/meshcat/overlays/swivel/feasible/")}
    assert len(drawn) == len(arcs)


def test_left_arm_default_head_target_is_medial(show_pose, tmp_path):
    """--side left: the default head target is medial for the left arm (-y of its shoulder)."""
    js = tmp_path / "l.json"
    assert show_pose.main(["--side", "left", "--q", "0", "20", "0", "60", "0", "0", "0",
                           "--html", str(tmp_path / "l.html"), "--json", str(js)]) == 0
    arm = exo_ctrl.load_arm(side="left")
    Pm = np.array(json.loads(js.read_text())["head_target"])
    np.testing.assert_allclose(Pm - arm.p_world_shoulder, [-0.05, -0.15, 0.25], atol=1e-12)


def test_trajectory_plays_and_bad_files_fail(show_pose, tmp_path, capsys):
    """--trajectory: an animation with markers is written; a file without q exits 1."""
    arm = exo_ctrl.load_arm()
    t = np.linspace(0.0, 1.0, 21)
    q = arm.neutral() + np.outer(np.sin(t), [0.3, 0.2, 0.0, 0.4, 0.0, 0.0, 0.0])
    c = exo_ctrl.joint_centers(arm, q)
    rec = tmp_path / "rec.npz"
    np.savez(rec, q=q, t=t, p_world_elbow=c.elbow, p_world_wrist=c.wrist, upper_arm_length=0.31,
             forearm_length=0.26)
    page, js = tmp_path / "traj.html", tmp_path / "traj.json"
    assert show_pose.main(["--trajectory", str(rec), "--html", str(page), "--fps", "10",
                           "--json", str(js)]) == 0
    summary = json.loads(js.read_text())
    assert summary["frames"] == 11 and summary["samples"] == 21
    assert summary["upper_arm_length"] == pytest.approx(0.31, abs=1e-12)
    assert summary["forearm_length"] == pytest.approx(0.26, abs=1e-12)
    cmds = page_commands(page.read_text())
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    paths = {a["path"] for a in anim["animations"]}
    assert {"/meshcat/markers/elbow", "/meshcat/markers/wrist",
            "/meshcat/arm/visuals/forearm_0"} <= paths
    bad = tmp_path / "bad.npz"
    np.savez(bad, t=t)
    assert show_pose.main(["--trajectory", str(bad), "--html", str(page)]) == 2
    assert "has no 'q'" in capsys.readouterr().err
    centres = tmp_path / "centres.npz"
    np.savez(centres, t=t, p_world_shoulder=c.shoulder, p_world_elbow=c.elbow,
             p_world_wrist=c.wrist)
    assert show_pose.main(["--trajectory", str(centres), "--html", str(page), "--json",
                           str(js)]) == 0
    measured = json.loads(js.read_text())["measured_swivel_deg"]
    np.testing.assert_allclose(np.radians(measured), exo_ctrl.swivel_angle(arm, q), atol=1e-9)
    assert show_pose.main(["--trajectory", str(tmp_path / "none.npz"), "--html", str(page)]) == 2
    assert show_pose.main(["--target", "0.3", "0", "0", "--html", str(page)]) == 2


def test_live_mode_serves_on_loopback_and_prints_url(show_pose, capsys):
    """Without --html the viewer is served and its 127.0.0.1 URL printed."""
    assert show_pose.main(["--q", "0", "20", "0", "60", "0", "0", "0", "--serve-for-s", "0"]) == 0
    out = capsys.readouterr().out
    assert "viewer: http://127.0.0.1:" in out


def test_head_target_from_chest_and_po(show_pose, tmp_path, capsys):
    """--po-m/--chest-m give Pm = Pch + R_chest Po (Eq. 38); --po-m alone is an error."""
    js = tmp_path / "h.json"
    args = ["--q", "0", "20", "0", "60", "0", "0", "0", "--html", str(tmp_path / "h.html")]
    assert show_pose.main([*args, "--po-m", "-0.1", "0.3", "--chest-m", "0.05", "0.2", "-0.1",
                           "--json", str(js)]) == 0
    Pm = np.array(json.loads(js.read_text())["head_target"])
    # upright chest facing +x: Po's forward is world +x, its up world +z
    np.testing.assert_allclose(Pm, [0.05 - 0.1, 0.2, -0.1 + 0.3], atol=1e-12)
    assert show_pose.main([*args, "--po-m", "-0.1", "0.3"]) == 2
    assert "needs a chest point" in capsys.readouterr().err
