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

**Implementation.** Two twins compute the same formulas: a pure-``math`` path on
floats for :func:`solve_ik` (the control cycle; :mod:`exo_ctrl.ik._scalar`) and
a numpy path vectorised over the poses in cache-sized chunks for the batch
functions (:mod:`exo_ctrl.ik._batch`). Both write subproblems 1 and 2 as
bilinear forms in the arm's fixed vectors (R123 = F F0^T with F the target
frame [n, Pe direction, normal] and F0 the same frame of the zero-side triangle)
and Eq. 17 as |d x w_i|^2 / |w_i x w_j|^2 - beta^2, which keeps full precision
next to the singular sets; :mod:`exo_ctrl.ik.subproblems` is the generic,
independently tested form the tests compare them with.
"""

from __future__ import annotations

import enum
import math
import weakref
from dataclasses import dataclass, field, replace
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
from exo_ctrl.ik import _batch, _scalar
from exo_ctrl.swivel import _fallback_reference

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
REACH_TOLERANCE = _scalar._REACH_TOL
#: Joint-limit tolerance [rad]: values this close outside a limit are clipped onto it.
LIMIT_TOLERANCE = 1e-12


class IKStatus(enum.IntEnum):
    """Outcome of one IK row."""

    OK = 0
    UNREACHABLE = 1  #: wrist centre out of reach, or no branch reproduces the orientation
    LIMITS = 2  #: solutions exist but none respects the joint limits


class IKFlag(enum.IntFlag):
    """Singular or boundary conditions met by a solution (bit flags)."""

    NONE = 0
    STRETCHED = 1  #: elbow circle of radius 0 (arm straight or folded): frame from the elbow axis
    ELBOW_FOLD = 2  #: the two elbow branches coincide (wrist at the edge of the reach)
    SHOULDER_SINGULAR = 4  #: elbow on axis 1 (Pe0 image along w1): theta1 from q_ref / 0
    SHOULDER_FOLD = 8  #: the two shoulder branches coincide (gamma = 0 in Eq. 14)
    WRIST_SINGULAR = 16  #: axis 7 along axis 5: theta5 from q_ref / 0
    WRIST_FOLD = 32  #: the two wrist branches coincide (gamma = 0 in Eq. 14)
    AXIS_ALONG_DOWN = 64  #: shoulder-wrist axis along the swivel reference (fallback u)


@dataclass(frozen=True, eq=False)
class IKSolution:
    """Every IK branch for one pose and swivel angle, and the one to command.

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

    q: FloatArray
    branches: tuple[str, ...]
    index: int
    all_branches: tuple[str, ...]
    within_limits: tuple[bool, ...]
    flags: tuple[int, ...]
    distance: float
    _rows: tuple = field(repr=False)  # rows of all_solutions, as float sequences
    _selected: tuple[int, ...] = field(repr=False)  # rows of _rows that form solutions
    _points: tuple = field(repr=False)  # (W, Pe) as float triples

    def __post_init__(self) -> None:
        self.q.setflags(write=False)

    @classmethod
    def _trusted(cls, **fields: object) -> IKSolution:
        """Build without the dataclass machinery (the scalar hot path); q is read-only."""
        self = object.__new__(cls)
        self.__dict__.update(fields)
        return self

    # The arrays below are built on first access: a control loop that reads only ``q``
    # does not pay for them (each small numpy array costs about a microsecond).

    @cached_property
    def all_solutions(self) -> FloatArray:
        """Every distinct real solution [rad], limits ignored, shape (m, 7)."""
        return _readonly(np.array(self._rows, dtype=np.float64).reshape(-1, 7))

    @cached_property
    def solutions(self) -> FloatArray:
        """The solutions [rad] of ``branches``, shape (k, 7); ``q`` is row ``index``."""
        if len(self._selected) == len(self._rows):
            return self.all_solutions
        return _readonly(self.all_solutions[list(self._selected)])

    @cached_property
    def p_world_wrist(self) -> FloatArray:
        """Wrist centre W in the world [m], shape (3,)."""
        return _readonly(np.array(self._points[0], dtype=np.float64))

    @cached_property
    def p_world_elbow(self) -> FloatArray:
        """Elbow centre Pe(phi) of Eq. 6 in the world [m], shape (3,)."""
        return _readonly(np.array(self._points[1], dtype=np.float64))

    @property
    def branch(self) -> str:
        """Label of the commanded solution ``q``."""
        return self.branches[self.index]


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
    scalar_limits: tuple = field(default=(), repr=False)  # (lower, upper, lower - tol, upper + tol)


_CACHE: weakref.WeakKeyDictionary[Arm, IKConstants] = weakref.WeakKeyDictionary()
_FLAT: weakref.WeakKeyDictionary[IKConstants, tuple] = weakref.WeakKeyDictionary()


def _scalar_constants_of(c: IKConstants) -> tuple:
    """The flat float constants of the pure-math and batch paths (cached per constants)."""
    k = _FLAT.get(c)
    if k is None:
        k = _FLAT[c] = _scalar.build(c)
    return k


def ik_constants(arm: Arm) -> IKConstants:
    """The IK constants of ``arm`` (computed on first use, then cached per arm object).

    Raises:
        ModelError: The arm's shoulder-side point Pe0 or wrist point P7 is degenerate.
    """
    c = _CACHE.get(arm)
    if c is None:
        c = _build_constants(arm)
        c = _CACHE[arm] = replace(c, natural_index=_natural_index(arm, c))
    return c


def _natural_index(arm: Arm, c: IKConstants) -> int:
    """Branch index of the mid-range configuration, by a round trip through Pinocchio FK."""
    from exo_ctrl.kinematics import forward_kinematics
    from exo_ctrl.swivel import swivel_angle

    q_mid = np.array(arm.neutral())
    T = forward_kinematics(arm, q_mid)[None]
    phi = np.atleast_1d(swivel_angle(arm, q_mid))
    q, valid, *_ = _branches_np(c, T, phi, q_mid[None])
    err = np.where(valid[0], _wrapped_sq_distance(q[0], q_mid), np.inf)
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
    b = _fallback_reference(a)
    lower, upper = np.array(arm.lower), np.array(arm.upper)
    mid = 0.5 * (lower + upper)
    consts = IKConstants(
        S=S, w=w, E0=E0, W0=W0, y=y, z=z, U=U, h=h, r_w=r_w, cos_alpha0=math.cos(alpha0),
        sin_alpha0=math.sin(alpha0), alpha0=alpha0, D2_min=D2_min, D2_max=D2_max,
        reach=(math.sqrt(D2_min), math.sqrt(D2_max)), p_sh=p_sh, p_wr=w[6].copy(), R_st=R_st,
        p_tool_wrist=p_tool_wrist, a=a, b=b, lower=lower, upper=upper, mid=mid,
        joint_names=tuple(arm.joint_names),
        scalar_limits=(tuple(float(x) for x in lower), tuple(float(x) for x in upper),
                       tuple(float(x) - LIMIT_TOLERANCE for x in lower),
                       tuple(float(x) + LIMIT_TOLERANCE for x in upper)))
    for name in ("S", "w", "E0", "W0", "y", "z", "p_sh", "p_wr", "R_st", "p_tool_wrist", "a",
                 "b", "lower", "upper", "mid"):
        getattr(consts, name).setflags(write=False)
    return consts


# --- batch core -------------------------------------------------------------


def _branches_np(c: IKConstants, T: FloatArray, phi: FloatArray, q_def: FloatArray
                 ) -> tuple[FloatArray, BoolArray, IntArray, FloatArray, BoolArray, FloatArray,
                            FloatArray]:
    """Every branch for validated inputs T (N, 4, 4), phi (N,), q_def (N, 7).

    Returns q (N, 8, 7) wrapped, valid (N, 8), flags (N, 8), D (N,), in_reach (N,),
    W (N, 3), Pe (N, 3).
    """
    comp = _batch.branches(_scalar_constants_of(c), T, phi, q_def)
    q, valid, flags = _batch.assemble(comp)
    return q, valid, flags, comp.D, comp.in_reach, comp.W, comp.Pe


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
    x = q - q_ref
    x = x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)
    return np.einsum("...i,...i->...", x, x)


def solve_ik_branches_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                            q_ref: npt.ArrayLike | None = None
                            ) -> tuple[FloatArray, BoolArray]:
    """Every IK branch of many poses, without joint-limit filtering (vectorised numpy).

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
    k = _scalar_constants_of(c)
    n = T.shape[0]
    q = np.empty((n, 8, 7))
    valid = np.empty((n, 8), dtype=bool)
    q_def = _ZEROS7 if qr is None else qr
    for lo in range(0, n, CHUNK):
        sl = slice(lo, min(lo + CHUNK, n))
        comp = _batch.branches(k, T[sl], phi[sl], np.broadcast_to(q_def, (n, 7))[sl],
                               extras=False)
        q[sl], valid[sl], _ = _batch.assemble(comp, flags=False)
    return q, valid


#: Poses per vectorised chunk: large enough to amortise numpy's per-call cost (about 600
#: calls per chunk), small enough that the temporaries stay in the CPU's L2 cache.
CHUNK = 8192
_ZEROS7 = np.zeros(7)


def _solve_rows(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike,
                q_ref: npt.ArrayLike | None) -> tuple:
    T = _validate.as_float_array(T_world_tool, "T_world_tool")
    if T.shape == (4, 4):
        T = T[None]
    if not (T.ndim == 3 and T.shape[1:] == (4, 4) and _batch.poses_ok(T)
            and np.abs(T[:, :3, 3]).max(initial=0.0) <= _validate.MAX_LENGTH):
        # the checks of _validate.poses, vectorised above; it raises the precise error and
        # pulls absurdly far targets in to MAX_LENGTH (they stay unreachable)
        T, _batched = _validate.ik_poses(T_world_tool, "T_world_tool")
    n = T.shape[0]
    swivel = _validate.as_float_array(swivel, "swivel")
    if n == 1 and swivel.ndim == 1 and swivel.shape[0] > 1:
        n = swivel.shape[0]  # one pose, many swivel angles (a self-motion scan)
        T = np.broadcast_to(T, (n, 4, 4))
    phi = _swivels(swivel, n)
    qr = _q_ref_rows(q_ref, n)
    return T, phi, qr, ik_constants(arm)


def solve_ik_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                   q_ref: npt.ArrayLike | None = None, respect_limits: bool = True
                   ) -> tuple[FloatArray, IntArray]:
    """Closed-form IK of many poses at given swivel angles (vectorised, Eqs 7-23).

    Row by row the same answer as :func:`solve_ik`: the branch nearest to ``q_ref``
    (angle-wrapped distance), or without it the natural branch if available, else
    the available branch nearest to the natural one.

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
    k = _scalar_constants_of(c)
    n = T.shape[0]
    out = np.empty((n, 7))
    status = np.empty(n, dtype=np.int64)
    for lo in range(0, n, CHUNK):
        sl = slice(lo, min(lo + CHUNK, n))
        m = sl.stop - sl.start
        qr_c = None if qr is None else qr[sl]
        q_def = np.broadcast_to(_ZEROS7, (m, 7)) if qr_c is None else qr_c
        comp = _batch.branches(k, T[sl], phi[sl], q_def, extras=False)
        res, found, any_valid = _batch.select(comp, c.lower, c.upper, LIMIT_TOLERANCE,
                                              respect_limits, qr_c, c.natural_index)
        out[sl] = np.where(found[:, None], res, q_def)
        status[sl] = np.where(found, IKStatus.OK, np.where(any_valid, IKStatus.LIMITS,
                                                           IKStatus.UNREACHABLE))
    return out, status


_LAST: list = [None, None]  # [weakref to the last arm, its (IKConstants, flat constants)]


def _scalar_constants(arm: Arm) -> tuple[IKConstants, tuple]:
    last = _LAST[0]
    if last is not None and last() is arm:
        return _LAST[1]
    c = ik_constants(arm)
    ck = (c, _scalar_constants_of(c))
    _LAST[0], _LAST[1] = weakref.ref(arm), ck
    return ck


def solve_ik(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
             q_ref: npt.ArrayLike | None = None, respect_limits: bool = True) -> IKSolution:
    """Closed-form IK for one tool pose and swivel angle, every branch (Eqs 7-23).

    Runs on Python floats (no numpy in the solve), for use every control cycle; the
    answers equal :func:`solve_ik_batch`'s row by row (to rounding).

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
    rows = _validate.pose(T_world_tool, "T_world_tool", reach=arm.reach)
    phi = _validate.angle(swivel, "swivel")
    if q_ref is None:
        qr = None
        q_def: list | tuple = (0.0,) * 7
    else:
        qa = _validate.as_float_array(q_ref, "q_ref")
        if qa.shape != (7,):
            raise InvalidInputError(f"q_ref must have shape (7,), got {qa.shape}",
                                    name="q_ref", value=q_ref)
        _validate.check_finite(qa, "q_ref", _validate.MAX_ANGLE, "rad")
        qr = qa.tolist()
        q_def = qr
    c, k = _scalar_constants(arm)
    q, valid, flags, D, in_reach, W, Pe = _scalar.branches(k, rows, phi, q_def)
    return _make_solution_scalar(arm, c, q, valid, flags, D, in_reach, W, Pe, qr,
                                 respect_limits)


def _wrapped_sq(a: list, b: list | tuple) -> float:
    """Squared angle-wrapped distance between two 7-joint lists."""
    tp, pi = TWO_PI, math.pi
    d0 = (a[0] - b[0] + pi) % tp - pi
    d1 = (a[1] - b[1] + pi) % tp - pi
    d2 = (a[2] - b[2] + pi) % tp - pi
    d3 = (a[3] - b[3] + pi) % tp - pi
    d4 = (a[4] - b[4] + pi) % tp - pi
    d5 = (a[5] - b[5] + pi) % tp - pi
    d6 = (a[6] - b[6] + pi) % tp - pi
    return d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 + d6 * d6


_E_FOLD = int(IKFlag.ELBOW_FOLD)
_E_STRETCH = int(IKFlag.STRETCHED)
_S_FOLD = int(IKFlag.SHOULDER_FOLD)
_W_FOLD = int(IKFlag.WRIST_FOLD)


def _duplicate(i: int, f: int) -> bool:
    """Whether branch i coincides with a lower-index branch (its fold partner).

    At a fold (gamma = 0 in Eq. 14, or the elbow at the edge of the reach) the two
    signs give the same joint values; a stretched arm's elbow branches differ (the
    arm turned by pi about its own line) and are both kept.
    """
    if i & 2 and f & _E_FOLD and not f & _E_STRETCH:
        return True
    if i & 4 and f & _S_FOLD:
        return True
    return bool(i & 1 and f & _W_FOLD)


_ALL_VALID = [True] * 8
_NO_FLAGS = [0] * 8


def _make_solution_scalar(arm: Arm, c: IKConstants, q: list, valid: list, flags: list,
                          D: float, in_reach: bool, W: tuple, Pe: tuple, qr: list | None,
                          respect_limits: bool) -> IKSolution:
    if not in_reach:
        raise UnreachableError(D, arm.reach)
    lo, hi, lot, hit = c.scalar_limits
    l0, l1, l2, l3, l4, l5, l6 = lo
    h0, h1, h2, h3, h4, h5, h6 = hi
    tol = LIMIT_TOLERANCE
    # Limits per shared part (the rows of _scalar.branches are built from them): the
    # shoulder (theta1-3) of rows 0, 2, 4, 6 (i >> 1), the wrist (theta5-7) of rows
    # 0-3 (i & 3), theta4 of rows 0, 2; a row is within the limits when its three parts are.
    r0, r1, r2, r3, r4, _, r6, _ = q
    a = r0
    s0 = l0 <= a[0] <= h0 and l1 <= a[1] <= h1 and l2 <= a[2] <= h2
    a = r2
    s1 = l0 <= a[0] <= h0 and l1 <= a[1] <= h1 and l2 <= a[2] <= h2
    a = r4
    s2 = l0 <= a[0] <= h0 and l1 <= a[1] <= h1 and l2 <= a[2] <= h2
    a = r6
    s3 = l0 <= a[0] <= h0 and l1 <= a[1] <= h1 and l2 <= a[2] <= h2
    a = r0
    w0 = l4 <= a[4] <= h4 and l5 <= a[5] <= h5 and l6 <= a[6] <= h6
    a = r1
    w1 = l4 <= a[4] <= h4 and l5 <= a[5] <= h5 and l6 <= a[6] <= h6
    a = r2
    w2 = l4 <= a[4] <= h4 and l5 <= a[5] <= h5 and l6 <= a[6] <= h6
    a = r3
    w3 = l4 <= a[4] <= h4 and l5 <= a[5] <= h5 and l6 <= a[6] <= h6
    e0 = l3 <= r0[3] <= h3
    e1 = l3 <= r2[3] <= h3
    strict = (s0 and w0 and e0, s0 and w1 and e0, s1 and w2 and e1, s1 and w3 and e1,
              s2 and w0 and e0, s2 and w1 and e0, s3 and w2 and e1, s3 and w3 and e1)
    if all(strict):
        near = strict
    else:
        # within LIMIT_TOLERANCE (then clipped onto the limits)
        m0, m1, m2, m3, m4, m5, m6 = lot
        n0, n1, n2, n3, n4, n5, n6 = hit
        a = r0
        s0 = s0 or m0 <= a[0] <= n0 and m1 <= a[1] <= n1 and m2 <= a[2] <= n2
        a = r2
        s1 = s1 or m0 <= a[0] <= n0 and m1 <= a[1] <= n1 and m2 <= a[2] <= n2
        a = r4
        s2 = s2 or m0 <= a[0] <= n0 and m1 <= a[1] <= n1 and m2 <= a[2] <= n2
        a = r6
        s3 = s3 or m0 <= a[0] <= n0 and m1 <= a[1] <= n1 and m2 <= a[2] <= n2
        a = r0
        w0 = w0 or m4 <= a[4] <= n4 and m5 <= a[5] <= n5 and m6 <= a[6] <= n6
        a = r1
        w1 = w1 or m4 <= a[4] <= n4 and m5 <= a[5] <= n5 and m6 <= a[6] <= n6
        a = r2
        w2 = w2 or m4 <= a[4] <= n4 and m5 <= a[5] <= n5 and m6 <= a[6] <= n6
        a = r3
        w3 = w3 or m4 <= a[4] <= n4 and m5 <= a[5] <= n5 and m6 <= a[6] <= n6
        e0 = e0 or m3 <= r0[3] <= n3
        e1 = e1 or m3 <= r2[3] <= n3
        near = (s0 and w0 and e0, s0 and w1 and e0, s1 and w2 and e1, s1 and w3 and e1,
                s2 and w0 and e0, s2 and w1 and e0, s3 and w2 and e1, s3 and w3 and e1)
    if valid == _ALL_VALID and flags == _NO_FLAGS:
        keep_i: list | range = range(8)
        keep_q = q
        keep_f: list | tuple = _NO_FLAGS
        keep_w = near
        if near is not strict:
            for i in range(8):
                if near[i] and not strict[i]:
                    qi = q[i]
                    q[i] = [min(max(qi[j], lo[j]), hi[j]) for j in range(7)]
    else:
        keep_q = []
        keep_i = []
        keep_w = []
        keep_f = []
        for i in range(8):
            if not valid[i]:
                continue
            fi = flags[i]
            if fi and _duplicate(i, fi):
                continue
            qi = q[i]
            if near[i] and not strict[i]:
                qi = [min(max(qi[j], lo[j]), hi[j]) for j in range(7)]
            keep_q.append(qi)
            keep_i.append(i)
            keep_w.append(near[i])
            keep_f.append(fi)
    if not keep_q:
        raise OrientationUnreachableError(
            D, arm.reach, "the wrist centre is in reach, but no shoulder and wrist rotation "
            "of this arm reproduces the tool orientation at this swivel angle")
    keep_l = BRANCHES if len(keep_q) == 8 else tuple([BRANCHES[i] for i in keep_i])
    if respect_limits:
        sel = [t for t, ok in enumerate(keep_w) if ok]
        if not sel:
            violations = {}
            for qi, lab in zip(keep_q, keep_l, strict=True):
                items = []
                for j in range(7):
                    if qi[j] < lo[j] - tol:
                        items.append((c.joint_names[j], qi[j], lo[j], hi[j], lo[j] - qi[j]))
                    elif qi[j] > hi[j] + tol:
                        items.append((c.joint_names[j], qi[j], lo[j], hi[j], qi[j] - hi[j]))
                violations[lab] = items
            raise NoFeasibleSolution(violations)
    else:
        sel = list(range(len(keep_q)))
    best = -1
    if qr is None:
        nat = c.natural_index
        for t, ti in enumerate(sel):
            if keep_i[ti] == nat:
                best = t
                break
    if best < 0:
        ref = q[c.natural_index] if qr is None else qr
        if len(sel) == 1:
            best = 0
        else:
            dists = [_wrapped_sq(keep_q[ti], ref) for ti in sel]
            best = dists.index(min(dists))
    qv = np.array(keep_q[sel[best]])
    qv.setflags(write=False)
    self = object.__new__(IKSolution)
    self.__dict__.update(
        q=qv, branches=tuple([keep_l[t] for t in sel]), index=best,
        all_branches=keep_l, within_limits=tuple(keep_w), flags=tuple(keep_f),
        distance=D, _rows=tuple(keep_q), _selected=tuple(sel), _points=(W, Pe))
    return self
