"""Small shared math, each formula once: the angle wrap, the swivel frame, the swivel gradient.

Compiled kernels (numba, :mod:`exo_ctrl._jit`) on plain floats and 3-tuples, called
from the other kernels (IK, feasible arcs) and, through thin wrappers, from the
controller, the QP IK and :mod:`exo_ctrl.swivel`:

- :func:`wrap`: an angle into (-pi, pi] - the one convention of the package (pi is
  inside, -pi is not); :func:`wrap_about` into (mid - pi, mid + pi].
- :func:`swivel_frame`: the elbow-circle frame (n, u, v) of Eqs 1-2 with its two
  fallbacks (wrist on the shoulder: n = a; n along a: the reference a replaced by
  :func:`fallback_reference`).
- :func:`swivel_gradient`: phi (Eq. 6 inverted) and its gradients with respect to
  the elbow and wrist centres.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exo_ctrl._jit import jit

FloatArray = npt.NDArray[np.float64]

TWO_PI = 2.0 * math.pi
#: |n . a| above which the swivel angle is flagged ill-conditioned (about 18 deg from a).
ILL_CONDITIONED_COS = 0.95
#: |a - (a.n) n| below which the swivel frame uses the fallback reference.
EPS_PARALLEL = 1e-9
#: [m] shoulder-wrist distance below which the wrist is on the shoulder (n = a).
EPS_LENGTH = 1e-12
#: [m] distance of the elbow from the shoulder-wrist axis below which phi is undefined.
EPS_ON_AXIS = 1e-12

# swivel flags, the values of exo_ctrl.swivel.SwivelFlag (which is built from these)
AXIS_ALONG_DOWN = 1
ILL_CONDITIONED = 2
WRIST_AT_SHOULDER = 4
STRETCHED = 8
UNREACHABLE = 16
ELBOW_ON_AXIS = 32


# --- angle wrap -------------------------------------------------------------------


@jit
def wrap(x: float) -> float:
    """``x`` [rad] wrapped into (-pi, pi]: pi stays pi, -pi becomes pi."""
    if -math.pi < x <= math.pi:
        return x
    return x - TWO_PI * math.ceil((x - math.pi) / TWO_PI)


@jit
def wrap_about(x: float, mid: float) -> float:
    """``x`` [rad] wrapped into (mid - pi, mid + pi]; unchanged when already inside."""
    d = x - mid
    if -math.pi < d <= math.pi:
        return x
    return mid + d - TWO_PI * math.ceil((d - math.pi) / TWO_PI)


def wrap_angle(x: npt.ArrayLike) -> float | FloatArray:
    """Angles wrapped into (-pi, pi] [rad] (pi stays pi, -pi becomes pi).

    Args:
        x: Angle(s) [rad], a float or an array of any shape.

    Returns:
        A float for a scalar input, else an array of the input's shape.
    """
    if isinstance(x, float | int):
        y = math.remainder(float(x), TWO_PI)  # in [-pi, pi]
        return math.pi if y == -math.pi else y
    a = np.asarray(x, dtype=np.float64)
    y = a - TWO_PI * np.ceil((a - math.pi) / TWO_PI)
    y = np.where(y <= -math.pi, y + TWO_PI, y)  # rounding at the lower end
    return float(y) if y.ndim == 0 else y


# --- arctangent ------------------------------------------------------------------

# Cephes' atan (S. L. Moshier): a rational P(z)/Q(z) in z = x^2 on [0, 0.66] after range
# reduction, relative error ~2e-16; compiled inline it costs a few ns against ~40 ns for
# libm's atan2, which dominates the IK kernel (about 20 arctangents per pose).
_ATAN_P = (-8.750608600031904122785e-01, -1.615753718733365076637e+01,
           -7.500855792314704667340e+01, -1.228866684490136173410e+02,
           -6.485021904942025371773e+01)
_ATAN_Q = (2.485846490142306297962e+01, 1.650270098316988542046e+02,
           4.328810604912902668951e+02, 4.853903996359136964868e+02,
           1.945506571482613964425e+02)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 = PIO2 + MOREBITS in double-double


@jit
def atan2(y: float, x: float) -> float:
    """atan2(y, x) in [-pi, pi] as libm's (signed zeros included), for finite y and x.

    Branch-free (selects only): t = min / max of |x|, |y| in [0, 1], reduced to
    (t - 1) / (t + 1) above 0.66, then Cephes' rational approximation. Agrees with
    ``math.atan2`` to a few units in the last place (tests/test_geometry.py).
    """
    P0, P1, P2, P3, P4 = _ATAN_P
    Q0, Q1, Q2, Q3, Q4 = _ATAN_Q
    ax, ay = abs(x), abs(y)
    mx, mn = max(ax, ay), min(ax, ay)
    t = mn / max(mx, 1e-300)
    big = t > 0.66
    u = (t - 1.0) / (t + 1.0)
    v = u if big else t
    z = v * v
    p = (((P0 * z + P1) * z + P2) * z + P3) * z + P4
    q = ((((z + Q0) * z + Q1) * z + Q2) * z + Q3) * z + Q4
    r = v * (z * p / q) + v
    r = (0.25 * math.pi + (r + 0.5 * _MOREBITS)) if big else r
    r = (0.5 * math.pi - r) if ay > ax else r
    r = (math.pi - r) if math.copysign(1.0, x) < 0.0 else r
    return -r if math.copysign(1.0, y) < 0.0 else r


@jit
def rotation_columns_ok(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float,
                        c0: float, c1: float, c2: float, tol: float) -> bool:
    """Whether columns a, b, c are orthonormal to ``tol`` and right-handed (det >= 0).

    Every comparison is written so that a NaN or an infinity fails it (a non-finite
    entry makes its column's norm non-finite). The one rotation check of the IK kernel's
    ``pose_ok`` and of ``exo_ctrl._validate.pose`` (which calls its ``py_func``).
    """
    return bool(abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0) <= tol
                and abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0) <= tol
                and abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0) <= tol
                and abs(a0 * b0 + a1 * b1 + a2 * b2) <= tol
                and abs(a0 * c0 + a1 * c1 + a2 * c2) <= tol
                and abs(b0 * c0 + b1 * c1 + b2 * c2) <= tol
                and ((a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1
                     + (a0 * b1 - a1 * b0) * c2) >= 0.0)


# --- the swivel frame (Eqs 1-2) -----------------------------------------------------


@jit
def fallback_reference(a: tuple[float, float, float]) -> tuple[float, float, float]:
    """The unit world axis least aligned with ``a`` (unit), made normal to ``a``."""
    ax, ay, az = abs(a[0]), abs(a[1]), abs(a[2])
    if ax <= ay and ax <= az:
        e = (1.0, 0.0, 0.0)
    elif ay <= az:
        e = (0.0, 1.0, 0.0)
    else:
        e = (0.0, 0.0, 1.0)
    ea = e[0] * a[0] + e[1] * a[1] + e[2] * a[2]
    bx, by, bz = e[0] - ea * a[0], e[1] - ea * a[1], e[2] - ea * a[2]
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    return (bx / nb, by / nb, bz / nb)


@jit
def swivel_frame(S: tuple[float, float, float], W: tuple[float, float, float],
                 a: tuple[float, float, float]) -> tuple:
    """The elbow-circle frame of Eqs 1-2 with its fallbacks.

    n = (W - S) / |W - S| (a when the wrist is on the shoulder), u = the reference
    a' projected normal to n and normalised, v = n x u, where a' = ``a`` or, when n is
    along ``a`` (|a - (a.n) n| < EPS_PARALLEL), :func:`fallback_reference` of ``a``.

    Args:
        S: Shoulder centre [m].  W: Wrist centre [m].  a: Unit reference ("down").

    Returns:
        (n, u, v, D, an, bn, flags): three unit 3-tuples; D = |W - S| [m]; an = a'.n
        and bn = |a' - (a'.n) n| for the reference actually used; swivel flag bits.
    """
    dx, dy, dz = W[0] - S[0], W[1] - S[1], W[2] - S[2]
    flags = 0
    D = math.sqrt(dx * dx + dy * dy + dz * dz)
    if D < EPS_LENGTH:
        nx, ny, nz = a[0], a[1], a[2]
        flags |= WRIST_AT_SHOULDER
    else:
        nx, ny, nz = dx / D, dy / D, dz / D
    an = a[0] * nx + a[1] * ny + a[2] * nz
    if abs(an) > ILL_CONDITIONED_COS:
        flags |= ILL_CONDITIONED
    ux, uy, uz = a[0] - an * nx, a[1] - an * ny, a[2] - an * nz
    bn = math.sqrt(ux * ux + uy * uy + uz * uz)
    if bn < EPS_PARALLEL:
        b = fallback_reference(a)
        an = b[0] * nx + b[1] * ny + b[2] * nz
        ux, uy, uz = b[0] - an * nx, b[1] - an * ny, b[2] - an * nz
        bn = math.sqrt(ux * ux + uy * uy + uz * uz)
        flags |= AXIS_ALONG_DOWN
    ux, uy, uz = ux / bn, uy / bn, uz / bn
    v = (ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux)
    return (nx, ny, nz), (ux, uy, uz), v, D, an, bn, flags


@jit
def swivel_from_frame(S: tuple[float, float, float], E: tuple[float, float, float],
                      u: tuple[float, float, float], v: tuple[float, float, float]
                      ) -> tuple[float, int]:
    """phi = atan2((E - S) . v, (E - S) . u) in (-pi, pi], and ELBOW_ON_AXIS when undefined."""
    wx, wy, wz = E[0] - S[0], E[1] - S[1], E[2] - S[2]
    x = wx * u[0] + wy * u[1] + wz * u[2]
    y = wx * v[0] + wy * v[1] + wz * v[2]
    if math.sqrt(x * x + y * y) <= EPS_ON_AXIS * max(1.0, math.sqrt(wx * wx + wy * wy + wz * wz)):
        return 0.0, ELBOW_ON_AXIS
    return wrap(atan2(y, x)), 0


@jit
def swivel_point(S: tuple[float, float, float], E: tuple[float, float, float],
                 W: tuple[float, float, float], a: tuple[float, float, float]
                 ) -> tuple[float, int]:
    """Swivel angle (Eq. 6 inverted) of one elbow position, and the swivel flag bits."""
    _n, u, v, _D, _an, _bn, flags = swivel_frame(S, W, a)
    phi, f = swivel_from_frame(S, E, u, v)
    return phi, flags | f


# --- the swivel gradient ------------------------------------------------------------


@jit
def swivel_gradient(S: tuple[float, float, float], E: tuple[float, float, float],
                    W: tuple[float, float, float], a: tuple[float, float, float]) -> tuple:
    """phi (Eq. 6 inverted), the elbow's distance r from the axis, r d(phi)/dE, r d(phi)/dW.

    The shoulder S is fixed. With w = E - S, d = W - S, n = d / |d|, the reference
    u = b / |b|, b = a - (a.n) n, v = n x u and x = w.u, y = w.v, z = w.n,
    r^2 = x^2 + y^2, phi = atan2(y, x) and

        d(phi)/dE = t / r^2,       t = x v - y u   (t / r is the unit tangent of the circle)
        d(phi)/dW = (-z t / r^2 + (a.n) / |b| v) / |d|,

    the second term from the turn of the reference u about n when n moves
    (du = -(u.dn) n - (a.n)/|b| (v.dn) v). Where n is along a, the fallback reference
    of :func:`swivel_frame` replaces a in both.

    Returns:
        (phi [rad], r [m], r d(phi)/dE, r d(phi)/dW, defined): the gradients (3-tuples,
        world axes) scaled by r, which keeps them bounded as the arm stretches
        (|r d(phi)/dE| = 1); phi = 0, r = 0, zero gradients and ``defined`` False when the
        elbow is on the shoulder-wrist axis (r <= EPS_ON_AXIS) or the wrist on the shoulder.
    """
    _n, u, v, D, c, beta, _flags = swivel_frame(S, W, a)
    n = _n
    wx, wy, wz = E[0] - S[0], E[1] - S[1], E[2] - S[2]
    x = wx * u[0] + wy * u[1] + wz * u[2]
    y = wx * v[0] + wy * v[1] + wz * v[2]
    z = wx * n[0] + wy * n[1] + wz * n[2]
    r2 = x * x + y * y
    zero = (0.0, 0.0, 0.0)
    if r2 <= EPS_ON_AXIS * EPS_ON_AXIS or D < EPS_LENGTH:
        return 0.0, 0.0, zero, zero, False
    r = math.sqrt(r2)
    tx, ty, tz = (x * v[0] - y * u[0]) / r, (x * v[1] - y * u[1]) / r, (x * v[2] - y * u[2]) / r
    k = r * c / beta
    gW = ((k * v[0] - z * tx) / D, (k * v[1] - z * ty) / D, (k * v[2] - z * tz) / D)
    return wrap(atan2(y, x)), r, (tx, ty, tz), gW, True


@jit
def swivel_frame_spin(S: tuple[float, float, float], W: tuple[float, float, float],
                      W_dot: tuple[float, float, float], a: tuple[float, float, float]
                      ) -> float:
    """The swivel rate that the reference frame alone adds as the wrist moves [rad/s].

    Carry the arm triangle with the shoulder-wrist axis n without any turn about n (the
    smallest rotation that moves n; the elbow keeps its place relative to n). Its swivel
    still changes, because the reference u of Eq. 2 turns about n when n moves: by

        phi' = (a.n) / |b| (v . W') / |d|,    b = a - (a.n) n,  d = W - S,

    the second term of :func:`swivel_gradient`'s d(phi)/dW dotted with W'. It grows as
    1 / sin of the angle between n and a (n near straight down or straight up, e.g. the
    hand above the shoulder), where the swivel coordinate spins while the elbow hardly
    moves. Zero where the wrist is on the shoulder.
    """
    _n, _u, v, D, c, beta, _flags = swivel_frame(S, W, a)
    if D < EPS_LENGTH:
        return 0.0
    return c / beta * (v[0] * W_dot[0] + v[1] * W_dot[1] + v[2] * W_dot[2]) / D


def swivel_gradient_floats(p_shoulder: tuple[float, float, float],
                           p_elbow: tuple[float, float, float],
                           p_wrist: tuple[float, float, float],
                           down: tuple[float, float, float]) -> tuple:
    """:func:`swivel_gradient` called from Python with float 3-tuples (inputs not validated)."""
    return swivel_gradient(p_shoulder, p_elbow, p_wrist, down)
