"""Tests of exo_ctrl.mocap.body_frame: construction, missing markers, and invariance of the
whole pipeline under a rigid motion of a recording about the vertical."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _scripts import load_script
from scipy.spatial.transform import Rotation

from exo_ctrl import load_arm
from exo_ctrl.exceptions import BodyFrameMissing, MarkerMissing
from exo_ctrl.mocap.body_frame import (
    BODY_MARKERS,
    LEFT_ACROMION,
    RIGHT_ACROMION,
    body_frame,
    calibrate_body,
)
from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_vicon_csv
from exo_ctrl.mocap.ue_adl import load_participant_arm

#: Cluster shape about its centroid [m] (a 4-marker plate).
_PLATE = np.array([[0.02, 0.01, 0.0], [-0.02, 0.01, 0.0], [-0.02, -0.01, 0.005],
                   [0.02, -0.01, -0.005]])


def _torso_markers(R_lab_torso, p_lab_origin, tilt_back):
    """STRN + acromion clusters of an upright torso turned by R (N, 3, 3), origin (N, 3).

    In the torso's frame (x forward, y left, z up): STRN at 0, acromia 0.18 m to each side,
    ``tilt_back`` describes how far behind (x) and above (z) the sternum they sit.
    """
    back, above = tilt_back
    pts = {"STRN": np.zeros(3)}
    for names, side in ((RIGHT_ACROMION, -1.0), (LEFT_ACROMION, 1.0)):
        c = np.array([-back, side * 0.18, above])
        for n, d in zip(names, _PLATE, strict=True):
            pts[n] = c + d
    names = tuple(pts)
    P = np.stack([np.einsum("nij,j->ni", R_lab_torso, pts[n]) + p_lab_origin for n in names], 1)
    return MarkerSet(names, np.arange(P.shape[0]) / 100.0, P, 100.0, "synthetic")


def test_body_frame_recovers_a_known_torso(rng):
    """Markers of a torso at known poses: the body frame is that pose, z up in the static."""
    static = _torso_markers(np.eye(3)[None].repeat(10, 0), np.zeros((10, 3)), (0.08, 0.06))
    calib = calibrate_body(static)
    assert np.degrees(calib.tilt) == pytest.approx(np.degrees(np.arctan2(0.08, 0.06)), abs=1e-9)
    R = Rotation.random(50, random_state=7).as_matrix()
    t = rng.uniform(-2, 2, (50, 3))
    bf = body_frame(_torso_markers(R, t, (0.08, 0.06)), calib)
    assert bf.valid.all()
    np.testing.assert_allclose(bf.R_lab_body, R, atol=1e-12)
    np.testing.assert_allclose(bf.p_lab_origin, t, atol=1e-12)
    np.testing.assert_allclose(bf.gravity(), np.einsum("nji,j->ni", R, [0, 0, -1]), atol=1e-12)


def test_missing_body_markers_raise_naming_them():
    """An absent STRN, or an acromion cluster gone in 30 % of frames, raises BodyFrameMissing."""
    m = _torso_markers(np.eye(3)[None].repeat(20, 0), np.zeros((20, 3)), (0.08, 0.06))
    calib = calibrate_body(m)
    keep = [i for i, n in enumerate(m.names) if n != "STRN"]
    cut = MarkerSet(tuple(m.names[i] for i in keep), m.time, m.positions[:, keep], 100.0,
                    "cut.csv")
    with pytest.raises(BodyFrameMissing, match="STRN.*cut.csv|cut.csv.*STRN") as exc:
        body_frame(cut, calib)
    assert exc.value.names == ("STRN",) and isinstance(exc.value, MarkerMissing)
    with pytest.raises(BodyFrameMissing, match="STRN"):
        calibrate_body(cut)
    P = np.array(m.positions)
    for n in ("LSHO1", "LSHO2"):
        P[:6, m.names.index(n)] = np.nan
    with pytest.raises(BodyFrameMissing, match=r"30\.0 %.*LSHO1, LSHO2") as exc:
        body_frame(m.with_positions(P), calib)
    assert exc.value.names == ("LSHO1", "LSHO2") and exc.value.fraction == pytest.approx(0.3)
    P[:6] = np.array(m.positions)[:6]
    P[:2, m.names.index("LSHO3")] = np.nan  # 2 of 20 frames with half a cluster: flagged only
    P[:2, m.names.index("LSHO1")] = np.nan
    P[:2, m.names.index("LSHO2")] = np.nan
    bf = body_frame(m.with_positions(P), calib)
    assert bf.valid.sum() == 18 and np.isnan(bf.R_lab_body[:2]).all()


def _write_vicon_csv(m: MarkerSet, path: Path) -> None:
    """A Vicon trajectories CSV (mm, full precision) that read_vicon_csv reads back."""
    T, M, _ = m.positions.shape
    lines = ["\ufeffTrajectories", f"{m.rate:g}",
             ",," + ",".join(f"ADL001:{n},," for n in m.names)[:-1],
             "Frame,Sub Frame," + ",".join(["X,Y,Z"] * M), ",," + ",".join(["mm"] * (3 * M))]
    mm = m.positions.reshape(T, 3 * M) * 1000.0
    for k in range(T):
        lines.append(f"{k + 1},0," + ",".join("" if np.isnan(x) else repr(float(x))
                                              for x in mm[k]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _copy_participant(src: Path, dst: Path, R: np.ndarray, t: np.ndarray,
                      files: list[str]) -> None:
    dst.mkdir(parents=True)
    for f in files:
        m = read_vicon_csv(src / f)
        _write_vicon_csv(m.with_positions(m.positions @ R.T + t), dst / f)


@pytest.fixture(scope="module")
def turned_recordings(data_dir, tmp_path_factory):
    """ADL001 right arm, forward reach and drinking, trials 1-2: as recorded (re-written) and
    turned by 137 deg about the vertical and shifted by (1.3, -2.1, 0.4) m."""
    src = data_dir / "ue_adl" / "ADL001"
    files = ["ADL001_static.csv"] + [f"ADL001{t}R{k}.csv" for t in "FD" for k in (1, 2)]
    root = tmp_path_factory.mktemp("turned")
    R = Rotation.from_euler("z", 137, degrees=True).as_matrix()
    _copy_participant(src, root / "orig" / "ADL001", np.eye(3), np.zeros(3), files)
    _copy_participant(src, root / "turned" / "ADL001", R, np.array([1300.0, -2100.0, 400.0]) / 1e3,
                      files)
    return root / "orig", root / "turned", R


def test_turned_recording_gives_identical_body_frame_and_joint_angles(turned_recordings):
    """Body-frame quantities and human joint angles do not change under a turn and shift."""
    orig, turned, R = turned_recordings
    pa = [load_participant_arm(d, "ADL001", "right", tasks=["F"], trials=[1]) for d in
          (orig, turned)]
    bf0, bf1 = pa[0].trials[0].arm.body, pa[1].trials[0].arm.body
    np.testing.assert_allclose(bf1.R_lab_body, np.einsum("ij,njk->nik", R, bf0.R_lab_body),
                               atol=1e-9)
    assert pa[0].lengths.upper_arm_length == pytest.approx(pa[1].lengths.upper_arm_length,
                                                           abs=1e-9)
    arm = load_arm(upper_arm_length=pa[0].lengths.upper_arm_length,
                   forearm_length=pa[0].lengths.forearm_length)
    fr = [to_arm_frame(p.trials[0].arm, arm) for p in pa]
    for name in ("p_world_elbow", "p_world_wrist", "p_world_chest", "R_world_hand", "down",
                 "swivel"):
        np.testing.assert_allclose(getattr(fr[1], name), getattr(fr[0], name), atol=1e-9,
                                   err_msg=name)
    q = [human_joint_angles(arm, f).q for f in fr]
    assert np.isfinite(q[0]).all()
    np.testing.assert_allclose(q[1], q[0], atol=1e-9)
    # the lab frame is not invariant: the same arm seen from a lab the person does not face
    lab = [human_joint_angles(arm, to_arm_frame(p.trials[0].arm, arm, frame="lab")).q
           for p in pa]
    assert np.nanmax(np.abs(lab[1] - lab[0])) > 0.1


def test_turned_recording_gives_identical_estimates(turned_recordings, tmp_path):
    """evaluate_swivel (body frame, the default): phi_ref and phi_fin identical to 1e-9 deg."""
    mod = load_script("evaluate_swivel")
    orig, turned, R = turned_recordings
    res = []
    for k, d in enumerate((orig, turned)):
        out = tmp_path / f"{k}.json"
        assert mod.main(["--data", str(d), "--participant", "ADL001", "--tasks", "FD",
                         "--calibrate-on-trials", "1", "--json", str(out)]) == 0
        res.append(json.loads(out.read_text()))
    for key in ("phi_ref_mae_deg", "phi_fin_mae_deg", "phi_ref_default_po_mae_deg",
                "constant_mae_deg"):
        assert res[1]["overall"][key] == pytest.approx(res[0]["overall"][key], abs=1e-9), key
    assert res[0]["overall"]["frames"] == res[1]["overall"]["frames"] > 0
    f0, f1 = (np.array(r["body_frame"]["forward_world"]) for r in res)
    np.testing.assert_allclose(f1, R @ f0, atol=1e-9)
    np.testing.assert_allclose(res[1]["human_angles"]["p999_deg"],
                               res[0]["human_angles"]["p999_deg"], atol=1e-7)
    assert set(BODY_MARKERS) <= set(read_vicon_csv(turned / "ADL001" / "ADL001FR1.csv").names)


def _mirror_name(name: str) -> str:
    """RSHO1 <-> LSHO1; STRN unchanged."""
    return {"R": "L", "L": "R"}.get(name[:1], name[:1]) + name[1:] if name[:1] in "RL" else name


def test_mirrored_right_arm_gives_the_same_joint_angles_on_the_left_model(data_dir, tmp_path):
    """ADL001's right forward reach mirrored in the lab's sagittal plane (X -> -X, R <-> L
    markers) is a left arm: on the left UL-EXO7 (the mirror image with the same q,
    urdf/README.md) it gives the right arm's joint angles, hand twist negated. The left-arm
    path (hand frame, landmarks, flexion axis, body frame, IK) has no sign or handedness of
    its own: the left arms' wrist excursions come from their markers."""
    src = data_dir / "ue_adl" / "ADL001"
    dst = tmp_path / "ADL001"
    dst.mkdir()
    for f, g in (("ADL001_static.csv", "ADL001_static.csv"), ("ADL001FR1.csv", "ADL001FL1.csv")):
        m = read_vicon_csv(src / f)
        P = m.positions * np.array([-1.0, 1.0, 1.0])
        _write_vicon_csv(MarkerSet(tuple(_mirror_name(n) for n in m.names), m.time, P, m.rate),
                         dst / g)
    q, tw = [], []
    for d, side in ((data_dir / "ue_adl", "right"), (tmp_path, "left")):
        pa = load_participant_arm(d, "ADL001", side, tasks=["F"], trials=[1])
        arm = load_arm(side=side, upper_arm_length=pa.lengths.upper_arm_length,
                       forearm_length=pa.lengths.forearm_length)
        q.append(human_joint_angles(arm, to_arm_frame(pa.trials[0].arm, arm)).q)
        tw.append(pa.calibration.hand_twist)
    assert np.isfinite(q[0]).all()
    np.testing.assert_allclose(q[1], q[0], atol=1e-9)
    assert tw[1].twist_deg == pytest.approx(-tw[0].twist_deg, abs=1e-9)
    assert tw[1].thumb_deg == pytest.approx(-tw[0].thumb_deg, abs=1e-9)


def test_left_wrist_with_misplaced_styloids_stays_in_range(data_dir):
    """ADL004's left styloid markers sit about 46 deg off the hand that its thumb and hand
    cluster agree on; with the styloid line alone its drinking read up to 85 deg of radial
    deviation (37 % of the frames inside the limits). The hand twist outvotes them."""
    pa = load_participant_arm(data_dir / "ue_adl", "ADL004", "left", tasks=["D"], trials=[1])
    tw = pa.calibration.hand_twist
    assert abs(tw.thumb_deg - tw.cluster_deg) < 15.0  # the two hand references agree
    assert abs(tw.twist_deg) > 30.0                    # ... and not with the styloid line
    arm = load_arm(side="left", upper_arm_length=pa.lengths.upper_arm_length,
                   forearm_length=pa.lengths.forearm_length)
    h = human_joint_angles(arm, to_arm_frame(pa.trials[0].arm, arm))
    assert h.solved.mean() > 0.99
    assert h.within_limits[h.solved].mean() > 0.9
    assert np.percentile(np.degrees(h.q[h.solved, 6]), 1) > -40.0
