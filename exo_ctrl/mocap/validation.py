"""Our joint angles against the UE-ADL authors' processed angles (``<trial>angles.csv``).

The authors' files have one row per frame and no time column: they are filtered
(10 Hz Butterworth) and trimmed to movement onset and offset (3 % of peak
finger velocity). Their first column is that finger velocity, so the files are
aligned in time by the lag that maximises the correlation between it and our
fingertip speed (marker ``<side>FTP``, gap-interpolated, filtered the same way):
nothing of the compared angles enters the alignment. Our angles are filtered
the same way before comparing.

Mapped angles (ours <- theirs, degrees):

- ``elbow_flexion``: :meth:`ArmTrajectory.elbow_flexion` <- column 7 (elbow
  flexion-extension), same sign;
- ``elbow_flexion_segments``: :meth:`ArmTrajectory.segment_elbow_flexion` (the forearm
  cluster's rotation relative to the upper arm's about the flexion axis, 0 in the static
  posture) <- column 7: the authors' convention;
- ``forearm_pronation``: :meth:`ArmTrajectory.forearm_rotation` <- minus column 8
  (their forearm pronation-supination is positive in supination and zero with the
  thumb forward; ours is positive in pronation and zero with the palm forward, so
  a constant near 90 deg is expected);
- ``shoulder_elevation``: the angle between the humerus (S -> E) and the trunk's
  down axis (-z of the body frame) <- minus column 5 (their shoulder
  flexion-extension: the elevation of an ISB Y-X-Y decomposition, negative up).

Per angle: Pearson r, the RMS of the difference after removing its mean, and that
mean (the constant offset, ours - theirs).

Why the elbow offset differs between people (theirs), and why their angle grows 6-14 %
faster: the authors' elbow flexion is the rotation of the forearm segment relative to
the upper arm's, from the static trial's posture. ``elbow_flexion_segments`` computes it
so from the two clusters: on the eight right arms r 0.995-0.9995, slope 0.99-1.06,
offset -2.8..+1.4 deg (one offset for everyone within 4.2 deg), against the joint-centre
angle's slope 1.06-1.14 (the forearm cluster moves relative to the upper arm's by more
than a rotation about the elbow centre, so the vector E -> W turns less than the
cluster). For the joint-centre angle: they measure from the static trial's posture,
not from a straight elbow. Regressing
theirs on ours over a participant's trials, theirs = slope * ours + b, their
angle at our flexion of the static trial is -5..+3 deg (ADL001-ADL008), while
that static flexion itself is 17-35 deg and accounts for the offsets of 10-31
deg; the slope is about 1.1 (their angle grows 10-14 % faster than ours, as a
flexion taken about another axis or from segment axes other than S-E and E-W
would), so the mean offset also depends on the range of each task.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import DataFormatError, InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Column of each of the authors' angles in ``...angles.csv`` and the sign that maps it to ours.
AUTHOR_COLUMNS = {"elbow_flexion": (7, 1.0), "forearm_pronation": (8, -1.0),
                  "shoulder_elevation": (5, 1.0), "elbow_flexion_segments": (7, 1.0)}
FINGER_VELOCITY_COLUMN = 0
#: The authors' low-pass filter (Butterworth, zero phase) [Hz].
FILTER_HZ = 10.0
#: A trial whose finger speeds correlate below this at the best lag is not aligned (left out
#: of the comparison and listed): e.g. ADL004CR1 (0.21).
MIN_SPEED_R = 0.9


def authors_angles_path(trial_path: str | Path) -> Path:
    """``ADL001FR1.csv`` -> ``ADL001FR1angles.csv`` beside it."""
    p = Path(trial_path)
    return p.with_name(p.stem + "angles.csv")


def read_authors_angles(path: str | Path) -> FloatArray:
    """The authors' angle table (T, 11) [deg and their velocity unit].

    Raises:
        DataFormatError: Missing or malformed file.
    """
    path = Path(path)
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as err:
        raise DataFormatError(f"cannot read the authors' angles {path}: {err}",
                              file=str(path)) from err
    if data.shape[1] < 9 or data.shape[0] < 10:
        raise DataFormatError(f"{path}: expected >= 10 rows of 11 columns, got {data.shape}",
                              file=str(path))
    return data


def lowpass(x: npt.ArrayLike, rate: float, cutoff: float = FILTER_HZ) -> FloatArray:
    """Zero-phase 4th-order Butterworth low-pass along axis 0, NaN gaps interpolated first."""
    from scipy.signal import butter, filtfilt

    y = np.array(x, dtype=np.float64)
    flat = y.reshape(y.shape[0], -1)
    t = np.arange(flat.shape[0])
    for j in range(flat.shape[1]):
        ok = np.isfinite(flat[:, j])
        if ok.sum() >= 2 and not ok.all():
            flat[:, j] = np.interp(t, t[ok], flat[ok, j])
    b, a = butter(4, cutoff / (0.5 * rate))
    if flat.shape[0] <= 3 * max(len(a), len(b)):
        return flat.reshape(y.shape)
    return filtfilt(b, a, flat, axis=0).reshape(y.shape)


def align_lag(our_speed: npt.ArrayLike, their_speed: npt.ArrayLike) -> tuple[int, float]:
    """The frame lag k such that ours[k:k + n] best matches theirs (n frames), and its r.

    Raises:
        InvalidInputError: Theirs is longer than ours.
    """
    a = np.asarray(our_speed, dtype=np.float64)
    b = np.asarray(their_speed, dtype=np.float64)
    n = b.shape[0]
    if n > a.shape[0]:
        raise InvalidInputError(f"the authors' series ({n} frames) is longer than ours "
                                f"({a.shape[0]})", name="their_speed")
    r = np.array([np.corrcoef(a[k:k + n], b)[0, 1] for k in range(a.shape[0] - n + 1)])
    r = np.where(np.isfinite(r), r, -np.inf)
    k = int(np.argmax(r))
    return k, float(r[k])


@dataclass(frozen=True)
class AngleAgreement:
    """Agreement of one of our angles with the authors'.

    Attributes:
        r: Pearson correlation.  rms_deg: RMS of ours - theirs after removing its mean [deg].
        offset_deg: Mean of ours - theirs [deg].  n_frames: Frames compared.
    """

    r: float
    rms_deg: float
    offset_deg: float
    n_frames: int

    def to_dict(self) -> dict[str, float | int]:
        """{"r", "rms_deg", "offset_deg", "n_frames"}."""
        return {"r": self.r, "rms_deg": self.rms_deg, "offset_deg": self.offset_deg,
                "n_frames": self.n_frames}


def agreement(ours_deg: npt.ArrayLike, theirs_deg: npt.ArrayLike) -> AngleAgreement:
    """r, RMS after removing the mean difference, and that mean, over finite frames.

    Raises:
        InvalidInputError: Fewer than 3 finite frames.
    """
    a = np.asarray(ours_deg, dtype=np.float64)
    b = np.asarray(theirs_deg, dtype=np.float64)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        raise InvalidInputError("fewer than 3 frames to compare", name="ours_deg")
    d = a[ok] - b[ok]
    return AngleAgreement(float(np.corrcoef(a[ok], b[ok])[0, 1]), float(np.std(d)),
                          float(np.mean(d)), int(ok.sum()))


def shoulder_elevation(p_shoulder: FloatArray, p_elbow: FloatArray,
                       R_lab_body: FloatArray) -> FloatArray:
    """Thoracohumeral elevation [rad]: angle between S -> E and the trunk's -z, (N,)."""
    u = np.asarray(p_elbow) - np.asarray(p_shoulder)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    return np.arccos(np.clip(-np.einsum("ij,ij->i", u, R_lab_body[:, :, 2]), -1.0, 1.0))


def our_angles(arm: Any) -> dict[str, FloatArray]:
    """Our mapped angles [deg] of one :class:`~exo_ctrl.mocap.anatomy.ArmTrajectory`, (T,) each
    (NaN where undefined; an angle is left out when the trajectory cannot give it)."""
    out = {}
    flex = arm.elbow_flexion()
    if flex is not None:
        out["elbow_flexion"] = np.degrees(flex)
    seg = arm.segment_elbow_flexion()
    if seg is not None:
        out["elbow_flexion_segments"] = np.degrees(seg)
    pro = arm.forearm_rotation()
    if pro is not None:
        out["forearm_pronation"] = np.degrees(pro)
    if arm.body is not None:
        out["shoulder_elevation"] = np.degrees(shoulder_elevation(arm.p_shoulder, arm.p_elbow,
                                                                  arm.body.R_lab_body))
    return out


@dataclass(frozen=True, eq=False)
class AlignedTrial:
    """One trial's angles, ours and the authors', on the authors' frames.

    Attributes:
        lag: First frame of ours matching the authors' first row.
        speed_r: Correlation of the finger speeds at that lag.
        ours, theirs: Angle name -> (n,) [deg], mapped to our convention.
    """

    lag: int
    speed_r: float
    ours: dict[str, FloatArray]
    theirs: dict[str, FloatArray]


def align_trial(arm: Any, markers: Any, trial_path: str | Path) -> AlignedTrial:
    """Align one trial with its ``...angles.csv`` by the finger speed and map the angles.

    Args:
        arm: The trial's :class:`~exo_ctrl.mocap.anatomy.ArmTrajectory`.
        markers: The trial's :class:`~exo_ctrl.mocap.markers.MarkerSet` (for ``<side>FTP``).
        trial_path: The trial's CSV (the angles file sits beside it).

    Raises:
        DataFormatError: The angles file is missing or malformed.
        MarkerMissing: No fingertip marker.
        InvalidInputError: The authors' file is longer than the recording.
    """
    data = read_authors_angles(authors_angles_path(trial_path))
    rate = float(markers.rate)
    tip = markers.marker(("R" if arm.side == "right" else "L") + "FTP")
    speed = np.linalg.norm(np.gradient(lowpass(tip, rate), 1.0 / rate, axis=0), axis=1)
    lag, r = align_lag(speed, data[:, FINGER_VELOCITY_COLUMN])
    n = data.shape[0]
    ours = {k: lowpass(v, rate)[lag:lag + n] for k, v in our_angles(arm).items()}
    theirs = {k: sign * data[:, col] for k, (col, sign) in AUTHOR_COLUMNS.items() if k in ours}
    return AlignedTrial(lag, r, ours, theirs)
