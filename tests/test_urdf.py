"""The UL-EXO7 URDFs: two independent parsers agree, frames exist, numbers are physical."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import exo_ctrl
from exo_ctrl.arm import UL_EXO7_JOINTS, URDF_DIR

ROOT = Path(__file__).resolve().parent.parent

NAMED_FRAMES = ("shoulder_center", "elbow_center", "wrist_center", "hand", "upper_arm_cuff",
                "forearm_cuff")
MIRROR = np.diag([1.0, -1.0, 1.0])


def _make_urdf_module():
    spec = importlib.util.spec_from_file_location("make_urdf", ROOT / "scripts" / "make_urdf.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_urdf"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def make_urdf():
    """The URDF generator script as a module."""
    return _make_urdf_module()


@pytest.mark.parametrize("side", ["right", "left"])
def test_committed_urdf_matches_generator(make_urdf, side):
    """The committed URDF files are what scripts/make_urdf.py generates (numbers to 1e-12)."""
    text = (URDF_DIR / f"ul_exo7_{side}.urdf").read_text()
    assert make_urdf.same_xml(text, make_urdf.build_urdf(side))


def test_generator_check_mode(make_urdf, tmp_path):
    """make_urdf --check fails on a stale folder and passes after regeneration."""
    assert make_urdf.main(["--check", "--out-dir", str(tmp_path)]) == 1
    assert make_urdf.main(["--out-dir", str(tmp_path)]) == 0
    assert make_urdf.main(["--check", "--out-dir", str(tmp_path)]) == 0


@pytest.mark.parametrize("side", ["right", "left"])
def test_pinocchio_and_yourdfpy_agree(side, rng):
    """Pinocchio and yourdfpy give the same pose of every link and named frame (1e-12)."""
    path = URDF_DIR / f"ul_exo7_{side}.urdf"
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    robot = yourdfpy.URDF.load(str(path), load_meshes=False)
    assert tuple(robot.actuated_joint_names) == UL_EXO7_JOINTS
    names = [f.name for f in model.frames if f.type in (pin.FrameType.BODY,)]
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        robot.update_cfg(q)
        for name in names:
            if name == robot.base_link:
                continue
            T_pin = data.oMf[model.getFrameId(name)].homogeneous
            T_yd = robot.get_transform(name)
            worst = max(worst, float(np.abs(T_pin - T_yd).max()))
    assert worst < 1e-12, worst


@pytest.mark.parametrize("side", ["right", "left"])
def test_named_frames_present(side):
    """Every frame the library uses is in both URDFs."""
    model = pin.buildModelFromUrdf(str(URDF_DIR / f"ul_exo7_{side}.urdf"))
    for name in NAMED_FRAMES:
        assert model.existFrame(name), name


@pytest.mark.parametrize("side", ["right", "left"])
def test_limits_and_inertias_are_physical(side):
    """Limits ordered and positive; masses positive; inertias PD with the triangle inequality."""
    robot = yourdfpy.URDF.load(str(URDF_DIR / f"ul_exo7_{side}.urdf"), load_meshes=False)
    for name in UL_EXO7_JOINTS:
        j = robot.joint_map[name]
        assert j.limit.lower < j.limit.upper
        assert j.limit.effort > 0 and j.limit.velocity > 0
        assert float(j.dynamics.damping) >= 0 and float(j.dynamics.friction) >= 0
    moving = [robot.joint_map[n].child for n in UL_EXO7_JOINTS]
    for link_name in moving:
        inertial = robot.link_map[link_name].inertial
        assert inertial.mass > 0
        inertia = inertial.inertia
        np.testing.assert_allclose(inertia, inertia.T)
        eig = np.linalg.eigvalsh(inertia)
        assert eig.min() > 0
        a, b, c = eig
        assert a + b >= c and a + c >= b and b + c >= a


def test_limits_cover_adl_ranges(arm):
    """Elbow and wrist limits cover the AAOS active ranges the reference page quotes."""
    deg = np.pi / 180
    lo, hi = arm.lower, arm.upper
    assert lo[3] <= 0 and hi[3] >= 145 * deg  # elbow flexion 0-150 (hyperextension stop at 0)
    # joint 5 is 0 palm forward (full supination) and 90 deg thumb forward (neutral):
    # supination 80 and pronation 80 from neutral are 10 .. 170 deg
    assert lo[4] <= 10 * deg and hi[4] >= 170 * deg
    assert lo[5] <= -70 * deg and hi[5] >= 80 * deg  # wrist extension 70, flexion 80
    assert lo[6] <= -20 * deg and hi[6] >= 30 * deg  # radial 20, ulnar 30
    assert lo[2] <= -70 * deg and hi[2] >= 70 * deg  # humeral rotation


def test_left_arm_is_mirror_image(arm, left_arm, rng):
    """The left arm's tool pose is the sagittal mirror image of the right arm's for the same q."""
    qs = arm.random_configurations(300, rng)
    T_r = exo_ctrl.forward_kinematics(arm, qs)
    T_l = exo_ctrl.forward_kinematics(left_arm, qs)
    np.testing.assert_allclose(T_l[:, :3, :3], MIRROR @ T_r[:, :3, :3] @ MIRROR, atol=1e-12)
    np.testing.assert_allclose(T_l[:, :3, 3], T_r[:, :3, 3] @ MIRROR, atol=1e-12)
    np.testing.assert_allclose(left_arm.lower, arm.lower)
    np.testing.assert_allclose(left_arm.upper, arm.upper)


def test_shoulder_singular_set_is_where_the_readme_says(arm, make_urdf, rng):
    """Axes 1 and 3 align exactly when the upper arm points along the tilted first axis."""
    a1 = np.array(make_urdf.A1)
    data = arm.create_data()
    for _ in range(50):
        q = arm.random_configurations(1, rng)[0]
        pin.computeJointJacobians(arm.model, data, q)
        c = exo_ctrl.joint_centers(arm, q, data=data)
        upper = (c.elbow - c.shoulder) / arm.upper_arm_length
        w3 = data.oMi[3].rotation @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(abs(w3 @ upper), 1.0, atol=1e-12)  # axis 3 along the arm
        sin_angle = np.linalg.norm(np.cross(a1, w3))
        J = pin.getJointJacobian(arm.model, data, 3, pin.ReferenceFrame.WORLD)[3:, :3]
        smin = np.linalg.svd(J, compute_uv=False)[-1]
        # the shoulder axes lose rank as the upper arm approaches the line of a1
        assert smin <= sin_angle + 1e-12


def test_singular_set_is_outside_the_reaching_workspace(make_urdf):
    """Upper-arm directions of forward and lateral reaching stay over 15 deg from the line of a1."""
    a1 = np.array(make_urdf.A1)
    az = np.radians(np.linspace(-90, 30, 121))  # 0 forward, + medial (left), - lateral
    el = np.radians(np.linspace(-80, 30, 111))  # elevation above the horizontal
    A, E = np.meshgrid(az, el)
    d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)
    angle = np.degrees(np.arccos(np.clip(np.abs(d @ a1), 0, 1)))
    assert angle.min() > 15.0
