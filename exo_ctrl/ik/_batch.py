"""The closed-form IK of many poses, vectorised over the poses: the batch path.

The computation of :func:`exo_ctrl.ik._scalar.branches` on numpy arrays of
shape (N,) per scalar, with the two elbow branches on a leading axis (2, N) and
the two signs of Eq. 14 on one more, (2, 2, N). Working component by component
on contiguous arrays keeps every numpy call large and avoids small 3x3
products; no Python loop runs over the poses.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exo_ctrl.ik._scalar import (
    _ALONG_DOWN,
    _AXIS_TOL2,
    _ELBOW_FOLD,
    _EPS_LENGTH,
    _EPS_PARALLEL,
    _REACH_TOL,
    _ROOT_TOL,
    _SH_FOLD,
    _SH_SING,
    _STRETCHED,
    _WR_FOLD,
    _WR_SING,
)

FloatArray = npt.NDArray[np.float64]

_TWO_PI = 2.0 * math.pi
_SIGN2 = np.array([1.0, -1.0])[:, None, None]  # + / - of Eq. 14, leading axis


def _lin(*args: object) -> FloatArray:
    """sum(arr * coef) over (arr, coef) pairs, skipping zero coefficients and unit products.

    The arm's constant vectors are often axis-aligned (many exact zeros and ones), so this
    drops a large share of the elementwise operations at no cost in generality.
    """
    out = None
    for arr, c in zip(args[::2], args[1::2], strict=True):
        if c == 0.0:
            continue
        t = arr if c == 1.0 else (-arr if c == -1.0 else arr * c)
        out = t if out is None else out + t
    if out is None:
        return np.zeros(np.shape(args[0]))
    return out


def _is_zero(x: object) -> bool:
    return isinstance(x, float) and x == 0.0


def _axpb(x: FloatArray, a: float, b: float, c: FloatArray | float = 0.0) -> FloatArray:
    """a x + b + c, skipping a = 1, b = 0 and c = 0 (constants of the arm); 0.0 if a = 0."""
    if a == 0.0:
        y = b
    else:
        y = x if a == 1.0 else (-x if a == -1.0 else x * a)
        if b != 0.0:
            y = y + b
    if not _is_zero(c):
        y = c + y
    return y


def _sp1_args(c: FloatArray, s: FloatArray, w_ij: float, ay0, ay1, ay2, ax0, ax1, ax2,
              az0, az1, az2, w_kj: float) -> tuple[FloatArray, FloatArray]:
    """(y, x) of subproblem 1 for theta3 / theta7 given cos, sin of theta1 / theta5.

    With r = c X + s (wi x wj) + (1 - c) (wi . wj) wi (Rodrigues) dotted into the fixed
    vectors: y = r . a_y, x = r . a_x - (r . a_z)(wk . wj); terms with a zero constant
    (w_ij = wi . wj, w_kj = wk . wj) are left out.
    """
    y = c * ay0 + s * ay1
    x = c * ax0 + s * ax1
    if w_ij != 0.0:
        u = (1.0 - c) * w_ij
        y = y + u * ay2
        x = x + u * ax2
    if w_kj != 0.0:
        z = c * az0 + s * az1
        if w_ij != 0.0:
            z = z + (1.0 - c) * w_ij * az2
        x = x - z * w_kj
    return y, x


def _wrap(x: FloatArray, mid: float, general: bool = False) -> FloatArray:
    """x into (mid - pi, mid + pi]; x from atan2, in (-pi, pi], needs one shift at most."""
    if general or abs(mid) >= math.pi:
        d = x - mid
        return mid + d - _TWO_PI * np.ceil((d - math.pi) / _TWO_PI)
    if mid == 0.0:
        return x
    if mid > 0.0:
        return np.where(x <= mid - math.pi, x + _TWO_PI, x)
    return np.where(x > mid + math.pi, x - _TWO_PI, x)


def branches(k: tuple, T: FloatArray, phi: FloatArray, q_def: FloatArray, *,
             extras: bool = True) -> Components:
    """Every branch of N poses (the batch twin of ``_scalar.branches``), per joint.

    Args:
        k: Constants from :func:`exo_ctrl.ik._scalar.build`.
        T: Validated tool poses, shape (N, 4, 4).
        phi: Swivel angles [rad], shape (N,).
        q_def: Values for undetermined joints [rad], shape (N, 7).
        extras: Also compute the flags, W and Pe (else they are None).

    Returns:
        The :class:`Components` (joint values wrapped); :func:`assemble` gives
        q (N, 8, 7) in branch order 4 shoulder + 2 elbow + wrist.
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
    N = T.shape[0]
    Tt = np.ascontiguousarray(T[:, :3, :].transpose(1, 2, 0))  # (3, 4, N)
    T00, T01, T02, T03 = Tt[0]
    T10, T11, T12, T13 = Tt[1]
    T20, T21, T22, T23 = Tt[2]
    Wx = _lin(T00, t0, T01, t1, T02, t2) + T03
    Wy = _lin(T10, t0, T11, t1, T12, t2) + T13
    Wz = _lin(T20, t0, T21, t1, T22, t2) + T23
    dx, dy, dz = Wx - S0, Wy - S1, Wz - S2
    D2 = dx * dx + dy * dy + dz * dz
    D = np.sqrt(D2)
    in_reach = np.abs(D - 0.5 * (rmin + rmax)) <= 0.5 * (rmax - rmin) + _REACH_TOL
    at_sh = D < _EPS_LENGTH
    Dn = np.where(at_sh, 1.0, D)
    n0_ = np.where(at_sh, a0, dx / Dn)
    n1_ = np.where(at_sh, a1, dy / Dn)
    n2_ = np.where(at_sh, a2, dz / Dn)
    two_ur = 2.0 * U * r_w
    cal = np.clip((U * U + r_w * r_w + h * h - D2) / two_ur, -1.0, 1.0)
    sal_abs = np.minimum(np.sqrt(np.maximum(D2 - D2min, 0.0) * np.maximum(D2max - D2, 0.0))
                         / two_ur, 1.0)
    base_flags = np.where(sal_abs <= 1e-12, _ELBOW_FOLD, 0) if extras else 0
    # target frame (Eqs 1-2, 6)
    an = _lin(n0_, a0, n1_, a1, n2_, a2)
    u0, u1, u2 = a0 - an * n0_, a1 - an * n1_, a2 - an * n2_
    un = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    par = un < _EPS_PARALLEL
    if np.any(par):
        bn = _lin(n0_, b0, n1_, b1, n2_, b2)
        u0 = np.where(par, b0 - bn * n0_, u0)
        u1 = np.where(par, b1 - bn * n1_, u1)
        u2 = np.where(par, b2 - bn * n2_, u2)
        un = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        if extras:
            base_flags = base_flags | np.where(par, _ALONG_DOWN, 0)
    u0, u1, u2 = u0 / un, u1 / un, u2 / un
    v0, v1, v2 = n1_ * u2 - n2_ * u1, n2_ * u0 - n0_ * u2, n0_ * u1 - n1_ * u0
    cp, sp = np.cos(phi), np.sin(phi)
    m0_, m1_, m2_ = cp * u0 + sp * v0, cp * u1 + sp * v1, cp * u2 + sp * v2
    k0_, k1_, k2_ = m1_ * n2_ - m2_ * n1_, m2_ * n0_ - m0_ * n2_, m0_ * n1_ - m1_ * n0_
    Pe = None
    if extras:
        cosO = np.clip((U * U + D2 - (r_w * r_w + h * h)) / (2.0 * U * np.maximum(D, 1e-300)),
                       -1.0, 1.0)
        sinO = np.sqrt(1.0 - cosO * cosO)
        Pe = np.stack([S0 + U * (cosO * n0_ + sinO * m0_), S1 + U * (cosO * n1_ + sinO * m1_),
                       S2 + U * (cosO * n2_ + sinO * m2_)], axis=-1)
    # per pose: target frame against the shoulder X-set (w1, w2, cr12, V2)
    nw1 = _lin(n0_, w1x, n1_, w1y, n2_, w1z)
    mw1 = _lin(m0_, w1x, m1_, w1y, m2_, w1z)
    kw1 = _lin(k0_, w1x, k1_, w1y, k2_, w1z)
    nw2 = _lin(n0_, w2x, n1_, w2y, n2_, w2z)
    mw2 = _lin(m0_, w2x, m1_, w2y, m2_, w2z)
    kw2 = _lin(k0_, w2x, k1_, w2y, k2_, w2z)
    ncr = _lin(n0_, crx, n1_, cry, n2_, crz)
    mcr = _lin(m0_, crx, m1_, cry, m2_, crz)
    kcr = _lin(k0_, crx, k1_, cry, k2_, crz)
    nV = _lin(n0_, Vx, n1_, Vy, n2_, Vz)
    mV = _lin(m0_, Vx, m1_, Vy, m2_, Vz)
    kV = _lin(k0_, Vx, k1_, Vy, k2_, Vz)

    def gvec(yx: float, yy: float, yz: float) -> tuple[FloatArray, ...]:
        rx = _lin(T00, yx, T01, yy, T02, yz)
        ry = _lin(T10, yx, T11, yy, T12, yz)
        rz = _lin(T20, yx, T21, yy, T22, yz)
        return (n0_ * rx + n1_ * ry + n2_ * rz, m0_ * rx + m1_ * ry + m2_ * rz,
                k0_ * rx + k1_ * ry + k2_ * rz)

    g70, g71, g72 = gvec(y7x, y7y, y7z)
    g670, g671, g672 = gvec(y67x, y67y, y67z)
    g60, g61, g62 = gvec(y6x, y6y, y6z)
    # ---- per elbow branch, shape (2, N): elbow+ has sin(alpha) <= 0
    es = np.array([1.0, -1.0])[:, None]
    sal = -es * sal_abs
    fl = np.broadcast_to(np.asarray(base_flags, dtype=np.int64), (2, N)).copy()
    rU = r_w * cal - U
    nb = r_w * sal
    D0 = np.sqrt(rU * rU + nb * nb + h * h)
    na, nb, nc = rU / D0, nb / D0, h / D0
    na = np.broadcast_to(na, (2, N))
    nc = np.broadcast_to(nc, (2, N))
    kb = np.broadcast_to(U * h, (2, N))
    kc = -U * r_w * sal
    nk = np.sqrt(kb * kb + kc * kc)
    stretched = nk <= 1e-12 * U * max(r_w, abs(h))
    if np.any(stretched):
        nks = np.where(stretched, 1.0, nk)
        kb = np.where(stretched, 0.0, kb / nks)
        kc = np.where(stretched, es, kc / nks)
        if extras:
            fl |= np.where(stretched, _STRETCHED, 0)
    else:
        kb = kb / nk
        kc = kc / nk
    ma, mb, mc = nb * kc - nc * kb, -na * kc, na * kb
    th4 = _wrap(np.arctan2(sal, cal) - alpha0, mid3, general=True)
    ct4 = cal * ca0 + sal * sa0
    st4 = sal * ca0 - cal * sa0
    # ---- shoulder
    # with Pe0 on axis 3 the subproblem-2 target is the same for both elbows: solve once
    e_sh = slice(0, 1) if shared else slice(None)
    nae, nbe, nce, mae, mbe, mce, kbe, kce = (x[e_sh] for x in (na, nb, nc, ma, mb, mc, kb, kc))
    np_ = _lin(nae, pa, nbe, pb, nce, pc)
    mp_ = _lin(mae, pa, mbe, pb, mce, pc)
    kp_ = _lin(kbe, pb, kce, pc)
    n23 = _lin(na, qa, nb, qb, nc, qc)
    m23 = _lin(ma, qa, mb, qb, mc, qc)
    k23 = _lin(kb, qb, kc, qc)
    n2y = _lin(na, ra, nb, rb, nc, rc)
    m2y = _lin(ma, ra, mb, rb, mc, rc)
    k2y = _lin(kb, rb, kc, rc)
    n3y = _lin(na, sa, nb, sb, nc, sc)
    m3y = _lin(ma, sa, mb, sb, mc, sc)
    k3y = _lin(kb, sb, kc, sc)
    w1d = nw1 * np_ + mw1 * mp_ + kw1 * kp_
    w2d = nw2 * np_ + mw2 * mp_ + kw2 * kp_
    dc = ncr * np_ + mcr * mp_ + kcr * kp_
    dV = nV * np_ + mV * mp_ + kV * kp_
    # Eqs 15-16 (zero constants of axis-aligned arms folded away)
    al = _axpb(w1d, 1.0 / cn12, -w12 * w2p / cn12)
    be = _axpb(w1d, -w12 / cn12, w2p / cn12)
    # Eq. 17 as |d x w1|^2 / |w1 x w2|^2 - beta^2: no cancellation near the singular set
    g2 = _axpb(dc * dc + dV * dV, 1.0 / (cn12 * cn12), 0.0)
    if not _is_zero(be):
        g2 = g2 - be * be
    sh_ok = g2 >= -_ROOT_TOL
    if extras:
        fl |= np.where(sh_ok & (g2 <= _ROOT_TOL), _SH_FOLD, 0)
    ga = np.where(g2 > _ROOT_TOL, np.sqrt(np.maximum(g2, 0.0)), 0.0)
    gs = _SIGN2 * ga  # (2s, 2e, N)
    th2 = np.arctan2(_lin(al, K1, gs, K2), _lin(al, K3w, gs, K5))
    if _is_zero(be):
        th1 = np.arctan2(gs * dV, gs * dc)
    else:
        th1 = np.arctan2(be * dc + gs * dV, be * _axpb(w1d, -w12, 0.0, w2d) + gs * dc)
    near = np.abs(w1d) > 1.0 - 1e-6
    if np.any(near):
        e_i, n_i = np.nonzero(near)
        dvec = np.stack([n[n_i] * np_[e_i, n_i] + m[n_i] * mp_[e_i, n_i]
                         + kt[n_i] * kp_[e_i, n_i]
                         for n, m, kt in ((n0_, m0_, k0_), (n1_, m1_, k1_), (n2_, m2_, k2_))],
                        axis=-1)
        sing = _on_axis(vec["w"][0], dvec)
        if np.any(sing):
            e_s, n_s = e_i[sing], n_i[sing]
            t1s = q_def[n_s, 0]
            t2s = _theta_j_fixed(vec, 0, t1s, dvec[sing])
            th1[:, e_s, n_s] = t1s
            th2[:, e_s, n_s] = t2s
            if shared:
                fl[:, n_s] |= _SH_SING
            else:
                fl[e_s, n_s] |= _SH_SING
    c1, s1 = np.cos(th1), np.sin(th1)
    a230 = nw2 * n23 + mw2 * m23 + kw2 * k23
    a231 = ncr * n23 + mcr * m23 + kcr * k23
    a232 = nw1 * n23 + mw1 * m23 + kw1 * k23
    a20 = nw2 * n2y + mw2 * m2y + kw2 * k2y
    a21 = ncr * n2y + mcr * m2y + kcr * k2y
    a22 = nw1 * n2y + mw1 * m2y + kw1 * k2y
    a30 = nw2 * n3y + mw2 * m3y + kw2 * k3y
    a31 = ncr * n3y + mcr * m3y + kcr * k3y
    a32 = nw1 * n3y + mw1 * m3y + kw1 * k3y
    th3 = np.arctan2(*_sp1_args(c1, s1, w12, a230, a231, a232, a20, a21, a22, a30, a31, a32,
                                w32))
    # ---- wrist
    rna, rnb = na * ct4 + nb * st4, nb * ct4 - na * st4
    rma, rmb = ma * ct4 + mb * st4, mb * ct4 - ma * st4
    rka, rkb = kb * st4, kb * ct4
    n5 = _lin(rna, x5a, rnb, x5b, nc, x5c)
    m5 = _lin(rma, x5a, rmb, x5b, mc, x5c)
    k5 = _lin(rka, x5a, rkb, x5b, kc, x5c)
    n6 = _lin(rna, x6a, rnb, x6b, nc, x6c)
    m6 = _lin(rma, x6a, rmb, x6b, mc, x6c)
    k6 = _lin(rka, x6a, rkb, x6b, kc, x6c)
    ncw = _lin(rna, xca, rnb, xcb, nc, xcc)
    mcw = _lin(rma, xca, rmb, xcb, mc, xcc)
    kcw = _lin(rka, xca, rkb, xcb, kc, xcc)
    nvw = _lin(rna, xva, rnb, xvb, nc, xvc)
    mvw = _lin(rma, xva, rmb, xvb, mc, xvc)
    kvw = _lin(rka, xva, rkb, xvb, kc, xvc)
    w5d = n5 * g70 + m5 * g71 + k5 * g72
    w6d = n6 * g70 + m6 * g71 + k6 * g72
    dcw = ncw * g70 + mcw * g71 + kcw * g72
    dVw = nvw * g70 + mvw * g71 + kvw * g72
    al = _axpb(w5d, 1.0 / cn56, -w56 * w6p / cn56)
    be = _axpb(w5d, -w56 / cn56, w6p / cn56)
    g2 = _axpb(dcw * dcw + dVw * dVw, 1.0 / (cn56 * cn56), 0.0)
    if not _is_zero(be):
        g2 = g2 - be * be
    wr_ok = g2 >= -_ROOT_TOL
    if extras:
        fl |= np.where(wr_ok & (g2 <= _ROOT_TOL), _WR_FOLD, 0)
    ga = np.where(g2 > _ROOT_TOL, np.sqrt(np.maximum(g2, 0.0)), 0.0)
    gs = _SIGN2 * ga
    th6 = np.arctan2(_lin(al, L1, gs, L2), _lin(al, L3w, gs, L5))
    if _is_zero(be):
        th5 = np.arctan2(gs * dVw, gs * dcw)
    else:
        th5 = np.arctan2(be * dcw + gs * dVw, be * _axpb(w5d, -w56, 0.0, w6d) + gs * dcw)
    near = np.abs(w5d) > 1.0 - 1e-6
    if np.any(near):
        e_i, n_i = np.nonzero(near)
        dvec = _dw_world(vec, na[e_i, n_i], nb[e_i, n_i], nc[e_i, n_i], ma[e_i, n_i],
                         mb[e_i, n_i], mc[e_i, n_i], kb[e_i, n_i], kc[e_i, n_i],
                         ct4[e_i, n_i], st4[e_i, n_i], g70[n_i], g71[n_i], g72[n_i])
        sing = _on_axis(vec["w"][4], dvec)
        if np.any(sing):
            e_s, n_s = e_i[sing], n_i[sing]
            t5s = q_def[n_s, 4]
            t6s = _theta_j_fixed(vec, 4, t5s, dvec[sing])
            th5[:, e_s, n_s] = t5s
            th6[:, e_s, n_s] = t6s
            fl[e_s, n_s] |= _WR_SING
    b670 = n6 * g670 + m6 * g671 + k6 * g672
    b671 = ncw * g670 + mcw * g671 + kcw * g672
    b672 = n5 * g670 + m5 * g671 + k5 * g672
    b60 = n6 * g60 + m6 * g61 + k6 * g62
    b61 = ncw * g60 + mcw * g61 + kcw * g62
    b62 = n5 * g60 + m5 * g61 + k5 * g62
    c5, s5 = np.cos(th5), np.sin(th5)
    th7 = np.arctan2(*_sp1_args(c5, s5, w56, b670, b671, b672, b60, b61, b62, w6d, dcw, w5d,
                                w76))
    ok = in_reach & sh_ok & wr_ok  # (2e, N)
    W = np.stack([Wx, Wy, Wz], axis=-1) if extras else None
    th1 = np.broadcast_to(th1, (2, 2, N))
    th2 = np.broadcast_to(th2, (2, 2, N))
    th = (_wrap(th1, mid0), _wrap(th2, mid1), _wrap(th3, mid2), th4,
          _wrap(th5, mid4), _wrap(th6, mid5), _wrap(th7, mid6))
    return Components(th, ok, fl, D, in_reach, W, Pe)


class Components(NamedTuple):
    """Per-joint solution arrays of a chunk, before assembly into (N, 8, 7).

    ``theta[0..2]`` (joints 1-3) have shape (2 shoulder, 2 elbow, N), ``theta[3]``
    (2 elbow, N), ``theta[4..6]`` (2 wrist, 2 elbow, N); ``ok`` and ``flags`` (2 elbow, N).
    """

    theta: tuple
    ok: npt.NDArray[np.bool_]
    flags: npt.NDArray[np.int64]
    D: FloatArray
    in_reach: npt.NDArray[np.bool_]
    W: FloatArray
    Pe: FloatArray


def assemble(c: Components, flags: bool = True
             ) -> tuple[FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.int64] | None]:
    """q (N, 8, 7), valid (N, 8), flags (N, 8) in branch order 4 shoulder + 2 elbow + wrist."""
    th1, th2, th3, th4, th5, th6, th7 = c.theta
    N = th4.shape[1]
    qT = np.empty((7, 2, 2, 2, N))
    qT[0] = th1[:, :, None, :]
    qT[1] = th2[:, :, None, :]
    qT[2] = th3[:, :, None, :]
    qT[3] = th4[None, :, None, :]
    qT[4] = th5.transpose(1, 0, 2)[None]
    qT[5] = th6.transpose(1, 0, 2)[None]
    qT[6] = th7.transpose(1, 0, 2)[None]
    q = np.ascontiguousarray(qT.reshape(7, 8, N).transpose(2, 1, 0))
    valid = np.broadcast_to(c.ok[None, :, None, :], (2, 2, 2, N)).reshape(8, N).T
    if not flags:
        return q, np.ascontiguousarray(valid), None
    fl = np.broadcast_to(c.flags[None, :, None, :], (2, 2, 2, N)).reshape(8, N).T
    return q, np.ascontiguousarray(valid), np.ascontiguousarray(fl)


def _in_range(x: FloatArray, lo: float, hi: float) -> npt.NDArray[np.bool_]:
    return (x >= lo) & (x <= hi)


def _sq_wrapped(x: FloatArray) -> FloatArray:
    x = x - _TWO_PI * np.rint(x / _TWO_PI)
    return x * x


def select(c: Components, lower: FloatArray, upper: FloatArray, tol: float,
           respect_limits: bool, q_ref: FloatArray | None, natural: int
           ) -> tuple[FloatArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """The commanded solution per pose, without assembling every branch.

    Candidates are the valid branches (within the limits, to ``tol``, if
    ``respect_limits``); the pick is the candidate nearest to ``q_ref`` (angle-wrapped
    squared distance), or without it the natural branch if a candidate, else the
    candidate nearest to the natural branch's values. The distance and limit tests are
    sums and products of per-joint terms, evaluated on the per-joint arrays.

    Returns:
        (q, found, any_valid): q (N, 7) (rows without a candidate are undefined and are
        replaced by the caller), whether a candidate exists, whether any branch is valid.
    """
    th = c.theta
    N = th[3].shape[1]
    lo = lower - tol
    hi = upper + tol
    valid8 = np.broadcast_to(c.ok[None, :, None, :], (2, 2, 2, N))
    if respect_limits:
        sh_in = _in_range(th[0], lo[0], hi[0]) & _in_range(th[1], lo[1], hi[1]) \
            & _in_range(th[2], lo[2], hi[2])
        e_in = _in_range(th[3], lo[3], hi[3])
        wr_in = _in_range(th[4], lo[4], hi[4]) & _in_range(th[5], lo[5], hi[5]) \
            & _in_range(th[6], lo[6], hi[6])
        cand = valid8 & sh_in[:, :, None, :] & e_in[None, :, None, :] \
            & wr_in.transpose(1, 0, 2)[None]
    else:
        cand = valid8
    cand = cand.reshape(8, N)
    ns, ne, nw = natural >> 2, (natural >> 1) & 1, natural & 1
    ar = np.arange(N)

    def dist_to(ref: tuple, rows: npt.NDArray[np.intp] | slice) -> FloatArray:
        """Squared wrapped distance (8, M) of every branch to ref (7 arrays (M,))."""
        d1 = (_sq_wrapped(th[0][:, :, rows] - ref[0])
              + _sq_wrapped(th[1][:, :, rows] - ref[1])
              + _sq_wrapped(th[2][:, :, rows] - ref[2]))
        d4 = _sq_wrapped(th[3][:, rows] - ref[3])
        d5 = (_sq_wrapped(th[4][:, :, rows] - ref[4])
              + _sq_wrapped(th[5][:, :, rows] - ref[5])
              + _sq_wrapped(th[6][:, :, rows] - ref[6]))
        return (d1[:, :, None, :] + d4[None, :, None, :] + d5.transpose(1, 0, 2)[None]).reshape(
            8, -1)

    if q_ref is None:
        nat_ok = cand[natural]
        other = np.flatnonzero(~nat_ok)
        if 8 * len(other) > N:
            # many rows without the natural branch: the distances of every row (no gathers)
            ref = (th[0][ns, ne], th[1][ns, ne], th[2][ns, ne], th[3][ne], th[4][nw, ne],
                   th[5][nw, ne], th[6][nw, ne])
            dist = np.where(cand, dist_to(ref, slice(None)), np.inf)
            idx = np.where(nat_ok, natural, np.argmin(dist, axis=0))
        else:
            idx = np.full(N, natural, dtype=np.intp)
            if len(other):
                ref = (th[0][ns, ne, other], th[1][ns, ne, other], th[2][ns, ne, other],
                       th[3][ne, other], th[4][nw, ne, other], th[5][nw, ne, other],
                       th[6][nw, ne, other])
                dist = np.where(cand[:, other], dist_to(ref, other), np.inf)
                idx[other] = np.argmin(dist, axis=0)
    else:
        dist = np.where(cand, dist_to(tuple(q_ref.T), slice(None)), np.inf)
        idx = np.argmin(dist, axis=0)
    s, e, w = idx >> 2, (idx >> 1) & 1, idx & 1
    q = np.stack([th[0][s, e, ar], th[1][s, e, ar], th[2][s, e, ar], th[3][e, ar],
                  th[4][w, e, ar], th[5][w, e, ar], th[6][w, e, ar]], axis=-1)
    found = cand[idx, ar]
    # snap values within tol outside a limit onto it, for in-limit selections
    in_lim = np.all((q >= lo) & (q <= hi), axis=1) & found
    np.clip(q, lower, upper, out=q, where=in_lim[:, None])
    return q, found, c.ok.any(axis=0)


def poses_ok(T: FloatArray, tol: float = 1e-6) -> bool:
    """Fast vectorised version of the checks of ``_validate.poses`` on (N, 4, 4) arrays.

    True when every pose is finite, has an orthonormal rotation with det > 0 and the last
    row 0 0 0 1 (tolerance ``tol``, as ``_validate.poses``); False means: call
    ``_validate.poses`` for the error.
    """
    if not np.isfinite(T).all():
        return False
    # columns of R as contiguous (3, N) rows: the same products, on unit-stride data
    c0, c1, c2 = np.ascontiguousarray(T[:, :3, :3].transpose(2, 1, 0))

    def dot(a: FloatArray, b: FloatArray) -> FloatArray:
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    bad = np.abs(dot(c0, c0) - 1.0) > tol
    bad |= np.abs(dot(c1, c1) - 1.0) > tol
    bad |= np.abs(dot(c2, c2) - 1.0) > tol
    bad |= np.abs(dot(c0, c1)) > tol
    bad |= np.abs(dot(c0, c2)) > tol
    bad |= np.abs(dot(c1, c2)) > tol
    det = (c0[0] * (c1[1] * c2[2] - c1[2] * c2[1])
           - c0[1] * (c1[0] * c2[2] - c1[2] * c2[0])
           + c0[2] * (c1[0] * c2[1] - c1[1] * c2[0]))
    bad |= det < 0.0
    l0, l1, l2, l3 = np.ascontiguousarray(T[:, 3, :].T)
    bad |= (np.abs(l0) > tol) | (np.abs(l1) > tol) | (np.abs(l2) > tol)
    bad |= np.abs(l3 - 1.0) > tol
    return not bool(bad.any())


def _on_axis(w: tuple, d: FloatArray) -> npt.NDArray[np.bool_]:
    c = np.cross(np.asarray(w), d)
    return np.einsum("ni,ni->n", c, c) <= _AXIS_TOL2 * np.einsum("ni,ni->n", d, d)


def _rot(w: FloatArray, ct: FloatArray, st: FloatArray, x: FloatArray) -> FloatArray:
    k = (1.0 - ct) * (x @ w)
    return ct[:, None] * x + st[:, None] * np.cross(w, x) + k[:, None] * w


def _theta_j_fixed(vec: dict, i: int, theta_i: FloatArray, d: FloatArray) -> FloatArray:
    """Subproblem 2 with theta_i fixed (target on axis i): theta_j by subproblem 1."""
    w = vec["w"]
    wi, wj = np.asarray(w[i]), np.asarray(w[i + 1])
    p = np.asarray(vec["p"] if i == 0 else w[6])
    cb = _rot(wi, np.cos(theta_i), -np.sin(theta_i), d)
    wjp = float(wj @ p)
    return np.arctan2(cb @ np.cross(wj, p), cb @ p - wjp * (cb @ wj))


def _dw_world(vec: dict, na, nb, nc, ma, mb, mc, kb, kc, ct4, st4, g0, g1, g2) -> FloatArray:
    """d_w = R567 w7 = R4^T F0 (G w7) in the world, for a subset of (elbow, pose) pairs."""
    y, z, w4 = (np.asarray(vec["y"]), np.asarray(vec["z"]), np.asarray(vec["w"][3]))
    la = na * g0 + ma * g1
    lb = nb * g0 + mb * g1 + kb * g2
    lc = nc * g0 + mc * g1 + kc * g2
    ra, rb = la * ct4 + lb * st4, lb * ct4 - la * st4
    return ra[:, None] * y + rb[:, None] * z + lc[:, None] * w4
