"""Pose features of the learned swivel estimators: the wrist pose in the arm's world frame.

One formula, two paths (batched numpy and a plain-float per-cycle path), checked
against each other in the tests. The features are what the robot knows from its
own joint encoders and link lengths: the shoulder-to-wrist vector normalised by
the reach U + L (3), its length (1) and the hand frame's axes (9, row-major
R_world_hand). Task, trial and participant never enter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Names of the pose features, in order.
POSE_FEATURES = ("wx", "wy", "wz", "reach", "R00", "R01", "R02", "R10", "R11", "R12", "R20",
                 "R21", "R22")
N_POSE_FEATURES = len(POSE_FEATURES)


def pose_features(p_shoulder: FloatArray, p_wrist: FloatArray, R_hand: FloatArray,
                  upper_arm_length: FloatArray | float, forearm_length: FloatArray | float
                  ) -> FloatArray:
    """The pose features, batched.

    Args:
        p_shoulder, p_wrist: Shoulder and wrist centres [m], world, (N, 3).
        R_hand: Hand frame axes in the world frame, (N, 3, 3).
        upper_arm_length, forearm_length: U, L [m], scalars or (N,).

    Returns:
        (N, 13): (W - S) / (U + L), |W - S| / (U + L), R_hand row-major.

    Raises:
        InvalidInputError: Shapes or non-finite values.
    """
    S = np.asarray(p_shoulder, dtype=np.float64)
    W = np.asarray(p_wrist, dtype=np.float64)
    R = np.asarray(R_hand, dtype=np.float64)
    if S.ndim != 2 or S.shape[1] != 3 or W.shape != S.shape or R.shape != (S.shape[0], 3, 3):
        raise InvalidInputError(f"p_shoulder, p_wrist (N, 3) and R_hand (N, 3, 3) expected, got "
                                f"{S.shape}, {W.shape}, {R.shape}", name="p_wrist")
    reach = np.broadcast_to(np.asarray(upper_arm_length, dtype=np.float64)
                            + np.asarray(forearm_length, dtype=np.float64), (S.shape[0],))
    w = (W - S) / reach[:, None]
    X = np.empty((S.shape[0], N_POSE_FEATURES))
    X[:, :3] = w
    X[:, 3] = np.linalg.norm(w, axis=1)
    X[:, 4:] = R.reshape(-1, 9)
    if not np.all(np.isfinite(X)):
        raise InvalidInputError("non-finite pose (NaN or inf in a centre, hand frame or length)",
                                name="p_wrist")
    return X


def pose_features_one(p_shoulder: Sequence[float], p_wrist: Sequence[float],
                      R_hand: Sequence[Sequence[float]] | FloatArray,
                      reach: float) -> list[float]:
    """The pose features of one frame as plain floats (the control-cycle path).

    Args:
        p_shoulder, p_wrist: (3,) [m].  R_hand: (3, 3) hand axes.  reach: U + L [m].
    """
    sx, sy, sz = p_shoulder
    wx, wy, wz = p_wrist
    ax, ay, az = (wx - sx) / reach, (wy - sy) / reach, (wz - sz) / reach
    r0, r1, r2 = R_hand
    return [ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), float(r0[0]), float(r0[1]),
            float(r0[2]), float(r1[0]), float(r1[1]), float(r1[2]), float(r2[0]), float(r2[1]),
            float(r2[2])]
