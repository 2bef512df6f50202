"""Tests of Kabsch registration, SCoRE and the joint-centre reconstruction (exo_ctrl.mocap)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exo_ctrl.exceptions import InvalidInputError, MarkerMissing, SolverError
from exo_ctrl.mocap.anatomy import (
    HAND_CLUSTER_AZIMUTH_DEG,
    THUMB_AZIMUTH_DEG,
    gth_fallback,
    hand_axes,
    hand_twist,
    reconstruct_arm,
    rot_z,
    static_calibration,
)
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_vicon_csv
from exo_ctrl.mocap.rigid import register_cluster
from exo_ctrl.mocap.score import carry_center, score_center
from exo_ctrl.mocap.ue_adl import TASKS, list_trials, load_participant_arm


def _poses(rng, n):
    R = Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()
    t = rng.uniform(-1, 1, size=(n, 3))
    return R, t


def test_kabsch_recovers_known_rigid_motion(rng):
    """Noise-free rigid motion of a cluster is recovered exactly, with zero residual."""
    ref = rng.uniform(-0.05, 0.05, size=(4, 3))
    R, t = _poses(rng, 200)
    P = np.einsum("nij,mj->nmi", R, ref) + t[:, None]
    fit = register_cluster(ref, P)
    np.testing.assert_allclose(fit.R, R, atol=1e-10)
    np.testing.assert_allclose(fit.t, t, atol=1e-10)
    assert fit.rms.max() < 1e-12 and fit.valid.all()
    np.testing.assert_allclose(np.linalg.det(fit.R), 1.0, atol=1e-12)
    lm = np.array([0.1, 0.2, -0.3])
    np.testing.assert_allclose(fit.apply(lm), R @ lm + t, atol=1e-10)


def test_kabsch_residual_reports_noise_and_handles_missing(rng):
    """Marker noise shows in the residual; 3 markers suffice, 2 give no pose."""
    ref = rng.uniform(-0.05, 0.05, size=(4, 3))
    R, t = _poses(rng, 500)
    P = np.einsum("nij,mj->nmi", R, ref) + t[:, None] + 0.001 * rng.standard_normal((500, 4, 3))
    P[0, 2] = np.nan
    P[1, 1:3] = np.nan
    fit = register_cluster(ref, P)
    assert fit.valid[0] and fit.n_markers[0] == 3
    assert not fit.valid[1] and np.isnan(fit.R[1]).all()
    # E sum|residual|^2 = sigma^2 (3 M - 6) over M = 4 markers: RMS sqrt(1.5) sigma = 1.22 mm
    assert 1.12e-3 < np.sqrt(np.nanmean(fit.rms[2:] ** 2)) < 1.32e-3
    ang = np.linalg.norm(Rotation.from_matrix(np.einsum("nji,njk->nik", fit.R[2:], R[2:]))
                         .as_rotvec(), axis=1)
    assert np.median(np.degrees(ang)) < 3.0  # 1 mm noise on a cluster about 5 cm across


def test_kabsch_never_returns_a_reflection(rng):
    """A mirrored cluster still gets a proper rotation (det +1), with a non-zero residual."""
    ref = rng.uniform(-0.05, 0.05, size=(4, 3))
    fit = register_cluster(ref, ref * np.array([-1, 1, 1]))
    assert np.linalg.det(fit.R[0]) == pytest.approx(1.0)
    assert fit.rms[0] > 1e-3


def test_kabsch_rejects_bad_reference(rng):
    """Collinear or too small references and mismatched shapes raise InvalidInputError."""
    line = np.outer(np.arange(4), [1.0, 0, 0])
    with pytest.raises(InvalidInputError, match="collinear"):
        register_cluster(line, line[None])
    with pytest.raises(InvalidInputError):
        register_cluster(np.zeros((2, 3)), np.zeros((1, 2, 3)))
    with pytest.raises(InvalidInputError):
        register_cluster(rng.uniform(size=(4, 3)), np.zeros((5, 3, 3)))


def test_score_recovers_known_centre(rng):
    """Two segments joined by a ball joint: SCoRE finds the centre in both segment frames."""
    n = 300
    Ra, ta = _poses(rng, n)
    c_a, c_b = np.array([0.02, -0.1, 0.3]), np.array([-0.05, 0.15, 0.2])
    Rrel = Rotation.from_rotvec(rng.uniform(-1, 1, size=(n, 3))).as_matrix()
    Rb = np.einsum("nij,njk->nik", Ra, Rrel)
    # the centre coincides: Ra c_a + ta = Rb c_b + tb
    tb = np.einsum("nij,j->ni", Ra, c_a) + ta - np.einsum("nij,j->ni", Rb, c_b)

    def T(R, t):
        out = np.zeros((len(R), 4, 4))
        out[:, :3, :3], out[:, :3, 3], out[:, 3, 3] = R, t, 1
        return out

    res = score_center(T(Ra, ta), T(Rb, tb))
    np.testing.assert_allclose(res.c_a, c_a, atol=1e-10)
    np.testing.assert_allclose(res.c_b, c_b, atol=1e-10)
    assert res.rms < 1e-10
    np.testing.assert_allclose(carry_center(res, T(Ra, ta), T(Rb, tb)),
                               np.einsum("nij,j->ni", Ra, c_a) + ta, atol=1e-10)


def test_score_rejects_single_axis_motion(rng):
    """Rotation about one fixed axis leaves the centre undefined along it: SolverError."""
    n = 100
    Ra, ta = _poses(rng, n)
    Rrel = Rotation.from_rotvec(np.outer(rng.uniform(-1, 1, n), [0, 0, 1.0])).as_matrix()
    Tb = np.zeros((n, 4, 4))
    Tb[:, :3, :3] = np.einsum("nij,njk->nik", Ra, Rrel)
    Tb[:, :3, 3], Tb[:, 3, 3] = ta, 1
    Ta = Tb.copy()
    Ta[:, :3, :3] = Ra
    with pytest.raises(SolverError, match="ill-posed"):
        score_center(Ta, Tb)
    with pytest.raises(InvalidInputError):
        score_center(Ta[:2], Tb[:2])


def test_hand_axes_at_the_zero_pose_is_identity():
    """Right arm hanging, palm forward (x forward, y left, z up): the hand frame is the identity."""
    W = np.array([0.0, 0.0, -0.55])
    R = hand_axes(W, W + [0, 0, -0.08], W + [0, -0.03, 0], W + [0, 0.03, 0], "right")
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
    L = hand_axes(W, W + [0, 0, -0.08], W + [0, 0.03, 0], W + [0, -0.03, 0], "left")
    np.testing.assert_allclose(L, np.eye(3), atol=1e-12)
    with pytest.raises(InvalidInputError):
        hand_axes(W, W, W + [0, 1, 0], W, "right")


def _hand_references(R_true, W, side, thumb_err_deg=0.0, cluster_err_deg=0.0):
    """Thumb and hand-cluster markers of a hand whose true frame is R_true (columns), each at
    its usual azimuth about the hand's long axis (mirrored for the left) plus an error."""
    sign = 1.0 if side == "right" else -1.0

    def direction(az_deg):
        a = np.radians(az_deg)
        return R_true @ np.array([np.cos(a), np.sin(a), 0.0])

    thumb = W + 0.06 * direction(sign * THUMB_AZIMUTH_DEG + thumb_err_deg) - 0.03 * R_true[:, 2]
    n = direction(sign * HAND_CLUSTER_AZIMUTH_DEG + cluster_err_deg)  # dorsal plate normal
    u = np.cross(n, R_true[:, 2])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    centre = W + 0.04 * n - 0.05 * R_true[:, 2]
    plate = np.array([centre + a * u + b * v for a, b in
                      ((0.03, 0.02), (-0.03, 0.02), (-0.03, -0.02), (0.025, -0.025))])
    return thumb, plate


@pytest.mark.parametrize("side", ["right", "left"])
def test_hand_twist_outvotes_one_misplaced_reference(rng, side):
    """Styloids misplaced by 40 deg about the hand's axis: thumb and cluster outvote them and the
    corrected frame is the true one; a misplaced thumb (or cluster) is outvoted in turn."""
    R_true = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    W = rng.uniform(-1, 1, 3)
    for sty_err, th_err, cl_err, expect in ((40.0, 0.0, 0.0, -40.0), (0.0, 35.0, 0.0, 0.0),
                                            (0.0, 0.0, -30.0, 0.0), (-25.0, 0.0, 4.0, 25.0)):
        R_sty = R_true @ rot_z(np.radians(sty_err))  # the frame the styloid line gives
        thumb, plate = _hand_references(R_true, W, side, th_err, cl_err)
        tw = hand_twist(R_sty, W, thumb, plate, side)
        assert tw.thumb_deg == pytest.approx(th_err - sty_err, abs=1e-9)
        assert tw.cluster_deg == pytest.approx(cl_err - sty_err, abs=1e-9)
        assert tw.twist_deg == pytest.approx(expect, abs=1e-9)
        if cl_err == 0.0:
            np.testing.assert_allclose(R_sty @ rot_z(np.radians(tw.twist_deg)), R_true,
                                       atol=1e-12)
    tw = hand_twist(R_true, W, None, plate, side)
    assert tw.twist_deg == 0.0 and tw.thumb_deg is None and "thumb" in tw.note
    with pytest.raises(InvalidInputError, match="hand_cluster"):
        hand_twist(R_true, W, thumb, plate[:2], side)


def test_hand_twist_is_mirror_symmetric(rng):
    """The mirror image of a right hand (y -> -y) gives the opposite twist on the left."""
    M = np.diag([1.0, -1.0, 1.0])
    R_true = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    W = rng.uniform(-1, 1, 3)
    thumb, plate = _hand_references(R_true, W, "right", 12.0, -7.0)
    R_sty = R_true @ rot_z(np.radians(30.0))
    right = hand_twist(R_sty, W, thumb, plate, "right")
    left = hand_twist(M @ R_sty @ M, M @ W, M @ thumb, plate @ M, "left")
    assert left.twist_deg == pytest.approx(-right.twist_deg, abs=1e-9)
    assert left.thumb_deg == pytest.approx(-right.thumb_deg, abs=1e-9)
    assert left.cluster_deg == pytest.approx(-right.cluster_deg, abs=1e-9)


@pytest.mark.parametrize("side", ["right", "left"])
def test_real_participant_joint_centres(data_dir, side):
    """ADL001 each arm: SCoRE shoulder, U and L near 0.29 / 0.25 m, small spreads and residuals."""
    pa = load_participant_arm(data_dir / "ue_adl", "ADL001", side, tasks=["F", "D"],
                              trials=[1, 2])
    assert pa.shoulder.method == "score" and pa.shoulder.rms < 0.015
    assert 0.25 < pa.lengths.upper_arm_length < 0.33
    assert 0.21 < pa.lengths.forearm_length < 0.29
    assert pa.lengths.upper_arm_std < 0.01 and pa.lengths.forearm_std < 0.01
    for lt in pa.trials:
        assert lt.arm.valid.mean() > 0.99
        for c, rms in lt.arm.cluster_rms.items():
            assert np.nanmedian(rms) < 0.003, c
        R = lt.arm.R_lab_hand
        np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.eye(3)[None].repeat(
            len(R), 0), atol=1e-9)
        # both acromion-cluster centroids are kept: the means of RSHO1-4 and LSHO1-4
        for letter, p in (("R", lt.arm.p_right_acromion), ("L", lt.arm.p_left_acromion)):
            names = [f"{letter}SHO{i}" for i in range(1, 5)]
            np.testing.assert_allclose(p, lt.markers.markers(names).mean(axis=1))
        width = np.linalg.norm(lt.arm.p_right_acromion - lt.arm.p_left_acromion, axis=1)
        assert 0.2 < np.nanmedian(width) < 0.45  # a shoulder breadth
    fb = gth_fallback(pa.calibration)
    assert fb.method == "gth_offset"
    # the documented offset lands within 3 cm of the functional centre
    c_score = 0.5 * (pa.shoulder.c_sho + pa.shoulder.c_uar)
    assert np.linalg.norm(fb.c_uar - c_score) < 0.03


def test_real_elbow_flexion_tracks_the_authors_angles(data_dir):
    """Anatomical elbow flexion (in the plane normal to the functional flexion axis), aligned
    by the finger speed, follows the authors' elbow angle at r >= 0.99; its offset is about
    the static trial's flexion (their zero), within 8 deg."""
    from exo_ctrl.mocap.validation import agreement, align_trial

    pa = load_participant_arm(data_dir / "ue_adl", "ADL002", "right", tasks=["D", "F"],
                              trials=[1, 2])
    assert pa.elbow is not None and pa.elbow.epicondyle_angle_deg < 25.0
    al = [align_trial(lt.arm, lt.markers, lt.trial.path) for lt in pa.trials]
    assert min(a.speed_r for a in al) > 0.9
    a = agreement(np.concatenate([x.ours["elbow_flexion"] for x in al]),
                  np.concatenate([x.theirs["elbow_flexion"] for x in al]))
    assert a.r > 0.99 and a.rms_deg < 4.0
    assert abs(a.offset_deg - np.degrees(pa.static_elbow_flexion())) < 8.0
    pro = np.concatenate([x.ours["forearm_pronation"] for x in al])
    assert np.percentile(pro, 1) > 20.0 and np.percentile(pro, 99) < 160.0  # a forearm's range
    # their convention: the forearm segment's rotation from the static posture
    seg = agreement(np.concatenate([x.ours["elbow_flexion_segments"] for x in al]),
                    np.concatenate([x.theirs["elbow_flexion_segments"] for x in al]))
    assert seg.r > 0.995 and seg.rms_deg < a.rms_deg and abs(seg.offset_deg) < 5.0


def test_missing_markers_raise(data_dir, tmp_path):
    """A static trial without an epicondyle or a trial without STRN raises MarkerMissing."""
    static = read_vicon_csv(data_dir / "ue_adl" / "ADL001" / "ADL001_static.csv")
    keep = [i for i, n in enumerate(static.names) if n != "RLEP"]
    cut = MarkerSet(tuple(static.names[i] for i in keep), static.time,
                    static.positions[:, keep], static.rate, "cut_static.csv")
    with pytest.raises(MarkerMissing, match="RLEP.*cut_static"):
        static_calibration(cut, "right")
    calib = static_calibration(static, "right")
    trial = read_vicon_csv(data_dir / "ue_adl" / "ADL001" / "ADL001FR1.csv")
    keep = [i for i, n in enumerate(trial.names) if n != "STRN"]
    cut = MarkerSet(tuple(trial.names[i] for i in keep), trial.time, trial.positions[:, keep],
                    trial.rate, "cut_trial.csv")
    with pytest.raises(MarkerMissing, match="STRN"):
        reconstruct_arm(cut, calib, gth_fallback(calib))


def test_list_trials_layout(data_dir):
    """list_trials finds 5 trials per task and side, sorted F, A, D, C."""
    trials = list_trials(data_dir / "ue_adl", "ADL002", "left")
    assert len(trials) == 20 and [t.task for t in trials[::5]] == list(TASKS)
    assert all(t.side == "left" for t in trials)
