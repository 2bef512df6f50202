"""Gap filling of marker trajectories: short interior gaps interpolated, long ones reported.

A gap is a run of frames in which a marker is NaN. Interior gaps of at most
``max_gap_frames`` frames are filled, per coordinate, by a cubic spline
(not-a-knot) through all the marker's valid samples (``method="cubic"``, the
default; linear interpolation between the two bounding samples with
``method="linear"``, and always when a marker has fewer than four valid
samples). Longer gaps and gaps touching the start or end of the recording
(which would need extrapolation) are left NaN and listed in the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.mocap.markers import MarkerSet

#: Default longest gap filled: 10 frames (0.1 s at 100 Hz).
DEFAULT_MAX_GAP_FRAMES = 10
METHODS = ("cubic", "linear")


@dataclass(frozen=True)
class GapReport:
    """What :func:`fill_gaps` did.

    Attributes:
        max_gap_frames: The longest gap that was filled [frames].
        method: "cubic" or "linear".
        filled: Per marker name, the number of frames filled.
        unfilled: Per marker name, the (start, length) of each gap left NaN (too long or at
            an end of the recording).
        absent: Markers never seen in the recording (all NaN; not counted in ``unfilled``),
            e.g. the static-only landmarks of the UE-ADL motion trials.
    """

    max_gap_frames: int
    method: str
    filled: dict[str, int]
    unfilled: dict[str, list[tuple[int, int]]]
    absent: tuple[str, ...] = ()

    @property
    def n_filled(self) -> int:
        """Total frames filled over all markers."""
        return int(sum(self.filled.values()))

    @property
    def n_unfilled(self) -> int:
        """Total marker-frames left NaN."""
        return int(sum(n for runs in self.unfilled.values() for _s, n in runs))


def gap_runs(valid: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, length) of each run of False in a boolean vector (T,)."""
    v = np.concatenate(([True], np.asarray(valid, dtype=bool), [True]))
    d = np.diff(v.astype(np.int8))
    starts = np.flatnonzero(d == -1)
    ends = np.flatnonzero(d == 1)
    return [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]


def fill_gaps(markers: MarkerSet, max_gap_frames: int = DEFAULT_MAX_GAP_FRAMES,
              method: str = "cubic") -> tuple[MarkerSet, GapReport]:
    """Fill the short interior gaps of every marker.

    Args:
        markers: The recording.
        max_gap_frames: Longest gap to fill [frames], >= 0.
        method: "cubic" (spline through all valid samples) or "linear".

    Returns:
        (filled MarkerSet, :class:`GapReport`). A marker that is never seen stays NaN and
        is listed in ``absent``.

    Raises:
        InvalidInputError: ``max_gap_frames`` negative or ``method`` unknown.
    """
    from scipy.interpolate import CubicSpline

    max_gap_frames = _validate.integer(max_gap_frames, "max_gap_frames", minimum=0)
    if not isinstance(method, str) or method not in METHODS:
        raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}",
                                name="method", value=method)
    pos = np.array(markers.positions)
    T = pos.shape[0]
    frames = np.arange(T, dtype=np.float64)
    filled: dict[str, int] = {}
    unfilled: dict[str, list[tuple[int, int]]] = {}
    absent = []
    for j, name in enumerate(markers.names):
        valid = np.all(np.isfinite(pos[:, j]), axis=1)
        if not np.any(valid):
            absent.append(name)
            continue
        runs = gap_runs(valid)
        if not runs:
            continue
        fill_idx = []
        left = []
        for start, length in runs:
            interior = start > 0 and start + length < T
            if interior and length <= max_gap_frames:
                fill_idx.extend(range(start, start + length))
            else:
                left.append((start, length))
        if left:
            unfilled[name] = left
        if not fill_idx:
            continue
        idx = np.array(fill_idx)
        tv = frames[valid]
        if method == "cubic" and tv.size >= 4:
            pos[idx, j] = CubicSpline(tv, pos[valid, j], axis=0)(frames[idx])
        else:
            for k in range(3):
                pos[idx, j, k] = np.interp(frames[idx], tv, pos[valid, j, k])
        filled[name] = int(idx.size)
    return markers.with_positions(pos), GapReport(int(max_gap_frames), method, filled, unfilled,
                                                    tuple(absent))
