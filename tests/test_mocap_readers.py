"""Tests of the mocap readers, MarkerSet and gap filling (real CSV, written C3D, malformed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exo_ctrl.exceptions import DataFormatError, InvalidInputError, MarkerMissing
from exo_ctrl.mocap.gaps import fill_gaps, gap_runs
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_c3d, read_markers, read_vicon_csv


def _write_csv(path: Path, names, P_mm, rate=100, unit="mm", bom=True, first_frame=1):
    """A small Vicon-style trajectories CSV; NaN cells are written empty."""
    T = P_mm.shape[0]
    lines = ["Trajectories", str(rate),
             ",," + ",".join(f"S9:{n},," for n in names).rstrip(","),
             "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in names),
             ",," + ",".join(f"{unit},{unit},{unit}" for _ in names)]
    for t in range(T):
        cells = ["" if np.isnan(x) else f"{x:.6f}" for x in P_mm[t].ravel()]
        lines.append(f"{t + first_frame},0," + ",".join(cells))
    text = "\n".join(lines) + "\n\n"
    path.write_text(("\ufeff" if bom else "") + text, encoding="utf-8")
    return path


@pytest.fixture
def small_csv(tmp_path, rng):
    P = rng.uniform(-500, 500, size=(30, 3, 3))
    P[5:8, 1] = np.nan
    return _write_csv(tmp_path / "small.csv", ["A", "B", "C"], P, first_frame=41), P


def test_csv_reader_units_names_time_gaps(small_csv):
    """The CSV reader strips the prefix, converts mm to m, times from frame 1, NaN for gaps."""
    path, P = small_csv
    m = read_vicon_csv(path)
    assert m.names == ("A", "B", "C") and m.subject == "S9" and m.rate == 100
    np.testing.assert_allclose(m.time, np.arange(30) / 100)
    np.testing.assert_allclose(m.positions, P * 1e-3, atol=1e-9, equal_nan=True)
    assert np.isnan(m.marker("B")[5:8]).all()


def test_csv_reader_unit_from_file(tmp_path, rng):
    """A file in metres is read as metres: the unit is taken from the units row."""
    P = rng.uniform(-1, 1, size=(4, 2, 3))
    m = read_vicon_csv(_write_csv(tmp_path / "m.csv", ["A", "B"], P, unit="m", bom=False))
    np.testing.assert_allclose(m.positions, P, atol=1e-6)


def test_csv_reader_rejects_malformed(tmp_path, small_csv, rng):
    """Wrong header, truncated rows, unknown units, bad cells and missing files raise."""
    path, _P = small_csv
    text = path.read_text(encoding="utf-8-sig")
    bad = tmp_path / "bad.csv"
    bad.write_text(text.replace("Trajectories", "Devices", 1))
    with pytest.raises(DataFormatError, match="Trajectories"):
        read_vicon_csv(bad)
    lines = text.rstrip("\n").split("\n")
    bad.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])
    with pytest.raises(DataFormatError, match="truncated"):
        read_vicon_csv(bad)
    bad.write_text(text.replace(",mm,", ",furlong,", 1))
    with pytest.raises(DataFormatError, match="unit"):
        read_vicon_csv(bad)
    bad.write_text(text.replace("\n50,0,", "\n50,0,abc", 1))
    with pytest.raises(DataFormatError, match="non-numeric"):
        read_vicon_csv(bad)
    with pytest.raises(DataFormatError, match="not found"):
        read_vicon_csv(tmp_path / "absent.csv")
    with pytest.raises(DataFormatError, match="unknown recording type"):
        read_markers(tmp_path / "x.trc")


def test_missing_marker_names_marker_and_file(small_csv):
    """Asking for an absent marker raises MarkerMissing naming it and the file."""
    path, _P = small_csv
    m = read_vicon_csv(path)
    with pytest.raises(MarkerMissing, match=r"RSHO1.*small\.csv") as info:
        m.markers(["A", "RSHO1"])
    assert info.value.names == ("RSHO1",)
    with pytest.raises(MarkerMissing):
        m.marker("Z")


def test_c3d_written_by_test_round_trips(tmp_path, rng):
    """A C3D written with ezc3d reads back in metres with its labels, rate and gaps."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("Sub:RSHO", "Sub:RELB")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    P = rng.uniform(-800, 800, size=(3, 2, 12))
    P[:, 1, 4] = np.nan
    pts = np.ones((4, 2, 12))
    pts[:3] = P
    c["data"]["points"] = pts
    path = tmp_path / "t.c3d"
    c.write(str(path))
    m = read_markers(path)
    assert m.names == ("RSHO", "RELB") and m.rate == 50 and m.subject == "Sub"
    np.testing.assert_allclose(m.positions, np.transpose(P, (2, 1, 0)) * 1e-3, atol=1e-6,
                               equal_nan=True)
    np.testing.assert_allclose(m.time, np.arange(12) / 50)


def test_c3d_rejects_garbage(tmp_path):
    """A file that is not a C3D raises DataFormatError."""
    p = tmp_path / "bad.c3d"
    p.write_bytes(b"not a c3d file" * 20)
    with pytest.raises(DataFormatError, match="C3D"):
        read_c3d(p)


def test_real_ue_adl_csv(data_dir):
    """The real UE-ADL CSV (BOM, mm) reads to 49 markers at 100 Hz with plausible positions."""
    m = read_markers(data_dir / "ue_adl" / "ADL001" / "ADL001FR1.csv")
    assert m.rate == 100 and m.subject == "ADL001" and len(m.names) == 49
    assert "RSHO1" in m and "STRN" in m
    shoulder = m.marker("RSHO1")
    assert np.all(np.isfinite(shoulder))
    assert 0.1 < np.median(shoulder[:, 2]) < 2.0  # metres, not millimetres
    assert np.isnan(m.marker("RLEP")).all()  # landmarks only in the static trial
    static = read_markers(data_dir / "ue_adl" / "ADL001" / "ADL001_static.csv")
    assert np.isfinite(static.marker("RLEP")).all()


def test_real_c3d_tennis_serve(data_dir):
    """The kineticstoolkit tennis serve C3D reads with its Plug-in Gait markers, in metres."""
    path = data_dir / "ktk" / "kinematics_tennis_serve.c3d"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    m = read_c3d(path)
    assert m.rate == 50 and m.n_frames > 100
    for name in ("RSHO", "RELB", "RWRA", "STRN", "C7"):
        assert name in m
    d = np.linalg.norm(m.marker("RSHO") - m.marker("RELB"), axis=1)
    assert 0.15 < np.nanmedian(d) < 0.45  # an upper arm, in metres


def test_marker_set_validation():
    """MarkerSet rejects wrong shapes and duplicate names."""
    with pytest.raises(DataFormatError, match="shape"):
        MarkerSet(("A",), np.zeros(3), np.zeros((3, 2, 3)), 100.0)
    with pytest.raises(DataFormatError, match="duplicate"):
        MarkerSet(("A", "A"), np.zeros(3), np.zeros((3, 2, 3)), 100.0)
    with pytest.raises(DataFormatError, match="rate"):
        MarkerSet(("A",), np.zeros(3), np.zeros((3, 1, 3)), 0.0)


def test_gap_runs():
    """gap_runs lists (start, length) of each run of invalid samples."""
    v = np.array([1, 0, 0, 1, 1, 0, 1, 0], dtype=bool)
    assert gap_runs(v) == [(1, 2), (5, 1), (7, 1)]


def test_fill_gaps_cubic_and_linear():
    """Short interior gaps are filled (cubic exact on a cubic), long and edge gaps reported."""
    t = np.arange(100, dtype=float)
    x = 1e-6 * (t - 30) ** 3 + 0.01 * t
    P = np.stack([x, -x, 2 * x], axis=1)[:, None, :].repeat(2, axis=1)
    P[10:15, 0] = np.nan  # 5 frames: filled
    P[40:60, 0] = np.nan  # 20 frames: too long
    P[:3, 1] = np.nan  # at the start: not extrapolated
    m = MarkerSet(("A", "B"), t / 100, P, 100.0)
    filled, rep = fill_gaps(m, max_gap_frames=10)
    truth = np.stack([x, -x, 2 * x], axis=1)
    np.testing.assert_allclose(filled.marker("A")[10:15], truth[10:15], atol=1e-9)
    assert np.isnan(filled.marker("A")[40:60]).all()
    assert rep.filled == {"A": 5} and rep.unfilled == {"A": [(40, 20)], "B": [(0, 3)]}
    assert rep.n_filled == 5 and rep.n_unfilled == 23
    lin, _ = fill_gaps(m, max_gap_frames=10, method="linear")
    np.testing.assert_allclose(lin.marker("A")[12], truth[9] + (truth[15] - truth[9]) * 3 / 6,
                               atol=1e-12)


def test_fill_gaps_reports_absent_markers_and_rejects_bad_args():
    """A never-seen marker is listed as absent; bad arguments raise InvalidInputError."""
    P = np.zeros((5, 2, 3))
    P[:, 1] = np.nan
    m = MarkerSet(("A", "B"), np.arange(5) / 100, P, 100.0)
    _f, rep = fill_gaps(m)
    assert rep.absent == ("B",) and rep.n_unfilled == 0
    with pytest.raises(InvalidInputError):
        fill_gaps(m, max_gap_frames=-1)
    with pytest.raises(InvalidInputError):
        fill_gaps(m, method="quintic")
