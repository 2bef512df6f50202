"""Property-based fuzzing of every public callable of the bad-input campaign (tests/_campaign.py).

Two properties, each over every case of the table:

- junk in one argument (any float including NaN and inf, complex, text, bools, None,
  lists and numpy arrays of any shape and values, dicts) gives a result without NaN
  or an ExoCtrlError, never another exception;
- finite values of the right shape anywhere in [-1e12, 1e12] (degenerate geometry,
  zeros, huge and tiny magnitudes) give the same: no NaN out, only project errors.

Examples per case: ``FUZZ_EXAMPLES`` (a few thousand in all, a few seconds); with
``EXO_CTRL_FUZZ=long`` in the environment, 10^5 in all.
"""

from __future__ import annotations

import os

import _campaign
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

CASES = _campaign.cases()
_PROFILE = os.environ.get("EXO_CTRL_FUZZ", "").strip().lower()
#: Examples in all: 2 properties x 60 cases x 15 = 1,800 by default; EXO_CTRL_FUZZ=long
#: gives 10^5, EXO_CTRL_FUZZ=<number> that many.
FUZZ_TOTAL = 100_000 if _PROFILE == "long" else int(_PROFILE) if _PROFILE.isdigit() else 0
FUZZ_EXAMPLES = FUZZ_TOTAL // (2 * len(CASES)) + 1 if FUZZ_TOTAL else 15

_floats = st.floats(allow_nan=True, allow_infinity=True)
_shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5)
JUNK = st.one_of(
    _floats, st.integers(-10**30, 10**30), st.complex_numbers(), st.text(max_size=8),
    st.booleans(), st.none(), st.lists(_floats, max_size=8),
    st.lists(st.lists(_floats, max_size=4), max_size=4),
    hnp.arrays(np.float64, _shapes, elements=_floats),
    hnp.arrays(np.int64, _shapes), hnp.arrays(np.bool_, _shapes),
    hnp.arrays(np.complex128, _shapes, elements=st.complex_numbers(max_magnitude=10)),
    st.dictionaries(st.text(max_size=3), _floats, max_size=2),
)
_finite = st.one_of(st.floats(-1e12, 1e12), st.sampled_from([0.0, -0.0, 1e-300, -1e-300,
                                                               1e-12, 1.0, -1.0]))

SETTINGS = settings(max_examples=FUZZ_EXAMPLES, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


def _check(case: _campaign.Case, kwargs: dict) -> None:
    kind, detail = _campaign.outcome(case, kwargs)
    assert kind in ("ok", "project"), f"{case.name}: {kind}: {detail}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
@SETTINGS
@given(data=st.data())
def test_junk_in_any_argument_gives_a_project_error_or_a_clean_result(case, data):
    """Junk in one argument: an ExoCtrlError or a NaN-free result, never another exception."""
    key = data.draw(st.sampled_from(case.fuzzed), label="argument")
    kwargs = dict(case.kwargs)
    kwargs[key] = data.draw(JUNK, label=key)
    _check(case, kwargs)


def _numeric(value: object) -> tuple[int, ...] | None:
    """The shape of a numeric (float-valued) argument, None for the others."""
    if isinstance(value, (bool, str)) or value is None:
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return ()
    arr = np.asarray(value)
    return arr.shape if arr.dtype.kind == "f" and arr.size else None


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
@SETTINGS
@given(data=st.data())
def test_finite_values_of_the_right_shape_never_give_nan(case, data):
    """Any finite values of the stated shapes: no NaN out and no non-project exception."""
    keys = [k for k in case.fuzzed if _numeric(case.kwargs[k]) is not None]
    if not keys:
        return
    kwargs = dict(case.kwargs)
    for key in data.draw(st.lists(st.sampled_from(keys), min_size=1, max_size=len(keys),
                                  unique=True), label="arguments"):
        shape = _numeric(case.kwargs[key])
        if shape == ():
            value = data.draw(_finite, label=key)
            kwargs[key] = type(case.kwargs[key])(value) if isinstance(
                case.kwargs[key], float) else value
        else:
            arr = data.draw(hnp.arrays(np.float64, shape, elements=_finite), label=key)
            kwargs[key] = tuple(arr.tolist()) if isinstance(case.kwargs[key], tuple) else arr
    _check(case, kwargs)
