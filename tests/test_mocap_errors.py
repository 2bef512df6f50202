"""Every error path of the mocap and delta_phi code raises its exo_ctrl exception."""

from __future__ import annotations

import numpy as np
import pytest

from exo_ctrl.estimation.orientation import (
    WristRange,
    availability,
    fit_orientation_offset,
)
from exo_ctrl.exceptions import DataFormatError, InvalidInputError
from exo_ctrl.mocap.anatomy import hand_axes, segment_lengths, side_prefix
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_c3d, read_vicon_csv
from exo_ctrl.mocap.ue_adl import list_trials, load_participant_arm

GOOD = ("\ufeffTrajectories\n100\n,,S:A,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n"
        "1,0,1,2,3\n2,0,4,5,6\n")


@pytest.mark.parametrize("old, new, match", [
    ("100\n", "fast\n", "rate"),
    ("100\n", "0\n", "rate"),
    ("Frame,Sub Frame,X,Y,Z", "Time,X,Y,Z", "line 4"),
    (",,S:A,,", ",,,,", "label"),
    ("1,0,1,2,3\n2,0,4,5,6\n", "", "no data rows"),
    ("2,0,4,5,6", ",0,4,5,6", "Frame column"),
])
def test_csv_header_errors(tmp_path, old, new, match):
    """Bad rate, header, label, no rows or an empty Frame cell raise DataFormatError."""
    p = tmp_path / "f.csv"
    p.write_text(GOOD, encoding="utf-8")
    assert read_vicon_csv(p).n_frames == 2
    p.write_text(GOOD.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(DataFormatError, match=match):
        read_vicon_csv(p)


def test_c3d_missing_file(tmp_path):
    """A missing C3D file raises DataFormatError."""
    with pytest.raises(DataFormatError, match="not found"):
        read_c3d(tmp_path / "none.c3d")


def test_marker_set_time_shape():
    """A time vector of the wrong length is rejected."""
    with pytest.raises(DataFormatError, match="time"):
        MarkerSet(("A",), np.zeros(2), np.zeros((3, 1, 3)), 100.0)


def test_anatomy_errors():
    """Unknown side, parallel styloid line and no valid frame raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match="side"):
        side_prefix("middle")
    W = np.zeros(3)
    with pytest.raises(InvalidInputError, match="parallel"):
        hand_axes(W, W - [0, 0, 0.1], W + [0, 0, 0.02], W - [0, 0, 0.01], "right")
    with pytest.raises(InvalidInputError, match="no valid frame"):
        segment_lengths([])


def test_layout_errors(tmp_path, data_dir):
    """An empty participant folder or absent trial numbers raise DataFormatError."""
    (tmp_path / "P9").mkdir()
    with pytest.raises(DataFormatError, match="no trial files"):
        list_trials(tmp_path, "P9")
    with pytest.raises(DataFormatError, match="no right trials"):
        load_participant_arm(data_dir / "ue_adl", "ADL001", "right", trials=[9])


def test_orientation_argument_errors(rng):
    """Bad wrist ranges, weights, shapes, region joints and bounds raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match="half ranges"):
        WristRange((0, 0, 0), (1.0, 0.0, 1.0))
    wr = WristRange((0, 0, 0), (1.0, 1.0, 1.0))
    with pytest.raises(InvalidInputError, match="weights"):
        availability(np.zeros(3), [1.0, 2.0], wr)
    th = rng.uniform(-1, 1, (50, 3))
    p = rng.uniform(-1, 0, 50)
    with pytest.raises(InvalidInputError, match="shape"):
        fit_orientation_offset(th, p[:10], p, wr)
    with pytest.raises(InvalidInputError, match="region_joint"):
        fit_orientation_offset(th, p, p + 0.1 * rng.standard_normal(50), wr, region_joint=3)
    with pytest.raises(InvalidInputError, match="phi_bounds"):
        fit_orientation_offset(th, p, p + 0.1 * rng.standard_normal(50), wr,
                               phi_bounds=(1.0, -1.0))
    model, _ = fit_orientation_offset(th, p, p + 0.1 * rng.standard_normal(50), wr)
    with pytest.raises(InvalidInputError, match="phi_ref"):
        model.predict(np.zeros(7), th)
