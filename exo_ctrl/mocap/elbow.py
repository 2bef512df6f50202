"""Functional elbow: the flexion axis from the upper-arm and forearm clusters; anatomical angles.

The arm model's elbow is a hinge normal to its upper arm and forearm, so its
axis is the normal of the arm plane S-E-W. That plane is defined by the
markers only when the elbow is flexed: near extension the elbow centre's
offset from the shoulder-wrist line is the carrying angle plus skin motion,
and the plane (the measured swivel, humeral rotation) is noise. The flexion
axis is therefore fitted once per arm, in the upper-arm cluster, over the
participant's well-flexed frames (:func:`fit_flexion_axis`), carried into every
frame by the upper-arm cluster, and checked against the static trial's
epicondyle line. It then defines the elbow plane in every frame, straight or
not.

Anatomical angles (no joint model involved, from joint centres and landmarks
carried by their clusters):

- elbow flexion: the angle between the humerus (S -> E) and the forearm (E -> W)
  in the plane normal to the flexion axis, 0 when they are in line, positive in
  flexion; the carrying angle (the forearm out of that plane) is not in it;
- forearm rotation: the angle about the forearm's long axis (E -> W) from the
  flexion axis (lateral) to the styloid line (ulnar -> radial styloid), both made
  normal to the long axis: 0 with the palm forward (the anatomical position: the
  styloid line parallel to the epicondyle line), positive in pronation (about
  W -> E for the right arm, E -> W for the left), 90 deg with the thumb forward;
  the same zero and sign as the UL-EXO7's joint 5;
- carrying angle: 90 deg minus the angle between the flexion axis and the
  forearm's long axis, median over the frames with the elbow within 30 deg of
  extension.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Frames with an elbow flexion below this [rad] have no well-defined plane S-E-W (the
#: measured elbow is within about 2 cm of the shoulder-wrist line and its offset from it
#: is the carrying angle and skin motion): flagged "straight" and not scored for
#: quantities that need that plane (the measured swivel).
STRAIGHT_ELBOW = np.radians(15.0)
#: Fewest frames for the axis fit.
MIN_FRAMES = 50
#: Frames used for the axis fit have the elbow flexed at least this much [rad].
MIN_FIT_FLEXION = np.radians(45.0)


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class ElbowAxis:
    """The functional flexion axis of one arm (:func:`fit_flexion_axis`).

    Attributes:
        axis: Unit axis in the upper-arm cluster's static coordinates, (3,), pointing
            laterally (like the epicondyle line).
        rms_deg: RMS angle of the per-frame arm-plane normals about it [deg] (the residual:
            0 for a rigid hinge normal to both segments).
        n_frames: Frames used.
        epicondyle_angle_deg: Angle between the axis and the static epicondyle line [deg].
    """

    axis: tuple[float, float, float]
    rms_deg: float
    n_frames: int
    epicondyle_angle_deg: float


def fit_flexion_axis(R_upper: npt.ArrayLike, p_shoulder: npt.ArrayLike,
                     p_elbow: npt.ArrayLike, p_wrist: npt.ArrayLike,
                     k_init: npt.ArrayLike, *, min_flexion: float = MIN_FIT_FLEXION,
                     ) -> ElbowAxis:
    """The functional flexion axis: the mean normal of the arm plane in the upper arm.

    In every frame with the elbow well flexed (angle S-E-W at least ``min_flexion`` from
    straight) the arm plane's normal m = unit((E - S) x (W - E)) (the direction of
    positive flexion) is taken into the upper-arm cluster's static coordinates,
    R_upper(t)^T m; the axis is their normalised mean (a least-squares direction), its
    residual the RMS angle of the per-frame normals about it. Shoulder and elbow centres
    are fixed in the upper arm and the wrist centre is carried by the forearm cluster,
    so this is the axis about which the forearm turns in the humerus, as the arm model's
    elbow axis (normal to its upper arm and forearm) is.

    Args:
        R_upper: Upper-arm cluster rotations (static -> frame), (N, 3, 3); NaN frames skipped.
        p_shoulder, p_elbow, p_wrist: Joint centres [m], same frame, (N, 3).
        k_init: A direction on the lateral side, to give the result its sense (the static
            epicondyle line, medial -> lateral), (3,); also the anatomical check.
        min_flexion: Smallest flexion [rad] of a frame used.

    Returns:
        The :class:`ElbowAxis` (axis pointing like ``k_init``).

    Raises:
        InvalidInputError: Shapes differ, or fewer than :data:`MIN_FRAMES` usable frames.
    """
    Ru = np.asarray(R_upper, dtype=np.float64)
    S, E, W = (np.asarray(x, dtype=np.float64) for x in (p_shoulder, p_elbow, p_wrist))
    if Ru.ndim != 3 or Ru.shape[1:] != (3, 3) or not (S.shape == E.shape == W.shape
                                                       == (Ru.shape[0], 3)):
        raise InvalidInputError(f"R_upper must be (N, 3, 3) and the centres (N, 3), got "
                                f"{Ru.shape}, {S.shape}, {E.shape}, {W.shape}", name="R_upper")
    a, b = E - S, W - E
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        m = _unit(np.cross(a, b))
    use = (np.all(np.isfinite(Ru), axis=(1, 2)) & np.isfinite(cos) & (cos < np.cos(min_flexion))
           & np.all(np.isfinite(m), axis=1))
    if np.count_nonzero(use) < MIN_FRAMES:
        raise InvalidInputError(f"the flexion axis needs at least {MIN_FRAMES} frames with the "
                                f"elbow flexed {np.degrees(min_flexion):.0f} deg or more, got "
                                f"{np.count_nonzero(use)}", name="p_elbow")
    g = np.einsum("nji,nj->ni", Ru[use], m[use])  # in the upper arm's static coordinates
    k = _unit(g.mean(axis=0))
    k0 = _unit(np.asarray(k_init, dtype=np.float64))
    ang = np.arccos(np.clip(g @ k, -1.0, 1.0))
    sense = 1.0 if k @ k0 >= 0 else -1.0
    return ElbowAxis(tuple(float(v) for v in sense * k), float(np.degrees(np.sqrt(np.mean(
        ang ** 2)))), int(np.count_nonzero(use)), float(np.degrees(np.arccos(min(1.0, abs(
            float(k @ k0)))))))


@dataclass(frozen=True)
class HingeCone:
    """The elbow as a hinge with a carrying angle, from the forearm's cone (:func:`fit_hinge_cone`).

    Attributes:
        axis: Unit hinge axis in the upper-arm cluster's static coordinates, (3,), pointing
            laterally.
        carrying_angle_deg: The forearm's constant angle out of the plane normal to the axis
            [deg], positive laterally (valgus).
        rms_deg: RMS of the forearm's angle to that plane about its mean [deg] (0 for a rigid
            hinge).
        n_frames: Frames used.
        conditioning: Ratio of the smallest to the middle spread of the forearm directions
            (small: a well-defined cone; near 1: the forearm hardly moved).
    """

    axis: tuple[float, float, float]
    carrying_angle_deg: float
    rms_deg: float
    n_frames: int
    conditioning: float


def fit_hinge_cone(R_upper: npt.ArrayLike, p_elbow: npt.ArrayLike, p_wrist: npt.ArrayLike,
                   k_init: npt.ArrayLike) -> HingeCone:
    """The hinge axis about which the forearm sweeps a cone, and its carrying angle.

    A hinge keeps the angle between its axis and the forearm constant: the forearm
    direction f = unit(W - E) in the upper-arm cluster's static coordinates stays on a
    circle of the unit sphere whose plane is normal to the axis. The axis is the normal of
    the least-squares plane of those points (the eigenvector of the smallest eigenvalue of
    their covariance), the carrying angle asin(mean f . k). Unlike the mean arm-plane normal
    (:func:`fit_flexion_axis`, normal to the forearm in every frame by construction, so its
    carrying angle is about 0), this axis keeps the carrying angle.

    Args:
        R_upper: Upper-arm cluster rotations (static -> frame), (N, 3, 3); NaN frames skipped.
        p_elbow, p_wrist: Elbow and wrist centres [m], same frame, (N, 3).
        k_init: A lateral direction (the static epicondyle line), to give the axis its sense.

    Raises:
        InvalidInputError: Shapes differ, or fewer than :data:`MIN_FRAMES` usable frames.
    """
    Ru = np.asarray(R_upper, dtype=np.float64)
    E, W = (np.asarray(x, dtype=np.float64) for x in (p_elbow, p_wrist))
    if Ru.ndim != 3 or Ru.shape[1:] != (3, 3) or not E.shape == W.shape == (Ru.shape[0], 3):
        raise InvalidInputError(f"R_upper must be (N, 3, 3) and the centres (N, 3), got "
                                f"{Ru.shape}, {E.shape}, {W.shape}", name="R_upper")
    use = (np.all(np.isfinite(Ru), axis=(1, 2)) & np.all(np.isfinite(E), axis=1)
           & np.all(np.isfinite(W), axis=1))
    if np.count_nonzero(use) < MIN_FRAMES:
        raise InvalidInputError(f"the hinge cone needs at least {MIN_FRAMES} frames, got "
                                f"{np.count_nonzero(use)}", name="p_elbow")
    f = _unit(np.einsum("nji,nj->ni", Ru[use], W[use] - E[use]))
    ev, V = np.linalg.eigh(np.cov(f.T))
    k = V[:, 0]
    if k @ np.asarray(k_init, dtype=np.float64) < 0.0:
        k = -k
    a = np.arcsin(np.clip(f @ k, -1.0, 1.0))
    return HingeCone(tuple(float(v) for v in k), float(np.degrees(a.mean())),
                     float(np.degrees(a.std())), int(f.shape[0]),
                     float(np.sqrt(max(ev[0], 0.0) / ev[1])))


def _normal_part(v: FloatArray, k: FloatArray) -> FloatArray:
    return v - np.einsum("ij,ij->i", v, k)[:, None] * k


def elbow_flexion(p_shoulder: FloatArray, p_elbow: FloatArray, p_wrist: FloatArray,
                  k_flexion: FloatArray) -> FloatArray:
    """Elbow flexion [rad] in the plane normal to the flexion axis, (N,).

    Args:
        p_shoulder, p_elbow, p_wrist: Joint centres [m], any common frame, (N, 3).
        k_flexion: Unit flexion axis in that frame, (N, 3), in the sense of positive flexion.

    Returns:
        atan2(k . (u x f), u . f) with u the humerus direction S -> E and f the forearm
        E -> W, both made normal to k: 0 in line, positive in flexion (NaN where an input
        is NaN).
    """
    k = _unit(np.asarray(k_flexion, dtype=np.float64))
    u = _normal_part(np.asarray(p_elbow) - np.asarray(p_shoulder), k)
    f = _normal_part(np.asarray(p_wrist) - np.asarray(p_elbow), k)
    return np.arctan2(np.einsum("ij,ij->i", k, np.cross(u, f)), np.einsum("ij,ij->i", u, f))


def segment_flexion(R_upper: FloatArray, R_forearm: FloatArray, k_flexion: FloatArray,
                    ) -> FloatArray:
    """Elbow flexion [rad] as the forearm cluster's rotation relative to the upper arm's, (N,).

    The clusters' rotations are from the static trial to each frame, so the relative
    rotation R = R_upper^T R_forearm (in the upper arm's static coordinates) is the identity
    in the static posture; the flexion is its twist about the flexion axis (swing-twist
    decomposition: 2 atan2(q_v . k, q_w) of its quaternion), 0 in the static posture. This
    is the convention of the UE-ADL authors' elbow angle (segment frames, zero at the static
    trial), whereas :func:`elbow_flexion` takes the joint centres' vectors from a straight
    arm.

    Args:
        R_upper, R_forearm: Cluster rotations (static -> frame), (N, 3, 3).
        k_flexion: The flexion axis in the sense of positive flexion, in the upper-arm
            cluster's static coordinates, unit, (3,) or (N, 3).

    Returns:
        The twist angle in (-pi, pi] (NaN where a rotation is NaN).

    Raises:
        InvalidInputError: The rotations are not both (N, 3, 3), or the axis not (3,) / (N, 3).
    """
    from scipy.spatial.transform import Rotation

    Ru = np.asarray(R_upper, dtype=np.float64)
    Rf = np.asarray(R_forearm, dtype=np.float64)
    kk = np.asarray(k_flexion, dtype=np.float64)
    if (Ru.ndim != 3 or Ru.shape[1:] != (3, 3) or Rf.shape != Ru.shape
            or kk.shape not in ((3,), (Ru.shape[0], 3))):
        raise InvalidInputError(f"R_upper and R_forearm must be (N, 3, 3) and k_flexion (3,) or "
                                f"(N, 3), got {Ru.shape}, {Rf.shape}, {kk.shape}",
                                name="R_forearm")
    k = np.broadcast_to(kk, (Ru.shape[0], 3))
    R = np.einsum("nji,njk->nik", Ru, Rf)
    ok = np.all(np.isfinite(R), axis=(1, 2))
    out = np.full(Ru.shape[0], np.nan)
    if np.any(ok):
        q = Rotation.from_matrix(R[ok]).as_quat()  # x, y, z, w
        t = 2.0 * np.arctan2(np.einsum("ij,ij->i", q[:, :3], k[ok]), q[:, 3])
        out[ok] = (t + np.pi) % (2.0 * np.pi) - np.pi
    return out


def forearm_rotation(p_elbow: FloatArray, p_wrist: FloatArray, styloid_line: FloatArray,
                     lateral: FloatArray, side: str = "right") -> FloatArray:
    """Forearm pronation [rad] from the styloid line relative to the elbow's lateral axis, (N,).

    Args:
        p_elbow, p_wrist: Elbow and wrist centres [m], any common frame, (N, 3).
        styloid_line: Ulnar -> radial styloid direction (carried by the forearm cluster), (N, 3).
        lateral: The lateral direction of the humerus (the flexion axis or the epicondyle line
            pointing laterally, carried by the upper-arm cluster), (N, 3).
        side: "right" or "left".

    Returns:
        0 with the palm forward (styloid line along the lateral axis), positive in
        pronation, in (-pi, pi].
    """
    a = _unit(np.asarray(p_elbow) - np.asarray(p_wrist))  # proximal forearm axis
    if side == "left":
        a = -a
    r = _unit(_normal_part(np.asarray(lateral, dtype=np.float64), a))
    s = _unit(_normal_part(np.asarray(styloid_line, dtype=np.float64), a))
    return np.arctan2(np.einsum("ij,ij->i", a, np.cross(r, s)), np.einsum("ij,ij->i", r, s))


def carrying_angle(p_elbow: FloatArray, p_wrist: FloatArray, k_lateral: FloatArray,
                   flexion: FloatArray, near_extension: float = np.radians(30.0)) -> float:
    """Carrying angle [rad]: median of 90 deg - angle(lateral axis, forearm E -> W) near extension.

    Positive when the forearm points away from the body (laterally) as the elbow
    straightens (the usual valgus carrying angle).

    Args:
        p_elbow, p_wrist: Elbow and wrist centres [m], (N, 3).
        k_lateral: The elbow's lateral axis (flexion axis pointing laterally), (N, 3).
        flexion: Elbow flexion [rad] (:func:`elbow_flexion`), (N,).
        near_extension: Frames with flexion below this [rad] are used.

    Raises:
        InvalidInputError: No frame within ``near_extension`` of full extension.
    """
    f = _unit(np.asarray(p_wrist) - np.asarray(p_elbow))
    k = _unit(np.asarray(k_lateral, dtype=np.float64))
    sel = np.isfinite(flexion) & (np.abs(flexion) < near_extension)
    if not np.any(sel):
        raise InvalidInputError("no frame near elbow extension to measure the carrying angle",
                                name="flexion")
    return float(np.median(np.arcsin(np.clip(np.einsum("ij,ij->i", f[sel], k[sel]), -1, 1))))
