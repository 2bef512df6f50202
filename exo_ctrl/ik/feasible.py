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
where the two shoulder (wrist) solutions merge and stop existing. Between two
consecutive roots no branch changes feasibility, so one evaluation at each
sub-interval's midpoint classifies it: the interval ends are the analytic roots,
exact to rounding (about 1e-15 rad, 1e-8 rad only where a joint touches a
limit tangentially and the crossing itself is ill-conditioned).

Conventions:
- Swivel angles as in :mod:`exo_ctrl.swivel` (Eq. 6; phi = 0 lowest elbow).
- A feasible set of one branch is a tuple of closed arcs ``(start, end)`` with
  ``start`` in [-pi, pi] and ``start <= end <= start + 2 pi``: the arc runs from
  ``start`` up to ``end``. An arc through +-pi is reported once, with ``end > pi``
  (e.g. ``(3.0, 3.5)`` holds 3.1 and -3.0); ``phi`` is in it iff
  ``(phi - start) mod 2 pi <= end - start``. The whole circle is ``(-pi, pi)``.
  Arcs are sorted by ``start`` and disjoint.
- Joint angles are points on the circle: a joint is within limits when some
  2 pi representative lies in [lower, upper]; passing +-pi is not a crossing.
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
from exo_ctrl.ik.closed_form import BRANCHES, natural_branch

FloatArray = npt.NDArray[np.float64]

TWO_PI = 2.0 * math.pi
#: Distance tolerance [m] beyond the reach interval still treated as the boundary (as the IK).
REACH_TOL = 1e-12



# --- small geometry helpers ----------------------------------------------------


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
    roots = np.stack([base + delta, base - delta], axis=-1)
    roots = np.remainder(roots + math.pi, TWO_PI) - math.pi
    return roots, np.stack([ok, ok], axis=-1)


# --- per-arm constants --------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _ArmConstants:
    """What the interval computation needs from an Arm, precomputed once per arm.

    The two joint groups g = 0 (shoulder: axes a, b, c = w1, w2, w3) and g = 1 (wrist:
    w5, w6, w7) are stacked on a leading axis of length 2.
    """

    S: tuple[float, float, float]  # shoulder centre
    down: tuple[float, float, float]
    w4: FloatArray  # elbow axis (3,)
    y: FloatArray  # unit E0 -> S (3,), normal to w4
    z: FloatArray  # w4 x y
    U: float  # |E - S| [m]
    h: float  # offset of W from E along w4 [m]
    r_w: float  # distance of W from the elbow axis [m]
    alpha0: float  # angle of W0 - E0 about w4 from y [rad]
    D2_min: float  # squared reach interval [m^2]
    D2_max: float
    R_tool0: FloatArray  # (3, 3)
    p_tool_wrist: FloatArray  # wrist centre in the tool frame (3,)
    A: FloatArray  # (2, 3) first axis of each group
    C: FloatArray  # (2, 3) last axis
    dec: dict[str, FloatArray]  # constants of the vectorised decomposition, see _decompose
    form_l: FloatArray  # (2 groups, 21, 3) left vectors of the per-pose bilinear forms
    form_r: FloatArray  # (2, 21, 3) right vectors
    eq_l: FloatArray  # (2 groups, 8, 3) left vectors of the crossing equations
    eq_y: FloatArray  # (2, 8, 3) right vectors
    eq_k: FloatArray  # (2, 8) right-hand sides
    eq_use: npt.NDArray[np.bool_]  # (2, 8): limited joint (span < 2 pi) or merge equation
    lower: FloatArray
    upper: FloatArray
    span: FloatArray  # upper - lower
    limited: npt.NDArray[np.bool_]  # span < 2 pi
    mid: FloatArray  # centre of each joint's range (0 where unlimited)
    sign_order: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]  # label order of the roots
    reach: tuple[float, float]


_CONSTANTS: weakref.WeakKeyDictionary[Arm, _ArmConstants] = weakref.WeakKeyDictionary()


def _constants(arm: Arm) -> _ArmConstants:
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
    mid = np.where(limited, 0.5 * (lower + upper), 0.0)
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
    const = _ArmConstants(
        form_l=np.ascontiguousarray(form_l), form_r=np.ascontiguousarray(form_r),
        S=(float(S[0]), float(S[1]), float(S[2])),
        down=tuple(float(x) for x in arm.down),  # type: ignore[arg-type]
        w4=w4, y=y, z=z, U=U, h=h, r_w=r_w, alpha0=alpha0,
        D2_min=(U - r_w) ** 2 + h * h, D2_max=(U + r_w) ** 2 + h * h,
        R_tool0=R_tool0, p_tool_wrist=p_tool_wrist,
        A=A, C=C, dec=dec, eq_l=eq_l, eq_y=eq_y, eq_k=eq_k,
        eq_use=eq_use, lower=lower, upper=upper, span=span, limited=limited, mid=mid,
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
        X: (3 terms, 2 elbow, 2 groups, 3, 3): shoulder M and wrist N as X0 + c X1 + s X2.
        F: (3 terms, 2 elbow, 2 groups, 21): the bilinear forms ``form_l^T X form_r`` of the
            decomposition and of the crossing equations, likewise affine in (cos, sin).
        distance: Shoulder-wrist distance D [m].
        radius: Elbow circle radius [m].
    """

    q4: FloatArray
    X: FloatArray
    F: FloatArray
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


def _self_motion(const: _ArmConstants, T_world_tool: FloatArray) -> _SelfMotion:
    """Elbow angles and the shoulder / wrist rotation coefficients for one pose (Eqs 1-8, 20)."""
    R = T_world_tool[:3, :3]
    Wa = R @ const.p_tool_wrist + T_world_tool[:3, 3]
    n, u, v, D = _swivel_axes(const, (float(Wa[0]), float(Wa[1]), float(Wa[2])))
    lo, hi = const.reach
    if abs(D - 0.5 * (lo + hi)) > 0.5 * (hi - lo) + REACH_TOL:
        raise UnreachableError(D, const.reach)
    # elbow (Eq. 20 for any elbow axis): in the frame (y, z, w4) at E0, with y towards S,
    # W - E = h w4 + r_w (cos(al) y + sin(al) z) and D^2 = U^2 + r_w^2 + h^2 - 2 U r_w cos(al);
    # elbow+ has sin(al) <= 0 (the labels of exo_ctrl.ik.closed_form), q4 = al - al0.
    U, r_w, h = const.U, const.r_w, const.h
    D2 = D * D
    two_ur = 2.0 * U * r_w
    cal = min(max((U * U + r_w * r_w + h * h - D2) / two_ur, -1.0), 1.0)
    sal_abs = min(math.sqrt(max(D2 - const.D2_min, 0.0) * max(const.D2_max - D2, 0.0)) / two_ur,
                  1.0)
    esign = np.array([1.0, -1.0])
    sal = -esign * sal_abs  # (2,)
    q4 = np.remainder(np.arctan2(sal, cal) - const.alpha0 + math.pi, TWO_PI) - math.pi
    # zero-pose triangle after q4 (shoulder joints at 0): frame b1 along S->W, b2 towards the
    # elbow, b3 = b1 x b2 = -(e0 x w0) / |e0 x w0|, written without cancellation
    y, z, w4 = const.y, const.z, const.w4
    w0 = (r_w * cal - U) * y + h * w4 + r_w * sal[:, None] * z  # (2, 3)
    nw0 = np.sqrt(np.einsum("ei,ei->e", w0, w0))
    b1 = w0 / nw0[:, None]
    k_raw = (U * h) * z - (U * r_w) * sal[:, None] * w4  # e0 x w0
    nk = np.sqrt(np.einsum("ei,ei->e", k_raw, k_raw))
    radius = float(nk.max() / nw0.min())
    stretched = nk <= 1e-12 * U * max(r_w, abs(h))
    # fully stretched: the elbow circle has radius 0 and the triangle's normal is taken as
    # the limit of the regular case, the elbow axis (as exo_ctrl.ik.closed_form does), so
    # the swivel still turns the straight arm about the shoulder-wrist line continuously.
    b3 = np.where(stretched[:, None], -esign[:, None] * w4,
                  -k_raw / np.where(stretched, 1.0, nk)[:, None])
    b2 = np.stack([b3[:, 1] * b1[:, 2] - b3[:, 2] * b1[:, 1],
                   b3[:, 2] * b1[:, 0] - b3[:, 0] * b1[:, 2],
                   b3[:, 0] * b1[:, 1] - b3[:, 1] * b1[:, 0]], axis=1)
    E4 = _rodrigues(w4, q4)  # (2, 3, 3)
    nn = np.array([n, u, v])  # rows n, u, v
    # M(phi) = n b1^T + (cos u + sin v) b2^T + (cos v - sin u) b3^T
    coef = np.array([[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
                     [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                     [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]])  # (t, b-row, nuv)
    Bm = np.stack([b1, b2, b3], axis=1)  # (e, 3 frame vectors, 3)
    Ms = np.einsum("tkr,ri,ekj->teij", coef, nn, Bm)  # (3, 2, 3, 3)
    G = R @ const.R_tool0.T
    Ns = np.einsum("eki,tejk,jl->teil", E4, Ms, G)  # E4^T M^T G
    X = np.stack([Ms, Ns], axis=2)  # (3, 2, 2, 3, 3)
    F = np.einsum("gmi,tegij,gmj->tegm", const.form_l, X, const.form_r)
    return _SelfMotion(q4=q4, X=X, F=F, distance=D, radius=radius)


def _breakpoints(const: _ArmConstants, sm: _SelfMotion) -> list[FloatArray]:
    """Per elbow branch, the sorted swivel angles where some joint meets a limit or
    two solutions merge, in [-pi, pi)."""
    coeff = sm.F[..., 13:]  # (3, 2, 2, 8)
    gamma = const.eq_k - coeff[0]
    roots, ok = _trig_roots(coeff[1], coeff[2], gamma)
    ok &= const.eq_use[None, :, :, None]
    out = []
    for e in range(2):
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
    t2 = np.stack([k["base"] + delta, k["base"] - delta], axis=-1)  # (..., g, 2)
    ct = np.cos(t2)
    w = np.stack([ct, np.sin(t2), 1.0 - ct], axis=-1)  # (..., g, 2, 3)
    shape = F.shape[:-1] + (4, 3)
    dots = w @ np.swapaxes(F[..., :12].reshape(shape), -1, -2)  # (..., g, 2, 4)
    cst = w @ k["trig_consts"]  # (..., g, 2, 2): a . y, c . z
    aXc2 = aXc[..., None]
    t1 = np.arctan2(dots[..., 1], dots[..., 0] - cst[..., 0] * aXc2)
    t3 = np.arctan2(dots[..., 3], dots[..., 2] - cst[..., 1] * aXc2)
    return np.stack([t1, t2, t3], axis=-1), exists


def _branch_joints(const: _ArmConstants, sm: _SelfMotion,
                   phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Joint angles of all eight branches at swivel angles ``phi`` (K,).

    Returns (q (K, 8, 7), exists (K, 8)) in the order of ``BRANCHES``, each joint wrapped
    into (mid - pi, mid + pi] with mid the centre of its range.
    """
    K = phi.shape[0]
    c = np.cos(phi)[:, None, None, None]
    s = np.sin(phi)[:, None, None, None]
    F = sm.F[0, ..., :13] + c * sm.F[1, ..., :13] + s * sm.F[2, ..., :13]  # (K, 2e, 2g, 13)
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


def _within(const: _ArmConstants, q: FloatArray) -> FloatArray:
    """Whether each joint angle, wrapped into (mid - pi, mid + pi], is within its limits."""
    return (q >= const.lower) & (q <= const.upper)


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
    if branch not in BRANCHES:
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
        return arcs_contain(self.intervals[_check_branch(branch)], float(swivel))

    def measure(self, branch: str) -> float:
        """Total length [rad] of the feasible arcs of ``branch``."""
        return float(sum(e - s for s, e in self.intervals[_check_branch(branch)]))

    def default_branch(self, swivel: float) -> str | None:
        """The branch :meth:`clamp` uses when none is given (None if no branch is feasible).

        The natural branch if it has a feasible swivel angle, else the feasible branch
        whose nearest feasible swivel is closest to ``swivel`` (first in ``BRANCHES`` order
        on ties), as :func:`~exo_ctrl.ik.closed_form.solve_ik` falls back from the
        natural branch to the available one nearest to it.
        """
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
        a few microseconds.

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
        phi = float(swivel)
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


def _pose(T_world_tool: npt.ArrayLike) -> FloatArray:
    T = _validate.as_float_array(T_world_tool, "T_world_tool")
    if T.shape != (4, 4):
        raise InvalidInputError(f"T_world_tool must be one pose of shape (4, 4), got {T.shape}",
                                name="T_world_tool", value=T_world_tool)
    return _validate.poses(T, "T_world_tool")[0][0]


def _arcs_from_cells(cuts: FloatArray, feasible: npt.NDArray[np.bool_]) -> tuple[Arc, ...]:
    """Merge the feasible cells of a circle cut at sorted ``cuts`` into arcs.

    Cell i runs from cuts[i] to cuts[i + 1] (the last one to cuts[0] + 2 pi).
    """
    m = len(cuts)
    if feasible.all():
        return (FULL_CIRCLE,)
    if m == 0:
        return ()
    arcs: list[Arc] = []
    # start after an infeasible cell so that no arc is split at the seam
    i0 = int(np.argmin(feasible)) + 1
    i = 0
    while i < m:
        if feasible[(i0 + i) % m]:
            j = i
            while j + 1 < m and feasible[(i0 + j + 1) % m]:
                j += 1
            start = float(cuts[(i0 + i) % m])
            end = float(cuts[(i0 + j + 1) % m])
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
    return (q4 >= const.lower[3]) & (q4 <= const.upper[3])


def _intervals(arm: Arm, const: _ArmConstants, sm: _SelfMotion) -> SwivelIntervals:
    cuts_per_elbow = _breakpoints(const, sm)
    q4_ok = _q4_within(const, sm)
    # one midpoint per cell between consecutive cuts (the circle itself if there are none)
    mids = []
    for cuts in cuts_per_elbow:
        if len(cuts) == 0:
            mids.append(np.zeros(1))
        else:
            mids.append(0.5 * (cuts + np.append(cuts[1:], cuts[0] + TWO_PI)))
    n0 = len(mids[0])
    q, ok = _branch_joints(const, sm, np.concatenate(mids))
    feas = ok & _within(const, q).all(axis=-1)  # (cells of both elbows, 8)
    intervals: dict[str, tuple[Arc, ...]] = {}
    for i, label in enumerate(BRANCHES):
        e = (i >> 1) & 1
        if not q4_ok[e]:
            intervals[label] = ()
            continue
        cells = feas[:n0, i] if e == 0 else feas[n0:, i]
        intervals[label] = _arcs_from_cells(cuts_per_elbow[e], cells)
    return SwivelIntervals(intervals=intervals, natural=natural_branch(arm),
                           q4=(float(sm.q4[0]), float(sm.q4[1])), distance=sm.distance,
                           radius=sm.radius)


def feasible_swivel_intervals(arm: Arm, T_world_tool: npt.ArrayLike) -> SwivelIntervals:
    """The swivel angles of each IK branch that keep every joint within its limits.

    Analytic (Shimizu et al. 2008 style, on the decomposition of Eqs 7-23): the ends are
    closed-form roots of alpha cos(phi) + beta sin(phi) = gamma for each joint limit and
    each merge of two solutions (see the module docstring), so they are exact to
    rounding. About 0.3 ms per pose (see scripts/benchmarks/bench_feasible.py).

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
    sm = _self_motion(const, _pose(T_world_tool))
    return _intervals(arm, const, sm)


def _scalar(x: object, name: str) -> float:
    arr = _validate.as_float_array(x, name)
    if arr.shape != ():
        raise InvalidInputError(f"{name} must be a scalar angle [rad], got shape {arr.shape}",
                                name=name, value=x)
    _validate.check_finite(arr, name)
    return float(arr)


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


def clamp_swivel(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
                 branch: str | None = None, q_ref: npt.ArrayLike | None = None) -> float:
    """The feasible swivel angle nearest to ``swivel`` (angle-wrapped) on one IK branch.

    Which branch: ``branch`` if given; else with ``q_ref`` the branch whose solution at
    ``swivel`` is nearest to ``q_ref`` (angle-wrapped joint distance, limits ignored: the
    branch a tracking controller is on); else :meth:`SwivelIntervals.default_branch` (the
    natural branch, or the feasible branch that needs the smallest swivel change).

    Cost: one branch evaluation (about 0.1 ms) when ``swivel`` is feasible, else the
    full :func:`feasible_swivel_intervals` (about 0.3 ms). For several swivel angles of one
    pose, compute the intervals once and call :meth:`SwivelIntervals.clamp` (a few us).

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Desired swivel angle [rad] (Eq. 6).
        branch: Branch label (:data:`~exo_ctrl.ik.closed_form.BRANCHES`), or None.
        q_ref: Reference configuration [rad], shape (7,); used only when branch is None.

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
    phi = _scalar(swivel, "swivel")
    if branch is not None:
        _check_branch(branch)
    qr = None
    if q_ref is not None:
        qr = _validate.as_float_array(q_ref, "q_ref")
        if qr.shape != (7,):
            raise InvalidInputError(f"q_ref must have shape (7,), got {qr.shape}",
                                    name="q_ref", value=q_ref)
        _validate.check_finite(qr, "q_ref")
    const = _constants(arm)
    sm = _self_motion(const, _pose(T_world_tool))
    q, ok = _branch_joints(const, sm, np.array([phi]))
    q, ok = q[0], ok[0]
    if branch is None and qr is not None and ok.any():
        x = q - qr
        x = x - TWO_PI * np.ceil((x - math.pi) / TWO_PI)
        branch = BRANCHES[int(np.argmin(np.where(ok, np.einsum("bi,bi->b", x, x), np.inf)))]
    feasible_now = ok & _within(const, q).all(axis=-1)
    if branch is not None and feasible_now[BRANCHES.index(branch)]:
        return phi
    result = _intervals(arm, const, sm)
    label = result.default_branch(phi) if branch is None else branch
    out = None if label is None else clamp_to_arcs(result.intervals[label], phi)
    if out is None:
        labels = (label,) if label is not None else BRANCHES
        raise NoFeasibleSolution(
            {b: _violations(arm, const, q[BRANCHES.index(b)], bool(ok[BRANCHES.index(b)]))
             for b in labels}, _no_swivel_message(label, result.feasible_branches))
    return out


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
    T = _pose(T_world_tool)
    phi = _validate.as_float_array(swivel, "swivel").reshape(-1)
    _validate.check_finite(phi, "swivel")
    const = _constants(arm)
    sm = _self_motion(const, T)
    return _branch_joints(const, sm, phi)
