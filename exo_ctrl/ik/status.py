"""Outcome codes of the closed-form IK: the status of a row and the flags of a solution.

The compiled kernel (:mod:`exo_ctrl.ik._kernel`) takes its constants from these
enums, so the numbers are written once.
"""

from __future__ import annotations

import enum


class IKStatus(enum.IntEnum):
    """Outcome of one IK row."""

    OK = 0
    UNREACHABLE = 1  #: wrist centre out of reach, or no branch reproduces the orientation
    LIMITS = 2  #: solutions exist but none respects the joint limits


class IKFlag(enum.IntFlag):
    """Singular or boundary conditions met by a solution (bit flags)."""

    NONE = 0
    STRETCHED = 1  #: elbow circle of radius 0 (arm straight or folded): frame from the elbow axis
    ELBOW_FOLD = 2  #: the two elbow branches coincide (wrist at the edge of the reach)
    SHOULDER_SINGULAR = 4  #: elbow on axis 1 (Pe0 image along w1): theta1 from q_ref / 0
    SHOULDER_FOLD = 8  #: the two shoulder branches coincide (gamma = 0 in Eq. 14)
    WRIST_SINGULAR = 16  #: axis 7 along axis 5: theta5 from q_ref / 0
    WRIST_FOLD = 32  #: the two wrist branches coincide (gamma = 0 in Eq. 14)
    AXIS_ALONG_DOWN = 64  #: shoulder-wrist axis along the swivel reference (fallback u)
