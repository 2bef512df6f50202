"""The compiled feasible swivel arcs of one pose: crossing roots, cell classification, arcs.

For a fixed tool pose the shoulder rotation is M(phi) = M0 + cos(phi) M1 + sin(phi) M2
and the wrist rotation N(phi) = E4^T M(phi)^T G likewise (G = R_tool R_tool0^T), so
each joint-limit crossing and each merge of two solutions is a root of
alpha cos(phi) + beta sin(phi) = gamma with alpha, beta, gamma from one bilinear form
l^T X(phi) y (see :mod:`exo_ctrl.ik.feasible` for the equations). Between two
consecutive roots no branch changes feasibility, so each cell is classified at its
midpoint by the closed-form IK kernel itself (:func:`exo_ctrl.ik._kernel.branches`,
the same function :func:`~exo_ctrl.ik.closed_form.solve_ik` runs) and its limit
check; the arc ends are the analytic roots.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exo_ctrl import geometry
from exo_ctrl._jit import jit
from exo_ctrl.ik._kernel import LIMIT_TOL, REACH_TOL, branches

FloatArray = npt.NDArray[np.float64]

TWO_PI = 2.0 * math.pi
#: Most arcs one branch can have: at most 16 roots per group, 32 cells per elbow.
MAX_ARCS = 33

#: The arc computation's per-arm constants beside the IK record (see feasible._constants).
ARCS_DTYPE = np.dtype([
    ("eq_l", ("f8", (2, 8, 3))),  # left vectors l of the crossing equations, per group
    ("eq_y", ("f8", (2, 8, 3))),  # right vectors y
    ("eq_k", ("f8", (2, 8))),  # right-hand sides: l^T X y = k
    ("eq_use", ("u1", (2, 8))),  # 1: limited joint (span < 2 pi) or a merge equation
    ("R_tool0", ("f8", (3, 3))),  # tool rotation at q = 0
    ("label", ("f8", (2, 3))),  # branch_of: gamma of Eq. 14 as cos, sin, 1 - cos terms
], align=True)

# status of feasible_arcs
OK = 0
UNREACHABLE = 1


@jit
def _rot(w: FloatArray, t: float) -> FloatArray:
    """exp([w] t) for a unit axis w, (3, 3)."""
    c, s = math.cos(t), math.sin(t)
    o = 1.0 - c
    wx, wy, wz = w[0], w[1], w[2]
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = c + o * wx * wx, o * wx * wy - s * wz, o * wx * wz + s * wy
    R[1, 0], R[1, 1], R[1, 2] = o * wx * wy + s * wz, c + o * wy * wy, o * wy * wz - s * wx
    R[2, 0], R[2, 1], R[2, 2] = o * wx * wz - s * wy, o * wy * wz + s * wx, c + o * wz * wz
    return R


@jit
def _roots_into(alpha: float, beta: float, gamma: float, out: FloatArray, m: int) -> int:
    """Append the roots phi in [-pi, pi) of alpha cos(phi) + beta sin(phi) = gamma to out.

    A pair exists where real roots do (a tangential near-miss within rounding counts as
    a double root) and the equation depends on phi (rho = |(alpha, beta)| > 1e-13; the
    coefficients are products of unit vectors, so this is a relative threshold).
    """
    rho = math.hypot(alpha, beta)
    h2 = (rho - gamma) * (rho + gamma)
    if not (rho > 1e-13 and h2 >= -1e-12 * rho * rho):
        return m
    base = geometry.atan2(beta, alpha)
    delta = geometry.atan2(math.sqrt(max(h2, 0.0)), gamma)
    out[m] = (base + delta + math.pi) % TWO_PI - math.pi
    out[m + 1] = (base - delta + math.pi) % TWO_PI - math.pi
    return m + 2


@jit
def _inside(k: np.void, q: FloatArray, i: int) -> bool:
    lo, hi = k.lower, k.upper
    ok = True
    for j in range(7):
        ok = ok and lo[j] - LIMIT_TOL <= q[i, j] <= hi[j] + LIMIT_TOL
    return ok


@jit
def feasible_arcs(karr: np.ndarray, farr: np.ndarray, T: FloatArray, arcs: FloatArray,
                  counts: FloatArray, info: FloatArray) -> int:
    """The feasible arcs of every branch of one pose.

    Args:
        karr: The IK record array (exo_ctrl.ik._kernel.ARM_DTYPE), shape (1,).
        farr: The arcs record array (:data:`ARCS_DTYPE`), shape (1,).
        T: Validated tool pose (4, 4).
        arcs: Output (8, MAX_ARCS, 2): per branch, its arcs (start, end), sorted.
        counts: Output (8,) int: the number of arcs of each branch.
        info: Output (4,): q4 of elbow+ and elbow- [rad], distance D [m], radius [m].

    Returns:
        OK, or UNREACHABLE (wrist centre out of reach; outputs then undefined but D).
    """
    k = karr[0]
    f = farr[0]
    S, t = k.S, k.p_tool_wrist
    W = (T[0, 0] * t[0] + T[0, 1] * t[1] + T[0, 2] * t[2] + T[0, 3],
         T[1, 0] * t[0] + T[1, 1] * t[1] + T[1, 2] * t[2] + T[1, 3],
         T[2, 0] * t[0] + T[2, 1] * t[1] + T[2, 2] * t[2] + T[2, 3])
    n, u, v, D, _an, _bn, _fl = geometry.swivel_frame((S[0], S[1], S[2]), W,
                                                       (k.a[0], k.a[1], k.a[2]))
    info[2] = D
    lo_r, hi_r = k.reach_min, k.reach_max
    if abs(D - 0.5 * (lo_r + hi_r)) > 0.5 * (hi_r - lo_r) + REACH_TOL:
        return UNREACHABLE
    D2 = (W[0] - S[0]) ** 2 + (W[1] - S[1]) ** 2 + (W[2] - S[2]) ** 2
    U, r_w, h = k.U, k.r_w, k.h
    y, z, w4 = k.y, k.z, k.w[3]
    two_ur = 2.0 * U * r_w
    cal = min(max((U * U + r_w * r_w + h * h - D2) / two_ur, -1.0), 1.0)
    sal_abs = min(math.sqrt(max(D2 - k.D2_min, 0.0) * max(k.D2_max - D2, 0.0)) / two_ur, 1.0)
    # G = R_tool R_tool0^T
    G = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            G[i, j] = (T[i, 0] * f.R_tool0[j, 0] + T[i, 1] * f.R_tool0[j, 1]
                       + T[i, 2] * f.R_tool0[j, 2])
    q8 = np.empty((8, 7))
    valid = np.empty(8, dtype=np.bool_)
    flags = np.empty(8, dtype=np.int64)
    pts = np.empty((2, 3))
    q_def = np.zeros(7)
    cuts = np.empty(33)
    b1 = np.empty(3)
    b2 = np.empty(3)
    b3 = np.empty(3)
    Mt = np.empty((3, 3, 3))  # the terms M0, M1, M2
    feas = np.empty((4, 33), dtype=np.bool_)
    left = np.empty(3)
    right = np.empty(3)
    radius = 0.0
    a1 = r_w * cal - U
    for b in range(8):
        counts[b] = 0
    for e in range(2):
        es = 1.0 if e == 0 else -1.0
        sal = -es * sal_abs
        # elbow angle (Eq. 20) and the zero-pose frame (b1 along S -> W, b2 towards the
        # elbow, b3 = b1 x b2; the elbow axis when stretched, as the IK)
        q4 = geometry.wrap(geometry.atan2(sal, cal) - k.alpha0)
        info[e] = q4
        a3 = r_w * sal
        for i in range(3):
            b1[i] = a1 * y[i] + h * w4[i] + a3 * z[i]
        nw0 = math.sqrt(b1[0] ** 2 + b1[1] ** 2 + b1[2] ** 2)
        for i in range(3):
            b1[i] /= nw0
        ku, kw = U * h, -U * r_w * sal
        for i in range(3):
            b3[i] = ku * z[i] + kw * w4[i]
        nk = math.sqrt(b3[0] ** 2 + b3[1] ** 2 + b3[2] ** 2)
        radius = max(radius, nk / nw0)
        for i in range(3):
            b3[i] = -es * w4[i] if nk <= k.stretch_tol else -b3[i] / nk
        b2[0] = b3[1] * b1[2] - b3[2] * b1[1]
        b2[1] = b3[2] * b1[0] - b3[0] * b1[2]
        b2[2] = b3[0] * b1[1] - b3[1] * b1[0]
        x4 = geometry.wrap_about(q4, k.mid[3])
        if x4 < k.lower[3] - LIMIT_TOL or x4 > k.upper[3] + LIMIT_TOL:
            continue  # the elbow angle is out of its limits for every swivel
        # M = n b1^T + (cos u + sin v) b2^T + (cos v - sin u) b3^T
        for i in range(3):
            for j in range(3):
                Mt[0, i, j] = n[i] * b1[j]
                Mt[1, i, j] = u[i] * b2[j] + v[i] * b3[j]
                Mt[2, i, j] = v[i] * b2[j] - u[i] * b3[j]
        E4 = _rot(w4, q4)
        # the crossing roots of both groups: l^T M y (shoulder), (G y)^T M (E4 l) (wrist)
        m = 0
        for g in range(2):
            for eq in range(8):
                if f.eq_use[g, eq] == 0:
                    continue
                lv = f.eq_l[g, eq]
                yv = f.eq_y[g, eq]
                for i in range(3):
                    if g == 0:
                        left[i] = lv[i]
                        right[i] = yv[i]
                    else:
                        left[i] = G[i, 0] * yv[0] + G[i, 1] * yv[1] + G[i, 2] * yv[2]
                        right[i] = E4[i, 0] * lv[0] + E4[i, 1] * lv[1] + E4[i, 2] * lv[2]
                c0 = c1 = c2 = 0.0
                for i in range(3):
                    for j in range(3):
                        lr = left[i] * right[j]
                        c0 += lr * Mt[0, i, j]
                        c1 += lr * Mt[1, i, j]
                        c2 += lr * Mt[2, i, j]
                m = _roots_into(c1, c2, f.eq_k[g, eq] - c0, cuts, m)
        r = np.sort(cuts[:m])
        nc = 0
        for i in range(m):  # strictly increasing cuts
            if nc == 0 or r[i] > cuts[nc - 1]:
                cuts[nc] = r[i]
                nc += 1
        ncell = max(nc, 1)
        for c in range(ncell):
            if nc == 0:
                mid = 0.0
            elif c + 1 < nc:
                mid = 0.5 * (cuts[c] + cuts[c + 1])
            else:
                mid = 0.5 * (cuts[nc - 1] + cuts[0] + TWO_PI)
            branches(k, T, mid, q_def, e, e + 1, q8, valid, flags, pts)
            for s in range(2):
                for wi in range(2):
                    i = 4 * s + 2 * e + wi
                    feas[2 * s + wi, c] = valid[i] and _inside(k, q8, i)
        for s in range(2):
            for wi in range(2):
                counts[4 * s + 2 * e + wi] = _merge(cuts, nc, feas[2 * s + wi],
                                                    arcs[4 * s + 2 * e + wi])
    info[3] = radius
    return OK


@jit
def _merge(cuts: FloatArray, m: int, feasible: FloatArray, arcs: FloatArray) -> int:
    """Merge the feasible cells of a circle cut at sorted ``cuts[:m]`` into arcs.

    Cell i runs from cuts[i] to cuts[i + 1] (the last one to cuts[0] + 2 pi); with no cuts
    the single cell is the whole circle. Returns the number of arcs written, sorted by start.
    """
    ncell = max(m, 1)
    all_f = True
    any_f = False
    for i in range(ncell):
        all_f = all_f and feasible[i]
        any_f = any_f or feasible[i]
    if all_f:
        arcs[0, 0], arcs[0, 1] = -math.pi, math.pi
        return 1
    if m == 0 or not any_f:
        return 0
    # start after an infeasible cell so that no arc is split at the seam
    i0 = 0
    while feasible[i0]:
        i0 += 1
    i0 += 1
    na = 0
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
            arcs[na, 0], arcs[na, 1] = start, end
            na += 1
            i = j + 1
        else:
            i += 1
    # sort by start (insertion sort: a handful of arcs)
    for a in range(1, na):
        s0, e0 = arcs[a, 0], arcs[a, 1]
        b = a - 1
        while b >= 0 and (arcs[b, 0] > s0 or arcs[b, 0] == s0 and arcs[b, 1] > e0):
            arcs[b + 1, 0], arcs[b + 1, 1] = arcs[b, 0], arcs[b, 1]
            b -= 1
        arcs[b + 1, 0], arcs[b + 1, 1] = s0, e0
    return na


@jit
def merge_cells(cuts: FloatArray, feasible: FloatArray) -> FloatArray:
    """:func:`_merge` on its own (for the tests): the arcs (n, 2) of sorted ``cuts``."""
    arcs = np.empty((max(cuts.shape[0], 1), 2))
    na = _merge(cuts, cuts.shape[0], feasible, arcs)
    return arcs[:na].copy()


@jit
def branch_at(karr: np.ndarray, T: FloatArray, phi: float, branch: int, q: FloatArray) -> int:
    """One branch at one swivel angle: -1 if it does not exist, else 1 within limits, 0 not.

    The branch's joint values go into q (7,). The pose must be in reach (checked first by
    the caller).
    """
    k = karr[0]
    q8 = np.empty((8, 7))
    valid = np.empty(8, dtype=np.bool_)
    flags = np.empty(8, dtype=np.int64)
    pts = np.empty((2, 3))
    e = branch >> 1 & 1
    branches(k, T, phi, np.zeros(7), e, e + 1, q8, valid, flags, pts)
    for j in range(7):
        q[j] = q8[branch, j]
    if not valid[branch]:
        return -1
    return 1 if _inside(k, q8, branch) else 0


@jit
def branch_index(karr: np.ndarray, farr: np.ndarray, q: FloatArray) -> int:
    """The branch label index of a configuration q (7,) (see feasible.branch_of)."""
    k = karr[0]
    f = farr[0]
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c6, s6 = math.cos(q[5]), math.sin(q[5])
    g_s = c2 * f.label[0, 0] + s2 * f.label[0, 1] + (1.0 - c2) * f.label[0, 2]
    g_w = c6 * f.label[1, 0] + s6 * f.label[1, 1] + (1.0 - c6) * f.label[1, 2]
    elbow_minus = math.sin(q[3] + k.alpha0) > 0.0
    return 4 * (g_s < 0.0) + 2 * elbow_minus + (g_w < 0.0)


@jit
def branch_indices(karr: np.ndarray, farr: np.ndarray, q: FloatArray, out: FloatArray) -> None:
    """:func:`branch_index` of every row of q (N, 7) into out (N,)."""
    for i in range(q.shape[0]):
        out[i] = branch_index(karr, farr, q[i])


@jit
def clamp_to_arcs(arcs: FloatArray, n: int, phi: float) -> float:
    """The point of arcs[:n] (start, end) nearest to phi (angle-wrapped), in (-pi, pi].

    ``phi`` itself when it is inside an arc; NaN when there are no arcs.
    """
    best = math.nan
    best_d = math.inf
    for i in range(n):
        start, end = arcs[i, 0], arcs[i, 1]
        if (phi - start) % TWO_PI <= end - start:
            return phi
        d0 = abs(geometry.wrap(phi - start))
        d1 = abs(geometry.wrap(phi - end))
        if d0 < best_d:
            best, best_d = start, d0
        if d1 < best_d:
            best, best_d = end, d1
    return best if n == 0 else geometry.wrap(best)


@jit
def shrink_arcs(arcs: FloatArray, n: int, margin: float, out: FloatArray) -> None:
    """arcs[:n] shrunk by ``margin`` at both ends into out (a shorter arc becomes its midpoint).

    The whole circle stays whole.
    """
    for i in range(n):
        a, b = arcs[i, 0], arcs[i, 1]
        if b - a >= TWO_PI - 1e-12:
            out[i, 0], out[i, 1] = a, b
        elif b - a > 2.0 * margin:
            out[i, 0], out[i, 1] = a + margin, b - margin
        else:
            out[i, 0] = out[i, 1] = 0.5 * (a + b)


@jit
def clamp_step(karr: np.ndarray, farr: np.ndarray, T: FloatArray, q: FloatArray, phi: float,
               margin: float, arcs: FloatArray, counts: FloatArray, info: FloatArray,
               branch_arcs: FloatArray) -> tuple[int, int, int, float]:
    """One controller clamp: the arcs of the pose, the branch of q, the clamped swivel.

    Args:
        karr, farr: The IK and arcs records.
        T: The measured hand pose (4, 4) (FK of q).  q: The measured configuration (7,).
        phi: The swivel target [rad].  margin: Inward margin at each arc end [rad].
        arcs, counts, info: Work buffers as :func:`feasible_arcs`.
        branch_arcs: Output (MAX_ARCS, 2): the branch's arcs after the margin.

    Returns:
        (status, branch, n_arcs, phi_out): status OK, UNREACHABLE or 2 (no feasible swivel
        on the branch of q); phi_out the clamped target (NaN unless OK).
    """
    if feasible_arcs(karr, farr, T, arcs, counts, info) != OK:
        return UNREACHABLE, -1, 0, math.nan
    b = branch_index(karr, farr, q)
    n = counts[b]
    shrink_arcs(arcs[b], n, margin, branch_arcs)
    if n == 0:
        return 2, b, 0, math.nan
    return OK, b, n, clamp_to_arcs(branch_arcs, n, phi)
