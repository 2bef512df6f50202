"""Tests of exo_ctrl.ik.feasible: feasible swivel arcs per IK branch and clamp_swivel.

The reference throughout is the closed-form IK of exo_ctrl.ik.closed_form sampled densely
over the swivel angle, and Pinocchio FK. The arc ends come from a separate derivation (roots
of the affine-in-(cos, sin) crossing equations of each joint limit), which the sampling
checks; the cells between them are classified by the IK kernel itself (one source).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import exo_ctrl
from exo_ctrl.exceptions import InvalidInputError, NoFeasibleSolution, UnreachableError
from exo_ctrl.ik import feasible as F
from exo_ctrl.ik.closed_form import (
    BRANCHES,
    LIMIT_TOLERANCE,
    IKStatus,
    natural_branch,
    solve_ik_branches_batch,
)
from exo_ctrl.ik.subproblems import subproblem1

TWO_PI = 2.0 * math.pi
ARMS = ("arm", "other_arm")


def _wrapdiff(a: np.ndarray, b: np.ndarray | float) -> np.ndarray:
    return np.remainder(np.asarray(a) - b + math.pi, TWO_PI) - math.pi


def _poses(arm: exo_ctrl.Arm, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    q = arm.random_configurations(n, rng)
    return q, exo_ctrl.forward_kinematics(arm, q), np.atleast_1d(exo_ctrl.swivel_angle(arm, q))


def _ik_feasible(arm: exo_ctrl.Arm, T: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, ...]:
    """Reference: the IK's branches at (T, phi) rows, (N, 8) feasible, and (q, valid)."""
    q, valid = solve_ik_branches_batch(arm, T, phi)
    tol = LIMIT_TOLERANCE  # the IK's own: values this close outside a limit are on it
    inside = np.all((q >= arm.lower - tol) & (q <= arm.upper + tol), axis=-1)
    return valid & inside, q, valid


def _membership(result: F.SwivelIntervals, phi: np.ndarray, guard: float = 1e-9
                ) -> tuple[np.ndarray, np.ndarray]:
    """(inside (K, 8), near an arc end (K, 8)) of the reported arcs at samples phi (K,)."""
    inside = np.zeros((phi.size, 8), dtype=bool)
    near = np.zeros((phi.size, 8), dtype=bool)
    for b, label in enumerate(BRANCHES):
        for start, end in result.intervals[label]:
            inside[:, b] |= np.remainder(phi - start, TWO_PI) <= end - start
            if end - start < TWO_PI:
                near[:, b] |= np.abs(_wrapdiff(phi, start)) < guard
                near[:, b] |= np.abs(_wrapdiff(phi, end)) < guard
    return inside, near


def _check_against_samples(arm: exo_ctrl.Arm, Ts: np.ndarray, phis: np.ndarray
                           ) -> tuple[int, int, int]:
    """Compare reported arcs with the IK at sample rows phis (n_pose, K).

    Returns (infeasible samples inside an arc, feasible samples outside every arc,
    feasible samples) over all poses and branches, ignoring samples within 1e-9 rad of an
    arc end (where rounding decides).
    """
    n, K = phis.shape
    bad_in = bad_out = total = 0
    chunk = max(1, 40000 // K)
    for i0 in range(0, n, chunk):
        T_rows = np.repeat(Ts[i0:i0 + chunk], K, axis=0)
        feas, _q, _v = _ik_feasible(arm, T_rows, phis[i0:i0 + chunk].reshape(-1))
        feas = feas.reshape(-1, K, 8)
        for k in range(feas.shape[0]):
            result = exo_ctrl.feasible_swivel_intervals(arm, Ts[i0 + k])
            inside, near = _membership(result, phis[i0 + k])
            f = feas[k]
            bad_in += int(np.sum(inside & ~f & ~near))
            bad_out += int(np.sum(~inside & f & ~near))
            total += int(f.sum())
    return bad_in, bad_out, total


# --- the branch evaluator ------------------------------------------------------


@pytest.mark.parametrize("arm_name", ARMS)
def test_branch_configurations_match_ik_and_pinocchio(arm_name, request, rng):
    """The interval code's branches equal the IK's (same labels) and reproduce T and phi."""
    arm = request.getfixturevalue(arm_name)
    q0, Ts, phi0 = _poses(arm, 1500, rng)
    phis = rng.uniform(-math.pi, math.pi, 1500)
    q_ik, valid_ik = solve_ik_branches_batch(arm, Ts, phis)
    worst = 0.0
    q_all, T_all, phi_all = [], [], []
    for i in range(1500):
        q, ok = F.branch_configurations(arm, Ts[i], phis[i])
        assert np.array_equal(ok[0], valid_ik[i])
        if ok[0].any():
            worst = max(worst, float(np.abs(_wrapdiff(q[0][ok[0]], q_ik[i][ok[0]])).max()))
        q_all.append(q[0][ok[0]])
        T_all.append(np.repeat(Ts[i][None], ok[0].sum(), axis=0))
        phi_all.append(np.full(ok[0].sum(), phis[i]))
        # the generating configuration is among the branches at its own swivel angle
        qq, oo = F.branch_configurations(arm, Ts[i], phi0[i])
        d = np.where(oo[0], np.abs(_wrapdiff(qq[0], q0[i])).max(axis=1), np.inf)
        assert d.min() < 1e-9
    assert worst < 1e-9
    q_all = np.concatenate(q_all)
    T_fk = exo_ctrl.forward_kinematics(arm, q_all)
    T_all = np.concatenate(T_all)
    assert np.abs(T_fk[:, :3, 3] - T_all[:, :3, 3]).max() < 1e-10
    R_err = np.einsum("nji,njk->nik", T_fk[:, :3, :3], T_all[:, :3, :3]) - np.eye(3)
    assert np.abs(R_err).max() < 1e-10
    phi_fk = exo_ctrl.swivel_angle(arm, q_all)
    assert np.abs(_wrapdiff(phi_fk, np.concatenate(phi_all))).max() < 1e-10


@pytest.mark.parametrize("arm_name", ARMS)
def test_scalar_branch_evaluation_matches_the_vectorised_one(arm_name, request, rng):
    """The one-branch path (clamp_swivel's early exit) equals the batch evaluator."""
    arm = request.getfixturevalue(arm_name)
    const = F._constants(arm)
    _q0, Ts, _phi0 = _poses(arm, 300, rng)
    worst = 0.0
    for T in Ts:
        phi = float(rng.uniform(-math.pi, math.pi))
        q, ok = F.branch_configurations(arm, T, phi)
        inside = ok[0] & np.all((q[0] >= arm.lower - LIMIT_TOLERANCE)
                                & (q[0] <= arm.upper + LIMIT_TOLERANCE), axis=1)
        for b in range(8):
            r = F._branch_at(const, np.ascontiguousarray(T), phi, b)
            assert (r is not None) == bool(ok[0, b])
            if r is not None:
                worst = max(worst, float(np.abs(np.array(r[0]) - q[0, b]).max()))
                assert r[1] == bool(inside[b])
    assert worst < 1e-11


# --- the intervals against dense sampling ------------------------------------------


@pytest.mark.parametrize("arm_name", [*ARMS, "left_arm"])
def test_intervals_agree_with_sampling_on_thousands_of_poses(arm_name, request, rng):
    """On 2000 random poses, sampled feasibility (IK) and reported arcs agree everywhere."""
    arm = request.getfixturevalue(arm_name)
    q0, Ts, phi0 = _poses(arm, 2000, rng)
    K = 180  # every 2 deg, shifted randomly per pose
    phis = (np.arange(K) * (TWO_PI / K) - math.pi)[None] + rng.uniform(0, TWO_PI / K, (2000, 1))
    bad_in, bad_out, total = _check_against_samples(arm, Ts, phis)
    assert total > 10000
    assert (bad_in, bad_out) == (0, 0)
    # the generating configuration's swivel is feasible on its branch
    for i in range(0, 2000, 10):
        result = exo_ctrl.feasible_swivel_intervals(arm, Ts[i])
        q, ok = F.branch_configurations(arm, Ts[i], phi0[i])
        b = int(np.argmin(np.where(ok[0], np.abs(_wrapdiff(q[0], q0[i])).max(axis=1), np.inf)))
        assert result.contains(phi0[i], BRANCHES[b])


@pytest.mark.parametrize("arm_name", ARMS)
def test_no_stretch_wider_than_a_hundredth_degree_is_missed(arm_name, request, rng):
    """On a 0.01 deg grid, every feasible sample lies in a reported arc and vice versa."""
    arm = request.getfixturevalue(arm_name)
    _q0, Ts, _phi0 = _poses(arm, 30, rng)
    K = 36000
    phis = np.broadcast_to(np.arange(K) * (TWO_PI / K) - math.pi + 1e-7, (30, K))
    bad_in, bad_out, total = _check_against_samples(arm, Ts, np.ascontiguousarray(phis))
    assert total > 100000
    assert (bad_in, bad_out) == (0, 0)


@pytest.mark.parametrize("offset", [1e-3, 1e-5])
def test_intervals_near_the_shoulder_singularity(arm, rng, offset):
    """Near the elbow-on-axis-1 set (joints 1, 3 swing fast) arcs still match fine sampling."""
    w = np.asarray(arm.axes)
    p_sh = -w[2] if np.dot(w[2], arm.p_world_elbow0 - arm.p_world_shoulder) < 0 else w[2]
    th2, _ = subproblem1(w[1], p_sh, w[0])  # elbow direction onto axis 1
    n = 8
    q = arm.random_configurations(n, rng)
    q[:, 1] = float(th2[0]) + offset * rng.choice([-1.0, 1.0], n)
    assert arm.within_limits(q).all()
    Ts = exo_ctrl.forward_kinematics(arm, q)
    phi0 = np.atleast_1d(exo_ctrl.swivel_angle(arm, q))
    local = phi0[:, None] + np.linspace(-20 * offset, 20 * offset, 4001)[None]
    # the window does hold the fast swing of joint 1 on q's branch
    b = BRANCHES.index(F.branch_of(arm, q[0]))
    qs, _ = solve_ik_branches_batch(arm, np.broadcast_to(Ts[0], (4001, 4, 4)), local[0])
    assert np.ptp(np.unwrap(qs[:, b, 0])) > 1.0
    coarse = np.broadcast_to(np.linspace(-math.pi, math.pi, 1800, endpoint=False), (n, 1800))
    phis = _wrapdiff(np.concatenate([local, coarse], axis=1), 0.0)
    bad_in, bad_out, total = _check_against_samples(arm, Ts, np.ascontiguousarray(phis))
    assert total > 1000
    assert (bad_in, bad_out) == (0, 0)


def _free_arm(arm: exo_ctrl.Arm, joint: int, lower: float, upper: float) -> exo_ctrl.Arm:
    """The arm with every joint unlimited (range 8 rad) except ``joint``."""
    lo = np.full(7, -4.0)
    hi = np.full(7, 4.0)
    lo[joint], hi[joint] = lower, upper
    return dataclasses.replace(arm, lower=lo, upper=hi)


@pytest.mark.parametrize(("arm_name", "joint"), [("arm", 0), ("arm", 5), ("other_arm", 2),
                                                 ("other_arm", 6)])
def test_tangential_touch_gives_a_narrow_arc(arm_name, joint, request, rng):
    """A limit just below a joint's maximum over phi leaves one arc narrower than 0.01 deg."""
    arm = request.getfixturevalue(arm_name)
    free = _free_arm(arm, joint, -4.0, 4.0)
    found = 0
    for _ in range(20):
        q0, T, _phi = _poses(arm, 1, rng)
        grid = np.linspace(-math.pi, math.pi, 3601)
        q, valid = solve_ik_branches_batch(free, np.broadcast_to(T[0], (grid.size, 4, 4)), grid)
        b = 4  # natural-side branch "shoulder- elbow+ wrist+"; any existing branch will do
        if not valid[:, b].all():
            continue
        x = np.unwrap(q[:, b, joint])
        if np.ptp(x) > 2.0:  # wraps or swings too far: pick another pose
            continue
        k = int(np.argmax(x))

        def neg(p, b=b, T=T, x_ref=x[k]):
            qq, _ = solve_ik_branches_batch(free, T, np.array([p]))
            return -float(np.unwrap(np.array([x_ref, qq[0, b, joint]]))[1])

        opt = minimize_scalar(neg, bounds=(grid[max(k - 2, 0)], grid[min(k + 2, grid.size - 1)]),
                              method="bounded", options={"xatol": 1e-12})
        q_max, phi_max = -opt.fun, opt.x
        if abs(q_max) > 3.0:
            continue
        eps = 2e-10
        narrow = _free_arm(arm, joint, q_max - eps, q_max + 1.0)
        arcs = exo_ctrl.feasible_swivel_intervals(narrow, T[0]).intervals[BRANCHES[b]]
        assert len(arcs) == 1
        start, end = arcs[0]
        width = end - start
        assert 0.0 < width < math.radians(0.01)
        assert abs(_wrapdiff(0.5 * (start + end), phi_max)) < 0.25 * width + 1e-9
        # the ends sit on the new lower limit
        qq, _ = solve_ik_branches_batch(narrow, np.broadcast_to(T[0], (2, 4, 4)),
                                        np.array([start, end]))
        assert np.abs(_wrapdiff(qq[:, b, joint], q_max - eps)).max() < 1e-9
        # a limit just above the maximum leaves nothing on that branch
        none = _free_arm(arm, joint, q_max + 1e-9, q_max + 1.0)
        assert exo_ctrl.feasible_swivel_intervals(none, T[0]).intervals[BRANCHES[b]] == ()
        found += 1
        if found == 3:
            break
    assert found >= 1


# --- ends of the arcs -------------------------------------------------------------


@pytest.mark.parametrize("arm_name", ARMS)
def test_arc_ends_are_exact_limit_crossings(arm_name, request, rng):
    """Every arc end is a limit crossing (or a branch merge) located to 1e-9 rad."""
    arm = request.getfixturevalue(arm_name)
    _q0, Ts, _phi0 = _poses(arm, 600, rng)
    rows = []  # (pose, branch, end, outward direction)
    for i in range(600):
        result = exo_ctrl.feasible_swivel_intervals(arm, Ts[i])
        for b, label in enumerate(BRANCHES):
            arcs = result.intervals[label]
            for start, end in arcs:
                if end - start >= TWO_PI:
                    continue
                for x, out in ((start, -1.0), (end, 1.0)):
                    if not result.contains(x + out * 1e-6, label):
                        rows.append((i, b, x, out))
    idx = np.array([r[0] for r in rows])
    br = np.array([r[1] for r in rows])
    ends = np.array([r[2] for r in rows])
    out = np.array([r[3] for r in rows])
    n = len(rows)
    assert n > 500
    T_rows = Ts[idx]
    sel = np.arange(n)
    # at the end some joint is on a limit, to 1e-9 rad of swivel (joint distance / slope;
    # the slope is large near a shoulder or wrist singularity), or the branch vanishes
    _f, q_end, _v = _ik_feasible(arm, T_rows, ends)
    _f, q_p, _v = _ik_feasible(arm, T_rows, ends + 1e-8)
    _f, q_m, _v = _ik_feasible(arm, T_rows, ends - 1e-8)
    qb = q_end[sel, br]
    slope = np.abs(_wrapdiff(q_p[sel, br], q_m[sel, br])) / 2e-8
    dist = np.minimum(np.abs(qb - arm.lower), np.abs(qb - arm.upper))
    on_limit = (dist / np.maximum(slope, 1.0)).min(axis=1)
    feas_out, _q, valid_out = _ik_feasible(arm, T_rows, ends + out * 1e-7)
    feas_in, _q, _v = _ik_feasible(arm, T_rows, ends - out * 1e-7)
    vanishing = ~valid_out[sel, br]
    assert np.all((on_limit < 1e-9) | vanishing)
    assert np.mean(dist.min(axis=1)[~vanishing] < 1e-9) > 0.99  # joint space, off singularities
    if arm_name == "arm":  # orthogonal shoulder and wrist: branches never vanish
        assert not vanishing.any()
    assert not feas_out[sel, br].any()
    assert feas_in[sel, br].all()
    # an independent bisection of the IK's feasibility locates the same crossing
    lo = ends - out * 1e-6  # feasible side
    hi = ends + out * 1e-6
    f_lo, _q, _v = _ik_feasible(arm, T_rows, lo)
    f_hi, _q, _v = _ik_feasible(arm, T_rows, hi)
    ok = f_lo[sel, br] & ~f_hi[sel, br]
    assert ok.mean() > 0.99
    for _ in range(36):
        mid = 0.5 * (lo + hi)
        f_mid, _q, _v = _ik_feasible(arm, T_rows, mid)
        f = f_mid[sel, br]
        lo = np.where(f, mid, lo)
        hi = np.where(f, hi, mid)
    assert np.abs(0.5 * (lo + hi) - ends)[ok].max() < 1e-9


# --- representation ----------------------------------------------------------------


def test_unlimited_orthogonal_arm_is_feasible_on_the_whole_circle(arm, rng):
    """With no joint limits every UL-EXO7 branch is feasible for every swivel angle."""
    free = _free_arm(arm, 0, -4.0, 4.0)
    _q, Ts, _p = _poses(arm, 20, rng)
    for T in Ts:
        result = exo_ctrl.feasible_swivel_intervals(free, T)
        assert all(result.intervals[b] == (F.FULL_CIRCLE,) for b in BRANCHES)
        assert result.measure(BRANCHES[0]) == pytest.approx(TWO_PI)


def test_arc_through_pi_is_reported_once(arm, rng):
    """An arc crossing +-pi is one arc with end > pi that holds both pi and -pi."""
    seen = 0
    _q, Ts, _p = _poses(arm, 400, rng)
    for T in Ts:
        result = exo_ctrl.feasible_swivel_intervals(arm, T)
        for label, arcs in result.intervals.items():
            for start, end in arcs:
                if end > math.pi and end - start < TWO_PI:
                    seen += 1
                    assert -math.pi <= start <= math.pi
                    assert result.contains(math.pi, label)
                    assert result.contains(-math.pi + 1e-12, label)
                    assert result.contains(_wrapdiff(end - 1e-9, 0.0), label)
                    feas, _q2, _v = _ik_feasible(arm, T, np.array([math.pi]))
                    assert feas[0, BRANCHES.index(label)]
            starts = [a[0] for a in arcs]
            assert starts == sorted(starts)
    assert seen > 0


def test_stretched_arm_gives_finite_arcs_that_match_sampling(arm, rng):
    """At the fully stretched UL-EXO7 (q4 = 0) the arcs are finite and match the IK."""
    q = arm.random_configurations(30, rng)
    q[:, 3] = 0.0
    Ts = exo_ctrl.forward_kinematics(arm, q)
    for T in Ts:
        result = exo_ctrl.feasible_swivel_intervals(arm, T)
        assert result.radius < 1e-7  # D from FK carries rounding: sqrt(eps) * U
        assert all(np.isfinite(x) for arcs in result.intervals.values() for a in arcs for x in a)
    # the elbow angle of a straight arm is known only to sqrt(eps) ~ 3e-8 rad, so an elbow
    # branch whose q4 is that close to its limit is feasible or not by rounding: give the
    # elbow this much slack on both sides of the comparison
    lo, hi = np.array(arm.lower), np.array(arm.upper)
    lo[3] -= 1e-6
    slack = dataclasses.replace(arm, lower=lo, upper=hi)
    phis = np.broadcast_to(np.linspace(-math.pi, math.pi, 720, endpoint=False) + 1e-4, (30, 720))
    bad_in, bad_out, total = _check_against_samples(slack, Ts, np.ascontiguousarray(phis))
    assert total > 0
    assert (bad_in, bad_out) == (0, 0)


# --- clamp_swivel ------------------------------------------------------------------


@pytest.mark.parametrize("arm_name", ARMS)
def test_clamp_swivel_returns_the_nearest_feasible_swivel(arm_name, request, rng):
    """clamp_swivel keeps feasible swivels and otherwise returns the nearest feasible one."""
    arm = request.getfixturevalue(arm_name)
    _q0, Ts, _p = _poses(arm, 30, rng)
    K = 3600
    grid = np.arange(K) * (TWO_PI / K) - math.pi
    checked = moved = 0
    for T in Ts:
        result = exo_ctrl.feasible_swivel_intervals(arm, T)
        feas, _q, _v = _ik_feasible(arm, np.broadcast_to(T, (K, 4, 4)), grid)
        for label in result.feasible_branches:
            b = BRANCHES.index(label)
            for swivel in rng.uniform(-math.pi, math.pi, 3):
                x = exo_ctrl.clamp_swivel(arm, T, swivel, branch=label)
                assert x == result.clamp(swivel, label)
                f_x, _q, _v = _ik_feasible(arm, T, np.array([x]))
                assert f_x[0, b] or result.contains(x, label)
                d = abs(_wrapdiff(x, swivel))
                d_grid = np.abs(_wrapdiff(grid[feas[:, b]], swivel)).min()
                assert d <= d_grid + 1e-9
                if d > 0:
                    assert d_grid - d < TWO_PI / K + 1e-9  # the grid finds it within a step
                    moved += 1
                else:
                    assert x == swivel and f_x[0, b]
                checked += 1
    assert checked > 40
    assert moved > 10


@pytest.mark.parametrize("arm_name", ARMS)
def test_branch_of_names_the_branch_a_configuration_is_on(arm_name, request, rng):
    """branch_of(q) is the label of the IK branch that reproduces q at its own pose."""
    arm = request.getfixturevalue(arm_name)
    q0, Ts, phi0 = _poses(arm, 2000, rng)
    q_ik, valid = solve_ik_branches_batch(arm, Ts, phi0)
    d = np.where(valid, np.abs(_wrapdiff(q_ik, q0[:, None])).max(axis=-1), np.inf)
    b = np.argmin(d, axis=1)
    assert d[np.arange(2000), b].max() < 1e-9
    assert [F.branch_of(arm, q) for q in q0] == [BRANCHES[i] for i in b]


def test_clamp_swivel_follows_the_branch_of_q_ref(arm, rng):
    """With q_ref the clamp stays on q_ref's branch; its own swivel angle is unchanged."""
    q0, Ts, phi0 = _poses(arm, 100, rng)
    for i in range(100):
        x = exo_ctrl.clamp_swivel(arm, Ts[i], phi0[i], q_ref=q0[i])
        assert x == phi0[i]
        target = phi0[i] + rng.uniform(-2.0, 2.0)
        y = exo_ctrl.clamp_swivel(arm, Ts[i], target, q_ref=q0[i])
        result = exo_ctrl.feasible_swivel_intervals(arm, Ts[i])
        assert y == result.clamp(target, F.branch_of(arm, q0[i]))


def test_clamp_swivel_defaults_to_the_natural_branch(arm, rng):
    """Without branch or q_ref the natural branch is clamped when it has feasible swivels."""
    natural = natural_branch(arm)
    _q, Ts, _p = _poses(arm, 100, rng)
    used = 0
    for T in Ts:
        result = exo_ctrl.feasible_swivel_intervals(arm, T)
        swivel = float(rng.uniform(-math.pi, math.pi))
        if not result.feasible_branches:
            continue
        x = exo_ctrl.clamp_swivel(arm, T, swivel)
        if result.intervals[natural]:
            assert x == result.clamp(swivel, natural)
            used += 1
        else:
            label = result.default_branch(swivel)
            assert label in result.feasible_branches
            assert x == result.clamp(swivel, label)
    assert used > 10


@pytest.mark.parametrize("arm_name", ARMS)
@pytest.mark.parametrize("mode", ["natural", "q_ref", "branch"])
def test_clamp_swivel_batch_matches_the_scalar_clamp(arm_name, mode, request, rng):
    """clamp_swivel_batch equals clamp_swivel row by row, with statuses for failures."""
    arm = request.getfixturevalue(arm_name)
    q0, Ts, phi0 = _poses(arm, 300, rng)
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.0]
    Ts = np.concatenate([Ts, far[None]])
    swivel = np.append(phi0 + rng.normal(0.0, 1.0, 300), 0.0)
    kwargs = {"natural": {}, "q_ref": {"q_ref": np.vstack([q0, q0[:1]])},
              "branch": {"branch": natural_branch(arm)}}[mode]
    out, status = F.clamp_swivel_batch(arm, Ts, swivel, **kwargs)
    assert status[-1] == IKStatus.UNREACHABLE and out[-1] == swivel[-1]
    seen = {int(s) for s in status[:-1]}
    for i in range(300):
        row = {k: (v[i] if k == "q_ref" else v) for k, v in kwargs.items()}
        try:
            x = exo_ctrl.clamp_swivel(arm, Ts[i], float(swivel[i]), **row)
        except NoFeasibleSolution:
            assert status[i] == IKStatus.LIMITS and out[i] == swivel[i]
        else:
            assert status[i] == IKStatus.OK
            assert out[i] == pytest.approx(x, abs=1e-12)
    assert IKStatus.OK in seen


def test_clamp_swivel_batch_rejects_bad_input(arm):
    """clamp_swivel_batch rejects wrong swivel and q_ref shapes and unknown branches."""
    T = np.stack([exo_ctrl.forward_kinematics(arm, arm.neutral())] * 3)
    with pytest.raises(InvalidInputError, match="swivel"):
        F.clamp_swivel_batch(arm, T, np.zeros(2))
    with pytest.raises(InvalidInputError, match="q_ref"):
        F.clamp_swivel_batch(arm, T, 0.0, q_ref=np.zeros((2, 7)))
    with pytest.raises(InvalidInputError, match="unknown IK branch"):
        F.clamp_swivel_batch(arm, T, 0.0, branch="nope")


def test_clamp_to_arcs_handles_wrap_and_empty():
    """clamp_to_arcs measures distance across +-pi and returns None without arcs."""
    arcs = ((3.0, 3.5),)  # through pi: holds 3.1 and -3.0 (3.5 - 2 pi = -2.78)
    assert F.clamp_to_arcs(arcs, 3.1) == 3.1
    assert F.clamp_to_arcs(arcs, -3.0) == -3.0
    assert F.clamp_to_arcs(arcs, -2.5) == pytest.approx(3.5 - TWO_PI)
    assert F.clamp_to_arcs(arcs, 2.9) == 3.0
    assert F.clamp_to_arcs((), 1.0) is None
    assert F.arcs_contain(arcs, math.pi) and not F.arcs_contain(arcs, 0.0)


# --- errors ------------------------------------------------------------------------


def test_unreachable_pose_raises(arm):
    """A wrist centre beyond the reach raises UnreachableError with distance and reach."""
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.0]
    with pytest.raises(UnreachableError) as err:
        exo_ctrl.feasible_swivel_intervals(arm, T)
    assert err.value.distance > err.value.reach[1]
    with pytest.raises(UnreachableError):
        exo_ctrl.clamp_swivel(arm, T, 0.0)


def test_branch_without_feasible_swivel_raises(arm, rng):
    """Clamping on a branch with no feasible arc raises NoFeasibleSolution with violations."""
    q = arm.random_configurations(1, rng)[0]
    q[3] = 1.0  # elbow- then has q4 < 0, below the elbow's lower limit 0
    T = exo_ctrl.forward_kinematics(arm, q)
    result = exo_ctrl.feasible_swivel_intervals(arm, T)
    label = "shoulder- elbow- wrist+"
    assert result.intervals[label] == ()
    with pytest.raises(NoFeasibleSolution) as err:
        exo_ctrl.clamp_swivel(arm, T, 0.3, branch=label)
    items = err.value.violations[label]
    assert any(j == arm.joint_names[3] and v < lo and e > 0 for j, v, lo, _hi, e in items)
    with pytest.raises(NoFeasibleSolution):
        result.clamp(0.3, label)


def test_no_branch_feasible_raises(arm, rng):
    """When no branch has a feasible swivel, the default clamp raises for every branch."""
    q = arm.random_configurations(1, rng)[0]
    q[3] = 1.0
    T = exo_ctrl.forward_kinematics(arm, q)
    lo, hi = np.array(arm.lower), np.array(arm.upper)
    lo[3], hi[3] = 1.5, 2.0  # excludes q4 = +-1
    tight = dataclasses.replace(arm, lower=lo, upper=hi)
    assert exo_ctrl.feasible_swivel_intervals(tight, T).feasible_branches == ()
    with pytest.raises(NoFeasibleSolution) as err:
        exo_ctrl.clamp_swivel(tight, T, 0.0)
    assert set(err.value.violations) == set(BRANCHES)
    assert all(any(j == arm.joint_names[3] for j, *_ in items)
               for items in err.value.violations.values() if items)
    with pytest.raises(NoFeasibleSolution) as err:
        exo_ctrl.feasible_swivel_intervals(tight, T).clamp(0.0)
    assert set(err.value.violations) == set(BRANCHES)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"branch": "elbow+"}, "unknown IK branch"),
    ({"swivel": float("nan")}, "finite"),
    ({"swivel": [0.1, 0.2]}, "scalar"),
    ({"q_ref": np.zeros(6)}, "shape"),
    ({"q_ref": np.zeros((2, 7))}, "shape"),
    ({"q_ref": np.full(7, np.inf)}, "finite"),
])
def test_clamp_swivel_rejects_bad_input(arm, rng, kwargs, match):
    """Bad branch labels, swivel values and q_ref shapes raise InvalidInputError."""
    T = exo_ctrl.forward_kinematics(arm, arm.neutral())
    args = {"swivel": 0.0, **kwargs}
    swivel = args.pop("swivel")
    with pytest.raises(InvalidInputError, match=match):
        exo_ctrl.clamp_swivel(arm, T, swivel, **args)


@pytest.mark.parametrize("T", [np.eye(3), np.stack([np.eye(4)] * 2), np.full((4, 4), np.nan),
                               np.diag([1.0, 1.0, 2.0, 1.0])])
def test_bad_pose_raises(arm, T):
    """Poses that are not one finite rigid 4x4 transform raise InvalidInputError."""
    with pytest.raises(InvalidInputError):
        exo_ctrl.feasible_swivel_intervals(arm, T)
    with pytest.raises(InvalidInputError):
        exo_ctrl.clamp_swivel(arm, T, 0.0)
    with pytest.raises(InvalidInputError):
        F.branch_configurations(arm, T, 0.0)


def test_pose_given_as_nested_lists_is_accepted(arm):
    """A pose as nested Python lists gives the same arcs and clamp as the array."""
    T = exo_ctrl.forward_kinematics(arm, arm.neutral())
    a = exo_ctrl.feasible_swivel_intervals(arm, T)
    b = exo_ctrl.feasible_swivel_intervals(arm, T.tolist())
    assert dict(a.intervals) == dict(b.intervals)
    assert exo_ctrl.clamp_swivel(arm, T.tolist(), 2.0) == exo_ctrl.clamp_swivel(arm, T, 2.0)


@pytest.mark.parametrize("q", [np.zeros(6), np.zeros((2, 7)), np.full(7, np.nan)])
def test_branch_of_rejects_bad_configurations(arm, q):
    """branch_of needs one finite configuration of shape (7,)."""
    with pytest.raises(InvalidInputError):
        F.branch_of(arm, q)


def test_branch_configurations_rejects_bad_swivels(arm):
    """branch_configurations rejects non-finite swivel angles."""
    T = exo_ctrl.forward_kinematics(arm, arm.neutral())
    with pytest.raises(InvalidInputError, match="finite"):
        F.branch_configurations(arm, T, [0.0, np.inf])


def test_unknown_branch_on_result_raises(arm):
    """SwivelIntervals methods reject unknown branch labels."""
    result = exo_ctrl.feasible_swivel_intervals(arm, exo_ctrl.forward_kinematics(
        arm, arm.neutral()))
    with pytest.raises(InvalidInputError, match="unknown IK branch"):
        result.contains(0.0, "nope")
    with pytest.raises(InvalidInputError, match="unknown IK branch"):
        result.clamp(0.0, "nope")
    with pytest.raises(InvalidInputError, match="unknown IK branch"):
        result.measure("nope")


def test_public_names_are_exported():
    """The feasible-swivel API is reachable from exo_ctrl and exo_ctrl.ik."""
    assert exo_ctrl.feasible_swivel_intervals is F.feasible_swivel_intervals
    assert exo_ctrl.clamp_swivel is F.clamp_swivel
    assert exo_ctrl.ik.feasible.SwivelIntervals is F.SwivelIntervals
    assert exo_ctrl.ik.feasible.clamp_swivel_batch is F.clamp_swivel_batch
    assert exo_ctrl.ik.clamp_to_arcs is F.clamp_to_arcs


def test_benchmark_rows_run(capsys, monkeypatch):
    """scripts/bench.py --only feasible --quick prints the feasible-swivel rows."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"
    spec = importlib.util.spec_from_file_location("bench_for_test", path)
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_for_test", bench)
    monkeypatch.delitem(sys.modules, "bench", raising=False)
    spec.loader.exec_module(bench)
    assert bench.main(["--only", "feasible", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "feasible_swivel_intervals, one pose" in out
    assert "SwivelIntervals.clamp" in out


def test_show_feasible_swivel_script(tmp_path, capsys):
    """scripts/show_feasible_swivel.py prints the arcs table and writes the JSON and PNG."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "show_feasible_swivel.py"
    spec = importlib.util.spec_from_file_location("show_feasible_swivel", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    q = [0.3, 0.5, 0.2, 1.2, 0.1, 0.2, 0.1]
    args = ["--q", *map(str, q), "--samples", "361", "--json", str(tmp_path / "arcs.json"),
            "--plots", str(tmp_path)]
    assert script.main(args) == 0
    out = capsys.readouterr().out
    assert "shoulder- elbow+ wrist+" in out
    import json

    data = json.loads((tmp_path / "arcs.json").read_text())
    arm = exo_ctrl.load_arm()
    expected = exo_ctrl.feasible_swivel_intervals(arm, exo_ctrl.forward_kinematics(arm, q))
    assert {k: [tuple(a) for a in v] for k, v in data["intervals"].items()} == {
        k: list(v) for k, v in expected.intervals.items()}
    assert (tmp_path / "feasible_swivel.png").stat().st_size > 1000


# --- the arc bookkeeping, as properties ------------------------------------------------

_angles = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)


@settings(max_examples=300, deadline=None)
@given(st.lists(_angles, min_size=0, max_size=12, unique=True), st.data())
def test_cells_merge_into_arcs_that_hold_exactly_the_feasible_cells(cuts, data):
    """Merging feasible cells gives sorted disjoint arcs holding each feasible cell's midpoint."""
    cuts = sorted(cuts)
    m = max(len(cuts), 1)
    feasible = data.draw(st.lists(st.booleans(), min_size=m, max_size=m))
    arcs = F._arcs_from_cells(cuts, feasible)
    if not cuts:
        assert arcs == ((F.FULL_CIRCLE,) if feasible[0] else ())
        return
    nxt = [*cuts[1:], cuts[0] + TWO_PI]
    for a, b, f in zip(cuts, nxt, feasible, strict=True):
        if b - a > 1e-9:
            assert F.arcs_contain(arcs, _wrapdiff(0.5 * (a + b), 0.0)) == f
    starts = [a for a, _ in arcs]
    assert starts == sorted(starts)
    assert all(-math.pi <= a <= math.pi and a <= b <= a + TWO_PI for a, b in arcs)
    assert sum(b - a for a, b in arcs) <= TWO_PI + 1e-12


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(_angles, st.floats(0.0, 3.0)), min_size=1, max_size=4), _angles)
def test_clamp_to_arcs_returns_the_nearest_point_of_the_arcs(raw, swivel):
    """clamp_to_arcs returns a point of the arcs no farther than any sampled arc point."""
    arcs = tuple((a, a + w) for a, w in raw)
    x = F.clamp_to_arcs(arcs, swivel)
    assert x is not None
    assert F.arcs_contain(arcs, x) or min(
        min(abs(_wrapdiff(x, a)), abs(_wrapdiff(x, b))) for a, b in arcs) < 1e-12
    d = abs(_wrapdiff(x, swivel))
    samples = np.concatenate([a + np.linspace(0.0, b - a, 200) for a, b in arcs])
    assert d <= np.abs(_wrapdiff(samples, swivel)).min() + 1e-12
    if F.arcs_contain(arcs, swivel):
        assert x == swivel
