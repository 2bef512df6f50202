"""Tests of exo_ctrl.mocap.human_arm: lab -> arm frame, IK targets, human joint angles."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from exo_ctrl import load_arm
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.kinematics import forward_kinematics, joint_centers
from exo_ctrl.mocap.anatomy import ArmTrajectory
from exo_ctrl.mocap.human_arm import (
    R_ARM_LAB,
    human_joint_angles,
    model_elbow_axis,
    to_arm_frame,
    tool_offset,
)
from exo_ctrl.mocap.ue_adl import load_participant_arm
from exo_ctrl.swivel import swivel_angle


def test_lab_to_arm_rotation():
    """Lab Y (forward) -> arm x, lab X (right) -> arm -y, lab Z -> z; a proper rotation."""
    np.testing.assert_array_equal(R_ARM_LAB @ [0, 1, 0], [1, 0, 0])
    np.testing.assert_array_equal(R_ARM_LAB @ [1, 0, 0], [0, -1, 0])
    np.testing.assert_array_equal(R_ARM_LAB @ [0, 0, 1], [0, 0, 1])
    assert np.linalg.det(R_ARM_LAB) == 1.0


def _as_lab_recording(arm, q, p_lab_shoulder):
    """A lab-frame ArmTrajectory of the arm at configurations q (what markers would give)."""
    c = joint_centers(arm, q)
    T = np.asarray(forward_kinematics(arm, q))
    R0, _ = tool_offset(arm)
    R_world_hand = np.einsum("nij,kj->nik", T[:, :3, :3], R0)  # tool = hand @ R0
    S0 = np.asarray(arm.p_world_shoulder)

    def lab(p):
        return (p - S0) @ R_ARM_LAB + p_lab_shoulder

    n = q.shape[0]
    chest = lab(np.tile(S0 + [0.05, 0.18, -0.2], (n, 1)))
    return ArmTrajectory(np.arange(n) / 100.0, np.tile(p_lab_shoulder, (n, 1)), lab(c.elbow),
                         lab(c.wrist), np.einsum("ji,njk->nik", R_ARM_LAB, R_world_hand), chest,
                         np.ones(n, bool), {}, arm.side, "synthetic")


def test_human_joint_angles_reproduce_known_postures(arm, rng):
    """Markers made from known arm postures: swivel, elbow and hand pose are reproduced."""
    q = arm.random_configurations(300, rng)
    q[:, 3] = np.clip(q[:, 3], 0.3, 2.4)  # keep away from the stretched arm
    traj = _as_lab_recording(arm, q, np.array([0.2, -0.3, 0.4]))
    fr = to_arm_frame(traj, arm, frame="lab")
    np.testing.assert_allclose(fr.swivel, swivel_angle(arm, q), atol=1e-9)
    np.testing.assert_allclose(fr.T_world_tool, forward_kinematics(arm, q), atol=1e-9)
    h = human_joint_angles(arm, fr)
    assert h.solved.all() and not h.clamped.any()
    assert h.elbow_residual.max() < 1e-8 and h.wrist_residual.max() < 1e-8
    assert h.hand_residual.max() < 1e-8 and h.hand_angle_residual.max() < 1e-6
    np.testing.assert_allclose(np.asarray(forward_kinematics(arm, h.q)),
                               np.asarray(forward_kinematics(arm, q)), atol=1e-8)


def test_wrist_beyond_reach_is_clamped(arm, rng):
    """A measured wrist slightly beyond U + L is brought into reach, counted, and solved."""
    q = arm.random_configurations(20, rng)
    q[:, 3] = 0.8
    traj = _as_lab_recording(arm, q, np.zeros(3))
    S = traj.p_shoulder
    W = S + 1.02 * (traj.p_wrist - S) * (sum(arm.reach[1:]) / np.linalg.norm(
        traj.p_wrist - S, axis=1))[:, None]
    far = ArmTrajectory(traj.time, S, traj.p_elbow, W, traj.R_lab_hand, traj.p_chest,
                        traj.valid, {}, "right", "far")
    h = human_joint_angles(arm, to_arm_frame(far, arm, frame="lab"))
    assert h.clamped.all() and h.solved.all()
    np.testing.assert_allclose(h.wrist_residual, 0.02 * arm.reach[1], rtol=1e-4)


def test_gap_frames_are_not_solved(arm, rng):
    """Frames without markers are left unsolved with NaN angles."""
    q = arm.random_configurations(10, rng)
    traj = _as_lab_recording(arm, q, np.zeros(3))
    valid = np.ones(10, bool)
    valid[3] = False
    t2 = ArmTrajectory(traj.time, traj.p_shoulder, traj.p_elbow, traj.p_wrist, traj.R_lab_hand,
                       traj.p_chest, valid, {}, "right", "gap")
    h = human_joint_angles(arm, to_arm_frame(t2, arm, frame="lab"))
    assert not h.solved[3] and np.isnan(h.q[3]).all() and h.solved[valid].all()


def test_real_recording_joint_angles(data_dir):
    """ADL001 forward reach: every frame solved, hand reproduced, elbow within a few cm (the
    elbow plane from the flexion axis leaves the measured elbow by the carrying angle's
    geometry; the measured-elbow plane reproduces it closer)."""
    pa = load_participant_arm(data_dir / "ue_adl", "ADL001", "right", tasks=["F"], trials=[1])
    arm = load_arm(upper_arm_length=pa.lengths.upper_arm_length,
                   forearm_length=pa.lengths.forearm_length)
    fr = to_arm_frame(pa.trials[0].arm, arm)
    h = human_joint_angles(arm, fr)
    assert h.solved.all()
    assert np.nanmax(h.hand_residual) < 1e-6
    assert np.nanmedian(h.elbow_residual) < 0.05
    assert np.nanmedian(human_joint_angles(arm, fr, elbow_plane="elbow").elbow_residual) < 0.03
    # wrist flexion and deviation stay inside the UL-EXO7 range on this task
    inside = (h.q >= arm.lower) & (h.q <= arm.upper)
    assert inside[:, 5:7].mean() > 0.95


def test_acromion_centroids_follow_the_lab_to_arm_transform(arm, rng):
    """Acromion centroids are carried like the chest marker; absent ones stay None."""
    q = arm.random_configurations(20, rng)
    base = _as_lab_recording(arm, q, np.array([0.2, -0.3, 0.4]))
    fr0 = to_arm_frame(base, arm, frame="lab")
    assert fr0.p_world_right_acromion is None and fr0.p_world_left_acromion is None
    p_r = rng.normal(0.0, 0.2, (20, 3))
    p_l = rng.normal(0.0, 0.2, (20, 3))
    traj = ArmTrajectory(base.time, base.p_shoulder, base.p_elbow, base.p_wrist,
                         base.R_lab_hand, base.p_chest, base.valid, {}, arm.side, "synthetic",
                         p_r, p_l)
    fr = to_arm_frame(traj, arm, frame="lab")
    S0 = np.asarray(arm.p_world_shoulder)
    for p_lab, p_world in ((p_r, fr.p_world_right_acromion), (p_l, fr.p_world_left_acromion)):
        back = (p_world - S0) @ R_ARM_LAB + base.p_shoulder  # R_ARM_LAB^-1 = R_ARM_LAB^T
        np.testing.assert_allclose(back, p_lab, atol=1e-12)
    # the chest-to-acromion vectors keep their lengths (a rigid change of frame)
    np.testing.assert_allclose(np.linalg.norm(fr.p_world_right_acromion - fr.p_world_chest, axis=1),
                               np.linalg.norm(p_r - base.p_chest, axis=1), atol=1e-12)
    sub = traj.frames(slice(5, 9))
    np.testing.assert_array_equal(sub.p_left_acromion, p_l[5:9])


@pytest.mark.parametrize("side", ["right", "left"])
def test_load_arm_with_a_carrying_angle(side):
    """The forearm leaves the plane normal to the elbow axis by the angle, laterally (valgus);
    U, L and the S-R-S structure are kept; the elbow axis turned by joints 1-3 is Pinocchio's."""
    c = np.radians(12.0)
    a = load_arm(side=side, upper_arm_length=0.29, forearm_length=0.25, carrying_angle=c)
    f = (a.p_world_wrist0 - a.p_world_elbow0) / a.forearm_length
    assert a.upper_arm_length == pytest.approx(0.29, abs=1e-12)
    assert a.forearm_length == pytest.approx(0.25, abs=1e-12)
    assert np.arcsin(abs(f @ a.axes[3])) == pytest.approx(c, abs=1e-12)
    lateral = -1.0 if side == "right" else 1.0  # world y points left
    assert np.sign(f[1]) == lateral and a.srs_miss < 1e-9
    np.testing.assert_allclose(a.R_carrying @ [0, 0, -1.0], f, atol=1e-12)
    q = a.random_configurations(20, np.random.default_rng(3))
    for qk, k in zip(q, model_elbow_axis(a, q), strict=True):
        data = a.model.createData()
        J = pin.computeJointJacobians(a.model, data, qk)
        np.testing.assert_allclose(k, np.array(J[3:, 3]), atol=1e-12)
    with pytest.raises(InvalidInputError, match="carrying_angle"):
        load_arm(carrying_angle=2.0)


def test_carrying_angle_arm_reproduces_its_own_postures(rng):
    """Markers from a 12 deg carrying-angle arm with its true elbow axis: that arm's human
    angles reproduce elbow and hand exactly (second IK on the turned triangle); the plain arm
    cannot put its elbow there."""
    c = np.radians(12.0)
    arm_c = load_arm(upper_arm_length=0.29, forearm_length=0.25, carrying_angle=c)
    arm_0 = load_arm(upper_arm_length=0.29, forearm_length=0.25)
    q = arm_c.random_configurations(300, rng)
    q[:, 3] = np.clip(q[:, 3], 0.3, 2.4)
    traj = _as_lab_recording(arm_c, q, np.array([0.2, -0.3, 0.4]))
    k = model_elbow_axis(arm_c, q)
    traj = replace(traj, elbow_axis=k @ R_ARM_LAB)  # lateral axis (right arm: the flexion sense)
    fr = to_arm_frame(traj, arm_c, frame="lab")
    h = human_joint_angles(arm_c, fr)
    assert h.solved.all()
    assert h.elbow_residual.max() < 1e-8 and h.hand_residual.max() < 1e-8
    np.testing.assert_allclose(model_elbow_axis(arm_c, h.q), k, atol=1e-8)
    h0 = human_joint_angles(arm_0, to_arm_frame(traj, arm_0, frame="lab"))
    assert np.median(h0.elbow_residual) > 0.02  # about L sin(c) = 52 mm off the circle plane
