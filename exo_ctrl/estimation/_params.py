"""Checked reading of saved parameter dictionaries (JSON objects) into numbers and vectors."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl._files import regular_file_size
from exo_ctrl._validate import MAX_MAGNITUDE
from exo_ctrl.exceptions import ParameterFileError

FloatArray = npt.NDArray[np.float64]

#: Largest parameter file read [bytes] (a fitted estimator is about 2 KB).
MAX_FILE_BYTES = 1 << 20
#: Deepest nesting of JSON objects and lists accepted (the format uses 4).
MAX_DEPTH = 16
#: Largest integer field accepted.
MAX_INTEGER = 10**12


def _no_constants(name: str) -> float:
    raise ValueError(f"the JSON constant {name} is not a number this format accepts")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def _depth(x: Any, limit: int) -> int:
    """Nesting depth of a parsed JSON value (stops counting past ``limit``)."""
    if limit < 0:
        return 0
    if isinstance(x, dict):
        return 1 + max((_depth(v, limit - 1) for v in x.values()), default=0)
    if isinstance(x, list):
        return 1 + max((_depth(v, limit - 1) for v in x), default=0)
    return 0


def read_json(path: str | Path, what: str) -> Any:
    """A small UTF-8 JSON file, read defensively: the parsed value.

    Refuses what is not a regular file (a FIFO or a device would block or never end), a
    file over :data:`MAX_FILE_BYTES`, bytes that are not UTF-8 (UTF-16, a pickle), JSON
    that does not parse, NaN/Infinity literals, duplicate keys, integers too long to
    convert, and nesting deeper than :data:`MAX_DEPTH`.

    Raises:
        ParameterFileError: Naming the file and what is wrong.
    """
    p = Path(path)
    regular_file_size(p, MAX_FILE_BYTES, f"{what} JSON",
                      lambda msg: ParameterFileError(msg, file=str(p)))
    try:
        with open(p, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ParameterFileError(f"cannot read {what} {p}: {err}", file=str(p)) from err
    if len(raw) > MAX_FILE_BYTES:
        raise ParameterFileError(f"{p} is larger than {MAX_FILE_BYTES} bytes", file=str(p))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterFileError(f"{p} is not UTF-8 text ({err.reason} at byte {err.start}); "
                                 f"expected a {what} JSON file", file=str(p)) from err
    try:
        value = json.loads(text, parse_constant=_no_constants,
                           object_pairs_hook=_unique_keys)
    except RecursionError as err:
        raise ParameterFileError(f"{p} nests deeper than {MAX_DEPTH} levels", file=str(p)) \
            from err
    except ValueError as err:  # JSONDecodeError, constants, duplicate keys, huge integers
        raise ParameterFileError(f"{p} is not valid {what} JSON: {err}", file=str(p)) from err
    if _depth(value, MAX_DEPTH + 1) > MAX_DEPTH:
        raise ParameterFileError(f"{p} nests deeper than {MAX_DEPTH} levels", file=str(p))
    return value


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
           nonnegative: bool = False, allow_nan: bool = False,
           bound: float = MAX_MAGNITUDE) -> float:
    """A finite float field with ``|x| <= bound`` (NaN accepted as null when ``allow_nan``)."""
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
    if abs(x) > bound:
        raise ParameterFileError(f"{where}.{key}: must be within +-{bound:g}, got {x!r}")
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
    if not -MAX_INTEGER <= v <= MAX_INTEGER:
        raise ParameterFileError(f"{where}.{key}: must be within +-{MAX_INTEGER}, got {v}")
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
           positive: bool = False, bound: float = MAX_MAGNITUDE) -> FloatArray:
    """A list of ``length`` finite numbers with ``|x| <= bound``."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, list) or len(v) != length or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
        raise ParameterFileError(f"{where}.{key}: expected a list of {length} numbers, got {v!r}")
    arr = np.array(v, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ParameterFileError(f"{where}.{key}: entries must be finite, got {v!r}")
    if np.any(np.abs(arr) > bound):
        raise ParameterFileError(f"{where}.{key}: entries must be within +-{bound:g}, got {v!r}")
    if positive and np.any(arr <= 0):
        raise ParameterFileError(f"{where}.{key}: entries must be > 0, got {v!r}")
    return arr
