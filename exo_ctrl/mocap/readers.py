"""Readers of marker recordings into a :class:`MarkerSet`: Vicon Nexus trajectories CSV and C3D.

Both readers convert to metres from the unit the file declares (the CSV's
units row, the C3D ``POINT:UNITS`` parameter); a file whose unit is missing or
unknown is rejected rather than guessed. Gaps (empty CSV cells, C3D points with
a negative residual or NaN) become NaN. Marker names lose the subject prefix
(``ADL001:RSHO1`` -> ``RSHO1``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from exo_ctrl.exceptions import DataFormatError
from exo_ctrl.mocap.markers import MarkerSet

#: Length units accepted in files, with their factor to metres.
UNIT_TO_M: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "dm": 0.1}


def _unit_factor(unit: str, path: Path) -> float:
    key = unit.strip().lower()
    if key not in UNIT_TO_M:
        raise DataFormatError(f"{path}: unknown length unit {unit!r}; expected one of "
                              f"{sorted(UNIT_TO_M)}", file=str(path))
    return UNIT_TO_M[key]


def _split_name(label: str) -> tuple[str, str]:
    """('ADL001', 'RSHO1') from 'ADL001:RSHO1'; ('', 'RSHO1') without a prefix."""
    label = label.strip()
    if ":" in label:
        subject, name = label.rsplit(":", 1)
        return subject, name
    return "", label


def read_vicon_csv(path: str | Path) -> MarkerSet:
    """Read the "Trajectories" section of a Vicon Nexus CSV export.

    Layout (one UTF-8 file, a byte-order mark allowed): line 1 ``Trajectories``, line 2
    the rate [Hz], line 3 marker labels every third column from column 3, line 4
    ``Frame,Sub Frame,X,Y,Z,...``, line 5 units, then one row per frame; the section
    ends at a blank line or the end of the file. Empty cells are gaps.

    Args:
        path: The CSV file.

    Returns:
        The :class:`MarkerSet` in the lab frame of the file, in metres; time is
        (frame - first frame) / rate [s].

    Raises:
        DataFormatError: The file is missing, has another header, a bad rate or unit,
            a row of the wrong length (truncated file), or a non-numeric cell.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise DataFormatError(f"recording not found: {path}", file=str(path)) from err
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(f"cannot read {path}: {err}", file=str(path)) from err
    lines = text.splitlines()
    if len(lines) < 5 or lines[0].split(",")[0].strip() != "Trajectories":
        first = lines[0][:40] if lines else ""
        raise DataFormatError(f"{path} is not a Vicon trajectories CSV: line 1 is {first!r}, "
                              "expected 'Trajectories' followed by rate, labels, header and "
                              "units lines", file=str(path))
    try:
        rate = float(lines[1].split(",")[0])
    except ValueError as err:
        raise DataFormatError(f"{path}: line 2 must be the rate in Hz, got {lines[1][:40]!r}",
                              file=str(path)) from err
    if not (math.isfinite(rate) and rate > 0):
        raise DataFormatError(f"{path}: rate must be > 0 Hz, got {rate}", file=str(path))
    labels = lines[2].split(",")
    header = [h.strip() for h in lines[3].split(",")]
    units = lines[4].split(",")
    ncol = len(header)
    if ncol < 5 or header[0] != "Frame" or (ncol - 2) % 3 != 0:
        raise DataFormatError(f"{path}: line 4 must be 'Frame,Sub Frame,X,Y,Z,...' with three "
                              f"columns per marker, got {lines[3][:60]!r}", file=str(path))
    n_markers = (ncol - 2) // 3
    subjects: set[str] = set()
    names = []
    for k in range(n_markers):
        col = 2 + 3 * k
        label = labels[col] if col < len(labels) else ""
        if not label.strip():
            raise DataFormatError(f"{path}: no marker label above column {col + 1}",
                                  file=str(path))
        subject, name = _split_name(label)
        subjects.add(subject)
        names.append(name)
    unit_set = {u.strip() for u in units[2:ncol] if u.strip()}
    if len(unit_set) != 1:
        raise DataFormatError(f"{path}: line 5 must give one length unit for every coordinate, "
                              f"got {sorted(unit_set) or 'none'}", file=str(path))
    factor = _unit_factor(unit_set.pop(), path)

    rows = []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            break
        cells = line.split(",")
        if len(cells) != ncol:
            raise DataFormatError(f"{path}: line {lineno} has {len(cells)} fields, expected "
                                  f"{ncol} (truncated or malformed file)", file=str(path))
        rows.append(cells)
    if not rows:
        raise DataFormatError(f"{path}: no data rows after the units line", file=str(path))
    try:
        data = np.array([[float(c) if c.strip() else math.nan for c in r] for r in rows])
    except ValueError as err:
        raise DataFormatError(f"{path}: non-numeric cell in the data rows ({err})",
                              file=str(path)) from err
    frame = data[:, 0]
    if not np.all(np.isfinite(frame)):
        raise DataFormatError(f"{path}: the Frame column has empty cells", file=str(path))
    positions = data[:, 2:].reshape(len(rows), n_markers, 3) * factor
    subject = subjects.pop() if len(subjects) == 1 else ""
    return MarkerSet(tuple(names), (frame - frame[0]) / rate, positions, rate, str(path),
                     subject)


def read_c3d(path: str | Path) -> MarkerSet:
    """Read the 3-D points of a C3D file with ``ezc3d``.

    Points with a negative residual (the C3D convention for an invalid sample) or
    non-finite coordinates are gaps. Units come from ``POINT:UNITS``.

    Args:
        path: The C3D file.

    Returns:
        The :class:`MarkerSet` in the file's frame, in metres; time from the first frame.

    Raises:
        DataFormatError: The file is missing or not a C3D file ezc3d can read, or its
            point unit is missing or unknown.
    """
    import ezc3d

    path = Path(path)
    if not path.is_file():
        raise DataFormatError(f"recording not found: {path}", file=str(path))
    try:
        c3d = ezc3d.c3d(str(path))
    except (RuntimeError, ValueError, OSError) as err:
        raise DataFormatError(f"{path} is not a readable C3D file: {err}", file=str(path)) from err
    point = c3d["parameters"].get("POINT", {})
    try:
        labels = list(point["LABELS"]["value"])
        rate = float(np.ravel(point["RATE"]["value"])[0])
    except (KeyError, IndexError) as err:
        raise DataFormatError(f"{path}: C3D POINT group lacks LABELS or RATE", file=str(path)) \
            from err
    units = point.get("UNITS", {}).get("value", [])
    if not len(units):
        raise DataFormatError(f"{path}: C3D POINT:UNITS is missing; cannot tell the length unit",
                              file=str(path))
    factor = _unit_factor(str(units[0]), path)
    pts = np.asarray(c3d["data"]["points"], dtype=np.float64)  # (4, M, T)
    if pts.ndim != 3 or pts.shape[1] != len(labels):
        raise DataFormatError(f"{path}: points have shape {pts.shape} for {len(labels)} labels",
                              file=str(path))
    positions = np.transpose(pts[:3], (2, 1, 0)) * factor
    meta = c3d["data"].get("meta_points", {})
    residuals = meta.get("residuals") if isinstance(meta, dict) else None
    if residuals is not None:
        res = np.transpose(np.asarray(residuals, dtype=np.float64)[0], (1, 0))
        positions[res < 0] = np.nan
    positions[~np.all(np.isfinite(positions), axis=2)] = np.nan
    split = [_split_name(str(label)) for label in labels]
    subjects = {s for s, _n in split}
    time = np.arange(positions.shape[0]) / rate
    return MarkerSet(tuple(n for _s, n in split), time, positions, rate, str(path),
                     subjects.pop() if len(subjects) == 1 else "")


def read_markers(path: str | Path) -> MarkerSet:
    """Read a recording by its extension: ``.csv`` (Vicon Nexus) or ``.c3d``.

    Raises:
        DataFormatError: Unknown extension, or the reader rejects the file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_vicon_csv(path)
    if suffix == ".c3d":
        return read_c3d(path)
    raise DataFormatError(f"{path}: unknown recording type {suffix!r}; expected .csv or .c3d",
                          file=str(path))
