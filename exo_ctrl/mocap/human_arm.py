"""Human joint angles: the measured arm in the arm model's world frame, and closed-form IK.

Frames. By default (``frame="body"``) the arm model's world frame (x forward,
y left, z up, origin at the model's shoulder centre) is the participant's body
frame (:mod:`exo_ctrl.mocap.body_frame`: sternum and both acromion clusters)
moved to the measured glenohumeral centre, frame by frame:
p_world = R_lab_body(t)^T (p_lab - p_lab_shoulder(t)) + p_world_shoulder. The
exoskeleton's base is thus fixed to the trunk, and every result is the same
whichever way the person faces in the lab. Gravity enters only as ``down``,
the lab's down expressed in that frame per frame (:attr:`ArmFrameTrajectory.down`);
the measured swivel keeps it as its reference (phi = 0 is the physically lowest
elbow). ``frame="lab"`` is the earlier, explicit option: the fixed rotation
:data:`R_ARM_LAB` of a lab whose Y is the way the person faces (x = lab Y,
y = -lab X, z = lab Z).

Wrist target. The tool frame of the arm (UL-EXO7: ``hand``, 0.07 m beyond the
wrist centre along the hand) is placed so that its wrist centre is the measured
one and its orientation is the measured hand frame composed with the tool's
zero-pose orientation (the hand frame of :mod:`exo_ctrl.mocap.anatomy` is aligned
with the world axes at the model's zero pose: arm hanging, palm forward).

Joint angles. For each frame the closed-form IK of a subject-scaled arm
(``load_arm(upper_arm_length=U, forearm_length=L)``) is solved with the swivel of
the measured elbow about the model's own reference ``arm.down`` (the body's -z:
this only parameterises the elbow position, so the IK reproduces it) and the
wrist target, by default without joint limits (human postures may leave the
robot's range; the fraction inside the limits is reported).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import BodyFrameMissing, InvalidInputError
from exo_ctrl.mocap.anatomy import ArmTrajectory
from exo_ctrl.mocap.body_frame import BODY_MARKERS, LAB_UP
from exo_ctrl.mocap.elbow import STRAIGHT_ELBOW
from exo_ctrl.swivel import ILL_CONDITIONED_COS, swivel_from_points

FloatArray = npt.NDArray[np.float64]

#: Margin [m] kept inside the model's reach when a measured wrist is brought into it.
REACH_MARGIN = 1e-6

#: Rotation from the UE-ADL lab frame (X right, Y forward, Z up) to the arm's world frame
#: (x forward, y left, z up): p_world = R_ARM_LAB @ (p_lab - p_lab_shoulder) + p_world_shoulder.
R_ARM_LAB = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
R_ARM_LAB.setflags(write=False)
#: The frames a recording can be expressed in (:func:`to_arm_frame`).
FRAMES = ("body", "lab")


@dataclass(frozen=True, eq=False)
class ArmFrameTrajectory:
    """A reconstructed arm expressed in the arm model's world frame, frame by frame.

    Attributes:
        p_world_shoulder, p_world_elbow, p_world_wrist: Joint centres [m], (N, 3); the
            shoulder is the model's (constant) shoulder centre.
        p_world_chest: Chest marker [m], (N, 3).
        R_world_hand: Hand frame axes in the world frame, (N, 3, 3).
        T_world_tool: Wrist target for the IK (the tool frame), (N, 4, 4).
        swivel: Measured swivel angle [rad], (N,) (0 in invalid frames).
        swivel_flags: :class:`~exo_ctrl.swivel.SwivelFlag` bits, (N,).
        ill_conditioned: |n . down| > ``ILL_CONDITIONED_COS`` (0.95), (N,).
        valid: The markers gave every quantity (no gap), (N,).
        p_world_right_acromion, p_world_left_acromion: Acromion-cluster centroids [m],
            (N, 3), or None when the recording lacks them (for a chest frame built from
            the shoulder line).
        down: World (gravity) down in this frame, unit, (N, 3): the swivel's reference.
            Constant ``arm.down`` with ``frame="lab"``.
        R_lab_world: Orientation of this frame in the lab per frame, (N, 3, 3) (the body
            frame's axes, or the fixed ``R_ARM_LAB^T``); NaN in invalid frames.
        R_world_body: The body frame's axes in this frame, (N, 3, 3) (identity with
            ``frame="body"``), or None when the recording has no body frame.
        frame: "body" or "lab".
        elbow_axis: The elbow's flexion axis in this frame, unit, in the sense of positive
            flexion (the model's joint-4 sense), (N, 3), or None when the recording has no
            epicondyle line: the IK's elbow plane (:func:`human_joint_angles`).
        elbow_flexion: Anatomical elbow flexion [rad] (:mod:`exo_ctrl.mocap.elbow`), (N,),
            or None.
        forearm_rotation: Forearm pronation from the forearm cluster relative to the upper
            arm [rad] (0 palm forward, + pronation), (N,), or None.
        straight: Elbow flexion below :data:`~exo_ctrl.mocap.elbow.STRAIGHT_ELBOW`: the plane
            S-E-W, hence the measured swivel, is not defined by the markers, (N,).
    """

    p_world_shoulder: FloatArray
    p_world_elbow: FloatArray
    p_world_wrist: FloatArray
    p_world_chest: FloatArray
    R_world_hand: FloatArray
    T_world_tool: FloatArray
    swivel: FloatArray
    swivel_flags: npt.NDArray[np.int64]
    ill_conditioned: npt.NDArray[np.bool_]
    valid: npt.NDArray[np.bool_]
    p_world_right_acromion: FloatArray | None = None
    p_world_left_acromion: FloatArray | None = None
    down: FloatArray | None = None
    R_lab_world: FloatArray | None = None
    R_world_body: FloatArray | None = None
    frame: str = "lab"
    elbow_axis: FloatArray | None = None
    elbow_flexion: FloatArray | None = None
    forearm_rotation: FloatArray | None = None
    straight: npt.NDArray[np.bool_] | None = None

    def gravity_down(self) -> FloatArray:
        """:attr:`down`, or (0, 0, -1) in every frame when it was not given, (N, 3)."""
        if self.down is not None:
            return self.down
        return np.tile([0.0, 0.0, -1.0], (self.valid.shape[0], 1))

    def levelling(self) -> FloatArray:
        """Per-frame rotations G (N, 3, 3) with G @ down = (0, 0, -1), the smallest such.

        Turning a frame's points about the shoulder by G changes none of the swivel
        quantities (they are invariant under a common rotation of points and ``down``),
        and lets code with a constant ``down = (0, 0, -1)`` (the estimators) work in the
        body frame: positions G (p - S) + S, chest orientation G @ R_world_chest.
        Invalid frames get the identity.
        """
        a = self.gravity_down()
        b = np.array([0.0, 0.0, -1.0])
        ok = np.all(np.isfinite(a), axis=1)
        a = np.where(ok[:, None], a, b)
        v = np.cross(a, b)
        c = a @ b
        K = np.zeros((a.shape[0], 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
        return np.eye(3) + K + np.einsum("nij,njk->nik", K, K) / (1.0 + c)[:, None, None]


def tool_offset(arm: Any) -> tuple[FloatArray, FloatArray]:
    """(R_hand_tool, p_tool_wrist): the tool's orientation in the hand frame and the wrist
    centre in the tool frame [m] (constant: every wrist axis passes through the wrist centre).

    The hand frame is aligned with the world axes at the zero pose of the URDF's arm; an arm
    loaded with a carrying angle carries it turned by ``arm.R_carrying`` with the forearm, so
    R_hand_tool = R_carrying^T R_world_tool0 (the tool's zero-pose orientation itself for the
    URDF's arm)."""
    T0 = np.asarray(arm.T_world_tool0)
    R_c = np.asarray(getattr(arm, "R_carrying", np.eye(3)))
    R0 = R_c.T @ T0[:3, :3]
    p_tool_wrist = T0[:3, :3].T @ (np.asarray(arm.p_world_wrist0) - T0[:3, 3])
    return R0, p_tool_wrist


def to_arm_frame(traj: ArmTrajectory, arm: Any, frame: str = "body",
                 up: npt.ArrayLike = LAB_UP) -> ArmFrameTrajectory:
    """Express a reconstructed arm in the arm model's world frame and build the IK targets.

    Args:
        traj: Joint centres and hand frame in the lab frame.
        arm: The :class:`~exo_ctrl.arm.Arm` (its shoulder centre, tool offset and ``down``).
        frame: "body" (default: the participant's body frame at the shoulder centre) or
            "lab" (the fixed :data:`R_ARM_LAB`, for a lab whose +Y the person faces).
        up: The lab's up direction (opposite to gravity), (3,).

    Returns:
        The :class:`ArmFrameTrajectory`; invalid (gap) frames carry a placeholder pose
        (the zero-pose tool) and ``valid`` False. With ``frame="body"`` frames without a
        body frame are invalid too.

    Raises:
        InvalidInputError: Unknown ``frame``.
        BodyFrameMissing: ``frame="body"`` and the trajectory has no body frame.
    """
    if frame not in FRAMES:
        raise InvalidInputError(f"frame must be one of {FRAMES}, got {frame!r}", name="frame",
                                value=frame)
    S0 = np.asarray(arm.p_world_shoulder)
    valid = np.array(traj.valid)
    N = traj.n_frames
    up_v = np.asarray(up, dtype=np.float64)
    up_v = up_v / np.linalg.norm(up_v)
    if frame == "body":
        if traj.body is None:
            raise BodyFrameMissing(list(BODY_MARKERS), traj.source or None, 1.0, 0.0)
        valid &= traj.body.valid
        R_lab_world = np.where(valid[:, None, None], traj.body.R_lab_body, np.nan)
        R_world_body = np.repeat(np.eye(3)[None], N, axis=0)
        down = np.einsum("nji,j->ni", R_lab_world, -up_v)
    else:
        R_lab_world = np.repeat(R_ARM_LAB.T[None], N, axis=0)
        R_world_body = (None if traj.body is None
                        else np.einsum("ij,njk->nik", R_ARM_LAB, traj.body.R_lab_body))
        down = np.repeat(np.asarray(arm.down, dtype=np.float64)[None], N, axis=0)
    Rw = np.where(valid[:, None, None], R_lab_world, np.eye(3))

    def world(p_lab: FloatArray) -> FloatArray:
        p = np.einsum("nji,nj->ni", Rw, p_lab - traj.p_shoulder) + S0
        return np.where(valid[:, None], p, np.nan)

    E, W, C = world(traj.p_elbow), world(traj.p_wrist), world(traj.p_chest)
    S = np.repeat(S0[None], N, axis=0)
    R_hand = np.einsum("nji,njk->nik", Rw, traj.R_lab_hand)
    R0, p_tool_wrist = tool_offset(arm)
    T = np.repeat(np.asarray(arm.T_world_tool0)[None], N, axis=0).copy()
    R_tool = np.einsum("nij,jk->nik", R_hand, R0)
    T[valid, :3, :3] = R_tool[valid]
    T[valid, :3, 3] = W[valid] - np.einsum("nij,j->ni", R_tool[valid], p_tool_wrist)
    phi = np.zeros(N)
    flags = np.zeros(N, dtype=np.int64)
    down_lab = -up_v if frame == "body" else np.asarray(arm.down, dtype=np.float64)
    if np.any(valid):  # the swivel is invariant under a change of frame: measure it in the lab
        Sl = traj.p_shoulder[valid] if frame == "body" else S[valid]
        El = traj.p_elbow[valid] if frame == "body" else E[valid]
        Wl = traj.p_wrist[valid] if frame == "body" else W[valid]
        ph, fl = swivel_from_points(Sl, El, Wl, down_lab, return_flags=True)
        phi[valid], flags[valid] = ph, fl
    n = np.where(valid[:, None], W - S, 1.0)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    ill = valid & (np.abs(np.einsum("ij,ij->i", n, np.where(valid[:, None], down, 0.0)))
                   > ILL_CONDITIONED_COS)
    acr = [None if p is None else world(p)
           for p in (traj.p_right_acromion, traj.p_left_acromion)]
    k_lab = traj.flexion_axis()
    k = None if k_lab is None else np.where(valid[:, None],
                                            np.einsum("nji,nj->ni", Rw, k_lab), np.nan)
    flex = traj.elbow_flexion()
    pro = traj.forearm_rotation()
    straight = None
    if flex is not None:
        flex = np.where(valid, flex, np.nan)
        straight = valid & (flex < STRAIGHT_ELBOW)
    if pro is not None:
        pro = np.where(valid, pro, np.nan)
    return ArmFrameTrajectory(S, E, W, C, R_hand, T, phi, flags, ill, valid, acr[0], acr[1],
                              np.where(valid[:, None], down, np.nan), R_lab_world,
                              R_world_body, frame, k, flex, pro, straight)


@dataclass(frozen=True, eq=False)
class HumanJointAngles:
    """Joint angles of the subject-scaled arm reproducing a recording.

    Attributes:
        q: Joint angles [rad], (N, 7) (NaN where not ``solved``).
        status: The IK's :class:`~exo_ctrl.ik.IKStatus` per frame, -1 where not solved
            (gap frames), (N,).
        solved: The IK returned a solution, (N,).
        within_limits: ``q`` inside the arm's joint limits, (N,).
        elbow_residual: Distance model elbow - measured elbow [m], (N,).
        wrist_residual: Distance model wrist - measured wrist [m], (N,) (non-zero only
            when the measured shoulder-wrist distance is outside the model's reach).
        hand_residual: Distance model tool origin - measured tool origin [m], (N,).
        hand_angle_residual: Rotation angle between model and measured hand frames [rad], (N,).
        clamped: The wrist target was moved along the shoulder-wrist line into the model's
            reach (by at most the spread of the measured segment lengths), (N,).
    """

    q: FloatArray
    status: npt.NDArray[np.int64]
    solved: npt.NDArray[np.bool_]
    within_limits: npt.NDArray[np.bool_]
    elbow_residual: FloatArray
    wrist_residual: FloatArray
    hand_residual: FloatArray
    hand_angle_residual: FloatArray
    clamped: npt.NDArray[np.bool_]


def _rodrigues(axis: FloatArray, angle: FloatArray, v: FloatArray) -> FloatArray:
    """v turned by ``angle`` about the unit ``axis`` (rows), (N, 3)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return (v * c + np.cross(axis, v) * s
            + axis * np.einsum("ij,ij->i", axis, v)[:, None] * (1.0 - c))


def model_elbow_axis(arm: Any, q: FloatArray) -> FloatArray:
    """The arm's elbow axis (joint 4) in the world at configurations q, (N, 3): the zero-pose
    axis turned by joints 1-3 (product of exponentials on ``arm.axes``)."""
    w = np.asarray(arm.axes)
    k = np.repeat(w[3][None], q.shape[0], axis=0)
    for j in (2, 1, 0):  # R1 R2 R3 w4, applied from the inside out
        k = _rodrigues(np.repeat(w[j][None], q.shape[0], axis=0), q[:, j], k)
    return k


def elbow_on_axis(arm: Any, q: FloatArray, S: FloatArray, n: FloatArray,
                  k: FloatArray) -> FloatArray:
    """The model's elbow centre with its triangle S-E-W turned about n = unit(W - S) so that its
    elbow axis comes as close as it can to ``k``, (N, 3).

    Args:
        arm: The arm.  q: A configuration reaching each wrist, (N, 7).
        S: Shoulder centre [m], (N, 3).  n: Unit shoulder-wrist direction, (N, 3).
        k: The measured elbow axis in the sense of positive flexion, (N, 3).

    The triangle and the axis turn together about n, so the closest axis is the one whose part
    normal to n points along k's: the turn is the angle between those parts about n.
    """
    from exo_ctrl.kinematics import joint_centers

    if q.shape[0] == 0:
        return np.zeros((0, 3))
    E = joint_centers(arm, q).elbow
    km = model_elbow_axis(arm, q)

    def normal(v: FloatArray) -> FloatArray:
        return v - np.einsum("ij,ij->i", v, n)[:, None] * n

    a, b = normal(km), normal(k)
    turn = np.arctan2(np.einsum("ij,ij->i", n, np.cross(a, b)), np.einsum("ij,ij->i", a, b))
    return S + _rodrigues(n, turn, E - S)


#: Where the IK's elbow plane comes from (:func:`human_joint_angles`).
ELBOW_PLANES = ("axis", "elbow")


def human_joint_angles(arm: Any, frames: ArmFrameTrajectory, *,
                       respect_limits: bool = False, elbow_plane: str = "axis",
                       ) -> HumanJointAngles:
    """Closed-form IK of every valid frame with the measured elbow plane and hand pose.

    Args:
        arm: The subject-scaled :class:`~exo_ctrl.arm.Arm`.
        frames: From :func:`to_arm_frame`.
        respect_limits: Passed to the IK; False (default) accepts postures outside the
            robot's joint limits.
        elbow_plane: "axis" (default): the model's elbow axis is put along the measured
            flexion axis (:attr:`ArmFrameTrajectory.elbow_axis`, carried by the upper-arm
            cluster): the elbow lies along n x k on its circle, defined even with the elbow
            straight, where the measured elbow's offset from the shoulder-wrist line is
            only the carrying angle and skin motion (humeral rotation then leaks into
            joint 5). With an arm that has a carrying angle (``load_arm(carrying_angle=...)``)
            the model's elbow axis is not normal to S-W: its triangle is then turned about
            S-W until that axis comes closest to the measured one
            (:func:`elbow_on_axis`), with a second IK. "elbow": the swivel of the measured
            elbow centre (the earlier choice; also used when the recording has no flexion
            axis).

    Raises:
        InvalidInputError: Unknown ``elbow_plane``.

    Returns:
        The :class:`HumanJointAngles` (invalid frames: NaN angles, not solved).
    """
    from exo_ctrl.ik import IKStatus, solve_ik_batch
    from exo_ctrl.kinematics import forward_kinematics, joint_centers

    if elbow_plane not in ELBOW_PLANES:
        raise InvalidInputError(f"elbow_plane must be one of {ELBOW_PLANES}, got "
                                f"{elbow_plane!r}", name="elbow_plane", value=elbow_plane)

    N = frames.valid.shape[0]
    idx = np.flatnonzero(frames.valid)
    q = np.full((N, 7), np.nan)
    status = np.full(N, -1, dtype=np.int64)
    solved = np.zeros(N, dtype=bool)
    res_e = np.full(N, np.nan)
    res_w = np.full(N, np.nan)
    res_h = np.full(N, np.nan)
    res_a = np.full(N, np.nan)
    clamped = np.zeros(N, dtype=bool)
    if idx.size:
        # A measured shoulder-wrist distance outside the model's reach (the segment
        # lengths are medians) is brought to the nearest reachable one along n.
        T = frames.T_world_tool[idx].copy()
        S = frames.p_world_shoulder[idx]
        W = frames.p_world_wrist[idx]
        d = W - S
        D = np.linalg.norm(d, axis=1)
        lo, hi = arm.reach
        D_ok = np.clip(D, lo + REACH_MARGIN, hi - REACH_MARGIN)
        out = np.abs(D_ok - D) > 0.0
        clamped[idx] = out
        shift = (D_ok / np.maximum(D, 1e-12) - 1.0)[:, None] * d
        T[:, :3, 3] += np.where(out[:, None], shift, 0.0)
        # the elbow's swivel about the model's own reference (arm.down): it reproduces the
        # measured elbow (or elbow plane) whatever the frame's gravity direction
        E_ref = frames.p_world_elbow[idx]
        by_axis = elbow_plane == "axis" and frames.elbow_axis is not None
        if by_axis:
            n = d / np.maximum(D, 1e-12)[:, None]
            E_ref = S + np.cross(n, frames.elbow_axis[idx])  # (E - S) x (W - E) along k
        phi_model = np.asarray(swivel_from_points(S, E_ref, W, arm.down))
        qi, st = solve_ik_batch(arm, T, phi_model, respect_limits=respect_limits)
        qi = np.asarray(qi, dtype=np.float64)
        st = np.asarray(st, dtype=np.int64)
        if by_axis and getattr(arm, "carrying_angle", 0.0) != 0.0:
            # the model's elbow axis is not normal to S-W: turn its triangle about S-W until
            # the axis meets the measured one (the smallest angle), and solve again
            ok0 = (st == int(IKStatus.OK)) & np.all(np.isfinite(qi), axis=1)
            E_fix = elbow_on_axis(arm, qi[ok0], S[ok0], n[ok0], frames.elbow_axis[idx][ok0])
            phi_model[ok0] = swivel_from_points(S[ok0], E_fix, W[ok0], arm.down)
            qi, st = solve_ik_batch(arm, T, phi_model, respect_limits=respect_limits)
            qi = np.asarray(qi, dtype=np.float64)
            st = np.asarray(st, dtype=np.int64)
        ok = (st == int(IKStatus.OK)) & np.all(np.isfinite(qi), axis=1)
        q[idx[ok]] = qi[ok]
        status[idx] = st
        solved[idx] = ok
        good = idx[ok]
        if good.size:
            c = joint_centers(arm, q[good])
            res_e[good] = np.linalg.norm(c.elbow - frames.p_world_elbow[good], axis=1)
            res_w[good] = np.linalg.norm(c.wrist - frames.p_world_wrist[good], axis=1)
            T = np.asarray(forward_kinematics(arm, q[good]))
            Tm = frames.T_world_tool[good]
            res_h[good] = np.linalg.norm(T[:, :3, 3] - Tm[:, :3, 3], axis=1)
            Rrel = np.einsum("nji,njk->nik", T[:, :3, :3], Tm[:, :3, :3])
            cos = np.clip((np.trace(Rrel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
            res_a[good] = np.arccos(cos)
    within = solved & np.asarray(arm.within_limits(np.where(solved[:, None], q, 0.0)), bool)
    return HumanJointAngles(q, status, solved, within, res_e, res_w, res_h, res_a, clamped)

