"""The one validation boundary: public inputs are converted and checked here, once.

One set of rules for every public function (the pattern of pink's ``Configuration``:
check at the edge, trust inside):

- numbers are real: Python ``int``/``float`` and numpy integer and floating types are
  accepted; ``bool`` (where a number is meant), ``complex``, strings, ``None`` and other
  objects are refused rather than converted;
- values are finite and of a sane magnitude, ``|x| <= MAX_MAGNITUDE`` in SI units (no
  quantity of this arm is near 1e9 m, rad, s, N or N m; beyond it squares overflow);
  joint positions and swivel angles obey the tighter ``|x| <= MAX_ANGLE`` rad;
- shapes are the stated ones.

Every failure is an :class:`~exo_ctrl.exceptions.InvalidInputError` whose message says
what was wrong and what is expected. Inner code receives float64 arrays that passed.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.geometry import rotation_columns_ok as _rotation_jit

# plain Python on the hot path (no dispatch); the function itself where numba is disabled
_rotation_columns_ok = getattr(_rotation_jit, "py_func", _rotation_jit)

FloatArray = npt.NDArray[np.float64]

#: Largest accepted magnitude of any input value, SI units.
MAX_MAGNITUDE = 1e9
#: Largest accepted magnitude of an angle [rad] (joint position, swivel): beyond it the
#: float spacing of the angle exceeds 1e-12 rad, the accuracy the IK is checked to.
MAX_ANGLE = 1e4
#: Largest accepted distance of a point or tool position from the origin [m].
MAX_LENGTH = 1e6

_REAL_KINDS = frozenset("fiu")
_KIND_NAMES = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes",
               "M": "dates", "m": "time deltas", "V": "records", "O": "objects"}


def _describe(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_real_number(x: object) -> bool:
    return (isinstance(x, (numbers.Real, np.integer, np.floating))
            and not isinstance(x, (bool, np.bool_)))


def as_float_array(value: object, name: str) -> FloatArray:
    """``value`` as a float64 array of real numbers (any shape; finiteness not checked).

    Raises:
        InvalidInputError: ``value`` holds booleans, complex numbers, strings, ``None`` or
            other non-numbers, or is ragged.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    if isinstance(value, (str, bytes)) or value is None:
        raise InvalidInputError(f"{name} must be real numbers, got {_describe(value)}",
                                name=name, value=value)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise InvalidInputError(f"{name} must be a regular array of real numbers, got "
                                f"{_describe(value)}", name=name, value=value) from err
    kind = arr.dtype.kind
    if kind not in _REAL_KINDS:
        if kind == "O" and arr.size and all(_is_real_number(x) for x in arr.flat):
            return arr.astype(np.float64)
        what = _KIND_NAMES.get(kind, str(arr.dtype))
        raise InvalidInputError(f"{name} must be real numbers (int or float), got {what}: "
                                f"{_describe(value)}", name=name, value=value)
    return arr.astype(np.float64, copy=False)


def check_finite(arr: FloatArray, name: str, bound: float = MAX_MAGNITUDE,
                 unit: str = "") -> None:
    """Raise InvalidInputError naming the first entry of ``arr`` that is not finite or
    exceeds ``bound`` in magnitude."""
    ok = np.abs(arr) <= bound  # False for NaN
    if ok.all():
        return
    bad = np.argwhere(~ok)[0]
    idx = tuple(int(i) for i in bad)
    where = "" if arr.ndim == 0 else f"; entry {idx if len(idx) != 1 else idx[0]} is"
    x = arr[tuple(bad)]
    u = f" {unit}" if unit else ""
    raise InvalidInputError(
        f"{name} must be finite with |x| <= {bound:g}{u}{where} {float(x)!r}",
        name=name, value=arr)


def real(value: object, name: str, *, bound: float = MAX_MAGNITUDE, unit: str = "",
         positive: bool = False, nonnegative: bool = False) -> float:
    """One real number as a Python float: finite, ``|x| <= bound``, optionally > 0 or >= 0.

    Accepts int, float, numpy integers and floats, and 0-d real arrays; refuses bool,
    complex, strings and everything else.
    """
    if type(value) is float:
        x = value
    elif _is_real_number(value):
        x = float(value)  # type: ignore[arg-type]
    elif (isinstance(value, np.ndarray) and value.ndim == 0
          and value.dtype.kind in _REAL_KINDS):
        x = float(value)
    else:
        raise InvalidInputError(f"{name} must be a real scalar{' [' + unit + ']' if unit else ''}"
                                f", got {type(value).__name__} {_describe(value)}",
                                name=name, value=value)
    if not abs(x) <= bound:  # NaN fails
        u = f" {unit}" if unit else ""
        raise InvalidInputError(f"{name} must be finite with |x| <= {bound:g}{u}, got {x!r}",
                                name=name, value=value)
    if positive and not x > 0.0:
        raise InvalidInputError(f"{name} must be > 0, got {x!r}", name=name, value=value)
    if nonnegative and not x >= 0.0:
        raise InvalidInputError(f"{name} must be >= 0, got {x!r}", name=name, value=value)
    return x


def angle(value: object, name: str) -> float:
    """One angle [rad] as a float: real, finite, ``|x| <= MAX_ANGLE``."""
    if type(value) is float and -MAX_ANGLE <= value <= MAX_ANGLE:
        return value
    return real(value, name, bound=MAX_ANGLE, unit="rad")


def integer(value: object, name: str, *, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """One integer (Python or numpy int, not bool) within [minimum, maximum]."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidInputError(f"{name} must be an integer, got {type(value).__name__} "
                                f"{_describe(value)}", name=name, value=value)
    n = int(value)
    if (minimum is not None and n < minimum) or (maximum is not None and n > maximum):
        lo = "-inf" if minimum is None else minimum
        hi = "inf" if maximum is None else maximum
        raise InvalidInputError(f"{name} must be an integer in [{lo}, {hi}], got {n}",
                                name=name, value=value)
    return n


def vectors(value: object, name: str, dim: int, *, bound: float = MAX_MAGNITUDE,
            unit: str = "") -> tuple[FloatArray, bool]:
    """Validate a vector (dim,) or batch (N, dim); return (N, dim) and whether it was batched."""
    arr = as_float_array(value, name)
    if arr.ndim == 1 and arr.shape[0] == dim:
        check_finite(arr, name, bound, unit)
        return arr[None, :], False
    if arr.ndim == 2 and arr.shape[1] == dim:
        check_finite(arr, name, bound, unit)
        return arr, True
    raise InvalidInputError(f"{name} must have shape ({dim},) or (N, {dim}), got {arr.shape}",
                            name=name, value=value)


def points(value: object, name: str) -> tuple[FloatArray, bool]:
    """Points [m] of shape (3,) or (N, 3), each coordinate within ``MAX_LENGTH``."""
    return vectors(value, name, 3, bound=MAX_LENGTH, unit="m")


def joint_vectors(value: object, nq: int, name: str = "q", *, bound: float = MAX_ANGLE,
                  unit: str = "rad") -> tuple[FloatArray, bool]:
    """Validate joint vectors of shape (nq,) or (N, nq): positions [rad] within
    ``MAX_ANGLE`` by default; velocities and torques pass ``bound=MAX_MAGNITUDE``."""
    return vectors(value, name, nq, bound=bound, unit=unit)


def joint_vector_fast(value: object, nq: int, name: str = "q") -> FloatArray:
    """Validate one joint vector (nq,) cheaply (the control-loop path); same errors as vectors()."""
    if (type(value) is np.ndarray and value.shape == (nq,) and value.dtype == np.float64
            and value.min() >= -MAX_ANGLE and value.max() <= MAX_ANGLE):  # False for NaN
        return value
    arr, batched = joint_vectors(value, nq, name)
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
    """A finite, strictly positive length [m] (at most ``MAX_LENGTH``)."""
    return real(value, name, bound=MAX_LENGTH, unit="m", positive=True)


def poses(value: object, name: str = "T", *, tol: float = 1e-6) -> tuple[FloatArray, bool]:
    """Validate transforms (4, 4) or (N, 4, 4): finite, orthonormal rotation, last row 0 0 0 1.

    Translations are only checked to be finite and within ``MAX_MAGNITUDE``; callers for
    which a far position means "unreachable" check it against their reach (see
    :func:`far_translation`).
    """
    arr = as_float_array(value, name)
    if arr.shape == (4, 4):
        batched = False
        arr = arr[None]
    elif arr.ndim == 3 and arr.shape[1:] == (4, 4):
        batched = True
    else:
        raise InvalidInputError(f"{name} must have shape (4, 4) or (N, 4, 4), got {arr.shape}",
                                name=name, value=value)
    check_finite(arr, name, math.inf)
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


def far_translation(T: FloatArray) -> tuple[int, float] | None:
    """The first pose of T (N, 4, 4) whose position is beyond ``MAX_LENGTH`` m, with its
    distance from the origin [m] (computed without overflow), or None."""
    t = np.abs(T[:, :3, 3])
    far = ~(t.max(axis=1) <= MAX_LENGTH)
    if not far.any():
        return None
    i = int(np.argmax(far))
    return i, float(math.hypot(*T[i, :3, 3]))


def _unreachable(distance: float, reach: tuple[float, float]) -> Exception:
    from exo_ctrl.exceptions import UnreachableError

    return UnreachableError(distance, reach)


def pose(value: object, name: str = "T_world_tool", *,
         reach: tuple[float, float] | None = None, tol: float = 1e-6) -> list[list[float]]:
    """One rigid transform (4, 4) as nested Python floats, checked as :func:`poses` does.

    A float64 (4, 4) array is checked on floats in one pass: every comparison is written
    so that a NaN or an infinity fails it (a non-finite rotation entry makes its column's
    norm non-finite), and anything that fails goes through :func:`poses` for the precise
    message.

    Args:
        value: The pose.
        name: Its name in messages.
        reach: For an IK target: the arm's (min, max) shoulder-wrist distance [m]; a
            position farther than ``MAX_LENGTH`` m from the origin then raises
            UnreachableError (an absurd target is unreachable, not an overflow).
        tol: Tolerance of the orthonormality and last-row checks.

    Raises:
        InvalidInputError: Not a finite (4, 4) rigid transform.
        UnreachableError: ``reach`` given and the position is beyond ``MAX_LENGTH``.
    """
    if type(value) is np.ndarray and value.shape == (4, 4) and value.dtype.char == "d":
        rows = value.tolist()
        (a0, b0, c0, t0), (a1, b1, c1, t1), (a2, b2, c2, t2), r3 = rows
        m = MAX_LENGTH
        if (_rotation_columns_ok(a0, a1, a2, b0, b1, b2, c0, c1, c2, tol)
                and -m <= t0 <= m and -m <= t1 <= m and -m <= t2 <= m
                and abs(r3[0]) <= tol and abs(r3[1]) <= tol and abs(r3[2]) <= tol
                and abs(r3[3] - 1.0) <= tol):
            return rows
    arr = as_float_array(value, name)
    if arr.shape != (4, 4):
        raise InvalidInputError(f"{name} must be one pose of shape (4, 4), got {arr.shape}",
                                name=name, value=value)
    T, _ = poses(arr, name, tol=tol)
    far = far_translation(T)
    if far is not None:
        if reach is not None:
            raise _unreachable(far[1], reach)
        raise InvalidInputError(f"{name} position must be within {MAX_LENGTH:g} m of the "
                                f"origin, got {T[0, :3, 3].tolist()}", name=name, value=value)
    return T[0].tolist()


def ik_poses(value: object, name: str = "T_world_tool") -> tuple[FloatArray, bool]:
    """Batched IK targets (4, 4) or (N, 4, 4) as :func:`poses`; positions beyond
    ``MAX_LENGTH`` are pulled in along their direction to ``MAX_LENGTH`` (still far out of
    any reach, so such rows come out unreachable rather than as an overflow)."""
    T, batched = poses(value, name)
    t = T[:, :3, 3]
    big = np.abs(t).max(axis=1)
    far = big > MAX_LENGTH
    if far.any():
        T = T.copy()
        T[far, :3, 3] = t[far] * (MAX_LENGTH / big[far])[:, None]
    return T, batched


def point(value: object, name: str, bound: float = MAX_LENGTH,
          unit: str = "m") -> tuple[float, float, float]:
    """One 3-vector as three Python floats, each finite with ``|x| <= bound`` (a point [m]
    by default); the per-cycle path for tuples of floats, numpy (3,) arrays otherwise."""
    if type(value) is tuple and len(value) == 3:
        x, y, z = value
        if (type(x) is float and type(y) is float and type(z) is float
                and -bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound):
            return value  # type: ignore[return-value]
    arr = as_float_array(value, name)
    if arr.shape != (3,):
        raise InvalidInputError(f"{name} must be three numbers, shape (3,), got shape "
                                f"{arr.shape}", name=name, value=value)
    check_finite(arr, name, bound, unit)
    x, y, z = arr.tolist()
    return x, y, z


def check_gappy(arr: FloatArray, name: str, bound: float = MAX_LENGTH, unit: str = "m") -> None:
    """Like :func:`check_finite` where NaN marks a gap (marker data): NaN passes, an
    infinity or a magnitude beyond ``bound`` does not."""
    with np.errstate(invalid="ignore"):
        bad = np.abs(arr) > bound  # False for NaN, True for inf
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidInputError(f"{name} must be finite with |x| <= {bound:g} {unit} (NaN "
                                f"marks a gap); entry {idx} is {float(arr[idx])!r}",
                                name=name, value=arr)
