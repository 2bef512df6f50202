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
"""

from __future__ import annotations

import enum
import math
import weakref
from dataclasses import dataclass, field, replace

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
from exo_ctrl.ik.subproblems import _sp1, _sp2, rotate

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
REACH_TOLERANCE = 1e-12
#: Joint-limit tolerance [rad]: values this close outside a limit are clipped onto it.
LIMIT_TOLERANCE = 1e-12
_EPS_PARALLEL = 1e-9  # as exo_ctrl.swivel: |a - (a.n) n| below which the fallback reference is used
_EPS_LENGTH = 1e-12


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
        within_limits: Whether each row of ``all_solutions`` is within the limits, (m,).
        flags: :class:`IKFlag` bits of each row of ``all_solutions``, shape (m,).
        distance: Shoulder-wrist distance |W - S| [m].
        p_world_wrist: Wrist centre W [m], shape (3,).
        p_world_elbow: Elbow centre Pe(phi) of Eq. 6 [m], shape (3,).
    """

    q: FloatArray
    solutions: FloatArray
    branches: tuple[str, ...]
    index: int
    all_solutions: FloatArray
    all_branches: tuple[str, ...]
    within_limits: BoolArray
    flags: IntArray
    distance: float
    p_world_wrist: FloatArray
    p_world_elbow: FloatArray

    def __post_init__(self) -> None:
        for name in ("q", "solutions", "all_solutions", "within_limits", "flags",
                     "p_world_wrist", "p_world_elbow"):
            getattr(self, name).setflags(write=False)

    @property
    def branch(self) -> str:
        """Label of the commanded solution ``q``."""
        return self.branches[self.index]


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
    scalar: tuple = field(repr=False)  # flat float tuples for the pure-math path
    natural_index: int = 0  # branch of the mid-range configuration (see natural_branch)


_CACHE: weakref.WeakKeyDictionary[Arm, IKConstants] = weakref.WeakKeyDictionary()


def _fallback_reference(a: FloatArray) -> FloatArray:
    e = np.zeros(3)
    e[int(np.argmin(np.abs(a)))] = 1.0
    b = e - np.dot(e, a) * a
    return b / np.linalg.norm(b)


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
    scalar = (
        tuple(float(x) for x in S), tuple(tuple(float(x) for x in row) for row in w),
        tuple(float(x) for x in y), tuple(float(x) for x in z), U, h, r_w,
        math.cos(alpha0), math.sin(alpha0), alpha0, D2_min, D2_max,
        tuple(float(x) for x in p_sh), tuple(float(x) for x in w[6]),
        tuple(tuple(float(x) for x in row) for row in R_st),
        tuple(float(x) for x in p_tool_wrist), tuple(float(x) for x in a),
        tuple(float(x) for x in b), tuple(float(x) for x in lower),
        tuple(float(x) for x in upper), tuple(float(x) for x in mid),
    )
    consts = IKConstants(
        S=S, w=w, E0=E0, W0=W0, y=y, z=z, U=U, h=h, r_w=r_w, cos_alpha0=math.cos(alpha0),
        sin_alpha0=math.sin(alpha0), alpha0=alpha0, D2_min=D2_min, D2_max=D2_max,
        reach=(math.sqrt(D2_min), math.sqrt(D2_max)), p_sh=p_sh, p_wr=w[6].copy(), R_st=R_st,
        p_tool_wrist=p_tool_wrist, a=a, b=b, lower=lower, upper=upper, mid=mid,
        joint_names=tuple(arm.joint_names), scalar=scalar)
    for name in ("S", "w", "E0", "W0", "y", "z", "p_sh", "p_wr", "R_st", "p_tool_wrist", "a",
                 "b", "lower", "upper", "mid"):
        getattr(consts, name).setflags(write=False)
    return consts


# --- numpy batch core -------------------------------------------------------


def _wrap_joints(q: FloatArray, mid: FloatArray) -> FloatArray:
    x = q - mid
    return mid + x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.cross(a, b)


def _branches_np(c: IKConstants, T: FloatArray, phi: FloatArray, q_def: FloatArray
                 ) -> tuple[FloatArray, BoolArray, IntArray, FloatArray, BoolArray, FloatArray,
                            FloatArray]:
    """Every branch for validated inputs T (N, 4, 4), phi (N,), q_def (N, 7).

    Returns q (N, 8, 7) wrapped, valid (N, 8), flags (N, 8), D (N,), in_reach (N,),
    W (N, 3), Pe (N, 3).
    """
    N = T.shape[0]
    w = c.w
    R_T = T[:, :3, :3]
    W = np.einsum("nij,j->ni", R_T, c.p_tool_wrist) + T[:, :3, 3]
    d = W - c.S
    D2 = np.einsum("ni,ni->n", d, d)
    D = np.sqrt(D2)
    at_sh = D < _EPS_LENGTH
    n = np.where(at_sh[:, None], c.a, d / np.where(at_sh, 1.0, D)[:, None])
    rmin, rmax = c.reach
    in_reach = np.abs(D - 0.5 * (rmin + rmax)) <= 0.5 * (rmax - rmin) + REACH_TOLERANCE
    # theta4: cos(alpha) of the wrist about the elbow axis (Eq. 20 via subproblem 3)
    two_ur = 2.0 * c.U * c.r_w
    cal = np.clip((c.U * c.U + c.r_w * c.r_w + c.h * c.h - D2) / two_ur, -1.0, 1.0)
    sal_abs = np.sqrt(np.maximum(D2 - c.D2_min, 0.0) * np.maximum(c.D2_max - D2, 0.0)) / two_ur
    sal_abs = np.minimum(sal_abs, 1.0)
    esign = np.array([1.0, -1.0])  # elbow+, elbow-
    sal = -esign * sal_abs[:, None]  # (N, 2): elbow+ has sin(alpha) <= 0
    cal2 = np.broadcast_to(cal[:, None], (N, 2))
    th4 = np.arctan2(sal, cal2) - c.alpha0
    ct4 = cal2 * c.cos_alpha0 + sal * c.sin_alpha0
    st4 = sal * c.cos_alpha0 - cal2 * c.sin_alpha0
    flags = np.zeros((N, 2, 2, 2), dtype=np.int64)
    fold = sal_abs <= 1e-12
    flags[fold] |= IKFlag.ELBOW_FOLD
    # zero-pose-side triangle after theta4, relative to S
    x = cal2[..., None] * c.y + sal[..., None] * c.z
    Wp = c.h * w[3] + c.r_w * x - c.U * c.y
    D0 = np.sqrt(np.einsum("nei,nei->ne", Wp, Wp))
    n0 = Wp / D0[..., None]
    k_raw = (c.U * c.h) * c.z + (-c.U * c.r_w) * sal[..., None] * w[3]
    nk = np.sqrt(np.einsum("nei,nei->ne", k_raw, k_raw))
    stretched = nk <= 1e-12 * c.U * max(c.r_w, abs(c.h))
    k0 = np.where(stretched[..., None], esign[None, :, None] * w[3],
                  k_raw / np.where(stretched, 1.0, nk)[..., None])
    m0 = _cross(n0, k0)
    # target frame: swivel frame (Eqs 1-2) and the elbow direction of Eq. 6
    an = n @ c.a
    u = c.a - an[:, None] * n
    un = np.sqrt(np.einsum("ni,ni->n", u, u))
    par = un < _EPS_PARALLEL
    if np.any(par):
        ub = c.b - (n[par] @ c.b)[:, None] * n[par]
        u[par] = ub
        un[par] = np.sqrt(np.einsum("ni,ni->n", ub, ub))
        flags[par] |= IKFlag.AXIS_ALONG_DOWN
    u = u / un[:, None]
    v = _cross(n, u)
    cp, sp = np.cos(phi), np.sin(phi)
    m = cp[:, None] * u + sp[:, None] * v
    kt = _cross(m, n)
    Ft = np.stack([n, m, kt], axis=-1)  # (N, 3, 3) columns
    F0 = np.stack([n0, m0, k0], axis=-1)  # (N, 2, 3, 3)
    R123 = np.einsum("nik,nejk->neij", Ft, F0)
    # elbow position Pe(phi) for reporting (Eq. 6)
    cosO = (c.U * c.U + D2 - (c.r_w * c.r_w + c.h * c.h)) / (2.0 * c.U * np.maximum(D, 1e-300))
    cosO = np.clip(cosO, -1.0, 1.0)
    Pe = c.S + c.U * (cosO[:, None] * n + np.sqrt(1.0 - cosO * cosO)[:, None] * m)
    # shoulder: subproblem 2 on Pe0 (Eq. 8), then theta3 by subproblem 1 (Eq. 21)
    d_sh = np.einsum("neij,j->nei", R123, c.p_sh)
    sh = _sp2(w[0], w[1], c.p_sh, d_sh, q_def[:, None, 0])
    th1, th2 = sh.theta_i, sh.theta_j  # (N, 2e, 2s)
    R1w2 = rotate(w[0], th1, w[1])  # (N, 2, 2, 3)
    xs = np.einsum("neki,nesk->nesi", R123, R1w2)
    th3, _ = _sp1(w[2], xs, w[1])
    # wrist: R567 = R4^T R123^T R_T R_st^T, subproblem 2 on P7 (Eq. 22), theta7 (Eq. 23)
    RT0 = np.einsum("nij,kj->nik", R_T, c.R_st)
    G = np.einsum("nki,nkj->nij", Ft, RT0)  # Ft^T RT0
    M = np.einsum("neik,nkj->neij", F0, G)  # R123^T RT0
    # R4^T M: rotate the columns of M by -theta4 about w4
    w4 = w[3]
    Mc = np.swapaxes(M, -1, -2)  # rows = columns of M
    ctm = ct4[..., None, None]
    stm = st4[..., None, None]
    R567T = ctm * Mc - stm * np.cross(w4, Mc) + ((1.0 - ctm[..., 0]) * (Mc @ w4))[..., None] * w4
    R567 = np.swapaxes(R567T, -1, -2)
    d_w = np.einsum("neij,j->nei", R567, c.p_wr)
    wr = _sp2(w[4], w[5], c.p_wr, d_w, q_def[:, None, 4])
    th5, th6 = wr.theta_i, wr.theta_j  # (N, 2e, 2w)
    R5w6 = rotate(w[4], th5, w[5])
    xw = np.einsum("neki,newk->newi", R567, R5w6)
    th7, _ = _sp1(w[6], xw, w[5])
    # assemble (N, s, e, w, 7)
    q = np.empty((N, 2, 2, 2, 7))
    q[..., 0] = np.swapaxes(th1, 1, 2)[..., None]
    q[..., 1] = np.swapaxes(th2, 1, 2)[..., None]
    q[..., 2] = np.swapaxes(th3, 1, 2)[..., None]
    q[..., 3] = th4[:, None, :, None]
    q[..., 4] = th5[:, None, :, :]
    q[..., 5] = th6[:, None, :, :]
    q[..., 6] = th7[:, None, :, :]
    q = _wrap_joints(q, c.mid)
    # validity and flags, broadcast to (N, s, e, w)
    sh_ok = (sh.count > 0)[:, None, :, None]  # (N, 1, 2e, 1)
    wr_ok = (wr.count > 0)[:, None, :, None]
    valid = in_reach[:, None, None, None] & sh_ok & wr_ok
    valid = np.broadcast_to(valid, (N, 2, 2, 2))
    flags |= np.where(stretched, int(IKFlag.STRETCHED), 0)[:, None, :, None]
    flags |= (np.where(sh.singular, int(IKFlag.SHOULDER_SINGULAR), 0)
              | np.where(sh.count == 1, int(IKFlag.SHOULDER_FOLD), 0))[:, None, :, None]
    flags |= (np.where(wr.singular, int(IKFlag.WRIST_SINGULAR), 0)
              | np.where(wr.count == 1, int(IKFlag.WRIST_FOLD), 0))[:, None, :, None]
    return (q.reshape(N, 8, 7), valid.reshape(N, 8), flags.reshape(N, 8), D, in_reach, W, Pe)


# --- input handling ---------------------------------------------------------


def _swivels(swivel: npt.ArrayLike, n: int) -> FloatArray:
    phi = _validate.as_float_array(swivel, "swivel")
    if phi.ndim == 0:
        phi = np.full(n, float(phi))
    if phi.shape != (n,):
        raise InvalidInputError(f"swivel must be a scalar or have shape ({n},), got {phi.shape}",
                                name="swivel", value=swivel)
    _validate.check_finite(phi, "swivel")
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
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4) or (4, 4).
        swivel: Swivel angles phi [rad] (Eq. 6), scalar or shape (N,).
        q_ref: Values [rad] for joints the pose leaves undetermined (theta1 or theta5 at a
            singularity), shape (7,) or (N, 7); None uses 0.

    Returns:
        (q, valid): q [rad], shape (N, 8, 7), wrapped into (mid - pi, mid + pi] per joint;
        valid (N, 8): the branch exists (wrist centre in reach and both subproblems 2
        solvable). Invalid rows hold the nearest-approach values (finite, not a solution).

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-orthonormal rotations.
    """
    q, valid, _flags, *_ = _solve_rows(arm, T_world_tool, swivel, q_ref)
    return q, valid


def _solve_rows(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike,
                q_ref: npt.ArrayLike | None) -> tuple:
    T, _batched = _validate.poses(T_world_tool, "T_world_tool")
    n = T.shape[0]
    phi = _swivels(swivel, n)
    qr = _q_ref_rows(q_ref, n)
    c = ik_constants(arm)
    q_def = np.zeros((n, 7)) if qr is None else qr
    q, valid, flags, D, in_reach, W, Pe = _branches_np(c, T, phi, q_def)
    return q, valid, flags, D, in_reach, W, Pe, qr, c


def _within(c: IKConstants, q: FloatArray) -> BoolArray:
    return np.all((q >= c.lower - LIMIT_TOLERANCE) & (q <= c.upper + LIMIT_TOLERANCE), axis=-1)


def _select(q: FloatArray, cand: BoolArray, qr: FloatArray | None, natural: int) -> IntArray:
    """Index of the commanded branch per row (N,) among candidates (N, 8)."""
    if qr is not None:
        dist = _wrapped_sq_distance(q, qr[:, None, :])
    else:
        dist = _wrapped_sq_distance(q, q[:, natural, None, :])
    dist = np.where(cand, dist, np.inf)
    return np.argmin(dist, axis=1)


def solve_ik_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                   q_ref: npt.ArrayLike | None = None, respect_limits: bool = True
                   ) -> tuple[FloatArray, IntArray]:
    """Closed-form IK of many poses at given swivel angles (vectorised, Eqs 7-23).

    Row by row the same answer as :func:`solve_ik`: the branch nearest to ``q_ref``
    (angle-wrapped distance), or without it the natural branch if available, else
    the available branch nearest to the natural one.

    Args:
        arm: The arm.
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4) (or (4, 4): N = 1).
        swivel: Swivel angles phi [rad] (Eq. 6), scalar or shape (N,).
        q_ref: Reference configurations [rad], shape (7,) or (N, 7), or None.
        respect_limits: Only solutions within the joint limits are candidates.

    Returns:
        (q, status): q [rad] shape (N, 7); status (N,) int, values of :class:`IKStatus`.
        Rows that failed hold the q_ref row (or zeros), never NaN.

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-orthonormal rotations.
    """
    q, valid, _flags, _D, in_reach, *_rest, qr, c = _solve_rows(arm, T_world_tool, swivel, q_ref)
    in_lim = valid & _within(c, q)
    q = np.where(in_lim[..., None], np.clip(q, c.lower, c.upper), q)
    within = in_lim if respect_limits else valid
    idx = _select(q, within, qr, c.natural_index)
    n = q.shape[0]
    out = q[np.arange(n), idx]
    ok = within.any(axis=1)
    status = np.where(ok, IKStatus.OK, np.where(valid.any(axis=1), IKStatus.LIMITS,
                                                IKStatus.UNREACHABLE)).astype(np.int64)
    fallback = np.zeros((n, 7)) if qr is None else qr
    out = np.where(ok[:, None], out, fallback)
    del in_reach
    return out, status


def _dedupe(q: FloatArray, labels: list[str], *others: FloatArray) -> tuple:
    keep: list[int] = []
    for i in range(q.shape[0]):
        if all(_wrapped_sq_distance(q[i], q[j]) > 1e-24 for j in keep):
            keep.append(i)
    return (q[keep], [labels[i] for i in keep], *(o[keep] for o in others))


def solve_ik(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
             q_ref: npt.ArrayLike | None = None, respect_limits: bool = True) -> IKSolution:
    """Closed-form IK for one tool pose and swivel angle, every branch (Eqs 7-23).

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
            not orthonormal), swivel not a finite number, q_ref not (7,) finite.
        UnreachableError: The wrist centre is outside the reach [min, max] of the arm.
        OrientationUnreachableError: The wrist centre is in reach but no shoulder or wrist
            rotation reproduces the pose at this swivel (non-orthogonal shoulder/wrist axes).
        NoFeasibleSolution: Solutions exist but none is within the joint limits; carries,
            per branch, the violated joints and by how much.
    """
    T = _validate.as_float_array(T_world_tool, "T_world_tool")
    if T.shape != (4, 4):
        raise InvalidInputError(f"T_world_tool must have shape (4, 4), got {T.shape}",
                                name="T_world_tool", value=T_world_tool)
    phi = _validate.as_float_array(swivel, "swivel")
    if phi.ndim != 0:
        raise InvalidInputError(f"swivel must be a number, got shape {phi.shape}",
                                name="swivel", value=swivel)
    if q_ref is not None:
        qr1 = _validate.as_float_array(q_ref, "q_ref")
        if qr1.shape != (7,):
            raise InvalidInputError(f"q_ref must have shape (7,), got {qr1.shape}",
                                    name="q_ref", value=q_ref)
    q, valid, flags, D, in_reach, W, Pe, qr, c = _solve_rows(arm, T[None], phi[None], q_ref)
    return _make_solution(arm, c, q[0], valid[0], flags[0], float(D[0]), bool(in_reach[0]),
                          W[0], Pe[0], None if qr is None else qr[0], respect_limits)


def _make_solution(arm: Arm, c: IKConstants, q: FloatArray, valid: BoolArray, flags: IntArray,
                   D: float, in_reach: bool, W: FloatArray, Pe: FloatArray,
                   qr: FloatArray | None, respect_limits: bool) -> IKSolution:
    if not in_reach:
        raise UnreachableError(D, arm.reach)
    if not valid.any():
        raise OrientationUnreachableError(
            D, arm.reach, "the wrist centre is in reach, but no shoulder and wrist rotation "
            "of this arm reproduces the tool orientation at this swivel angle")
    labels = [BRANCHES[i] for i in range(8) if valid[i]]
    qv = q[valid]
    fv = flags[valid]
    within = _within(c, qv)
    qv = np.where(within[:, None], np.clip(qv, c.lower, c.upper), qv)
    nat = c.natural_index
    ref = q[nat] if qr is None else qr
    d_all = _wrapped_sq_distance(qv, ref)
    if qr is None and valid[nat]:
        d_all = np.where(np.array(labels) == BRANCHES[nat], -1.0, d_all)
    # dedupe keeps the first of coinciding branches; order by label index already
    qa, la, wa, fa, da = _dedupe(qv, labels, within, fv, d_all)
    if respect_limits:
        if not wa.any():
            violations = {}
            for qi, lab in zip(qa, la, strict=True):
                items = []
                for j in range(7):
                    lo, hi = float(c.lower[j]), float(c.upper[j])
                    val = float(qi[j])
                    if val < lo - LIMIT_TOLERANCE:
                        items.append((c.joint_names[j], val, lo, hi, lo - val))
                    elif val > hi + LIMIT_TOLERANCE:
                        items.append((c.joint_names[j], val, lo, hi, val - hi))
                violations[lab] = items
            raise NoFeasibleSolution(violations)
        qs, ls, ds = qa[wa], [lab for lab, k in zip(la, wa, strict=True) if k], da[wa]
    else:
        qs, ls, ds = qa, la, da
    idx = int(np.argmin(ds))
    return IKSolution(q=qs[idx].copy(), solutions=qs.copy(), branches=tuple(ls), index=idx,
                      all_solutions=qa.copy(), all_branches=tuple(la), within_limits=wa.copy(),
                      flags=fa.copy(), distance=D, p_world_wrist=W.copy(),
                      p_world_elbow=Pe.copy())
