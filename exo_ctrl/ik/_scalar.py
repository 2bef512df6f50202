"""The closed-form IK of one pose in pure ``math`` on floats: the control-cycle path.

The same computation as the vectorised twin :func:`exo_ctrl.ik._batch.branches`,
written out on Python floats with the arm's constants precomputed into one flat
tuple (:func:`build`), because tiny numpy operations cost about 1 us each.
Subproblems 1 and 2 (Eqs 9-19) are specialised to the fixed points of the arm
(Pe0 on axis 3, P7 on axis 7): the inner dot products they need are constants.
"""

from __future__ import annotations

import math
from math import atan2, cos, sin, sqrt

from exo_ctrl.exceptions import ModelError

_TWO_PI = 2.0 * math.pi
_PI = math.pi
_ROOT_TOL = 1e-12  # as subproblems.ROOT_TOLERANCE
_AXIS_TOL2 = 1e-24  # as subproblems.ON_AXIS_TOLERANCE ** 2
_EPS_PARALLEL = 1e-9
_EPS_LENGTH = 1e-12
_REACH_TOL = 1e-12  # [m] wrist-centre distance beyond the reach still solved (clamped)

# flags, as closed_form.IKFlag
_STRETCHED = 1
_ELBOW_FOLD = 2
_SH_SING = 4
_SH_FOLD = 8
_WR_SING = 16
_WR_FOLD = 32
_ALONG_DOWN = 64


def _cross(a: tuple, b: tuple) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: tuple, b: tuple) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _matTvec(R: list, x: tuple) -> tuple[float, float, float]:
    return (R[0][0] * x[0] + R[1][0] * x[1] + R[2][0] * x[2],
            R[0][1] * x[0] + R[1][1] * x[1] + R[2][1] * x[2],
            R[0][2] * x[0] + R[1][2] * x[1] + R[2][2] * x[2])


def _local(v: tuple, y: tuple, z: tuple, w4: tuple) -> tuple[float, float, float]:
    """Coordinates of v in the elbow basis (y, z, w4)."""
    return (_dot(v, y), _dot(v, z), _dot(v, w4))


def build(c: object) -> tuple:
    """Flat tuple of float constants for :func:`branches` from an ``IKConstants``.

    Raises:
        ModelError: Two axes of a subproblem are parallel, or a subproblem point lies on
            its axis (the arm is not a usable S-R-S chain).
    """
    w = [tuple(float(x) for x in row) for row in c.w]  # type: ignore[attr-defined]
    w1, w2, w3, w4, w5, w6, w7 = w
    p = tuple(float(x) for x in c.p_sh)  # type: ignore[attr-defined]
    checks = (("axes 1 and 2", _cross(w1, w2)), ("axes 5 and 6", _cross(w5, w6)),
              ("axis 2 and the elbow", _cross(w2, p)), ("axes 6 and 7", _cross(w6, w7)),
              ("axes 2 and 3", _cross(w2, w3)))
    for name, v in checks:
        if _dot(v, v) < 1e-12:
            raise ModelError(f"closed-form IK: {name} are parallel; the arm is not a usable "
                             "S-R-S chain")
    y = tuple(float(x) for x in c.y)  # type: ignore[attr-defined]
    z = tuple(float(x) for x in c.z)  # type: ignore[attr-defined]
    R_st = [tuple(float(x) for x in row) for row in c.R_st]  # type: ignore[attr-defined]
    w12, cr12 = _dot(w1, w2), _cross(w1, w2)
    V2 = _cross(w1, cr12)
    w2xp = _cross(w2, p)
    w2x3 = _cross(w2, w3)
    w56, cr56 = _dot(w5, w6), _cross(w5, w6)
    V5 = _cross(w5, cr56)
    w6x7 = _cross(w6, w7)
    Ys = tuple(_local(v, y, z, w4) for v in (p, w2x3, w2, w3))  # shoulder Y-set, local
    Xw = tuple(_local(v, y, z, w4) for v in (w5, w6, cr56, V5))  # wrist X-set, local
    Yw = tuple(_matTvec(R_st, v) for v in (w7, w6x7, w6))  # R_st^T Y, wrist Y-set
    flat = (
        *(float(x) for x in c.S), *(float(x) for x in c.a),  # type: ignore[attr-defined]
        *(float(x) for x in c.b), *(float(x) for x in c.p_tool_wrist),  # type: ignore
        float(c.U), float(c.h), float(c.r_w),  # type: ignore[attr-defined]
        float(c.cos_alpha0), float(c.sin_alpha0), float(c.alpha0),  # type: ignore
        float(c.D2_min), float(c.D2_max), float(c.reach[0]), float(c.reach[1]),  # type: ignore
        *(float(x) for x in c.mid),  # type: ignore[attr-defined]
        w12, _dot(cr12, cr12), _dot(w2, p), _dot(w1, w2xp), _dot(cr12, w2xp), _dot(p, w1),
        _dot(p, cr12), _dot(w3, w2),
        w56, _dot(cr56, cr56), _dot(w6, w7), _dot(w5, w6x7), _dot(cr56, w6x7), _dot(w7, w5),
        _dot(w7, cr56), _dot(w7, w6),
        *w1, *w2, *cr12, *V2,
        *(x for v in Ys for x in v), *(x for v in Xw for x in v), *(x for v in Yw for x in v),
        # Pe0 direction along y (normal to w4): shoulder targets equal for both elbows
        abs(Ys[0][1]) < 1e-14 and abs(Ys[0][2]) < 1e-14,
    )
    vectors = {"y": y, "z": z, "w": tuple(w), "p": p, "w2xp": w2xp, "w6x7": w6x7}
    return flat, vectors


def _wrap(x: float, mid: float) -> float:
    d = x - mid
    return mid + d - _TWO_PI * math.ceil((d - _PI) / _TWO_PI)


def branches(k: tuple, T: list, phi: float, q_def: list | tuple
             ) -> tuple[list, list, list, float, bool, tuple, tuple]:
    """Every branch of one pose: the scalar twin of ``closed_form._branches_np``.

    Joint values come from subproblems 1 and 2 written as bilinear forms in the
    arm's fixed vectors: with the target frame F = [n m kt] and the zero-side frame
    F0 = [n0 m0 k0], R123 = F F0^T, so X . (R123 Y) = sum_f (f . X)(f0 . Y) needs only
    dot products, and likewise for R567 = R4^T F0 F^T R_T R_st^T. F0 and R4 are
    written in the elbow basis (y, z, w4), where R4 is a plane rotation.

    Args:
        k: Constants from :func:`build`.
        T: The tool pose as nested lists (4 x 4), validated.
        phi: Swivel angle [rad].
        q_def: Values for undetermined joints (7 floats).

    Returns:
        (q, valid, flags, D, in_reach, W, Pe): q a list of 8 lists of 7 floats in branch
        order (index 4 shoulder + 2 elbow + wrist), wrapped; valid and flags lists of 8.
    """
    flat, vec = k
    (S0, S1, S2, a0, a1, a2, b0, b1, b2, t0, t1, t2, U, h, r_w, ca0, sa0, alpha0, D2min,
     D2max, rmin, rmax, mid0, mid1, mid2, mid3, mid4, mid5, mid6,
     w12, cn12, w2p, K1, K2, K3, K5, w32,
     w56, cn56, w6p, L1, L2, L3, L5, w76,
     w1x, w1y, w1z, w2x, w2y, w2z, crx, cry, crz, Vx, Vy, Vz,
     pa, pb, pc, qa, qb, qc, ra, rb, rc, sa, sb, sc,
     x5a, x5b, x5c, x6a, x6b, x6c, xca, xcb, xcc, xva, xvb, xvc,
     y7x, y7y, y7z, y67x, y67y, y67z, y6x, y6y, y6z, shared) = flat
    # x of subproblem 1 from the parts normal to the axis (no cancellation near singular)
    K3w = K3 - w12 * w2p
    L3w = L3 - w56 * w6p
    (T00, T01, T02, T03), (T10, T11, T12, T13), (T20, T21, T22, T23) = T[0], T[1], T[2]
    # wrist centre W = R_T p_tool_wrist + p_T
    Wx = T00 * t0 + T01 * t1 + T02 * t2 + T03
    Wy = T10 * t0 + T11 * t1 + T12 * t2 + T13
    Wz = T20 * t0 + T21 * t1 + T22 * t2 + T23
    dx, dy, dz = Wx - S0, Wy - S1, Wz - S2
    D2 = dx * dx + dy * dy + dz * dz
    D = sqrt(D2)
    in_reach = abs(D - 0.5 * (rmin + rmax)) <= 0.5 * (rmax - rmin) + _REACH_TOL
    if D < _EPS_LENGTH:
        n0_, n1_, n2_ = a0, a1, a2
    else:
        n0_, n1_, n2_ = dx / D, dy / D, dz / D
    two_ur = 2.0 * U * r_w
    cal = (U * U + r_w * r_w + h * h - D2) / two_ur
    cal = 1.0 if cal > 1.0 else (-1.0 if cal < -1.0 else cal)
    sal_abs = sqrt(max(D2 - D2min, 0.0) * max(D2max - D2, 0.0)) / two_ur
    if sal_abs > 1.0:
        sal_abs = 1.0
    base_flags = _ELBOW_FOLD if sal_abs <= 1e-12 else 0
    # target frame (Eqs 1-2, 6)
    an = n0_ * a0 + n1_ * a1 + n2_ * a2
    u0, u1, u2 = a0 - an * n0_, a1 - an * n1_, a2 - an * n2_
    un = sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if un < _EPS_PARALLEL:
        bn = n0_ * b0 + n1_ * b1 + n2_ * b2
        u0, u1, u2 = b0 - bn * n0_, b1 - bn * n1_, b2 - bn * n2_
        un = sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        base_flags |= _ALONG_DOWN
    u0, u1, u2 = u0 / un, u1 / un, u2 / un
    v0, v1, v2 = n1_ * u2 - n2_ * u1, n2_ * u0 - n0_ * u2, n0_ * u1 - n1_ * u0
    cp, sp = cos(phi), sin(phi)
    m0_, m1_, m2_ = cp * u0 + sp * v0, cp * u1 + sp * v1, cp * u2 + sp * v2
    k0_, k1_, k2_ = m1_ * n2_ - m2_ * n1_, m2_ * n0_ - m0_ * n2_, m0_ * n1_ - m1_ * n0_
    cosO = (U * U + D2 - (r_w * r_w + h * h)) / (2.0 * U * max(D, 1e-300))
    cosO = 1.0 if cosO > 1.0 else (-1.0 if cosO < -1.0 else cosO)
    sinO = sqrt(1.0 - cosO * cosO)
    Pe = (S0 + U * (cosO * n0_ + sinO * m0_), S1 + U * (cosO * n1_ + sinO * m1_),
          S2 + U * (cosO * n2_ + sinO * m2_))
    # per pose: target frame against the shoulder X-set (w1, w2, cr12, V2)
    nw1 = n0_ * w1x + n1_ * w1y + n2_ * w1z
    mw1 = m0_ * w1x + m1_ * w1y + m2_ * w1z
    kw1 = k0_ * w1x + k1_ * w1y + k2_ * w1z
    nw2 = n0_ * w2x + n1_ * w2y + n2_ * w2z
    mw2 = m0_ * w2x + m1_ * w2y + m2_ * w2z
    kw2 = k0_ * w2x + k1_ * w2y + k2_ * w2z
    ncr = n0_ * crx + n1_ * cry + n2_ * crz
    mcr = m0_ * crx + m1_ * cry + m2_ * crz
    kcr = k0_ * crx + k1_ * cry + k2_ * crz
    nV = n0_ * Vx + n1_ * Vy + n2_ * Vz
    mV = m0_ * Vx + m1_ * Vy + m2_ * Vz
    kV = k0_ * Vx + k1_ * Vy + k2_ * Vz
    # per pose: G Y = F^T R_T (R_st^T Y) for the wrist Y-set (w7, w6 x w7, w6)
    rx, ry, rz = (T00 * y7x + T01 * y7y + T02 * y7z, T10 * y7x + T11 * y7y + T12 * y7z,
                  T20 * y7x + T21 * y7y + T22 * y7z)
    g70, g71, g72 = (n0_ * rx + n1_ * ry + n2_ * rz, m0_ * rx + m1_ * ry + m2_ * rz,
                     k0_ * rx + k1_ * ry + k2_ * rz)
    rx, ry, rz = (T00 * y67x + T01 * y67y + T02 * y67z, T10 * y67x + T11 * y67y + T12 * y67z,
                  T20 * y67x + T21 * y67y + T22 * y67z)
    g670, g671, g672 = (n0_ * rx + n1_ * ry + n2_ * rz, m0_ * rx + m1_ * ry + m2_ * rz,
                        k0_ * rx + k1_ * ry + k2_ * rz)
    rx, ry, rz = (T00 * y6x + T01 * y6y + T02 * y6z, T10 * y6x + T11 * y6y + T12 * y6z,
                  T20 * y6x + T21 * y6y + T22 * y6z)
    g60, g61, g62 = (n0_ * rx + n1_ * ry + n2_ * rz, m0_ * rx + m1_ * ry + m2_ * rz,
                     k0_ * rx + k1_ * ry + k2_ * rz)
    q_out: list = [None] * 8
    valid_out = [False] * 8
    flags_out = [0] * 8
    rU = r_w * cal - U
    for e in (0, 1):
        es = 1.0 if e == 0 else -1.0
        sal = -es * sal_abs
        fl = base_flags
        # zero-side frame F0 in the elbow basis (y, z, w4)
        nb = r_w * sal
        D0 = sqrt(rU * rU + nb * nb + h * h)
        na, nb, nc = rU / D0, nb / D0, h / D0
        kb, kc = U * h, -U * r_w * sal
        nk = sqrt(kb * kb + kc * kc)
        if nk <= 1e-12 * U * max(r_w, abs(h)):
            kb, kc = 0.0, es
            fl |= _STRETCHED
        else:
            kb, kc = kb / nk, kc / nk
        ma, mb, mc = nb * kc - nc * kb, -na * kc, na * kb
        th4 = atan2(sal, cal) - alpha0
        ct4 = cal * ca0 + sal * sa0
        st4 = sal * ca0 - cal * sa0
        # ---- shoulder: X . R123 Y = (n.X)(n0.Y) + (m.X)(m0.Y) + (kt.X)(k0.Y)
        n23, m23, k23 = na * qa + nb * qb + nc * qc, ma * qa + mb * qb + mc * qc, kb * qb + kc * qc
        n2y, m2y, k2y = na * ra + nb * rb + nc * rc, ma * ra + mb * rb + mc * rc, kb * rb + kc * rc
        n3y, m3y, k3y = na * sa + nb * sb + nc * sc, ma * sa + mb * sb + mc * sc, kb * sb + kc * sc
        if e == 0 or not shared:
            # subproblem 2 of joints 1-2; with Pe0 on axis 3 its target is the elbow
            # direction, the same for both elbow branches (then solved once)
            np_, mp_, kp_ = (na * pa + nb * pb + nc * pc, ma * pa + mb * pb + mc * pc,
                             kb * pb + kc * pc)
            w1d = nw1 * np_ + mw1 * mp_ + kw1 * kp_
            w2d = nw2 * np_ + mw2 * mp_ + kw2 * kp_
            dc = ncr * np_ + mcr * mp_ + kcr * kp_
            dV = nV * np_ + mV * mp_ + kV * kp_
            al = (w1d - w12 * w2p) / cn12
            be = (w2p - w12 * w1d) / cn12
            # Eq. 17 as |d x w1|^2 / |w1 x w2|^2 - beta^2: no cancellation near singular sets
            g2 = (dc * dc + dV * dV) / (cn12 * cn12) - be * be
            fl_sh = 0
            if g2 > _ROOT_TOL:
                sh_ok = True
                ga = sqrt(g2)
            else:
                sh_ok = g2 >= -_ROOT_TOL
                ga = 0.0
                if sh_ok:
                    fl_sh = _SH_FOLD
            # d = R123 p on axis 1 needs |w1 . d| = |d| = 1: test exactly only near there
            if abs(w1d) > 1.0 - 1e-6 and _singular(
                    vec["w"][0], _world((np_, mp_, kp_), (n0_, n1_, n2_), (m0_, m1_, m2_),
                                        (k0_, k1_, k2_))):
                fl_sh |= _SH_SING
                th1 = q_def[0]
                th2 = _theta_j_singular(vec, 0, th1, _world(
                    (np_, mp_, kp_), (n0_, n1_, n2_), (m0_, m1_, m2_), (k0_, k1_, k2_)))
                c1, s1 = cos(th1), sin(th1)
                sh12 = ((th1, th2, c1, s1), (th1, th2, c1, s1))
            else:
                sh12 = []
                for gs in (ga, -ga):
                    th2 = atan2(al * K1 + gs * K2, al * K3w + gs * K5)
                    th1 = atan2(be * dc + gs * dV, be * (w2d - w12 * w1d) + gs * dc)
                    sh12.append((th1, th2, cos(th1), sin(th1)))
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
        sh_sol = []
        for th1, th2, c1, s1 in sh12:
            u1_ = (1.0 - c1) * w12
            th3 = atan2(c1 * a230 + s1 * a231 + u1_ * a232,
                             (c1 * a20 + s1 * a21 + u1_ * a22)
                             - (c1 * a30 + s1 * a31 + u1_ * a32) * w32)
            d = th1 - mid0
            if d > _PI or d <= -_PI:
                th1 = _wrap(th1, mid0)
            d = th2 - mid1
            if d > _PI or d <= -_PI:
                th2 = _wrap(th2, mid1)
            d = th3 - mid2
            if d > _PI or d <= -_PI:
                th3 = _wrap(th3, mid2)
            sh_sol.append((th1, th2, th3))
        # ---- wrist: X . R567 Y = sum_i ((R4^T f0_i) . X) (G Y)_i, in the elbow basis
        rna, rnb = na * ct4 + nb * st4, nb * ct4 - na * st4
        rma, rmb = ma * ct4 + mb * st4, mb * ct4 - ma * st4
        rka, rkb = kb * st4, kb * ct4
        n5 = rna * x5a + rnb * x5b + nc * x5c
        m5 = rma * x5a + rmb * x5b + mc * x5c
        k5 = rka * x5a + rkb * x5b + kc * x5c
        n6 = rna * x6a + rnb * x6b + nc * x6c
        m6 = rma * x6a + rmb * x6b + mc * x6c
        k6 = rka * x6a + rkb * x6b + kc * x6c
        ncw = rna * xca + rnb * xcb + nc * xcc
        mcw = rma * xca + rmb * xcb + mc * xcc
        kcw = rka * xca + rkb * xcb + kc * xcc
        nvw = rna * xva + rnb * xvb + nc * xvc
        mvw = rma * xva + rmb * xvb + mc * xvc
        kvw = rka * xva + rkb * xvb + kc * xvc
        w5d = n5 * g70 + m5 * g71 + k5 * g72
        w6d = n6 * g70 + m6 * g71 + k6 * g72
        dcw = ncw * g70 + mcw * g71 + kcw * g72
        dVw = nvw * g70 + mvw * g71 + kvw * g72
        al = (w5d - w56 * w6p) / cn56
        be = (w6p - w56 * w5d) / cn56
        g2 = (dcw * dcw + dVw * dVw) / (cn56 * cn56) - be * be
        if g2 > _ROOT_TOL:
            wr_ok = True
            ga = sqrt(g2)
        else:
            wr_ok = g2 >= -_ROOT_TOL
            ga = 0.0
            if wr_ok:
                fl |= _WR_FOLD
        wr_sing = abs(w5d) > 1.0 - 1e-6 and _singular(
            vec["w"][4], _dw_world(vec, (na, nb, nc), (ma, mb, mc), (0.0, kb, kc), ct4, st4,
                                   (g70, g71, g72)))
        if wr_sing:
            fl |= _WR_SING
        # theta7 needs (w6, cr56, w5) . R567 Y for Y = w6 x w7, w6, w7
        b670 = n6 * g670 + m6 * g671 + k6 * g672
        b671 = ncw * g670 + mcw * g671 + kcw * g672
        b672 = n5 * g670 + m5 * g671 + k5 * g672
        b60 = n6 * g60 + m6 * g61 + k6 * g62
        b61 = ncw * g60 + mcw * g61 + kcw * g62
        b62 = n5 * g60 + m5 * g61 + k5 * g62
        wr_sol = []
        for gs in (ga, -ga):
            if wr_sing:
                th5 = q_def[4]
                th6 = _theta_j_singular(vec, 4, th5, _dw_world(
                    vec, (na, nb, nc), (ma, mb, mc), (0.0, kb, kc), ct4, st4, (g70, g71, g72)))
            else:
                th6 = atan2(al * L1 + gs * L2, al * L3w + gs * L5)
                th5 = atan2(be * dcw + gs * dVw, be * (w6d - w56 * w5d) + gs * dcw)
            c5, s5 = cos(th5), sin(th5)
            u5_ = (1.0 - c5) * w56
            th7 = atan2(c5 * b670 + s5 * b671 + u5_ * b672,
                             (c5 * b60 + s5 * b61 + u5_ * b62)
                             - (c5 * w6d + s5 * dcw + u5_ * w5d) * w76)
            d = th5 - mid4
            if d > _PI or d <= -_PI:
                th5 = _wrap(th5, mid4)
            d = th6 - mid5
            if d > _PI or d <= -_PI:
                th6 = _wrap(th6, mid5)
            d = th7 - mid6
            if d > _PI or d <= -_PI:
                th7 = _wrap(th7, mid6)
            wr_sol.append((th5, th6, th7))
        th4 = _wrap(th4, mid3)
        ok = in_reach and sh_ok and wr_ok
        (A1, A2, A3), (B1, B2, B3) = sh_sol
        (C5, C6, C7), (E5, E6, E7) = wr_sol
        i0 = 2 * e
        q_out[i0] = [A1, A2, A3, th4, C5, C6, C7]
        q_out[i0 + 1] = [A1, A2, A3, th4, E5, E6, E7]
        q_out[i0 + 4] = [B1, B2, B3, th4, C5, C6, C7]
        q_out[i0 + 5] = [B1, B2, B3, th4, E5, E6, E7]
        valid_out[i0] = valid_out[i0 + 1] = valid_out[i0 + 4] = valid_out[i0 + 5] = ok
        flags_out[i0] = flags_out[i0 + 1] = flags_out[i0 + 4] = flags_out[i0 + 5] = fl
    return q_out, valid_out, flags_out, D, in_reach, (Wx, Wy, Wz), Pe


def _world(coef: tuple, f0: tuple, f1: tuple, f2: tuple) -> tuple[float, float, float]:
    """coef[0] f0 + coef[1] f1 + coef[2] f2."""
    return tuple(coef[0] * f0[i] + coef[1] * f1[i] + coef[2] * f2[i] for i in range(3))


def _singular(w: tuple, d: tuple) -> bool:
    """Whether d lies on the axis w (|w x d| <= ON_AXIS_TOLERANCE |d|)."""
    c = _cross(w, d)
    return _dot(c, c) <= _AXIS_TOL2 * _dot(d, d)


def _dw_world(vec: dict, n0: tuple, m0: tuple, k0: tuple, ct4: float, st4: float,
              g7: tuple) -> tuple[float, float, float]:
    """d_w = R567 w7 = R4^T F0 (G w7) in the world, from elbow-basis F0."""
    y, z, w4 = vec["y"], vec["z"], vec["w"][3]
    la = n0[0] * g7[0] + m0[0] * g7[1] + k0[0] * g7[2]
    lb = n0[1] * g7[0] + m0[1] * g7[1] + k0[1] * g7[2]
    lc = n0[2] * g7[0] + m0[2] * g7[1] + k0[2] * g7[2]
    ra, rb = la * ct4 + lb * st4, lb * ct4 - la * st4  # R4^T in the elbow basis
    return tuple(ra * y[i] + rb * z[i] + lc * w4[i] for i in range(3))


def _theta_j_singular(vec: dict, i: int, theta_i: float, d: tuple) -> float:
    """Subproblem 2 with theta_i fixed (target on axis i): theta_j by subproblem 1."""
    w = vec["w"]
    wi, wj = w[i], w[i + 1]
    p = vec["p"] if i == 0 else w[6]
    cb = _rot(wi, cos(theta_i), -sin(theta_i), d)
    wjp = _dot(wj, p)
    return atan2(_dot(wj, _cross(p, cb)), _dot(p, cb) - wjp * _dot(wj, cb))


def _rot(w: tuple, ct: float, st: float, x: tuple) -> tuple[float, float, float]:
    """Rodrigues: rotate x about unit w by the angle with cosine ct and sine st."""
    k = (1.0 - ct) * (w[0] * x[0] + w[1] * x[1] + w[2] * x[2])
    return (ct * x[0] + st * (w[1] * x[2] - w[2] * x[1]) + k * w[0],
            ct * x[1] + st * (w[2] * x[0] - w[0] * x[2]) + k * w[1],
            ct * x[2] + st * (w[0] * x[1] - w[1] * x[0]) + k * w[2])
