"""Smoke and behaviour tests of scripts/validate_ik.py (the project's main job)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import exo_ctrl

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"


@pytest.fixture(scope="module")
def validate_ik():
    """The script as a module (it is not part of the package)."""
    spec = importlib.util.spec_from_file_location("validate_ik", ROOT / "scripts" /
                                                  "validate_ik.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["validate_ik"] = mod
    spec.loader.exec_module(mod)
    return mod


REQUIRED_KEYS = [
    ("samples",),
    ("closed_form", "recovered_fraction"),
    ("closed_form", "max_position_error_m"),
    ("closed_form", "max_rotation_error_rad"),
    ("closed_form", "max_swivel_error_rad"),
    ("qp", "converged_fraction"),
    ("qp", "median_iterations"),
    ("qp", "max_joint_difference_rad"),
    ("qp", "neutral_start_converged_fraction"),
    ("timing", "closed_form_us_per_pose"),
    ("timing", "qp_us_per_iteration"),
]


def _get(doc: dict, path: tuple[str, ...]):
    for key in path:
        doc = doc[key]
    return doc


def test_main_writes_valid_json_and_plots(validate_ik, tmp_path, capsys):
    """main() on a few samples exits 0, prints the table, writes the JSON keys and PNGs."""
    out = tmp_path / "report.json"
    rc = validate_ik.main(["--samples", "30", "--seed", "3", "--json", str(out),
                           "--plots", str(tmp_path / "plots"), "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "closed form PASSED" in text and "QP IK, one iteration" in text
    rep = json.loads(out.read_text())
    for path in REQUIRED_KEYS:
        assert _get(rep, path) is not None, path
    assert rep["samples"] == 30
    assert rep["closed_form"]["recovered_fraction"] == 1.0
    assert rep["closed_form"]["max_position_error_m"] <= 1e-10
    assert rep["closed_form"]["max_rotation_error_rad"] <= 1e-10
    assert rep["closed_form"]["max_swivel_error_rad"] <= 1e-10
    assert 0.0 <= rep["qp"]["converged_fraction"] <= 1.0
    assert rep["qp"]["converged_fraction"] >= 0.95
    assert rep["qp"]["max_joint_difference_rad"] < 1e-4
    assert rep["by_set"]["random"]["targets"] == 30
    assert rep["by_set"]["workspace"]["targets"] == 6
    ws = rep["by_set"]["workspace"]
    assert ws["ok"] + ws["unreachable"] + ws["infeasible_limits"] == ws["targets"]
    assert rep["timing"]["qp_us_per_iteration"] > 0.0
    for name in ("ik_errors.png", "qp_vs_closed_form.png"):
        png = tmp_path / "plots" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_main_on_another_srs_arm(validate_ik, tmp_path):
    """--urdf/--joints/--tool-frame/--down validate the fixture arm (down = +x)."""
    out = tmp_path / "other.json"
    rc = validate_ik.main(["--samples", "25", "--urdf", str(FIXTURES / "srs_other.urdf"),
                           "--joints", "j1", "j2", "j3", "j4", "j5", "j6", "j7",
                           "--tool-frame", "tool", "--down", "1", "0", "0",
                           "--json", str(out), "--no-progress"])
    assert rc == 0
    rep = json.loads(out.read_text())
    assert rep["arm"]["joints"] == ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]
    assert rep["arm"]["down"] == [1.0, 0.0, 0.0]
    assert rep["closed_form"]["recovered_fraction"] == 1.0
    assert rep["closed_form"]["solutions_over_tolerance"] == 0


def test_exit_status_is_nonzero_when_an_error_exceeds_tolerance(validate_ik, monkeypatch,
                                                                tmp_path):
    """With tolerances below double precision the same run fails with exit status 1."""
    monkeypatch.setitem(validate_ik.TOLERANCES, "position", 1e-300)
    out = tmp_path / "fail.json"
    rc = validate_ik.main(["--samples", "10", "--json", str(out), "--no-progress"])
    assert rc == 1
    rep = json.loads(out.read_text())
    assert rep["passed"] is False and rep["closed_form"]["solutions_over_tolerance"] > 0


def test_bad_arguments_exit_with_usage_error(validate_ik):
    """A non-positive --samples or a missing URDF is reported, not a traceback."""
    assert validate_ik.main(["--samples", "0"]) == 2
    assert validate_ik.main(["--samples", "5", "--urdf", "/nonexistent.urdf",
                             "--no-progress"]) == 2


def test_workspace_targets_follow_the_documented_distribution(validate_ik, arm, rng):
    """Fig. 7 targets: wrist centres in the box, swivel in -70..+10 deg, rigid poses."""
    T, phi = validate_ik.workspace_targets(arm, 400, rng)
    exo_ctrl._validate.poses(T)  # rigid transforms, raises otherwise
    assert np.all((phi >= np.radians(-70.0)) & (phi <= np.radians(10.0)))
    # The wrist centre of the pose (fixed in the tool frame) is inside the box.
    q0 = arm.neutral()
    T0 = exo_ctrl.forward_kinematics(arm, q0)
    p_tool_wrist = T0[:3, :3].T @ (exo_ctrl.joint_centers(arm, q0).wrist - T0[:3, 3])
    W = T[:, :3, 3] + T[:, :3, :3] @ p_tool_wrist
    for axis, (lo, hi) in zip(range(3), (validate_ik.WORKSPACE_FORWARD,
                                         validate_ik.WORKSPACE_LEFT,
                                         validate_ik.WORKSPACE_UP), strict=True):
        assert np.all(W[:, axis] >= lo - 1e-12) and np.all(W[:, axis] <= hi + 1e-12)
    # Where the closed form solves them, the solution has the sampled swivel and the
    # targets are mostly feasible (realistic reaching poses).
    q, status = exo_ctrl.solve_ik_batch(arm, T, phi)
    ok = status == exo_ctrl.IKStatus.OK
    assert ok.mean() > 0.8
    np.testing.assert_allclose(exo_ctrl.swivel_angle(arm, q[ok]), phi[ok], atol=1e-9)


def test_rotation_angle_is_accurate_for_tiny_angles(validate_ik):
    """The atan2 form resolves 1e-14 rad, where arccos((tr - 1) / 2) would give 0 or 1e-8."""
    import pinocchio as pin

    for angle in (1e-14, 1e-9, 0.3, 3.0):
        R = pin.exp3(np.array([0.0, angle, 0.0]))
        assert validate_ik.rotation_angle(np.eye(3), R) == pytest.approx(angle, rel=1e-6)


def test_a_missing_urdf_prints_the_message(validate_ik, capsys):
    """A project error (here a missing URDF) prints its one-line message on stderr."""
    assert validate_ik.main(["--urdf", "/nonexistent/arm.urdf", "--samples", "10"]) == 2
    assert "error: URDF file not found: /nonexistent/arm.urdf" in capsys.readouterr().err
