"""Reference swivel angle from the head target (Kim & Rosen 2015, Eqs 26-28, 38-39).

phi_ref puts the elbow where the major axis u1 of the wrist's manipulability
ellipsoid (of the wearer's arm: spherical shoulder, elbow hinge normal to the
plane S of shoulder S, elbow E and wrist W) points most toward a virtual
target Pm at the head: phi_ref = argmax over phi of |u1 . (Pm - W)| / |Pm - W|
(Eq. 26; u1 is an axis, defined up to sign).

Why the maximum is coplanar, and which of the two coplanar elbows it is.
For a fixed wrist the triangle S-E-W is rigid and only turns about
n = (W - S)/|W - S| as phi changes, and so does the human arm's J J^T
(shoulder part |r|^2 I - r r^T with r = W - S is invariant under that turn).
Hence u1 = a n + b w(phi), with w(phi) = (Pe(phi) - Pc)/R the in-plane
direction toward the elbow and fixed coefficients a, b (Lemma 1, Eq. 47). With
d = (Pm - W)/|Pm - W| = d_n n + d_perp, the criterion is
|a d_n + b |d_perp| cos(psi)|, psi the angle between w(phi) and d_perp: its
maximum is at psi = 0 or psi = pi, i.e. plane S contains Pm (alpha = 0 of
Eq. 27) -- the paper's claim holds for every geometry -- but *which* of the
two coplanar elbows wins is decided by the sign of a b d_n. In the basis
(n, w) the in-plane block of J J^T is
[[L^2 s^2, L^2 s c], [L^2 s c, D^2 + L^2 c^2]], c and s the cosine and sine of
the triangle's angle at the wrist, so sign(a b) = sign(c) = sign(D^2 + L^2 - U^2).
With f = W - Pm and f' its part normal to n (Eq. 28):

- (f . n)(D^2 + L^2 - U^2) > 0 (the usual case: target nearer the shoulder than
  the wrist along n, acute wrist angle): the elbow points along f', i.e. away
  from the target: phi_ref = atan2(f' . v, f' . u) (u, v of Eq. 2 and 6);
- < 0 (hand beyond the head along n, e.g. hand at the mouth or above the head,
  or an obtuse wrist angle): the elbow points toward the target, phi_ref + pi;
- = 0: a tie (the two candidates are equally good), flagged AMBIGUOUS.

So the literal argmax jumps by pi where the two elbows tie, e.g. when the hand
passes the head along n (drinking, combing). ``elbow_side="away"`` keeps the
f' elbow everywhere (the paper's "f' parallel to Pe - Pc", continuous); the two
agree on 99.8 % of the reaching workspace of :func:`sample_reaching_workspace`.

The printed Eq. 28, atan2(n . (f' x u), f' . u), equals atan2(-f' . v, f' . u):
it measures the angle with the opposite orientation to Eq. 6, i.e. it is the
mirror image -phi of the first case; it is not used.

Head target (Eq. 38): Pm(t) = Pch(t) + R_world_chest(t) Po with Po = (0, y, z)
in the chest frame: x to the subject's right (normal to the sagittal plane),
y forward, z up -- the paper's (y, z) of Table 1, which finds Po about 7-16 cm
behind (y < 0) and 17-39 cm above (z > 0) the chest marker. Po is fitted by
Eq. 39 (:func:`fit_head_target`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError
from exo_ctrl.manipulability import HumanArm, build_human_arm
from exo_ctrl.swivel import (
    ILL_CONDITIONED_COS,
    SwivelFlag,
    elbow_circle,
    swivel_frame,
    swivel_from_points,
)

FloatArray = npt.NDArray[np.float64]

_CHUNK = 16384  # frames per pass of the batched kernel (temporaries stay in cache)
_EPS_PARALLEL2 = 1e-18  # |n x a|^2 below which the swivel frame's fallback reference is used
_EPS_LENGTH = 1e-12  # [m]
_EPS_TARGET = 1e-9  # |f'| / |f| at or below which the target is on the shoulder-wrist line
_EPS_TIE = 1e-9  # |cos(wrist angle) * cos(f, n)| at or below which the two candidates tie

#: Which of the two elbows whose plane S contains Pm is phi_ref: "criterion" (the one that
#: maximises Eq. 26; jumps by pi where the two tie, e.g. when the hand passes the head along
#: n) or "away" (always the elbow on the side of f' = W - Pm, away from the target: the
#: paper's "f' parallel to Pe - Pc"; continuous; equal to "criterion" in 99.8 % of the
#: reaching workspace of :func:`sample_reaching_workspace`).
ELBOW_SIDES = ("criterion", "away")


def _elbow_side(elbow_side: str) -> bool:
    """True for "criterion"; InvalidInputError for an unknown side."""
    if not isinstance(elbow_side, str) or elbow_side not in ELBOW_SIDES:
        raise InvalidInputError(f"elbow_side must be one of {ELBOW_SIDES}, got {elbow_side!r}",
                                name="elbow_side", value=elbow_side)
    return elbow_side == "criterion"


class ReferenceFlag(enum.IntFlag):
    """Conditions met while computing phi_ref (bit flags; bits 1-16 are :class:`SwivelFlag`'s)."""

    OK = 0
    AXIS_ALONG_DOWN = int(SwivelFlag.AXIS_ALONG_DOWN)  #: n parallel to down: fallback u
    ILL_CONDITIONED = int(SwivelFlag.ILL_CONDITIONED)  #: |n . down| > ILL_CONDITIONED_COS
    WRIST_AT_SHOULDER = int(SwivelFlag.WRIST_AT_SHOULDER)  #: D = 0: n taken as down
    STRETCHED = int(SwivelFlag.STRETCHED)  #: elbow circle of zero radius
    UNREACHABLE = int(SwivelFlag.UNREACHABLE)  #: D outside [|U - L|, U + L]
    TARGET_ON_AXIS = 64  #: Pm on the shoulder-wrist line (or at the wrist): phi_ref = 0
    AMBIGUOUS = 128  #: both coplanar elbows are equally good (tie of Eq. 26): the f' one


# --- the closed form (Eq. 28 with the sign of Eq. 26) -------------------------


def _lin(coeffs: Sequence[float], comps: Sequence[FloatArray]) -> FloatArray | None:
    """sum_j coeffs[j] * comps[j], skipping zero and folding +-1 coefficients (None if all 0)."""
    acc = None
    for c, x in zip(coeffs, comps, strict=True):
        if c == 0.0:
            continue
        if c == 1.0:
            term, neg = x, False
        elif c == -1.0:
            term, neg = x, True
        else:
            term, neg = c * x, False
        if acc is None:
            acc = -term if neg else term
        elif neg:
            acc = acc - term
        else:
            acc = acc + term
    return acc


def _kernel(S: FloatArray, W: FloatArray, P: FloatArray, a: FloatArray, c_w: float,
            phi: FloatArray, flags: FloatArray | None, U: float, L: float,
            criterion: bool = True) -> FloatArray:
    """phi_ref for (n, 3) chunks (rows broadcast); writes ``phi`` (n,), returns fallback mask."""
    Sx, Sy, Sz = S[:, 0], S[:, 1], S[:, 2]
    Wx, Wy, Wz = W[:, 0], W[:, 1], W[:, 2]
    dx, dy, dz = Wx - Sx, Wy - Sy, Wz - Sz
    fx, fy, fz = Wx - P[:, 0], Wy - P[:, 1], Wz - P[:, 2]
    ax, ay, az = (float(t) for t in a)
    zero = np.zeros_like(dx)
    # e = d x a, linear in d
    ex = _lin((0.0, az, -ay), (dx, dy, dz))
    ey = _lin((-az, 0.0, ax), (dx, dy, dz))
    ez = _lin((ay, -ax, 0.0), (dx, dy, dz))
    ex, ey, ez = (zero if t is None else t for t in (ex, ey, ez))
    DD = dx * dx + dy * dy + dz * dz
    k2 = ex * ex + ey * ey + ez * ez  # |d x a|^2 = |u~|^2 / D^2, u~ = D^2 a - (a.d) d
    ad = _lin((ax, ay, az), (dx, dy, dz))
    fa = _lin((ax, ay, az), (fx, fy, fz))
    fd = fx * dx + fy * dy + fz * dz
    # X = f' . (D^2 a - (a.d) d) = D |d x a| (f' . u);  Y = D f . (d x a) = D |d x a| (f' . v)
    X = DD * fa - ad * fd
    Y = np.sqrt(DD) * (fx * ex + fy * ey + fz * ez)
    sgn = fd * (DD + c_w)  # sign of cos(wrist angle) * (f . n): < 0 -> elbow toward Pm
    if criterion:
        m = np.where(sgn < 0.0, -1.0, 1.0)
        X *= m
        Y *= m
    out = np.arctan2(Y, X)
    ff = fx * fx + fy * fy + fz * fz
    # |f'|^2 = ff - fd^2 / DD; X^2 + Y^2 = DD k2 |f'|^2
    on_axis = (_EPS_TARGET * _EPS_TARGET) * DD * k2 * ff >= (X * X + Y * Y)
    out[on_axis] = 0.0
    out[out == -np.pi] = np.pi
    phi[:] = out
    fallback = k2 <= _EPS_PARALLEL2 * DD
    if flags is not None:
        fl = np.zeros(dx.shape, dtype=np.int64)
        fl[on_axis] |= ReferenceFlag.TARGET_ON_AXIS
        ill = ad * ad > (ILL_CONDITIONED_COS * ILL_CONDITIONED_COS) * DD
        fl[ill] |= ReferenceFlag.ILL_CONDITIONED
        with np.errstate(divide="ignore", invalid="ignore"):
            tie = np.abs(sgn) <= _EPS_TIE * 2.0 * L * DD * np.sqrt(ff)
        if criterion:
            fl[tie & ~on_axis] |= ReferenceFlag.AMBIGUOUS
        D = np.sqrt(DD)
        tol = 1e-12
        fl[(U + L + tol < D) | (abs(U - L) - tol > D)] |= ReferenceFlag.UNREACHABLE
        with np.errstate(divide="ignore", invalid="ignore"):
            cos_om = np.clip((U * U + DD - L * L) / (2.0 * U * D), -1.0, 1.0)
        cos_om[D < _EPS_LENGTH] = 1.0
        fl[1.0 - cos_om * cos_om <= 1e-12] |= ReferenceFlag.STRETCHED  # as elbow_circle
        flags[:] = fl
    return fallback


def _fallback_rows(S: FloatArray, W: FloatArray, P: FloatArray, a: FloatArray, U: float,
                   L: float, criterion: bool = True) -> tuple[FloatArray, FloatArray]:
    """phi_ref and flags for rows whose axis n is (nearly) along ``down`` or D = 0."""
    n, u, v, fl = swivel_frame(S, W, a)
    d = W - S
    DD = np.einsum("ij,ij->i", d, d)
    f = W - P
    fn = np.einsum("ij,ij->i", f, n)
    fp = f - fn[:, None] * n
    x = np.einsum("ij,ij->i", fp, u)
    y = np.einsum("ij,ij->i", fp, v)
    sgn = fn * (DD + L * L - U * U)
    flip = (sgn < 0.0) & criterion
    x, y = np.where(flip, -x, x), np.where(flip, -y, y)
    ff = np.einsum("ij,ij->i", f, f)
    on_axis = x * x + y * y <= _EPS_TARGET**2 * ff
    phi = np.where(on_axis, 0.0, np.arctan2(y, x))
    phi[phi == -np.pi] = np.pi
    flags = fl.astype(np.int64) | (elbow_circle(S, W, U, L, a).flags.astype(np.int64)
                                   & (ReferenceFlag.UNREACHABLE | ReferenceFlag.STRETCHED))
    flags[on_axis] |= ReferenceFlag.TARGET_ON_AXIS
    tie = np.abs(sgn) <= _EPS_TIE * 2.0 * L * np.maximum(DD, 1e-300) * np.sqrt(ff)
    if criterion:
        flags[tie & ~on_axis] |= ReferenceFlag.AMBIGUOUS
    return phi, flags


def _rows(arrs: Sequence[tuple[FloatArray, bool]], names: Sequence[str]) -> int:
    n = 1
    for (arr, _), name in zip(arrs, names, strict=True):
        if arr.shape[0] != 1:
            if n not in (1, arr.shape[0]):
                raise InvalidInputError(f"{name} has {arr.shape[0]} rows; the batched inputs "
                                        f"must all have N = {n} rows (or be single points)",
                                        name=name, value=arr.shape)
            n = arr.shape[0]
    return n


def reference_swivel(p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike,
                     p_target: npt.ArrayLike, upper_arm_length: float, forearm_length: float,
                     down: npt.ArrayLike = (0.0, 0.0, -1.0), *, return_flags: bool = False,
                     elbow_side: str = "criterion",
                     ) -> FloatArray | tuple[FloatArray, FloatArray]:
    """phi_ref, the closed form of Eq. 28 with the elbow side chosen by the criterion (Eq. 26).

    phi_ref = atan2(f' . v, f' . u) with f = W - Pm, f' its part normal to n, u and v the
    elbow-circle frame of Eqs 2 and 6; plus pi when (f . n)(D^2 + L^2 - U^2) < 0 (the elbow
    toward the target maximises Eq. 26 there; see the module docstring) unless
    ``elbow_side="away"``. Pure numpy, vectorised over the frames in cache-sized chunks.

    Args:
        p_shoulder: Shoulder centre S [m], world, shape (3,) or (N, 3).
        p_wrist: Wrist centre W [m], shape (3,) or (N, 3).
        p_target: Head target Pm [m], shape (3,) or (N, 3).
        upper_arm_length: U [m], > 0 (enters only the side choice, through the wrist angle).
        forearm_length: L [m], > 0.
        down: Swivel reference vector a of Eq. 2, shape (3,).
        return_flags: Also return the :class:`ReferenceFlag` bits.
        elbow_side: "criterion" (argmax of Eq. 26) or "away" (no pi flip; see
            :data:`ELBOW_SIDES`).

    Returns:
        phi_ref [rad] in (-pi, pi], shape () or (N,); with ``return_flags``, (phi, flags).
        Degenerate inputs get a defined value: target on the shoulder-wrist line -> 0
        (TARGET_ON_AXIS); wrist at the shoulder or axis along ``down`` -> the swivel frame's
        fallback (WRIST_AT_SHOULDER, AXIS_ALONG_DOWN); a tie -> the f' elbow (AMBIGUOUS).

    Raises:
        InvalidInputError: Wrong shapes, batches of different sizes, non-finite values,
            non-positive lengths, zero ``down``, unknown ``elbow_side``.
    """
    criterion = _elbow_side(elbow_side)
    arrs = [_validate.vectors(p_shoulder, "p_shoulder", 3),
            _validate.vectors(p_wrist, "p_wrist", 3), _validate.vectors(p_target, "p_target", 3)]
    U = _validate.positive_length(upper_arm_length, "upper_arm_length")
    L = _validate.positive_length(forearm_length, "forearm_length")
    a = _validate.unit_vector(down, "down")
    n = _rows(arrs, ("p_shoulder", "p_wrist", "p_target"))
    batched = any(b for _, b in arrs)
    S, W, P = (x for x, _ in arrs)
    phi = np.empty(n)
    flags = np.zeros(n, dtype=np.int64) if return_flags else None
    c_w = L * L - U * U
    fb_all = []
    for start in range(0, n, _CHUNK):
        stop = min(n, start + _CHUNK)
        sl = slice(start, stop)
        Sc, Wc, Pc = (x if x.shape[0] == 1 else x[sl] for x in (S, W, P))
        fb = _kernel(Sc, Wc, Pc, a, c_w, phi[sl], None if flags is None else flags[sl], U, L,
                     criterion)
        if np.any(fb):
            fb_all.append(start + np.flatnonzero(np.broadcast_to(fb, (stop - start,))))
    if fb_all:
        idx = np.concatenate(fb_all)
        Sb, Wb, Pb = (np.broadcast_to(x, (n, 3))[idx] for x in (S, W, P))
        phib, flb = _fallback_rows(Sb, Wb, Pb, a, U, L, criterion)
        phi[idx] = phib
        if flags is not None:
            flags[idx] = flb
    if not batched:
        return (phi[0], flags[0]) if flags is not None else phi[0]
    return (phi, flags) if flags is not None else phi


def reference_swivel_scalar(p_shoulder: Sequence[float], p_wrist: Sequence[float],
                            p_target: Sequence[float], upper_arm_length: float,
                            forearm_length: float,
                            down: Sequence[float] = (0.0, 0.0, -1.0),
                            elbow_side: str = "criterion") -> tuple[float, int]:
    """phi_ref for one frame with ``math`` on floats (the 1 kHz control-cycle path).

    Same result and flags as :func:`reference_swivel` (down is normalised here too).

    Args:
        p_shoulder: S [m], three floats (a tuple is fastest; a numpy (3,) array works).
        p_wrist: W [m], three floats.
        p_target: Pm [m], three floats.
        upper_arm_length: U [m], > 0.
        forearm_length: L [m], > 0.
        down: Reference vector a of Eq. 2, three floats, non-zero.
        elbow_side: "criterion" or "away" (:data:`ELBOW_SIDES`).

    Returns:
        (phi_ref [rad] in (-pi, pi], :class:`ReferenceFlag` bits as int).

    Raises:
        InvalidInputError: Non-finite values, non-positive lengths, zero ``down``, unknown
            ``elbow_side``.
    """
    criterion = True if elbow_side == "criterion" else _elbow_side(elbow_side)
    sx, sy, sz = _validate.point(p_shoulder, "p_shoulder")
    wx, wy, wz = _validate.point(p_wrist, "p_wrist")
    px, py, pz = _validate.point(p_target, "p_target")
    ax, ay, az = _validate.point(down, "down", _validate.MAX_MAGNITUDE, "")
    if type(upper_arm_length) is float and type(forearm_length) is float \
            and 0.0 < upper_arm_length <= _validate.MAX_LENGTH \
            and 0.0 < forearm_length <= _validate.MAX_LENGTH:
        U, L = upper_arm_length, forearm_length
    else:
        U = _validate.positive_length(upper_arm_length, "upper_arm_length")
        L = _validate.positive_length(forearm_length, "forearm_length")
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if na < 1e-12:
        raise InvalidInputError(f"down must be a non-zero vector, got {down}")
    ax, ay, az = ax / na, ay / na, az / na
    dx, dy, dz = wx - sx, wy - sy, wz - sz
    fx, fy, fz = wx - px, wy - py, wz - pz
    ex, ey, ez = dy * az - dz * ay, dz * ax - dx * az, dx * ay - dy * ax
    DD = dx * dx + dy * dy + dz * dz
    k2 = ex * ex + ey * ey + ez * ez
    if k2 <= _EPS_PARALLEL2 * DD or DD == 0.0:
        phi_a, fl_a = reference_swivel((sx, sy, sz), (wx, wy, wz), (px, py, pz), U, L,
                                       (ax, ay, az), return_flags=True, elbow_side=elbow_side)
        return float(phi_a), int(fl_a)
    ad = ax * dx + ay * dy + az * dz
    fa = ax * fx + ay * fy + az * fz
    fd = fx * dx + fy * dy + fz * dz
    X = DD * fa - ad * fd
    Y = math.sqrt(DD) * (fx * ex + fy * ey + fz * ez)
    sgn = fd * (DD + L * L - U * U)
    if sgn < 0.0 and criterion:
        X, Y = -X, -Y
    ff = fx * fx + fy * fy + fz * fz
    flags = 0
    if _EPS_TARGET * _EPS_TARGET * DD * k2 * ff >= X * X + Y * Y:
        phi = 0.0
        flags |= ReferenceFlag.TARGET_ON_AXIS
    else:
        phi = math.atan2(Y, X)
        if phi == -math.pi:
            phi = math.pi
        if criterion and abs(sgn) <= _EPS_TIE * 2.0 * L * DD * math.sqrt(ff):
            flags |= ReferenceFlag.AMBIGUOUS
    if ad * ad > ILL_CONDITIONED_COS * ILL_CONDITIONED_COS * DD:
        flags |= ReferenceFlag.ILL_CONDITIONED
    D = math.sqrt(DD)
    if D > U + L + 1e-12 or abs(U - L) - 1e-12 > D:
        flags |= ReferenceFlag.UNREACHABLE
    cos_om = min(1.0, max(-1.0, (U * U + DD - L * L) / (2.0 * U * D)))
    if 1.0 - cos_om * cos_om <= 1e-12:
        flags |= ReferenceFlag.STRETCHED
    return phi, int(flags)


# --- the numerical argmax of Eq. 26 (the independent check) -----------------


def _criterion(human: HumanArm, data: pin.Data, S: FloatArray, W: FloatArray, dhat: FloatArray,
               center: FloatArray, radius: FloatArray, u: FloatArray, v: FloatArray,
               phi: FloatArray) -> FloatArray:
    """|u1 . dhat| for elbows at swivel ``phi`` (M,) of rows S, W (M, 3), u1 from Pinocchio."""
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    E = center + radius[:, None] * (c * u + s * v)
    q = human.configuration(E - S, W - S)
    model = human.model
    fid = human.frame_ids["wrist_center"]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    M = np.empty((q.shape[0], 3, 3))
    for k in range(q.shape[0]):
        J = pin.computeFrameJacobian(model, data, q[k], fid, lwa)[:3]
        M[k] = J @ J.T
    _, vecs = np.linalg.eigh(M)  # ascending eigenvalues: the last column is u1
    return np.abs(np.einsum("ij,ij->i", vecs[:, :, 2], dhat))


def reference_swivel_numeric(p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike,
                             p_target: npt.ArrayLike, upper_arm_length: float,
                             forearm_length: float, down: npt.ArrayLike = (0.0, 0.0, -1.0), *,
                             human: HumanArm | None = None, grid: int = 48,
                             tol: float = 1e-6) -> tuple[FloatArray, FloatArray]:
    """phi_ref as the numerical argmax of Eq. 26 over the elbow circle (independent check).

    For each frame and each swivel phi the elbow Pe(phi) of Eq. 6 is put on the human-arm
    model (:func:`~exo_ctrl.manipulability.build_human_arm`), u1 is the eigenvector of the
    largest eigenvalue of J J^T (J the Pinocchio wrist Jacobian, linear, LOCAL_WORLD_ALIGNED)
    and the criterion is |u1 . (Pm - W)| / |Pm - W|. A dense grid of ``grid`` swivel values
    is refined by a golden-section search in the bracket of the best grid point until the
    bracket is narrower than ``tol``. Vectorised over the frames (one Pinocchio Jacobian per
    frame and evaluation). Nothing of the closed form is used.

    Args:
        p_shoulder: S [m], (3,) or (N, 3).
        p_wrist: W [m], (3,) or (N, 3), reachable (|U - L| < D < U + L).
        p_target: Pm [m], (3,) or (N, 3), not at the wrist.
        upper_arm_length: U [m].
        forearm_length: L [m].
        down: Reference vector a of Eq. 2, (3,).
        human: The human-arm model; None builds one with U and L.
        grid: Number of grid points over [-pi, pi) (>= 8).
        tol: Final bracket width [rad] (> 0).

    Returns:
        (phi, criterion): argmax [rad] in (-pi, pi] and the criterion there, each () or (N,).

    Raises:
        InvalidInputError: Bad shapes or values, ``grid`` < 8, ``tol`` <= 0, a target at the
            wrist, or a human model whose lengths differ from U, L.
    """
    arrs = [_validate.vectors(p_shoulder, "p_shoulder", 3),
            _validate.vectors(p_wrist, "p_wrist", 3), _validate.vectors(p_target, "p_target", 3)]
    U = _validate.positive_length(upper_arm_length, "upper_arm_length")
    L = _validate.positive_length(forearm_length, "forearm_length")
    if _validate.integer(grid, "grid", minimum=8, maximum=100_000) < 8:
        raise InvalidInputError(f"grid must be >= 8 points, got {grid}", name="grid", value=grid)
    if not (tol > 0.0):
        raise InvalidInputError(f"tol must be > 0 rad, got {tol}", name="tol", value=tol)
    n = _rows(arrs, ("p_shoulder", "p_wrist", "p_target"))
    batched = any(b for _, b in arrs)
    if n == 0:  # an empty batch: empty answers
        return np.zeros(0), np.zeros(0)
    S, W, P = (np.broadcast_to(x, (n, 3)).copy() for x, _ in arrs)
    if human is None:
        human = build_human_arm(U, L)
    elif abs(human.upper_arm_length - U) > 1e-12 or abs(human.forearm_length - L) > 1e-12:
        raise InvalidInputError(f"human model has U={human.upper_arm_length}, "
                                f"L={human.forearm_length}; expected {U}, {L}", name="human")
    g = P - W
    gn = np.linalg.norm(g, axis=1)
    if np.any(gn < _EPS_LENGTH):
        i = int(np.argmax(gn < _EPS_LENGTH))
        raise InvalidInputError(f"frame {i}: the target is at the wrist; Eq. 26 is undefined",
                                name="p_target", value=P[i])
    dhat = g / gn[:, None]
    circ = elbow_circle(S, W, U, L, down)
    data = human.create_data()
    G = int(grid)
    phis = -np.pi + 2.0 * np.pi * np.arange(G) / G

    def rep(x: FloatArray) -> FloatArray:
        return np.repeat(x, G, axis=0)

    crit = _criterion(human, data, rep(S), rep(W), rep(dhat), rep(circ.center), rep(circ.radius),
                      rep(circ.u), rep(circ.v), np.tile(phis, n)).reshape(n, G)
    best = np.argmax(crit, axis=1)
    h = 2.0 * np.pi / G
    lo, hi = phis[best] - h, phis[best] + h
    args = (S, W, dhat, circ.center, circ.radius, circ.u, circ.v)
    invphi = (math.sqrt(5.0) - 1.0) / 2.0
    x1 = hi - invphi * (hi - lo)
    x2 = lo + invphi * (hi - lo)
    f1 = _criterion(human, data, *args, x1)
    f2 = _criterion(human, data, *args, x2)
    while np.max(hi - lo) > tol:
        left = f1 >= f2  # the maximum is in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        xn = np.where(left, hi - invphi * (hi - lo), lo + invphi * (hi - lo))
        fn = _criterion(human, data, *args, xn)
        x2, f2, x1, f1 = (np.where(left, x1, xn), np.where(left, f1, fn),
                          np.where(left, xn, x2), np.where(left, fn, f2))
    phi = 0.5 * (lo + hi)
    fbest = _criterion(human, data, *args, phi)
    phi = np.mod(phi + np.pi, 2.0 * np.pi) - np.pi
    phi[phi == -np.pi] = np.pi
    if batched:
        return phi, fbest
    return phi[0], fbest[0]


# --- the head target (Eq. 38) ------------------------------------------------

#: Chest frame of an upright torso facing world +x, in the project's world frame (x forward,
#: y left, z up): chest x = subject's right = world -y, chest y = forward = world x, z = up.
R_WORLD_CHEST_UPRIGHT: FloatArray = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0],
                                              [0.0, 0.0, 1.0]])
R_WORLD_CHEST_UPRIGHT.setflags(write=False)


def chest_rotation(forward: npt.ArrayLike, up: npt.ArrayLike) -> FloatArray:
    """Chest frame orientation R_world_chest from a forward and an up direction.

    z = up (normalised), y = forward made normal to z, x = y x z (the subject's right).
    With several chest markers take, e.g. for Plug-in Gait, up = mean(CLAV, C7) -
    mean(STRN, T10) and forward = mean(CLAV, STRN) - mean(C7, T10).

    Args:
        forward: Forward direction(s) in the world, (3,) or (N, 3).
        up: Up direction(s) in the world, (3,) or (N, 3), not parallel to ``forward``.

    Returns:
        Rotation matrices (3, 3) or (N, 3, 3), columns the chest x, y, z axes in the world.

    Raises:
        InvalidInputError: Bad shapes, non-finite, zero or parallel directions.
    """
    Fw, bf = _validate.vectors(forward, "forward", 3)
    Up, bu = _validate.vectors(up, "up", 3)
    Fw, Up = np.broadcast_arrays(Fw, Up)
    nu = np.linalg.norm(Up, axis=1)
    if np.any(nu < 1e-12):
        raise InvalidInputError("up must be a non-zero direction", name="up", value=up)
    z = Up / nu[:, None]
    y = Fw - np.einsum("ij,ij->i", Fw, z)[:, None] * z
    ny = np.linalg.norm(y, axis=1)
    if np.any(ny < 1e-9 * np.maximum(np.linalg.norm(Fw, axis=1), 1e-300)) or np.any(ny < 1e-12):
        raise InvalidInputError("forward must be non-zero and not parallel to up",
                                name="forward", value=forward)
    y = y / ny[:, None]
    x = np.cross(y, z)
    R = np.stack([x, y, z], axis=2)
    return R if (bf or bu) else R[0]


#: Chest-frame constructions from the two acromion markers (see
#: :func:`chest_rotation_from_shoulders`): "tilt" (x along the shoulder line, z the world up
#: made normal to it) and "level" (x the horizontal part of the shoulder line, z the world up).
CHEST_FROM_SHOULDERS = ("tilt", "level")


def chest_rotation_from_shoulders(p_right_shoulder: npt.ArrayLike,
                                  p_left_shoulder: npt.ArrayLike,
                                  up: npt.ArrayLike = (0.0, 0.0, 1.0), *,
                                  mode: str = "tilt") -> FloatArray:
    """Chest frame R_world_chest(t) of Eq. 38 from the right and left acromion markers.

    The sagittal plane's normal (chest x, the subject's right) is the left-to-right
    shoulder line; the chest z is the world ``up``, made normal to that line ("tilt":
    the frame rolls with the shoulder line) or the line is made horizontal instead
    ("level": only the trunk's turn about ``up`` is followed; the acromion markers also
    move with shoulder elevation, which "level" ignores); chest y = z x x (forward).

    Args:
        p_right_shoulder: Right acromion (e.g. the RSHO cluster centroid) [m], world,
            (3,) or (N, 3).
        p_left_shoulder: Left acromion [m], world, (3,) or (N, 3).
        up: World up direction, (3,) (the opposite of the swivel's ``down``).
        mode: "tilt" or "level" (:data:`CHEST_FROM_SHOULDERS`).

    Returns:
        Rotation matrices (3, 3) or (N, 3, 3), columns the chest x, y, z axes in the world.

    Raises:
        InvalidInputError: Bad shapes or values, an unknown ``mode``, coincident shoulders or
            a shoulder line along ``up``.
    """
    if mode not in CHEST_FROM_SHOULDERS:
        raise InvalidInputError(f"mode must be one of {CHEST_FROM_SHOULDERS}, got {mode!r}",
                                name="mode", value=mode)
    Pr, br = _validate.vectors(p_right_shoulder, "p_right_shoulder", 3)
    Pl, bl = _validate.vectors(p_left_shoulder, "p_left_shoulder", 3)
    if Pr.shape[0] != 1 and Pl.shape[0] != 1 and Pr.shape[0] != Pl.shape[0]:
        raise InvalidInputError(f"p_right_shoulder has {Pr.shape[0]} rows but "
                                f"p_left_shoulder has {Pl.shape[0]}", name="p_left_shoulder")
    z0 = _validate.unit_vector(up, "up")
    lat = Pr - Pl
    lat = np.broadcast_to(lat, (max(Pr.shape[0], Pl.shape[0]), 3))
    nl = np.linalg.norm(lat, axis=1)
    horiz = lat - (lat @ z0)[:, None] * z0
    nh = np.linalg.norm(horiz, axis=1)
    bad = (nl < 1e-6) | (nh < 1e-3 * np.maximum(nl, 1e-300))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InvalidInputError(f"frame {i}: the shoulders coincide or their line is along "
                                f"up (|right - left| = {nl[i]:.3g} m)",
                                name="p_right_shoulder", value=lat[i])
    if mode == "level":
        x = horiz / nh[:, None]
        z = np.broadcast_to(z0, x.shape)
    else:
        x = lat / nl[:, None]
        z = z0 - (x @ z0)[:, None] * x
        z = z / np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=2)
    return R if (br or bl) else R[0]


def _rotations(R: npt.ArrayLike, name: str) -> tuple[FloatArray, bool]:
    arr = _validate.as_float_array(R, name)
    if arr.shape == (3, 3):
        arr, batched = arr[None], False
    elif arr.ndim == 3 and arr.shape[1:] == (3, 3):
        batched = True
    else:
        raise InvalidInputError(f"{name} must have shape (3, 3) or (N, 3, 3), got {arr.shape}",
                                name=name, value=R)
    _validate.check_finite(arr, name)
    err = np.abs(np.einsum("nji,njk->nik", arr, arr) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(arr)
    bad = (err > 1e-6) | (det < 0.0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InvalidInputError(f"{name}[{i}] must be a rotation (orthonormal, det +1); "
                                f"|R^T R - I| = {err[i]:.3g}, det = {det[i]:.6g}", name=name,
                                value=arr[i])
    return arr, batched


#: Largest accepted |y|, |z| of a head target Po from the chest marker [m] (Eq. 38).
MAX_HEAD_OFFSET = 2.0


@dataclass(frozen=True, eq=False)
class HeadTarget:
    """The virtual target at the head, Pm(t) = Pch(t) + R_world_chest(t) Po (Eq. 38).

    Po = (0, y, z) lies in the sagittal plane through the chest marker (no lateral part).
    Chest frame: x to the subject's right (normal to the sagittal plane), y forward, z up,
    so (y, z) are the paper's Table 1 coordinates (about -0.16..-0.07 m and 0.17..0.39 m).

    Attributes:
        y: Po forward (+) / backward (-) from the chest marker [m].
        z: Po up (+) / down (-) from the chest marker [m].
        R_world_chest: Fixed chest orientation (3, 3), used when no per-frame orientation is
            given (torso restrained, as in the paper). Default: upright, facing world +x in
            the project frame (x forward, y left, z up); use the identity for a lab frame
            with X right, Y forward, Z up (the UE-ADL recordings).
    """

    y: float
    z: float
    R_world_chest: FloatArray = field(default_factory=lambda: R_WORLD_CHEST_UPRIGHT.copy())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, HeadTarget):
            return NotImplemented
        return (self.y == other.y and self.z == other.z
                and bool(np.array_equal(self.R_world_chest, other.R_world_chest)))

    def __hash__(self) -> int:
        return hash((self.y, self.z, tuple(self.R_world_chest.ravel().tolist())))

    def __post_init__(self) -> None:
        for name in ("y", "z"):
            # Po is the head target's offset from the chest marker: a head is within
            # MAX_HEAD_OFFSET of the sternum, so anything farther is a bad value
            fval = _validate.real(getattr(self, name), f"HeadTarget.{name}",
                                  bound=MAX_HEAD_OFFSET, unit="m")
            object.__setattr__(self, name, fval)
        R, batched = _rotations(self.R_world_chest, "R_world_chest")
        if batched:
            raise InvalidInputError("R_world_chest must be one (3, 3) rotation",
                                    name="R_world_chest", value=self.R_world_chest)
        R = R[0].copy()
        R.setflags(write=False)
        object.__setattr__(self, "R_world_chest", R)

    @property
    def p_chest_target(self) -> FloatArray:
        """Po = (0, y, z) in the chest frame [m], (3,)."""
        return np.array([0.0, self.y, self.z])

    def position(self, p_chest: npt.ArrayLike, R_world_chest: npt.ArrayLike | None = None,
                 ) -> FloatArray:
        """Pm = Pch + R_world_chest Po (Eq. 38) [m].

        Args:
            p_chest: Chest marker Pch in the world [m], (3,) or (N, 3).
            R_world_chest: Chest orientation(s), (3, 3) or (N, 3, 3) (e.g. from
                :func:`chest_rotation` of several chest markers); None uses the fixed one.

        Returns:
            Pm [m], world, (3,) or (N, 3).

        Raises:
            InvalidInputError: Bad shapes, non-finite values, non-rotations.
        """
        P, bp = _validate.vectors(p_chest, "p_chest", 3)
        if R_world_chest is None:
            R, br = self.R_world_chest[None], False
        else:
            R, br = _rotations(R_world_chest, "R_world_chest")
        if P.shape[0] != 1 and R.shape[0] != 1 and P.shape[0] != R.shape[0]:
            raise InvalidInputError(f"p_chest has {P.shape[0]} rows but R_world_chest has "
                                    f"{R.shape[0]}", name="R_world_chest", value=R.shape)
        out = P + self.y * R[:, :, 1] + self.z * R[:, :, 2]
        return out if (bp or br) else out[0]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: {"type": "HeadTarget", "version": 1, "y", "z", "R_world_chest"}."""
        return {"type": "HeadTarget", "version": 1, "y": self.y, "z": self.z,
                "R_world_chest": self.R_world_chest.tolist()}

    @classmethod
    def from_dict(cls, d: Any) -> HeadTarget:
        """Rebuild from :meth:`to_dict` output, validating every field.

        Raises:
            ParameterFileError: Not a dict, wrong type or version, missing or extra keys,
                or values that are not finite numbers / a rotation matrix.
        """
        if not isinstance(d, dict):
            raise ParameterFileError(f"HeadTarget parameters must be a JSON object, got "
                                     f"{type(d).__name__}")
        expected = {"type", "version", "y", "z", "R_world_chest"}
        missing, extra = expected - d.keys(), d.keys() - expected
        if missing or extra:
            raise ParameterFileError(f"HeadTarget parameters need keys {sorted(expected)}; "
                                     f"missing {sorted(missing)}, unexpected {sorted(extra)}")
        if d["type"] != "HeadTarget" or d["version"] != 1:
            raise ParameterFileError(f"expected type 'HeadTarget' version 1, got "
                                     f"{d['type']!r} version {d['version']!r}")
        for key in ("y", "z"):
            if isinstance(d[key], bool) or not isinstance(d[key], (int, float)):
                raise ParameterFileError(f"HeadTarget {key!r} must be a number [m], got "
                                         f"{d[key]!r}")
        try:
            return cls(y=d["y"], z=d["z"], R_world_chest=np.array(d["R_world_chest"],
                                                                   dtype=np.float64))
        except (InvalidInputError, TypeError, ValueError) as err:
            raise ParameterFileError(f"invalid HeadTarget parameters: {err}") from err


# --- fitting Po (Eq. 39) ----------------------------------------------------

#: Default search region of Po = (y, z) [m] in the chest frame (covers Table 1: y -16..-7 cm,
#: z 17..39 cm).
DEFAULT_Y_RANGE = (-0.30, 0.10)
DEFAULT_Z_RANGE = (0.00, 0.50)
#: Anthropometric search region of Po = (y, z) [m]: where a head centre can be relative to a
#: sternum marker. Union of the paper's Table 1 (10 subjects: 7-16 cm behind, 17-39 cm above
#: the chest marker) and the one recording here with head markers (shared/data/ktk tennis
#: serve: head-marker centre 0.19 m behind, 0.40 m above STRN), rounded outward to 5 cm.
#: A fit on its edge is reported (the data alone do not pin Po there).
HEAD_Y_RANGE = (-0.20, -0.05)
HEAD_Z_RANGE = (0.15, 0.40)
_EXCLUDE = (SwivelFlag.ILL_CONDITIONED | SwivelFlag.AXIS_ALONG_DOWN
            | SwivelFlag.WRIST_AT_SHOULDER | SwivelFlag.ELBOW_ON_AXIS)


@dataclass(frozen=True, eq=False)
class HeadTargetFit:
    """Result of :func:`fit_head_target` (Eq. 39).

    Attributes:
        target: The fitted :class:`HeadTarget`.
        error: Mean absolute swivel error |phi_act - phi_ref| on the used calibration frames
            at the fitted Po [rad].
        y_grid: Grid values of Po's y [m], (ny,).
        z_grid: Grid values of Po's z [m], (nz,).
        error_surface: Mean absolute error on the grid [rad], (ny, nz).
        window: (start, stop) frame indices of the calibration window.
        n_used: Calibration frames scored.
        n_ill_conditioned: Frames excluded because the shoulder-wrist line is near ``down``
            (|n . down| > ILL_CONDITIONED_COS, or along it).
        n_degenerate: Frames excluded for a wrist at the shoulder or an elbow on the axis.
        n_missing: Frames excluded for non-finite coordinates (marker gaps).
        upper_arm_length: U used [m].  forearm_length: L used [m].
    """

    target: HeadTarget
    error: float
    y_grid: FloatArray
    z_grid: FloatArray
    error_surface: FloatArray
    window: tuple[int, int]
    n_used: int
    n_ill_conditioned: int
    n_degenerate: int
    n_missing: int
    upper_arm_length: float
    forearm_length: float

    def __post_init__(self) -> None:
        for name in ("y_grid", "z_grid", "error_surface"):
            getattr(self, name).setflags(write=False)

    @property
    def error_deg(self) -> float:
        """:attr:`error` in degrees."""
        return math.degrees(self.error)


def _points_allow_nan(value: npt.ArrayLike, name: str, n: int | None) -> FloatArray:
    arr = _validate.as_float_array(value, name)
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(N, 3)"
        raise InvalidInputError(f"{name} must have shape {want}, got {arr.shape}", name=name,
                                value=arr.shape)
    return arr


class _SwivelErrorModel:
    """Mean |phi_act - phi_ref(Po)| as a function of Po = (y, z), for fixed frames.

    With f = W - Pm = g - y e_y - z e_z (g = W - Pch, e_y, e_z the chest axes), the
    arguments of phi_ref's atan2 and its side test are linear in f, hence in (y, z); so is
    the rotation of (X, Y) by -phi_act. Per frame three coefficient triples (P, Q, side)
    make each evaluation a handful of multiply-adds and one atan2.
    """

    def __init__(self, S: FloatArray, E: FloatArray, W: FloatArray, C: FloatArray,
                 R: FloatArray, U: float, L: float, a: FloatArray, phi_act: FloatArray,
                 criterion: bool = True) -> None:
        self.criterion = criterion
        d = W - S
        DD = np.einsum("ij,ij->i", d, d)
        ad = d @ a
        ut = DD[:, None] * a - ad[:, None] * d  # D^2 |u~| u
        vt = np.sqrt(DD)[:, None] * np.cross(d, a)  # D^2 |u~| v (same scale)
        sa, ca = np.sin(phi_act)[:, None], np.cos(phi_act)[:, None]
        ph = sa * ut - ca * vt
        qh = ca * ut + sa * vt
        sh = (DD + L * L - U * U)[:, None] * d
        g = W - C
        ey, ez = R[:, :, 1], R[:, :, 2]
        self.coef = np.empty((9, S.shape[0]))
        for k, h in enumerate((ph, qh, sh)):
            self.coef[3 * k] = np.einsum("ij,ij->i", g, h)
            self.coef[3 * k + 1] = -np.einsum("ij,ij->i", ey, h)
            self.coef[3 * k + 2] = -np.einsum("ij,ij->i", ez, h)

    def errors(self, y: FloatArray, z: float) -> FloatArray:
        """Mean abs error [rad] at (y[i], z) for a vector y, shape (len(y),)."""
        c = self.coef
        yy = np.asarray(y, dtype=np.float64)[:, None]
        Pv = np.abs((c[0] + z * c[2]) + yy * c[1])
        Qv = (c[3] + z * c[5]) + yy * c[4]
        Sv = (c[6] + z * c[8]) + yy * c[7]
        if self.criterion:
            np.negative(Qv, out=Qv, where=Sv < 0.0)
        return np.arctan2(Pv, Qv).mean(axis=1)

    def error(self, y: float, z: float) -> float:
        """Mean abs error [rad] at one (y, z)."""
        return float(self.errors(np.array([y]), z)[0])


def fit_head_target(p_shoulder: npt.ArrayLike, p_elbow: npt.ArrayLike, p_wrist: npt.ArrayLike,
                    p_chest: npt.ArrayLike, R_chest: npt.ArrayLike | None = None, *,
                    upper_arm_length: float | None = None, forearm_length: float | None = None,
                    down: npt.ArrayLike = (0.0, 0.0, -1.0), calibration_fraction: float = 0.2,
                    window: tuple[int, int] | None = None,
                    y_range: tuple[float, float] = DEFAULT_Y_RANGE,
                    z_range: tuple[float, float] = DEFAULT_Z_RANGE, grid_step: float = 0.02,
                    refine: bool = True, elbow_side: str = "criterion") -> HeadTargetFit:
    """Fit the head-target offset Po = (y, z) by Eq. 39 on a calibration window.

    Po minimises the mean absolute difference between the measured swivel phi_act (Eq. 6
    inverted, from the measured elbow) and phi_ref of :func:`reference_swivel` with
    Pm = Pch + R_chest Po, over the calibration window (default the first fifth of the
    recording, as in the paper). A grid over the sagittal region ``y_range`` x ``z_range``
    with spacing ``grid_step`` is refined by a bounded Nelder-Mead search from the best grid
    point (scipy.optimize.minimize). Frames with non-finite coordinates, an ill-conditioned
    swivel (|n . down| > ILL_CONDITIONED_COS), a wrist at the shoulder or an elbow on the
    shoulder-wrist line are excluded and counted.

    Args:
        p_shoulder: Shoulder centres S [m], world, (N, 3) (NaN for gaps).
        p_elbow: Elbow centres E [m], (N, 3).
        p_wrist: Wrist centres W [m], (N, 3).
        p_chest: Chest marker Pch [m], (N, 3).
        R_chest: Chest orientation R_world_chest: None (upright in the project frame,
            :data:`R_WORLD_CHEST_UPRIGHT`), one (3, 3) (torso restrained) or (N, 3, 3)
            (from several chest markers, :func:`chest_rotation`).
        upper_arm_length: U [m]; None: the median |E - S| of the used frames.
        forearm_length: L [m]; None: the median |W - E| of the used frames.
        down: Swivel reference vector a of Eq. 2, (3,).
        calibration_fraction: Leading fraction of the recording used when ``window`` is None.
        window: (start, stop) frame indices of the calibration window, overriding the fraction.
        y_range: (min, max) of Po's y [m] (forward +).
        z_range: (min, max) of Po's z [m] (up +).
        grid_step: Grid spacing [m], > 0.
        refine: Refine the best grid point by a local search.
        elbow_side: Which phi_ref is fitted, "criterion" or "away" (:data:`ELBOW_SIDES`).

    Returns:
        :class:`HeadTargetFit`.

    Raises:
        InvalidInputError: Shapes that differ, bad ranges, step, fraction or window, a
            non-rotation R_chest, an unknown ``elbow_side``, or fewer than 10 usable
            calibration frames.
    """
    from scipy.optimize import minimize

    criterion = _elbow_side(elbow_side)

    S_all = _points_allow_nan(p_shoulder, "p_shoulder", None)
    n = S_all.shape[0]
    E_all = _points_allow_nan(p_elbow, "p_elbow", n)
    W_all = _points_allow_nan(p_wrist, "p_wrist", n)
    C_all = _points_allow_nan(p_chest, "p_chest", n)
    a = _validate.unit_vector(down, "down")
    if window is None:
        if not (0.0 < calibration_fraction <= 1.0):
            raise InvalidInputError(f"calibration_fraction must be in (0, 1], got "
                                    f"{calibration_fraction}", name="calibration_fraction",
                                    value=calibration_fraction)
        window = (0, max(1, int(round(calibration_fraction * n))))
    start, stop = (int(window[0]), int(window[1]))
    if not (0 <= start < stop <= n):
        raise InvalidInputError(f"window must satisfy 0 <= start < stop <= {n}, got {window}",
                                name="window", value=window)
    for rng_, name in ((y_range, "y_range"), (z_range, "z_range")):
        if len(rng_) != 2 or not all(map(math.isfinite, rng_)) or not rng_[0] < rng_[1]:
            raise InvalidInputError(f"{name} must be (min, max) with min < max [m], got {rng_}",
                                    name=name, value=rng_)
    grid_step = _validate.real(grid_step, "grid_step", unit="m", positive=True)
    if not (grid_step > 0.0 and math.isfinite(grid_step)):
        raise InvalidInputError(f"grid_step must be > 0 m, got {grid_step}", name="grid_step",
                                value=grid_step)
    sl = slice(start, stop)
    S, E, W, C = S_all[sl], E_all[sl], W_all[sl], C_all[sl]
    if R_chest is None:
        R_fixed = R_WORLD_CHEST_UPRIGHT.copy()
        R = np.broadcast_to(R_fixed, (stop - start, 3, 3))
    else:
        R_arr = _validate.as_float_array(R_chest, "R_chest")
        if R_arr.ndim == 3 and R_arr.shape[0] != n:
            raise InvalidInputError(f"R_chest must have shape (3, 3) or ({n}, 3, 3), got "
                                    f"{R_arr.shape}", name="R_chest", value=R_arr.shape)
        if R_arr.ndim == 3:
            R_arr = R_arr[sl]
        finite_R = np.all(np.isfinite(R_arr.reshape(-1, 9)), axis=1) if R_arr.ndim == 3 else None
        Rv, batched = _rotations(R_arr if finite_R is None else R_arr[finite_R], "R_chest")
        if batched:
            R = np.full((stop - start, 3, 3), np.nan)
            R[finite_R] = Rv
            if Rv.shape[0]:  # chordal mean of the window's chest orientations
                Um, _, Vt = np.linalg.svd(Rv.mean(axis=0))
                R_fixed = Um @ np.diag([1.0, 1.0, np.linalg.det(Um @ Vt)]) @ Vt
            else:
                R_fixed = R_WORLD_CHEST_UPRIGHT.copy()
        else:
            R_fixed = Rv[0]
            R = np.broadcast_to(R_fixed, (stop - start, 3, 3))
    finite = (np.all(np.isfinite(np.concatenate([S, E, W, C], axis=1)), axis=1)
              & np.all(np.isfinite(R.reshape(-1, 9)), axis=1))
    n_missing = int(np.count_nonzero(~finite))
    S, E, W, C, R = S[finite], E[finite], W[finite], C[finite], R[finite]
    if S.shape[0]:
        phi_act, sw_flags = swivel_from_points(S, E, W, a, return_flags=True)
    else:
        phi_act, sw_flags = np.zeros(0), np.zeros(0, dtype=np.int64)
    ill = (sw_flags & (SwivelFlag.ILL_CONDITIONED | SwivelFlag.AXIS_ALONG_DOWN)) != 0
    degenerate = ((sw_flags & (SwivelFlag.WRIST_AT_SHOULDER | SwivelFlag.ELBOW_ON_AXIS)) != 0
                  ) & ~ill
    use = (sw_flags & _EXCLUDE) == 0
    n_used = int(np.count_nonzero(use))
    if n_used < 10:
        raise InvalidInputError(
            f"only {n_used} usable frames in the calibration window {start}:{stop} "
            f"({n_missing} missing, {int(ill.sum())} ill-conditioned, {int(degenerate.sum())} "
            "degenerate); fitting Po needs at least 10", name="window", value=window)
    S, E, W, C, R, phi_act = S[use], E[use], W[use], C[use], R[use], phi_act[use]
    U = (float(np.median(np.linalg.norm(E - S, axis=1))) if upper_arm_length is None
         else _validate.positive_length(upper_arm_length, "upper_arm_length"))
    L = (float(np.median(np.linalg.norm(W - E, axis=1))) if forearm_length is None
         else _validate.positive_length(forearm_length, "forearm_length"))
    model = _SwivelErrorModel(S, E, W, C, np.ascontiguousarray(R), U, L, a, phi_act, criterion)
    ny = int(math.floor((y_range[1] - y_range[0]) / grid_step + 1e-9)) + 1
    nz = int(math.floor((z_range[1] - z_range[0]) / grid_step + 1e-9)) + 1
    y_grid = np.minimum(y_range[0] + grid_step * np.arange(ny), y_range[1])  # no overshoot
    z_grid = np.minimum(z_range[0] + grid_step * np.arange(nz), z_range[1])
    surface = np.empty((ny, nz))
    for j, zj in enumerate(z_grid):
        surface[:, j] = model.errors(y_grid, float(zj))
    i, j = np.unravel_index(int(np.argmin(surface)), surface.shape)
    y0, z0, err = float(y_grid[i]), float(z_grid[j]), float(surface[i, j])
    if refine:
        x0 = np.array([y0, z0])
        h = 0.5 * grid_step
        hy = h if y0 + h <= y_range[1] else -h  # keep the first simplex inside the region
        hz = h if z0 + h <= z_range[1] else -h
        simplex = np.array([x0, x0 + (hy, 0.0), x0 + (0.0, hz)])
        res = minimize(lambda x: model.error(float(x[0]), float(x[1])), x0, method="Nelder-Mead",
                       bounds=(tuple(y_range), tuple(z_range)),
                       options={"initial_simplex": simplex, "xatol": 1e-5, "fatol": 1e-10,
                                "maxiter": 400})
        if float(res.fun) <= err:
            y0, z0, err = float(res.x[0]), float(res.x[1]), float(res.fun)
    return HeadTargetFit(
        target=HeadTarget(y=y0, z=z0, R_world_chest=R_fixed), error=err, y_grid=y_grid,
        z_grid=z_grid, error_surface=surface, window=(start, stop), n_used=n_used,
        n_ill_conditioned=int(ill.sum()), n_degenerate=int(degenerate.sum()),
        n_missing=n_missing, upper_arm_length=U, forearm_length=L)


# --- the reaching workspace used to validate the closed form ----------------


@dataclass(frozen=True)
class ReachingSample:
    """Random shoulder / wrist / head-target geometries of a right arm's reaching workspace.

    World frame at the nominal shoulder: x forward, y left, z up. Arrays (N, 3) [m].
    """

    p_shoulder: FloatArray
    p_wrist: FloatArray
    p_chest: FloatArray
    p_target: FloatArray
    upper_arm_length: float
    forearm_length: float


def sample_reaching_workspace(n: int, rng: np.random.Generator, upper_arm_length: float = 0.29,
                              forearm_length: float = 0.25) -> ReachingSample:
    """Draw ``n`` reaching geometries of a right arm (the validation set of Eq. 28).

    Shoulder at the origin jittered by 1 cm. Wrist at azimuth U(-70, 80) deg from forward
    (positive medial), elevation U(-70, 50) deg, distance U(0.35, 0.97) (U + L) from the
    shoulder. Chest marker N(0.07, 0.04) m in front of, N(0.18, 0.03) m medial to and
    N(0.20, 0.04) m below the shoulder; head target Po = (y, z), y ~ U(-0.16, -0.07) m,
    z ~ U(0.17, 0.39) m (the range of the paper's Table 1), upright chest frame.

    Args:
        n: Number of geometries (>= 1).
        rng: Random generator.
        upper_arm_length: U [m] (default 0.29 m, the UE-ADL subjects).
        forearm_length: L [m] (default 0.25 m).

    Returns:
        :class:`ReachingSample`.

    Raises:
        InvalidInputError: ``n`` < 1 or a non-positive length.
    """
    if int(n) < 1:
        raise InvalidInputError(f"n must be >= 1, got {n}", name="n", value=n)
    n = int(n)
    U = _validate.positive_length(upper_arm_length, "upper_arm_length")
    L = _validate.positive_length(forearm_length, "forearm_length")
    S = rng.normal(0.0, 0.01, (n, 3))
    az = np.radians(rng.uniform(-70.0, 80.0, n))
    el = np.radians(rng.uniform(-70.0, 50.0, n))
    D = rng.uniform(0.35, 0.97, n) * (U + L)
    W = S + D[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                   np.sin(el)], axis=1)
    C = np.stack([rng.normal(0.07, 0.04, n), rng.normal(0.18, 0.03, n),
                  rng.normal(-0.20, 0.04, n)], axis=1)
    y = rng.uniform(-0.16, -0.07, n)
    z = rng.uniform(0.17, 0.39, n)
    R = R_WORLD_CHEST_UPRIGHT
    P = C + y[:, None] * R[:, 1] + z[:, None] * R[:, 2]
    return ReachingSample(S, W, C, P, U, L)
