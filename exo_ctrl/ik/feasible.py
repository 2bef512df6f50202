"""Feasible swivel intervals: the swivel angles for which an IK branch respects the joint limits.

For a fixed tool pose the elbow angle theta4 depends only on the shoulder-wrist
distance (Eq. 20), and the shoulder rotation is the zero-swivel one turned about
the shoulder-wrist axis n by the swivel angle phi (Eqs 6-8):

    M(phi) = exp([w1] q1) exp([w2] q2) exp([w3] q3) = C0 + cos(phi) C1 + sin(phi) C2,

and the wrist rotation N(phi) = exp(-[w4] q4) M(phi)^T R_tool R_tool0^T =
exp([w5] q5) exp([w6] q6) exp([w7] q7) is again affine in (cos phi, sin phi).
Each of the six joint angles of a branch therefore reaches a value lambda exactly
where a scalar equation  l^T X(phi) y = k  holds (Shimizu et al. 2008, IKAN), that is
alpha cos(phi) + beta sin(phi) = gamma, solved in closed form:

- middle joint (q2, q6):  a^T X c = a^T exp([b] lambda) c;
- first joint (q1, q5):   (exp([a] lambda) b)^T X c = b . c;
- last joint (q3, q7):    a^T X (exp(-[c] lambda) b) = a . b;

with (a, b, c) the three axes of the group. The same form gives the swivel angles
where the two shoulder (wrist) solutions merge and stop existing (a^T X c = (a.b)(b.c)
+- rho). Between two consecutive roots no branch changes feasibility: a branch of
:data:`~exo_ctrl.ik.closed_form.BRANCHES` (signs of gamma in Eq. 14) is continuous in
phi away from merges, and the singular sets (elbow on axis 1, axis 7 on axis 5) lie
on merges. So one evaluation at each cell's midpoint classifies it, and the interval
ends are the analytic roots, exact to rounding (about 1e-15 rad; up to ~1e-8 rad only
where a joint touches a limit tangentially, where the crossing itself is
ill-conditioned). No grid is involved, so no narrow stretch can be missed.

Conventions:
- Swivel angles as in :mod:`exo_ctrl.swivel` (Eq. 6; phi = 0 lowest elbow). Branch
  labels, the natural branch and the stretched-arm convention are those of
  :mod:`exo_ctrl.ik.closed_form` (the straight arm's swivel turns it about the
  shoulder-wrist line, the frame being completed with the elbow axis).
- A feasible set of one branch is a tuple of closed arcs ``(start, end)`` with
  ``start`` in [-pi, pi] and ``start <= end <= start + 2 pi``: the arc runs from
  ``start`` up to ``end``. An arc through +-pi is reported once, with ``end > pi``
  (e.g. ``(3.0, 3.5)`` holds 3.1 and -3.0); ``phi`` is in it iff
  ``(phi - start) mod 2 pi <= end - start``. The whole circle is ``(-pi, pi)``.
  Arcs are sorted by ``start`` and disjoint.
- Joint angles are points on the circle: a joint is within limits when some
  2 pi representative lies in [lower, upper] (to LIMIT_TOLERANCE = 1e-12 rad, as
  the IK); passing +-pi is not a crossing.
- A pose whose wrist centre is out of reach raises UnreachableError (as solve_ik);
  a branch that exists for no swivel angle (non-orthogonal axes) just has no arcs.

Cost (scripts/benchmarks/bench_feasible.py, as multiples of one Pinocchio
forwardKinematics call): :func:`feasible_swivel_intervals` ~450 (about 0.25 ms) per
pose; :func:`clamp_swivel` ~100 (35-50 us) when the requested swivel is already
feasible (one pure-math branch evaluation), else the intervals;
:meth:`SwivelIntervals.clamp` on precomputed intervals ~2 (about 1 us).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, NoFeasibleSolution, UnreachableError
from exo_ctrl.ik.closed_form import (
    BRANCHES,
    LIMIT_TOLERANCE,
    REACH_TOLERANCE,
    natural_branch,
)

FloatArray = npt.NDArray[np.float64]

TWO_PI = 2.0 * math.pi
#: Distance tolerance [m] beyond the reach interval still treated as the boundary (as the IK).
REACH_TOL = REACH_TOLERANCE


# --- small geometry helpers ----------------------------------------------------

_PLUS_MINUS = np.array([1.0, -1.0])
_COS_SIN_SHIFT = np.array([0.0, 0.5 * math.pi])


def _rodrigues(w: FloatArray, theta: FloatArray) -> FloatArray:
    """exp([w] theta) for a unit axis w (3,) and angles (...,): shape (..., 3, 3)."""
    c = np.cos(theta)[..., None, None]
    s = np.sin(theta)[..., None, None]
    K = _skew(w)
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _skew(w: FloatArray) -> FloatArray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _trig_roots(alpha: FloatArray, beta: FloatArray,
                gamma: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Roots phi of alpha cos(phi) + beta sin(phi) = gamma, elementwise.

    Returns (roots (..., 2) in [-pi, pi), valid (..., 2)); a pair is valid where real
    roots exist (a tangential near-miss within rounding counts as a double root) and
    the equation depends on phi (rho = |(alpha, beta)| > 1e-13; the coefficients are
    products of unit vectors, so this is a relative threshold).
    """
    rho = np.hypot(alpha, beta)
    base = np.arctan2(beta, alpha)
    h2 = (rho - gamma) * (rho + gamma)
    ok = (rho > 1e-13) & (h2 >= -1e-12 * rho * rho)
    delta = np.arctan2(np.sqrt(np.maximum(h2, 0.0)), gamma)
    roots = delta[..., None] * _PLUS_MINUS
    roots += (base + math.pi)[..., None]
    np.remainder(roots, TWO_PI, out=roots)
    roots -= math.pi
    return roots, np.broadcast_to(ok[..., None], roots.shape)


# --- per-arm constants --------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _ArmConstants:
    """What the interval computation needs from an Arm, precomputed once per arm.

    The two joint groups g = 0 (shoulder: axes a, b, c = w1, w2, w3) and g = 1 (wrist:
    w5, w6, w7) are stacked on a leading axis of length 2.
    """

    S: tuple[float, float, float]  # shoulder centre
    down: tuple[float, float, float]
    U: float  # |E - S| [m]
    h: float  # offset of W from E along w4 [m]
    r_w: float  # distance of W from the elbow axis [m]
    alpha0: float  # angle of W0 - E0 about w4 from y [rad]
    D2_min: float  # squared reach interval [m^2]
    D2_max: float
    p_tool_wrist: FloatArray  # wrist centre in the tool frame (3,)
    p_tool_wrist_t: tuple[float, ...]  # float tuples of the same, for the scalar path
    y_t: tuple[float, ...]  # unit E0 -> S, normal to the elbow axis
    z_t: tuple[float, ...]  # w4 x y
    w4_t: tuple[float, ...]  # elbow axis
    R_tool0_t: tuple[tuple[float, ...], ...]  # tool rotation at q = 0
    mid_t: tuple[float, ...]
    lower_t: tuple[float, ...]
    upper_t: tuple[float, ...]
    dec: dict[str, FloatArray]  # constants of the vectorised decomposition, see _decompose
    scalar_groups: tuple[tuple, tuple]  # the decomposition constants as floats, per group
    label_consts: tuple[tuple[float, float, float], tuple[float, float, float]]  # branch_of
    form_l: FloatArray  # (2 groups, 21, 3) left vectors of the per-pose bilinear forms
    form_r: FloatArray  # (2, 21, 3) right vectors
    eq_l: FloatArray  # (2 groups, 8, 3) left vectors of the crossing equations
    eq_y: FloatArray  # (2, 8, 3) right vectors
    eq_k: FloatArray  # (2, 8) right-hand sides
    eq_use: npt.NDArray[np.bool_]  # (2, 8): limited joint (span < 2 pi) or merge equation
    lower: FloatArray
    upper: FloatArray
    mid: FloatArray  # centre of each joint's range
    mid_g: FloatArray  # (2 groups, 1, 3): mid of the shoulder and wrist joints
    lo_g: FloatArray  # (2, 1, 3): lower - mid - LIMIT_TOLERANCE
    hi_g: FloatArray  # (2, 1, 3): upper - mid + LIMIT_TOLERANCE
    sign_order: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]  # label order of the roots
    reach: tuple[float, float]


_CONSTANTS: weakref.WeakKeyDictionary[Arm, _ArmConstants] = weakref.WeakKeyDictionary()


def _constants(arm: Arm) -> _ArmConstants:
    """The interval constants of ``arm`` (computed on first use, cached per arm object)."""
    const = _CONSTANTS.get(arm)
    if const is not None:
        return const
    w = np.array(arm.axes, dtype=np.float64)
    S = np.array(arm.p_world_shoulder, dtype=np.float64)
    e0 = np.array(arm.p_world_elbow0) - S
    f0 = np.array(arm.p_world_wrist0) - np.array(arm.p_world_elbow0)
    w4 = w[3]
    U = float(np.linalg.norm(e0))
    y = -e0 / U  # E0 -> S, normal to w4 (E0 is the point of axis 4 nearest to S)
    y = y - np.dot(y, w4) * w4
    y /= np.linalg.norm(y)
    z = np.cross(w4, y)
    h = float(np.dot(f0, w4))
    f_perp = f0 - h * w4
    r_w = float(np.linalg.norm(f_perp))
    alpha0 = math.atan2(float(np.dot(f_perp, z)), float(np.dot(f_perp, y)))
    T0 = np.array(arm.T_world_tool0)
    R_tool0 = T0[:3, :3].copy()
    p_tool_wrist = R_tool0.T @ (np.array(arm.p_world_wrist0) - T0[:3, 3])
    lower = np.array(arm.lower, dtype=np.float64)
    upper = np.array(arm.upper, dtype=np.float64)
    span = upper - lower
    limited = span < TWO_PI - 1e-12
    mid = 0.5 * (lower + upper)  # joints wrap into (mid - pi, mid + pi], as in the IK
    # Branch labels: sign of gamma in Eq. 14 (subproblem 2 on the point sigma c of the group's
    # last axis c) = -sigma * (sign of the middle root t2 = base +- delta used here).
    s3 = float(np.dot(w[2], e0))
    sign_order = (np.array([1, 0]) if s3 >= 0.0 else np.array([0, 1]), np.array([1, 0]))
    A = np.array([w[0], w[4]])
    B = np.array([w[1], w[5]])
    C = np.array([w[2], w[6]])
    ab = np.einsum("gi,gi->g", A, B)
    bc = np.einsum("gi,gi->g", B, C)
    ac = np.einsum("gi,gi->g", A, C)
    BxC = np.cross(B, C)
    BxA = np.cross(B, A)
    AxC = np.cross(A, C)
    P = ac - ab * bc
    Q = np.einsum("gi,gi->g", A, BxC)
    rho = np.hypot(P, Q)
    dec = {
        "abbc": ab * bc, "rho": rho, "base": np.arctan2(Q, P),
        # y = exp([b] t) c = c cos t + (b x c) sin t + b (b.c)(1 - cos t)
        # a . y = ac cos + Q sin + ab bc (1 - cos);  a x y = (a x c) cos + a x (b x c) sin
        #   + (a x b)(b.c)(1 - cos)
        "Ay_c": ac, "Ay_s": Q, "Ay_1": ab * bc,
        "Axy_c": AxC, "Axy_s": np.cross(A, BxC),
        "Axy_1": np.cross(A, B) * bc[:, None],
        "y_c": C, "y_s": BxC, "y_1": B * bc[:, None],
        # z = exp(-[b] t) a = a cos t - (b x a) sin t + b (b.a)(1 - cos t)
        # c . z and z x c likewise
        "Cz_c": ac, "Cz_s": -np.einsum("gi,gi->g", C, BxA), "Cz_1": ab * bc,
        "zxC_c": AxC, "zxC_s": -np.cross(BxA, C),
        "zxC_1": BxC * ab[:, None],
        "z_c": A, "z_s": -BxA, "z_1": B * ab[:, None],
    }
    # bilinear forms l^T X r evaluated per pose: 0-5 (y_c, y_s, y_1, Axy_c, Axy_s, Axy_1) . X c,
    # 6-11 a^T X (z_c, z_s, z_1, zxC_c, zxC_s, zxC_1), 12 a^T X c, 13-20 the crossing equations
    xc_side = np.stack([dec[k] for k in ("y_c", "y_s", "y_1", "Axy_c", "Axy_s", "Axy_1")],
                       axis=1)  # (g, 6, 3)
    xa_side = np.stack([dec[k] for k in ("z_c", "z_s", "z_1", "zxC_c", "zxC_s", "zxC_1")],
                       axis=1)  # (g, 6, 3)
    dec["trig_consts"] = np.stack([np.stack([dec["Ay_c"], dec["Ay_s"], dec["Ay_1"]], axis=1),
                                   np.stack([dec["Cz_c"], dec["Cz_s"], dec["Cz_1"]], axis=1)],
                                  axis=2)  # (g, 3 trig, 2)
    joints = ((0, 1, 2), (4, 5, 6))
    eq_l = np.zeros((2, 8, 3))
    eq_y = np.zeros((2, 8, 3))
    eq_k = np.zeros((2, 8))
    eq_use = np.zeros((2, 8), dtype=bool)
    for g, (ja, jb, jc) in enumerate(joints):
        a, b, c = A[g], B[g], C[g]
        rows = []
        for lam in (lower[jb], upper[jb]):  # middle joint: a^T X c = a^T exp([b] lam) c
            rows.append((a, c, float(a @ _rodrigues(b, np.array(lam)) @ c), limited[jb]))
        for lam in (lower[ja], upper[ja]):  # first joint: (exp([a] lam) b)^T X c = b . c
            rows.append((_rodrigues(a, np.array(lam)) @ b, c, bc[g], limited[ja]))
        for lam in (lower[jc], upper[jc]):  # last joint: a^T X exp(-[c] lam) b = a . b
            rows.append((a, _rodrigues(c, np.array(-lam)) @ b, ab[g], limited[jc]))
        for sign in (1.0, -1.0):  # the two middle-joint solutions merge
            rows.append((a, c, ab[g] * bc[g] + sign * rho[g], rho[g] > 1e-12))
        for i, (lv, yv, k, use) in enumerate(rows):
            eq_l[g, i], eq_y[g, i], eq_k[g, i], eq_use[g, i] = lv, yv, k, use
    form_l = np.concatenate([xc_side, np.broadcast_to(A[:, None], (2, 7, 3)), eq_l], axis=1)
    form_r = np.concatenate([np.broadcast_to(C[:, None], (2, 6, 3)), xa_side, C[:, None], eq_y],
                            axis=1)
    def tup(v: FloatArray) -> tuple[float, ...]:
        return tuple(float(x) for x in np.ravel(v))

    scalar_groups = tuple(
        (tup(A[g]), tup(C[g]), float(ab[g] * bc[g]), float(rho[g]), float(dec["base"][g]),
         *(tup(dec[k][g]) for k in ("y_c", "y_s", "y_1", "Axy_c", "Axy_s", "Axy_1",
                                    "z_c", "z_s", "z_1", "zxC_c", "zxC_s", "zxC_1")),
         *(float(dec[k][g]) for k in ("Ay_c", "Ay_s", "Ay_1", "Cz_c", "Cz_s", "Cz_1")))
        for g in range(2))
    # branch_of: gamma of Eq. 14 ~ (exp([b] t) p) . (a x b) = cos t (p.k) + sin t ((b x p).k)
    #   + (1 - cos t)(b.p)(b.k), k = a x b, p = sigma c (towards the elbow) for the shoulder
    p_sh = w[2] * (1.0 if float(np.dot(w[2], e0)) >= 0.0 else -1.0)
    label_consts = []
    for a_, b_, p_ in ((w[0], w[1], p_sh), (w[4], w[5], w[6])):
        k_ = np.cross(a_, b_)
        label_consts.append((float(p_ @ k_), float(np.cross(b_, p_) @ k_),
                             float((b_ @ p_) * (b_ @ k_))))
    const = _ArmConstants(
        label_consts=(label_consts[0], label_consts[1]),
        scalar_groups=scalar_groups,
        form_l=np.ascontiguousarray(form_l), form_r=np.ascontiguousarray(form_r),
        S=(float(S[0]), float(S[1]), float(S[2])),
        down=tuple(float(x) for x in arm.down),  # type: ignore[arg-type]
        U=U, h=h, r_w=r_w, alpha0=alpha0,
        D2_min=(U - r_w) ** 2 + h * h, D2_max=(U + r_w) ** 2 + h * h,
        p_tool_wrist=p_tool_wrist,
        p_tool_wrist_t=tup(p_tool_wrist), y_t=tup(y), z_t=tup(z), w4_t=tup(w4),
        R_tool0_t=tuple(tup(r) for r in R_tool0), mid_t=tup(0.5 * (lower + upper)),
        lower_t=tup(lower), upper_t=tup(upper),
        dec=dec, eq_l=eq_l, eq_y=eq_y, eq_k=eq_k,
        eq_use=eq_use, lower=lower, upper=upper, mid=mid,
        mid_g=np.array([mid[:3], mid[4:]])[:, None, :],
        lo_g=np.array([lower[:3] - mid[:3], lower[4:] - mid[4:]])[:, None, :] - LIMIT_TOLERANCE,
        hi_g=np.array([upper[:3] - mid[:3], upper[4:] - mid[4:]])[:, None, :] + LIMIT_TOLERANCE,
        sign_order=sign_order,
        reach=(math.sqrt((U - r_w) ** 2 + h * h), math.sqrt((U + r_w) ** 2 + h * h)))
    _CONSTANTS[arm] = const
    return const


# --- the self-motion of one pose ----------------------------------------------


@dataclass(frozen=True, eq=False)
class _SelfMotion:
    """Affine-in-(cos phi, sin phi) rotation coefficients of one tool pose.

    Attributes:
        q4: The two elbow angles (elbow branches +, -), (2,).
        F: (3 terms, 2 elbow, 2 groups, 21): the bilinear forms ``form_l^T X form_r`` of the
            shoulder (X = M) and wrist (X = N) rotations, X = X0 + cos X1 + sin X2 (t = 0, 1, 2).
        F13: The decomposition forms (the first 13) as a (3, 52) matrix; F13e per elbow
            branch, (3, 26) each.
        distance: Shoulder-wrist distance D [m].
        radius: Elbow circle radius [m].
    """

    q4: FloatArray
    F: FloatArray
    F13: FloatArray
    F13e: tuple[FloatArray, FloatArray]
    distance: float
    radius: float


def _swivel_axes(const: _ArmConstants, W: tuple[float, float, float]) -> tuple[
        tuple[float, float, float], tuple[float, float, float], tuple[float, float, float], float]:
    """n, u, v of Eqs 1-2 and D, by the rules of :func:`exo_ctrl.swivel.swivel_frame`."""
    from exo_ctrl import swivel as sw

    a = const.down
    d = (W[0] - const.S[0], W[1] - const.S[1], W[2] - const.S[2])
    D = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    n = a if D < sw._EPS_LENGTH else (d[0] / D, d[1] / D, d[2] / D)
    an = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
    u = (a[0] - an * n[0], a[1] - an * n[1], a[2] - an * n[2])
    un = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    if un < sw._EPS_PARALLEL:
        b = sw._fallback_reference(np.array(a))
        nb = n[0] * b[0] + n[1] * b[1] + n[2] * b[2]
        u = (b[0] - nb * n[0], b[1] - nb * n[1], b[2] - nb * n[2])
        un = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    u = (u[0] / un, u[1] / un, u[2] / un)
    v = (n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0])
    return n, u, v, D


def _zero_pose_frames(const: _ArmConstants, D2: float) -> tuple[list, list[float], float]:
    """Elbow angles and zero-pose frames (b1, b2, b3) of both elbow branches (Eq. 20).

    In the frame (y, z, w4) at E0, with y towards S, W - E = h w4 + r_w (cos(al) y +
    sin(al) z) and D^2 = U^2 + r_w^2 + h^2 - 2 U r_w cos(al); elbow+ has sin(al) <= 0 (the
    labels of exo_ctrl.ik.closed_form) and q4 = al - al0. With the shoulder joints at 0,
    b1 runs along S -> W, b2 towards the elbow, b3 = b1 x b2 = -(e0 x w0) / |e0 x w0|,
    written without cancellation. Fully stretched arm (radius 0): b3 is the limit of the
    regular case, -+ the elbow axis (as exo_ctrl.ik.closed_form does), so the swivel still
    turns the straight arm about the shoulder-wrist line continuously.

    Returns (frames [(b1, b2, b3)] * 2, q4 [2], elbow circle radius [m]).
    """
    U, r_w, h = const.U, const.r_w, const.h
    y, z, w4 = const.y_t, const.z_t, const.w4_t
    two_ur = 2.0 * U * r_w
    cal = min(max((U * U + r_w * r_w + h * h - D2) / two_ur, -1.0), 1.0)
    sal_abs = min(math.sqrt(max(D2 - const.D2_min, 0.0) * max(const.D2_max - D2, 0.0)) / two_ur,
                  1.0)
    frames = []
    q4 = []
    radius = 0.0
    a1 = r_w * cal - U
    for esign in (1.0, -1.0):
        sal = -esign * sal_abs
        q4.append(math.remainder(math.atan2(sal, cal) - const.alpha0, TWO_PI))
        a3 = r_w * sal
        w0 = (a1 * y[0] + h * w4[0] + a3 * z[0], a1 * y[1] + h * w4[1] + a3 * z[1],
              a1 * y[2] + h * w4[2] + a3 * z[2])
        nw0 = math.sqrt(_dot(w0, w0))
        b1 = (w0[0] / nw0, w0[1] / nw0, w0[2] / nw0)
        ku, kw = U * h, -U * r_w * sal
        k_raw = (ku * z[0] + kw * w4[0], ku * z[1] + kw * w4[1], ku * z[2] + kw * w4[2])
        nk = math.sqrt(_dot(k_raw, k_raw))
        radius = max(radius, nk / nw0)
        if nk <= 1e-12 * U * max(r_w, abs(h)):
            b3 = (-esign * w4[0], -esign * w4[1], -esign * w4[2])
        else:
            b3 = (-k_raw[0] / nk, -k_raw[1] / nk, -k_raw[2] / nk)
        frames.append((b1, _cross3(b3, b1), b3))
    return frames, q4, radius


def _rot_t(w: tuple[float, ...], q: float) -> tuple[tuple[float, ...], ...]:
    """exp([w] q) for a unit axis w, as nested float tuples."""
    c, s = math.cos(q), math.sin(q)
    wx, wy, wz = w
    o = 1.0 - c
    return ((c + o * wx * wx, o * wx * wy - s * wz, o * wx * wz + s * wy),
            (o * wx * wy + s * wz, c + o * wy * wy, o * wy * wz - s * wx),
            (o * wx * wz - s * wy, o * wy * wz + s * wx, c + o * wz * wz))


def _wrist_and_distance(const: _ArmConstants, T: list[list[float]]) -> tuple:
    """Wrist centre W, n, u, v (Eqs 1-2), D and D^2 of a pose; UnreachableError out of reach."""
    p = const.p_tool_wrist_t
    W = (T[0][0] * p[0] + T[0][1] * p[1] + T[0][2] * p[2] + T[0][3],
         T[1][0] * p[0] + T[1][1] * p[1] + T[1][2] * p[2] + T[1][3],
         T[2][0] * p[0] + T[2][1] * p[1] + T[2][2] * p[2] + T[2][3])
    n, u, v, D = _swivel_axes(const, W)
    lo, hi = const.reach
    if abs(D - 0.5 * (lo + hi)) > 0.5 * (hi - lo) + REACH_TOL:
        raise UnreachableError(D, const.reach)
    S = const.S
    d = (W[0] - S[0], W[1] - S[1], W[2] - S[2])
    return W, n, u, v, D, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]


_ZERO3 = (0.0, 0.0, 0.0)


def _self_motion(const: _ArmConstants, T: list[list[float]]) -> _SelfMotion:
    """Elbow angles and the shoulder / wrist rotation coefficients for one pose (Eqs 1-8, 20).

    M(phi) = n b1^T + (cos u + sin v) b2^T + (cos v - sin u) b3^T maps the zero-pose
    triangle S-E-W onto the one at swivel phi; N(phi) = E4^T M^T R_tool R_tool0^T.
    """
    _W, n, u, v, D, D2 = _wrist_and_distance(const, T)
    frames, q4, radius = _zero_pose_frames(const, D2)
    B = np.array(frames)  # (e, k, j): rows b1, b2, b3
    mu = (-u[0], -u[1], -u[2])
    # columns k of term t: t0 = [n, 0, 0], t1 = [0, u, v], t2 = [0, v, -u]
    Tm = np.array([[n, _ZERO3, _ZERO3], [_ZERO3, u, v], [_ZERO3, v, mu]]).transpose(0, 2, 1)
    X = np.empty((3, 2, 2, 3, 3))
    np.matmul(Tm[:, None], B[None], out=X[:, :, 0])
    R = (T[0][:3], T[1][:3], T[2][:3])
    R0 = const.R_tool0_t
    G = np.array([[_dot(R[i], R0[j]) for j in range(3)] for i in range(3)])
    E4T = np.array([_rot_t(const.w4_t, -x) for x in q4])
    np.matmul(E4T[None] @ np.swapaxes(X[:, :, 0], -1, -2), G, out=X[:, :, 1])
    F = np.einsum("tegmj,gmj->tegm", const.form_l @ X, const.form_r)
    F13 = np.ascontiguousarray(F[..., :13])
    return _SelfMotion(q4=np.array(q4), F=F, F13=F13.reshape(3, 52),
                       F13e=(F13[:, 0].reshape(3, 26), F13[:, 1].reshape(3, 26)),
                       distance=D, radius=radius)


def _breakpoints(const: _ArmConstants, sm: _SelfMotion,
                 elbows: npt.ArrayLike = (True, True)) -> list[FloatArray]:
    """Per elbow branch, the sorted swivel angles where some joint meets a limit or
    two solutions merge, in [-pi, pi)."""
    coeff = sm.F[..., 13:]  # (3, 2, 2, 8)
    gamma = const.eq_k - coeff[0]
    roots, ok = _trig_roots(coeff[1], coeff[2], gamma)
    ok = ok & const.eq_use[None, :, :, None]
    out = []
    for e in range(2):
        if not elbows[e]:
            out.append(np.zeros(0))
            continue
        r = np.sort(roots[e][ok[e]])
        if len(r) > 1:
            r = r[np.append(True, np.diff(r) > 0.0)]
        out.append(r)
    return out


def _decompose(const: _ArmConstants, F: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Both solutions of X = exp([a] t1) exp([b] t2) exp([c] t3) for both groups.

    The middle angle from a^T X c = a^T exp([b] t2) c (Eq. 14 in the form a cos + b sin = c),
    then t1 and t3 by Paden-Kahan subproblem 1 (Eqs 9-12), all from the bilinear forms of X.

    Args:
        F: The forms ``form_l^T X form_r`` of the rotations, shape (..., 2 groups, >= 13).

    Returns:
        (angles (..., 2 groups, 2 signs, 3), exists (..., 2 groups)); sign index 0 is the
        + root t2 = base + delta of the middle joint.
    """
    k = const.dec
    aXc = F[..., 12]
    r = aXc - k["abbc"]
    rho = k["rho"]
    h2 = (rho - r) * (rho + r)
    exists = h2 >= 0.0
    delta = np.arctan2(np.sqrt(np.maximum(h2, 0.0)), r)
    out = np.empty(F.shape[:-1] + (2, 3))  # (..., g, sign, joint)
    t2 = out[..., 1]
    np.multiply(delta[..., None], _PLUS_MINUS, out=t2)
    t2 += k["base"][:, None]
    # w = (cos t2, sin t2, 1 - cos t2): cos of (t2, t2 - pi/2), then 1 - cos
    w = np.empty(t2.shape + (3,))
    np.cos(t2[..., None] - _COS_SIN_SHIFT, out=w[..., :2])
    np.subtract(1.0, w[..., 0], out=w[..., 2])
    shape = F.shape[:-1] + (4, 3)
    dots = w @ np.swapaxes(F[..., :12].reshape(shape), -1, -2)  # (..., g, 2, 4)
    cst = w @ k["trig_consts"]  # (..., g, 2, 2): a . y, c . z
    cst *= aXc[..., None, None]
    np.arctan2(dots[..., 1], dots[..., 0] - cst[..., 0], out=out[..., 0])
    np.arctan2(dots[..., 3], dots[..., 2] - cst[..., 1], out=out[..., 2])
    return out, exists


def _branch_joints(const: _ArmConstants, sm: _SelfMotion,
                   phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Joint angles of all eight branches at swivel angles ``phi`` (K,).

    Returns (q (K, 8, 7), exists (K, 8)) in the order of ``BRANCHES``, each joint wrapped
    into (mid - pi, mid + pi] with mid the centre of its range.
    """
    K = phi.shape[0]
    trig = np.empty((K, 3))
    trig[:, 0] = 1.0
    np.cos(phi[:, None] - _COS_SIN_SHIFT, out=trig[:, 1:])
    F = (trig @ sm.F13).reshape(K, 2, 2, 13)  # forms at phi: F0 + cos F1 + sin F2
    ang, ok = _decompose(const, F)  # (K, e, g, 2, 3), (K, e, g)
    # assemble in the branch order of exo_ctrl.ik.closed_form.BRANCHES: (shoulder, elbow,
    # wrist) signs of gamma in Eq. 14, which are the middle-root signs here times -sigma
    q = np.empty((K, 2, 2, 2, 7))  # (K, shoulder, elbow, wrist, 7)
    sh = ang[:, :, 0][:, :, const.sign_order[0]]  # (K, e, s, 3)
    wr = ang[:, :, 1][:, :, const.sign_order[1]]  # (K, e, w, 3)
    q[..., 0:3] = np.swapaxes(sh, 1, 2)[:, :, :, None, :]
    q[..., 3] = sm.q4[None, None, :, None]
    q[..., 4:7] = wr[:, None, :, :, :]
    x = q - const.mid
    q = const.mid + x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)
    exists = ok[:, None, :, 0, None] & ok[:, None, :, 1, None]  # (K, 1, e, 1)
    return q.reshape(K, 8, 7), np.broadcast_to(exists, (K, 2, 2, 2)).reshape(K, 8)


def _elbow_branch_feasible(const: _ArmConstants, sm: _SelfMotion, phi: FloatArray,
                           e: int) -> npt.NDArray[np.bool_]:
    """Whether each shoulder / wrist solution of elbow ``e`` exists and fits the limits.

    Returns (K, 2 groups, 2 roots) in the root order of :func:`_decompose` (not yet the
    label order): the branch (shoulder root i, wrist root j) is feasible where both are.
    """
    K = phi.shape[0]
    trig = np.empty((K, 3))
    trig[:, 0] = 1.0
    np.cos(phi[:, None] - _COS_SIN_SHIFT, out=trig[:, 1:])
    ang, ok = _decompose(const, (trig @ sm.F13e[e]).reshape(K, 2, 13))  # (K, g, 2, 3)
    x = ang - const.mid_g
    x -= TWO_PI * np.ceil((x - math.pi) * (1.0 / TWO_PI))  # into (-pi, pi] about mid
    inside = ((x >= const.lo_g) & (x <= const.hi_g)).all(axis=-1)
    inside &= ok[:, :, None]
    return inside


def _within(const: _ArmConstants, q: FloatArray) -> FloatArray:
    """Whether each joint angle, wrapped into (mid - pi, mid + pi], is within its limits.

    Values within LIMIT_TOLERANCE (1e-12 rad) outside a limit count as on it, as in
    :func:`~exo_ctrl.ik.closed_form.solve_ik` (which clips them onto the limit).
    """
    return (q >= const.lower - LIMIT_TOLERANCE) & (q <= const.upper + LIMIT_TOLERANCE)


# --- scalar fast path: one branch at one swivel angle, pure math ----------------------


def _dot(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross3(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mv(M: tuple[tuple[float, ...], ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    return (_dot(M[0], v), _dot(M[1], v), _dot(M[2], v))


def _mtv(M: tuple[tuple[float, ...], ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    return (M[0][0] * v[0] + M[1][0] * v[1] + M[2][0] * v[2],
            M[0][1] * v[0] + M[1][1] * v[1] + M[2][1] * v[2],
            M[0][2] * v[0] + M[1][2] * v[1] + M[2][2] * v[2])


def _decompose_scalar(k: tuple, X: tuple[tuple[float, ...], ...],
                      root: int) -> tuple[float, float, float] | None:
    """One solution (root 0: t2 = base + delta) of X = e^[a]t1 e^[b]t2 e^[c]t3, or None.

    ``k`` is a group's ``scalar_groups`` entry (the constants of :func:`_decompose`).
    """
    (a, c, abbc, rho, base, y_c, y_s, y_1, axy_c, axy_s, axy_1, z_c, z_s, z_1,
     zxc_c, zxc_s, zxc_1, ay_c, ay_s, ay_1, cz_c, cz_s, cz_1) = k
    Xc = _mv(X, c)
    aXc = _dot(a, Xc)
    r = aXc - abbc
    h2 = (rho - r) * (rho + r)
    if h2 < 0.0:
        return None
    delta = math.atan2(math.sqrt(h2), r)
    t2 = base + delta if root == 0 else base - delta
    ct, st = math.cos(t2), math.sin(t2)
    om = 1.0 - ct
    XTa = _mtv(X, a)
    ay = ct * ay_c + st * ay_s + om * ay_1
    cz = ct * cz_c + st * cz_s + om * cz_1
    t1 = math.atan2(ct * _dot(axy_c, Xc) + st * _dot(axy_s, Xc) + om * _dot(axy_1, Xc),
                    ct * _dot(y_c, Xc) + st * _dot(y_s, Xc) + om * _dot(y_1, Xc) - ay * aXc)
    t3 = math.atan2(ct * _dot(zxc_c, XTa) + st * _dot(zxc_s, XTa) + om * _dot(zxc_1, XTa),
                    ct * _dot(z_c, XTa) + st * _dot(z_s, XTa) + om * _dot(z_1, XTa) - cz * aXc)
    return t1, t2, t3


def _branch_at(const: _ArmConstants, T: list[list[float]], phi: float,
               branch: int) -> tuple[list[float], bool] | None:
    """Joint angles of one branch at one swivel angle (pure math), and whether within limits.

    Returns None if the branch does not exist there; raises UnreachableError out of reach.
    """
    R = (T[0][:3], T[1][:3], T[2][:3])
    _W, n, u, v, _D, D2 = _wrist_and_distance(const, T)
    s_lab, e_lab, w_lab = branch >> 2 & 1, branch >> 1 & 1, branch & 1
    frames, q4s, _radius = _zero_pose_frames(const, D2)
    b1, b2, b3 = frames[e_lab]
    q4 = q4s[e_lab]
    cp, sp = math.cos(phi), math.sin(phi)
    m = (cp * u[0] + sp * v[0], cp * u[1] + sp * v[1], cp * u[2] + sp * v[2])
    nm = _cross3(n, m)
    # M = n b1^T + m b2^T + (n x m) b3^T  (Eq. 8: the zero-pose triangle onto the target one)
    M = tuple(tuple(n[i] * b1[j] + m[i] * b2[j] + nm[i] * b3[j] for j in range(3))
              for i in range(3))
    sh = _decompose_scalar(const.scalar_groups[0], M, int(const.sign_order[0][s_lab]))
    if sh is None:
        return None
    # N = E4^T M^T G, G = R R_tool0^T
    Rot4 = _rot_t(const.w4_t, q4)
    R0 = const.R_tool0_t
    G = tuple(tuple(_dot(R[i], R0[j]) for j in range(3)) for i in range(3))
    ME4 = tuple(tuple(M[i][0] * Rot4[0][j] + M[i][1] * Rot4[1][j] + M[i][2] * Rot4[2][j]
                      for j in range(3)) for i in range(3))
    N = tuple(tuple(ME4[0][i] * G[0][j] + ME4[1][i] * G[1][j] + ME4[2][i] * G[2][j]
                    for j in range(3)) for i in range(3))
    wr = _decompose_scalar(const.scalar_groups[1], N, int(const.sign_order[1][w_lab]))
    if wr is None:
        return None
    q = [sh[0], sh[1], sh[2], q4, wr[0], wr[1], wr[2]]
    inside = True
    tol = LIMIT_TOLERANCE
    for j in range(7):
        mid = const.mid_t[j]
        x = q[j] - mid
        x = mid + x - TWO_PI * math.ceil((x - math.pi) / TWO_PI)
        q[j] = x
        if x < const.lower_t[j] - tol or x > const.upper_t[j] + tol:
            inside = False
    return q, inside


# --- the result -----------------------------------------------------------------


#: A closed arc of swivel angles (start, end) [rad]: start in [-pi, pi], start <= end <=
#: start + 2 pi; it holds phi iff (phi - start) mod 2 pi <= end - start.
Arc = tuple[float, float]
FULL_CIRCLE: Arc = (-math.pi, math.pi)


def _wrap(phi: float) -> float:
    """phi wrapped into (-pi, pi]."""
    x = math.remainder(phi, TWO_PI)
    return math.pi if x == -math.pi else x


def arcs_contain(arcs: tuple[Arc, ...], swivel: float) -> bool:
    """Whether the swivel angle ``swivel`` [rad] lies in one of the closed ``arcs``."""
    return any((swivel - a) % TWO_PI <= b - a for a, b in arcs)


def clamp_to_arcs(arcs: tuple[Arc, ...], swivel: float) -> float | None:
    """The point of ``arcs`` nearest to ``swivel`` (angle-wrapped distance) [rad].

    The per-cycle fast path once the arcs of a pose are known: pure Python, about
    0.5 us per arc. Returns ``swivel`` unchanged when it is inside an arc, else the
    nearer end of the nearest arc, wrapped into (-pi, pi]; None when ``arcs`` is empty.
    """
    best = None
    best_d = math.inf
    for start, end in arcs:
        if (swivel - start) % TWO_PI <= end - start:
            return swivel
        d0 = abs(math.remainder(swivel - start, TWO_PI))
        d1 = abs(math.remainder(swivel - end, TWO_PI))
        if d0 < best_d:
            best, best_d = start, d0
        if d1 < best_d:
            best, best_d = end, d1
    return None if best is None else _wrap(best)


def _check_branch(branch: str) -> str:
    if not isinstance(branch, str) or branch not in BRANCHES:
        raise InvalidInputError(f"unknown IK branch {branch!r}; the branches are "
                                f"{', '.join(repr(b) for b in BRANCHES)}", name="branch",
                                value=branch)
    return branch


@dataclass(frozen=True)
class SwivelIntervals:
    """The feasible swivel arcs of every IK branch for one tool pose.

    Attributes:
        intervals: Per branch label (all eight of :data:`~exo_ctrl.ik.closed_form.BRANCHES`,
            in that order), the sorted disjoint closed :data:`Arc` s of swivel angles [rad]
            (Eq. 6) where the branch exists and all seven joints are within their limits;
            ``()`` when there are none, ``((-pi, pi),)`` for the whole circle. An arc
            through +-pi is one arc with ``end > pi``.
        natural: The arm's natural branch (:func:`~exo_ctrl.ik.closed_form.natural_branch`).
        q4: Elbow angle of the elbow+ and elbow- branches [rad] (Eq. 20), (2,).
        distance: Shoulder-wrist distance of the pose [m].
        radius: Elbow circle radius of the pose [m] (Eq. 5); ~0 when fully stretched, where
            the swivel angle turns the straight arm about the shoulder-wrist line (the
            IK's convention) without moving the elbow.
    """

    intervals: Mapping[str, tuple[Arc, ...]]
    natural: str
    q4: tuple[float, float]
    distance: float
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", MappingProxyType(dict(self.intervals)))

    @property
    def feasible_branches(self) -> tuple[str, ...]:
        """Labels of the branches with at least one feasible swivel angle."""
        return tuple(k for k, v in self.intervals.items() if v)

    def contains(self, swivel: float, branch: str) -> bool:
        """Whether ``swivel`` [rad] is feasible on ``branch``.

        Raises:
            InvalidInputError: Unknown branch label.
        """
        return arcs_contain(self.intervals[_check_branch(branch)],
                            _validate.angle(swivel, "swivel"))

    def measure(self, branch: str) -> float:
        """Total length [rad] of the feasible arcs of ``branch``.

        Raises:
            InvalidInputError: Unknown branch label.
        """
        return float(sum(e - s for s, e in self.intervals[_check_branch(branch)]))

    def default_branch(self, swivel: float) -> str | None:
        """The branch :meth:`clamp` uses when none is given (None if no branch is feasible).

        The natural branch if it has a feasible swivel angle, else the feasible branch
        whose nearest feasible swivel is closest to ``swivel`` (first in ``BRANCHES`` order
        on ties), as :func:`~exo_ctrl.ik.closed_form.solve_ik` falls back from the
        natural branch to the available one nearest to it.

        Raises:
            InvalidInputError: ``swivel`` is not a finite real angle [rad].
        """
        swivel = _validate.angle(swivel, "swivel")
        if self.intervals[self.natural]:
            return self.natural
        best, best_d = None, math.inf
        for label, arcs in self.intervals.items():
            x = clamp_to_arcs(arcs, swivel)
            if x is not None and abs(math.remainder(x - swivel, TWO_PI)) < best_d:
                best, best_d = label, abs(math.remainder(x - swivel, TWO_PI))
        return best

    def clamp(self, swivel: float, branch: str | None = None) -> float:
        """The feasible swivel angle of ``branch`` nearest to ``swivel`` (angle-wrapped) [rad].

        The per-cycle fast path once the intervals of a pose are known: pure Python,
        about 1 us.

        Args:
            swivel: Desired swivel angle [rad].
            branch: Branch label; None: :meth:`default_branch`.

        Returns:
            ``swivel`` itself when it is feasible, else the nearest arc end in (-pi, pi].

        Raises:
            InvalidInputError: Unknown branch label.
            NoFeasibleSolution: No swivel angle is feasible on ``branch`` (on any branch
                when ``branch`` is None); ``violations`` maps the branch(es) to [].
        """
        phi = _validate.angle(swivel, "swivel")
        label = self.default_branch(phi) if branch is None else _check_branch(branch)
        out = None if label is None else clamp_to_arcs(self.intervals[label], phi)
        if out is None:
            raise NoFeasibleSolution(
                {b: [] for b in ((label,) if label else BRANCHES)},
                _no_swivel_message(label, self.feasible_branches))
        return out


def _no_swivel_message(branch: str | None, feasible: tuple[str, ...]) -> str:
    which = f"IK branch {branch!r} has" if branch else "no IK branch has"
    return (f"{which} no swivel angle within the joint limits for this pose (branches with "
            f"feasible swivel angles: {', '.join(feasible) or 'none'})")


def _arcs_from_cells(cuts: list[float], feasible: list[bool]) -> tuple[Arc, ...]:
    """Merge the feasible cells of a circle cut at sorted ``cuts`` into arcs.

    Cell i runs from cuts[i] to cuts[i + 1] (the last one to cuts[0] + 2 pi); with no cuts
    the single cell is the whole circle.
    """
    m = len(cuts)
    if all(feasible):
        return (FULL_CIRCLE,)
    if m == 0:
        return ()
    arcs: list[Arc] = []
    # start after an infeasible cell so that no arc is split at the seam
    i0 = feasible.index(False) + 1
    i = 0
    while i < m:
        if feasible[(i0 + i) % m]:
            j = i
            while j + 1 < m and feasible[(i0 + j + 1) % m]:
                j += 1
            start = cuts[(i0 + i) % m]
            end = cuts[(i0 + j + 1) % m]
            if end < start:
                end += TWO_PI
            arcs.append((start, end))
            i = j + 1
        else:
            i += 1
    arcs.sort()
    return tuple(arcs)


def _q4_within(const: _ArmConstants, sm: _SelfMotion) -> npt.NDArray[np.bool_]:
    x = sm.q4 - const.mid[3]
    q4 = const.mid[3] + x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)
    return (q4 >= const.lower[3] - LIMIT_TOLERANCE) & (q4 <= const.upper[3] + LIMIT_TOLERANCE)


def _intervals(arm: Arm, const: _ArmConstants, sm: _SelfMotion) -> SwivelIntervals:
    q4_ok = _q4_within(const, sm)
    intervals: dict[str, tuple[Arc, ...]] = dict.fromkeys(BRANCHES, ())
    if q4_ok.any():
        cuts_per_elbow = _breakpoints(const, sm, q4_ok)
        for e in (0, 1):
            if not q4_ok[e]:
                continue  # the elbow angle is out of its limits for every swivel
            cuts = cuts_per_elbow[e]
            # one midpoint per cell between consecutive cuts (the circle if there are none)
            if len(cuts) == 0:
                mids = np.zeros(1)
            else:
                mids = 0.5 * (cuts + np.append(cuts[1:], cuts[0] + TWO_PI))
            ok = _elbow_branch_feasible(const, sm, mids, e)
            feas = (ok[:, 0, :, None] & ok[:, 1, None, :]).reshape(len(mids), 4).T.tolist()
            cut_list = cuts.tolist()
            so_s, so_w = const.sign_order
            for s_lab in (0, 1):
                for w_lab in (0, 1):
                    cells = feas[2 * int(so_s[s_lab]) + int(so_w[w_lab])]
                    intervals[BRANCHES[4 * s_lab + 2 * e + w_lab]] = _arcs_from_cells(cut_list,
                                                                                      cells)
    return SwivelIntervals(intervals=intervals, natural=natural_branch(arm),
                           q4=(float(sm.q4[0]), float(sm.q4[1])), distance=sm.distance,
                           radius=sm.radius)


def feasible_swivel_intervals(arm: Arm, T_world_tool: npt.ArrayLike) -> SwivelIntervals:
    """The swivel angles of each IK branch that keep every joint within its limits.

    Analytic (Shimizu et al. 2008 style, on the decomposition of Eqs 7-23): the ends are
    closed-form roots of alpha cos(phi) + beta sin(phi) = gamma for each joint limit and
    each merge of two solutions (see the module docstring), so they are exact to
    rounding. About 0.25 ms per pose, ~450 Pinocchio FK calls (see
    scripts/benchmarks/bench_feasible.py).

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).

    Returns:
        :class:`SwivelIntervals`: for each of the eight branches, the closed feasible arcs
        (empty where the branch never exists or never fits the limits).

    Raises:
        InvalidInputError: ``T_world_tool`` is not a finite (4, 4) rigid transform.
        UnreachableError: The wrist centre is out of the arm's reach (carries the distance
            and the reach interval), as for :func:`~exo_ctrl.ik.closed_form.solve_ik`.
    """
    const = _constants(arm)
    sm = _self_motion(const, _validate.pose(T_world_tool, "T_world_tool", reach=arm.reach))
    return _intervals(arm, const, sm)


def _violations(arm: Arm, const: _ArmConstants, q: FloatArray,
                ok: bool) -> list[tuple[str, float, float, float, float]]:
    """(joint, value, lower, upper, excess) of one branch's q (7,); [] if it does not exist."""
    if not ok:
        return []
    out = []
    for j in range(7):
        x, lo, hi = float(q[j]), float(const.lower[j]), float(const.upper[j])
        if x < lo or x > hi:
            out.append((arm.joint_names[j], x, lo, hi, lo - x if x < lo else x - hi))
    return out


def branch_of(arm: Arm, q: npt.ArrayLike) -> str:
    """The IK branch label (:data:`~exo_ctrl.ik.closed_form.BRANCHES`) of a configuration.

    Computed from q alone, by the IK's definitions: shoulder sign = sign of gamma in Eq. 14
    for subproblem 2 of joints 1-2 on Pe0, i.e. of (exp([w2] q2) p_sh) . (w1 x w2) with p_sh
    the unit vector along w3 towards the elbow; elbow+ when sin(alpha) <= 0 for the wrist
    angle alpha = q4 + alpha0 about the elbow axis; wrist sign = sign of
    (exp([w6] q6) w7) . (w5 x w6). A zero gamma (two solutions merged) counts as +.

    Args:
        arm: The arm.
        q: Joint positions [rad], shape (7,).

    Raises:
        InvalidInputError: ``q`` is not a finite vector of shape (7,).
    """
    qa = _validate.as_float_array(q, "q")
    if qa.shape != (7,):
        raise InvalidInputError(f"q must have shape (7,), got {qa.shape}", name="q", value=q)
    _validate.check_finite(qa, "q", _validate.MAX_ANGLE, "rad")
    return BRANCHES[_branch_index(_constants(arm), qa.tolist())]


def _branch_index(const: _ArmConstants, q: list[float]) -> int:
    (p_s, s_s, o_s), (p_w, s_w, o_w) = const.label_consts
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c6, s6 = math.cos(q[5]), math.sin(q[5])
    g_s = c2 * p_s + s2 * s_s + (1.0 - c2) * o_s
    g_w = c6 * p_w + s6 * s_w + (1.0 - c6) * o_w
    elbow_minus = math.sin(q[3] + const.alpha0) > 0.0
    return 4 * (g_s < 0.0) + 2 * elbow_minus + (g_w < 0.0)


def clamp_swivel(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
                 branch: str | None = None, q_ref: npt.ArrayLike | None = None) -> float:
    """The feasible swivel angle nearest to ``swivel`` (angle-wrapped) on one IK branch.

    Which branch: ``branch`` if given; else with ``q_ref`` the branch ``q_ref`` is on
    (:func:`branch_of`: a tracking controller passes its last command and stays on its
    branch); else :meth:`SwivelIntervals.default_branch` (the natural branch, or the
    feasible branch that needs the smallest swivel change).

    Cost: one pure-math branch evaluation (about 35-50 us, ~100 Pinocchio FK calls) when
    ``swivel`` is feasible, else the full :func:`feasible_swivel_intervals` (about 0.25 ms,
    ~450 FK calls). For several swivels of one pose, compute the intervals once and call
    :meth:`SwivelIntervals.clamp` (about 1 us).

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Desired swivel angle [rad] (Eq. 6).
        branch: Branch label (:data:`~exo_ctrl.ik.closed_form.BRANCHES`), or None.
        q_ref: Configuration [rad], shape (7,), whose branch is used when branch is None.

    Returns:
        ``swivel`` itself when it is feasible, else the nearest end of a feasible arc,
        in (-pi, pi] [rad].

    Raises:
        InvalidInputError: Bad pose, swivel, q_ref or branch label.
        UnreachableError: The wrist centre is out of reach.
        NoFeasibleSolution: No swivel angle puts the branch within the joint limits;
            ``violations`` lists, per branch, the joints violating a limit at ``swivel``
            and by how much ([] where the branch does not exist at ``swivel``).
    """
    phi = _validate.angle(swivel, "swivel")
    const = _constants(arm)
    if branch is not None:
        index = BRANCHES.index(_check_branch(branch))
    elif q_ref is not None:
        qr = _validate.as_float_array(q_ref, "q_ref")
        if qr.shape != (7,):
            raise InvalidInputError(f"q_ref must have shape (7,), got {qr.shape}",
                                    name="q_ref", value=q_ref)
        _validate.check_finite(qr, "q_ref", _validate.MAX_ANGLE, "rad")
        index = _branch_index(const, qr.tolist())
    else:
        index = -1  # the natural branch when it is feasible here, else default_branch
    T = _validate.pose(T_world_tool, "T_world_tool", reach=arm.reach)
    # fast path: the requested swivel is feasible on the branch (pure math, ~15 us)
    first = BRANCHES.index(natural_branch(arm)) if index < 0 else index
    now = _branch_at(const, T, phi, first)
    if now is not None and now[1]:
        return phi
    sm = _self_motion(const, T)
    result = _intervals(arm, const, sm)
    label = result.default_branch(phi) if index < 0 else BRANCHES[index]
    out = None if label is None else clamp_to_arcs(result.intervals[label], phi)
    if out is None:
        labels = (label,) if label is not None else BRANCHES
        q, ok = _branch_joints(const, sm, np.array([phi]))
        raise NoFeasibleSolution(
            {b: _violations(arm, const, q[0, BRANCHES.index(b)], bool(ok[0, BRANCHES.index(b)]))
             for b in labels}, _no_swivel_message(label, result.feasible_branches))
    return out


def _branch_index_batch(const: _ArmConstants, q: FloatArray) -> npt.NDArray[np.int64]:
    """:func:`branch_of` as label indices for configurations q (N, 7)."""
    (p_s, s_s, o_s), (p_w, s_w, o_w) = const.label_consts
    c2, c6 = np.cos(q[:, 1]), np.cos(q[:, 5])
    g_s = c2 * p_s + np.sin(q[:, 1]) * s_s + (1.0 - c2) * o_s
    g_w = c6 * p_w + np.sin(q[:, 5]) * s_w + (1.0 - c6) * o_w
    elbow_minus = np.sin(q[:, 3] + const.alpha0) > 0.0
    return (4 * (g_s < 0.0) + 2 * elbow_minus + (g_w < 0.0)).astype(np.int64)


def clamp_swivel_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                       branch: str | None = None, q_ref: npt.ArrayLike | None = None
                       ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """:func:`clamp_swivel` for many poses, e.g. along a recorded trajectory.

    Rows whose requested swivel is already feasible are settled by one vectorised IK
    call (:func:`~exo_ctrl.ik.closed_form.solve_ik_branches_batch`, about 1-2 us a row);
    only the others compute their intervals (about 0.25 ms a row).

    Args:
        arm: The arm.
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4).
        swivel: Desired swivel angles [rad], scalar or shape (N,).
        branch: One branch label for every row, or None.
        q_ref: Configurations [rad], shape (7,) or (N, 7), whose branches are used when
            branch is None (:func:`branch_of`); None: the natural branch, else as
            :meth:`SwivelIntervals.default_branch`.

    Returns:
        (swivel_out, status): the clamped swivel angles [rad], shape (N,), and an
        :class:`~exo_ctrl.ik.closed_form.IKStatus` per row, shape (N,): OK; UNREACHABLE
        (wrist centre out of reach); LIMITS (no feasible swivel on the row's branch).
        Failed rows keep the requested swivel.

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-rigid poses, unknown branch.
    """
    from exo_ctrl.ik.closed_form import IKStatus, solve_ik_branches_batch

    T, _batched = _validate.ik_poses(T_world_tool, "T_world_tool")
    n = T.shape[0]
    phi = _validate.as_float_array(swivel, "swivel")
    if phi.ndim == 0:
        phi = np.full(n, float(phi))
    if phi.shape != (n,):
        raise InvalidInputError(f"swivel must be a scalar or have shape ({n},), got "
                                f"{phi.shape}", name="swivel", value=swivel)
    _validate.check_finite(phi, "swivel", _validate.MAX_ANGLE, "rad")
    const = _constants(arm)
    natural = BRANCHES.index(natural_branch(arm))
    if branch is not None:
        idx = np.full(n, BRANCHES.index(_check_branch(branch)), dtype=np.int64)
    elif q_ref is not None:
        qr, _b = _validate.joint_vectors(q_ref, 7, "q_ref")
        if qr.shape[0] not in (1, n):
            raise InvalidInputError(f"q_ref must have shape (7,) or ({n}, 7), got {qr.shape}",
                                    name="q_ref", value=q_ref)
        idx = _branch_index_batch(const, np.broadcast_to(qr, (n, 7)))
    else:
        idx = np.full(n, natural, dtype=np.int64)
    W = np.einsum("nij,j->ni", T[:, :3, :3], const.p_tool_wrist) + T[:, :3, 3]
    D = np.linalg.norm(W - np.asarray(const.S), axis=1)
    lo, hi = const.reach
    reach_ok = np.abs(D - 0.5 * (lo + hi)) <= 0.5 * (hi - lo) + REACH_TOL
    q, valid = solve_ik_branches_batch(arm, T, phi)
    rows = np.arange(n)
    qb = q[rows, idx]
    inside = valid[rows, idx] & np.all((qb >= const.lower - LIMIT_TOLERANCE)
                                       & (qb <= const.upper + LIMIT_TOLERANCE), axis=1)
    out = phi.copy()
    status = np.where(reach_ok, int(IKStatus.OK), int(IKStatus.UNREACHABLE)).astype(np.int64)
    for i in np.flatnonzero(reach_ok & ~inside):
        sm = _self_motion(const, T[i].tolist())
        result = _intervals(arm, const, sm)
        if branch is None and q_ref is None:
            label = result.default_branch(float(phi[i]))
        else:
            label = BRANCHES[int(idx[i])]
        x = None if label is None else clamp_to_arcs(result.intervals[label], float(phi[i]))
        if x is None:
            status[i] = IKStatus.LIMITS
        else:
            out[i] = x
    return out, status


def branch_configurations(arm: Arm, T_world_tool: npt.ArrayLike,
                          swivel: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Every IK branch at many swivel angles of one tool pose, ignoring the joint limits.

    The evaluator behind the intervals (vectorised over the swivel angles): the same
    solutions as :func:`~exo_ctrl.ik.closed_form.solve_ik_branches_batch` away from the
    singular sets, computed from the affine-in-(cos, sin) rotations of the module
    docstring.

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Swivel angles [rad] (Eq. 6), shape (K,) or ().

    Returns:
        (q, exists): joint angles [rad], shape (K, 8, 7), in the order of ``BRANCHES`` and
        wrapped into (mid - pi, mid + pi] per joint; whether each branch exists, (K, 8).

    Raises:
        InvalidInputError: Bad pose or swivel values.
        UnreachableError: The wrist centre is out of reach.
    """
    T = _validate.pose(T_world_tool, "T_world_tool", reach=arm.reach)
    phi = _validate.as_float_array(swivel, "swivel").reshape(-1)
    _validate.check_finite(phi, "swivel")
    const = _constants(arm)
    sm = _self_motion(const, T)
    return _branch_joints(const, sm, phi)
