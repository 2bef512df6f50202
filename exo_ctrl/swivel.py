"""Elbow circle and swivel angle (Kim & Rosen 2015, Eqs 1-6), pure numpy and batched.

The shoulder S, elbow E and wrist W form a triangle with sides U = |E - S| and
L = |W - E|. For a wrist position the elbow can only swing on a circle about
the shoulder-wrist axis n = (W - S)/|W - S| (Eq. 1). The circle's frame is
u, the reference vector a ("down") projected normal to n (Eq. 2), and
v = n x u; its centre is Pc = S + U cos(Omega) n and its radius R = U sin(Omega)
(Eqs 3-4), where the angle at the shoulder satisfies
cos(Omega) = (U^2 + D^2 - L^2) / (2 U D) with D = |W - S| (Eq. 5, derived: the
extracted text of Eq. 5 is garbled). The swivel angle phi places the elbow at
Pe = Pc + R (cos(phi) u + sin(phi) v) (Eq. 6).

Sign: with world x forward, y left, z up and a = -z, phi = 0 is the lowest
elbow position and a right elbow out to the side has phi < 0.

Degenerate geometry gets a defined value and a flag (:class:`SwivelFlag`),
never a NaN:

- n parallel to a (arm straight down or up): u is taken from a fallback
  reference, the world axis least aligned with a, projected normal to n
  (for a = -z this is world x: phi = 0 puts the elbow forward); flag
  AXIS_ALONG_DOWN. Within ``ILL_CONDITIONED_COS`` of that the angle is
  defined but sensitive; flag ILL_CONDITIONED.
- D = 0 (wrist on the shoulder): n is taken as a; flag WRIST_AT_SHOULDER.
- R = 0 (arm fully stretched or folded; within R <= 1e-6 U, the rounding
  of Eq. 5): every phi gives the same elbow; flag STRETCHED, and
  UNREACHABLE when D is outside [|U - L|, U + L]
  (the circle is then the nearest reachable one).
- Elbow on the shoulder-wrist line when measuring phi: phi = 0; flag
  ELBOW_ON_AXIS.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate, geometry
from exo_ctrl._jit import jit
from exo_ctrl.geometry import ILL_CONDITIONED_COS as ILL_CONDITIONED_COS  # re-exported

FloatArray = npt.NDArray[np.float64]


class SwivelFlag(enum.IntFlag):
    """Conditions met while computing an elbow circle or a swivel angle (bit flags)."""

    OK = 0
    AXIS_ALONG_DOWN = geometry.AXIS_ALONG_DOWN
    ILL_CONDITIONED = geometry.ILL_CONDITIONED
    WRIST_AT_SHOULDER = geometry.WRIST_AT_SHOULDER
    STRETCHED = geometry.STRETCHED
    UNREACHABLE = geometry.UNREACHABLE
    ELBOW_ON_AXIS = geometry.ELBOW_ON_AXIS


@jit
def _frames(S: FloatArray, W: FloatArray, a: FloatArray, n: FloatArray, u: FloatArray,
            v: FloatArray, D: FloatArray, flags: FloatArray) -> None:
    """geometry.swivel_frame for every row of S, W (N, 3) into n, u, v (N, 3), D, flags (N,)."""
    at = (a[0], a[1], a[2])
    for i in range(S.shape[0]):
        ni, ui, vi, Di, _an, _bn, fl = geometry.swivel_frame((S[i, 0], S[i, 1], S[i, 2]),
                                                             (W[i, 0], W[i, 1], W[i, 2]), at)
        for j in range(3):
            n[i, j], u[i, j], v[i, j] = ni[j], ui[j], vi[j]
        D[i], flags[i] = Di, fl


@jit
def _swivels(S: FloatArray, E: FloatArray, W: FloatArray, a: FloatArray, phi: FloatArray,
             flags: FloatArray) -> None:
    """geometry.swivel_point for every row of S, E, W (N, 3) into phi, flags (N,)."""
    at = (a[0], a[1], a[2])
    for i in range(S.shape[0]):
        phi[i], flags[i] = geometry.swivel_point((S[i, 0], S[i, 1], S[i, 2]),
                                                 (E[i, 0], E[i, 1], E[i, 2]),
                                                 (W[i, 0], W[i, 1], W[i, 2]), at)


def _c(x: FloatArray) -> FloatArray:
    return np.ascontiguousarray(x, dtype=np.float64)


def _points(p: npt.ArrayLike, name: str) -> tuple[FloatArray, bool]:
    return _validate.vectors(p, name, 3)


def _broadcast(*arrays: FloatArray) -> list[FloatArray]:
    try:
        return list(np.broadcast_arrays(*arrays))
    except ValueError as err:
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise _validate.InvalidInputError(
            f"point batches must have the same length N (or be single points), got {shapes}"
        ) from err


def _squeeze(batched: bool, *arrays: FloatArray) -> tuple[FloatArray, ...]:
    return arrays if batched else tuple(x[0] for x in arrays)


def _frame(S: FloatArray, W: FloatArray, a: FloatArray) -> tuple[FloatArray, ...]:
    """n, u, v (N, 3), D (N,), flags (N,) for validated (N, 3) inputs and unit a (3,)."""
    N = S.shape[0]
    n, u, v = np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3))
    D = np.empty(N)
    flags = np.empty(N, dtype=np.int64)
    _frames(_c(S), _c(W), _c(a), n, u, v, D, flags)
    return n, u, v, D, flags


def frame_floats(p_shoulder: Sequence[float], p_wrist: Sequence[float],
                 down: Sequence[float]) -> tuple[float, ...]:
    """The circle frame of Eqs 1-2 on plain floats (:func:`exo_ctrl.geometry.swivel_frame`).

    Inputs are not validated.

    Args:
        p_shoulder: S [m], 3 floats.  p_wrist: W [m], 3 floats.
        down: The unit reference vector a of Eq. 2, 3 floats.

    Returns:
        (nx, ny, nz, ux, uy, uz, vx, vy, vz, D, an, bn, flags): n, u, v; D = |W - S| [m];
        an = a'.n and bn = |a' - (a'.n) n| for the reference a' actually used (``down``, or
        the fallback when n is along it); the :class:`SwivelFlag` bits as an int.
    """
    n, u, v, D, an, bn, flags = geometry.swivel_frame(
        (float(p_shoulder[0]), float(p_shoulder[1]), float(p_shoulder[2])),
        (float(p_wrist[0]), float(p_wrist[1]), float(p_wrist[2])),
        (float(down[0]), float(down[1]), float(down[2])))
    return (*n, *u, *v, D, an, bn, flags)


def _swivel_scalar(S: FloatArray, E: FloatArray, W: FloatArray,
                   a: FloatArray) -> tuple[float, int]:
    """Scalar swivel angle and flags (the control-loop path of Eq. 6 inverted)."""
    S0, S1, S2 = S.tolist()
    E0, E1, E2 = E.tolist()
    W0, W1, W2 = W.tolist()
    a0, a1, a2 = a.tolist()
    return geometry.swivel_point((S0, S1, S2), (E0, E1, E2), (W0, W1, W2), (a0, a1, a2))


def swivel_frame(p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike,
                 down: npt.ArrayLike = (0.0, 0.0, -1.0)) -> tuple[FloatArray, ...]:
    """The orthonormal frame (n, u, v) of the elbow circle (Eqs 1-2).

    Args:
        p_shoulder: Shoulder centre S [m], shape (3,) or (N, 3).
        p_wrist: Wrist centre W [m], shape (3,) or (N, 3).
        down: Reference vector a of Eq. 2, shape (3,); normalised.

    Returns:
        (n, u, v, flags): unit vectors of shape (3,) or (N, 3) with n x u = v, and the
        :class:`SwivelFlag` bits as int, shape () or (N,).

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, or a zero ``down``.
    """
    S, bs = _points(p_shoulder, "p_shoulder")
    W, bw = _points(p_wrist, "p_wrist")
    a = _validate.unit_vector(down, "down")
    S, W = _broadcast(S, W)
    n, u, v, _D, flags = _frame(S, W, a)
    return _squeeze(bs or bw, n, u, v, flags)


@dataclass(frozen=True)
class ElbowCircle:
    """The circle the elbow can lie on for a given shoulder and wrist (Eqs 1-5).

    Attributes:
        n: Unit shoulder-to-wrist axis, (3,) or (N, 3).
        u: Unit reference direction in the circle's plane (phi = 0), (3,) or (N, 3).
        v: n x u (phi = +pi/2), (3,) or (N, 3).
        center: Circle centre Pc [m], (3,) or (N, 3).
        radius: Circle radius R [m], () or (N,).
        distance: Shoulder-wrist distance D [m], () or (N,).
        flags: :class:`SwivelFlag` bits, () or (N,).
    """

    n: FloatArray
    u: FloatArray
    v: FloatArray
    center: FloatArray
    radius: FloatArray
    distance: FloatArray
    flags: FloatArray

    def __post_init__(self) -> None:
        for name in ("n", "u", "v", "center", "radius", "distance", "flags"):
            arr = getattr(self, name)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)

    def elbow(self, phi: npt.ArrayLike) -> FloatArray:
        """Elbow position Pe(phi) = Pc + R (cos(phi) u + sin(phi) v) (Eq. 6) [m].

        Args:
            phi: Swivel angle(s) [rad], a scalar or shape (N,) matching the circle.
        """
        ph = _validate.as_float_array(phi, "phi")
        _validate.check_finite(ph, "phi")
        c, s = np.cos(ph)[..., None], np.sin(ph)[..., None]
        return self.center + np.asarray(self.radius)[..., None] * (c * self.u + s * self.v)


def elbow_circle(p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike, upper_arm_length: float,
                 forearm_length: float, down: npt.ArrayLike = (0.0, 0.0, -1.0)) -> ElbowCircle:
    """The elbow circle for shoulder and wrist positions (Eqs 1-5).

    Args:
        p_shoulder: Shoulder centre S [m], shape (3,) or (N, 3).
        p_wrist: Wrist centre W [m], shape (3,) or (N, 3).
        upper_arm_length: U [m], > 0.
        forearm_length: L [m], > 0.
        down: Reference vector a of Eq. 2, shape (3,).

    Returns:
        The :class:`ElbowCircle`; unreachable wrists get the nearest reachable
        (zero-radius) circle and the UNREACHABLE flag.

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, non-positive lengths.
    """
    S, bs = _points(p_shoulder, "p_shoulder")
    W, bw = _points(p_wrist, "p_wrist")
    U = _validate.positive_length(upper_arm_length, "upper_arm_length")
    L = _validate.positive_length(forearm_length, "forearm_length")
    a = _validate.unit_vector(down, "down")
    S, W = _broadcast(S, W)
    n, u, v, D, flags = _frame(S, W, a)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_omega = (U * U + D * D - L * L) / (2.0 * U * D)
    cos_omega = np.where(D < geometry.EPS_LENGTH, 1.0 if U < L else -1.0, cos_omega)
    tol = 1e-12
    unreachable = (U + L + tol < D) | (abs(U - L) - tol > D)
    flags[unreachable] |= SwivelFlag.UNREACHABLE
    cos_omega = np.clip(cos_omega, -1.0, 1.0)
    sin2 = np.maximum(0.0, 1.0 - cos_omega * cos_omega)
    R = U * np.sqrt(sin2)
    flags[sin2 <= 1e-12] |= SwivelFlag.STRETCHED  # R <= 1e-6 U: Eq. 5 rounding at the ends
    center = S + (U * cos_omega)[:, None] * n
    out = _squeeze(bs or bw, n, u, v, center, R, D, flags)
    return ElbowCircle(*out)


def swivel_from_points(p_shoulder: npt.ArrayLike, p_elbow: npt.ArrayLike,
                       p_wrist: npt.ArrayLike, down: npt.ArrayLike = (0.0, 0.0, -1.0), *,
                       return_flags: bool = False) -> FloatArray | tuple[FloatArray, FloatArray]:
    """Swivel angle of an elbow position about the shoulder-wrist axis (inverse of Eq. 6).

    phi = atan2((E - S) . v, (E - S) . u), in (-pi, pi]. The segment lengths are not
    needed: only the component of E - S normal to n counts.

    Args:
        p_shoulder: Shoulder centre S [m], shape (3,) or (N, 3).
        p_elbow: Elbow centre E [m], shape (3,) or (N, 3).
        p_wrist: Wrist centre W [m], shape (3,) or (N, 3).
        down: Reference vector a of Eq. 2, shape (3,).
        return_flags: Also return the :class:`SwivelFlag` bits.

    Returns:
        phi [rad], shape () or (N,); with ``return_flags``, (phi, flags).

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, or a zero ``down``.
    """
    S, bs = _points(p_shoulder, "p_shoulder")
    E, be = _points(p_elbow, "p_elbow")
    W, bw = _points(p_wrist, "p_wrist")
    a = _validate.unit_vector(down, "down")
    if not (bs or be or bw):
        phi_s, flags_s = _swivel_scalar(S[0], E[0], W[0], a)
        return (phi_s, flags_s) if return_flags else phi_s
    S, E, W = _broadcast(S, E, W)
    phi = np.empty(S.shape[0])
    flags = np.empty(S.shape[0], dtype=np.int64)
    _swivels(_c(S), _c(E), _c(W), _c(a), phi, flags)
    batched = bs or be or bw
    phi_out = phi if batched else phi[0]
    if return_flags:
        return phi_out, (flags if batched else flags[0])
    return phi_out


def swivel_angle(arm: object, q: npt.ArrayLike, *, return_flags: bool = False,
                 data: object = None) -> FloatArray | tuple[FloatArray, FloatArray]:
    """Swivel angle of arm configurations, from Pinocchio joint centres (Eq. 6 inverted).

    Args:
        arm: The :class:`~exo_ctrl.arm.Arm` (its ``down`` is the reference a).
        q: Joint positions [rad], shape (7,) or (N, 7).
        return_flags: Also return the :class:`SwivelFlag` bits.
        data: Pinocchio work buffer; None uses the arm's per-thread buffer.

    Returns:
        phi [rad], shape () or (N,); with ``return_flags``, (phi, flags).

    Raises:
        InvalidInputError: ``q`` has the wrong shape or is not finite.
    """
    from exo_ctrl.kinematics import joint_centers

    c = joint_centers(arm, q, data=data)  # type: ignore[arg-type]
    if np.ndim(c.elbow) == 1:  # validated centres and a unit down: skip re-validation
        phi, flags = _swivel_scalar(c.shoulder, c.elbow, c.wrist, arm.down)  # type: ignore[attr-defined]
        return (phi, flags) if return_flags else phi
    return swivel_from_points(c.shoulder, c.elbow, c.wrist, arm.down,  # type: ignore[attr-defined]
                              return_flags=return_flags)
