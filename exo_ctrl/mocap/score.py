"""Functional joint centre by SCoRE (symmetrical centre of rotation estimation).

Two segments joined by a ball joint share one point c that is fixed in both:
with the poses (R_a, t_a), (R_b, t_b) of the two segments' clusters in every
frame, R_a c_a + t_a = R_b c_b + t_b. SCoRE (Ehrig et al., J Biomech 2006)
finds c_a and c_b by linear least squares over all frames,
[R_a  -R_b] [c_a; c_b] = t_b - t_a, and takes the world centre as the midpoint
of the two carried points. The per-frame distance between the two carried points
is the residual (zero for a perfect ball joint and rigid clusters). The problem
is well posed only when the joint rotates about at least two axes over the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError, SolverError

FloatArray = npt.NDArray[np.float64]

#: Largest condition number of the stacked system accepted as enough rotation.
MAX_CONDITION = 1e6


@dataclass(frozen=True, eq=False)
class ScoreResult:
    """A functional joint centre.

    Attributes:
        c_a: The centre in segment a's reference coordinates [m], shape (3,).
        c_b: The centre in segment b's reference coordinates [m], shape (3,).
        residual: Distance between the centre carried by a and by b [m], per frame (N,).
        rms: Root-mean-square of ``residual`` [m].
        condition: Condition number of the stacked least-squares system.
        n_frames: Frames used.
    """

    c_a: FloatArray
    c_b: FloatArray
    residual: FloatArray
    rms: float
    condition: float
    n_frames: int


def score_center(T_world_a: npt.ArrayLike, T_world_b: npt.ArrayLike) -> ScoreResult:
    """Joint centre fixed in two moving segments, by SCoRE least squares.

    Args:
        T_world_a: Poses of segment a (reference coordinates -> world), shape (N, 4, 4);
            frames with NaN are left out.
        T_world_b: Poses of segment b, shape (N, 4, 4).

    Returns:
        The :class:`ScoreResult`.

    Raises:
        InvalidInputError: Shapes differ or are not (N, 4, 4), or fewer than 3 usable frames.
        SolverError: The segments do not rotate enough about each other (condition number
            above :data:`MAX_CONDITION`): the centre is not defined by the data.
    """
    Ta = _validate.as_float_array(T_world_a, "T_world_a")
    Tb = _validate.as_float_array(T_world_b, "T_world_b")
    if Ta.ndim != 3 or Ta.shape[1:] != (4, 4) or Ta.shape != Tb.shape:
        raise InvalidInputError(f"T_world_a and T_world_b must both have shape (N, 4, 4), got "
                                f"{Ta.shape} and {Tb.shape}", name="T_world_a")
    ok = np.all(np.isfinite(Ta), axis=(1, 2)) & np.all(np.isfinite(Tb), axis=(1, 2))
    Ta, Tb = Ta[ok], Tb[ok]
    N = Ta.shape[0]
    if N < 3:
        raise InvalidInputError(f"SCoRE needs at least 3 frames with both poses, got {N}",
                                name="T_world_a")
    A = np.concatenate([Ta[:, :3, :3], -Tb[:, :3, :3]], axis=2).reshape(3 * N, 6)
    b = (Tb[:, :3, 3] - Ta[:, :3, 3]).reshape(3 * N)
    # Centre the translations' mean out of the conditioning: solve in the given coordinates.
    s = np.linalg.svd(A, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    if cond > MAX_CONDITION:
        raise SolverError(f"SCoRE is ill-posed: condition number {cond:.3g} > {MAX_CONDITION:g}; "
                          "the segments must rotate about at least two axes in the data",
                          status=cond)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    c_a, c_b = x[:3], x[3:]
    pa = np.einsum("nij,j->ni", Ta[:, :3, :3], c_a) + Ta[:, :3, 3]
    pb = np.einsum("nij,j->ni", Tb[:, :3, :3], c_b) + Tb[:, :3, 3]
    residual = np.linalg.norm(pa - pb, axis=1)
    return ScoreResult(c_a, c_b, residual, float(np.sqrt(np.mean(residual ** 2))), cond, N)


def carry_center(result: ScoreResult, T_world_a: npt.ArrayLike,
                 T_world_b: npt.ArrayLike) -> FloatArray:
    """World joint centre in each frame: the midpoint of c_a and c_b carried by their segments.

    Args:
        result: From :func:`score_center`.
        T_world_a, T_world_b: Segment poses, shape (N, 4, 4) (NaN rows give NaN).

    Returns:
        Joint centre [m], shape (N, 3).
    """
    Ta = _validate.as_float_array(T_world_a, "T_world_a")
    Tb = _validate.as_float_array(T_world_b, "T_world_b")
    pa = np.einsum("nij,j->ni", Ta[:, :3, :3], result.c_a) + Ta[:, :3, 3]
    pb = np.einsum("nij,j->ni", Tb[:, :3, :3], result.c_b) + Tb[:, :3, 3]
    return 0.5 * (pa + pb)
