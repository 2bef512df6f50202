"""Input validation shared by the public functions: shapes, finiteness, rotations."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]


def as_float_array(value: object, name: str) -> FloatArray:
    """``value`` as a float64 array, or InvalidInputError if it is not numeric."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be numeric, got {type(value).__name__}",
                                name=name, value=value) from err
    return arr


def check_finite(arr: FloatArray, name: str) -> None:
    """Raise InvalidInputError naming the first non-finite entry of ``arr``."""
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        idx = tuple(int(i) for i in bad)
        raise InvalidInputError(
            f"{name} must be finite; entry {idx if len(idx) != 1 else idx[0]} is "
            f"{arr[tuple(bad)]!r}", name=name, value=arr)


def vectors(value: object, name: str, dim: int) -> tuple[FloatArray, bool]:
    """Validate a vector (dim,) or batch (N, dim); return (N, dim) and whether it was batched."""
    arr = as_float_array(value, name)
    if arr.ndim == 1 and arr.shape[0] == dim:
        check_finite(arr, name)
        return arr[None, :], False
    if arr.ndim == 2 and arr.shape[1] == dim:
        check_finite(arr, name)
        return arr, True
    raise InvalidInputError(f"{name} must have shape ({dim},) or (N, {dim}), got {arr.shape}",
                            name=name, value=value)


def joint_vectors(value: object, nq: int, name: str = "q") -> tuple[FloatArray, bool]:
    """Validate joint positions of shape (nq,) or (N, nq)."""
    return vectors(value, name, nq)


def joint_vector_fast(value: object, nq: int, name: str = "q") -> FloatArray:
    """Validate one joint vector (nq,) cheaply (the control-loop path); same errors as vectors()."""
    if (type(value) is np.ndarray and value.shape == (nq,) and value.dtype == np.float64
            and math.isfinite(value.dot(value))):
        return value
    arr, batched = vectors(value, name, nq)
    if batched:
        raise InvalidInputError(f"{name} must have shape ({nq},), got {arr.shape}", name=name,
                                value=value)
    return arr[0]


def unit_vector(value: object, name: str) -> FloatArray:
    """A finite non-zero 3-vector, normalised."""
    arr = as_float_array(value, name)
    if arr.shape != (3,):
        raise InvalidInputError(f"{name} must have shape (3,), got {arr.shape}", name=name,
                                value=value)
    check_finite(arr, name)
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise InvalidInputError(f"{name} must be a non-zero vector, got {arr.tolist()}",
                                name=name, value=value)
    return arr / norm


def positive_length(value: object, name: str) -> float:
    """A finite, strictly positive length [m]."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be a number, got {value!r}", name=name,
                                value=value) from err
    if not np.isfinite(x) or x <= 0.0:
        raise InvalidInputError(f"{name} must be a finite length > 0 m, got {value!r}",
                                name=name, value=value)
    return x


def poses(value: object, name: str = "T", *, tol: float = 1e-6) -> tuple[FloatArray, bool]:
    """Validate transforms (4, 4) or (N, 4, 4): finite, orthonormal rotation, last row 0 0 0 1."""
    arr = as_float_array(value, name)
    if arr.shape == (4, 4):
        batched = False
        arr = arr[None]
    elif arr.ndim == 3 and arr.shape[1:] == (4, 4):
        batched = True
    else:
        raise InvalidInputError(f"{name} must have shape (4, 4) or (N, 4, 4), got {arr.shape}",
                                name=name, value=value)
    check_finite(arr, name)
    R = arr[:, :3, :3]
    ortho = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = (ortho > tol) | (det < 0.0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InvalidInputError(
            f"{name}[{i}] rotation is not orthonormal with det +1 within {tol:g} "
            f"(|R^T R - I| = {ortho[i]:.3g}, det = {det[i]:.6g})", name=name, value=value)
    last = np.abs(arr[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    if np.any(last > tol):
        i = int(np.argmax(last > tol))
        raise InvalidInputError(f"{name}[{i}] last row must be [0, 0, 0, 1], got "
                                f"{arr[i, 3].tolist()}", name=name, value=value)
    return arr, batched
