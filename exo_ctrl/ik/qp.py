"""Numerical IK as a sequence of proxsuite QPs: the independent check of the closed form.

Each iteration linearises two tasks at the current configuration q and solves one
dense QP with proxsuite for the step dq:

- the tool pose error e(q) = log6(T_des_tool) [m, rad], expressed in the desired
  (target) frame, T_des_tool = T_world_des^-1 T_world_tool. Its exact first-order
  change is Jlog6(T_des_tool) J_tool dq, with J_tool the Pinocchio frame Jacobian of
  the tool in its LOCAL frame (the matching frame: T_tool(q + dq) = T_tool exp(J_tool dq));
- the swivel error phi(q) - phi_des of Eq. 6, with d(phi)/dq derived in closed form
  through the Pinocchio Jacobians of the elbow and wrist centres
  (:func:`swivel_jacobian`). In the solver this row is multiplied by r, the elbow's
  distance from the shoulder-wrist axis (the residual becomes the elbow's arc length
  r (phi - phi_des) [m]), which keeps it bounded where the arm stretches and phi is
  undefined; a row scaling does not change the Gauss-Newton step of the square system.

The QP is

    min_dq 1/2 |W (J dq + e)|^2 + 1/2 lambda |dq|^2
    s.t.   max(lower - q, -max_step) <= dq <= min(upper - q, max_step)

(joint position limits and a step bound as one box), W = diag(position_weight / reach
x3, rotation_weight x3, swivel_weight / reach), lambda = damping + adaptive_damping
|W e|^2: a Levenberg-Marquardt damping that vanishes with the error, so the last steps
are Gauss-Newton steps and converge quadratically. It is solved for dq / |W e| so that
proxsuite's absolute tolerance is relative to the step.

The proxsuite ``dense.QP`` is allocated and initialised once per
:class:`QPIKWorkspace` and then only updated. Its default initial guess is the QP's
equality-constrained (here: unconstrained) minimiser; proxsuite's warm start from the
previous result is available (``initial_guess="warm_start"``) but measured worse on
400 perturbed UL-EXO7 starts (scripts/benchmarks/bench_qp.py): 1.4 instead of 0.27
proxsuite iterations per QP and about 48 instead of 39 us per IK iteration (the previous
step is no guess for the next one).

Per iteration the Python side makes about 30 numpy / Pinocchio calls, all into buffers
allocated once per workspace: one product aug^T aug (aug = [W J | W e / s]) gives the
Hessian and the scaled linear term, the pose and swivel rows come from one product with
the WORLD joint Jacobian, and the 3-vectors of the swivel row are floats.

From a far start, the first QPs solve a reduced problem (homotopy, ``staged_start``):
joints 1-4 bring the elbow and wrist centres to their targets (both follow from the
target pose and swivel through the swivel geometry, Eqs 1-6), the wrist joints held;
then the full task. Position targets for the two centres are better conditioned than the
pose error for picking the shoulder's branch: from the mid-range pose of the UL-EXO7 this
raised the converged fraction on random targets from 70 % to 80 %.

This module shares nothing with the closed-form IK beyond :class:`~exo_ctrl.arm.Arm`
and the swivel convention of :mod:`exo_ctrl.swivel` (Eqs 1-6): it is the independent
check of the closed form.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import proxsuite

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, SolverError
from exo_ctrl.geometry import swivel_gradient, wrap_angle
from exo_ctrl.swivel import frame_floats

FloatArray = npt.NDArray[np.float64]

_LOCAL = pin.ReferenceFrame.LOCAL
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_frame_placement = pin.updateFramePlacement
_TWO_PI = 2.0 * math.pi
try:  # the clip ufunc behind np.clip, without np.clip's Python wrapper (about 2 us a call)
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    _clip = np.clip
_POSE_TOL = 1e-6  # rotation orthonormality and last-row tolerance of a target pose


@dataclass(frozen=True)
class QPIKResult:
    """Outcome of :func:`solve_ik_qp`.

    Attributes:
        q: Final joint positions [rad], shape (7,), always inside the joint limits.
        converged: Whether all three errors below are at most the tolerance.
        iterations: Number of QPs solved (0 when the start already met the tolerance).
        position_error: |p_world_tool - p_world_des| at ``q`` [m].
        rotation_error: Angle of R_world_des^T R_world_tool at ``q`` [rad].
        swivel_error: |phi(q) - phi_des| wrapped to [0, pi] [rad].
    """

    q: FloatArray
    converged: bool
    iterations: int
    position_error: float
    rotation_error: float
    swivel_error: float

    def __post_init__(self) -> None:
        self.q.setflags(write=False)


# --- swivel angle and its Jacobian ------------------------------------------


def _swivel_and_gradients(
    p_shoulder: Sequence[float], p_elbow: Sequence[float], p_wrist: Sequence[float],
    down: Sequence[float],
) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float]]:
    """phi (Eq. 6 inverted), the elbow's distance r from the axis, r d(phi)/dE, r d(phi)/dW.

    The shoulder S is fixed in the world. With w = E - S, d = W - S, n = d / |d|, the
    reference u = b / |b|, b = a - (a.n) n, v = n x u and x = w.u, y = w.v, z = w.n,
    r^2 = x^2 + y^2, phi = atan2(y, x) and

        d(phi)/dE = t / r^2,       t = x v - y u   (t / r is the unit tangent of the circle)
        d(phi)/dW = (-z t / r^2 + (a.n) / |b| v) / |d|,

    the second term coming from the rotation of the reference u about n when n moves
    (du = -(u.dn) n - (a.n)/|b| (v.dn) v, dv = -(v.dn) n + (a.n)/|b| (v.dn) u).
    When n is along a, the swivel module's fallback reference replaces a in both.

    Args:
        p_shoulder, p_elbow, p_wrist: S, E, W in the world frame [m], 3 floats each.
        down: The swivel reference a (unit), 3 floats.

    Returns:
        (phi [rad], r [m], r d(phi)/dE, r d(phi)/dW): the gradients (3 floats each, world
        axes) are scaled by r, which keeps them bounded as the arm stretches
        (|r d(phi)/dE| = 1); phi = 0 and zero gradients when the elbow is on the
        shoulder-wrist axis (r < 1e-12 m).
    """
    S, E, W, a = (tuple(float(x) for x in v) for v in (p_shoulder, p_elbow, p_wrist, down))
    phi, r, t, g, _defined = swivel_gradient(S, E, W, a)
    return phi, r, t, g


def _swivel_wrench(p_elbow: Sequence[float], p_wrist: Sequence[float],
                   g_elbow: Sequence[float], g_wrist: Sequence[float],
                   ) -> tuple[float, float, float, float, float, float]:
    """The 6-vector F (6 floats) with F . J_world[:, j] = g_E . v_E,j + g_W . v_W,j, j < 4.

    A point p on the body of joint j has the world velocity v_j + w_j x p for a column
    (v_j, w_j) of the WORLD joint Jacobian, so g . (v + w x p) = (g, p x g) . (v, w).
    Both centres move with joints 1-4 only (E is fixed to joint 3 and lies on the elbow
    axis, W is fixed to joint 4), so the swivel row is F . J_world[:, :4], zero after.
    """
    ex, ey, ez = p_elbow
    wx, wy, wz = p_wrist
    ax, ay, az = g_elbow
    bx, by, bz = g_wrist
    return (
        ax + bx, ay + by, az + bz,
        ey * az - ez * ay + wy * bz - wz * by,
        ez * ax - ex * az + wz * bx - wx * bz,
        ex * ay - ey * ax + wx * by - wy * bx,
    )


def _elbow_target(p_shoulder: Sequence[float], p_wrist: Sequence[float], U: float, L: float,
                  down: Sequence[float], phi: float) -> list[float]:
    """The elbow position on its circle (Eqs 1-6) at swivel ``phi`` [m], 3 floats.

    Scalar form of :func:`exo_ctrl.swivel.elbow_circle` ``(...).elbow(phi)`` for the
    solver's homotopy start (no numpy calls; checked against it in the tests): the
    circle's centre S + U cos(w) n and radius U sin(w), cos(w) = (U^2 + D^2 - L^2) / (2 U D)
    clamped to [-1, 1] (an unreachable wrist gets the nearest, zero-radius circle).
    """
    sx, sy, sz = p_shoulder
    nx, ny, nz, ux, uy, uz, vx, vy, vz, D, _, _, _ = frame_floats(p_shoulder, p_wrist, down)
    if D < 1e-12:  # wrist on the shoulder: no axis, no circle
        return [sx, sy, sz]
    cos_w = min(1.0, max(-1.0, (U * U + D * D - L * L) / (2.0 * U * D)))
    radius = U * math.sqrt(1.0 - cos_w * cos_w)
    h = U * cos_w
    cp, sp = radius * math.cos(phi), radius * math.sin(phi)
    return [sx + h * nx + cp * ux + sp * vx, sy + h * ny + cp * uy + sp * vy,
            sz + h * nz + cp * uz + sp * vz]


def swivel_jacobian(arm: Arm, q: npt.ArrayLike, *, data: pin.Data | None = None,
                    ) -> tuple[float, FloatArray]:
    """Swivel angle phi(q) (Eq. 6) and its gradient d(phi)/dq through Pinocchio Jacobians.

    d(phi)/dq = d(phi)/dE J_E + d(phi)/dW J_W, where J_E and J_W are the translation rows
    of the Pinocchio Jacobians of the ``elbow_center`` and ``wrist_center`` frames in the
    LOCAL_WORLD_ALIGNED frame (world-axis velocities of the centres), and the gradients
    of phi with respect to the centres are in closed form (see the module source).
    Undefined where the elbow lies on the shoulder-wrist axis (arm stretched, r = 0).

    Args:
        arm: The arm (its ``down`` is the swivel reference a of Eq. 2).
        q: Joint positions [rad], shape (7,).
        data: Pinocchio work buffer; None uses the arm's per-thread buffer.

    Returns:
        (phi [rad] in [-pi, pi], d(phi)/dq [rad/rad] of shape (7,)).

    Raises:
        InvalidInputError: ``q`` is not a finite vector of shape (7,), or the elbow lies on
            the shoulder-wrist axis at q (phi undefined).
    """
    qs, batched = _validate.joint_vectors(q, 7)
    if batched:
        raise InvalidInputError(f"q must have shape (7,), got {np.shape(q)}", name="q", value=q)
    data = arm.default_data() if data is None else data
    model = arm.model
    pin.computeJointJacobians(model, data, qs[0])
    ide, idw = arm.frame_ids["elbow_center"], arm.frame_ids["wrist_center"]
    J_E = pin.getFrameJacobian(model, data, ide, _LWA)[:3]
    J_W = pin.getFrameJacobian(model, data, idw, _LWA)[:3]
    p_E = pin.updateFramePlacement(model, data, ide).translation.tolist()
    p_W = pin.updateFramePlacement(model, data, idw).translation.tolist()
    phi, r, g_e, g_w = _swivel_and_gradients(arm.p_world_shoulder.tolist(), p_E, p_W,
                                             arm.down.tolist())
    if r == 0.0:
        raise InvalidInputError("the swivel angle is undefined at q: the elbow lies on the "
                                "shoulder-wrist axis (arm stretched)", name="q", value=q)
    return phi, (np.array(g_e) @ J_E + np.array(g_w) @ J_W) / r


# --- the solver ----------------------------------------------------------------


_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_GUESSES = {
    "warm_start": proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT,
    "equality_constrained": proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
}


class QPIKWorkspace:
    """The per-caller state of the QP IK: a Pinocchio buffer and one proxsuite QP.

    The proxsuite ``dense.QP`` (7 variables, box constraints only) is initialised on the
    first QP and then only updated (no new allocation, no new preconditioner) across all
    iterations and all later solves with this workspace. Not thread-safe: use one per
    thread (:func:`solve_ik_qp` keeps one per arm and thread when none is given).

    Args:
        arm: The arm.
        eps_abs: proxsuite absolute tolerance; the QP is scaled so that it acts as a
            relative tolerance on the step (see :func:`solve_ik_qp`).
        eps_rel: proxsuite relative tolerance (0: the scaling already makes eps_abs
            relative).
        rho: proxsuite primal proximal parameter. Small, because near singular
            configurations the Hessian has eigenvalues far below proxsuite's default 1e-6,
            where its proximal iterations would crawl.
        initial_guess: "warm_start" (proxsuite's WARM_START_WITH_PREVIOUS_RESULT: the
            previous QP's primal, duals and proximal parameters) or
            "equality_constrained" (each QP starts from its unconstrained minimiser, the
            workspace still being reused).
        qp_max_iterations: proxsuite iteration cap per QP.

    Attributes:
        qp_solves, qp_iterations, qp_retries: Counters over the workspace's life: QPs
            solved, proxsuite iterations summed over them, QPs solved again in a fresh
            proxsuite workspace after a failure.

    Raises:
        InvalidInputError: Unknown ``initial_guess``.
    """

    def __init__(self, arm: Arm, *, eps_abs: float = 1e-9, eps_rel: float = 0.0,
                 rho: float = 1e-12,
                 initial_guess: str = "equality_constrained",
                 qp_max_iterations: int = 1000) -> None:
        if not isinstance(initial_guess, str) or initial_guess not in _GUESSES:
            raise InvalidInputError(f"initial_guess must be one of {sorted(_GUESSES)}, got "
                                    f"{initial_guess!r}", name="initial_guess",
                                    value=initial_guess)
        self.arm = arm
        self.data = arm.create_data()
        self.eps_abs = float(eps_abs)
        self.eps_rel = float(eps_rel)
        self.rho = float(rho)
        self.initial_guess = initial_guess
        self.qp_max_iterations = int(qp_max_iterations)
        self.qp_iterations = 0  # proxsuite iterations, summed over all QPs
        self.qp_solves = 0
        self.qp_retries = 0  # QPs solved again in a fresh workspace after a failure
        self._new_qp()
        # Buffers of solve_ik_qp, allocated once: aug = [W J | W e / s] (7, 8), M = aug^T aug
        # (8, 8, symmetric) with its views H = M[:7, :7] (passed transposed: an F-ordered
        # view proxsuite reads without conversion), the linear term A^T W e / s = M[7, :7]
        # (a contiguous row) and H's diagonal; the matrix G (7, 6) with A = G J_world
        # (pose rows Jlog6 Ad(oMtool^-1), swivel row F), the box (lower and upper row of
        # the scaled step).
        aug = np.zeros((7, 8))
        M = np.zeros((8, 8))
        G = np.zeros((7, 6))
        self._buffers = (aug, aug.T, M, M[:7, :7].T, M[7, :7], M.reshape(-1)[0:63:9], G, G[:6],
                         aug[:, :7], aug[6, 4:7], aug[:6, 7], np.empty((2, 7)))
        self._limits = np.stack([arm.lower, arm.upper])  # (2, 7)
        self._shoulder = arm.p_world_shoulder.tolist()
        self._down = arm.down.tolist()
        self._weight_key: tuple[float, float, float] | None = None
        self._weight_col = np.empty((7, 1))

    def _weights(self, w_p: float, w_r: float, w_s: float) -> FloatArray:
        """The task weights W as a column (7, 1): w_p x3, w_r x3, w_s (cached)."""
        key = (w_p, w_r, w_s)
        if key != self._weight_key:
            self._weight_col[:, 0] = (w_p, w_p, w_p, w_r, w_r, w_r, w_s)
            self._weight_key = key
        return self._weight_col

    def _new_qp(self) -> None:
        self.qp = proxsuite.proxqp.dense.QP(7, 0, 0, True)
        settings = self.qp.settings
        settings.eps_abs = self.eps_abs
        settings.eps_rel = self.eps_rel
        settings.max_iter = self.qp_max_iterations
        settings.initial_guess = _GUESSES[self.initial_guess]
        settings.default_rho = self.rho
        settings.verbose = False
        self.initialised = False
        self._fast: tuple | None = None

    def _bind(self) -> None:
        """Mark the QP initialised and keep its update and solve methods, its info and its
        solution vector (views of proxsuite's own storage, which update and solve reuse)
        for the fast path of solve_ik_qp."""
        qp = self.qp
        results = qp.results
        self._fast = (qp.update, qp.solve, results.info, results.x)
        self.initialised = True

    def solve_qp(self, H: FloatArray, g: FloatArray, l_box: FloatArray,
                 u_box: FloatArray) -> FloatArray:
        """Solve ``min 1/2 x^T H x + g^T x, l_box <= x <= u_box``; the minimiser (7,).

        Args:
            H: Symmetric positive definite Hessian (7, 7).
            g: Linear term (7,).
            l_box, u_box: Box bounds on x (7,), l_box <= u_box.

        Raises:
            SolverError: proxsuite did not report the QP solved, also on a retry in a
                fresh workspace (``status`` is its ``QPSolverOutput``: primal or dual
                infeasible, iteration cap reached).
        """
        qp = self.qp
        if self.initialised:
            qp.update(H=H, g=g, l_box=l_box, u_box=u_box)
        else:
            qp.init(H, g, None, None, None, None, None, l_box, u_box, rho=self.rho)
            self._bind()
        qp.solve()
        results = qp.results
        info = results.info
        self.qp_iterations += info.iter
        self.qp_solves += 1
        if info.status == _SOLVED:
            return results.x
        return self._retry(H, g, l_box, u_box)

    def _retry(self, H: FloatArray, g: FloatArray, l_box: FloatArray,
               u_box: FloatArray) -> FloatArray:
        """Solve the QP once more in a fresh proxsuite workspace after a failure."""
        # A warm start can leave proxsuite's penalty parameters where it crawls:
        # solve the same QP once more in a fresh workspace before giving up.
        self._new_qp()
        qp = self.qp
        qp.init(H, g, None, None, None, None, None, l_box, u_box, rho=self.rho)
        self._bind()
        qp.solve()
        info = qp.results.info
        self.qp_iterations += info.iter
        self.qp_retries += 1
        status = info.status
        if status != _SOLVED:
            self._new_qp()  # the next QP must not start from a failed result
            raise SolverError(
                f"proxsuite did not solve the IK step QP: status {status.name} after "
                f"{info.iter} iterations (primal residual {info.pri_res:.3g}, dual "
                f"residual {info.dua_res:.3g}, tolerance {self.eps_abs:.3g})",
                status=status)
        return qp.results.x


def _default_workspace(arm: Arm) -> QPIKWorkspace:
    """The workspace of ``arm`` for the calling thread, kept in the arm's per-thread store
    (where :meth:`Arm.default_data` keeps its buffer), created on first use."""
    local = arm._local
    ws = getattr(local, "qp_ik_workspace", None)
    if ws is None:
        ws = local.qp_ik_workspace = QPIKWorkspace(arm)
    return ws



def _joint_vector(value: object) -> FloatArray:
    """A copy of the start configuration q0, a finite (7,) vector [rad]."""
    return _validate.joint_vector_fast(value, 7, "q0").copy()


def _check_positive(value: float, name: str) -> float:
    return _validate.real(value, name, positive=True)


def solve_ik_qp(
    arm: Arm,
    T_world_tool: npt.ArrayLike,
    swivel: float,
    q0: npt.ArrayLike,
    *,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    position_weight: float = 1.0,
    rotation_weight: float = 0.3,
    swivel_weight: float = 0.3,
    damping: float = 1e-12,
    adaptive_damping: float = 1e-2,
    max_step: float = 0.5,
    workspace: QPIKWorkspace | None = None,
    staged_start: bool = True,
    stage_tolerance: float = 1e-3,
) -> QPIKResult:
    """Tool pose and swivel angle to joint positions, by a sequence of proxsuite QPs.

    The numerical counterpart of the closed-form swivel IK (Eqs 7-23): find q inside
    the joint limits with FK(q) = T_world_tool and phi(q) = swivel (Eq. 6). Each
    iteration solves one QP (module docstring)

        min_dq 1/2 |W (J dq + e)|^2 + 1/2 lambda |dq|^2
        s.t.   max(lower - q, -max_step) <= dq <= min(upper - q, max_step)

    with e = (log6(T_des_tool) [m, rad], r (phi - swivel) [m]) and J its Jacobian,
    W = diag(position_weight / reach (x3), rotation_weight (x3), swivel_weight / reach)
    so that lengths count relative to the arm's reach (its largest shoulder-wrist
    distance, U + L on the UL-EXO7), and
    lambda = damping + adaptive_damping |W e|^2. The loop stops when the position error
    |p_tool - p_des| [m], the rotation angle of R_des^T R_tool [rad] and the wrapped
    swivel error [rad] are all at most ``tolerance``, or after ``max_iterations`` QPs.

    Args:
        arm: The arm.
        T_world_tool: Desired tool pose in the world frame, (4, 4).
        swivel: Desired swivel angle phi of Eq. 6 [rad].
        q0: Start configuration [rad], shape (7,). Outside the limits it is projected
            inside them with a warning.
        max_iterations: Largest number of QPs, >= 1.
        tolerance: Convergence threshold on each error [m or rad], > 0.
        position_weight, rotation_weight, swivel_weight: Task weights (dimensionless).
        damping: Constant part of the damping lambda.
        adaptive_damping: Factor of |W e|^2 in lambda (Levenberg-Marquardt).
        max_step: Step bound per joint and iteration [rad], > 0.
        workspace: The QP workspace to (re)use (its proxsuite QP is only updated, never
            rebuilt); None uses one cached per arm and thread.
        staged_start: Homotopy start (stage 1): while the elbow and wrist centres are
            farther than ``stage_tolerance`` x reach from their targets, the QPs move
            joints 1-4 only (joints 5-7 held by the box) to bring them there: the wrist
            centre to its place in the target tool frame, the elbow to its circle point at
            the desired swivel (Eqs 1-6). At most min(30, max_iterations // 2) such QPs,
            counted in ``iterations``; then the full task. Measured on the UL-EXO7 (seed 0
            of scripts/validate_ik.py): 80.2 % instead of 70.2 % of random targets converge
            from the neutral pose; from perturbed starts 100 % (median 7 iterations)
            instead of 99.97 % (median 5).
        stage_tolerance: Stage-1 threshold on the stacked elbow and wrist position error,
            relative to the reach, > 0.

    Returns:
        The :class:`QPIKResult`; ``converged`` is False when ``max_iterations`` ran out
        (a local method: the start must be in the basin of a solution).

    Raises:
        InvalidInputError: Non-finite or non-rigid ``T_world_tool``, non-finite ``swivel``,
            ``q0`` not a finite (7,) vector, or a bad option value.
        SolverError: proxsuite did not solve a step QP (its status is attached).
    """
    T_des = np.array(_validate.pose(T_world_tool, "T_world_tool", reach=arm.reach))
    phi_des = _validate.angle(swivel, "swivel")
    q = _joint_vector(q0)
    _validate.integer(max_iterations, "max_iterations", minimum=1)
    tol = _check_positive(tolerance, "tolerance")
    step = _check_positive(max_step, "max_step")
    w_p = _check_positive(position_weight, "position_weight") / arm.reach[1]
    w_r = _check_positive(rotation_weight, "rotation_weight")
    w_s = _check_positive(swivel_weight, "swivel_weight")
    lam0 = _validate.real(damping, "damping", nonnegative=True)
    lam1 = _validate.real(adaptive_damping, "adaptive_damping", nonnegative=True)
    ws = _default_workspace(arm) if workspace is None else workspace
    if ws.arm is not arm:
        raise InvalidInputError("workspace was built for another arm", name="workspace",
                                value=workspace)

    lower, upper = arm.lower, arm.upper
    outside = (q < lower) | (q > upper)
    if np.any(outside):
        i = int(np.argmax(outside))
        warnings.warn(
            f"q0 is outside the joint limits ({int(outside.sum())} joint(s), e.g. "
            f"{arm.joint_names[i]} = {q[i]:.6g} rad not in [{lower[i]:.6g}, {upper[i]:.6g}]); "
            "projected onto the limits", stacklevel=2)
        q = np.clip(q, lower, upper)

    oMdes = pin.SE3(T_des)
    model, data = arm.model, ws.data
    tool_id = arm.tool_frame_id
    ide, idw = arm.frame_ids["elbow_center"], arm.frame_ids["wrist_center"]
    w_swivel = w_s / arm.reach[1]
    wp2, wr2, ws2 = w_p * w_p, w_r * w_r, w_swivel * w_swivel
    # Preallocated per-workspace buffers (see QPIKWorkspace.__init__): aug = [A | b] with
    # A = W J (7, 7) and b = W e / s (7,), so that one product M = aug^T aug gives the
    # Hessian A^T A (M[:7, :7]) and the scaled linear term A^T W e / s (M[7, :7]).
    aug, aug_t, M, H, g, m_diag, G, G6, A, A_tail, b_pose, box = ws._buffers
    w_col = ws._weights(w_p, w_r, w_swivel)
    box_lo, box_hi = box[0], box[1]
    limits = ws._limits
    S, a = ws._shoulder, ws._down
    Jlog, log6, act_inv = pin.Jlog6, pin.log6, pin.SE3.toActionMatrixInverse
    jacobians, multiply, matmul = pin.computeJointJacobians, np.multiply, np.matmul
    clip = _clip
    frame_jacobian = pin.getFrameJacobian
    aug_b, aug_6, aug_wrist, box_wrist = aug[:, 7], aug[6, :7], aug[:, 4:7], box[:, 4:]
    reach2 = arm.reach[1] * arm.reach[1]

    stage = bool(staged_start)
    stage_tol2 = _check_positive(stage_tolerance, "stage_tolerance") ** 2
    stage_cap = min(30, max_iterations // 2)
    E_des = W_des = None
    fast = ws._fast  # proxsuite's bound update / solve, its info and solution (or None)
    if fast is not None:
        update, qp_solve, info, x_view = fast
    iterations = qp_iterations = qp_solves = 0
    while True:
        jacobians(model, data, q)
        oMtool = _frame_placement(model, data, tool_id)
        p_E = _frame_placement(model, data, ide).translation.tolist()
        p_W = _frame_placement(model, data, idw).translation.tolist()
        if stage:
            # Homotopy, stage 1: joints 1-4 alone bring the elbow and wrist centres to
            # their targets (the wrist centre fixed in the tool frame carried to T_des, the
            # elbow on its circle (Eqs 1-6) at the desired swivel), joints 5-7 held.
            if E_des is None:
                W_des = oMdes.act(oMtool.actInv(np.array(p_W))).tolist()
                E_des = _elbow_target(S, W_des, arm.upper_arm_length, arm.forearm_length, a,
                                      phi_des)
            fx, fy, fz = p_E[0] - E_des[0], p_E[1] - E_des[1], p_E[2] - E_des[2]
            hx, hy, hz = p_W[0] - W_des[0], p_W[1] - W_des[1], p_W[2] - W_des[2]
            res2 = wp2 * (fx * fx + fy * fy + fz * fz + hx * hx + hy * hy + hz * hz)
            stage = res2 > stage_tol2 * wp2 * reach2 and iterations < stage_cap
        if not stage:  # (in stage 1, iterations < stage_cap < max_iterations: no stop)
            dM = oMdes.actInv(oMtool)
            e6 = log6(dM).vector
            phi, r, g_e, g_w = _swivel_and_gradients(S, p_E, p_W, a)
            e_phi = wrap_angle(phi - phi_des)
            v0, v1, v2, wx, wy, wz = e6.tolist()
            # |log6(dM).linear| bounds the position error |p_tool - p_des| from above (the
            # translation is V(w) v with |V(w)| <= 1), so it serves in the stopping test;
            # the exact position error is computed once, after the loop.
            lin_err = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            rot_err = math.sqrt(wx * wx + wy * wy + wz * wz)
            if (lin_err <= tol and rot_err <= tol and abs(e_phi) <= tol) \
                    or iterations >= max_iterations:
                break
        if stage:
            s = math.sqrt(res2)
            inv_s = 1.0 / s
            aug[:3, :7] = frame_jacobian(model, data, ide, _LWA)[:3]
            aug[3:6, :7] = frame_jacobian(model, data, idw, _LWA)[:3]
            aug_b[:] = (fx * inv_s, fy * inv_s, fz * inv_s, hx * inv_s, hy * inv_s, hz * inv_s,
                        0.0)
            aug_6.fill(0.0)
            aug_wrist.fill(0.0)
            aug *= w_p
        else:
            # Pose rows Jlog6(dM) J_local = Jlog6(dM) Ad(oMtool^-1) J_world and the swivel row
            # r d(phi)/dq = F . J_world[:, :4] (zero for the wrist joints), both through the
            # WORLD joint Jacobian data.J in one product.
            matmul(Jlog(dM), act_inv(oMtool), out=G6)
            G[6] = _swivel_wrench(p_E, p_W, g_e, g_w)
            matmul(G, data.J, out=A)
            A_tail.fill(0.0)
            b_phi = r * e_phi
            res2 = (wp2 * (v0 * v0 + v1 * v1 + v2 * v2) + wr2 * (wx * wx + wy * wy + wz * wz)
                    + ws2 * b_phi * b_phi)  # |W e|^2
            # Solve for x = dq / s with s = |W e|: the QP then has O(1) data whatever the
            # error, so proxsuite's absolute tolerance acts as a relative one on the step and
            # the iteration converges to 1e-10 and beyond. The b column holds e / s before
            # the weighting, so M[7, :7] = A^T W e / s is the QP's linear term.
            s = math.sqrt(res2)
            inv_s = 1.0 / s
            multiply(e6, inv_s, out=b_pose)
            aug[6, 7] = b_phi * inv_s
            aug *= w_col
        matmul(aug_t, aug, out=M)
        m_diag += lam0 + lam1 * res2
        # Box: max(lower - q, -step) <= dq <= min(upper - q, step) (q is inside the
        # limits, so lower - q <= 0 <= upper - q), divided by s.
        np.subtract(limits, q, out=box)
        clip(box, -step, step, out=box)
        box *= inv_s
        if stage:
            box_wrist.fill(0.0)
        if fast is not None:  # the fast path of ws.solve_qp: update and solve the QP
            update(H=H, g=g, l_box=box_lo, u_box=box_hi)
            qp_solve()
            qp_iterations += info.iter
            qp_solves += 1
            if info.status != _SOLVED:
                x = ws._retry(H, g, box_lo, box_hi)
                fast = ws._fast
                update, qp_solve, info, x_view = fast
            else:
                x = x_view
        else:
            x = ws.solve_qp(H, g, box_lo, box_hi)
            fast = ws._fast
            update, qp_solve, info, x_view = fast
        x *= s  # in place: the warm start option then starts from the previous dq
        q += x
        clip(q, lower, upper, out=q)  # against QP round-off
        iterations += 1

    ws.qp_iterations += qp_iterations
    ws.qp_solves += qp_solves
    ex, ey, ez = dM.translation.tolist()
    pos_err = math.sqrt(ex * ex + ey * ey + ez * ez)
    converged = pos_err <= tol and rot_err <= tol and abs(e_phi) <= tol
    return QPIKResult(q=q, converged=bool(converged), iterations=iterations,
                      position_error=pos_err, rotation_error=rot_err, swivel_error=abs(e_phi))
