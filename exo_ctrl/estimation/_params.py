"""Checked reading of saved parameter dictionaries (JSON objects) into numbers and vectors."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import ParameterFileError

FloatArray = npt.NDArray[np.float64]


def section(d: Any, key: str, where: str) -> Mapping[str, Any]:
    """``d[key]`` as a mapping, or ParameterFileError naming the field."""
    if not isinstance(d, Mapping):
        raise ParameterFileError(f"{where}: expected a JSON object, got {type(d).__name__}")
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, Mapping):
        raise ParameterFileError(f"{where}.{key}: expected a JSON object, got {type(v).__name__}")
    return v


def number(d: Mapping[str, Any], key: str, where: str, *, positive: bool = False,
           nonnegative: bool = False, allow_nan: bool = False) -> float:
    """A finite float field (NaN accepted as null when ``allow_nan``)."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if v is None and allow_nan:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterFileError(f"{where}.{key}: expected a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        if allow_nan and math.isnan(x):
            return x
        raise ParameterFileError(f"{where}.{key}: must be finite, got {v!r}")
    if positive and x <= 0:
        raise ParameterFileError(f"{where}.{key}: must be > 0, got {x}")
    if nonnegative and x < 0:
        raise ParameterFileError(f"{where}.{key}: must be >= 0, got {x}")
    return x


def integer(d: Mapping[str, Any], key: str, where: str, *, choices: tuple[int, ...] = ()) -> int:
    """An integer field, optionally one of ``choices``."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise ParameterFileError(f"{where}.{key}: expected an integer, got {v!r}")
    if choices and v not in choices:
        raise ParameterFileError(f"{where}.{key}: must be one of {list(choices)}, got {v}")
    return int(v)


def string(d: Mapping[str, Any], key: str, where: str, *, choices: tuple[str, ...] = ()) -> str:
    """A string field, optionally one of ``choices``."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, str):
        raise ParameterFileError(f"{where}.{key}: expected a string, got {v!r}")
    if choices and v not in choices:
        raise ParameterFileError(f"{where}.{key}: must be one of {list(choices)}, got {v!r}")
    return v


def vector(d: Mapping[str, Any], key: str, where: str, length: int, *,
           positive: bool = False) -> FloatArray:
    """A list of ``length`` finite numbers."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, list) or len(v) != length or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
        raise ParameterFileError(f"{where}.{key}: expected a list of {length} numbers, got {v!r}")
    arr = np.array(v, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ParameterFileError(f"{where}.{key}: entries must be finite, got {v!r}")
    if positive and np.any(arr <= 0):
        raise ParameterFileError(f"{where}.{key}: entries must be > 0, got {v!r}")
    return arr
