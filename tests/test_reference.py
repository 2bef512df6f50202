"""Tests of exo_ctrl.estimation.reference: phi_ref (Eqs 26-28), the head target (Eq. 38), Eq. 39."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exo_ctrl.estimation.reference import (
    HEAD_Y_RANGE,
    HEAD_Z_RANGE,
    R_WORLD_CHEST_UPRIGHT,
    HeadTarget,
    ReferenceFlag,
    chest_rotation,
    chest_rotation_from_shoulders,
    fit_head_target,
    reference_swivel,
    reference_swivel_numeric,
    reference_swivel_scalar,
    sample_reaching_workspace,
)
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError
from exo_ctrl.manipulability import build_human_arm
from exo_ctrl.swivel import SwivelFlag, elbow_circle, swivel_frame, swivel_from_points

U, L = 0.29, 0.25


def wrap(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return np.mod(x + np.pi, 2 * np.pi) - np.pi


def test_closed_form_matches_numeric_argmax_10000(rng):
    """On 10,000 reaching geometries Eq. 28 (sign by the criterion) equals Eq. 26's argmax."""
    diffs, flips, printed_err = [], 0, []
    for U_, L_ in ((0.26, 0.22), (0.29, 0.25), (0.32, 0.26), (0.34, 0.30)):
        s = sample_reaching_workspace(2500, rng, U_, L_)
        phi, fl = reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U_, L_,
                                   return_flags=True)
        phin, _ = reference_swivel_numeric(s.p_shoulder, s.p_wrist, s.p_target, U_, L_, grid=36)
        assert not np.any(fl & ReferenceFlag.AMBIGUOUS)
        diffs.append(wrap(phi - phin))
        # which of the two coplanar elbows won: the f' one (away from the target) or not
        n, u, v, _ = swivel_frame(s.p_shoulder, s.p_wrist)
        f = s.p_wrist - s.p_target
        fp = f - np.einsum("ij,ij->i", f, n)[:, None] * n
        phi0 = np.arctan2(np.einsum("ij,ij->i", fp, v), np.einsum("ij,ij->i", fp, u))
        flips += int(np.count_nonzero(np.abs(wrap(phi - phi0)) > 1.0))
        printed_err.append(np.abs(wrap(-phi0 - phin)))  # the printed Eq. 28: -phi0
    d = np.abs(np.concatenate(diffs))
    assert d.size == 10000
    assert np.max(d) < 2e-6
    pe = np.concatenate(printed_err)
    print(f"closed form - numeric argmax over {d.size}: median {np.median(d):.2e}, p99 "
          f"{np.percentile(d, 99):.2e}, max {d.max():.2e} rad; elbow toward the target in "
          f"{flips}; printed Eq. 28 off by > 1 deg in {np.count_nonzero(pe > np.radians(1))}")


def test_argmax_is_coplanar_and_flipped_branch():
    """At phi_ref plane S contains Pm; with the hand beyond the head along n the elbow faces Pm."""
    S = np.zeros(3)
    W = np.array([0.0, 0.14, 0.20])  # hand raised medially above the shoulder (combing)
    P = np.array([-0.05, 0.18, 0.25])  # head target beyond it along n
    f = W - P
    assert np.dot(f, W - S) < 0  # the case where the f' elbow is the wrong one
    phi, fl = reference_swivel(S, W, P, U, L, return_flags=True)
    phin, _ = reference_swivel_numeric(S, W, P, U, L)
    assert abs(wrap(phi - phin)) < 2e-6 and fl == 0
    E = elbow_circle(S, W, U, L).elbow(phi)
    normal = np.cross(E - S, W - S)
    assert abs(np.dot(normal / np.linalg.norm(normal), P - S)) < 1e-12
    # the elbow is on the target's side of the shoulder-wrist line
    n = (W - S) / np.linalg.norm(W - S)
    side = lambda p: (p - S) - np.dot(p - S, n) * n  # noqa: E731
    assert np.dot(side(E), side(P)) > 0


def test_scalar_matches_batched(rng):
    """The math-on-floats path gives the batched result and flags, degenerate rows included."""
    s = sample_reaching_workspace(500, rng)
    S, W, P = s.p_shoulder.copy(), s.p_wrist.copy(), s.p_target.copy()
    W[0] = S[0] + [0.0, 0.0, -0.4]  # axis along down
    W[1] = S[1]  # wrist at the shoulder
    P[2] = S[2] + 0.3 * (W[2] - S[2])  # target on the shoulder-wrist line
    W[3] = S[3] + [0.7, 0.0, 0.0]  # unreachable
    W[4] = S[4] + [0.05, 0.0, -0.5]  # ill-conditioned
    for side in ("away", "criterion"):
        phi, fl = reference_swivel(S, W, P, U, L, return_flags=True, elbow_side=side)
        for k in range(S.shape[0]):
            pk, fk = reference_swivel_scalar(tuple(S[k]), tuple(W[k]), tuple(P[k]), U, L,
                                             elbow_side=side)
            assert abs(pk - phi[k]) < 1e-12 and fk == fl[k], (side, k)
    assert fl[0] & ReferenceFlag.AXIS_ALONG_DOWN and fl[1] & ReferenceFlag.WRIST_AT_SHOULDER
    assert fl[2] & ReferenceFlag.TARGET_ON_AXIS and phi[2] == 0.0
    assert fl[3] & ReferenceFlag.UNREACHABLE and fl[4] & ReferenceFlag.ILL_CONDITIONED
    assert np.all(np.isfinite(phi)) and np.all((phi > -np.pi) & (phi <= np.pi))


def test_reach_flags_match_elbow_circle(rng):
    """STRETCHED and UNREACHABLE bits agree with elbow_circle's (batched and scalar paths)."""
    S = np.zeros((400, 3))
    dirs = rng.normal(size=(400, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    D = np.concatenate([rng.uniform(0.0, 0.7, 396), [U + L, U - L, 0.0, U + L + 1e-3]])
    W = D[:, None] * dirs
    P = np.array([0.0, 0.2, 0.1])
    _, fl = reference_swivel(S, W, P, U, L, return_flags=True)
    cf = elbow_circle(S, W, U, L).flags
    mask = int(ReferenceFlag.STRETCHED | ReferenceFlag.UNREACHABLE)
    np.testing.assert_array_equal(fl & mask, cf & mask)
    assert np.count_nonzero(fl & ReferenceFlag.STRETCHED) >= 3
    for k in range(396, 400):
        assert reference_swivel_scalar(S[k], W[k], P, U, L)[1] == fl[k]


def test_degenerate_and_tie_inputs():
    """Target at the wrist, on the axis, and a tie (f . n = 0) get defined values and flags."""
    S, W = np.zeros(3), np.array([0.3, -0.1, -0.2])
    phi, fl = reference_swivel(S, W, W, U, L, return_flags=True)
    assert phi == 0.0 and fl & ReferenceFlag.TARGET_ON_AXIS
    n = W / np.linalg.norm(W)
    perp = np.cross(n, [0.0, 0.0, 1.0])
    P = W + 0.2 * perp  # f normal to n: both coplanar elbows give the same criterion
    phi, fl = reference_swivel(S, W, P, U, L, return_flags=True)
    assert np.isfinite(phi) and fl & ReferenceFlag.AMBIGUOUS
    phin, crit = reference_swivel_numeric(S, W, P, U, L)
    E1 = elbow_circle(S, W, U, L).elbow(phi)
    normal = np.cross(E1 - S, W - S)
    assert abs(np.dot(normal, P - S)) < 1e-12  # the value chosen is one of the two optima


def test_ill_conditioned_flag_matches_swivel(rng):
    """The ILL_CONDITIONED bit is the swivel module's (|n . down| > ILL_CONDITIONED_COS)."""
    s = sample_reaching_workspace(3000, rng)
    _, fl = reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U, L, return_flags=True)
    _, sf = swivel_frame(s.p_shoulder, s.p_wrist)[:3], swivel_frame(s.p_shoulder, s.p_wrist)[3]
    np.testing.assert_array_equal(fl & ReferenceFlag.ILL_CONDITIONED,
                                  sf & SwivelFlag.ILL_CONDITIONED)
    assert int(ReferenceFlag.ILL_CONDITIONED) == int(SwivelFlag.ILL_CONDITIONED)


def test_invariances_and_broadcasting(rng):
    """phi_ref is unchanged by translations and rotations about down; single points broadcast."""
    s = sample_reaching_workspace(1000, rng)
    phi = reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U, L)
    t = rng.normal(size=3)
    c, sn = np.cos(0.7), np.sin(0.7)
    Rz = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    phi2 = reference_swivel(s.p_shoulder @ Rz.T + t, s.p_wrist @ Rz.T + t,
                            s.p_target @ Rz.T + t, U, L)
    np.testing.assert_allclose(wrap(phi2 - phi), 0.0, atol=1e-9)
    single = reference_swivel(s.p_shoulder, s.p_wrist, s.p_target[0], U, L)
    each = np.array([reference_swivel(s.p_shoulder[k], s.p_wrist[k], s.p_target[0], U, L)
                     for k in range(20)])
    np.testing.assert_allclose(single[:20], each, atol=1e-15)
    # a large batch spans several chunks
    big = sample_reaching_workspace(40000, rng)
    pb = reference_swivel(big.p_shoulder, big.p_wrist, big.p_target, U, L)
    ref = np.array([reference_swivel_scalar(big.p_shoulder[k], big.p_wrist[k],
                                            big.p_target[k], U, L)[0]
                    for k in range(0, 40000, 997)])
    np.testing.assert_allclose(pb[::997], ref, atol=1e-12)


def test_reference_errors():
    """Bad shapes, batch sizes, NaN, lengths, down, grid and tol raise InvalidInputError."""
    S, W, P = np.zeros(3), np.array([0.3, 0.0, -0.2]), np.array([0.0, 0.2, 0.1])
    with pytest.raises(InvalidInputError):
        reference_swivel(np.zeros(2), W, P, U, L)
    with pytest.raises(InvalidInputError, match="rows"):
        reference_swivel(np.zeros((3, 3)), np.ones((4, 3)), P, U, L)
    with pytest.raises(InvalidInputError):
        reference_swivel(S, [np.nan, 0, 0], P, U, L)
    with pytest.raises(InvalidInputError):
        reference_swivel(S, W, P, 0.0, L)
    with pytest.raises(InvalidInputError):
        reference_swivel(S, W, P, U, L, down=(0, 0, 0))
    with pytest.raises(InvalidInputError):
        reference_swivel_scalar(S, W, (0.0, np.inf, 0.0), U, L)
    with pytest.raises(InvalidInputError):
        reference_swivel_scalar(S, W, P, -1.0, L)
    with pytest.raises(InvalidInputError):
        reference_swivel_scalar(S, W, P, U, L, down=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError):
        reference_swivel_scalar(S, W, (1.0, 2.0), U, L)
    with pytest.raises(InvalidInputError):
        reference_swivel_numeric(S, W, P, U, L, grid=4)
    with pytest.raises(InvalidInputError):
        reference_swivel_numeric(S, W, P, U, L, tol=0.0)
    with pytest.raises(InvalidInputError, match="wrist"):
        reference_swivel_numeric(S, W, W, U, L)
    with pytest.raises(InvalidInputError):
        reference_swivel_numeric(S, W, P, U, L, human=build_human_arm(0.3, 0.3))
    with pytest.raises(InvalidInputError):
        sample_reaching_workspace(0, np.random.default_rng(0))


# --- head target --------------------------------------------------------------


def test_head_target_position(rng):
    """Pm = Pch + R Po (Eq. 38), Po in the sagittal plane: no component along the chest x axis."""
    ht = HeadTarget(-0.12, 0.30)
    C = rng.normal(size=(50, 3))
    P = ht.position(C)
    np.testing.assert_allclose(P - C, np.tile([-0.12, 0.0, 0.30], (50, 1)), atol=1e-15)
    R = chest_rotation(rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
    P2 = ht.position(C, R)
    np.testing.assert_allclose(np.einsum("ij,ij->i", P2 - C, R[:, :, 0]), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("nji,nj->ni", R, P2 - C), np.tile(ht.p_chest_target,
                                                                            (50, 1)), atol=1e-14)
    assert ht.position(C[0]).shape == (3,)


def test_chest_rotation():
    """chest_rotation gives x right, y forward, z up; the upright constant matches it."""
    R = chest_rotation([1.0, 0.1, 0.0], [0.0, 0.0, 2.0])
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) > 0
    np.testing.assert_allclose(chest_rotation([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                               R_WORLD_CHEST_UPRIGHT)
    with pytest.raises(InvalidInputError):
        chest_rotation([0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    with pytest.raises(InvalidInputError):
        chest_rotation([1.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def test_head_target_json_round_trip():
    """to_dict/from_dict round-trips through JSON text; the object is frozen and hashable."""
    ht = HeadTarget(-0.1, 0.25, R_world_chest=np.eye(3))
    back = HeadTarget.from_dict(json.loads(json.dumps(ht.to_dict())))
    assert back == ht and hash(back) == hash(ht)
    with pytest.raises(AttributeError):
        ht.y = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        ht.R_world_chest[0, 0] = 2.0


@pytest.mark.parametrize("bad", [
    [],
    {"type": "HeadTarget", "version": 1, "y": 0.1, "z": 0.2},
    {"type": "Other", "version": 1, "y": 0.1, "z": 0.2, "R_world_chest": np.eye(3).tolist()},
    {"type": "HeadTarget", "version": 2, "y": 0.1, "z": 0.2, "R_world_chest": np.eye(3).tolist()},
    {"type": "HeadTarget", "version": 1, "y": "a", "z": 0.2, "R_world_chest": np.eye(3).tolist()},
    {"type": "HeadTarget", "version": 1, "y": True, "z": 0.2, "R_world_chest": np.eye(3).tolist()},
    {"type": "HeadTarget", "version": 1, "y": float("nan"), "z": 0.2,
     "R_world_chest": np.eye(3).tolist()},
    {"type": "HeadTarget", "version": 1, "y": 0.1, "z": 0.2, "R_world_chest": [[1, 0], [0, 1]]},
    {"type": "HeadTarget", "version": 1, "y": 0.1, "z": 0.2,
     "R_world_chest": (2 * np.eye(3)).tolist()},
    {"type": "HeadTarget", "version": 1, "y": 0.1, "z": 0.2, "R_world_chest": np.eye(3).tolist(),
     "extra": 1},
])
def test_head_target_from_dict_rejects(bad):
    """Malformed saved head targets raise ParameterFileError."""
    with pytest.raises(ParameterFileError):
        HeadTarget.from_dict(bad)


def test_head_target_errors():
    """Non-numeric/non-finite offsets, non-rotations, mismatched batches raise InvalidInputError."""
    with pytest.raises(InvalidInputError):
        HeadTarget("x", 0.1)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError):
        HeadTarget(np.inf, 0.1)
    with pytest.raises(InvalidInputError):
        HeadTarget(0.0, 0.1, R_world_chest=np.zeros((2, 3, 3)))
    ht = HeadTarget(0.0, 0.1)
    with pytest.raises(InvalidInputError):
        ht.position(np.zeros((3, 3)), np.tile(np.eye(3), (4, 1, 1)))
    with pytest.raises(InvalidInputError):
        ht.position(np.zeros(3), np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidInputError):
        ht.position(np.zeros(3), np.eye(4))


# --- fitting Po -----------------------------------------------------------------


def synthetic_recording(n: int, rng: np.random.Generator, Po=(-0.12, 0.30), noise_deg=1.0,
                        R_chest=None):
    """Frames whose measured elbow is phi_ref(Po) + Gaussian noise, from a known head target."""
    s = sample_reaching_workspace(n, rng, U, L)
    C = s.p_shoulder + np.array([0.07, 0.18, -0.20]) + rng.normal(0, 0.003, (n, 3))
    P = HeadTarget(*Po).position(C, R_chest)
    phi = reference_swivel(s.p_shoulder, s.p_wrist, P, U, L)
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(
        phi + np.radians(noise_deg) * rng.normal(size=n))
    return s.p_shoulder, E, s.p_wrist, C


def test_fit_recovers_known_target(rng):
    """Data from a known Po with 1 deg swivel noise gives Po back within 5 mm (Eq. 39)."""
    S, E, W, C = synthetic_recording(30000, rng)
    fit = fit_head_target(S, E, W, C)
    err_mm = 1000 * np.hypot(fit.target.y + 0.12, fit.target.z - 0.30)
    assert err_mm < 5.0
    assert fit.window == (0, 6000) and fit.n_missing == 0
    assert fit.n_used + fit.n_ill_conditioned + fit.n_degenerate == 6000
    assert 0.6 < fit.error_deg < 1.0  # E|N(0, 1 deg)| = 0.80 deg
    assert fit.error_surface.shape == (fit.y_grid.size, fit.z_grid.size)
    assert fit.error <= fit.error_surface.min() + 1e-12
    print(f"Po recovered within {err_mm:.2f} mm; calibration error {fit.error_deg:.3f} deg; "
          f"{fit.n_ill_conditioned} ill-conditioned frames excluded")


def test_fit_error_equals_reference_swivel(rng):
    """The fit's error and error surface equal the mean |phi_act - reference_swivel| recomputed."""
    S, E, W, C = synthetic_recording(3000, rng, noise_deg=3.0)
    fit = fit_head_target(S, E, W, C, upper_arm_length=U, forearm_length=L, calibration_fraction=1)
    phi_act, fl = swivel_from_points(S, E, W, return_flags=True)
    use = (fl & (SwivelFlag.ILL_CONDITIONED | SwivelFlag.AXIS_ALONG_DOWN)) == 0

    def mean_err(ht):
        phi = reference_swivel(S[use], W[use], ht.position(C[use]), U, L)
        return np.mean(np.abs(wrap(phi_act[use] - phi)))

    assert abs(mean_err(fit.target) - fit.error) < 1e-12
    i, j = 3, 7
    assert abs(mean_err(HeadTarget(fit.y_grid[i], fit.z_grid[j])) - fit.error_surface[i, j]) < 1e-12


def test_fit_excludes_and_counts_frames(rng):
    """NaN frames and near-vertical shoulder-wrist lines are excluded and counted."""
    S, E, W, C = synthetic_recording(2000, rng)
    W = W.copy()
    E = E.copy()
    S[:10] = np.nan
    W[10:30] = S[10:30] + [0.02, 0.0, -0.5]
    E[10:30] = S[10:30] + [0.0, 0.0, -U]
    fit = fit_head_target(S, E, W, C, upper_arm_length=U, forearm_length=L)
    _, fl = swivel_from_points(S[10:400], E[10:400], W[10:400], return_flags=True)
    n_ill = int(np.count_nonzero(fl & (SwivelFlag.ILL_CONDITIONED | SwivelFlag.AXIS_ALONG_DOWN)))
    assert fit.n_missing == 10 and fit.n_ill_conditioned == n_ill >= 20
    assert fit.n_used == 400 - 10 - n_ill - fit.n_degenerate


def test_fit_with_per_frame_chest_rotation(rng):
    """With a torso turned 45 deg and per-frame chest frames, Po is still recovered."""
    n = 10000
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    R = np.tile(Rz @ R_WORLD_CHEST_UPRIGHT, (n, 1, 1))
    S, E, W, C = synthetic_recording(n, rng, R_chest=R)
    fit = fit_head_target(S, E, W, C, R)
    assert 1000 * np.hypot(fit.target.y + 0.12, fit.target.z - 0.30) < 5.0
    np.testing.assert_allclose(fit.target.R_world_chest, R[0], atol=1e-12)


def test_fit_errors(rng):
    """Bad windows, fractions, ranges, steps, shapes and too few frames raise InvalidInputError."""
    S, E, W, C = synthetic_recording(200, rng)
    for kwargs in ({"window": (5, 5)}, {"window": (0, 500)}, {"calibration_fraction": 0.0},
                   {"y_range": (0.1, -0.1)}, {"z_range": (0.0, np.nan)}, {"grid_step": 0.0}):
        with pytest.raises(InvalidInputError):
            fit_head_target(S, E, W, C, **kwargs)
    with pytest.raises(InvalidInputError, match="shape"):
        fit_head_target(S, E[:-1], W, C)
    with pytest.raises(InvalidInputError, match="usable"):
        fit_head_target(S, E, W, C, window=(0, 5))
    with pytest.raises(InvalidInputError):
        fit_head_target(S, E, W, C, np.tile(np.eye(3), (7, 1, 1)))
    with pytest.raises(InvalidInputError):
        fit_head_target(S, E, W, C, 2 * np.eye(3))


def test_left_arm_is_the_mirror_image(rng):
    """Mirroring a right-arm scene about the sagittal plane negates phi_ref (the left arm)."""
    s = sample_reaching_workspace(2000, rng)
    M = np.diag([1.0, -1.0, 1.0])
    phi = reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U, L)
    phim = reference_swivel(s.p_shoulder @ M, s.p_wrist @ M, s.p_target @ M, U, L)
    np.testing.assert_allclose(wrap(phim + phi), 0.0, atol=1e-9)
    phin, _ = reference_swivel_numeric(s.p_shoulder[:50] @ M, s.p_wrist[:50] @ M,
                                       s.p_target[:50] @ M, U, L, grid=24)
    np.testing.assert_allclose(wrap(phin - phim[:50]), 0.0, atol=2e-6)


def test_empty_batch():
    """A batch of zero frames gives empty results, not an error."""
    phi, fl = reference_swivel(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3), U, L,
                               return_flags=True)
    assert phi.shape == (0,) and fl.shape == (0,)


def test_evaluate_reference_script_smoke(tmp_path):
    """scripts/evaluate_reference.py runs on a small sample and writes its JSON and figure."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "evaluate_reference.py"
    spec = importlib.util.spec_from_file_location("evaluate_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    out = tmp_path / "r.json"
    assert mod.main(["--n", "40", "--grid", "24", "--exo-configs", "30", "--json", str(out),
                     "--plots", str(tmp_path)]) == 0
    res = json.loads(out.read_text())
    assert res["swivel"]["n"] == 40 and res["swivel"]["n_diff_above_1e-5_rad"] == 0
    assert res["exo_reference_shift"]["n"] == 30
    assert (tmp_path / "reference_swivel_check.png").is_file()


def test_bench_reference_smoke():
    """The reference benchmark module runs under scripts/bench.py --quick."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"
    import sys

    spec = importlib.util.spec_from_file_location("bench", path)
    mod = importlib.util.module_from_spec(spec)
    saved = sys.modules.get("bench")
    sys.modules["bench"] = mod
    try:
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
        assert mod.main(["--only", "reference", "--quick"]) == 0
    finally:
        if saved is None:
            sys.modules.pop("bench", None)
        else:
            sys.modules["bench"] = saved


def test_real_head_centre_lies_in_the_sagittal_search_region(data_dir):
    """Real head centre (ktk, 4 head markers) lies in the chest sagittal plane, in the Po region."""
    ezc3d = pytest.importorskip("ezc3d")
    from exo_ctrl.estimation.reference import DEFAULT_Y_RANGE, DEFAULT_Z_RANGE

    c = ezc3d.c3d(str(data_dir / "ktk" / "kinematics_tennis_serve.c3d"))
    labels = [name.split(":")[-1] for name in c["parameters"]["POINT"]["LABELS"]["value"]]
    pts = np.asarray(c["data"]["points"][:3]).transpose(2, 1, 0)  # frames, markers, xyz [m]

    def marker(name: str) -> np.ndarray:
        return pts[:, labels.index(name)]

    head = sum(marker(n) for n in ("LFHD", "RFHD", "LBHD", "RBHD")) / 4.0
    up = (marker("CLAV") + marker("C7")) / 2 - (marker("STRN") + marker("T10")) / 2
    forward = (marker("CLAV") + marker("STRN")) / 2 - (marker("C7") + marker("T10")) / 2
    R = chest_rotation(forward, up)
    po = np.einsum("nji,nj->ni", R, head - marker("STRN"))
    x, y, z = np.median(po, axis=0)
    assert abs(x) < 0.03  # Eq. 38's sagittal-plane assumption
    assert DEFAULT_Y_RANGE[0] < y < DEFAULT_Y_RANGE[1]
    assert DEFAULT_Z_RANGE[0] < z < DEFAULT_Z_RANGE[1]
    print(f"ktk head centre from STRN in the chest frame: x {x:+.3f}, y {y:+.3f}, z {z:+.3f} m")


def test_fit_at_the_region_boundary_and_nan_orientations(rng):
    """A true Po outside the region gives the nearest boundary point; all-NaN chest frames raise."""
    import warnings

    S, E, W, C = synthetic_recording(3000, rng, Po=(-0.12, 0.45), noise_deg=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = fit_head_target(S, E, W, C, z_range=(0.0, 0.40))
    assert abs(fit.target.z - 0.40) < 1e-9 and abs(fit.target.y + 0.12) < 0.02
    S, E, W, C = synthetic_recording(3000, rng, Po=(0.20, 0.30), noise_deg=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # -0.30 + 20 * 0.02 overshoots 0.10 in floating point
        fit = fit_head_target(S, E, W, C, y_range=(-0.30, 0.10))
    assert abs(fit.target.y - 0.10) < 1e-9 and fit.y_grid.max() <= 0.10
    R = np.full((3000, 3, 3), np.nan)
    with pytest.raises(InvalidInputError, match="usable"):
        fit_head_target(S, E, W, C, R)

_angle = st.floats(-np.pi, np.pi, allow_nan=False)


@settings(max_examples=150, deadline=None)
@given(az=_angle, el=st.floats(-1.4, 1.4), frac=st.floats(0.2, 0.99),
       px=st.floats(-0.4, 0.4), py=st.floats(-0.4, 0.4), pz=st.floats(-0.4, 0.5))
def test_property_coplanar_and_better_than_the_other_elbow(az, el, frac, px, py, pz):
    """For any reachable geometry plane S at phi_ref holds Pm and beats the other coplanar elbow."""
    from exo_ctrl.manipulability import lemma1_ellipsoid

    S = np.zeros(3)
    W = frac * (U + L) * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    P = np.array([px, py, pz])
    if np.linalg.norm(W - S) < abs(U - L) + 1e-3 or np.linalg.norm(P - W) < 1e-3:
        return
    phi, fl = reference_swivel(S, W, P, U, L, return_flags=True)
    assert np.isfinite(phi) and -np.pi < phi <= np.pi
    if fl & (ReferenceFlag.TARGET_ON_AXIS | ReferenceFlag.AXIS_ALONG_DOWN):
        return
    circ = elbow_circle(S, W, U, L)
    E, E2 = circ.elbow(phi), circ.elbow(phi + np.pi)
    normal = np.cross(E - S, W - S)
    # tolerance on the geometry's scale: a target within nanometres of S is on the plane
    scale = max(np.linalg.norm(P - S), np.linalg.norm(W - S))
    assert abs(np.dot(normal, P - S)) <= 1e-9 * np.linalg.norm(normal) * scale
    d = (P - W) / np.linalg.norm(P - W)
    crit = abs(np.dot(lemma1_ellipsoid(S, E, W).u1, d))
    other = abs(np.dot(lemma1_ellipsoid(S, E2, W).u1, d))
    assert crit >= other - 1e-12


def test_elbow_side_away_is_continuous_where_the_criterion_jumps():
    """Hand passing the head along n: "criterion" jumps by pi where the elbows tie, "away" not."""
    S = np.zeros(3)
    P = np.array([-0.05, 0.18, 0.25])
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    W = (1 - t) * np.array([0.30, 0.05, 0.0]) + t * np.array([0.0, 0.14, 0.20])
    crit = reference_swivel(S, W, P, U, L)
    away = reference_swivel(S, W, P, U, L, elbow_side="away")
    n, u, v, _ = swivel_frame(S, W)
    f = W - P
    np.testing.assert_allclose(away, np.arctan2(np.einsum("ij,ij->i", f, v),
                                                np.einsum("ij,ij->i", f, u)), atol=1e-12)
    fn = np.einsum("ij,ij->i", f, n)
    assert fn[0] > 0 > fn[-1]  # the hand passes the head along n
    np.testing.assert_allclose(wrap(crit - away)[fn > 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(wrap(crit - away))[fn < 0], np.pi, atol=1e-12)
    assert np.max(np.abs(wrap(np.diff(away)))) < 0.01
    assert np.max(np.abs(wrap(np.diff(crit)))) > 3.0
    for k in (0, 1500, 2000):
        assert reference_swivel_scalar(S, W[k], P, U, L, elbow_side="away")[0] == \
            pytest.approx(away[k], abs=1e-12)


def test_fit_away_recovers_target_and_bad_side_raises(rng):
    """fit_head_target(elbow_side="away") recovers Po from "away" data; unknown sides raise."""
    s = sample_reaching_workspace(8000, rng, U, L)
    C = s.p_shoulder + np.array([0.07, 0.18, -0.20])
    P = HeadTarget(-0.10, 0.25).position(C)
    phi = reference_swivel(s.p_shoulder, s.p_wrist, P, U, L, elbow_side="away")
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(phi + np.radians(1.0) *
                                                          rng.normal(size=8000))
    fit = fit_head_target(s.p_shoulder, E, s.p_wrist, C, elbow_side="away")
    assert 1000 * np.hypot(fit.target.y + 0.10, fit.target.z - 0.25) < 5.0
    for call in (lambda: reference_swivel(S0, W0, P0, U, L, elbow_side="toward"),
                 lambda: reference_swivel_scalar(S0, W0, P0, U, L, elbow_side="x"),
                 lambda: fit_head_target(s.p_shoulder, E, s.p_wrist, C, elbow_side="")):
        with pytest.raises(InvalidInputError, match="elbow_side"):
            call()


S0, W0, P0 = np.zeros(3), np.array([0.3, 0.0, -0.2]), np.array([0.0, 0.2, 0.1])


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s_ = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    if axis == "z":
        return np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])  # about x


def test_chest_from_shoulders_recovers_a_known_trunk(rng):
    """Acromions of a trunk turned (yaw) and leaning sideways (roll) give its frame back."""
    n = 500
    yaw = rng.uniform(-40.0, 40.0, n)
    roll = rng.uniform(-15.0, 15.0, n)
    # project world: x forward, y left, z up; the upright chest frame turned about z, then
    # rolled about its own forward axis (chest y = world x at yaw 0)
    R_true = np.stack([_rot("z", a) @ _rot("x", b) @ R_WORLD_CHEST_UPRIGHT
                       for a, b in zip(yaw, roll, strict=True)])
    mid = rng.normal(0.0, 0.3, (n, 3))
    half = rng.uniform(0.12, 0.20, n)[:, None]
    p_r = mid + half * R_true[:, :, 0]
    p_l = mid - half * R_true[:, :, 0]
    R = chest_rotation_from_shoulders(p_r, p_l, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(R, R_true, atol=1e-12)
    R_lev = chest_rotation_from_shoulders(p_r, p_l, (0.0, 0.0, 1.0), mode="level")
    R_yaw = np.stack([_rot("z", a) @ R_WORLD_CHEST_UPRIGHT for a in yaw])
    np.testing.assert_allclose(R_lev, R_yaw, atol=1e-12)
    one = chest_rotation_from_shoulders(p_r[0], p_l[0])
    assert one.shape == (3, 3)
    np.testing.assert_allclose(one, R_true[0], atol=1e-12)
    # a level, facing-forward trunk is the upright constant
    np.testing.assert_allclose(chest_rotation_from_shoulders([0, -0.15, 0], [0, 0.15, 0]),
                               R_WORLD_CHEST_UPRIGHT, atol=1e-15)


def test_chest_from_shoulders_rejects_bad_input():
    """Unknown mode, coincident shoulders, a vertical shoulder line and shape mismatches raise."""
    with pytest.raises(InvalidInputError, match="mode"):
        chest_rotation_from_shoulders([0, -0.15, 0], [0, 0.15, 0], mode="tilted")
    with pytest.raises(InvalidInputError, match="coincide"):
        chest_rotation_from_shoulders([0, 0.1, 0], [0, 0.1, 0])
    with pytest.raises(InvalidInputError, match="along"):
        chest_rotation_from_shoulders([0, 0, 0.3], [0, 0, 0.0])
    with pytest.raises(InvalidInputError, match="rows"):
        chest_rotation_from_shoulders(np.zeros((3, 3)) + [0, -0.1, 0], np.zeros((2, 3)))
    with pytest.raises(InvalidInputError):
        chest_rotation_from_shoulders([0, -0.15, np.nan], [0, 0.15, 0])


def test_fit_in_the_head_region_and_on_its_edge(rng):
    """Po inside the head region is recovered; Po outside it lands on the region's edge."""
    S, E, W, C = synthetic_recording(20000, rng, Po=(-0.15, 0.25))
    fit = fit_head_target(S, E, W, C, y_range=HEAD_Y_RANGE, z_range=HEAD_Z_RANGE)
    assert 1000 * np.hypot(fit.target.y + 0.15, fit.target.z - 0.25) < 5.0
    assert HEAD_Y_RANGE[0] < fit.target.y < HEAD_Y_RANGE[1]
    S, E, W, C = synthetic_recording(20000, rng, Po=(0.05, 0.25))
    fit = fit_head_target(S, E, W, C, y_range=HEAD_Y_RANGE, z_range=HEAD_Z_RANGE)
    assert abs(fit.target.y - HEAD_Y_RANGE[1]) < 1e-6
    # the anthropometric region holds the paper's Table 1 range and the ktk head target
    for y, z in ((-0.16, 0.17), (-0.07, 0.39), (-0.19, 0.40)):
        assert HEAD_Y_RANGE[0] <= y <= HEAD_Y_RANGE[1] and HEAD_Z_RANGE[0] <= z <= HEAD_Z_RANGE[1]
