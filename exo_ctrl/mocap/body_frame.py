"""The body (thorax) frame of a participant from the sternum and both acromion clusters, per frame.

Everything about a person (joint centres, hand pose, head target, joint angles)
is expressed in this frame, so that the results do not depend on how the
person faces in the lab. Only the lab's vertical (gravity) is used, and only in
the static trial; any rotation of a recording about the vertical, and any shift,
leaves every body-frame quantity unchanged.

Construction, in the spirit of the ISB recommendation for the thorax (Wu et al.,
J Biomech 2005: origin at the incisura jugularis IJ, Y up along the trunk, Z to
the right, X forward), with the markers this marker set has (no C7, T8 or
xiphoid): ``STRN`` (sternum, the paper's chest marker Pch) and the centroids of
the right and left acromion clusters ``RSHO1-4`` and ``LSHO1-4`` (each cluster
registered to its static shape, so that three of four markers suffice):

- origin O = STRN;
- y (to the person's left) = unit(A_left - A_right), the acromion line (ISB -Z);
- marker-triangle up z_m = the part of (A_mid - STRN) normal to y, unit (A_mid the
  midpoint of the acromia: up and back from the sternum);
- z (up along the trunk, ISB Y) = z_m turned about y by a constant tilt ``beta``,
  measured in the static trial so that there z is the lab's vertical (the person
  stands or sits upright in the static trial): the sternum sits in front of the
  acromion line, so z_m leans back by beta (15-40 deg on the UE-ADL participants);
- x (forward, ISB X) = y x z.

Axes follow the project's world convention (x forward, y left, z up), so the
arm model's world frame is the body frame moved to the shoulder centre. The
acromion markers ride on the scapula: shrugging or protracting a shoulder tilts
the frame by a few degrees; this is the price of having no thoracic marker
besides the sternum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.exceptions import BodyFrameMissing, InvalidInputError
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.rigid import register_cluster

FloatArray = npt.NDArray[np.float64]

STERNUM = "STRN"
RIGHT_ACROMION = tuple(f"RSHO{i}" for i in range(1, 5))
LEFT_ACROMION = tuple(f"LSHO{i}" for i in range(1, 5))
#: Every marker the body frame is built from.
BODY_MARKERS = (STERNUM, *RIGHT_ACROMION, *LEFT_ACROMION)
#: Lab up direction of the UE-ADL recordings (lab Z up; the opposite of gravity).
LAB_UP = (0.0, 0.0, 1.0)
#: Largest fraction of a recording's frames that may lack the body frame (after gap filling);
#: beyond it :func:`body_frame` raises :class:`BodyFrameMissing`.
MAX_MISSING_FRACTION = 0.2
#: Shortest |A_left - A_right| [m] accepted as a defined acromion line (a shoulder breadth is
#: 0.3-0.4 m).
_MIN_BREADTH = 0.05


@dataclass(frozen=True, eq=False)
class BodyCalibration:
    """What the static trial fixes about a participant's body frame.

    Attributes:
        right_acromion, left_acromion: Static shapes of the RSHO1-4 and LSHO1-4 clusters
            [m], (4, 3) (lab frame of the static trial; only their shape matters).
        tilt: beta [rad]: the rotation about the acromion line from the marker triangle's up
            z_m to the trunk's up z (positive: z forward of z_m).
        source: The static file.
    """

    right_acromion: FloatArray
    left_acromion: FloatArray
    tilt: float
    source: str = ""


def _triangle_axes(p_sternum: FloatArray, a_right: FloatArray, a_left: FloatArray,
                   ) -> tuple[FloatArray, FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """Marker-triangle axes x_m, y, z_m (N, 3) and where they are defined (N,)."""
    lat = a_left - a_right
    breadth = np.linalg.norm(lat, axis=1)
    ok = np.isfinite(breadth) & (breadth > _MIN_BREADTH) & np.all(np.isfinite(p_sternum), axis=1)
    y = lat / np.where(ok, breadth, 1.0)[:, None]
    t = 0.5 * (a_left + a_right) - p_sternum
    zt = t - np.einsum("ij,ij->i", t, y)[:, None] * y
    nz = np.linalg.norm(zt, axis=1)
    ok &= np.isfinite(nz) & (nz > 1e-3)
    z = zt / np.where(ok, nz, 1.0)[:, None]
    x = np.cross(y, z)
    return x, y, z, ok


def _acromion_centroids(markers: MarkerSet, calib: BodyCalibration,
                        ) -> tuple[FloatArray, FloatArray]:
    out = []
    for names, ref in ((RIGHT_ACROMION, calib.right_acromion),
                       (LEFT_ACROMION, calib.left_acromion)):
        fit = register_cluster(ref, markers.markers(names))
        out.append(fit.apply(ref.mean(axis=0)))
    return out[0], out[1]


def _require(markers: MarkerSet) -> None:
    missing = [n for n in BODY_MARKERS if n not in markers]
    if missing:
        raise BodyFrameMissing(missing, markers.source or None, 1.0, 0.0, markers.names)


def calibrate_body(static: MarkerSet, up: npt.ArrayLike = LAB_UP) -> BodyCalibration:
    """The acromion-cluster shapes and the trunk tilt beta from the static trial.

    Args:
        static: The static calibration recording (person upright).
        up: The lab's up direction (opposite to gravity), (3,).

    Returns:
        The :class:`BodyCalibration`.

    Raises:
        BodyFrameMissing: A body-frame marker is absent or never seen in the static trial.
    """
    _require(static)
    up_v = _validate.unit_vector(up, "up")
    with np.errstate(invalid="ignore"):
        shapes = [np.nanmean(static.markers(n), axis=0) for n in (RIGHT_ACROMION, LEFT_ACROMION)]
        strn = np.nanmean(static.marker(STERNUM), axis=0)
    never = [n for n, p in zip((*RIGHT_ACROMION, *LEFT_ACROMION),
                               np.concatenate(shapes), strict=True) if not np.all(np.isfinite(p))]
    if not np.all(np.isfinite(strn)):
        never.insert(0, STERNUM)
    if never:
        raise BodyFrameMissing(never, static.source or None, 1.0, 0.0, static.names)
    x, y, z, ok = _triangle_axes(strn[None], shapes[0].mean(axis=0)[None],
                                 shapes[1].mean(axis=0)[None])
    if not ok[0]:
        raise InvalidInputError("static trial: the acromion clusters coincide or the sternum "
                                "lies on their line; no body frame", name="static")
    tilt = float(np.arctan2(up_v @ x[0], up_v @ z[0]))
    return BodyCalibration(shapes[0], shapes[1], tilt, static.source)


@dataclass(frozen=True, eq=False)
class BodyFrame:
    """The body frame in every frame of a recording.

    Attributes:
        p_lab_origin: Origin (STRN) in the lab [m], (N, 3) (NaN where not ``valid``).
        R_lab_body: Axes x forward, y left, z up (columns) in the lab, (N, 3, 3).
        valid: The frame is defined (STRN and >= 3 markers of each acromion cluster), (N,).
        p_lab_right_acromion, p_lab_left_acromion: Acromion-cluster centroids [m], (N, 3).
        tilt: The calibration's beta [rad].
    """

    p_lab_origin: FloatArray
    R_lab_body: FloatArray
    valid: npt.NDArray[np.bool_]
    p_lab_right_acromion: FloatArray
    p_lab_left_acromion: FloatArray
    tilt: float

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return int(self.valid.shape[0])

    def frames(self, index: slice | npt.ArrayLike) -> BodyFrame:
        """The body frame restricted to some frames."""
        return BodyFrame(self.p_lab_origin[index], self.R_lab_body[index], self.valid[index],
                         self.p_lab_right_acromion[index], self.p_lab_left_acromion[index],
                         self.tilt)

    def to_body(self, p_lab: npt.ArrayLike) -> FloatArray:
        """Lab points (N, 3) [m] in the body frame: R_lab_body^T (p - O), (N, 3)."""
        p = np.asarray(p_lab, dtype=np.float64)
        return np.einsum("nji,nj->ni", self.R_lab_body, p - self.p_lab_origin)

    def gravity(self, up: npt.ArrayLike = LAB_UP) -> FloatArray:
        """World down expressed in the body frame, unit, (N, 3) (NaN where not ``valid``)."""
        down = -_validate.unit_vector(up, "up")
        return np.einsum("nji,j->ni", self.R_lab_body, down)

    def forward_lab(self) -> FloatArray:
        """The median forward axis (x) in the lab over the valid frames, unit, (3,).

        Raises:
            InvalidInputError: No valid frame.
        """
        return median_direction(self.R_lab_body[self.valid][:, :, 0])


def median_direction(directions: npt.ArrayLike, iterations: int = 50) -> FloatArray:
    """Geometric median of unit vectors (Weiszfeld), normalised: a robust mean direction.

    Unlike a per-coordinate median it turns with the data (median of R d_i = R median).

    Args:
        directions: Unit vectors, (N, 3), N >= 1.
        iterations: Weiszfeld steps from the normalised mean.

    Returns:
        Unit vector (3,).

    Raises:
        InvalidInputError: No direction given, or they cancel out.
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    d = d[np.all(np.isfinite(d), axis=1)]
    if d.shape[0] == 0:
        raise InvalidInputError("no direction to take the median of", name="directions")
    m = d.mean(axis=0)
    for _ in range(iterations):
        w = 1.0 / np.maximum(np.linalg.norm(d - m, axis=1), 1e-12)
        m = (w[:, None] * d).sum(axis=0) / w.sum()
    n = np.linalg.norm(m)
    if n < 1e-9:
        raise InvalidInputError("the directions cancel out: no median direction",
                                name="directions")
    return m / n


def body_frame(markers: MarkerSet, calib: BodyCalibration,
               max_missing_fraction: float = MAX_MISSING_FRACTION) -> BodyFrame:
    """Build the body frame in every frame of a (gap-filled) recording.

    Args:
        markers: The recording (lab frame).
        calib: From :func:`calibrate_body` on the participant's static trial.
        max_missing_fraction: Largest fraction of frames allowed without a body frame.

    Returns:
        The :class:`BodyFrame`; frames where it is undefined carry NaN and ``valid`` False.

    Raises:
        BodyFrameMissing: A body-frame marker is absent from the file, or the frame is
            undefined in more than ``max_missing_fraction`` of the frames (names the markers
            missing in those frames).
    """
    _require(markers)
    strn = np.asarray(markers.marker(STERNUM))
    a_r, a_l = _acromion_centroids(markers, calib)
    xm, y, zm, ok = _triangle_axes(strn, a_r, a_l)
    c, s = np.cos(calib.tilt), np.sin(calib.tilt)
    z = c * zm + s * xm
    x = c * xm - s * zm
    R = np.stack([x, y, z], axis=2)
    N = strn.shape[0]
    missing_frac = float(np.count_nonzero(~ok)) / max(N, 1)
    if N == 0 or missing_frac > max_missing_fraction:
        bad = ~ok
        seen = np.all(np.isfinite(markers.markers(list(BODY_MARKERS))), axis=2)  # (N, M)
        names = [n for j, n in enumerate(BODY_MARKERS) if np.any(~seen[bad, j])] or list(
            BODY_MARKERS)
        raise BodyFrameMissing(names, markers.source or None, missing_frac if N else 1.0,
                               max_missing_fraction, markers.names)
    R[~ok] = np.nan
    origin = np.where(ok[:, None], strn, np.nan)
    return BodyFrame(origin, R, ok, a_r, a_l, float(calib.tilt))
