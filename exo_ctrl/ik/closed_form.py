"""Closed-form swivel IK of an S-R-S arm, every branch, batched (Kim & Rosen 2015, Eqs 7-23).

The pose is the product of exponentials g(q) = e^(xi1 q1) ... e^(xi7 q7) g_st
(Eq. 7), with the zero-pose axes and points of :class:`~exo_ctrl.arm.Arm` (so
Pinocchio's joint frames need not sit at the joint centres). With the wrist
centre W = g_d g_st^-1 W0 and the swivel angle phi, the elbow centre is
Pe(phi) (Eq. 6) and the decomposition of Section 2.3.3 gives

1. theta4 from |S - e^(xi4 q4) W0| = |W - S| (Eq. 20; the distance subproblem,
   needed when the elbow axis is not normal to the forearm),
2. the shoulder rotation R123 carrying the zero-pose triangle S-E-W onto the one
   at (W, Pe(phi)) (Eq. 8), split into theta1, theta2 by subproblem 2 on the
   point Pe0 (on axis 3) and theta3 by subproblem 1 (Eq. 21),
3. R567 = (R123 R4)^T R_d R_st^T, split into theta5, theta6 by subproblem 2 on
   a point P7 = W0 + w7 of axis 7 (Eq. 22) and theta7 by subproblem 1 (Eq. 23).

**Branches.** Up to 8, labelled ``"shoulder<s> elbow<e> wrist<w>"`` with signs:

- shoulder +/-: the sign of gamma in Eq. 14 for subproblem 2 of joints 1-2 on the
  point Pe0 (the elbow centre at q = 0, on axis 3): Pg = alpha w1 + beta w2
  +- gamma (w1 x w2) relative to S.
- elbow +/-: theta4 = theta4_stretched +- (pi - arccos((U^2 + L^2 - D^2) / (2 U L)))
  (Eq. 20, generalised by the distance subproblem): "+" bends the elbow the
  positive way about its axis from the stretched arm. On the UL-EXO7,
  elbow+ is theta4 = Eq. 20 itself, in [0, pi].
- wrist +/-: the sign of gamma in Eq. 14 for subproblem 2 of joints 5-6 on the
  point P7 = W0 + w7 of axis 7.

The paper's natural choice is the negative sign of Eq. 14 in both subproblem-2
steps (elbow by Eq. 20); the sign that is natural depends on the axis directions
of the model, so :func:`natural_branch` takes the branch of the arm's mid-range
configuration (on the UL-EXO7: ``"shoulder- elbow+ wrist+"``, see there).

**Continuity.** Each branch is a continuous function of (pose, swivel) away
from the singular sets, and its joint values are wrapped into
(mid - pi, mid + pi] with mid the centre of the joint's range, so that a value
lies inside the range whenever one of its 2 pi representatives does and the
wrap discontinuity sits as far as possible from the range.

**Singular sets.** Stretched (or folded) arm: the elbow circle has radius 0;
the shoulder-wrist frame is completed with the elbow axis, which is the limit of
the regular solutions at the same swivel, so the answer is continuous. Elbow on
axis 1 (shoulder) or axis 7 on axis 5 (wrist): theta1 (theta5) is undetermined
and taken from ``q_ref`` (else 0); theta3 (theta7) then completes the rotation.

**Implementation.** One compiled kernel (numba, :mod:`exo_ctrl.ik._kernel`)
computes every branch of a pose, checks the limits and picks the solution;
:func:`solve_ik` calls it once, the batch functions run it in a parallel loop
over the poses. It writes subproblems 1 and 2 as bilinear forms in the arm's
fixed vectors (R123 = F F0^T with F the target frame [n, Pe direction, normal]
and F0 the same frame of the zero-side triangle) and Eq. 17 as
|d x w_i|^2 / |w_i x w_j|^2 - beta^2, which keeps full precision next to the
singular sets; :mod:`exo_ctrl.ik.subproblems` is the generic, independently
tested form the tests compare it with.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import (
    InvalidInputError,
    NoFeasibleSolution,
    OrientationUnreachableError,
    UnreachableError,
)
from exo_ctrl.geometry import fallback_reference, wrap_angle
from exo_ctrl.ik import _kernel
from exo_ctrl.ik.status import IKFlag as IKFlag  # re-exported: the flags of IKSolution
from exo_ctrl.ik.status import IKStatus as IKStatus  # re-exported: the batch statuses

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

TWO_PI = 2.0 * math.pi
_SIGNS = ("+", "-")

#: Branch labels in the order of the branch axis of :func:`solve_ik_branches_batch`:
#: index = 4 * shoulder + 2 * elbow + wrist, with 0 for "+" and 1 for "-".
BRANCHES: tuple[str, ...] = tuple(
    f"shoulder{s} elbow{e} wrist{w}" for s in _SIGNS for e in _SIGNS for w in _SIGNS)
#: The paper's literal natural branch: negative sign of Eq. 14 in both subproblem-2 steps,
#: elbow by Eq. 20. Only a fallback: :func:`natural_branch` gives the arm's own.
PAPER_NATURAL_BRANCH = "shoulder- elbow+ wrist-"
#: Signs (+1 / -1) of (shoulder, elbow, wrist) per branch, shape (8, 3).
BRANCH_SIGNS = np.array([[1 - 2 * (b >> 2 & 1), 1 - 2 * (b >> 1 & 1), 1 - 2 * (b & 1)]
                         for b in range(8)], dtype=np.int64)
BRANCH_SIGNS.setflags(write=False)

#: Wrist-centre distance tolerance [m] beyond the reach interval still solved (clamped).
REACH_TOLERANCE = _kernel.REACH_TOL
#: Joint-limit tolerance [rad]: values this close outside a limit are clipped onto it.
LIMIT_TOLERANCE = _kernel.LIMIT_TOL


class IKSolution:
    """Every IK branch for one pose and swivel angle, and the one to command.

    Built by :func:`solve_ik` from the compiled kernel's output; everything but ``q``
    is derived on first access (a control loop that reads only ``q`` does not pay for
    it). Read-only.

    Attributes:
        q: The configuration to command [rad], shape (7,): the solution nearest to
            ``q_ref`` (angle-wrapped distance), or without ``q_ref`` the natural branch
            when it is available, else the available solution nearest to it.
        solutions: The distinct solutions [rad], shape (k, 7), k <= 8; only those within
            the joint limits when ``respect_limits`` was true.
        branches: Labels of the rows of ``solutions`` (see :data:`BRANCHES`).
        index: Row of ``q`` in ``solutions``.
        all_solutions: Every distinct real solution, limits ignored, shape (m, 7).
        all_branches: Labels of the rows of ``all_solutions``.
        within_limits: Whether each row of ``all_solutions`` is within the limits (m bools).
        flags: :class:`IKFlag` bits of each row of ``all_solutions`` (m ints).
        distance: Shoulder-wrist distance |W - S| [m].
        p_world_wrist: Wrist centre W [m], shape (3,).
        p_world_elbow: Elbow centre Pe(phi) of Eq. 6 [m], shape (3,).
    """

    def __init__(self, out: FloatArray, best: int, keep: int, near: int,
                 respect_limits: bool) -> None:
        # out: the kernel's buffer (exo_ctrl.ik._kernel.solve_one); the masks have bit i
        # for branch i
        q = out[7 * best:7 * best + 7]
        q.flags.writeable = False
        self.__dict__.update(q=q, _out=out, _best=best, _keep=keep, _near=near,
                             _sel=near if respect_limits else keep)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"IKSolution is read-only (cannot set {name!r})")

    def __repr__(self) -> str:
        return (f"IKSolution(q={np.array2string(self.q, precision=4)}, branches={self.branches},"
                f" index={self.index}, distance={self.distance:.4f})")

    @cached_property
    def branches(self) -> tuple[str, ...]:
        """Labels of the rows of ``solutions``."""
        return _LABELS[self._sel]

    @cached_property
    def index(self) -> int:
        """Row of ``q`` in ``solutions``."""
        return _ROWS[self._sel].index(self._best)

    @cached_property
    def all_branches(self) -> tuple[str, ...]:
        """Labels of the rows of ``all_solutions``."""
        return _LABELS[self._keep]

    @cached_property
    def within_limits(self) -> tuple[bool, ...]:
        """Whether each row of ``all_solutions`` is within the joint limits."""
        return tuple(bool(self._near >> i & 1) for i in _ROWS[self._keep])

    @cached_property
    def flags(self) -> tuple[int, ...]:
        """:class:`IKFlag` bits of each row of ``all_solutions``."""
        f = self._out[_kernel.OUT_FLAGS:_kernel.OUT_PTS]
        return tuple(int(f[i]) for i in _ROWS[self._keep])

    @cached_property
    def distance(self) -> float:
        """Shoulder-wrist distance |W - S| [m]."""
        return float(self._out[_kernel.OUT_D])

    @cached_property
    def all_solutions(self) -> FloatArray:
        """Every distinct real solution [rad], limits ignored, shape (m, 7)."""
        return _readonly(self._out[:56].reshape(8, 7)[list(_ROWS[self._keep])])

    @cached_property
    def solutions(self) -> FloatArray:
        """The solutions [rad] of ``branches``, shape (k, 7); ``q`` is row ``index``."""
        return _readonly(self._out[:56].reshape(8, 7)[list(_ROWS[self._sel])])

    @cached_property
    def p_world_wrist(self) -> FloatArray:
        """Wrist centre W in the world [m], shape (3,)."""
        return _readonly(self._out[_kernel.OUT_PTS:_kernel.OUT_PTS + 3].copy())

    @cached_property
    def p_world_elbow(self) -> FloatArray:
        """Elbow centre Pe(phi) of Eq. 6 in the world [m], shape (3,)."""
        return _readonly(self._out[_kernel.OUT_PTS + 3:_kernel.OUT_D].copy())

    @property
    def branch(self) -> str:
        """Label of the commanded solution ``q``."""
        return BRANCHES[self._best]


#: Per bit mask of branches: the branch indices (rows) and their labels.
_ROWS: tuple[tuple[int, ...], ...] = tuple(tuple(i for i in range(8) if m >> i & 1)
                                           for m in range(256))
_LABELS: tuple[tuple[str, ...], ...] = tuple(tuple(BRANCHES[i] for i in r) for r in _ROWS)


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


# --- per-arm constants ------------------------------------------------------


@dataclass(frozen=True, eq=False)
class IKConstants:
    """Geometry of an :class:`Arm` that the IK needs, computed once per arm.

    All vectors in the world frame at q = 0. ``y``, ``z`` span the plane normal to
    the elbow axis w4 at the elbow centre E0: y = (S - E0) / U, z = w4 x y; the
    wrist centre is W0 = E0 + h w4 + r_w (cos(alpha0) y + sin(alpha0) z).
    """

    S: FloatArray
    w: FloatArray  # (7, 3) joint axes
    E0: FloatArray
    W0: FloatArray
    y: FloatArray
    z: FloatArray
    U: float
    h: float
    r_w: float
    cos_alpha0: float
    sin_alpha0: float
    alpha0: float
    D2_min: float
    D2_max: float
    reach: tuple[float, float]
    p_sh: FloatArray  # unit vector from S towards Pe0 along w3 (the subproblem-2 point)
    p_wr: FloatArray  # w7: P7 - W0
    R_st: FloatArray  # tool rotation at q = 0
    p_tool_wrist: FloatArray  # wrist centre in the tool frame
    a: FloatArray  # swivel reference (down)
    b: FloatArray  # fallback reference for a shoulder-wrist axis along a
    lower: FloatArray
    upper: FloatArray
    mid: FloatArray
    joint_names: tuple[str, ...]
    natural_index: int = 0  # branch of the mid-range configuration (see natural_branch)
    #: The same constants as the compiled kernel's record (exo_ctrl.ik._kernel.ARM_DTYPE).
    record: np.ndarray | None = None


_CACHE: weakref.WeakKeyDictionary[Arm, IKConstants] = weakref.WeakKeyDictionary()


def ik_constants(arm: Arm) -> IKConstants:
    """The IK constants of ``arm`` (computed on first use, then cached per arm object).

    Raises:
        ModelError: The arm's axes defeat the closed form (parallel axes in a subproblem).
    """
    c = _CACHE.get(arm)
    if c is None:
        c = _build_constants(arm)
        c = replace(c, record=_kernel.pack(c))
        nat = _natural_index(arm, c)
        c = _CACHE[arm] = replace(c, natural_index=nat, record=_kernel.pack(c, nat))
    return c


def _natural_index(arm: Arm, c: IKConstants) -> int:
    """Branch index of the mid-range configuration, by a round trip through Pinocchio FK."""
    from exo_ctrl.kinematics import forward_kinematics
    from exo_ctrl.swivel import swivel_angle

    q_mid = np.array(arm.neutral())
    T = np.ascontiguousarray(forward_kinematics(arm, q_mid))
    phi = float(swivel_angle(arm, q_mid))
    q, valid, *_ = _kernel.branches_one(c.record, T, phi, q_mid)
    err = np.where(valid, _wrapped_sq_distance(q, q_mid), np.inf)
    i = int(np.argmin(err))
    return i if err[i] < 1e-12 else BRANCHES.index(PAPER_NATURAL_BRANCH)


def natural_branch(arm: Arm) -> str:
    """The arm's natural branch: the one containing its mid-range configuration.

    The paper (Section 2.3.3) picks the negative sign of Eq. 14 in both subproblem-2
    steps; which sign is natural depends on the directions of the axes in the model
    (flipping w6 flips the sign of w5 x w6). Here "natural" is made model-independent:
    the branch of ``arm.neutral()``, the centre of every joint range. On the UL-EXO7
    this is ``"shoulder- elbow+ wrist+"``: the shoulder matches the paper's negative sign,
    elbow+ is Eq. 20, and the wrist sign is + because the URDF's wrist-flexion axis is
    -y (w5 x w6 = +w7): its "wrist-" solutions have |theta6| > pi/2, outside the limits.
    """
    return BRANCHES[ik_constants(arm).natural_index]


def _build_constants(arm: Arm) -> IKConstants:
    w = np.array(arm.axes, dtype=np.float64)
    S = np.array(arm.p_world_shoulder)
    E0 = np.array(arm.p_world_elbow0)
    W0 = np.array(arm.p_world_wrist0)
    U = float(arm.upper_arm_length)
    w4 = w[3]
    y = (S - E0) / U
    y = y - np.dot(y, w4) * w4
    y /= np.linalg.norm(y)
    z = np.cross(w4, y)
    d = W0 - E0
    h = float(np.dot(d, w4))
    perp = d - h * w4
    r_w = float(np.linalg.norm(perp))
    alpha0 = math.atan2(float(np.dot(perp, z)), float(np.dot(perp, y)))
    D2_min = (U - r_w) ** 2 + h * h
    D2_max = (U + r_w) ** 2 + h * h
    s3 = float(np.dot(w[2], E0 - S))
    p_sh = w[2] * (1.0 if s3 >= 0.0 else -1.0)
    T0 = np.array(arm.T_world_tool0)
    R_st = T0[:3, :3].copy()
    p_tool_wrist = R_st.T @ (W0 - T0[:3, 3])
    a = np.array(arm.down)
    b = np.array(fallback_reference((float(a[0]), float(a[1]), float(a[2]))))
    lower, upper = np.array(arm.lower), np.array(arm.upper)
    mid = 0.5 * (lower + upper)
    consts = IKConstants(
        S=S, w=w, E0=E0, W0=W0, y=y, z=z, U=U, h=h, r_w=r_w, cos_alpha0=math.cos(alpha0),
        sin_alpha0=math.sin(alpha0), alpha0=alpha0, D2_min=D2_min, D2_max=D2_max,
        reach=(math.sqrt(D2_min), math.sqrt(D2_max)), p_sh=p_sh, p_wr=w[6].copy(), R_st=R_st,
        p_tool_wrist=p_tool_wrist, a=a, b=b, lower=lower, upper=upper, mid=mid,
        joint_names=tuple(arm.joint_names))
    for name in ("S", "w", "E0", "W0", "y", "z", "p_sh", "p_wr", "R_st", "p_tool_wrist", "a",
                 "b", "lower", "upper", "mid"):
        getattr(consts, name).setflags(write=False)
    return consts


# --- input handling ---------------------------------------------------------


def _swivels(swivel: npt.ArrayLike, n: int) -> FloatArray:
    phi = _validate.as_float_array(swivel, "swivel")
    if phi.ndim == 0:
        phi = np.full(n, float(phi))
    if phi.shape != (n,):
        raise InvalidInputError(f"swivel must be a scalar or have shape ({n},), got {phi.shape}",
                                name="swivel", value=swivel)
    _validate.check_finite(phi, "swivel", _validate.MAX_ANGLE, "rad")
    return phi


def _q_ref_rows(q_ref: npt.ArrayLike | None, n: int) -> FloatArray | None:
    if q_ref is None:
        return None
    qr, batched = _validate.joint_vectors(q_ref, 7, "q_ref")
    if batched and qr.shape[0] != n:
        raise InvalidInputError(f"q_ref must have shape (7,) or ({n}, 7), got {qr.shape}",
                                name="q_ref", value=q_ref)
    return np.broadcast_to(qr, (n, 7))


def _wrapped_sq_distance(q: FloatArray, q_ref: FloatArray) -> FloatArray:
    x = wrap_angle(q - q_ref)
    return np.einsum("...i,...i->...", x, x)


def solve_ik_branches_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                            q_ref: npt.ArrayLike | None = None
                            ) -> tuple[FloatArray, BoolArray]:
    """Every IK branch of many poses, without joint-limit filtering (compiled, parallel).

    Branch ``b`` of the second axis is ``BRANCHES[b]`` (index = 4 * shoulder + 2 * elbow
    + wrist, 0 for "+"); each branch is continuous in the swivel angle away from the
    singular sets, so per-branch joint values can bracket joint-limit crossings.

    Args:
        arm: The arm.
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4), or (4, 4): one
            pose for every swivel angle (a scan of its self-motion).
        swivel: Swivel angles phi [rad] (Eq. 6), scalar or shape (N,).
        q_ref: Values [rad] for joints the pose leaves undetermined (theta1 or theta5 at a
            singularity), shape (7,) or (N, 7); None uses 0.

    Returns:
        (q, valid): q [rad], shape (N, 8, 7), wrapped into (mid - pi, mid + pi] per joint;
        valid (N, 8): the branch exists (wrist centre in reach and both subproblems 2
        solvable). Invalid rows hold the nearest-approach values (finite, not a solution).

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-orthonormal rotations.
        ModelError: The arm's axes defeat the closed form (parallel axes in a subproblem).
    """
    T, phi, qr, c = _solve_rows(arm, T_world_tool, swivel, q_ref)
    n = T.shape[0]
    q = np.empty((n, 8, 7))
    valid = np.empty((n, 8), dtype=bool)
    q_def = np.zeros((n, 7)) if qr is None else qr
    _kernel.branches_batch(c.record, T, phi, q_def, q, valid)
    return q, valid


def _solve_rows(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike,
                q_ref: npt.ArrayLike | None) -> tuple:
    """Validated contiguous (T (N, 4, 4), phi (N,), q_ref (N, 7) or None, constants)."""
    T = _validate.as_float_array(T_world_tool, "T_world_tool")
    if T.shape == (4, 4):
        T = T[None]
    if not (T.ndim == 3 and T.shape[1:] == (4, 4)
            and _kernel.poses_ok(np.ascontiguousarray(T))
            and np.abs(T[:, :3, 3]).max(initial=0.0) <= _validate.MAX_LENGTH):
        # the checks of _validate.poses, compiled above; it raises the precise error and
        # pulls absurdly far targets in to MAX_LENGTH (they stay unreachable)
        T, _batched = _validate.ik_poses(T_world_tool, "T_world_tool")
    n = T.shape[0]
    swivel = _validate.as_float_array(swivel, "swivel")
    if n == 1 and swivel.ndim == 1 and swivel.shape[0] > 1:
        n = swivel.shape[0]  # one pose, many swivel angles (a self-motion scan)
        T = np.broadcast_to(T, (n, 4, 4))
    phi = _swivels(swivel, n)
    qr = _q_ref_rows(q_ref, n)
    T = np.ascontiguousarray(T)
    if qr is not None:
        qr = np.ascontiguousarray(qr)
    return T, np.ascontiguousarray(phi), qr, ik_constants(arm)


def solve_ik_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                   q_ref: npt.ArrayLike | None = None, respect_limits: bool = True
                   ) -> tuple[FloatArray, IntArray]:
    """Closed-form IK of many poses at given swivel angles (compiled, parallel, Eqs 7-23).

    Row by row the same answer as :func:`solve_ik` (the same compiled kernel): the branch
    nearest to ``q_ref`` (angle-wrapped distance), or without it the natural branch if
    available, else the available branch nearest to the natural one.

    Args:
        arm: The arm.
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4), or (4, 4): one
            pose for every swivel angle.
        swivel: Swivel angles phi [rad] (Eq. 6), scalar or shape (N,).
        q_ref: Reference configurations [rad], shape (7,) or (N, 7), or None.
        respect_limits: Only solutions within the joint limits are candidates.

    Returns:
        (q, status): q [rad] shape (N, 7); status (N,) int, values of :class:`IKStatus`.
        Rows that failed hold the q_ref row (or zeros), never NaN.

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-orthonormal rotations.
        ModelError: The arm's axes defeat the closed form (parallel axes in a subproblem).
    """
    T, phi, qr, c = _solve_rows(arm, T_world_tool, swivel, q_ref)
    n = T.shape[0]
    out = np.empty((n, 7))
    status = np.empty(n, dtype=np.int64)
    has_ref = qr is not None
    _kernel.solve_batch(c.record, T, phi, qr if has_ref else np.zeros((n, 7)),
                        int(has_ref) | int(bool(respect_limits)) << 1, out, status)
    return out, status


_INF = math.inf
_NO_REF = np.zeros(7)
_SOLVE_ONE = _kernel.solve_one
_LAST: list = [None, None]  # [weakref to the last arm, its IKConstants]


def _constants_fast(arm: Arm) -> IKConstants:
    last = _LAST[0]
    if last is not None and last() is arm:
        return _LAST[1]
    c = ik_constants(arm)
    _LAST[0], _LAST[1] = weakref.ref(arm), c
    return c


def solve_ik(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
             q_ref: npt.ArrayLike | None = None, respect_limits: bool = True) -> IKSolution:
    """Closed-form IK for one tool pose and swivel angle, every branch (Eqs 7-23).

    One call of the compiled kernel (the same as :func:`solve_ik_batch`'s per pose), for
    use every control cycle.

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Swivel angle phi [rad] (Eq. 6; 0 = lowest elbow).
        q_ref: Reference configuration [rad], shape (7,): the commanded solution is the
            one nearest to it (angle-wrapped distance), and joints that the pose leaves
            undetermined (singular sets) take its values. None: the natural branch
            (:func:`natural_branch`) if available, else the available one nearest to it
            (angle-wrapped distance to the natural branch's solution); 0 for
            undetermined joints.
        respect_limits: Keep only solutions within the joint limits.

    Returns:
        The :class:`IKSolution`.

    Raises:
        InvalidInputError: T is not a (4, 4) rigid transform (shape, NaN/inf, rotation
            not orthonormal), swivel not a finite real number within 1e4 rad, q_ref
            not (7,) finite.
        UnreachableError: The wrist centre is outside the reach [min, max] of the arm
            (also for a position beyond ``_validate.MAX_LENGTH``, 1e6 m).
        OrientationUnreachableError: The wrist centre is in reach but no shoulder or wrist
            rotation reproduces the pose at this swivel (non-orthogonal shoulder/wrist axes).
        NoFeasibleSolution: Solutions exist but none is within the joint limits; carries,
            per branch, the violated joints and by how much.
        ModelError: The arm's axes defeat the closed form (parallel axes in a subproblem).
    """
    T = T_world_tool
    if not (type(T) is np.ndarray and T.shape == (4, 4) and T.dtype.char == "d"
            and T.flags.c_contiguous):
        T = _validate.as_float_array(T_world_tool, "T_world_tool")
        if T.shape != (4, 4):
            raise InvalidInputError(f"T_world_tool must have shape (4, 4), got {T.shape}",
                                    name="T_world_tool", value=T_world_tool)
        T = np.ascontiguousarray(T)
    phi = _validate.angle(swivel, "swivel")
    if q_ref is None:
        qr = _NO_REF
        has_ref = False
    else:
        qr = q_ref
        if not (type(qr) is np.ndarray and qr.shape == (7,) and qr.dtype.char == "d"
                and qr.flags.c_contiguous):
            qr = _validate.as_float_array(q_ref, "q_ref")
            if qr.shape != (7,):
                raise InvalidInputError(f"q_ref must have shape (7,), got {qr.shape}",
                                        name="q_ref", value=q_ref)
            qr = np.ascontiguousarray(qr)
        has_ref = True
    c = _constants_fast(arm)
    out = np.empty(_kernel.OUT_SIZE)
    code = _SOLVE_ONE(c.record, T, phi, qr, (1 if has_ref else 0) + (2 if respect_limits else 0),
                      out)
    status = code & 15
    if status == 0:  # OK
        return IKSolution(out, code >> 4 & 15, code >> 8 & 255, code >> 16 & 255,
                          respect_limits)
    far = _validate.far_translation(T[None]) if np.isfinite(T).all() else None
    if far is not None:  # an absurd target: unreachable, whatever the arithmetic gave
        raise UnreachableError(far[1], arm.reach)
    if code == _kernel.BAD_REF:
        _validate.check_finite(qr, "q_ref")  # raises the precise error
    if code == _kernel.BAD_POSE:
        _validate.poses(T, "T_world_tool")  # raises the precise error
        raise InvalidInputError("T_world_tool must be a finite rigid transform",
                                name="T_world_tool", value=T_world_tool)
    D = float(out[_kernel.OUT_D])
    if status == _kernel.UNREACHABLE:
        raise UnreachableError(D, arm.reach)
    if status == _kernel.ORIENTATION:
        raise OrientationUnreachableError(
            D, arm.reach, "the wrist centre is in reach, but no shoulder and wrist rotation "
            "of this arm reproduces the tool orientation at this swivel angle")
    keep = code >> 8 & 255
    q8 = out[:56].reshape(8, 7)
    lo, hi = c.lower, c.upper
    violations = {}
    for i in _ROWS[keep]:
        items = []
        for j in range(7):
            x = float(q8[i, j])
            if x < lo[j] - LIMIT_TOLERANCE:
                items.append((c.joint_names[j], x, float(lo[j]), float(hi[j]), float(lo[j]) - x))
            elif x > hi[j] + LIMIT_TOLERANCE:
                items.append((c.joint_names[j], x, float(lo[j]), float(hi[j]), x - float(hi[j])))
        violations[BRANCHES[i]] = items
    raise NoFeasibleSolution(violations)
