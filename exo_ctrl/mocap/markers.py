"""MarkerSet: named 3-D marker trajectories of one recording, in metres, NaN for gaps."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.exceptions import DataFormatError, InvalidInputError, MarkerMissing

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class MarkerSet:
    """Marker trajectories of one recording (read-only arrays).

    Attributes:
        names: Marker names without the subject prefix (``RSHO1``, not ``ADL001:RSHO1``), (M,).
        time: Sample times [s] from the first frame, shape (T,).
        positions: Marker positions in the lab frame [m], shape (T, M, 3); NaN where the
            marker was not seen (a gap).
        rate: Sampling rate [Hz].
        source: The file the markers were read from ("" if built in memory).
        subject: The subject prefix found in the file ("" if none).
    """

    names: tuple[str, ...]
    time: FloatArray
    positions: FloatArray
    rate: float
    source: str = ""
    subject: str = ""

    def __post_init__(self) -> None:
        where = f" ({self.source})" if self.source else ""
        if not (isinstance(self.names, (tuple, list))
                and all(isinstance(n, str) for n in self.names)):
            raise DataFormatError(f"names must be a sequence of marker names (str), got "
                                  f"{self.names!r:.60}{where}", file=self.source or None)
        try:
            pos = _validate.as_float_array(self.positions, "positions")
            t = _validate.as_float_array(self.time, "time")
            rate = _validate.real(self.rate, "rate", unit="Hz", positive=True)
        except InvalidInputError as err:
            raise DataFormatError(f"{err}{where}", file=self.source or None) from err
        object.__setattr__(self, "rate", rate)
        if pos.ndim != 3 or pos.shape[2] != 3 or pos.shape[1] != len(self.names):
            raise DataFormatError(f"positions must have shape (T, {len(self.names)}, 3), got "
                                  f"{pos.shape}{where}", file=self.source or None)
        if t.shape != (pos.shape[0],):
            raise DataFormatError(f"time must have shape ({pos.shape[0]},), got {t.shape}{where}",
                                  file=self.source or None)
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise DataFormatError(f"duplicate marker names {dup}{where}", file=self.source or None)
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            k = int(np.argmax(~np.isfinite(t))) if not np.all(np.isfinite(t)) else \
                int(np.argmax(np.diff(t) <= 0.0)) + 1
            raise DataFormatError(f"time must be finite and strictly increasing; sample {k} "
                                  f"is {float(t[k])!r} s after {float(t[k - 1]) if k else 'none'}"
                                  f"{where}", file=self.source or None)
        try:
            _validate.check_gappy(pos, "positions")
        except InvalidInputError as err:
            raise DataFormatError(f"{err}{where}", file=self.source or None) from err
        pos = pos.copy()
        t = t.copy()
        pos.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.positions.shape[0])

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def require(self, names: Sequence[str]) -> None:
        """Raise if any of ``names`` is absent or never seen.

        Raises:
            MarkerMissing: Names the absent markers and the file.
        """
        missing = [n for n in names if n not in self.names]
        if not missing:
            missing = [n for n in names if np.all(np.isnan(self.positions[:, self.names.index(n),
                                                                          0]))]
        if missing:
            raise MarkerMissing(missing, self.source or None, self.names)

    def marker(self, name: str) -> FloatArray:
        """Trajectory of one marker [m], shape (T, 3) (NaN in gaps).

        Raises:
            MarkerMissing: ``name`` is not in the recording.
        """
        if name not in self.names:
            raise MarkerMissing([name], self.source or None, self.names)
        return self.positions[:, self.names.index(name), :]

    def markers(self, names: Sequence[str]) -> FloatArray:
        """Trajectories of several markers [m], shape (T, len(names), 3).

        Raises:
            MarkerMissing: Any of ``names`` is not in the recording (all absent ones named).
        """
        missing = [n for n in names if n not in self.names]
        if missing:
            raise MarkerMissing(missing, self.source or None, self.names)
        idx = [self.names.index(n) for n in names]
        return self.positions[:, idx, :]

    def frames(self, index: slice | npt.ArrayLike) -> MarkerSet:
        """A MarkerSet holding a subset of the frames (times kept as they were)."""
        return MarkerSet(self.names, self.time[index], self.positions[index], self.rate,
                         self.source, self.subject)

    def with_positions(self, positions: npt.ArrayLike) -> MarkerSet:
        """The same recording with other positions of the same shape (e.g. gap-filled)."""
        return MarkerSet(self.names, self.time, np.asarray(positions, dtype=np.float64),
                         self.rate, self.source, self.subject)
