"""The straps: a 6-D spring-damper between a point on the person's segment and a cuff.

Each cuff (upper arm, forearm, handle) is tied to the person's segment by soft tissue
and the strap: a linear spring-damper between the person's cuff frame (on the
segment) and the exoskeleton's cuff frame, stiff across the limb and soft about and
along its long axis. Linear stiffnesses are the median linear fits of

    J. Schiebl et al., "Quantification of the mechanical properties in the
    human-exoskeleton upper arm interface during overhead work postures in healthy
    young adults", Sensors 25(15):4605, 2025 (21 subjects, upper-arm interface):
    about 2.1-2.4 N/mm along the arm, 2.8-4.5 N/mm across it; about 0.03-0.04 N m/deg
    (1.7-2.3 N m/rad) about the arm's long axis and 0.18-0.22 N m/deg (10-13 N m/rad)
    about the transverse axes,

used for all three cuffs (forearm and handle interfaces are of the same construction
and tissue depth order; the sweep covers the difference). Damping is D = K tau_d with
tau_d = 10 ms: a loss factor omega tau_d of about 0.06-0.13 at 1-2 Hz movements, the
order of the viscoelastic losses measured at soft human-device interfaces (Yandell et
al., "Physical interface dynamics alter how robotic exosuits augment human movement",
J NeuroEng Rehabil 14:40, 2017: most of the absorbed interface energy is returned).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: The exoskeleton's cuff frames, proximal to distal (the URDF's names).
CUFF_FRAMES = ("upper_arm_cuff", "forearm_cuff", "hand")


@dataclass(frozen=True)
class StrapParameters:
    """Linear stiffness and damping of one strap, in the cuff frame.

    Attributes:
        across: Translational stiffness across the limb [N/m].
        along: Translational stiffness along the limb's long axis [N/m].
        bending: Rotational stiffness about the transverse axes [N m/rad].
        twist: Rotational stiffness about the long axis [N m/rad].
        damping_time: tau_d [s]: damping = stiffness * tau_d.
    """

    across: float = 3500.0
    along: float = 2200.0
    bending: float = 11.5
    twist: float = 2.0
    damping_time: float = 0.01

    def __post_init__(self) -> None:
        for name in ("across", "along", "bending", "twist", "damping_time"):
            object.__setattr__(self, name, _validate.real(getattr(self, name), f"strap {name}",
                                                          nonnegative=True))

    def scaled(self, factor: float) -> StrapParameters:
        """All four stiffnesses times ``factor`` (the damping time unchanged)."""
        if not (math.isfinite(factor) and factor > 0.0):
            raise InvalidInputError(f"stiffness factor must be > 0, got {factor!r}",
                                    name="factor", value=factor)
        return replace(self, across=self.across * factor, along=self.along * factor,
                       bending=self.bending * factor, twist=self.twist * factor)


@dataclass(frozen=True, eq=False)
class Strap:
    """One strap: its parameters and the limb's long axis in the cuff frame.

    Attributes:
        frame: The exoskeleton's (and the person's) cuff frame name.
        axis: Unit long axis of the limb in the cuff frame, (3,).
        parameters: :class:`StrapParameters`.
    """

    frame: str
    axis: FloatArray
    parameters: StrapParameters

    def __post_init__(self) -> None:
        a = np.asarray(self.axis, dtype=np.float64)
        n = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
        if not (math.isfinite(n) and n > 1e-9):
            raise InvalidInputError(f"strap axis must be a non-zero (3,) vector, got {self.axis!r}",
                                    name="axis", value=self.axis)
        a = a / n
        p = self.parameters
        P = np.outer(a, a)
        Kt = p.across * (np.eye(3) - P) + p.along * P
        Kr = p.bending * (np.eye(3) - P) + p.twist * P
        for name, val in (("axis", a), ("K_translation", Kt), ("K_rotation", Kr),
                          ("D_translation", p.damping_time * Kt),
                          ("D_rotation", p.damping_time * Kr)):
            val.setflags(write=False)
            object.__setattr__(self, name, val)

    def wrench(self, R_world_cuff: FloatArray, p_world_cuff: FloatArray, v_world_cuff: FloatArray,
               w_world_cuff: FloatArray, R_world_person: FloatArray, p_world_person: FloatArray,
               v_world_person: FloatArray, w_world_person: FloatArray) -> FloatArray:
        """Wrench [f; m] the person applies on the cuff, at its origin, in the cuff frame (6,).

        f = K_t R^T (p_person - p_cuff) + D_t R^T (v_person - v_cuff),
        m = K_r log3(R^T R_person) + D_r R^T (w_person - w_cuff), with R = R_world_cuff.

        Args:
            R_world_cuff, p_world_cuff: The exoskeleton's cuff frame (3, 3), (3,) [m].
            v_world_cuff, w_world_cuff: Its origin's velocity [m/s] and angular velocity
                [rad/s], world frame, (3,) each.
            R_world_person, p_world_person, v_world_person, w_world_person: The same for
                the person's cuff frame.
        """
        Rt = R_world_cuff.T
        out = np.empty(6)
        out[:3] = (self.K_translation @ (Rt @ (p_world_person - p_world_cuff))
                   + self.D_translation @ (Rt @ (v_world_person - v_world_cuff)))
        out[3:] = (self.K_rotation @ pin.log3(Rt @ R_world_person)
                   + self.D_rotation @ (Rt @ (w_world_person - w_world_cuff)))
        return out


def limb_straps(arm: object, parameters: StrapParameters | Sequence[StrapParameters] =
                StrapParameters(), frames: Sequence[str] = CUFF_FRAMES) -> tuple[Strap, ...]:
    """The straps of ``frames`` on ``arm``, each with its limb's long axis in the cuff frame.

    The long axis is the segment's direction at the zero pose: shoulder -> elbow for a
    cuff on the upper arm, elbow -> wrist on the forearm, wrist -> tool on the hand
    (the elbow -> wrist direction if the tool sits on the wrist centre).

    Args:
        arm: The :class:`~exo_ctrl.arm.Arm`.
        parameters: One :class:`StrapParameters` for all, or one per frame.
        frames: Cuff frame names, proximal to distal, one per segment after the shoulder,
            elbow and wrist joints respectively.

    Raises:
        InvalidInputError: A frame not on the upper arm, forearm or hand.
    """
    model = arm.model  # type: ignore[attr-defined]
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    pin.updateFramePlacements(model, data)
    ids = arm.frame_ids  # type: ignore[attr-defined]
    S = np.asarray(arm.p_world_shoulder)  # type: ignore[attr-defined]
    E = data.oMf[ids["elbow_center"]].translation
    W = data.oMf[ids["wrist_center"]].translation
    H = data.oMf[arm.tool_frame_id].translation  # type: ignore[attr-defined]
    j_upper = model.frames[ids["elbow_center"]].parentJoint
    j_fore = model.frames[ids["wrist_center"]].parentJoint
    j_hand = model.frames[arm.tool_frame_id].parentJoint  # type: ignore[attr-defined]
    params = (tuple(parameters) if not isinstance(parameters, StrapParameters)
              else (parameters,) * len(frames))
    if len(params) != len(frames):
        raise InvalidInputError(f"{len(params)} strap parameter sets for {len(frames)} cuffs",
                                name="parameters", value=parameters)
    out = []
    for name, p in zip(frames, params, strict=True):
        fid = model.getFrameId(name)
        if fid >= len(model.frames):
            raise InvalidInputError(f"cuff frame {name!r} is not in the model", name="frames",
                                    value=name)
        j = model.frames[fid].parentJoint
        if j == j_upper:
            d = E - S
        elif j == j_fore:
            d = W - E
        elif j == j_hand:
            d = H - W if np.linalg.norm(H - W) > 1e-6 else W - E
        else:
            raise InvalidInputError(f"cuff frame {name!r} is not on the upper arm, forearm or "
                                    "hand", name="frames", value=name)
        axis = data.oMf[fid].rotation.T @ (d / np.linalg.norm(d))
        out.append(Strap(name, axis, p))
    return tuple(out)


def log3_batch(R: FloatArray) -> FloatArray:
    """Rotation vectors of rotation matrices (C, 3, 3) -> (C, 3) [rad] (Pinocchio's log3).

    theta = arccos((tr R - 1) / 2), axis from the skew part; theta / sin(theta) by its
    series below 1e-4 rad; rotations within 0.1 rad of pi go through ``pin.log3``.
    """
    c = np.clip(0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    th = np.arccos(c)
    w = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                        R[:, 1, 0] - R[:, 0, 1]], axis=1)
    small = th < 1e-4
    s = np.sin(th)
    k = np.where(small, 1.0 + th * th / 6.0, th / np.where(small, 1.0, s))
    out = w * k[:, None]
    for i in np.flatnonzero(th > math.pi - 0.1):
        out[i] = pin.log3(R[i])
    return out


def strap_wrenches(straps: Sequence[Strap], H_world_cuff: FloatArray, twist_world_cuff: FloatArray,
                   R_world_person: FloatArray, p_world_person: FloatArray,
                   v_world_person: FloatArray, w_world_person: FloatArray
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:meth:`Strap.wrench` of every strap at once, and the power each delivers to its cuff.

    Args:
        straps: C straps.
        H_world_cuff: The exoskeleton's cuff frames (C, 4, 4).
        twist_world_cuff: Their twists [v; w], world-aligned at the cuff origins, (C, 6).
        R_world_person, p_world_person, v_world_person, w_world_person: The person's cuff
            frames and their velocities (C, 3, 3), (C, 3), (C, 3), (C, 3).

    Returns:
        (wrenches in the cuff frames (C, 6), the same world-aligned (C, 6), power F.v into
        each cuff [W] (C,)).
    """
    Kt = np.stack([s.K_translation for s in straps])
    Kr = np.stack([s.K_rotation for s in straps])
    Dt = np.stack([s.D_translation for s in straps])
    Dr = np.stack([s.D_rotation for s in straps])
    R = H_world_cuff[:, :3, :3]
    p = H_world_cuff[:, :3, 3]
    ve, we = twist_world_cuff[:, :3], twist_world_cuff[:, 3:]
    Rt = np.transpose(R, (0, 2, 1))
    dp = np.einsum("cij,cj->ci", Rt, p_world_person - p)
    dv = np.einsum("cij,cj->ci", Rt, v_world_person - ve)
    dw = np.einsum("cij,cj->ci", Rt, w_world_person - we)
    e = log3_batch(Rt @ R_world_person)
    local = np.empty((len(straps), 6))
    local[:, :3] = np.einsum("cij,cj->ci", Kt, dp) + np.einsum("cij,cj->ci", Dt, dv)
    local[:, 3:] = np.einsum("cij,cj->ci", Kr, e) + np.einsum("cij,cj->ci", Dr, dw)
    world = np.empty_like(local)
    world[:, :3] = np.einsum("cij,cj->ci", R, local[:, :3])
    world[:, 3:] = np.einsum("cij,cj->ci", R, local[:, 3:])
    power = np.einsum("ci,ci->c", world[:, :3], ve) + np.einsum("ci,ci->c", world[:, 3:], we)
    return local, world, power
