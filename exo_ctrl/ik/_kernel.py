"""The compiled closed-form IK: every branch of one pose, the joint-limit checks and the pick.

One source for the scalar call (:func:`solve_one`, the control cycle) and the
batch calls (:func:`solve_batch`, :func:`branches_batch`: a ``prange`` loop over
poses that runs the same :func:`branches` on every core). The arm's constants
are one numpy record (:data:`ARM_DTYPE`, built by :func:`pack`), a named
structure with one field per quantity.

Subproblems 1 and 2 (Eqs 9-19) are specialised to the fixed points of the arm
(Pe0 on axis 3, P7 on axis 7) and written as bilinear forms in its fixed vectors:
with the target frame F = [n m kt] and the zero-side frame F0 = [n0 m0 k0],
R123 = F F0^T, so X . (R123 Y) = sum_f (f . X)(f0 . Y) needs only dot products, and
likewise for R567 = R4^T F0 F^T R_T R_st^T; F0 and R4 are written in the elbow basis
(y, z, w4), where R4 is a plane rotation. Eq. 17 is |d x w_i|^2 / |w_i x w_j|^2 -
beta^2, which keeps full precision next to the singular sets. The generic,
independently tested subproblems are :mod:`exo_ctrl.ik.subproblems`; at the singular
sets (theta1 or theta5 undetermined) this kernel calls their subproblem 1.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exo_ctrl import geometry
from exo_ctrl._jit import jit, jit_parallel, prange
from exo_ctrl.exceptions import ModelError
from exo_ctrl.ik.status import IKFlag, IKStatus
from exo_ctrl.ik.subproblems import sp1_kernel

FloatArray = npt.NDArray[np.float64]

ROOT_TOL = 1e-12  # as subproblems.ROOT_TOLERANCE
AXIS_TOL2 = 1e-24  # as subproblems.ON_AXIS_TOLERANCE ** 2
REACH_TOL = 1e-12  # [m] wrist-centre distance beyond the reach still solved (clamped)
LIMIT_TOL = 1e-12  # [rad] joint values this close outside a limit are clipped onto it
POSE_TOL = 1e-6  # rotation orthonormality and last-row tolerance of a pose

# status codes of solve_one / solve_batch: IKStatus, and two of solve_one's own
OK = int(IKStatus.OK)
UNREACHABLE = int(IKStatus.UNREACHABLE)
LIMITS = int(IKStatus.LIMITS)
ORIENTATION = 3  # solve_one only: in reach but no branch exists
BAD_POSE = -1  # not a finite rigid transform (the caller raises the precise error)
BAD_REF = -2  # q_ref not finite
# solution flags (compile-time constants)
STRETCHED = int(IKFlag.STRETCHED)
ELBOW_FOLD = int(IKFlag.ELBOW_FOLD)
SHOULDER_SINGULAR = int(IKFlag.SHOULDER_SINGULAR)
SHOULDER_FOLD = int(IKFlag.SHOULDER_FOLD)
WRIST_SINGULAR = int(IKFlag.WRIST_SINGULAR)
WRIST_FOLD = int(IKFlag.WRIST_FOLD)
AXIS_ALONG_DOWN = int(IKFlag.AXIS_ALONG_DOWN)

_V3 = ("f8", 3)
#: The per-arm constants of the kernels, one named field per quantity (see :func:`pack`).
ARM_DTYPE = np.dtype([
    ("S", _V3), ("a", _V3), ("b", _V3), ("p_tool_wrist", _V3),
    ("U", "f8"), ("h", "f8"), ("r_w", "f8"), ("cos_alpha0", "f8"), ("sin_alpha0", "f8"),
    ("alpha0", "f8"), ("D2_min", "f8"), ("D2_max", "f8"), ("reach_min", "f8"),
    ("reach_max", "f8"),
    ("lower", ("f8", 7)), ("upper", ("f8", 7)), ("mid", ("f8", 7)),
    ("w", ("f8", (7, 3))), ("p_sh", _V3), ("y", _V3), ("z", _V3),
    # shoulder subproblem 2 (axes w1, w2, point p_sh): w1.w2, |w1 x w2|^2, w2.p, and the
    # constants of theta2 (K1, K2, K3, K5), w3.w2
    ("w12", "f8"), ("cn12", "f8"), ("w2p", "f8"), ("K1", "f8"), ("K2", "f8"), ("K3", "f8"),
    ("K5", "f8"), ("w32", "f8"),
    # wrist subproblem 2 (axes w5, w6, point w7), the same set
    ("w56", "f8"), ("cn56", "f8"), ("w6p", "f8"), ("L1", "f8"), ("L2", "f8"), ("L3", "f8"),
    ("L5", "f8"), ("w76", "f8"),
    # shoulder X-set in the world: w1, w2, w1 x w2, w1 x (w1 x w2)
    ("Xs", ("f8", (4, 3))),
    # shoulder Y-set in the elbow basis (y, z, w4): p_sh, w2 x w3, w2, w3
    ("Ys", ("f8", (4, 3))),
    # wrist X-set in the elbow basis: w5, w6, w5 x w6, w5 x (w5 x w6)
    ("Xw", ("f8", (4, 3))),
    # wrist Y-set R_st^T (w7, w6 x w7, w6)
    ("Yw", ("f8", (3, 3))),
    ("shared", "b1"),  # Pe0 along y: both elbows share the shoulder subproblem 2
    ("natural", "i8"),  # branch of the mid-range configuration
    ("stretch_tol", "f8"),  # 1e-12 U max(r_w, |h|)
], align=True)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.cross(a, b)


def pack(c: object, natural: int = 0) -> np.ndarray:
    """The record of :data:`ARM_DTYPE` (shape (1,)) for an ``IKConstants``.

    Raises:
        ModelError: Two axes of a subproblem are parallel, or a subproblem point lies on
            its axis (the arm is not a usable S-R-S chain).
    """
    w = np.asarray(c.w, dtype=np.float64)  # type: ignore[attr-defined]
    w1, w2, w3, w4, w5, w6, w7 = w
    p = np.asarray(c.p_sh, dtype=np.float64)  # type: ignore[attr-defined]
    for name, v in (("axes 1 and 2", _cross(w1, w2)), ("axes 5 and 6", _cross(w5, w6)),
                    ("axis 2 and the elbow", _cross(w2, p)), ("axes 6 and 7", _cross(w6, w7)),
                    ("axes 2 and 3", _cross(w2, w3))):
        if float(v @ v) < 1e-12:
            raise ModelError(f"closed-form IK: {name} are parallel; the arm is not a usable "
                             "S-R-S chain")
    y = np.asarray(c.y, dtype=np.float64)  # type: ignore[attr-defined]
    z = np.asarray(c.z, dtype=np.float64)  # type: ignore[attr-defined]
    R_st = np.asarray(c.R_st, dtype=np.float64)  # type: ignore[attr-defined]
    basis = np.array([y, z, w4])

    def local(v: FloatArray) -> FloatArray:
        return basis @ v

    cr12, cr56 = _cross(w1, w2), _cross(w5, w6)
    w2xp, w6x7 = _cross(w2, p), _cross(w6, w7)
    k = np.zeros(1, dtype=ARM_DTYPE)
    r = k[0]
    r["S"], r["a"], r["b"] = c.S, c.a, c.b  # type: ignore[attr-defined]
    r["p_tool_wrist"] = c.p_tool_wrist  # type: ignore[attr-defined]
    for name in ("U", "h", "r_w", "cos_alpha0", "sin_alpha0", "alpha0", "D2_min", "D2_max"):
        r[name] = float(getattr(c, name))
    r["reach_min"], r["reach_max"] = c.reach  # type: ignore[attr-defined]
    r["lower"], r["upper"], r["mid"] = c.lower, c.upper, c.mid  # type: ignore[attr-defined]
    r["w"], r["p_sh"], r["y"], r["z"] = w, p, y, z
    r["w12"], r["cn12"], r["w2p"] = w1 @ w2, cr12 @ cr12, w2 @ p
    r["K1"], r["K2"], r["K3"], r["K5"] = w1 @ w2xp, cr12 @ w2xp, p @ w1, p @ cr12
    r["w32"] = w3 @ w2
    r["w56"], r["cn56"], r["w6p"] = w5 @ w6, cr56 @ cr56, w6 @ w7
    r["L1"], r["L2"], r["L3"], r["L5"] = w5 @ w6x7, cr56 @ w6x7, w7 @ w5, w7 @ cr56
    r["w76"] = w7 @ w6
    r["Xs"] = np.array([w1, w2, cr12, _cross(w1, cr12)])
    r["Ys"] = np.array([local(v) for v in (p, _cross(w2, w3), w2, w3)])
    r["Xw"] = np.array([local(v) for v in (w5, w6, cr56, _cross(w5, cr56))])
    r["Yw"] = np.array([R_st.T @ v for v in (w7, w6x7, w6)])
    ys = r["Ys"][0]
    r["shared"] = abs(ys[1]) < 1e-14 and abs(ys[2]) < 1e-14
    r["natural"] = natural
    r["stretch_tol"] = 1e-12 * r["U"] * max(r["r_w"], abs(r["h"]))
    k.setflags(write=False)
    return k


# --- pose check -----------------------------------------------------------------------


@jit
def pose_ok(T: FloatArray) -> bool:
    """Whether T (4, 4) is finite, has an orthonormal rotation with det > 0 and 0 0 0 1.

    Every comparison is written so that a NaN or an infinity fails it (a non-finite
    rotation entry makes its column's norm non-finite), as ``exo_ctrl._validate.poses``.
    """
    tol = POSE_TOL
    inf = math.inf
    return bool(geometry.rotation_columns_ok(T[0, 0], T[1, 0], T[2, 0], T[0, 1], T[1, 1],
                                             T[2, 1], T[0, 2], T[1, 2], T[2, 2], tol)
                and -inf < T[0, 3] < inf and -inf < T[1, 3] < inf and -inf < T[2, 3] < inf
                and abs(T[3, 0]) <= tol and abs(T[3, 1]) <= tol and abs(T[3, 2]) <= tol
                and abs(T[3, 3] - 1.0) <= tol)


@jit
def poses_ok(T: FloatArray) -> bool:
    """:func:`pose_ok` for every pose of T (N, 4, 4)."""
    ok = True
    for i in range(T.shape[0]):
        ok = ok and pose_ok(T[i])
    return ok


# --- every branch of one pose -----------------------------------------------------------


@jit
def _v(a: FloatArray) -> tuple[float, float, float]:
    return (a[0], a[1], a[2])


@jit
def _on_axis(w: FloatArray, d: tuple[float, float, float]) -> bool:
    """Whether d lies on the axis w (|w x d| <= ON_AXIS_TOLERANCE |d|)."""
    cx = w[1] * d[2] - w[2] * d[1]
    cy = w[2] * d[0] - w[0] * d[2]
    cz = w[0] * d[1] - w[1] * d[0]
    return cx * cx + cy * cy + cz * cz <= AXIS_TOL2 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


@jit
def _frame_dot(T: FloatArray, Y: FloatArray, i: int, n0: float, n1: float, n2: float,
               m0: float, m1: float, m2: float, k0: float, k1: float, k2: float) -> tuple:
    """F^T R_T Y[i] for the target frame F = [n m kt] (3 floats)."""
    rx = T[0, 0] * Y[i, 0] + T[0, 1] * Y[i, 1] + T[0, 2] * Y[i, 2]
    ry = T[1, 0] * Y[i, 0] + T[1, 1] * Y[i, 1] + T[1, 2] * Y[i, 2]
    rz = T[2, 0] * Y[i, 0] + T[2, 1] * Y[i, 1] + T[2, 2] * Y[i, 2]
    return n0 * rx + n1 * ry + n2 * rz, m0 * rx + m1 * ry + m2 * rz, k0 * rx + k1 * ry + k2 * rz


@jit
def _atan2_cs(y: float, x: float) -> tuple[float, float, float]:
    """(atan2(y, x), its cosine, its sine), the last two without trigonometric calls."""
    r = math.sqrt(x * x + y * y)
    if r == 0.0:
        return 0.0, 1.0, 0.0
    return geometry.atan2(y, x), x / r, y / r


@jit
def _theta_j_fixed(k: np.void, i: int, theta_i: float, d: tuple[float, float, float]) -> float:
    """Subproblem 2 with theta_i fixed (target d on axis i): theta_j by subproblem 1.

    Rotating the target back by -theta_i about w_i gives the point that the inner axis
    w_j must carry p (p_sh for the shoulder, w7 for the wrist) onto.
    """
    wi = k.w[i]
    p = _v(k.p_sh) if i == 0 else _v(k.w[6])
    ct, st = math.cos(theta_i), -math.sin(theta_i)
    kk = (1.0 - ct) * (wi[0] * d[0] + wi[1] * d[1] + wi[2] * d[2])
    cb = (ct * d[0] + st * (wi[1] * d[2] - wi[2] * d[1]) + kk * wi[0],
          ct * d[1] + st * (wi[2] * d[0] - wi[0] * d[2]) + kk * wi[1],
          ct * d[2] + st * (wi[0] * d[1] - wi[1] * d[0]) + kk * wi[2])
    theta, _deg = sp1_kernel(_v(k.w[i + 1]), p, cb, 0.0)
    return theta


@jit
def branches(k: np.void, T: FloatArray, phi: float, q_def: FloatArray, e_lo: int, e_hi: int,
             q: FloatArray, valid: FloatArray, flags: FloatArray, pts: FloatArray) -> tuple:
    """Every branch of one pose at one swivel angle (Eqs 7-23), written into the outputs.

    Args:
        k: The arm record (one element of an array of :data:`ARM_DTYPE`).
        T: Validated tool pose (4, 4).
        phi: Swivel angle [rad].
        q_def: Values for undetermined joints (7,).
        e_lo, e_hi: The elbow branches to compute, range(e_lo, e_hi) of (0 = +, 1 = -).
        q: Output (8, 7): branch index 4 shoulder + 2 elbow + wrist, each joint wrapped
            into (mid - pi, mid + pi].
        valid: Output (8,) bool: the branch exists.
        flags: Output (8,) int: IKFlag bits.
        pts: Output (2, 3): the wrist centre W and the elbow centre Pe(phi).

    Returns:
        (D, in_reach): the shoulder-wrist distance [m] and whether it is within reach.
    """
    S = k.S
    a = k.a
    U, h, r_w = k.U, k.h, k.r_w
    mid = k.mid
    w12, cn12, w2p = k.w12, k.cn12, k.w2p
    K1, K2, K5 = k.K1, k.K2, k.K5
    w56, cn56, w6p = k.w56, k.cn56, k.w6p
    L1, L2, L5 = k.L1, k.L2, k.L5
    # x of subproblem 1 from the parts normal to the axis (no cancellation near singular)
    K3w = k.K3 - w12 * w2p
    L3w = k.L3 - w56 * w6p
    t = k.p_tool_wrist
    T00, T01, T02, T03 = T[0, 0], T[0, 1], T[0, 2], T[0, 3]
    T10, T11, T12, T13 = T[1, 0], T[1, 1], T[1, 2], T[1, 3]
    T20, T21, T22, T23 = T[2, 0], T[2, 1], T[2, 2], T[2, 3]
    # wrist centre W = R_T p_tool_wrist + p_T
    Wx = T00 * t[0] + T01 * t[1] + T02 * t[2] + T03
    Wy = T10 * t[0] + T11 * t[1] + T12 * t[2] + T13
    Wz = T20 * t[0] + T21 * t[1] + T22 * t[2] + T23
    # target frame (Eqs 1-2, 6): the swivel frame of exo_ctrl.geometry
    n, u, v, D, _an, _bn, sw_flags = geometry.swivel_frame(_v(S), (Wx, Wy, Wz), _v(a))
    n0_, n1_, n2_ = n
    D2 = (Wx - S[0]) ** 2 + (Wy - S[1]) ** 2 + (Wz - S[2]) ** 2
    rmin, rmax = k.reach_min, k.reach_max
    in_reach = abs(D - 0.5 * (rmin + rmax)) <= 0.5 * (rmax - rmin) + REACH_TOL
    two_ur = 2.0 * U * r_w
    cal = min(max((U * U + r_w * r_w + h * h - D2) / two_ur, -1.0), 1.0)
    sal_abs = min(math.sqrt(max(D2 - k.D2_min, 0.0) * max(k.D2_max - D2, 0.0)) / two_ur, 1.0)
    base_flags = ELBOW_FOLD if sal_abs <= 1e-12 else 0
    if sw_flags & geometry.AXIS_ALONG_DOWN:
        base_flags |= AXIS_ALONG_DOWN
    cp, sp = math.cos(phi), math.sin(phi)
    m0_, m1_, m2_ = cp * u[0] + sp * v[0], cp * u[1] + sp * v[1], cp * u[2] + sp * v[2]
    k0_, k1_, k2_ = m1_ * n2_ - m2_ * n1_, m2_ * n0_ - m0_ * n2_, m0_ * n1_ - m1_ * n0_
    cosO = (U * U + D2 - (r_w * r_w + h * h)) / (2.0 * U * max(D, 1e-300))
    cosO = min(max(cosO, -1.0), 1.0)
    sinO = math.sqrt(1.0 - cosO * cosO)
    pts[0, 0], pts[0, 1], pts[0, 2] = Wx, Wy, Wz
    pts[1, 0] = S[0] + U * (cosO * n0_ + sinO * m0_)
    pts[1, 1] = S[1] + U * (cosO * n1_ + sinO * m1_)
    pts[1, 2] = S[2] + U * (cosO * n2_ + sinO * m2_)
    # per pose: target frame against the shoulder X-set (w1, w2, cr12, V2)
    X = k.Xs
    nw1 = n0_ * X[0, 0] + n1_ * X[0, 1] + n2_ * X[0, 2]
    mw1 = m0_ * X[0, 0] + m1_ * X[0, 1] + m2_ * X[0, 2]
    kw1 = k0_ * X[0, 0] + k1_ * X[0, 1] + k2_ * X[0, 2]
    nw2 = n0_ * X[1, 0] + n1_ * X[1, 1] + n2_ * X[1, 2]
    mw2 = m0_ * X[1, 0] + m1_ * X[1, 1] + m2_ * X[1, 2]
    kw2 = k0_ * X[1, 0] + k1_ * X[1, 1] + k2_ * X[1, 2]
    ncr = n0_ * X[2, 0] + n1_ * X[2, 1] + n2_ * X[2, 2]
    mcr = m0_ * X[2, 0] + m1_ * X[2, 1] + m2_ * X[2, 2]
    kcr = k0_ * X[2, 0] + k1_ * X[2, 1] + k2_ * X[2, 2]
    nV = n0_ * X[3, 0] + n1_ * X[3, 1] + n2_ * X[3, 2]
    mV = m0_ * X[3, 0] + m1_ * X[3, 1] + m2_ * X[3, 2]
    kV = k0_ * X[3, 0] + k1_ * X[3, 1] + k2_ * X[3, 2]
    # per pose: G Y = F^T R_T (R_st^T Y) for the wrist Y-set (w7, w6 x w7, w6)
    Y = k.Yw
    g70, g71, g72 = _frame_dot(T, Y, 0, n0_, n1_, n2_, m0_, m1_, m2_, k0_, k1_, k2_)
    g670, g671, g672 = _frame_dot(T, Y, 1, n0_, n1_, n2_, m0_, m1_, m2_, k0_, k1_, k2_)
    g60, g61, g62 = _frame_dot(T, Y, 2, n0_, n1_, n2_, m0_, m1_, m2_, k0_, k1_, k2_)
    Ys = k.Ys
    pa, pb, pc = Ys[0, 0], Ys[0, 1], Ys[0, 2]
    Xw = k.Xw
    rU = r_w * cal - U
    sh_ok = True
    fl_sh = 0
    # shoulder solutions (th1, th2, cos th1, sin th1) of the two signs, shared by both
    # elbows if k.shared
    t1p = t2p = t1m = t2m = 0.0
    c1p = c1m = 1.0
    s1p = s1m = 0.0
    for e in range(e_lo, e_hi):
        es = 1.0 if e == 0 else -1.0
        sal = -es * sal_abs
        fl = base_flags
        # zero-side frame F0 in the elbow basis (y, z, w4)
        nb = r_w * sal
        D0 = math.sqrt(rU * rU + nb * nb + h * h)
        na, nb, nc = rU / D0, nb / D0, h / D0
        kb, kc = U * h, -U * r_w * sal
        nk = math.sqrt(kb * kb + kc * kc)
        if nk <= k.stretch_tol:
            kb, kc = 0.0, es
            fl |= STRETCHED
        else:
            kb, kc = kb / nk, kc / nk
        ma, mb, mc = nb * kc - nc * kb, -na * kc, na * kb
        th4 = geometry.atan2(sal, cal) - k.alpha0
        ct4 = cal * k.cos_alpha0 + sal * k.sin_alpha0
        st4 = sal * k.cos_alpha0 - cal * k.sin_alpha0
        # ---- shoulder: X . R123 Y = (n.X)(n0.Y) + (m.X)(m0.Y) + (kt.X)(k0.Y)
        qa, qb, qc = Ys[1, 0], Ys[1, 1], Ys[1, 2]
        ra, rb, rc = Ys[2, 0], Ys[2, 1], Ys[2, 2]
        sa, sb, sc = Ys[3, 0], Ys[3, 1], Ys[3, 2]
        n23, m23, k23 = na * qa + nb * qb + nc * qc, ma * qa + mb * qb + mc * qc, kb * qb + kc * qc
        n2y, m2y, k2y = na * ra + nb * rb + nc * rc, ma * ra + mb * rb + mc * rc, kb * rb + kc * rc
        n3y, m3y, k3y = na * sa + nb * sb + nc * sc, ma * sa + mb * sb + mc * sc, kb * sb + kc * sc
        if e == e_lo or not k.shared:
            # subproblem 2 of joints 1-2; with Pe0 on axis 3 its target is the elbow
            # direction, the same for both elbow branches (then solved once)
            np_ = na * pa + nb * pb + nc * pc
            mp_ = ma * pa + mb * pb + mc * pc
            kp_ = kb * pb + kc * pc
            w1d = nw1 * np_ + mw1 * mp_ + kw1 * kp_
            w2d = nw2 * np_ + mw2 * mp_ + kw2 * kp_
            dc = ncr * np_ + mcr * mp_ + kcr * kp_
            dV = nV * np_ + mV * mp_ + kV * kp_
            al = (w1d - w12 * w2p) / cn12
            be = (w2p - w12 * w1d) / cn12
            # Eq. 17 as |d x w1|^2 / |w1 x w2|^2 - beta^2: no cancellation near singular sets
            g2 = (dc * dc + dV * dV) / (cn12 * cn12) - be * be
            fl_sh = 0
            if g2 > ROOT_TOL:
                sh_ok = True
                ga = math.sqrt(g2)
            else:
                sh_ok = g2 >= -ROOT_TOL
                ga = 0.0
                if sh_ok:
                    fl_sh = SHOULDER_FOLD
            sing = False
            d = (0.0, 0.0, 0.0)
            # d = R123 p on axis 1 needs |w1 . d| = |d| = 1: test exactly only near there
            if abs(w1d) > 1.0 - 1e-6:
                d = (np_ * n0_ + mp_ * m0_ + kp_ * k0_, np_ * n1_ + mp_ * m1_ + kp_ * k1_,
                     np_ * n2_ + mp_ * m2_ + kp_ * k2_)
                sing = _on_axis(k.w[0], d)
            if sing:
                fl_sh |= SHOULDER_SINGULAR
                t1p = t1m = q_def[0]
                t2p = t2m = _theta_j_fixed(k, 0, q_def[0], d)
                c1p = c1m = math.cos(t1p)
                s1p = s1m = math.sin(t1p)
            else:
                t2p = geometry.atan2(al * K1 + ga * K2, al * K3w + ga * K5)
                t2m = geometry.atan2(al * K1 - ga * K2, al * K3w - ga * K5)
                bx = be * (w2d - w12 * w1d)
                t1p, c1p, s1p = _atan2_cs(be * dc + ga * dV, bx + ga * dc)
                t1m, c1m, s1m = _atan2_cs(be * dc - ga * dV, bx - ga * dc)
        fl |= fl_sh
        # theta3 needs (w2, cr12, w1) . R123 Y for Y = w2 x w3, w2, w3
        a230 = nw2 * n23 + mw2 * m23 + kw2 * k23
        a231 = ncr * n23 + mcr * m23 + kcr * k23
        a232 = nw1 * n23 + mw1 * m23 + kw1 * k23
        a20 = nw2 * n2y + mw2 * m2y + kw2 * k2y
        a21 = ncr * n2y + mcr * m2y + kcr * k2y
        a22 = nw1 * n2y + mw1 * m2y + kw1 * k2y
        a30 = nw2 * n3y + mw2 * m3y + kw2 * k3y
        a31 = ncr * n3y + mcr * m3y + kcr * k3y
        a32 = nw1 * n3y + mw1 * m3y + kw1 * k3y
        w32 = k.w32
        th4 = geometry.wrap_about(th4, mid[3])
        for s in range(2):
            th1 = t1p if s == 0 else t1m
            th2 = t2p if s == 0 else t2m
            c1 = c1p if s == 0 else c1m
            s1 = s1p if s == 0 else s1m
            u1_ = (1.0 - c1) * w12
            th3 = geometry.atan2(c1 * a230 + s1 * a231 + u1_ * a232,
                             (c1 * a20 + s1 * a21 + u1_ * a22)
                             - (c1 * a30 + s1 * a31 + u1_ * a32) * w32)
            th1 = geometry.wrap_about(th1, mid[0])
            th2 = geometry.wrap_about(th2, mid[1])
            th3 = geometry.wrap_about(th3, mid[2])
            for wi in range(2):
                row = 4 * s + 2 * e + wi
                q[row, 0], q[row, 1], q[row, 2], q[row, 3] = th1, th2, th3, th4
        # ---- wrist: X . R567 Y = sum_i ((R4^T f0_i) . X) (G Y)_i, in the elbow basis
        rna, rnb = na * ct4 + nb * st4, nb * ct4 - na * st4
        rma, rmb = ma * ct4 + mb * st4, mb * ct4 - ma * st4
        rka, rkb = kb * st4, kb * ct4
        n5 = rna * Xw[0, 0] + rnb * Xw[0, 1] + nc * Xw[0, 2]
        m5 = rma * Xw[0, 0] + rmb * Xw[0, 1] + mc * Xw[0, 2]
        k5 = rka * Xw[0, 0] + rkb * Xw[0, 1] + kc * Xw[0, 2]
        n6 = rna * Xw[1, 0] + rnb * Xw[1, 1] + nc * Xw[1, 2]
        m6 = rma * Xw[1, 0] + rmb * Xw[1, 1] + mc * Xw[1, 2]
        k6 = rka * Xw[1, 0] + rkb * Xw[1, 1] + kc * Xw[1, 2]
        ncw = rna * Xw[2, 0] + rnb * Xw[2, 1] + nc * Xw[2, 2]
        mcw = rma * Xw[2, 0] + rmb * Xw[2, 1] + mc * Xw[2, 2]
        kcw = rka * Xw[2, 0] + rkb * Xw[2, 1] + kc * Xw[2, 2]
        nvw = rna * Xw[3, 0] + rnb * Xw[3, 1] + nc * Xw[3, 2]
        mvw = rma * Xw[3, 0] + rmb * Xw[3, 1] + mc * Xw[3, 2]
        kvw = rka * Xw[3, 0] + rkb * Xw[3, 1] + kc * Xw[3, 2]
        w5d = n5 * g70 + m5 * g71 + k5 * g72
        w6d = n6 * g70 + m6 * g71 + k6 * g72
        dcw = ncw * g70 + mcw * g71 + kcw * g72
        dVw = nvw * g70 + mvw * g71 + kvw * g72
        al = (w5d - w56 * w6p) / cn56
        be = (w6p - w56 * w5d) / cn56
        g2 = (dcw * dcw + dVw * dVw) / (cn56 * cn56) - be * be
        if g2 > ROOT_TOL:
            wr_ok = True
            ga = math.sqrt(g2)
        else:
            wr_ok = g2 >= -ROOT_TOL
            ga = 0.0
            if wr_ok:
                fl |= WRIST_FOLD
        wr_sing = False
        dw = (0.0, 0.0, 0.0)
        if abs(w5d) > 1.0 - 1e-6:
            # d_w = R567 w7 = R4^T F0 (G w7) in the world, from the elbow-basis F0
            la = na * g70 + ma * g71
            lb = nb * g70 + mb * g71 + kb * g72
            lc = nc * g70 + mc * g71 + kc * g72
            ra_, rb_ = la * ct4 + lb * st4, lb * ct4 - la * st4
            yv, zv, w4 = k.y, k.z, k.w[3]
            dw = (ra_ * yv[0] + rb_ * zv[0] + lc * w4[0], ra_ * yv[1] + rb_ * zv[1] + lc * w4[1],
                  ra_ * yv[2] + rb_ * zv[2] + lc * w4[2])
            wr_sing = _on_axis(k.w[4], dw)
        if wr_sing:
            fl |= WRIST_SINGULAR
        # theta7 needs (w6, cr56, w5) . R567 Y for Y = w6 x w7, w6, w7
        b670 = n6 * g670 + m6 * g671 + k6 * g672
        b671 = ncw * g670 + mcw * g671 + kcw * g672
        b672 = n5 * g670 + m5 * g671 + k5 * g672
        b60 = n6 * g60 + m6 * g61 + k6 * g62
        b61 = ncw * g60 + mcw * g61 + kcw * g62
        b62 = n5 * g60 + m5 * g61 + k5 * g62
        w76 = k.w76
        for wi in range(2):
            gs = ga if wi == 0 else -ga
            if wr_sing:
                th5 = q_def[4]
                th6 = _theta_j_fixed(k, 4, th5, dw)
                c5, s5 = math.cos(th5), math.sin(th5)
            else:
                th6 = geometry.atan2(al * L1 + gs * L2, al * L3w + gs * L5)
                th5, c5, s5 = _atan2_cs(be * dcw + gs * dVw, be * (w6d - w56 * w5d) + gs * dcw)
            u5_ = (1.0 - c5) * w56
            th7 = geometry.atan2(c5 * b670 + s5 * b671 + u5_ * b672,
                             (c5 * b60 + s5 * b61 + u5_ * b62)
                             - (c5 * w6d + s5 * dcw + u5_ * w5d) * w76)
            th5 = geometry.wrap_about(th5, mid[4])
            th6 = geometry.wrap_about(th6, mid[5])
            th7 = geometry.wrap_about(th7, mid[6])
            for s in range(2):
                row = 4 * s + 2 * e + wi
                q[row, 4], q[row, 5], q[row, 6] = th5, th6, th7
        ok = in_reach and sh_ok and wr_ok
        for s in range(2):
            for wi in range(2):
                row = 4 * s + 2 * e + wi
                valid[row] = ok
                flags[row] = fl
    return D, in_reach


# --- limits and the pick ------------------------------------------------------------------


@jit
def _duplicate(i: int, f: int) -> bool:
    """Whether branch i coincides with a lower-index branch (its fold partner).

    At a fold (gamma = 0 in Eq. 14, or the elbow at the edge of the reach) the two
    signs give the same joint values; a stretched arm's elbow branches differ (the
    arm turned by pi about its own line) and are both kept.
    """
    if i & 2 and f & ELBOW_FOLD and not f & STRETCHED:
        return True
    if i & 4 and f & SHOULDER_FOLD:
        return True
    return bool(i & 1 and f & WRIST_FOLD)


@jit
def _wrapped_sq(q: FloatArray, i: int, ref: FloatArray) -> float:
    s = 0.0
    for j in range(7):
        d = geometry.wrap(q[i, j] - ref[j])
        s += d * d
    return s


@jit
def select(k: np.void, q: FloatArray, valid: FloatArray, flags: FloatArray, q_ref: FloatArray,
           has_ref: bool, respect_limits: bool, near_out: FloatArray) -> tuple[int, int, int]:
    """Limit checks, clipping and the pick among the branches of :func:`branches`.

    A branch is kept when it exists and is not the fold partner of a lower-index one;
    ``near_out[i]`` whether it is within the limits to LIMIT_TOL (such rows are clipped
    onto the limits in ``q``). Candidates: the kept rows (within the limits if
    ``respect_limits``); the pick is the candidate nearest to ``q_ref`` (angle-wrapped
    squared distance, first on ties), or without it the natural branch if a candidate,
    else the candidate nearest to the natural branch's values.

    Returns:
        (best, keep_mask, near_mask): the picked branch index (-1 if no candidate), and
        bit masks (bit i for branch i) of the kept and the within-limits branches.
    """
    lo, hi = k.lower, k.upper
    keep = 0
    near = 0
    for i in range(8):
        near_out[i] = False
        if not valid[i] or (flags[i] != 0 and _duplicate(i, flags[i])):
            continue
        keep |= 1 << i
        inside = True
        strict = True
        for j in range(7):
            x = q[i, j]
            if x < lo[j] or x > hi[j]:
                strict = False
                if x < lo[j] - LIMIT_TOL or x > hi[j] + LIMIT_TOL:
                    inside = False
        if inside:
            near |= 1 << i
            near_out[i] = True
            if not strict:
                for j in range(7):
                    q[i, j] = min(max(q[i, j], lo[j]), hi[j])
    cand = near if respect_limits else keep
    if cand == 0:
        return -1, keep, near
    nat = k.natural
    if not has_ref and cand & (1 << nat):
        return nat, keep, near
    if cand & (cand - 1) == 0:  # a single candidate
        for i in range(8):
            if cand & (1 << i):
                return i, keep, near
    ref = q_ref if has_ref else q[nat].copy()
    best = -1
    best_d = math.inf
    for i in range(8):
        if cand & (1 << i):
            d = _wrapped_sq(q, i, ref)
            if d < best_d:
                best, best_d = i, d
    return best, keep, near


#: Layout of :func:`solve_one`'s output buffer (float64): q (8 x 7), flags (8), W, Pe, D.
OUT_Q, OUT_FLAGS, OUT_PTS, OUT_D, OUT_SIZE = 0, 56, 64, 70, 71


@jit
def solve_one(karr: np.ndarray, T: FloatArray, phi: float, q_ref: FloatArray, opts: int,
              out: FloatArray) -> int:
    """Every branch of one pose, the limit checks and the pick (the control-cycle call).

    Args:
        karr: The arm record, an array of :data:`ARM_DTYPE` of shape (1,).
        T: Tool pose (4, 4), checked here (BAD_POSE if not rigid and finite).
        phi: Swivel angle [rad].
        q_ref: Reference configuration (7,) (values for undetermined joints either way).
        opts: Bit 0: q_ref is a reference for the pick; bit 1: respect the joint limits.
        out: Output buffer of OUT_SIZE floats (layout OUT_*): q of every branch (8, 7) after
            clipping, the IKFlag bits per branch, W, Pe and the distance D.

    Returns:
        status | best << 4 | keep_mask << 8 | near_mask << 16, with status OK, UNREACHABLE,
        ORIENTATION (no branch exists), LIMITS (none within the limits while respecting
        them), BAD_POSE or BAD_REF (then negative), and the other fields as
        :func:`select` (best = 15 when there is no pick).
    """
    k = karr[0]
    q = out[OUT_Q:OUT_FLAGS].reshape((8, 7))
    pts = out[OUT_PTS:OUT_D].reshape((2, 3))
    valid = np.empty(8, dtype=np.bool_)
    flags = np.empty(8, dtype=np.int64)
    near = np.empty(8, dtype=np.bool_)
    if not pose_ok(T):
        return BAD_POSE
    for j in range(7):
        if not -math.inf < q_ref[j] < math.inf:
            return BAD_REF
    D, in_reach = branches(k, T, phi, q_ref, 0, 2, q, valid, flags, pts)
    out[OUT_D] = D
    for i in range(8):
        out[OUT_FLAGS + i] = flags[i]
    if not in_reach:
        return UNREACHABLE | 15 << 4
    best, keep, nmask = select(k, q, valid, flags, q_ref, opts & 1 != 0, opts & 2 != 0, near)
    if keep == 0:
        status = ORIENTATION
    elif best < 0:
        status = LIMITS
    else:
        status = OK
    return status | (best & 15) << 4 | keep << 8 | nmask << 16


#: Poses per block of the parallel loops (the scratch arrays are made once per block).
BLOCK = 256


@jit_parallel
def solve_batch(karr: np.ndarray, T: FloatArray, phi: FloatArray, q_ref: FloatArray,
                opts: int, out: FloatArray, status: FloatArray) -> None:
    """What :func:`solve_one` does, for every pose (N, 4, 4), in parallel over blocks of poses.

    The picked q goes into ``out`` (N, 7); rows without a candidate get their q_ref row
    (zeros when bit 0 of ``opts`` is clear); ``status`` (N,) takes OK, UNREACHABLE or LIMITS.
    """
    n = T.shape[0]
    has_ref = opts & 1 != 0
    respect = opts & 2 != 0
    for b in prange((n + BLOCK - 1) // BLOCK):
        k = karr[0]
        q = np.empty((8, 7))
        valid = np.empty(8, dtype=np.bool_)
        flags = np.empty(8, dtype=np.int64)
        near = np.empty(8, dtype=np.bool_)
        pts = np.empty((2, 3))
        for p in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            _D, in_reach = branches(k, T[p], phi[p], q_ref[p], 0, 2, q, valid, flags, pts)
            best = -1
            any_valid = False
            if in_reach:
                best, keep, _nm = select(k, q, valid, flags, q_ref[p], has_ref, respect, near)
                any_valid = keep != 0
            if best >= 0:
                for j in range(7):
                    out[p, j] = q[best, j]
                status[p] = OK
            else:
                for j in range(7):
                    out[p, j] = q_ref[p, j]
                status[p] = LIMITS if any_valid else UNREACHABLE


@jit_parallel
def branches_batch(karr: np.ndarray, T: FloatArray, phi: FloatArray, q_def: FloatArray,
                   q: FloatArray, valid: FloatArray) -> None:
    """:func:`branches` for every pose (N, 4, 4) in parallel, into q (N, 8, 7), valid (N, 8)."""
    n = T.shape[0]
    for b in prange((n + BLOCK - 1) // BLOCK):
        k = karr[0]
        flags = np.empty(8, dtype=np.int64)
        pts = np.empty((2, 3))
        for p in range(b * BLOCK, min(n, (b + 1) * BLOCK)):
            branches(k, T[p], phi[p], q_def[p], 0, 2, q[p], valid[p], flags, pts)


@jit
def branches_one(karr: np.ndarray, T: FloatArray, phi: float, q_def: FloatArray) -> tuple:
    """:func:`branches` of one pose: (q (8, 7), valid (8,), flags (8,), pts (2, 3), D, in_reach)."""
    k = karr[0]
    q = np.empty((8, 7))
    valid = np.empty(8, dtype=np.bool_)
    flags = np.empty(8, dtype=np.int64)
    pts = np.empty((2, 3))
    D, in_reach = branches(k, T, phi, q_def, 0, 2, q, valid, flags, pts)
    return q, valid, flags, pts, D, in_reach
