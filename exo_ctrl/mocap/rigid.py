"""Rigid registration of a marker cluster (least-squares rotation, Kabsch / SVD), batched.

A cluster of M >= 3 markers glued to a segment moves rigidly, up to skin
motion and reconstruction noise. Given its marker positions in a reference
trial (the static calibration) and in every frame of a motion trial, the
frame's pose (R, t) with p_frame = R p_ref + t is the least-squares rigid fit
(Kabsch: centre both sets, SVD of the 3x3 cross-covariance, a sign fix so that
det R = +1). Markers missing in a frame are left out of that frame's fit; a
frame with fewer than three markers, or with collinear ones, gets no pose.
Landmarks measured in the reference trial are carried into the frame by the
same (R, t).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Smallest second singular value [m^2] of the centred cluster for a defined rotation.
_MIN_SPREAD = 1e-10


@dataclass(frozen=True, eq=False)
class RigidFit:
    """Poses of a cluster in N frames relative to its reference positions.

    Attributes:
        R: Rotation, p_frame = R p_ref + t, shape (N, 3, 3) (NaN where not ``valid``).
        t: Translation [m], shape (N, 3).
        rms: Root-mean-square distance [m] between the fitted and the measured markers of
            each frame, shape (N,) (the fit residual; NaN where not ``valid``).
        n_markers: Markers used in each frame's fit, shape (N,).
        valid: Whether the frame has a pose (>= 3 non-collinear markers), shape (N,).
    """

    R: FloatArray
    t: FloatArray
    rms: FloatArray
    n_markers: npt.NDArray[np.int64]
    valid: npt.NDArray[np.bool_]

    @property
    def T(self) -> FloatArray:
        """The poses as homogeneous transforms, shape (N, 4, 4)."""
        T = np.zeros((self.R.shape[0], 4, 4))
        T[:, :3, :3] = self.R
        T[:, :3, 3] = self.t
        T[:, 3, 3] = 1.0
        return T

    def apply(self, p_ref: npt.ArrayLike) -> FloatArray:
        """Carry points given in the reference trial into every frame.

        Args:
            p_ref: Points in the reference trial's frame [m], shape (3,) or (K, 3).

        Returns:
            The points in each frame [m], shape (N, 3) or (N, K, 3); NaN where not valid.
        """
        p, batched = _validate.vectors(p_ref, "p_ref", 3)
        out = np.einsum("nij,kj->nki", self.R, p) + self.t[:, None, :]
        return out if batched else out[:, 0, :]


def register_cluster(p_ref: npt.ArrayLike, p: npt.ArrayLike) -> RigidFit:
    """Least-squares rigid pose of a marker cluster in each frame (Kabsch / SVD).

    Args:
        p_ref: The cluster's markers in the reference trial [m], shape (M, 3), M >= 3,
            finite and not collinear.
        p: The same markers in N frames [m], shape (N, M, 3) or (M, 3); NaN marks a
            missing marker.

    Returns:
        The :class:`RigidFit` (batched over N; N = 1 for an (M, 3) input).

    Raises:
        InvalidInputError: Shapes disagree, or the reference is non-finite, has fewer than
            three markers, or is collinear.
    """
    ref = _validate.as_float_array(p_ref, "p_ref")
    cur = _validate.as_float_array(p, "p")
    if ref.ndim != 2 or ref.shape[1] != 3 or ref.shape[0] < 3:
        raise InvalidInputError(f"p_ref must have shape (M, 3) with M >= 3, got {ref.shape}",
                                name="p_ref")
    _validate.check_finite(ref, "p_ref")
    _validate.check_gappy(cur, "p")
    if cur.ndim == 2:
        cur = cur[None]
    if cur.ndim != 3 or cur.shape[1:] != ref.shape:
        raise InvalidInputError(f"p must have shape (N, {ref.shape[0]}, 3) to match p_ref, got "
                                f"{np.shape(p)}", name="p")
    ref_c = ref - ref.mean(axis=0)
    if np.linalg.svd(ref_c, compute_uv=False)[1] ** 2 < _MIN_SPREAD:
        raise InvalidInputError("p_ref markers are collinear: a rotation is not defined",
                                name="p_ref")
    w = np.all(np.isfinite(cur), axis=2).astype(np.float64)  # (N, M)
    n = w.sum(axis=1)
    X = np.where(w[..., None] > 0, cur, 0.0)
    safe_n = np.maximum(n, 1.0)[:, None]
    c_ref = (w @ ref) / safe_n  # (N, 3)
    c_cur = np.einsum("nm,nmk->nk", w, X) / safe_n
    A = (ref[None] - c_ref[:, None]) * w[..., None]  # (N, M, 3)
    B = (X - c_cur[:, None]) * w[..., None]
    H = np.einsum("nmi,nmj->nij", A, B)  # sum_m a b^T
    Uh, s, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", Vt, Uh)))
    d[d == 0] = 1.0
    D = np.zeros_like(H)
    D[:, 0, 0] = 1.0
    D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = np.einsum("nji,njk,nlk->nil", Vt, D, Uh)  # V D U^T
    t = c_cur - np.einsum("nij,nj->ni", R, c_ref)
    valid = (n >= 3) & (s[:, 1] > _MIN_SPREAD)
    fitted = np.einsum("nij,mj->nmi", R, ref) + t[:, None, :]
    err2 = np.where(w > 0, np.sum((fitted - X) ** 2, axis=2), 0.0)
    rms = np.sqrt(err2.sum(axis=1) / safe_n[:, 0])
    R[~valid] = np.nan
    t[~valid] = np.nan
    rms[~valid] = np.nan
    return RigidFit(R, t, rms, n.astype(np.int64), valid)
