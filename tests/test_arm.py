"""load_arm: geometry derived from any S-R-S URDF, subject scaling, and every bad input."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl.arm import UL_EXO7_JOINTS, URDF_DIR

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
OTHER_JOINTS = [f"j{i}" for i in range(1, 8)]


def _load_script(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_embedded_arm_geometry(arm):
    """The embedded UL-EXO7 has the paper's joint order, U = 0.30 m, L = 0.28 m, S at the origin."""
    assert arm.joint_names == UL_EXO7_JOINTS
    assert arm.upper_arm_length == pytest.approx(0.30, abs=1e-12)
    assert arm.forearm_length == pytest.approx(0.28, abs=1e-12)
    np.testing.assert_allclose(arm.p_world_shoulder, 0.0, atol=1e-12)
    np.testing.assert_allclose(arm.p_world_wrist0, [0, 0, -0.58], atol=1e-12)
    np.testing.assert_allclose(arm.down, [0, 0, -1])
    assert arm.reach == pytest.approx((0.02, 0.58), abs=1e-12)
    assert arm.lower.shape == arm.upper.shape == (7,)
    assert arm.tool_frame == "hand"
    with pytest.raises(ValueError):
        arm.lower[0] = 0.0  # read-only


def test_fixture_files_are_current():
    """The fixture URDFs are what tests/fixtures/make_fixtures.py writes (numbers to 1e-12)."""
    mod = _load_script("make_fixtures", FIXTURES / "make_fixtures.py")
    same_xml = _load_script("make_urdf", ROOT / "scripts" / "make_urdf.py").same_xml
    assert same_xml((FIXTURES / "srs_other.urdf").read_text(), mod.build())
    assert same_xml((FIXTURES / "non_srs.urdf").read_text(), mod.build(shoulder_miss=0.02))


def test_same_xml_compares_numbers_not_text():
    """same_xml accepts a last-digit difference and rejects a real one or a changed name."""
    same_xml = _load_script("make_urdf", ROOT / "scripts" / "make_urdf.py").same_xml
    a = '<robot name="r"><joint name="j"><origin xyz="0.1 0.30000000000000004 0"/></joint></robot>'
    assert same_xml(a, a.replace("0.30000000000000004", "0.3"))
    assert not same_xml(a, a.replace("0.30000000000000004", "0.3001"))
    assert not same_xml(a, a.replace('name="j"', 'name="k"'))
    assert not same_xml(a, a.replace("<origin", "<axis"))
    assert not same_xml(a, "<robot")


def test_other_arm_geometry_matches_its_design(other_arm):
    """The second fixture arm gets the U, L, centres and locked joints it was designed with."""
    assert other_arm.joint_names == tuple(OTHER_JOINTS)
    assert other_arm.upper_arm_length == pytest.approx(0.27, abs=1e-9)
    assert other_arm.forearm_length == pytest.approx(0.31, abs=1e-9)
    np.testing.assert_allclose(other_arm.p_world_shoulder, [0.1, -0.2, 0.8], atol=1e-9)
    np.testing.assert_allclose(other_arm.down, [1, 0, 0])
    assert abs(other_arm.elbow_axis_offset) > 0.01  # elbow axis not normal to the forearm
    assert other_arm.model.nq == 7  # torso and finger joints locked


@pytest.mark.parametrize("which", ["arm", "other_arm", "left_arm"])
def test_derived_centres_hold_in_every_configuration(which, request, rng):
    """Through Pinocchio at random q: |E-S| = U, |W-E| = L, axes 1-3 meet S and axes 5-7 meet W."""
    arm = request.getfixturevalue(which)
    data = arm.create_data()
    for q in arm.random_configurations(100, rng):
        pin.computeJointJacobians(arm.model, data, q)
        c = exo_ctrl.joint_centers(arm, q, data=data)
        U = arm.upper_arm_length
        assert np.linalg.norm(c.elbow - c.shoulder) == pytest.approx(U, abs=1e-12)
        assert np.linalg.norm(c.wrist - c.elbow) == pytest.approx(arm.forearm_length, abs=1e-12)
        J = pin.getJointJacobian(arm.model, data, 7, pin.ReferenceFrame.WORLD)
        for i, centre in [(0, c.shoulder), (1, c.shoulder), (2, c.shoulder), (4, c.wrist),
                          (5, c.wrist), (6, c.wrist)]:
            v, w = J[:3, i], J[3:, i]
            # velocity of the centre due to joint i alone is zero iff the axis passes through it
            assert np.linalg.norm(v + np.cross(w, centre)) < 1e-12


def test_scaled_arm_equals_generated_urdf(make_urdf_module, tmp_path, rng):
    """load_arm(upper_arm_length, forearm_length) matches the URDF generated for those lengths."""
    path = tmp_path / "scaled.urdf"
    path.write_text(make_urdf_module.build_urdf("right", upper_arm=0.33, forearm=0.25))
    ref = exo_ctrl.load_arm(path, joints=UL_EXO7_JOINTS, tool_frame="hand")
    scaled = exo_ctrl.load_arm(upper_arm_length=0.33, forearm_length=0.25)
    assert scaled.upper_arm_length == pytest.approx(0.33, abs=1e-12)
    assert scaled.forearm_length == pytest.approx(0.25, abs=1e-12)
    d_ref, d_sc = ref.create_data(), scaled.create_data()
    names = ["hand", "elbow_center", "wrist_center", "upper_arm_cuff", "forearm_cuff"]
    for q in scaled.random_configurations(50, rng):
        pin.framesForwardKinematics(ref.model, d_ref, q)
        pin.framesForwardKinematics(scaled.model, d_sc, q)
        for n in names:
            np.testing.assert_allclose(d_sc.oMf[scaled.frame_id(n)].homogeneous,
                                       d_ref.oMf[ref.frame_id(n)].homogeneous, atol=1e-12)
    for j in range(1, 8):
        assert scaled.model.inertias[j].mass == pytest.approx(ref.model.inertias[j].mass)
        np.testing.assert_allclose(scaled.model.inertias[j].lever, ref.model.inertias[j].lever,
                                   atol=1e-12)


def test_scaling_the_other_arm(rng):
    """Scaling works on an arm with tilted axes and offsets: new U, L and S-R-S still hold."""
    path = FIXTURES / "srs_other.urdf"
    a = exo_ctrl.load_arm(path, joints=OTHER_JOINTS, tool_frame="tool", down=(1, 0, 0),
                          upper_arm_length=0.3, forearm_length=0.22)
    assert a.upper_arm_length == pytest.approx(0.3, abs=1e-12)
    assert a.forearm_length == pytest.approx(0.22, abs=1e-12)
    assert a.srs_miss < 1e-12
    for q in a.random_configurations(20, rng):
        c = exo_ctrl.joint_centers(a, q)
        assert np.linalg.norm(c.wrist - c.elbow) == pytest.approx(0.22, abs=1e-12)


@pytest.fixture(scope="module")
def make_urdf_module():
    """The URDF generator script as a module."""
    return _load_script("make_urdf", ROOT / "scripts" / "make_urdf.py")


# --- bad input ----------------------------------------------------------------


def test_missing_urdf_raises(tmp_path):
    """A URDF path that does not exist raises URDFError naming it."""
    with pytest.raises(exo_ctrl.exceptions.URDFError, match="not found"):
        exo_ctrl.load_arm(tmp_path / "nope.urdf")


@pytest.mark.parametrize("text, match", [
    ("<robot name='x'><link name='a'>", "not well-formed"),
    ("<notarobot/>", "expected <robot>"),
    ("<robot name='x'><joint name='j' type='revolute'><parent link='a'/><child link='b'/>"
     "<axis xyz='0 0 1'/><limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>",
     "Pinocchio cannot parse"),
])
def test_malformed_urdf_raises(tmp_path, text, match):
    """Malformed URDFs raise URDFError with the reason."""
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    with pytest.raises(exo_ctrl.exceptions.URDFError, match=match):
        exo_ctrl.load_arm(p, joints=OTHER_JOINTS)


def test_unknown_joint_lists_valid_names():
    """An unknown joint name raises JointNotFound listing the URDF's joints."""
    joints = list(OTHER_JOINTS)
    joints[2] = "elbow"
    with pytest.raises(exo_ctrl.exceptions.JointNotFound) as info:
        exo_ctrl.load_arm(FIXTURES / "srs_other.urdf", joints=joints, tool_frame="tool")
    assert info.value.name == "elbow"
    assert "j3" in info.value.available and "torso_yaw" in info.value.available
    assert "j3" in str(info.value)


def test_unknown_tool_frame_lists_valid_names():
    """An unknown tool frame raises FrameNotFound listing the frames."""
    with pytest.raises(exo_ctrl.exceptions.FrameNotFound) as info:
        exo_ctrl.load_arm(tool_frame="gripper")
    assert "hand" in info.value.available


def test_tool_frame_before_last_joint_raises():
    """A tool frame that does not move with joint 7 is rejected."""
    with pytest.raises(exo_ctrl.ModelError, match="must move with the seventh joint"):
        exo_ctrl.load_arm(tool_frame="forearm_cuff")


def test_wrong_joint_count_and_ambiguous_chain():
    """Six joint names, or a URDF with more than seven movable joints and no names, raise."""
    with pytest.raises(exo_ctrl.ModelError, match="7 joints"):
        exo_ctrl.load_arm(FIXTURES / "srs_other.urdf", joints=OTHER_JOINTS[:6])
    with pytest.raises(exo_ctrl.ModelError, match="9 movable joints"):
        exo_ctrl.load_arm(FIXTURES / "srs_other.urdf")


def test_repeated_joint_raises():
    """The seven joint names must be distinct."""
    with pytest.raises(exo_ctrl.ModelError, match="distinct"):
        exo_ctrl.load_arm(FIXTURES / "srs_other.urdf", joints=["j1"] * 7)


def test_non_srs_arm_raises_with_axes_and_miss():
    """Shoulder axes that miss each other raise NotSRSError naming them and the miss distance."""
    with pytest.raises(exo_ctrl.exceptions.NotSRSError) as info:
        exo_ctrl.load_arm(FIXTURES / "non_srs.urdf", joints=OTHER_JOINTS, tool_frame="tool")
    err = info.value
    assert err.group == "shoulder"
    assert err.axes == ("j1", "j2", "j3")
    assert 0.005 < err.miss_distance < 0.02
    assert "j2" in str(err)


def test_wrong_chain_is_not_srs():
    """Choosing the torso joint as the first shoulder joint breaks the S-R-S structure."""
    with pytest.raises(exo_ctrl.exceptions.NotSRSError):
        exo_ctrl.load_arm(FIXTURES / "srs_other.urdf",
                          joints=["torso_yaw", "j1", "j2", "j3", "j4", "j5", "j6"])


@pytest.mark.parametrize("kwargs", [
    {"upper_arm_length": 0.0}, {"forearm_length": -0.2}, {"upper_arm_length": float("nan")},
    {"down": (0, 0, 0)}, {"down": (0, np.inf, 1)}, {"down": (0, 1)},
])
def test_bad_numbers_raise(kwargs):
    """Non-positive lengths and zero, non-finite or misshapen down vectors raise."""
    with pytest.raises(exo_ctrl.InvalidInputError):
        exo_ctrl.load_arm(**kwargs)


def test_unknown_side_raises():
    """side must be right or left."""
    with pytest.raises(exo_ctrl.ModelError, match="side"):
        exo_ctrl.load_arm(side="middle")


def test_continuous_joint_is_rejected(tmp_path):
    """A continuous joint in the chain is rejected with the joint's name."""
    text = (FIXTURES / "srs_other.urdf").read_text().replace(
        '<joint name="j5" type="revolute">', '<joint name="j5" type="continuous">')
    p = tmp_path / "cont.urdf"
    p.write_text(text)
    with pytest.raises(exo_ctrl.ModelError, match="j5"):
        exo_ctrl.load_arm(p, joints=OTHER_JOINTS, tool_frame="tool")


def test_misplaced_centre_frame_raises(tmp_path):
    """A URDF frame called wrist_center that is not at the wrist centre is reported."""
    text = (URDF_DIR / "ul_exo7_right.urdf").read_text().replace(
        '<child link="wrist_center"/>\n    <origin xyz="0 0 -0.28"',
        '<child link="wrist_center"/>\n    <origin xyz="0 0 -0.25"')
    p = tmp_path / "moved.urdf"
    p.write_text(text)
    with pytest.raises(exo_ctrl.ModelError, match="wrist_center"):
        exo_ctrl.load_arm(p, joints=UL_EXO7_JOINTS, tool_frame="hand")


def test_helpers_on_arm(arm, rng):
    """within_limits, random_configurations, neutral and frame_id behave as documented."""
    qs = arm.random_configurations(10, rng)
    assert qs.shape == (10, 7) and np.all(arm.within_limits(qs))
    assert not arm.within_limits(arm.upper + 0.1)
    assert arm.within_limits(arm.neutral())
    assert arm.frame_id("wrist_center") == arm.frame_ids["wrist_center"]
    with pytest.raises(exo_ctrl.exceptions.FrameNotFound):
        arm.frame_id("nose")
    assert arm.create_data() is not arm.create_data()
    assert arm.default_data() is arm.default_data()


def test_check_limits_raises_with_the_joint(arm):
    """check_limits passes inside the limits and names the first joint outside them."""
    arm.check_limits(arm.neutral())
    arm.check_limits(arm.random_configurations(5, np.random.default_rng(0)))
    q = arm.neutral()
    q[3] = arm.upper[3] + 0.2
    with pytest.raises(exo_ctrl.exceptions.JointLimitError) as info:
        arm.check_limits(np.stack([arm.neutral(), q]))
    err = info.value
    assert err.joint == "elbow_flexion" and err.value == pytest.approx(q[3])
    assert (err.lower, err.upper) == (arm.lower[3], arm.upper[3])
    arm.check_limits(q, tol=0.25)
    with pytest.raises(exo_ctrl.InvalidInputError):
        arm.check_limits(np.zeros(5))
