"""Joint centres, hand frame and segment lengths of one arm from cluster and landmark markers.

The marker set (UE-ADL, after Freitas & Scholz 2009) has four-marker rigid
clusters on the acromion (``SHO``), upper arm (``UAR``), forearm (``LAR``) and
hand (``HAN``) and anatomical landmarks seen only in the static trial: greater
tubercle ``GTH``, lateral / medial epicondyles ``LEP`` / ``MEP``, radial / ulnar
styloids ``SPR`` / ``SPU``, and on the hand ``FB`` (finger base). Names carry
the side letter (``RUAR1``, ``LSPR``).

- Each landmark is carried from the static trial into every motion frame by the
  rigid fit (:mod:`exo_ctrl.mocap.rigid`) of the cluster of its bone:
  GTH, LEP, MEP by the upper-arm cluster, SPR, SPU by the forearm cluster.
- Elbow centre E = epicondyle midpoint; wrist centre W = styloid midpoint.
- Glenohumeral centre S: SCoRE (:mod:`exo_ctrl.mocap.score`) between the acromion
  and upper-arm clusters over the participant's motion trials, S the midpoint of
  the centre carried by both clusters. Fallback when SCoRE is ill-posed or
  implausible (more than :data:`MAX_SCORE_GTH_DISTANCE` from GTH): the static GTH
  moved by :data:`GTH_TO_GH_OFFSET` (lab frame of the static trial), carried by
  the upper-arm cluster. That offset (0.025 m medial, 0.025 m posterior, 0.05 m
  down) is the rounded mean SCoRE - GTH vector of the four arms of the two UE-ADL
  participants (medial, posterior, down [m]: ADL001 right 0.025, 0.030, 0.050, left
  0.013, 0.036, 0.057; ADL002 right 0.031, -0.001, 0.052, left 0.029, 0.030, 0.050),
  in line with the usual 3-5 cm placement of the humeral head centre below the
  acromion. It is applied in the static trial's body frame
  (:mod:`exo_ctrl.mocap.body_frame`: medial, posterior, down along the trunk), or in
  the lab axes (X lateral, Y forward) when the static trial lacks the body markers.
- Hand frame: axes aligned with the arm model's tool frame at its zero pose
  (arm hanging, palm forward; x palmar, z from the hand towards the wrist,
  y = z x x), origin at W. Built in the static trial from W, the finger base FB
  and the styloids (y along -(SPR - SPU) for the right arm, +(SPR - SPU) for the
  left, made normal to z), turned about z by the hand twist (below), and carried
  by the hand cluster.
- Hand twist. The styloid line is 4-7 cm long and sits on the forearm: a
  styloid marker placed a centimetre off turns the whole hand frame about its
  long axis, and the wrist's flexion then reads as radial-ulnar deviation. The
  twist of the hand about z is therefore taken as the median of three
  estimates (:func:`hand_twist`): the styloid line (0), the thumb marker THUM
  and the normal of the hand cluster's plane, each against its usual azimuth
  about the hand's long axis (:data:`THUMB_AZIMUTH_DEG`,
  :data:`HAND_CLUSTER_AZIMUTH_DEG`): one misplaced reference of the three is
  outvoted. On the UE-ADL the left styloids of ADL004, ADL005 and ADL007 sit
  25-46 deg off the hand that both the thumb and the cluster agree on (within
  2-8 deg of each other); uncorrected, left ADL004's drinking showed up to
  85 deg of radial deviation. The styloid line carried by the forearm cluster
  (forearm rotation) gets the same correction.
- Chest marker: STRN (the paper's Pch, Eq. 38). The body frame
  (:mod:`exo_ctrl.mocap.body_frame`: STRN and both acromion clusters, calibrated on the
  static trial) is built in every frame when the recording has its markers; the
  centroids of the two acromion clusters (RSHO1-4, LSHO1-4) are also kept.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import DataFormatError, InvalidInputError, MarkerMissing, SolverError
from exo_ctrl.mocap.body_frame import (
    BODY_MARKERS,
    BodyCalibration,
    BodyFrame,
    body_frame,
    calibrate_body,
)
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.rigid import RigidFit, register_cluster
from exo_ctrl.mocap.score import ScoreResult, carry_center, score_center

FloatArray = npt.NDArray[np.float64]

CLUSTERS = ("SHO", "UAR", "LAR", "HAN")
#: Landmark -> the cluster of the bone that carries it.
LANDMARK_CLUSTER = {"GTH": "UAR", "LEP": "UAR", "MEP": "UAR", "SPR": "LAR", "SPU": "LAR"}
HAND_LANDMARKS = ("FB",)
CHEST_MARKER = "STRN"
#: Static-trial vector from the greater tubercle to the glenohumeral centre [m], right arm,
#: as (lateral, forward, up) = 0.025 m medial, 0.025 m posterior, 0.05 m down (the left arm
#: mirrors the lateral part). Applied along the static trial's body axes (lateral = -y,
#: forward = x, up = z for the right arm), or the lab's X, Y, Z without a body frame.
GTH_TO_GH_OFFSET = (-0.025, -0.025, -0.05)
#: A SCoRE centre farther than this from the static GTH is rejected as implausible [m].
MAX_SCORE_GTH_DISTANCE = 0.10
SIDES = ("right", "left")
#: Thumb marker used by the hand twist (:func:`hand_twist`).
THUMB_MARKER = "THUM"
#: Azimuth [deg] of the thumb marker (THUM - W) about the hand's long axis, in the styloid-based
#: hand frame of a right arm (from x palmar towards y ulnar; -90 is the radial side; a left
#: arm's is the negative): the circular mean over the right arms of ADL001-ADL008's static
#: trials (-77.8 deg, sd 13 deg), rounded. The left arms were not used: they test it.
THUMB_AZIMUTH_DEG = -78.0
#: Azimuth [deg] of the hand cluster's plane normal (pointing dorsally) about the hand's long
#: axis, same frame and source as :data:`THUMB_AZIMUTH_DEG` (137.2 deg, sd 8 deg): the cluster
#: plate of the UE-ADL protocol sits on the ulnar half of the back of the hand.
HAND_CLUSTER_AZIMUTH_DEG = 137.0


def side_prefix(side: str) -> str:
    """'R' or 'L' for "right" or "left".

    Raises:
        InvalidInputError: Unknown side.
    """
    if not isinstance(side, str) or side not in SIDES:
        raise InvalidInputError(f"side must be one of {SIDES}, got {side!r}", name="side",
                                value=side)
    return "R" if side == "right" else "L"


def cluster_names(side: str, cluster: str) -> list[str]:
    """The four marker names of a cluster, e.g. ['RUAR1', ..., 'RUAR4']."""
    p = side_prefix(side)
    return [f"{p}{cluster}{i}" for i in range(1, 5)]


def _static_mean(static: MarkerSet, names: Sequence[str]) -> FloatArray:
    static.require(names)
    with np.errstate(invalid="ignore"):
        p = np.nanmean(static.markers(names), axis=0)
    return p


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True, eq=False)
class StaticCalibration:
    """The static trial of one arm: cluster reference shapes and landmark positions.

    Attributes:
        side: "right" or "left".
        clusters: Cluster name (SHO, UAR, LAR, HAN) -> reference marker positions [m], (4, 3)
            (mean over the static trial, lab frame).
        landmarks: Landmark name (GTH, LEP, MEP, SPR, SPU, FB) -> static position [m], (3,).
        R_static_hand: Hand frame axes in the static lab frame (columns x, y, z), (3, 3).
        source: The static file.
        body: The body-frame calibration (None when the static trial lacks STRN or an
            acromion cluster).
        R_static_body: Mean body frame axes in the static lab frame, (3, 3), or None.
        hand_twist: The turn of the styloid-based hand frame about its long axis
            (:func:`hand_twist`), already in ``R_static_hand``; None for a calibration built
            by hand.
    """

    side: str
    clusters: dict[str, FloatArray]
    landmarks: dict[str, FloatArray]
    R_static_hand: FloatArray
    source: str = ""
    body: BodyCalibration | None = None
    R_static_body: FloatArray | None = None
    hand_twist: HandTwist | None = None

    @property
    def styloid_line(self) -> FloatArray:
        """Ulnar -> radial styloid in the static trial, turned about the hand's long axis by
        the hand twist (the forearm's rotation reference), unit, (3,)."""
        r = self.landmarks["SPR"] - self.landmarks["SPU"]
        if self.hand_twist is not None and self.hand_twist.twist_deg != 0.0:
            z = self.R_static_hand[:, 2]
            a = np.radians(self.hand_twist.twist_deg)
            r = (r * np.cos(a) + np.cross(z, r) * np.sin(a)
                 + z * np.dot(z, r) * (1.0 - np.cos(a)))
        return r / np.linalg.norm(r)

    @property
    def p_static_elbow(self) -> FloatArray:
        """Elbow centre in the static trial [m], (3,)."""
        return 0.5 * (self.landmarks["LEP"] + self.landmarks["MEP"])

    @property
    def p_static_wrist(self) -> FloatArray:
        """Wrist centre in the static trial [m], (3,)."""
        return 0.5 * (self.landmarks["SPR"] + self.landmarks["SPU"])


def hand_axes(p_wrist: FloatArray, p_finger_base: FloatArray, p_radial: FloatArray,
              p_ulnar: FloatArray, side: str) -> FloatArray:
    """Hand frame axes (columns x palmar, y, z proximal) from wrist, finger base and styloids.

    Args:
        p_wrist: Wrist centre [m], (3,).  p_finger_base: Finger base marker [m], (3,).
        p_radial, p_ulnar: Radial and ulnar styloid [m], (3,).
        side: "right" or "left".

    Returns:
        Rotation matrix (3, 3) whose columns are the hand x, y, z axes in the input frame.

    Raises:
        InvalidInputError: The landmarks are degenerate (coincident or collinear).
    """
    z = p_wrist - p_finger_base
    r = p_radial - p_ulnar
    if np.linalg.norm(z) < 1e-6 or np.linalg.norm(r) < 1e-6:
        raise InvalidInputError("hand landmarks coincide: cannot build the hand frame",
                                name="p_finger_base")
    z = z / np.linalg.norm(z)
    y = (-r if side == "right" else r)
    y = y - np.dot(y, z) * z
    if np.linalg.norm(y) < 1e-6:
        raise InvalidInputError("styloid line is parallel to the hand axis", name="p_radial")
    y = y / np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def _wrap_deg(a: float) -> float:
    return float((a + 180.0) % 360.0 - 180.0)


@dataclass(frozen=True)
class HandTwist:
    """The hand frame's turn about its long axis from three references (:func:`hand_twist`).

    Each estimate is the rotation [deg] about the hand's z axis (right-handed, in the arm's
    own hand frame) that would bring that reference to its usual place; the styloid line's
    is 0 by construction.

    Attributes:
        twist_deg: The applied turn: the median of the three estimates (0 when a reference
            is missing).
        thumb_deg: The thumb marker's estimate, or None without the marker.
        cluster_deg: The hand cluster's estimate.
        note: Why no turn was applied ("" when it was).
    """

    twist_deg: float
    thumb_deg: float | None
    cluster_deg: float
    note: str = ""


def hand_twist(R_hand: FloatArray, p_wrist: FloatArray, p_thumb: FloatArray | None,
               hand_cluster: FloatArray, side: str) -> HandTwist:
    """The turn of the styloid-based hand frame about its long axis: median of three estimates.

    The references: the styloid line (the frame itself: 0), the thumb marker (its azimuth
    atan2(y, x) in the frame against :data:`THUMB_AZIMUTH_DEG`) and the hand cluster's
    plane normal pointing dorsally (against :data:`HAND_CLUSTER_AZIMUTH_DEG`); a left arm's
    azimuths are those of the mirror image (negated). The median outvotes one misplaced
    reference of the three.

    Args:
        R_hand: Styloid-based hand frame (:func:`hand_axes`), columns in the input frame.
        p_wrist: Wrist centre [m], (3,).
        p_thumb: Thumb marker [m], (3,), or None (then no turn).
        hand_cluster: The four hand-cluster markers [m], (4, 3).
        side: "right" or "left".

    Returns:
        The :class:`HandTwist`; the corrected frame is R_hand @ Rz(twist_deg).

    Raises:
        InvalidInputError: Unknown side, or the cluster is not three or more finite points.
    """
    sign = 1.0 if side_prefix(side) == "R" else -1.0
    P = np.asarray(hand_cluster, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3 or not np.all(np.isfinite(P)):
        raise InvalidInputError(f"hand_cluster must be three or more finite points (K, 3), got "
                                f"shape {P.shape}", name="hand_cluster")
    n = np.linalg.svd(P - P.mean(axis=0))[2][2] @ np.asarray(R_hand)
    n = -n if n[0] > 0.0 else n  # dorsal: against the palmar x
    cluster = _wrap_deg(float(np.degrees(np.arctan2(n[1], n[0]))) - sign
                        * HAND_CLUSTER_AZIMUTH_DEG)
    if p_thumb is None or not np.all(np.isfinite(p_thumb)):
        return HandTwist(0.0, None, cluster, "no thumb marker: the styloid line alone")
    t = np.asarray(R_hand).T @ (np.asarray(p_thumb, dtype=np.float64) - p_wrist)
    thumb = _wrap_deg(float(np.degrees(np.arctan2(t[1], t[0]))) - sign * THUMB_AZIMUTH_DEG)
    return HandTwist(float(np.median([0.0, thumb, cluster])), thumb, cluster)


def rot_z(angle: float) -> FloatArray:
    """Rotation by ``angle`` [rad] about z, (3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def static_calibration(static: MarkerSet, side: str = "right") -> StaticCalibration:
    """Read the cluster shapes and landmarks of one arm from the static trial.

    Args:
        static: The static calibration recording.
        side: "right" or "left".

    Returns:
        The :class:`StaticCalibration`.

    Raises:
        MarkerMissing: A cluster marker or landmark is absent or never seen (names it
            and the file).
    """
    p = side_prefix(side)
    clusters = {c: _static_mean(static, cluster_names(side, c)) for c in CLUSTERS}
    landmarks = {}
    for name in (*LANDMARK_CLUSTER, *HAND_LANDMARKS):
        landmarks[name] = _static_mean(static, [p + name])[0]
    W = 0.5 * (landmarks["SPR"] + landmarks["SPU"])
    R_sty = hand_axes(W, landmarks["FB"], landmarks["SPR"], landmarks["SPU"], side)
    thumb = None
    if p + THUMB_MARKER in static:
        seen = static.marker(p + THUMB_MARKER)
        seen = seen[np.all(np.isfinite(seen), axis=1)]
        thumb = seen.mean(axis=0) if seen.shape[0] else None
    twist = hand_twist(R_sty, W, thumb, clusters["HAN"], side)
    R = R_sty @ rot_z(np.radians(twist.twist_deg))
    body, R_body = None, None
    if all(n in static for n in BODY_MARKERS):
        body = calibrate_body(static)
        bf = body_frame(static, body, max_missing_fraction=1.0)
        if np.any(bf.valid):
            Um, _, Vt = np.linalg.svd(bf.R_lab_body[bf.valid].mean(axis=0))
            R_body = Um @ np.diag([1.0, 1.0, np.linalg.det(Um @ Vt)]) @ Vt
    return StaticCalibration(side, clusters, landmarks, R, static.source, body, R_body, twist)


@dataclass(frozen=True, eq=False)
class ShoulderCentre:
    """The glenohumeral centre of one participant's arm.

    Attributes:
        method: "score" or "gth_offset" (the fallback).
        c_sho: Centre in the acromion cluster's reference (static lab) coordinates [m], (3,).
        c_uar: Centre in the upper-arm cluster's reference coordinates [m], (3,).
        rms: SCoRE residual [m] (distance between the two carried centres), NaN for the
            fallback.
        condition: Condition number of the SCoRE system (NaN for the fallback).
        n_frames: Frames used by SCoRE.
        note: Why the fallback was used ("" for SCoRE).
    """

    method: str
    c_sho: FloatArray
    c_uar: FloatArray
    rms: float
    condition: float
    n_frames: int
    note: str = ""

    def carry(self, fit_sho: RigidFit, fit_uar: RigidFit) -> FloatArray:
        """World centre in each frame [m], (N, 3): SCoRE midpoint, or GTH offset by UAR."""
        if self.method == "score":
            res = ScoreResult(self.c_sho, self.c_uar, np.zeros(0), self.rms, self.condition,
                              self.n_frames)
            return carry_center(res, fit_sho.T, fit_uar.T)
        return fit_uar.apply(self.c_uar)


def gth_fallback(calib: StaticCalibration, note: str = "") -> ShoulderCentre:
    """The documented fallback centre: static GTH + :data:`GTH_TO_GH_OFFSET` (mirrored for left)."""
    lat, fwd, up = GTH_TO_GH_OFFSET
    if calib.side == "left":
        lat = -lat
    if calib.R_static_body is not None:  # body axes: x forward, y left, z up
        off = calib.R_static_body @ np.array([fwd, -lat, up])
    else:  # the lab axes of the UE-ADL recordings: X right, Y forward, Z up
        off = np.array([lat, fwd, up])
    c = calib.landmarks["GTH"] + off
    return ShoulderCentre("gth_offset", c, c, float("nan"), float("nan"), 0, note)


def fit_shoulder_centre(calib: StaticCalibration, trials: Sequence[MarkerSet],
                        frame_step: int = 2) -> ShoulderCentre:
    """Glenohumeral centre by SCoRE over motion trials, with the GTH-offset fallback.

    Args:
        calib: The static calibration of the arm.
        trials: Motion recordings of that arm (the more shoulder rotation, the better).
        frame_step: Use every ``frame_step``-th frame (SCoRE is insensitive to it).

    Returns:
        The :class:`ShoulderCentre`; ``method`` says whether SCoRE or the fallback was used
        and ``note`` why.

    Raises:
        MarkerMissing: A trial lacks a cluster marker.
    """
    Ta, Tb = [], []
    for m in trials:
        fa = register_cluster(calib.clusters["SHO"], m.markers(cluster_names(calib.side, "SHO")))
        fb = register_cluster(calib.clusters["UAR"], m.markers(cluster_names(calib.side, "UAR")))
        Ta.append(fa.T[::frame_step])
        Tb.append(fb.T[::frame_step])
    if not Ta:
        return gth_fallback(calib, "no motion trials given")
    try:
        res = score_center(np.concatenate(Ta), np.concatenate(Tb))
    except (SolverError, InvalidInputError) as err:
        return gth_fallback(calib, f"SCoRE failed: {err}")
    c_mid = 0.5 * (res.c_a + res.c_b)
    dist = float(np.linalg.norm(c_mid - calib.landmarks["GTH"]))
    if dist > MAX_SCORE_GTH_DISTANCE:
        return gth_fallback(calib, f"SCoRE centre {dist:.3f} m from GTH "
                                   f"(> {MAX_SCORE_GTH_DISTANCE} m): implausible")
    return ShoulderCentre("score", res.c_a, res.c_b, res.rms, res.condition, res.n_frames)


@dataclass(frozen=True, eq=False)
class ArmTrajectory:
    """Joint centres and hand frame of one arm over one recording, lab frame.

    Attributes:
        time: [s], (T,).
        p_shoulder, p_elbow, p_wrist: Glenohumeral, elbow and wrist centres [m], (T, 3).
        R_lab_hand: Hand frame axes (columns) in the lab frame, (T, 3, 3).
        p_chest: Chest marker STRN [m], (T, 3).
        valid: Every quantity above is finite in the frame, (T,).
        cluster_rms: Cluster name -> Kabsch fit residual per frame [m], (T,).
        side: "right" or "left".  source: The recording.
        p_right_acromion, p_left_acromion: Centroids of the RSHO1-4 and LSHO1-4 clusters
            [m], (T, 3) (NaN where a marker is missing), or None when either cluster is
            absent from the file. Not part of ``valid``.
        body: The body frame in every frame (:mod:`exo_ctrl.mocap.body_frame`), or None
            when the static calibration has none. Not part of ``valid``.
        R_lab_upper_arm, R_lab_forearm: Rotations of the upper-arm and forearm clusters from
            the static trial to each frame, (T, 3, 3) (NaN where not fitted), or None.
        epicondyle_line: Medial -> lateral epicondyle, carried by the upper-arm cluster, unit,
            lab, (T, 3), or None.
        styloid_line: Ulnar -> radial styloid, carried by the forearm cluster, unit, lab,
            (T, 3), or None.
        elbow_axis: The functional flexion axis (:mod:`exo_ctrl.mocap.elbow`), pointing
            laterally like the epicondyle line, carried by the upper-arm cluster, unit, lab,
            (T, 3); None until fitted over the participant's trials.
    """

    time: FloatArray
    p_shoulder: FloatArray
    p_elbow: FloatArray
    p_wrist: FloatArray
    R_lab_hand: FloatArray
    p_chest: FloatArray
    valid: npt.NDArray[np.bool_]
    cluster_rms: dict[str, FloatArray] = field(repr=False)
    side: str = "right"
    source: str = ""
    p_right_acromion: FloatArray | None = None
    p_left_acromion: FloatArray | None = None
    body: BodyFrame | None = None
    R_lab_upper_arm: FloatArray | None = None
    R_lab_forearm: FloatArray | None = None
    epicondyle_line: FloatArray | None = None
    styloid_line: FloatArray | None = None
    elbow_axis: FloatArray | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.time.shape[0])

    def frames(self, index: slice | npt.ArrayLike) -> ArmTrajectory:
        """The trajectory restricted to some frames."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                out[f.name] = v[index]
            elif isinstance(v, BodyFrame):
                out[f.name] = v.frames(index)
            elif isinstance(v, dict):
                out[f.name] = {k: x[index] for k, x in v.items()}
        return replace(self, **out)

    def lateral_axis(self) -> FloatArray | None:
        """The elbow's lateral axis per frame, lab, (T, 3): the functional flexion axis when
        fitted, else the epicondyle line (None without either)."""
        return self.elbow_axis if self.elbow_axis is not None else self.epicondyle_line

    def flexion_axis(self) -> FloatArray | None:
        """The lateral axis in the sense of positive flexion (right arm: lateral; left:
        medial), lab, (T, 3), or None."""
        k = self.lateral_axis()
        if k is None:
            return None
        return k if self.side == "right" else -k

    def elbow_flexion(self) -> FloatArray | None:
        """Anatomical elbow flexion [rad], (T,) (:func:`exo_ctrl.mocap.elbow.elbow_flexion`)."""
        from exo_ctrl.mocap.elbow import elbow_flexion

        k = self.flexion_axis()
        return None if k is None else elbow_flexion(self.p_shoulder, self.p_elbow, self.p_wrist,
                                                    k)

    def segment_elbow_flexion(self) -> FloatArray | None:
        """Elbow flexion [rad] from the forearm cluster's rotation relative to the upper arm's,
        0 in the static posture, (T,) (:func:`exo_ctrl.mocap.elbow.segment_flexion`), or None
        without the cluster rotations or a flexion axis."""
        from exo_ctrl.mocap.elbow import segment_flexion

        k = self.flexion_axis()
        if k is None or self.R_lab_upper_arm is None or self.R_lab_forearm is None:
            return None
        k_static = np.einsum("nji,nj->ni", self.R_lab_upper_arm, k)
        return segment_flexion(self.R_lab_upper_arm, self.R_lab_forearm,
                               np.where(np.isfinite(k_static), k_static, 0.0))

    def forearm_rotation(self) -> FloatArray | None:
        """Forearm pronation [rad] from the forearm cluster relative to the upper arm, (T,)
        (:func:`exo_ctrl.mocap.elbow.forearm_rotation`; 0 palm forward, + pronation)."""
        from exo_ctrl.mocap.elbow import forearm_rotation

        k = self.lateral_axis()
        if k is None or self.styloid_line is None:
            return None
        return forearm_rotation(self.p_elbow, self.p_wrist, self.styloid_line, k, self.side)


def reconstruct_arm(trial: MarkerSet, calib: StaticCalibration,
                    shoulder: ShoulderCentre) -> ArmTrajectory:
    """Joint centres and hand frame of one arm in every frame of a motion trial.

    Args:
        trial: The motion recording (gap-filled or not: frames where a cluster has fewer
            than three markers get NaN and ``valid`` False).
        calib: The arm's static calibration.
        shoulder: The arm's glenohumeral centre.

    Returns:
        The :class:`ArmTrajectory` in the lab frame.

    Raises:
        MarkerMissing: A cluster marker or the chest marker is absent from the file.
        BodyFrameMissing: The calibration has a body frame but the trial's body-frame
            markers are absent or missing in too many frames.
    """
    side = calib.side
    needed = [n for c in CLUSTERS for n in cluster_names(side, c)] + [CHEST_MARKER]
    missing = [n for n in needed if n not in trial]
    if missing:
        raise MarkerMissing(missing, trial.source or None, trial.names)
    fits = {c: register_cluster(calib.clusters[c], trial.markers(cluster_names(side, c)))
            for c in CLUSTERS}
    S = shoulder.carry(fits["SHO"], fits["UAR"])
    E = fits["UAR"].apply(calib.p_static_elbow)
    W = fits["LAR"].apply(calib.p_static_wrist)
    R_hand = np.einsum("nij,jk->nik", fits["HAN"].R, calib.R_static_hand)
    chest = np.array(trial.marker(CHEST_MARKER))
    valid = (np.all(np.isfinite(S), axis=1) & np.all(np.isfinite(E), axis=1)
             & np.all(np.isfinite(W), axis=1) & np.all(np.isfinite(R_hand), axis=(1, 2))
             & np.all(np.isfinite(chest), axis=1))
    acromion = []
    for sd in SIDES:
        names = cluster_names(sd, "SHO")
        acromion.append(trial.markers(names).mean(axis=1) if all(n in trial for n in names)
                        else None)
    if any(a is None for a in acromion):
        acromion = [None, None]
    body = None if calib.body is None else body_frame(trial, calib.body)
    lm = calib.landmarks
    epi = _unit(np.einsum("nij,j->ni", fits["UAR"].R, lm["LEP"] - lm["MEP"]))
    sty = _unit(np.einsum("nij,j->ni", fits["LAR"].R, calib.styloid_line))
    return ArmTrajectory(np.array(trial.time), S, E, W, R_hand, chest, valid,
                         {c: f.rms for c, f in fits.items()}, side, trial.source,
                         acromion[0], acromion[1], body, fits["UAR"].R, fits["LAR"].R, epi, sty)


@dataclass(frozen=True)
class SegmentLengths:
    """Per-participant upper-arm and forearm lengths with their spread over frames.

    Attributes:
        upper_arm_length: U, median of |E - S| over valid frames [m].
        forearm_length: L, median of |W - E| [m].
        upper_arm_std, forearm_std: Standard deviation over frames [m].
        upper_arm_iqr, forearm_iqr: Interquartile range over frames [m].
        n_frames: Valid frames used.
    """

    upper_arm_length: float
    forearm_length: float
    upper_arm_std: float
    forearm_std: float
    upper_arm_iqr: float
    forearm_iqr: float
    n_frames: int


#: Accepted median upper-arm length U [m] (adults: about 0.25-0.38 m).
UPPER_ARM_RANGE = (0.15, 0.45)
#: Accepted median forearm length L [m] (adults: about 0.22-0.32 m).
FOREARM_RANGE = (0.15, 0.40)


def segment_lengths(trajectories: Sequence[ArmTrajectory]) -> SegmentLengths:
    """U and L of one participant's arm from its reconstructed trials.

    The medians must be human (:data:`UPPER_ARM_RANGE`, :data:`FOREARM_RANGE`): a 272 m
    forearm means millimetre values under a units row that says "m".

    Raises:
        InvalidInputError: No valid frame in the trajectories.
        DataFormatError: A median length outside its human range; names the files.
    """
    u, ell = [], []
    for tr in trajectories:
        v = tr.valid
        u.append(np.linalg.norm(tr.p_elbow[v] - tr.p_shoulder[v], axis=1))
        ell.append(np.linalg.norm(tr.p_wrist[v] - tr.p_elbow[v], axis=1))
    uu = np.concatenate(u) if u else np.zeros(0)
    ll = np.concatenate(ell) if ell else np.zeros(0)
    if uu.size == 0:
        raise InvalidInputError("no valid frame to measure the segment lengths from",
                                name="trajectories")

    def iqr(x: FloatArray) -> float:
        q1, q3 = np.percentile(x, [25, 75])
        return float(q3 - q1)

    U, L = float(np.median(uu)), float(np.median(ll))
    for what, x, (lo, hi), ends in (("upper arm", U, UPPER_ARM_RANGE, "shoulder-elbow"),
                                     ("forearm", L, FOREARM_RANGE, "elbow-wrist")):
        if not lo <= x <= hi:
            files = sorted({tr.source for tr in trajectories if tr.source}) or ["(in memory)"]
            raise DataFormatError(
                f"{', '.join(files)}: the {what} ({ends} centres from the markers) is "
                f"{x:.4g} m, outside the human range {lo}-{hi} m: the file's length unit "
                "(units row or POINT:UNITS) contradicts its values, or the markers are "
                "mislabelled", file=files[0])
    return SegmentLengths(U, L, float(np.std(uu)), float(np.std(ll)), iqr(uu), iqr(ll),
                          int(uu.size))
