"""Closed-form swivel IK: round trips through Pinocchio, branches, limits, errors, singular sets."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl import (
    BRANCHES,
    IKStatus,
    InvalidInputError,
    NoFeasibleSolution,
    OrientationUnreachableError,
    UnreachableError,
    forward_kinematics,
    natural_branch,
    solve_ik,
    solve_ik_batch,
    solve_ik_branches_batch,
    swivel_angle,
)
from exo_ctrl.ik.closed_form import IKFlag
from exo_ctrl.ik.subproblems import subproblem1, subproblem3

N_ROUND_TRIP = 100_000


def _wrap(x: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(x)))


def _pose_errors(arm: exo_ctrl.Arm, q: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position [m] and rotation [rad] error of Pinocchio FK(q) against T, per row.

    The rotation error is |R_q - R_T|_F / sqrt(2) = 2 sin(angle / 2), the angle to first order.
    """
    Tq = forward_kinematics(arm, q)
    dp = np.linalg.norm(Tq[:, :3, 3] - T[:, :3, 3], axis=1)
    dr = np.linalg.norm(Tq[:, :3, :3] - T[:, :3, :3], axis=(1, 2)) / np.sqrt(2.0)
    return dp, dr


def _singular_measure(arm: exo_ctrl.Arm, q: np.ndarray) -> np.ndarray:
    """Distance-like measure of each row to the singular sets, from Pinocchio only, (N,).

    The smallest of: elbow-circle radius / U (stretched or folded arm), distance of
    |W - S| to the reach ends / U (elbow fold), |det(a1, a2, a3)| and |det(a5, a6, a7)|
    of the world joint axes at q (shoulder, wrist singularities and subproblem-2 folds).
    """
    c = exo_ctrl.joint_centers(arm, q)
    S, E, W = c.shoulder, c.elbow, c.wrist
    d = W - S
    D = np.linalg.norm(d, axis=1)
    radius = np.linalg.norm(np.cross(E - S, d / D[:, None]), axis=1)
    lo, hi = arm.reach
    U = arm.upper_arm_length
    data = arm.create_data()
    dets = np.empty((len(q), 2))
    for i in range(len(q)):
        J = pin.computeJointJacobians(arm.model, data, q[i])
        ax = J[3:, :]
        dets[i, 0] = np.linalg.det(ax[:, 0:3])
        dets[i, 1] = np.linalg.det(ax[:, 4:7])
    return np.minimum.reduce([radius / U, np.minimum(D - lo, hi - D) / U,
                              np.abs(dets[:, 0]), np.abs(dets[:, 1])])


@pytest.fixture(scope="module", params=["arm", "other_arm"])
def any_arm(request):
    """Both S-R-S arms: the UL-EXO7 and the fixture arm with an offset elbow axis."""
    return request.getfixturevalue(request.param)


# --- accuracy: round trips through Pinocchio ----------------------------------


def test_round_trip_100k(any_arm):
    """100,000 random in-limit q: q is among the branches (1e-9 rad off the singular sets) and
    every branch reproduces T (1e-10 m, 1e-10 rad) and phi (1e-10 rad) through Pinocchio."""
    arm = any_arm
    rng = np.random.default_rng(7)
    q = arm.random_configurations(N_ROUND_TRIP, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    Q, valid = solve_ik_branches_batch(arm, T, phi)
    assert Q.shape == (N_ROUND_TRIP, 8, 7) and np.all(np.isfinite(Q))
    assert valid.all()
    err = np.abs(_wrap(Q - q[:, None, :])).max(axis=2).min(axis=1)
    missed = np.flatnonzero(err > 1e-9)
    assert len(missed) < 1e-3 * N_ROUND_TRIP
    # every miss lies close to a singular set (measured through Pinocchio, not the IK)
    assert np.all(_singular_measure(arm, q[missed]) < 2e-3)
    flat = Q.reshape(-1, 7)
    dp, dr = _pose_errors(arm, flat, np.repeat(T, 8, axis=0))
    assert dp.max() < 1e-10 and dr.max() < 1e-10
    dphi = np.abs(_wrap(swivel_angle(arm, flat) - np.repeat(phi, 8)))
    assert dphi.max() < 1e-10
    # and the commanded solution of solve_ik_batch is one of them, within the limits
    qc, status = solve_ik_batch(arm, T, phi)
    assert np.all(status == IKStatus.OK)
    assert np.all(arm.within_limits(qc))
    dq = np.abs(_wrap(Q - qc[:, None, :])).max(axis=2).min(axis=1)
    assert dq.max() < 1e-12


def test_scalar_equals_batch(any_arm, rng):
    """solve_ik gives the answers of solve_ik_batch row by row, including statuses as errors."""
    arm = any_arm
    q = arm.random_configurations(300, rng)
    T = forward_kinematics(arm, q)
    phi = _wrap(swivel_angle(arm, q) + rng.normal(0.0, 1.0, 300))
    T[:20, :3, 3] += 2.0  # unreachable rows
    q_ref = arm.random_configurations(300, rng)
    for ref in (None, q_ref):
        qb, status = solve_ik_batch(arm, T, phi, q_ref=ref)
        Qall, valid = solve_ik_branches_batch(arm, T, phi, q_ref=ref)
        for i in range(300):
            r = None if ref is None else ref[i]
            if status[i] == IKStatus.UNREACHABLE:
                with pytest.raises(UnreachableError):
                    solve_ik(arm, T[i], phi[i], q_ref=r)
                np.testing.assert_array_equal(qb[i], np.zeros(7) if r is None else r)
                continue
            if status[i] == IKStatus.LIMITS:
                with pytest.raises(NoFeasibleSolution):
                    solve_ik(arm, T[i], phi[i], q_ref=r)
                continue
            sol = solve_ik(arm, T[i], phi[i], q_ref=r)
            np.testing.assert_allclose(sol.q, qb[i], atol=1e-9)
            for lab, qs in zip(sol.all_branches, sol.all_solutions, strict=True):
                np.testing.assert_allclose(qs, Qall[i, BRANCHES.index(lab)], atol=1e-9)


def test_theta4_is_eq20_and_the_distance_subproblem(arm, other_arm, rng):
    """elbow+ on the UL-EXO7 is Eq. 20; on the offset-elbow arm theta4 solves subproblem 3."""
    q = arm.random_configurations(500, rng)
    c = exo_ctrl.joint_centers(arm, q)
    D = np.linalg.norm(c.wrist - c.shoulder, axis=1)
    U, L = arm.upper_arm_length, arm.forearm_length
    eq20 = np.pi - np.arccos(np.clip((L * L + U * U - D * D) / (2 * L * U), -1, 1))
    Q, _ = solve_ik_branches_batch(arm, forward_kinematics(arm, q), swivel_angle(arm, q))
    np.testing.assert_allclose(Q[:, BRANCHES.index("shoulder- elbow+ wrist+"), 3], eq20,
                               atol=1e-7)
    q = other_arm.random_configurations(200, rng)
    c = exo_ctrl.joint_centers(other_arm, q)
    D = np.linalg.norm(c.wrist - c.shoulder, axis=1)
    sp3 = subproblem3(other_arm.axes[3], other_arm.p_world_wrist0, other_arm.p_world_shoulder,
                      D, other_arm.points[3])
    Q, _ = solve_ik_branches_batch(other_arm, forward_kinematics(other_arm, q),
                                   swivel_angle(other_arm, q))
    for b in range(8):
        d = np.abs(_wrap(Q[:, b, 3:4] - sp3.theta)).min(axis=1)
        assert d.max() < 1e-7


# --- branches, natural choice, q_ref, wrapping --------------------------------


def test_natural_branch_is_the_mid_range_branch(any_arm):
    """natural_branch is the branch containing arm.neutral(), and solve_ik returns it there."""
    arm = any_arm
    q = arm.neutral()
    sol = solve_ik(arm, forward_kinematics(arm, q), float(swivel_angle(arm, q)))
    assert sol.branch == natural_branch(arm)
    np.testing.assert_allclose(sol.q, q, atol=1e-12)


def test_natural_branch_meaning_on_the_ul_exo7(arm, rng):
    """On the UL-EXO7 the natural branch has |theta6| < pi/2 (wrist+) and theta4 in [0, pi]
    (elbow+), and the paper's literal wrist- sign puts theta6 outside +-pi/2, off the limits."""
    assert natural_branch(arm) == "shoulder- elbow+ wrist+"
    q = arm.random_configurations(2000, rng)
    Q, _ = solve_ik_branches_batch(arm, forward_kinematics(arm, q), swivel_angle(arm, q))
    nat = Q[:, BRANCHES.index("shoulder- elbow+ wrist+")]
    lit = Q[:, BRANCHES.index("shoulder- elbow+ wrist-")]
    assert np.all(np.abs(nat[:, 5]) <= np.pi / 2 + 1e-9)
    assert np.all(np.abs(lit[:, 5]) >= np.pi / 2 - 1e-9)
    assert not np.any(arm.within_limits(lit))
    assert np.all((nat[:, 3] >= -1e-9) & (nat[:, 3] <= np.pi + 1e-9))


def test_without_q_ref_natural_or_nearest_feasible(arm, rng):
    """Without q_ref, q is the natural branch when it is within limits, else the feasible
    solution nearest (wrapped distance) to the natural one."""
    q = arm.random_configurations(400, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    nat = natural_branch(arm)
    seen_fallback = 0
    for i in range(400):
        sol = solve_ik(arm, T[i], phi[i])
        allsol = solve_ik(arm, T[i], phi[i], respect_limits=False)
        k = allsol.all_branches.index(nat)
        q_nat = allsol.all_solutions[k]
        if arm.within_limits(q_nat):
            assert sol.branch == nat
        else:
            seen_fallback += 1
            d = np.sum(_wrap(sol.solutions - q_nat) ** 2, axis=1)
            assert sol.index == int(np.argmin(d))
    assert seen_fallback > 0


def test_q_ref_picks_the_nearest_solution(any_arm, rng):
    """With q_ref = q + small noise, the commanded solution is q itself (off singular sets)."""
    arm = any_arm
    q = arm.random_configurations(300, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    q_ref = q + rng.normal(0.0, 0.01, q.shape)
    qb, status = solve_ik_batch(arm, T, phi, q_ref=q_ref)
    assert np.all(status == IKStatus.OK)
    ok = _singular_measure(arm, q) > 1e-2
    assert ok.mean() > 0.8
    np.testing.assert_allclose(qb[ok], q[ok], atol=1e-9)
    for i in np.flatnonzero(ok)[:30]:
        sol = solve_ik(arm, T[i], phi[i], q_ref=q_ref[i])
        d = np.sum(_wrap(sol.solutions - q_ref[i]) ** 2, axis=1)
        assert sol.index == int(np.argmin(d))


def test_joint_values_are_wrapped_into_the_range(any_arm, rng):
    """Every joint lies in (mid - pi, mid + pi]; so a solution with a 2 pi representative in the
    limits is reported inside them."""
    arm = any_arm
    q = arm.random_configurations(500, rng)
    T = forward_kinematics(arm, q)
    Q, valid = solve_ik_branches_batch(arm, T, rng.uniform(-np.pi, np.pi, 500))
    mid = arm.neutral()
    assert np.all(mid - np.pi - 1e-12 < Q) and np.all(mid + np.pi + 1e-12 >= Q)
    # any representative in range is the reported one
    for shift in (-2 * np.pi, 2 * np.pi):
        other = Q + shift
        inside = (other >= arm.lower) & (other <= arm.upper)
        assert not np.any(inside & ~((arm.lower <= Q) & (arm.upper >= Q)))


def test_respect_limits_filters_and_reports(arm, rng):
    """respect_limits keeps only in-limit rows, all_solutions keeps every distinct branch."""
    q = arm.random_configurations(50, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    for i in range(50):
        sol = solve_ik(arm, T[i], phi[i])
        assert np.all(arm.within_limits(sol.solutions))
        assert len(sol.branches) == len(sol.solutions) >= 1
        assert sol.within_limits == tuple(bool(x) for x in arm.within_limits(sol.all_solutions))
        assert set(sol.branches) <= set(sol.all_branches) <= set(BRANCHES)
        assert sol.branch == sol.branches[sol.index]
        np.testing.assert_array_equal(sol.q, sol.solutions[sol.index])
        np.testing.assert_allclose(sol.p_world_wrist, exo_ctrl.joint_centers(arm, q[i]).wrist,
                                   atol=1e-12)
        np.testing.assert_allclose(sol.p_world_elbow, exo_ctrl.joint_centers(arm, q[i]).elbow,
                                   atol=1e-9)
        with pytest.raises(ValueError):
            sol.q[0] = 1.0  # read-only value object


def test_batch_shapes_and_failed_rows(arm, rng):
    """q_ref may be (7,) or (N, 7); failed rows hold q_ref (or zeros) and their status."""
    q = arm.random_configurations(6, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    T[0, :3, 3] += 5.0  # unreachable
    phi[1] += np.pi  # elbow up: out of the limits on this arm
    ref = arm.neutral()
    qb, st = solve_ik_batch(arm, T, phi, q_ref=ref)
    assert st.dtype.kind == "i" and st.shape == (6,)
    assert st[0] == IKStatus.UNREACHABLE and st[1] == IKStatus.LIMITS
    np.testing.assert_array_equal(qb[0], ref)
    np.testing.assert_array_equal(qb[1], ref)
    qb2, st2 = solve_ik_batch(arm, T, phi, q_ref=np.tile(ref, (6, 1)))
    np.testing.assert_array_equal(qb, qb2)
    qb3, _ = solve_ik_batch(arm, T, phi)
    np.testing.assert_array_equal(qb3[:2], np.zeros((2, 7)))
    assert np.all(np.isfinite(qb3))
    qf, stf = solve_ik_batch(arm, T, phi, respect_limits=False)
    assert stf[1] == IKStatus.OK and stf[0] == IKStatus.UNREACHABLE


# --- errors -------------------------------------------------------------------


def test_unreachable_error_carries_distance_and_reach(arm):
    """A wrist centre beyond U + L raises UnreachableError with the distance and the reach."""
    T = forward_kinematics(arm, arm.neutral())
    T[:3, 3] += np.array([0.0, 0.0, -1.0])
    with pytest.raises(UnreachableError) as info:
        solve_ik(arm, T, 0.0)
    assert info.value.reach == pytest.approx(arm.reach)
    assert info.value.distance > arm.reach[1]


def test_orientation_unreachable_on_the_non_orthogonal_arm(other_arm):
    """In reach but no shoulder/wrist rotation fits: OrientationUnreachableError (an
    UnreachableError), and status UNREACHABLE in the batch."""
    from scipy.spatial.transform import Rotation

    from exo_ctrl.ik.closed_form import ik_constants

    arm = other_arm
    rng = np.random.default_rng(0)
    q = arm.random_configurations(400, rng)
    T = forward_kinematics(arm, q)
    T[:, :3, :3] = Rotation.random(400, random_state=1).as_matrix()
    W = exo_ctrl.joint_centers(arm, q).wrist
    T[:, :3, 3] = W - np.einsum("nij,j->ni", T[:, :3, :3], ik_constants(arm).p_tool_wrist)
    phi = rng.uniform(-np.pi, np.pi, 400)
    _, valid = solve_ik_branches_batch(arm, T, phi)
    none = np.flatnonzero(~valid.any(axis=1))
    assert len(none) > 0
    i = int(none[0])
    with pytest.raises(OrientationUnreachableError) as info:
        solve_ik(arm, T[i], phi[i])
    assert arm.reach[0] <= info.value.distance <= arm.reach[1]
    _, st = solve_ik_batch(arm, T[none], phi[none])
    assert np.all(st == IKStatus.UNREACHABLE)


def test_no_feasible_solution_lists_violations(arm):
    """When every branch breaks a limit, NoFeasibleSolution gives joint, value, limits, excess."""
    q = arm.neutral()
    T = forward_kinematics(arm, q)
    phi = float(swivel_angle(arm, q)) + np.pi
    with pytest.raises(NoFeasibleSolution) as info:
        solve_ik(arm, T, phi)
    viol = info.value.violations
    assert viol and set(viol) <= set(BRANCHES)
    for items in viol.values():
        assert items
        for joint, value, lo, hi, excess in items:
            assert joint in arm.joint_names
            assert excess > 0 and (value < lo or value > hi)
            assert excess == pytest.approx(lo - value if value < lo else value - hi)


@pytest.mark.parametrize("bad", [
    np.eye(3),
    np.full((4, 4), np.nan),
    np.diag([1.0, 1.0, 2.0, 1.0]),
    np.diag([1.0, 1.0, -1.0, 1.0]),
    [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]],
])
def test_invalid_pose_raises(arm, bad):
    """Wrong shape, NaN, non-orthonormal, reflected, bad last row: InvalidInputError."""
    with pytest.raises(InvalidInputError):
        solve_ik(arm, bad, 0.0)
    with pytest.raises(InvalidInputError):
        solve_ik_batch(arm, np.asarray(bad, dtype=float)[None] if np.ndim(bad) == 2 else bad,
                       [0.0])


def test_invalid_swivel_and_q_ref_raise(arm):
    """A NaN or non-scalar swivel, a q_ref of the wrong shape or NaN: InvalidInputError."""
    T = forward_kinematics(arm, arm.neutral())
    for call in (lambda: solve_ik(arm, T, float("nan")),
                 lambda: solve_ik(arm, T, [0.0, 1.0]),
                 lambda: solve_ik(arm, T, "a"),
                 lambda: solve_ik(arm, T, 0.0, q_ref=np.zeros(6)),
                 lambda: solve_ik(arm, T, 0.0, q_ref=np.full(7, np.nan)),
                 lambda: solve_ik_batch(arm, np.stack([T, T]), [0.0, 1.0, 2.0]),
                 lambda: solve_ik_batch(arm, T[None], [0.0], q_ref=np.zeros((2, 7))),
                 lambda: solve_ik_branches_batch(arm, T[None], [np.inf])):
        with pytest.raises(InvalidInputError):
            call()


# --- singular sets --------------------------------------------------------------


def _check_pose(arm, Q, T):
    dp, dr = _pose_errors(arm, np.atleast_2d(Q), np.broadcast_to(T, (len(np.atleast_2d(Q)),
                                                                     4, 4)))
    assert dp.max() < 1e-10 and dr.max() < 1e-10


def test_stretched_arm_is_continuous(arm):
    """theta4 = 0 (elbow circle of radius 0): every branch reproduces the pose, no NaN, and the
    solution at swivel phi is the limit of the bent-arm solutions at the same phi."""
    q0 = np.array([0.3, 0.4, 0.5, 0.0, 0.2, 0.1, 0.1])
    phi = 0.7
    T0 = forward_kinematics(arm, q0)
    s0 = solve_ik(arm, T0, phi, respect_limits=False)
    assert np.all(np.isfinite(s0.all_solutions))
    _check_pose(arm, s0.all_solutions, T0)
    k = s0.all_branches.index(natural_branch(arm))
    prev = None
    for eps in (1e-3, 1e-5, 1e-7):
        q = q0.copy()
        q[3] = eps
        Te = forward_kinematics(arm, q)
        se = solve_ik(arm, Te, phi, respect_limits=False)
        qe = se.all_solutions[se.all_branches.index(natural_branch(arm))]
        dist = np.abs(_wrap(qe - s0.all_solutions[k])).max()
        if prev is not None:
            assert dist < prev  # converges
        prev = dist
    assert prev < 1e-5


def test_elbow_on_axis_one_takes_theta1_from_q_ref(arm):
    """Elbow on the first shoulder axis: theta1 comes from q_ref (or 0), the pose and swivel are
    reproduced, and q is recovered exactly from q_ref."""
    p_sh = arm.p_world_elbow0 - arm.p_world_shoulder
    th2, _ = subproblem1(arm.axes[1], p_sh, arm.upper_arm_length * arm.axes[0] *
                         np.sign(np.dot(arm.axes[0], p_sh) or 1.0))
    for target in (arm.axes[0], -arm.axes[0]):
        th2, _ = subproblem1(arm.axes[1], p_sh / np.linalg.norm(p_sh), target)
        q = np.array([0.3, th2[0], 0.5, 1.0, 0.2, 0.1, 0.1])
        E = exo_ctrl.joint_centers(arm, q).elbow - arm.p_world_shoulder
        if np.linalg.norm(np.cross(E, arm.axes[0])) > 1e-12:
            continue  # this sign is not reachable by rotating about axis 2
        T = forward_kinematics(arm, q)
        phi = float(swivel_angle(arm, q))
        sol = solve_ik(arm, T, phi, q_ref=q, respect_limits=False)
        assert all(f & IKFlag.SHOULDER_SINGULAR for f in sol.flags)
        np.testing.assert_allclose(sol.q, q, atol=1e-12)
        _check_pose(arm, sol.all_solutions, T)
        np.testing.assert_allclose(_wrap(swivel_angle(arm, sol.all_solutions) - phi), 0,
                                   atol=1e-10)
        sol0 = solve_ik(arm, T, phi, respect_limits=False)
        np.testing.assert_allclose(sol0.all_solutions[:, 0], 0.0, atol=1e-15)
        _check_pose(arm, sol0.all_solutions, T)


@pytest.mark.parametrize("theta6", [np.pi / 2, -np.pi / 2])
def test_wrist_axes_aligned_take_theta5_from_q_ref(arm, theta6):
    """Axis 7 along axis 5 (theta6 = +-pi/2 here): theta5 from q_ref, pose reproduced."""
    q = np.array([0.3, 0.2, 0.5, 1.0, 0.2, theta6, 0.1])
    T = forward_kinematics(arm, q)
    phi = float(swivel_angle(arm, q))
    sol = solve_ik(arm, T, phi, q_ref=q, respect_limits=False)
    assert all(f & IKFlag.WRIST_SINGULAR for f in sol.flags)
    np.testing.assert_allclose(sol.q, q, atol=1e-12)
    np.testing.assert_allclose(sol.all_solutions[:, 4], 0.2, atol=1e-15)
    _check_pose(arm, sol.all_solutions, T)
    Q, valid = solve_ik_branches_batch(arm, T[None], [phi], q_ref=q)
    assert valid.all() and np.all(np.isfinite(Q))
    _check_pose(arm, Q[0], T)


# --- tracking -------------------------------------------------------------------


def _track(arm, q_path, respect_limits=False):
    T = forward_kinematics(arm, q_path)
    phi = swivel_angle(arm, q_path)
    out = [q_path[0]]
    for i in range(1, len(q_path)):
        out.append(solve_ik(arm, T[i], phi[i], q_ref=out[-1],
                            respect_limits=respect_limits).q)
    return np.array(out), T


@pytest.mark.parametrize("which", ["shoulder", "wrist", "stretched", "plain"])
def test_tracking_never_jumps_branch(arm, other_arm, which):
    """Along smooth joint paths that pass close to the singular sets, solve_ik with q_ref =
    the previous solution follows the path: no branch jump, q(t) recovered."""
    t = np.linspace(0.0, 1.0, 400)
    base = np.array([0.3, 0.2, 0.5, 1.0, 0.2, 0.1, 0.1])
    amp = np.array([0.4, 0.0, 0.6, 0.3, 0.5, 0.3, 0.3])
    q = base + amp * np.sin(2 * np.pi * t)[:, None]
    test_arm = arm
    if which == "shoulder":
        p_sh = (arm.p_world_elbow0 - arm.p_world_shoulder) / arm.upper_arm_length
        th2, _ = subproblem1(arm.axes[1], p_sh, arm.axes[0])
        q[:, 1] = th2[0] + 1e-3 + 0.5 * (t - 0.5) ** 2  # closest approach 1e-3 rad
    elif which == "wrist":
        q[:, 5] = np.pi / 2 - 1e-3 - 0.5 * (t - 0.5) ** 2
    elif which == "stretched":
        q[:, 3] = 1e-3 + 0.8 * (t - 0.5) ** 2
    else:
        test_arm = other_arm
        q = other_arm.neutral() + 0.3 * np.sin(2 * np.pi * t)[:, None] * np.linspace(
            1, 2, 7)
    got, T = _track(test_arm, q)
    err = np.abs(_wrap(got - q)).max(axis=1)
    assert err.max() < 1e-6
    _check_pose(test_arm, got, T)


def test_tracking_through_the_shoulder_singularity_is_continuous(arm):
    """A path straight through the elbow-on-axis-1 singularity: the tracked joints stay
    continuous (bounded steps) and reproduce every pose."""
    p_sh = (arm.p_world_elbow0 - arm.p_world_shoulder) / arm.upper_arm_length
    th2, _ = subproblem1(arm.axes[1], p_sh, arm.axes[0])
    t = np.linspace(-1.0, 1.0, 401)  # t = 0 hits the singular set exactly
    q = np.tile([0.3, 0.0, 0.5, 1.0, 0.2, 0.1, 0.1], (len(t), 1))
    q[:, 1] = th2[0] + 0.2 * t
    q[:, 0] = 0.3 + 0.2 * t
    got, T = _track(arm, q)
    _check_pose(arm, got, T)
    steps = np.abs(_wrap(np.diff(got, axis=0))).max(axis=1)
    assert steps.max() < 0.05  # input step 1e-3 rad: no jump of a branch (~pi)


def test_branches_are_continuous_in_swivel(any_arm, rng):
    """For a fixed pose, each labelled branch varies continuously over a dense swivel grid
    (the property the feasible-interval search brackets limit crossings with)."""
    arm = any_arm
    q = arm.neutral()
    T = forward_kinematics(arm, q)
    phi = np.linspace(-np.pi, np.pi, 20001)
    Q, valid = solve_ik_branches_batch(arm, T, phi)  # one pose, many swivel angles
    Q2, _ = solve_ik_branches_batch(arm, np.broadcast_to(T, (len(phi), 4, 4)), phi)
    np.testing.assert_array_equal(Q, Q2)
    assert valid.all()
    steps = np.abs(_wrap(np.diff(Q, axis=0)))
    assert np.percentile(steps.max(axis=2), 99.9) < 0.01
    # wrapped steps are small everywhere away from singular crossings
    assert (steps.max(axis=2) > 0.05).sum() <= 8


def test_ik_subproblems_match_the_generic_ones(any_arm, rng):
    """The IK's specialised subproblem-2 steps (shoulder on Pe0, wrist on P7) give the angles
    of the generic subproblem2, fed with targets read from Pinocchio (Eqs 8, 22)."""
    from exo_ctrl.ik.subproblems import subproblem2

    arm = any_arm
    q = arm.random_configurations(200, rng)
    q = q[_singular_measure(arm, q) > 1e-2]
    T = forward_kinematics(arm, q)
    Q, _ = solve_ik_branches_batch(arm, T, swivel_angle(arm, q))
    data = arm.create_data()
    pin.forwardKinematics(arm.model, data, np.zeros(7))
    R4_0 = data.oMi[4].rotation.copy()
    w = arm.axes
    p_sh = w[2] * np.sign(np.dot(w[2], arm.p_world_elbow0 - arm.p_world_shoulder))
    for i in range(len(q)):
        J = pin.computeJointJacobians(arm.model, data, q[i])
        d_sh = J[3:, 2] * np.sign(np.dot(w[2], p_sh))  # world axis 3 = R12 w3
        R1234 = data.oMi[4].rotation @ R4_0.T
        d_w = R1234.T @ J[3:, 6]  # R567 w7
        sh = subproblem2(w[0], w[1], p_sh, d_sh)
        wr = subproblem2(w[4], w[5], w[6], d_w)
        b = int(np.argmin(np.abs(_wrap(Q[i] - q[i])).max(axis=1)))
        s_col = (b >> 2) & 1  # column 0 = "+" sign of Eq. 14, as the branch label
        w_col = b & 1
        np.testing.assert_allclose(_wrap(Q[i, b, :2] - [sh.theta_i[0, s_col],
                                                        sh.theta_j[0, s_col]]), 0, atol=1e-9)
        np.testing.assert_allclose(_wrap(Q[i, b, 4:6] - [wr.theta_i[0, w_col],
                                                         wr.theta_j[0, w_col]]), 0, atol=1e-9)


def test_parallel_subproblem_axes_raise_model_error(arm):
    """An arm whose axes 1 and 2 are parallel cannot use the closed form: ModelError."""
    from dataclasses import replace

    from exo_ctrl.exceptions import ModelError
    from exo_ctrl.ik import _kernel
    from exo_ctrl.ik.closed_form import ik_constants

    c = ik_constants(arm)
    w = np.array(c.w)
    w[1] = w[0]
    with pytest.raises(ModelError):
        _kernel.pack(replace(c, w=w))


@pytest.fixture(scope="module")
def tilted_arm(tmp_path_factory):
    """The UL-EXO7 with its upper-arm rotation axis tilted off the upper arm (Pe0 off axis 3)."""
    src = exo_ctrl.arm.embedded_urdf_path("right").read_text()
    old = ('<origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n'
           '    <limit lower="-1.57079632679"')
    assert src.count(old) == 1
    text = src.replace(old, old.replace('<axis xyz="0 0 1"/>', '<axis xyz="0.6 0 0.8"/>'))
    path = tmp_path_factory.mktemp("tilted") / "ul_exo7_tilted.urdf"
    path.write_text(text)
    return exo_ctrl.load_arm(path, joints=exo_ctrl.arm.UL_EXO7_JOINTS, tool_frame="hand")


def test_round_trip_with_the_elbow_off_axis_3(tilted_arm, rng):
    """With Pe0 off axis 3 the shoulder subproblem is solved per elbow branch: the round trip
    through Pinocchio still recovers q and reproduces T and phi (scalar and batch agree)."""
    arm = tilted_arm
    q = arm.random_configurations(20_000, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    Q, valid = solve_ik_branches_batch(arm, T, phi)
    err = np.abs(_wrap(Q - q[:, None, :])).max(axis=2).min(axis=1)
    missed = np.flatnonzero(err > 1e-9)
    assert np.all(_singular_measure(arm, q[missed]) < 2e-3)
    ok = valid.reshape(-1)
    flat = Q.reshape(-1, 7)[ok]
    dp, dr = _pose_errors(arm, flat, np.repeat(T, 8, axis=0)[ok])
    assert dp.max() < 1e-10 and dr.max() < 1e-10
    dphi = np.abs(_wrap(swivel_angle(arm, flat) - np.repeat(phi, 8)[ok]))
    assert dphi.max() < 1e-10
    for i in range(50):
        sol = solve_ik(arm, T[i], phi[i], respect_limits=False)
        for lab, qs in zip(sol.all_branches, sol.all_solutions, strict=True):
            np.testing.assert_allclose(qs, Q[i, BRANCHES.index(lab)], atol=1e-9)


def test_arbitrary_poses_and_swivels(any_arm):
    """Random rotations, wrist positions in and out of reach and any swivel: no NaN, and every
    branch reported valid reproduces T and phi through Pinocchio."""
    from scipy.spatial.transform import Rotation

    arm = any_arm
    rng = np.random.default_rng(11)
    n = 5000
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=3).as_matrix()
    T[:, :3, 3] = arm.p_world_shoulder + rng.normal(size=(n, 3)) * 0.3
    phi = rng.uniform(-4.0, 4.0, n)
    Q, valid = solve_ik_branches_batch(arm, T, phi)
    assert np.all(np.isfinite(Q)) and 0.3 < valid.any(axis=1).mean() < 1.0
    ok = valid.reshape(-1)
    flat = Q.reshape(-1, 7)[ok]
    dp, dr = _pose_errors(arm, flat, np.repeat(T, 8, axis=0)[ok])
    assert dp.max() < 1e-10 and dr.max() < 1e-10
    dphi = np.abs(_wrap(swivel_angle(arm, flat) - np.repeat(phi, 8)[ok]))
    assert dphi.max() < 1e-10
    qb, status = solve_ik_batch(arm, T, phi)
    assert np.all(np.isfinite(qb))
    assert set(np.unique(status)) == {IKStatus.OK, IKStatus.UNREACHABLE, IKStatus.LIMITS}
    assert np.array_equal(status == IKStatus.UNREACHABLE, ~valid.any(axis=1))


def test_left_arm_round_trip_and_natural_branch(left_arm, rng):
    """The mirrored left UL-EXO7: round trip through Pinocchio; its natural branch is the
    branch of its mid-range configuration, with |theta6| < pi/2 and theta4 in [0, pi]."""
    arm = left_arm
    q = arm.random_configurations(10_000, rng)
    T = forward_kinematics(arm, q)
    phi = swivel_angle(arm, q)
    Q, valid = solve_ik_branches_batch(arm, T, phi)
    assert valid.all()
    err = np.abs(_wrap(Q - q[:, None, :])).max(axis=2).min(axis=1)
    assert np.all(_singular_measure(arm, q[err > 1e-9]) < 2e-3)
    dp, dr = _pose_errors(arm, Q.reshape(-1, 7), np.repeat(T, 8, axis=0))
    assert dp.max() < 1e-10 and dr.max() < 1e-10
    qm = arm.neutral()
    sol = solve_ik(arm, forward_kinematics(arm, qm), float(swivel_angle(arm, qm)))
    assert sol.branch == natural_branch(arm)
    nat = Q[:, BRANCHES.index(natural_branch(arm))]
    assert np.all(np.abs(nat[:, 5]) <= np.pi / 2 + 1e-9)  # wrist flexion within +-90 deg
    assert np.all((nat[:, 3] >= -1e-9) & (nat[:, 3] <= np.pi + 1e-9))  # elbow flexes forward
