"""The person's arm: a subject-scaled kinematic chain with de Leva's (1996) segment inertias.

The person's arm shares the exoskeleton's S-R-S structure (the robot is adjusted to
the wearer's segment lengths, as the UL-EXO7's links are) but carries the human
segments' masses and inertias instead of the robot's: upper arm on the link after the
three shoulder joints, forearm after the elbow, hand after the last wrist joint; the
shoulder and wrist "links" in between are massless. Masses are fractions of body
weight and centres of mass and radii of gyration fractions of segment length, from

    P. de Leva, "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
    J Biomech 29(9):1223-1230, 1996, Table 4

(upper arm from the shoulder joint centre to the elbow joint centre, forearm from
the elbow to the wrist joint centre, hand from the wrist joint centre to the third
metacarpale, whose length is scaled from de Leva's reference stature). The two
transverse radii (sagittal, frontal) are averaged: the segment is axisymmetric here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SegmentParameters:
    """One segment's parameters as fractions (de Leva 1996, Table 4).

    Attributes:
        mass_fraction: Segment mass / body mass.
        com_fraction: Distance proximal joint -> centre of mass / segment length.
        radius_transverse: Mean transverse radius of gyration / segment length.
        radius_longitudinal: Longitudinal radius of gyration / segment length.
    """

    mass_fraction: float
    com_fraction: float
    radius_transverse: float
    radius_longitudinal: float


#: de Leva 1996 Table 4 (upper arm, forearm, hand), per sex; transverse radius = mean of
#: the sagittal and transverse ones. Hand length is wrist centre -> third metacarpale.
DE_LEVA_1996: dict[str, dict[str, SegmentParameters]] = {
    "male": {
        "upper_arm": SegmentParameters(0.0271, 0.5772, 0.5 * (0.285 + 0.269), 0.158),
        "forearm": SegmentParameters(0.0162, 0.4574, 0.5 * (0.276 + 0.265), 0.121),
        "hand": SegmentParameters(0.0061, 0.7900, 0.5 * (0.628 + 0.513), 0.401),
    },
    "female": {
        "upper_arm": SegmentParameters(0.0255, 0.5754, 0.5 * (0.278 + 0.260), 0.148),
        "forearm": SegmentParameters(0.0138, 0.4559, 0.5 * (0.261 + 0.257), 0.094),
        "hand": SegmentParameters(0.0056, 0.7474, 0.5 * (0.531 + 0.454), 0.335),
    },
}
#: de Leva's reference hand length (wrist -> MET3) [m] and stature [m], per sex.
DE_LEVA_HAND = {"male": (0.0862, 1.741), "female": (0.0780, 1.735)}


@dataclass(frozen=True)
class Anthropometry:
    """What the inertias are scaled by.

    Attributes:
        body_mass: Body mass [kg].  height: Stature [m].  sex: "male" or "female".
    """

    body_mass: float
    height: float
    sex: str

    def __post_init__(self) -> None:
        if self.sex not in DE_LEVA_1996:
            raise InvalidInputError(f"sex must be one of {tuple(DE_LEVA_1996)}, got {self.sex!r}",
                                    name="sex", value=self.sex)
        for name, lo, hi in (("body_mass", 20.0, 250.0), ("height", 1.0, 2.5)):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi):
                raise InvalidInputError(f"{name} must be in [{lo}, {hi}] (SI), got {x!r}",
                                        name=name, value=x)

    @property
    def hand_length(self) -> float:
        """Wrist centre -> third metacarpale [m], de Leva's scaled by stature."""
        ref_len, ref_h = DE_LEVA_HAND[self.sex]
        return ref_len * self.height / ref_h


@dataclass(frozen=True, eq=False)
class PersonArm:
    """The person's arm model.

    Attributes:
        arm: The subject-scaled kinematic arm (the exoskeleton's structure and frames).
        model: Its Pinocchio model with the person's segment inertias.
        anthropometry: What they were scaled by.
        segment_masses: (upper arm, forearm, hand) [kg].
    """

    arm: Arm
    model: pin.Model
    anthropometry: Anthropometry
    segment_masses: tuple[float, float, float]


def _segment_inertia(mass: float, length: float, p: SegmentParameters, p_joint_start: FloatArray,
                     axis_joint: FloatArray) -> pin.Inertia:
    """A segment's spatial inertia in its joint frame: CoM along ``axis_joint`` from the start."""
    com = p_joint_start + p.com_fraction * length * axis_joint
    it = mass * (p.radius_transverse * length) ** 2
    il = mass * (p.radius_longitudinal * length) ** 2
    a = axis_joint / np.linalg.norm(axis_joint)
    inertia = it * (np.eye(3) - np.outer(a, a)) + il * np.outer(a, a)
    return pin.Inertia(mass, com, inertia)


def person_arm(arm: Arm, anthropometry: Anthropometry) -> PersonArm:
    """The person's arm on the kinematics of the subject-scaled ``arm``.

    Args:
        arm: Subject-scaled arm (``load_arm(upper_arm_length=U, forearm_length=L)``).
        anthropometry: Body mass, height and sex.

    Returns:
        The :class:`PersonArm`.
    """
    model = arm.model.copy()
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia.Zero()
    data = model.createData()
    q0 = np.zeros(model.nq)
    pin.forwardKinematics(model, data, q0)
    pin.updateFramePlacements(model, data)
    S = np.asarray(arm.p_world_shoulder)
    E = data.oMf[arm.frame_ids["elbow_center"]].translation.copy()
    W = data.oMf[arm.frame_ids["wrist_center"]].translation.copy()
    H = data.oMf[arm.tool_frame_id].translation.copy()
    hand_dir = H - W if np.linalg.norm(H - W) > 1e-6 else W - E
    table = DE_LEVA_1996[anthropometry.sex]
    m = anthropometry.body_mass
    joints = (model.frames[arm.frame_ids["elbow_center"]].parentJoint,
              model.frames[arm.frame_ids["wrist_center"]].parentJoint, model.nv)
    segs = (("upper_arm", S, E - S, arm.upper_arm_length),
            ("forearm", E, W - E, arm.forearm_length),
            ("hand", W, hand_dir, anthropometry.hand_length))
    masses = []
    for j, (name, start, direction, length) in zip(joints, segs, strict=True):
        p = table[name]
        oMi = data.oMi[j]
        start_j = oMi.actInv(start)
        axis_j = oMi.rotation.T @ (direction / np.linalg.norm(direction))
        mass = p.mass_fraction * m
        model.inertias[j] = _segment_inertia(mass, length, p, start_j, axis_j)
        masses.append(mass)
    return PersonArm(arm, model, anthropometry, (masses[0], masses[1], masses[2]))


def read_anthropometry(path: str, participant: str) -> Anthropometry:
    """Body mass, height and sex of ``participant`` from a participants.csv sheet.

    The sheet has columns ``participant``, ``sex`` (M/F), ``height_m``, ``weight_kg``
    (the UE-ADL ``participants.csv``).

    Raises:
        DataFormatError: The file, the participant or a column is missing or malformed.
    """
    import csv
    from pathlib import Path

    from exo_ctrl.exceptions import DataFormatError

    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"participant sheet not found: {p}", file=str(p))
    with p.open(newline="", encoding="utf-8-sig") as fh:
        for row in csv.DictReader(fh):
            if row.get("participant") != participant:
                continue
            try:
                sex = {"M": "male", "F": "female"}[row["sex"].strip().upper()]
                return Anthropometry(float(row["weight_kg"]), float(row["height_m"]), sex)
            except (KeyError, ValueError) as err:
                raise DataFormatError(f"{p}: bad row for {participant}: {err}",
                                      file=str(p)) from err
    raise DataFormatError(f"{participant} is not in {p}", file=str(p))
