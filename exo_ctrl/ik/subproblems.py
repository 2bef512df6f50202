"""Paden-Kahan subproblems 1, 2 and 3, batched over a leading axis (Kim & Rosen 2015, Eqs 9-19).

A revolute joint with unit axis w through a point r rotates a point x to
r + Rot(w, theta) (x - r). The closed-form IK is built from three questions:

- **Subproblem 1** (Eqs 9-12): rotate p about one axis onto d; one theta,
  theta = atan2(w . (u x v), u . v) with u, v the parts of p - r, d - r normal to w.
- **Subproblem 2** (Eqs 13-19): rotate p about w_j, then about w_i (axes meeting
  in r), onto d. The intermediate point is Pg = r + alpha w_i + beta w_j
  +- gamma (w_i x w_j) (Eq. 14), so there are 0, 1 or 2 solutions as gamma^2
  (Eq. 17) is negative, zero or positive; each is then two subproblems 1
  (Eqs 18-19).
- **Subproblem 3** (the distance subproblem): rotate p about w until it is at
  distance delta from q; 0, 1 or 2 solutions. The elbow of an arm whose elbow
  axis is not normal to the forearm needs it.

Every function accepts one problem (vectors of shape (3,)) or a batch (N, 3);
axes may be shared (3,) or per row (N, 3). Results always carry the batch axis
(N = 1 for a single problem). Degenerate and unsolvable cases get defined,
finite values and a flag or count; nothing returns NaN.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl._jit import jit
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Relative tolerance on gamma^2 (Eq. 17) and on the cosine of subproblem 3 below which the
#: two solutions are taken as one (the count is 1) rather than none.
ROOT_TOLERANCE = 1e-12
#: A point closer than this (relative to its distance from r) to an axis is taken as on it.
ON_AXIS_TOLERANCE = 1e-12


class Subproblem2Solution(NamedTuple):
    """The solutions of subproblem 2, columns ordered (+, -) as the sign of Eq. 14.

    Attributes:
        theta_i: Angle about the second (outer) axis w_i [rad], shape (N, 2).
        theta_j: Angle about the first (inner) axis w_j [rad], shape (N, 2).
        count: Number of distinct real solutions, 0, 1 or 2, shape (N,). With 1 both
            columns are equal; with 0 both hold the nearest approach (gamma = 0).
        singular: theta_i is undetermined (the intermediate point lies on w_i, so the
            target does too); it was set to ``default_i``, shape (N,).
    """

    theta_i: FloatArray
    theta_j: FloatArray
    count: IntArray
    singular: BoolArray


class Subproblem3Solution(NamedTuple):
    """The solutions of subproblem 3, columns theta0 + acos(.) and theta0 - acos(.).

    Attributes:
        theta: Rotation angles [rad], shape (N, 2).
        count: Number of distinct real solutions, 0, 1 or 2, shape (N,). With 0 both
            columns hold the angle of nearest (or farthest) approach.
        degenerate: p or q lies on the axis: the distance does not depend on theta
            (theta = 0 is returned), shape (N,).
    """

    theta: FloatArray
    count: IntArray
    degenerate: BoolArray


def _vec(x: npt.ArrayLike, name: str) -> FloatArray:
    arr, _ = _validate.vectors(x, name, 3)
    return arr


def _axis(w: npt.ArrayLike, name: str) -> FloatArray:
    arr = _vec(w, name)
    norm = np.linalg.norm(arr, axis=1)
    if np.any(np.abs(norm - 1.0) > 1e-9):
        i = int(np.argmax(np.abs(norm - 1.0) > 1e-9))
        raise InvalidInputError(f"{name} must be a unit vector, row {i} has norm {norm[i]:.12g}",
                                name=name, value=w)
    return arr / norm[:, None]


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", a, b)


def rotate(w: FloatArray, theta: npt.ArrayLike, x: FloatArray) -> FloatArray:
    """Rotate vectors x about unit axes w through the origin by theta (Rodrigues).

    Args:
        w: Unit axes, shape (3,) or (..., 3).
        theta: Angles [rad], broadcastable to x's leading shape.
        x: Vectors, shape (..., 3).

    Returns:
        The rotated vectors, shape of x (broadcast).
    """
    th = np.asarray(theta, dtype=np.float64)
    c = np.cos(th)[..., None]
    s = np.sin(th)[..., None]
    w = np.asarray(w, dtype=np.float64)
    return c * x + s * np.cross(w, x) + ((1.0 - c[..., 0]) * _dot(w, x))[..., None] * w


@jit
def sp1_kernel(w: tuple[float, float, float], u: tuple[float, float, float],
               v: tuple[float, float, float], default: float) -> tuple[float, bool]:
    """Subproblem 1 on one pair of vectors (origin on the axis), compiled (Eqs 9-12).

    theta = atan2(w . (u x v), u . v - (w . u)(w . v)): the angle about the unit axis w
    that turns u onto v (their parts normal to w). ``default`` and True where u or v lies
    on the axis (every theta fits).
    """
    wu = w[0] * u[0] + w[1] * u[1] + w[2] * u[2]
    wv = w[0] * v[0] + w[1] * v[1] + w[2] * v[2]
    cx = u[1] * v[2] - u[2] * v[1]
    cy = u[2] * v[0] - u[0] * v[2]
    cz = u[0] * v[1] - u[1] * v[0]
    y = w[0] * cx + w[1] * cy + w[2] * cz
    x = u[0] * v[0] + u[1] * v[1] + u[2] * v[2] - wu * wv
    # squared distances from the axis, |w x u|^2 and |w x v|^2, without cancellation
    ax, ay, az = w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]
    bx, by, bz = w[1] * v[2] - w[2] * v[1], w[2] * v[0] - w[0] * v[2], w[0] * v[1] - w[1] * v[0]
    nu = ax * ax + ay * ay + az * az
    nv = bx * bx + by * by + bz * bz
    scale = max(u[0] * u[0] + u[1] * u[1] + u[2] * u[2], v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    tol2 = ON_AXIS_TOLERANCE * ON_AXIS_TOLERANCE * scale
    if nu <= tol2 or nv <= tol2:
        return default, True
    return math.atan2(y, x), False


@jit
def _sp1_rows(w: FloatArray, u: FloatArray, v: FloatArray, default: FloatArray,
              theta: FloatArray, degenerate: BoolArray) -> None:
    for i in range(u.shape[0]):
        theta[i], degenerate[i] = sp1_kernel((w[i, 0], w[i, 1], w[i, 2]),
                                             (u[i, 0], u[i, 1], u[i, 2]),
                                             (v[i, 0], v[i, 1], v[i, 2]), default[i])


def _sp1(w: FloatArray, u: FloatArray, v: FloatArray, default: npt.ArrayLike = 0.0
         ) -> tuple[FloatArray, BoolArray]:
    """Subproblem 1 on vectors (origin on the axis), broadcasting; no validation."""
    w, u, v = np.broadcast_arrays(np.asarray(w, dtype=np.float64), u, v)
    shape = u.shape[:-1]
    d = np.broadcast_to(np.asarray(default, dtype=np.float64), shape)
    theta = np.empty(shape)
    deg = np.empty(shape, dtype=bool)
    _sp1_rows(np.array(w.reshape(-1, 3)), np.array(u.reshape(-1, 3)),
              np.array(v.reshape(-1, 3)), np.array(d.reshape(-1)), theta.reshape(-1),
              deg.reshape(-1))
    return theta, deg


def subproblem1(w: npt.ArrayLike, p: npt.ArrayLike, d: npt.ArrayLike,
                r: npt.ArrayLike = (0.0, 0.0, 0.0)) -> tuple[FloatArray, BoolArray]:
    """Subproblem 1: the angle that rotates p about the axis (w, r) onto d (Eqs 9-12).

    theta = atan2(w . (u x v), u . v), with u and v the components of p - r and
    d - r normal to w (Eqs 11-12). If d is not exactly reachable (different height
    along w or different distance from the axis) this is the angle that brings p
    closest to d.

    Args:
        w: Unit axis direction, shape (3,) or (N, 3).
        p: Point to rotate [m], shape (3,) or (N, 3).
        d: Desired point [m], shape (3,) or (N, 3).
        r: A point on the axis [m], shape (3,) or (N, 3).

    Returns:
        (theta, degenerate): theta [rad] in (-pi, pi], shape (N,); degenerate (N,) is
        true where p or d lies on the axis (every theta fits; theta = 0 is returned).

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, or w not unit.
    """
    wa = _axis(w, "w")
    pa, da, ra = _vec(p, "p"), _vec(d, "d"), _vec(r, "r")
    n = max(len(wa), len(pa), len(da), len(ra))
    theta, deg = _sp1(wa, pa - ra, da - ra)
    return np.broadcast_to(theta, (n,)).copy(), np.broadcast_to(deg, (n,)).copy()


def _sp2(wi: FloatArray, wj: FloatArray, u: FloatArray, v: FloatArray,
         default_i: npt.ArrayLike = 0.0) -> Subproblem2Solution:
    """Subproblem 2 on vectors (origin at the axes' intersection), broadcasting."""
    w = _dot(wi, wj)
    cross = np.cross(wi, wj)
    cn2 = _dot(cross, cross)  # = 1 - w^2
    wju = _dot(wj, u)
    wiv = _dot(wi, v)
    alpha = (wiv - w * wju) / cn2  # Eq. 15
    beta = (wju - w * wiv) / cn2  # Eq. 16
    uu = _dot(u, u)
    g2 = (uu - alpha * alpha - beta * beta - 2.0 * alpha * beta * w) / cn2  # Eq. 17
    tol = ROOT_TOLERANCE * uu
    count = np.where(g2 > tol, 2, np.where(g2 >= -tol, 1, 0))
    gamma = np.sqrt(np.maximum(g2, 0.0))
    base = alpha[..., None] * wi + beta[..., None] * wj
    sign = np.array([1.0, -1.0])
    # Pg - r for the two signs of Eq. 14, shape (..., 2, 3)
    c = base[..., None, :] + (sign * gamma[..., None])[..., None] * cross[..., None, :]
    # theta_i undetermined when the target lies on w_i (then so does Pg).
    vv = _dot(v, v)
    wxv = np.cross(wi, v)
    singular = _dot(wxv, wxv) <= (ON_AXIS_TOLERANCE**2) * np.maximum(vv, uu)
    di = np.broadcast_to(np.asarray(default_i, dtype=np.float64), singular.shape)
    th_j, _ = _sp1(wj[..., None, :] if wj.ndim > 1 else wj, u[..., None, :], c)  # Eq. 19
    th_i, _ = _sp1(wi[..., None, :] if wi.ndim > 1 else wi, c, v[..., None, :])  # Eq. 18
    if np.any(singular):
        # theta_i free: take the default and rotate p onto R_i(-default) d about w_j.
        v_back = rotate(wi, -di, v)
        th_j_s, _ = _sp1(wj, u, v_back)
        th_i = np.where(singular[..., None], di[..., None], th_i)
        th_j = np.where(singular[..., None], th_j_s[..., None], th_j)
    return Subproblem2Solution(th_i, th_j, count, singular)


def subproblem2(w_i: npt.ArrayLike, w_j: npt.ArrayLike, p: npt.ArrayLike, d: npt.ArrayLike,
                r: npt.ArrayLike = (0.0, 0.0, 0.0), *,
                default_i: npt.ArrayLike = 0.0) -> Subproblem2Solution:
    """Subproblem 2: angles with Rot_i(theta_i) Rot_j(theta_j) p = d, axes meeting in r (Eqs 13-19).

    p is rotated about w_j first, then about w_i. Pg = r + alpha w_i + beta w_j
    +- gamma (w_i x w_j) (Eqs 14-17), then theta_j rotates p onto Pg and theta_i
    Pg onto d (Eqs 18-19). The 0 / 1 / 2 cases of Eq. 14 are reported in
    ``count``; column 0 is the + sign, column 1 the - sign.

    Args:
        w_i: Unit direction of the outer axis (applied last), shape (3,) or (N, 3).
        w_j: Unit direction of the inner axis (applied first), shape (3,) or (N, 3);
            not parallel to w_i.
        p: Point to rotate [m], shape (3,) or (N, 3).
        d: Desired point [m], shape (3,) or (N, 3).
        r: Intersection point of the axes [m], shape (3,) or (N, 3).
        default_i: theta_i [rad] to use where it is undetermined (d - r along w_i),
            scalar or shape (N,).

    Returns:
        :class:`Subproblem2Solution` with arrays of batch size N.

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, axes not unit or parallel.
    """
    wi, wj = _axis(w_i, "w_i"), _axis(w_j, "w_j")
    cr = np.linalg.norm(np.cross(wi, wj), axis=1)
    if np.any(cr < 1e-9):
        raise InvalidInputError("subproblem 2 needs non-parallel axes w_i and w_j",
                                name="w_i", value=w_i)
    pa, da, ra = _vec(p, "p"), _vec(d, "d"), _vec(r, "r")
    di = _validate.as_float_array(default_i, "default_i")
    _validate.check_finite(di, "default_i")
    n = max(len(wi), len(wj), len(pa), len(da), len(ra))
    wi = wi[0] if len(wi) == 1 else wi
    wj = wj[0] if len(wj) == 1 else wj
    u = np.broadcast_to(pa - ra, (n, 3))
    v = np.broadcast_to(da - ra, (n, 3))
    sol = _sp2(wi, wj, u, v, np.broadcast_to(di, (n,)))
    return Subproblem2Solution(*(np.broadcast_to(a, (n, 2) if a.ndim == 2 else (n,)).copy()
                                 for a in sol))


def subproblem3(w: npt.ArrayLike, p: npt.ArrayLike, q: npt.ArrayLike, delta: npt.ArrayLike,
                r: npt.ArrayLike = (0.0, 0.0, 0.0)) -> Subproblem3Solution:
    """Subproblem 3: angles that put p, rotated about (w, r), at distance delta from q.

    With u, v the parts of p - r, q - r normal to w and h = w . (p - q), the
    distance satisfies |Rot(theta) p - q|^2 = h^2 + |u|^2 + |v|^2
    - 2 |u| |v| cos(theta - theta0), theta0 the angle from u to v (subproblem 1), so
    theta = theta0 +- acos((|u|^2 + |v|^2 + h^2 - delta^2) / (2 |u| |v|)).

    Args:
        w: Unit axis direction, shape (3,) or (N, 3).
        p: Point to rotate [m], shape (3,) or (N, 3).
        q: Point to keep the distance from [m], shape (3,) or (N, 3).
        delta: Desired distance [m], >= 0, scalar or shape (N,).
        r: A point on the axis [m], shape (3,) or (N, 3).

    Returns:
        :class:`Subproblem3Solution` with arrays of batch size N.

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, w not unit, delta < 0.
    """
    wa = _axis(w, "w")
    pa, qa, ra = _vec(p, "p"), _vec(q, "q"), _vec(r, "r")
    dl = _validate.as_float_array(delta, "delta")
    _validate.check_finite(dl, "delta")
    if np.any(dl < 0.0):
        raise InvalidInputError("delta must be a distance >= 0 m", name="delta", value=delta)
    n = max(len(wa), len(pa), len(qa), len(ra), dl.size)
    u = pa - ra
    v = qa - ra
    wu, wv = _dot(wa, u), _dot(wa, v)
    nu2 = np.maximum(_dot(u, u) - wu * wu, 0.0)
    nv2 = np.maximum(_dot(v, v) - wv * wv, 0.0)
    theta0, deg = _sp1(wa, u, v)
    h = wu - wv
    den = 2.0 * np.sqrt(nu2 * nv2)
    num = nu2 + nv2 + h * h - dl * dl
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(deg, 0.0, num / np.where(deg, 1.0, den))
    tol = ROOT_TOLERANCE
    count = np.where(np.abs(c) < 1.0 - tol, 2, np.where(np.abs(c) <= 1.0 + tol, 1, 0))
    # the distance is then theta-independent: solvable iff it already matches
    scale = np.maximum(nu2 + nv2 + h * h, dl * dl)
    count = np.where(deg, np.where(np.abs(num) <= tol * np.maximum(scale, 1e-300), 1, 0), count)
    a = np.arccos(np.clip(c, -1.0, 1.0))
    a = np.where(deg, 0.0, a)
    theta = np.stack([theta0 + a, theta0 - a], axis=-1)
    theta = theta - 2.0 * np.pi * np.ceil((theta - np.pi) / (2.0 * np.pi))
    return Subproblem3Solution(np.broadcast_to(theta, (n, 2)).copy(),
                               np.broadcast_to(count, (n,)).copy(),
                               np.broadcast_to(deg, (n,)).copy())
