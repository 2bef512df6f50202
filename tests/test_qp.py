"""Tests of the proxsuite QP IK: swivel Jacobian, convergence, limits, errors."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl.exceptions import InvalidInputError, SolverError
from exo_ctrl.ik.qp import QPIKResult, QPIKWorkspace, solve_ik_qp, swivel_jacobian


def _fd_swivel_gradient(arm: exo_ctrl.Arm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite differences of the foundation's swivel_angle, stepping with pin.integrate."""
    grad = np.empty(7)
    for i in range(7):
        dv = np.zeros(7)
        dv[i] = h
        plus = exo_ctrl.swivel_angle(arm, pin.integrate(arm.model, q, dv))
        minus = exo_ctrl.swivel_angle(arm, pin.integrate(arm.model, q, -dv))
        grad[i] = np.angle(np.exp(1j * (plus - minus))) / (2.0 * h)
    return grad


def _targets(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """Random in-limit configurations away from the stretched elbow, their poses and swivels."""
    qs = arm.random_configurations(n, rng)
    qs[:, 3] = np.clip(qs[:, 3], arm.lower[3] + 0.05, arm.upper[3] - 0.05)
    return qs, exo_ctrl.forward_kinematics(arm, qs), exo_ctrl.swivel_angle(arm, qs)


def _perturbed(arm: exo_ctrl.Arm, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """q plus up to 0.5 rad per joint, reflected back inside the limits."""
    q0 = q + rng.uniform(-0.5, 0.5, 7)
    q0 = np.where(q0 < arm.lower, 2 * arm.lower - q0, q0)
    q0 = np.where(q0 > arm.upper, 2 * arm.upper - q0, q0)
    return np.clip(q0, arm.lower, arm.upper)


def _independent_errors(arm: exo_ctrl.Arm, q: np.ndarray, T: np.ndarray,
                        phi: float) -> tuple[float, float, float]:
    """Position, rotation and swivel errors of q recomputed through the foundation's FK."""
    T_q = exo_ctrl.forward_kinematics(arm, q)
    dp = float(np.linalg.norm(T_q[:3, 3] - T[:3, 3]))
    dr = float(np.linalg.norm(pin.log3(T[:3, :3].T @ T_q[:3, :3])))
    ds = float(abs(np.angle(np.exp(1j * (exo_ctrl.swivel_angle(arm, q) - phi)))))
    return dp, dr, ds


# --- the swivel Jacobian ----------------------------------------------------------------


@pytest.mark.parametrize("which", ["arm", "other_arm", "left_arm"])
def test_swivel_jacobian_matches_finite_differences(which, request, rng):
    """d(phi)/dq from the elbow/wrist Jacobians equals central differences via pin.integrate."""
    arm = request.getfixturevalue(which)
    qs, _, _ = _targets(arm, rng, 40)
    for q in qs:
        phi, grad = swivel_jacobian(arm, q)
        assert phi == pytest.approx(float(exo_ctrl.swivel_angle(arm, q)), abs=1e-12)
        fd = _fd_swivel_gradient(arm, q)
        scale = max(1.0, float(np.abs(fd).max()))
        np.testing.assert_allclose(grad, fd, atol=1e-7 * scale * scale, rtol=0.0)


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_solver_swivel_row_equals_frame_jacobian_form(which, request, rng):
    """The solver's fused row F . J_world[:, :4] equals r d(phi)/dq from the frame Jacobians."""
    from exo_ctrl.ik.qp import _swivel_and_gradients, _swivel_wrench

    arm = request.getfixturevalue(which)
    data = arm.create_data()
    for q in _targets(arm, rng, 20)[0]:
        _, grad = swivel_jacobian(arm, q)
        pin.computeJointJacobians(arm.model, data, q)
        pin.updateFramePlacements(arm.model, data)
        p_E = data.oMf[arm.frame_ids["elbow_center"]].translation.tolist()
        p_W = data.oMf[arm.frame_ids["wrist_center"]].translation.tolist()
        _, r, g_e, g_w = _swivel_and_gradients(arm.p_world_shoulder.tolist(), p_E, p_W,
                                               arm.down.tolist())
        row = np.zeros(7)
        row[:4] = _swivel_wrench(p_E, p_W, g_e, g_w) @ data.J[:, :4]
        np.testing.assert_allclose(row, r * grad, atol=1e-12)


def test_swivel_jacobian_undefined_on_stretched_arm(arm):
    """With the elbow straight (on the shoulder-wrist axis) swivel_jacobian raises."""
    q = np.zeros(7)
    with pytest.raises(InvalidInputError, match="undefined"):
        swivel_jacobian(arm, q)


def test_swivel_jacobian_predicts_first_order_change(arm, rng):
    """phi(q + t dq) - phi(q) - t J dq shrinks as t^2 along random directions."""
    q = _targets(arm, rng, 1)[0][0]
    phi, grad = swivel_jacobian(arm, q)
    dq = rng.normal(size=7)
    rem = []
    for t in (1e-2, 1e-3):
        phi_t = float(exo_ctrl.swivel_angle(arm, pin.integrate(arm.model, q, t * dq)))
        rem.append(abs(phi_t - phi - t * grad @ dq))
    assert rem[1] < rem[0] / 50.0


def test_swivel_jacobian_rejects_bad_q(arm):
    """A q of the wrong shape or with NaN raises InvalidInputError."""
    with pytest.raises(InvalidInputError):
        swivel_jacobian(arm, np.zeros(6))
    with pytest.raises(InvalidInputError):
        swivel_jacobian(arm, np.zeros((2, 7)))
    with pytest.raises(InvalidInputError):
        swivel_jacobian(arm, np.full(7, np.nan))


# --- convergence ------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_qp_ik_converges_from_perturbed_starts(which, request, rng):
    """From the target q + up to 0.5 rad per joint, errors reach 1e-10 (checked by FK)."""
    arm = request.getfixturevalue(which)
    qs, T, phi = _targets(arm, rng, 150)
    ws = QPIKWorkspace(arm)
    converged = 0
    iterations = []
    for k in range(len(qs)):
        res = solve_ik_qp(arm, T[k], phi[k], _perturbed(arm, qs[k], rng), workspace=ws)
        assert isinstance(res, QPIKResult)
        if res.converged:
            converged += 1
            iterations.append(res.iterations)
            dp, dr, ds = _independent_errors(arm, res.q, T[k], phi[k])
            assert dp <= 2e-10 and dr <= 2e-10 and ds <= 2e-10
            assert max(res.position_error, res.rotation_error, res.swivel_error) <= 1e-10
    assert converged >= 148
    assert np.median(iterations) <= 20


def test_qp_ik_reports_its_own_errors_honestly(arm, rng):
    """The errors in QPIKResult equal the ones recomputed by FK, also when not converged."""
    qs, T, phi = _targets(arm, rng, 10)
    for k in range(10):
        res = solve_ik_qp(arm, T[k], phi[k], arm.neutral(), max_iterations=2)
        dp, dr, ds = _independent_errors(arm, res.q, T[k], phi[k])
        assert res.position_error == pytest.approx(dp, rel=1e-6, abs=1e-12)
        assert res.rotation_error == pytest.approx(dr, rel=1e-6, abs=1e-12)
        assert res.swivel_error == pytest.approx(ds, rel=1e-6, abs=1e-12)
        assert res.converged == (max(dp, dr, ds) <= 1e-10)
        assert res.iterations <= 2


def test_qp_ik_already_solved_needs_no_iteration(arm, rng):
    """Starting at an exact solution returns it after zero QPs."""
    qs, T, phi = _targets(arm, rng, 1)
    res = solve_ik_qp(arm, T[0], phi[0], qs[0])
    assert res.converged and res.iterations == 0
    np.testing.assert_array_equal(res.q, qs[0])


def test_qp_ik_warm_start_option_converges(arm, rng):
    """proxsuite's WARM_START_WITH_PREVIOUS_RESULT initial guess gives the same solutions."""
    qs, T, phi = _targets(arm, rng, 20)
    ws_eq = QPIKWorkspace(arm)
    ws_warm = QPIKWorkspace(arm, initial_guess="warm_start")
    for k in range(20):
        q0 = _perturbed(arm, qs[k], rng)
        a = solve_ik_qp(arm, T[k], phi[k], q0, workspace=ws_eq)
        b = solve_ik_qp(arm, T[k], phi[k], q0, workspace=ws_warm)
        if a.converged and b.converged:
            np.testing.assert_allclose(a.q, b.q, atol=1e-8)
    assert ws_warm.qp_solves > 0 and ws_eq.qp_solves > 0


def test_qp_ik_neutral_start_reaches_a_solution_often(arm, rng):
    """From the neutral pose, most random targets converge, each to a valid solution."""
    qs, T, phi = _targets(arm, rng, 60)
    n_conv = 0
    for k in range(60):
        res = solve_ik_qp(arm, T[k], phi[k], arm.neutral())
        if res.converged:
            n_conv += 1
            assert max(_independent_errors(arm, res.q, T[k], phi[k])) <= 2e-10
    assert n_conv >= 30  # a local method: see validate_ik.py for the measured fraction


# --- limits -----------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_returned_q_is_always_within_limits(which, request, rng):
    """Whatever the target (reachable or not) and start, the returned q respects the limits."""
    arm = request.getfixturevalue(which)
    qs, T, phi = _targets(arm, rng, 40)
    T_far = T.copy()
    T_far[:20, :3, 3] *= 3.0  # unreachable positions
    for k in range(40):
        q0 = arm.random_configurations(1, rng)[0]
        res = solve_ik_qp(arm, T_far[k], rng.uniform(-np.pi, np.pi), q0, max_iterations=30)
        assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)
        if k < 20:
            assert not res.converged


def test_start_outside_limits_is_projected_with_a_warning(arm, rng):
    """A q0 outside the limits warns, is projected, and the solve still converges."""
    qs, T, phi = _targets(arm, rng, 1)
    q0 = qs[0].copy()
    q0[0] = arm.upper[0] + 0.3
    with pytest.warns(UserWarning, match="outside the joint limits"):
        res = solve_ik_qp(arm, T[0], phi[0], q0)
    assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)
    assert res.converged


def test_start_inside_limits_does_not_warn(arm, rng):
    """An in-limit start raises no warning."""
    qs, T, phi = _targets(arm, rng, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        solve_ik_qp(arm, T[0], phi[0], arm.neutral())


def test_result_q_is_read_only(arm, rng):
    """QPIKResult.q cannot be modified in place."""
    qs, T, phi = _targets(arm, rng, 1)
    res = solve_ik_qp(arm, T[0], phi[0], qs[0])
    with pytest.raises(ValueError):
        res.q[0] = 1.0


# --- errors -----------------------------------------------------------------------------


def test_bad_inputs_raise_invalid_input(arm, rng):
    """NaN target, non-rigid target, batched target, bad swivel, bad q0, bad options raise."""
    qs, T, phi = _targets(arm, rng, 2)
    q0 = arm.neutral()
    bad_T = T[0].copy()
    bad_T[0, 3] = np.nan
    skew = T[0].copy()
    skew[:3, :3] *= 1.1
    cases = [
        dict(T_world_tool=bad_T),
        dict(T_world_tool=skew),
        dict(T_world_tool=T),
        dict(T_world_tool=np.eye(3)),
        dict(swivel=np.nan),
        dict(swivel=np.zeros(2)),
        dict(swivel="a"),
        dict(q0=np.zeros(6)),
        dict(q0=np.zeros((2, 7))),
        dict(q0=np.full(7, np.inf)),
        dict(max_iterations=0),
        dict(max_iterations=2.5),
        dict(tolerance=0.0),
        dict(tolerance=np.nan),
        dict(max_step=-1.0),
        dict(position_weight=0.0),
        dict(damping=-1.0),
        dict(workspace=QPIKWorkspace(exo_ctrl.load_arm(side="left"))),
    ]
    for case in cases:
        kwargs = dict(T_world_tool=T[0], swivel=phi[0], q0=q0)
        kwargs.update(case)
        with pytest.raises(InvalidInputError):
            solve_ik_qp(arm, kwargs.pop("T_world_tool"), kwargs.pop("swivel"),
                        kwargs.pop("q0"), **kwargs)


def test_unknown_initial_guess_raises(arm):
    """QPIKWorkspace rejects an unknown initial-guess name."""
    with pytest.raises(InvalidInputError, match="initial_guess"):
        QPIKWorkspace(arm, initial_guess="hot")


def test_infeasible_qp_raises_solver_error_with_status(arm):
    """A QP proxsuite cannot solve (empty box) raises SolverError carrying proxsuite's status."""
    import proxsuite

    ws = QPIKWorkspace(arm, qp_max_iterations=50)
    with pytest.raises(SolverError) as info:
        ws.solve_qp(np.eye(7), np.ones(7), np.ones(7), -np.ones(7))
    assert isinstance(info.value.status, proxsuite.proxqp.QPSolverOutput)
    assert info.value.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    # The workspace recovers: the next QP is solved.
    x = ws.solve_qp(np.eye(7), np.ones(7), -0.5 * np.ones(7), np.ones(7))
    np.testing.assert_allclose(x, -0.5 * np.ones(7), atol=1e-8)


def test_solver_failure_inside_solve_ik_qp_is_wrapped(arm, rng):
    """A proxsuite failure during the IK surfaces as SolverError, not a proxsuite exception."""
    qs, T, phi = _targets(arm, rng, 1)
    ws = QPIKWorkspace(arm, qp_max_iterations=1, eps_abs=1e-300)
    q0 = arm.lower + 1e-3  # steps run into the limits: the box is active, 1 iteration fails
    with pytest.raises(SolverError):
        for _ in range(5):
            solve_ik_qp(arm, T[0], phi[0], q0, workspace=ws, max_iterations=10)


def test_failed_qp_is_retried_in_a_fresh_workspace(arm):
    """A QP that fails in a crippled proxsuite state is solved again from scratch."""
    ws = QPIKWorkspace(arm)
    H, g = np.eye(7), 10.0 * np.ones(7)
    lo, hi = -np.ones(7), np.ones(7)
    ws.solve_qp(H, g, lo, hi)
    ws.qp.settings.max_iter = 1  # cripple the live proxsuite object, not the workspace
    x = ws.solve_qp(H, 2.0 * g, lo, hi)
    np.testing.assert_allclose(x, -np.ones(7), atol=1e-8)
    assert ws.qp_retries == 1
    assert ws.qp.settings.max_iter == ws.qp_max_iterations


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_qp_ik_agrees_with_the_closed_form(which, request, rng):
    """From a perturbed closed-form solution the QP IK ends on one of the closed-form branches."""
    arm = request.getfixturevalue(which)
    qs, T, phi = _targets(arm, rng, 60)
    agree = 0
    for k in range(60):
        sol = exo_ctrl.solve_ik(arm, T[k], float(phi[k]))
        res = solve_ik_qp(arm, T[k], phi[k], _perturbed(arm, sol.q, rng))
        if not res.converged:
            continue
        d = np.abs(np.angle(np.exp(1j * (sol.all_solutions - res.q)))).max(axis=1)
        assert d.min() < 1e-6  # the task errors are <= 1e-10; joints differ by error / sigma
        agree += 1
    assert agree >= 58


def test_qp_ik_round_trip_property(arm):
    """Property: QP IK from any in-limit q + dq, when converged, reproduces FK(q) and phi(q)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    unit = st.floats(0.0, 1.0, allow_nan=False)
    outcomes: list[bool] = []

    @settings(max_examples=40, deadline=None, derandomize=True, database=None)
    @given(st.lists(unit, min_size=7, max_size=7), st.lists(st.floats(-0.3, 0.3), min_size=7,
                                                            max_size=7))
    def check(fractions, delta):
        q = arm.lower + np.asarray(fractions) * (arm.upper - arm.lower)
        q[3] = max(q[3], arm.lower[3] + 0.05)
        T = exo_ctrl.forward_kinematics(arm, q)
        phi = float(exo_ctrl.swivel_angle(arm, q))
        q0 = np.clip(q + np.asarray(delta), arm.lower, arm.upper)
        res = solve_ik_qp(arm, T, phi, q0)
        assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)
        outcomes.append(res.converged)
        if res.converged:
            assert max(_independent_errors(arm, res.q, T, phi)) <= 2e-10

    check()
    assert np.mean(outcomes) >= 0.9


def test_default_workspace_is_per_thread_and_reused(arm, rng):
    """Without a workspace argument each thread gets its own, reused across calls."""
    import threading

    from exo_ctrl.ik.qp import _default_workspace

    qs, T, phi = _targets(arm, rng, 2)
    main_ws = _default_workspace(arm)
    assert _default_workspace(arm) is main_ws
    seen = {}

    def worker() -> None:
        seen["ws"] = _default_workspace(arm)
        seen["res"] = solve_ik_qp(arm, T[0], phi[0], _perturbed(arm, qs[0], rng))

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen["ws"] is not main_ws
    assert seen["res"].converged


# --- homotopy start ---------------------------------------------------------------------


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_elbow_target_matches_the_swivel_module(which, request, rng):
    """The solver's scalar elbow target equals swivel.elbow_circle(...).elbow(phi)."""
    from exo_ctrl.ik.qp import _elbow_target
    from exo_ctrl.swivel import elbow_circle

    arm = request.getfixturevalue(which)
    S = arm.p_world_shoulder
    for _ in range(200):  # reachable and unreachable wrists (|W - S| up to 2 reach)
        W = S + rng.normal(size=3) * arm.reach[1]
        phi = float(rng.uniform(-np.pi, np.pi))
        ref = elbow_circle(S, W, arm.upper_arm_length, arm.forearm_length,
                           arm.down).elbow(phi)
        got = _elbow_target(S.tolist(), W.tolist(), arm.upper_arm_length,
                            arm.forearm_length, arm.down.tolist(), phi)
        np.testing.assert_allclose(got, ref, atol=1e-12)


def test_staged_start_off_converges_from_perturbed_starts(arm, rng):
    """Without the homotopy stage the plain QP iteration still converges near a solution."""
    qs, T, phi = _targets(arm, rng, 40)
    for k in range(40):
        res = solve_ik_qp(arm, T[k], phi[k], _perturbed(arm, qs[k], rng), staged_start=False)
        assert res.converged
        assert max(_independent_errors(arm, res.q, T[k], phi[k])) <= 2e-10


def test_staged_start_helps_from_the_neutral_pose(arm):
    """From the neutral pose the homotopy start converges on more random targets than without."""
    rng = np.random.default_rng(7)
    qs = arm.random_configurations(150, rng)
    T, phi = exo_ctrl.forward_kinematics(arm, qs), exo_ctrl.swivel_angle(arm, qs)
    on = off = 0
    for k in range(150):
        res = solve_ik_qp(arm, T[k], phi[k], arm.neutral())
        on += res.converged
        if res.converged:
            assert max(_independent_errors(arm, res.q, T[k], phi[k])) <= 2e-10
        off += solve_ik_qp(arm, T[k], phi[k], arm.neutral(), staged_start=False).converged
    assert on > off


def test_bad_stage_tolerance_raises(arm, rng):
    """A non-positive stage_tolerance raises InvalidInputError."""
    qs, T, phi = _targets(arm, rng, 1)
    with pytest.raises(InvalidInputError, match="stage_tolerance"):
        solve_ik_qp(arm, T[0], phi[0], arm.neutral(), stage_tolerance=0.0)


def test_validate_ik_multistart_seeds_are_fixed_and_in_limits(arm, left_arm):
    """validate_ik's multi-start seeds depend on the limits only: neutral first, all in limits."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "validate_ik.py"
    spec = importlib.util.spec_from_file_location("validate_ik_seeds", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["validate_ik_seeds"] = mod
    spec.loader.exec_module(mod)
    for a in (arm, left_arm):
        seeds = mod.fixed_seeds(a)
        assert seeds.shape == (5, 7)
        np.testing.assert_array_equal(seeds[0], a.neutral())
        assert np.all(a.within_limits(seeds))
        np.testing.assert_array_equal(seeds, mod.fixed_seeds(a))
        moved = np.abs(seeds[1:] - a.neutral()) > 0
        assert moved[:, :2].sum() == 4 and not moved[:, 2:].any()
