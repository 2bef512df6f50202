"""The malformed-file corpus (tests/_corpus.py): no crash, no hang, a typed error for each.

Every file of the corpus (Vicon CSV, C3D, URDF, estimator JSON; truncated, mutated,
wrong encoding, non-finite or out-of-range values, FIFOs, folders, a device) is read by
its reader in this process: a file marked "error" must raise the reader's ExoCtrlError
subclass, a random mutation may load or raise it, nothing may raise anything else. A
C3D that crashes ezc3d's C++ code (the tennis serve with byte 650 set to 0x81, when the
shared data is there) is a DataFormatError, not the end of the test process.
"""

from __future__ import annotations

import collections
import os

import _corpus
import numpy as np
import pytest
from conftest import DATA_DIR

import exo_ctrl
from exo_ctrl.arm import UL_EXO7_TOOL_FRAME
from exo_ctrl.exceptions import DataFormatError, ParameterFileError, URDFError

SCALE = 20 if os.environ.get("EXO_CTRL_FUZZ", "").strip().lower() == "long" else 1

READERS = {
    "csv": (exo_ctrl.mocap.readers.read_vicon_csv, DataFormatError),
    "c3d": (exo_ctrl.mocap.readers.read_c3d, DataFormatError),
    "urdf": (lambda p: exo_ctrl.load_arm(p, joints=exo_ctrl.arm.UL_EXO7_JOINTS,
                                         tool_frame=UL_EXO7_TOOL_FRAME), exo_ctrl.ExoCtrlError),
    "json": (exo_ctrl.SwivelEstimator.load, ParameterFileError),
}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """The corpus, built once per run from valid files (seeded)."""
    data = DATA_DIR if DATA_DIR.is_dir() else None
    return _corpus.build(tmp_path_factory.mktemp("corpus"), scale=SCALE, data_dir=data)


def _read(kind, path):
    reader, error = READERS[kind]
    try:
        out = reader(path)
    except error as err:
        return "error", err
    return "ok", out


def test_every_malformed_file_gives_its_typed_error(corpus):
    """150+ malformed files: 0 crashes, 0 hangs, 0 foreign exceptions, each "error" file refused."""
    seen = collections.Counter()
    wrong = []
    for path, kind, expect in corpus:
        try:
            got, value = _read(kind, path)
        except Exception as err:  # noqa: BLE001 - any other exception is the finding
            wrong.append((path.name, kind, f"{type(err).__name__}: {err}"[:200]))
            continue
        seen[(kind, got)] += 1
        if expect == "error" and got != "error" or expect == "ok" and got != "ok":
            wrong.append((path.name, kind, f"expected {expect}, got {got}"))
        if got == "ok" and kind in ("csv", "c3d"):
            pos = value.positions
            assert not np.isinf(pos).any() and np.all(np.diff(value.time) > 0), path.name
    assert len(corpus) >= 140
    assert not wrong, "\n".join(map(str, wrong))


def test_urdf_errors_name_the_link_or_joint(corpus):
    """A bad inertial or limit names the link or joint and what was expected."""
    by_name = {p.name: p for p, _k, _e in corpus}
    cases = {"urdf_mass_-3.urdf": ("mass", "finite number >= 0"),
             "urdf_ixx_nan.urdf": ("inertia ixx='nan'", "finite number"),
             "urdf_izz_triangle.urdf": ("triangle inequality", "link"),
             "urdf_ixy_not_pd.urdf": ("positive definite", "link"),
             "urdf_velocity_0.urdf": ("velocity='0'", "> 0")}
    for name, parts in cases.items():
        with pytest.raises(URDFError) as err:
            READERS["urdf"][0](by_name[name])
        for part in parts:
            assert part in str(err.value), (name, str(err.value))


def test_csv_errors_name_the_file_and_line(corpus):
    """A written inf, a repeated frame, reversed frames: the message names the file and line."""
    by_name = {p.name: p for p, _k, _e in corpus}
    for name, part in (("csv_cell_inf.csv", "line 8, column 4 (marker RSHO Y)"),
                       ("csv_cell_1e400.csv", "not a finite number"),
                       ("csv_frame_duplicated.csv", "line 9: frame number 3 after 3"),
                       ("csv_frames_reversed.csv", "increasing")):
        with pytest.raises(DataFormatError) as err:
            exo_ctrl.mocap.readers.read_vicon_csv(by_name[name])
        assert str(by_name[name]) in str(err.value) and part in str(err.value), str(err.value)


def test_truncated_c3d_is_an_error_not_an_empty_recording(corpus):
    """A C3D cut to 2 KB or by a few frames raises DataFormatError naming the truncation."""
    by_name = {p.name: p for p, _k, _e in corpus}
    for name in ("c3d_cut_2k.c3d", "c3d_cut_end.c3d"):
        with pytest.raises(DataFormatError, match="truncated"):
            exo_ctrl.mocap.readers.read_c3d(by_name[name])
    ok = exo_ctrl.mocap.readers.read_c3d(by_name["c3d_valid.c3d"])
    assert ok.positions.shape == (200, 3, 3) and ok.names == ("A", "B", "C")


def test_estimator_file_errors_say_what_is_wrong(corpus):
    """Pickle, UTF-16, deep nesting, NaN literal, head_target.y = 1e300, a FIFO: each named."""
    by_name = {p.name: p for p, _k, _e in corpus}
    for name, part in (("json_pickle.json", "not UTF-8"), ("json_utf16.json", "not UTF-8"),
                       ("json_deep.json", "deeper than 16"), ("json_nan_literal.json", "NaN"),
                       ("json_head_y_1e300.json", "|x| <= 2 m"),
                       ("json_duplicate_key.json", "duplicate key"),
                       ("json_too_big.json", "bytes")):
        with pytest.raises(ParameterFileError, match=None) as err:
            exo_ctrl.SwivelEstimator.load(by_name[name])
        assert part in str(err.value), (name, str(err.value))
    fifo = next(p for p, k, _e in corpus if k == "json" and p.name == "fifo.json")
    with pytest.raises(ParameterFileError, match="not a regular file"):
        exo_ctrl.SwivelEstimator.load(fifo)


def test_units_contradicted_by_segment_lengths_name_the_file():
    """Millimetre values under a units row of "m" give a 272 m forearm: an error naming the file."""
    from exo_ctrl.mocap.anatomy import ArmTrajectory, segment_lengths

    n = 10
    S = np.zeros((n, 3))
    E = np.tile([0.0, 0.0, -300.0], (n, 1))
    W = np.tile([272.0, 0.0, -300.0], (n, 1))
    traj = ArmTrajectory(np.arange(n) / 100.0, S, E, W, np.tile(np.eye(3), (n, 1, 1)),
                         S.copy(), np.ones(n, dtype=bool), {}, source="trial_m.csv")
    with pytest.raises(DataFormatError, match=r"trial_m.csv: the upper arm .* 300 m"):
        segment_lengths([traj])
    ok = ArmTrajectory(np.arange(n) / 100.0, S, E / 1000.0, W / 1000.0, traj.R_lab_hand,
                       S.copy(), traj.valid, {}, source="trial_mm.csv")
    lengths = segment_lengths([ok])
    assert lengths.upper_arm_length == pytest.approx(0.3)
    assert lengths.forearm_length == pytest.approx(0.272)
