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
    sx, sy, sz = _floats(p_shoulder)
    wx, wy, wz = _floats(p_wrist)
    ax, ay, az = (wx - sx) / reach, (wy - sy) / reach, (wz - sz) / reach
    r = _floats(R_hand)
    return [ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), *r]


def _floats(a: Sequence[float] | Sequence[Sequence[float]] | FloatArray) -> list[float]:
    """Plain floats (row-major) of a short vector or matrix (numpy scalars are slow)."""
    if isinstance(a, np.ndarray):
        return a.ravel().tolist()
    out: list[float] = []
    for v in a:
        if isinstance(v, (int, float)):
            out.append(float(v))
        else:
            out.extend(float(x) for x in v)
    return out


#: The circle-frame hand features: R_hand expressed in the elbow circle's frame (n, u, v).
CIRCLE_FEATURES = tuple(f"C{i}{j}" for i in range(3) for j in range(3))
N_CIRCLE_FEATURES = len(CIRCLE_FEATURES)


def circle_hand_features(p_shoulder: FloatArray, p_wrist: FloatArray, R_hand: FloatArray,
                         down: Sequence[float] = (0.0, 0.0, -1.0)) -> FloatArray:
    """The hand axes in the elbow circle's frame, [n u v]^T R_hand row-major, (N, 9).

    Invariant to turning the whole arm about the vertical: how the hand is turned
    relative to the shoulder-wrist line (Eqs 1-2's frame) and the lowest-elbow direction.
    """
    from exo_ctrl.swivel import swivel_frame

    n, u, v, _flags = swivel_frame(p_shoulder, p_wrist, down)
    B = np.stack([n, u, v], axis=1)  # rows n, u, v
    return np.einsum("nij,njk->nik", B, np.asarray(R_hand, dtype=np.float64)).reshape(-1, 9)


def circle_hand_features_one(p_shoulder: Sequence[float], p_wrist: Sequence[float],
                             R_hand: Sequence[Sequence[float]] | FloatArray,
                             down: Sequence[float] = (0.0, 0.0, -1.0)) -> list[float]:
    """:func:`circle_hand_features` of one frame as plain floats."""
    from exo_ctrl.swivel import frame_floats

    f = frame_floats(_floats(p_shoulder), _floats(p_wrist), down)
    rows = (f[0:3], f[3:6], f[6:9])
    r = _floats(R_hand)
    cols = ((r[0], r[3], r[6]), (r[1], r[4], r[7]), (r[2], r[5], r[8]))
    return [b[0] * c[0] + b[1] * c[1] + b[2] * c[2] for b in rows for c in cols]
