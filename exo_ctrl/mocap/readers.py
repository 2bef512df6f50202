"""Readers of marker recordings into a :class:`MarkerSet`: Vicon Nexus trajectories CSV and C3D.

Both readers convert to metres from the unit the file declares (the CSV's
units row, the C3D ``POINT:UNITS`` parameter); a file whose unit is missing or
unknown is rejected rather than guessed. Gaps (empty CSV cells, C3D points with
a negative residual or NaN) become NaN. Marker names lose the subject prefix
(``ADL001:RSHO1`` -> ``RSHO1``).
"""

from __future__ import annotations

import math
import signal
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from exo_ctrl import _validate
from exo_ctrl._files import regular_file_size
from exo_ctrl.exceptions import DataFormatError
from exo_ctrl.mocap.markers import MarkerSet

#: Largest Vicon CSV file read [bytes].
CSV_MAX_BYTES = 1 << 30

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
    _regular_file_size(path, CSV_MAX_BYTES)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise DataFormatError(f"recording not found: {path}", file=str(path)) from err
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(f"cannot read {path} as UTF-8 text: {err}",
                              file=str(path)) from err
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
    data = np.empty((len(rows), ncol))
    for k, r in enumerate(rows):
        n_empty = 0
        try:
            vals = []
            for c in r:
                if c.strip():
                    vals.append(float(c))
                else:
                    vals.append(math.nan)
                    n_empty += 1
        except ValueError as err:
            raise DataFormatError(f"{path}: line {k + 6}: non-numeric cell ({err})",
                                  file=str(path)) from err
        data[k] = vals
        finite = [x for x in vals if x == x]
        if len(finite) + n_empty != ncol or not math.isfinite(sum(finite)):  # inf or nan text
            col = next(j for j, c in enumerate(r) if c.strip() and not math.isfinite(float(c)))
            what = "Frame" if col == 0 else "Sub Frame" if col == 1 else \
                f"marker {names[(col - 2) // 3]} {'XYZ'[(col - 2) % 3]}"
            raise DataFormatError(f"{path}: line {k + 6}, column {col + 1} ({what}): the cell "
                                  f"{r[col].strip()!r} is not a finite number (empty cells "
                                  "mark gaps)", file=str(path))
    frame = data[:, 0]
    if not np.all(np.isfinite(frame)):
        k = int(np.argmax(~np.isfinite(frame)))
        raise DataFormatError(f"{path}: line {k + 6}: the Frame column has an empty cell",
                              file=str(path))
    step = np.diff(frame)
    if np.any(step <= 0.0) or np.any(frame != np.round(frame)):
        k = int(np.argmax(step <= 0.0)) + 1 if np.any(step <= 0.0) else \
            int(np.argmax(frame != np.round(frame)))
        raise DataFormatError(f"{path}: line {k + 6}: frame number {frame[k]:g} after "
                              f"{frame[k - 1] if k else float('nan'):g}; frame numbers must be "
                              "integers increasing without repeats", file=str(path))
    positions = data[:, 2:].reshape(len(rows), n_markers, 3) * factor
    too_far = np.abs(positions) > _validate.MAX_LENGTH
    if too_far.any():
        k, m, _c = (int(i) for i in np.argwhere(too_far)[0])
        raise DataFormatError(f"{path}: line {k + 6}: marker {names[m]} is "
                              f"{float(np.abs(positions[k, m]).max()):.3g} m from the origin "
                              f"(more than {_validate.MAX_LENGTH:g} m): wrong unit or corrupt "
                              "cell", file=str(path))
    subject = subjects.pop() if len(subjects) == 1 else ""
    return MarkerSet(tuple(names), (frame - frame[0]) / rate, positions, rate, str(path),
                     subject)


#: Longest time a C3D parse may take [s] before it counts as a hang.
C3D_TIMEOUT_S = 60.0
#: Largest C3D file read [bytes].
C3D_MAX_BYTES = 2 << 30
_C3D_CHILD = Path(__file__).with_name("_c3d_child.py")


def _parse_c3d_isolated(path: Path, timeout_s: float) -> dict[str, np.ndarray]:
    """ezc3d's arrays of ``path``, parsed in a child process (a crash ends only the child)."""
    with tempfile.TemporaryDirectory(prefix="exo_ctrl_c3d_") as tmp:
        out = Path(tmp) / "c3d.npz"
        try:
            proc = subprocess.run([sys.executable, str(_C3D_CHILD), str(path), str(out)],
                                  capture_output=True, text=True, timeout=timeout_s,
                                  stdin=subprocess.DEVNULL, check=False)
        except subprocess.TimeoutExpired as err:
            raise DataFormatError(f"{path}: the C3D parser did not finish within "
                                  f"{timeout_s:g} s (malformed file?)", file=str(path)) from err
        except OSError as err:
            raise DataFormatError(f"{path}: cannot start the C3D parser: {err}",
                                  file=str(path)) from err
        if proc.returncode < 0:
            try:
                sig = signal.Signals(-proc.returncode).name
            except ValueError:
                sig = f"signal {-proc.returncode}"
            raise DataFormatError(f"{path} is not a readable C3D file: the parser crashed "
                                  f"({sig})", file=str(path))
        if proc.returncode != 0 or not out.is_file():
            why = (proc.stderr.strip().splitlines() or ["unknown error"])[-1]
            raise DataFormatError(f"{path} is not a readable C3D file: {why}", file=str(path))
        try:
            with np.load(out, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as err:
            raise DataFormatError(f"{path}: the C3D parser's output is unreadable: {err}",
                                  file=str(path)) from err


def read_c3d(path: str | Path, *, timeout_s: float = C3D_TIMEOUT_S) -> MarkerSet:
    """Read the 3-D points of a C3D file with ``ezc3d``, parsed in a child process.

    ezc3d is C++: a malformed file can crash it, so it runs in a child process and a
    crash or a parse longer than ``timeout_s`` is a DataFormatError, never the end of
    the caller's process. The frame count of the header is checked against the frames
    read and the file size against what the header announces, so a truncated file is
    an error (not a recording with fewer or no frames). Points with a negative residual
    (the C3D convention for an invalid sample) or non-finite coordinates are gaps.
    Units come from ``POINT:UNITS``.

    Args:
        path: The C3D file.
        timeout_s: Longest parse [s].

    Returns:
        The :class:`MarkerSet` in the file's frame, in metres; time from the first frame.

    Raises:
        DataFormatError: The file is missing, not a regular file, larger than
            :data:`C3D_MAX_BYTES`, not a C3D file ezc3d can read (or crashes it, or takes
            longer than ``timeout_s``), truncated, without frames, or its point unit or
            rate is missing or unknown.
    """
    path = Path(path)
    size = _regular_file_size(path, C3D_MAX_BYTES)
    arr = _parse_c3d_isolated(path, timeout_s)
    labels = [str(x) for x in arr["labels"]]
    if not labels or not arr["rate"].size:
        raise DataFormatError(f"{path}: C3D POINT group lacks LABELS or RATE", file=str(path))
    rate = float(arr["rate"][0])
    if not (math.isfinite(rate) and rate > 0.0):
        raise DataFormatError(f"{path}: C3D POINT:RATE must be > 0 Hz, got {rate}",
                              file=str(path))
    if not arr["units"].size:
        raise DataFormatError(f"{path}: C3D POINT:UNITS is missing; cannot tell the length unit",
                              file=str(path))
    factor = _unit_factor(str(arr["units"][0]), path)
    pts = arr["points"]  # (4, M, T)
    if pts.ndim != 3 or pts.shape[1] != len(labels):
        raise DataFormatError(f"{path}: points have shape {pts.shape} for {len(labels)} labels",
                              file=str(path))
    n_points, n_analog, first, last = _raw_c3d_header(path)
    expected = last - first + 1
    if last == 0xFFFF:  # the 16-bit field overflows; ezc3d reads POINT:FRAMES then
        expected = pts.shape[2]
    if pts.shape[2] == 0 or expected <= 0:
        raise DataFormatError(f"{path}: the C3D file has no frames (header frames {first}.."
                              f"{last}, {pts.shape[2]} read): truncated or empty",
                              file=str(path))
    if pts.shape[2] != expected:
        raise DataFormatError(f"{path}: the header announces {expected} frames, {pts.shape[2]} "
                              "were read (truncated or inconsistent file)", file=str(path))
    if arr["data_start"].size and arr["scale"].size:
        word = 4 if float(arr["scale"][0]) < 0.0 else 2
        need = ((int(arr["data_start"][0]) - 1) * 512
                + expected * (4 * n_points + max(n_analog, 0)) * word)
        if size < need:
            raise DataFormatError(f"{path}: the file has {size} bytes, its header announces "
                                  f"{need} ({expected} frames of {n_points} points): truncated",
                                  file=str(path))
    positions = np.transpose(pts[:3], (2, 1, 0)) * factor
    res = arr["residuals"]
    if res.ndim == 3 and res.shape[1:] == pts.shape[1:]:
        positions[np.transpose(res[0], (1, 0)) < 0] = np.nan
    positions[~np.all(np.isfinite(positions), axis=2)] = np.nan
    split = [_split_name(label) for label in labels]
    subjects = {s for s, _n in split}
    names = tuple(n for _s, n in split)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise DataFormatError(f"{path}: duplicate marker labels {dup}", file=str(path))
    time = np.arange(positions.shape[0]) / rate
    return MarkerSet(names, time, positions, rate, str(path),
                     subjects.pop() if len(subjects) == 1 else "")


def _raw_c3d_header(path: Path) -> tuple[int, int, int, int]:
    """(points, analog samples per frame, first frame, last frame) as the file's header says.

    Read here, not from ezc3d, which rewrites the frame range to what it could read (a
    truncated file then looks complete). The byte order comes from the processor type
    of the parameter section (86: MIPS, big-endian; 84 Intel and 85 DEC: little-endian).
    """
    try:
        with open(path, "rb") as f:
            head = f.read(512)
            f.seek(max(head[0] - 1, 0) * 512 if head else 0)
            param = f.read(4)
    except OSError as err:
        raise DataFormatError(f"cannot read {path}: {err}", file=str(path)) from err
    if len(head) < 512 or len(param) < 4:
        raise DataFormatError(f"{path}: shorter than a C3D header (512 bytes): truncated",
                              file=str(path))
    order = ">" if param[3] == 86 else "<"
    n_points, n_analog, first, last = struct.unpack(order + "4H", head[2:10])
    return n_points, n_analog, first, last


def _regular_file_size(path: Path, limit: int) -> int:
    """Size [bytes] of a recording that is a regular file of at most ``limit`` bytes."""
    return regular_file_size(path, limit, "recording",
                             lambda msg: DataFormatError(msg, file=str(path)))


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
