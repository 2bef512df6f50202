"""The dataset layer on real recordings: frames, labels, the /tmp cache and the protocols."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import exo_ctrl
from exo_ctrl.estimation.dataset import (
    SwivelInputs,
    load_swivel_dataset,
    read_participants_csv,
)
from exo_ctrl.swivel import swivel_from_points


@pytest.fixture(scope="module")
def adl(data_dir, tmp_path_factory):
    """ADL002 and ADL004, right arm, through a fresh cache folder (loaded twice: cold, warm)."""
    cache = tmp_path_factory.mktemp("cache")
    cold = load_swivel_dataset(data_dir / "ue_adl", ["ADL002", "ADL004"], cache_dir=cache)
    warm = load_swivel_dataset(data_dir / "ue_adl", ["ADL002", "ADL004"], cache_dir=cache)
    return cold, warm, cache


def test_cache_gives_the_same_arrays(adl):
    """The cached .npz under the cache folder reproduces every array and person exactly."""
    cold, warm, cache = adl
    assert len(list(cache.rglob("*.npz"))) == 2
    for f in dataclasses.fields(cold):
        a, b = getattr(cold, f.name), getattr(warm, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b, f.name


def test_frames_labels_and_persons(adl, data_dir):
    """Every kept frame's swivel is Eq. 6 of its centres; labels, persons and sheet agree."""
    ds = adl[0]
    assert ds.participants == ["ADL002", "ADL004"]
    assert set(ds.task.tolist()) == set("FADC") and set(ds.trial.tolist()) == {1, 2, 3, 4, 5}
    assert np.allclose(swivel_from_points(ds.p_shoulder, ds.p_elbow, ds.p_wrist), ds.phi,
                       atol=1e-12)
    sheet = read_participants_csv(data_dir / "ue_adl" / "participants.csv")
    assert ds.persons["ADL002"].height == sheet["ADL002"][0]
    assert 0.2 < ds.persons["ADL004"].upper_arm_length < 0.35
    assert np.all(np.isfinite(ds.theta_wrist))
    fields = {f.name for f in dataclasses.fields(SwivelInputs)}
    assert not fields & {"participant", "task", "trial", "phi", "p_elbow"}


def test_protocol_masks(adl):
    """first-fifth: the first 20 % of each recording; trial1 and zero-shot: trial 1."""
    ds = adl[0]
    m = ds.calibration_mask("first-fifth")
    for s in np.unique(ds.sequence)[:6]:
        k = ds.sequence == s
        T = ds.trial_frames[k][0]
        assert np.array_equal(m[k], ds.frame[k] < round(0.2 * T))
    assert np.array_equal(ds.calibration_mask("trial1"), ds.trial == 1)
    assert np.array_equal(ds.calibration_mask("zero-shot"), ds.trial == 1)
    with pytest.raises(exo_ctrl.InvalidInputError, match="protocol"):
        ds.calibration_mask("half")


def test_missing_folder_and_bad_sheet_are_data_format_errors(data_dir, tmp_path):
    """A missing participant folder or a malformed sheet: DataFormatError."""
    with pytest.raises(exo_ctrl.exceptions.DataFormatError, match="not found"):
        load_swivel_dataset(data_dir / "ue_adl", ["ADL099"])
    with pytest.raises(exo_ctrl.exceptions.DataFormatError, match="participant sheet"):
        read_participants_csv(tmp_path / "participants.csv")
    (tmp_path / "participants.csv").write_text("participant,height_m,weight_kg\nX1,1.7,70\n")
    with pytest.raises(exo_ctrl.exceptions.DataFormatError, match="not found"):
        load_swivel_dataset(tmp_path, ["X1"])
    (tmp_path / "participants.csv").write_text("participant,height_m,weight_kg\nX1,tall,70\n")
    with pytest.raises(exo_ctrl.exceptions.DataFormatError, match="bad height"):
        read_participants_csv(tmp_path / "participants.csv")
