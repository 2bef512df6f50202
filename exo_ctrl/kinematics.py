"""Forward kinematics of an Arm through Pinocchio: tool pose and joint centres."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm

FloatArray = npt.NDArray[np.float64]


class JointCenters(NamedTuple):
    """Shoulder, elbow and wrist centres in the world frame [m], each (3,) or (N, 3)."""

    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray


def _is_single(q: npt.ArrayLike) -> bool:
    return type(q) is np.ndarray and q.ndim == 1 or isinstance(q, (list, tuple)) and (
        not q or not isinstance(q[0], (list, tuple, np.ndarray)))


def forward_kinematics(arm: Arm, q: npt.ArrayLike, *, data: pin.Data | None = None) -> FloatArray:
    """Pose of the tool frame in the world, T_world_tool.

    Args:
        arm: The arm.
        q: Joint positions [rad], shape (7,) or (N, 7).
        data: Pinocchio work buffer; None uses the arm's per-thread buffer.

    Returns:
        Homogeneous transform(s), shape (4, 4) or (N, 4, 4).

    Raises:
        InvalidInputError: ``q`` has the wrong shape or is not finite.
    """
    data = arm.default_data() if data is None else data
    model, X = arm.model, arm.M_flange_tool
    if _is_single(q):
        qv = _validate.joint_vector_fast(q, 7)
        pin.forwardKinematics(model, data, qv)
        return (data.oMi[7] * X).homogeneous
    qs, _ = _validate.joint_vectors(q, 7)
    out = np.empty((qs.shape[0], 4, 4))
    for k in range(qs.shape[0]):
        pin.forwardKinematics(model, data, qs[k])
        out[k] = (data.oMi[7] * X).homogeneous
    return out


def joint_centers(arm: Arm, q: npt.ArrayLike, *, data: pin.Data | None = None) -> JointCenters:
    """Shoulder, elbow and wrist centres in the world frame.

    Args:
        arm: The arm.
        q: Joint positions [rad], shape (7,) or (N, 7).
        data: Pinocchio work buffer; None uses the arm's per-thread buffer.

    Returns:
        :class:`JointCenters` with arrays of shape (3,) or (N, 3) [m].

    Raises:
        InvalidInputError: ``q`` has the wrong shape or is not finite.
    """
    data = arm.default_data() if data is None else data
    model = arm.model
    pe, pw = arm.p_j3_elbow, arm.p_j4_wrist
    if _is_single(q):
        qv = _validate.joint_vector_fast(q, 7)
        pin.forwardKinematics(model, data, qv)
        oMi = data.oMi
        return JointCenters(arm.p_world_shoulder.copy(), oMi[3].act(pe), oMi[4].act(pw))
    qs, _ = _validate.joint_vectors(q, 7)
    n = qs.shape[0]
    elbow = np.empty((n, 3))
    wrist = np.empty((n, 3))
    for k in range(n):
        pin.forwardKinematics(model, data, qs[k])
        oMi = data.oMi
        elbow[k] = oMi[3].act(pe)
        wrist[k] = oMi[4].act(pw)
    shoulder = np.broadcast_to(arm.p_world_shoulder, (n, 3)).copy()
    return JointCenters(shoulder, elbow, wrist)
