"""The swivel-estimator interface: fit on people, adapt to a new one, predict per frame, save.

Every contender of the benchmark (:mod:`exo_ctrl.estimation.contenders`) is a
:class:`SwivelModel`:

- ``fit(data)`` on a :class:`~exo_ctrl.estimation.dataset.SwivelDataset` of other people;
- ``adapt(person, calibration)`` returns a copy made for one wearer: their U, L, height
  and weight (which the robot knows) and optionally a few calibration frames of them
  (None for zero-shot; a contender may ignore them);
- ``predict(inputs)`` batched over :class:`~exo_ctrl.estimation.dataset.SwivelInputs`,
  ``predict_one(...)`` for one control cycle with plain floats;
- ``save(path)`` / :func:`load_model` as JSON (a few contenders keep arrays in the same
  JSON file as lists), validated on load, never pickle.

The swivel is an angle: predictions are wrapped to (-pi, pi] and errors are wrapped
differences (:func:`~exo_ctrl.estimation.estimator.wrap_angle`).
"""

from __future__ import annotations

import copy
import json
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from exo_ctrl.estimation.dataset import Person, SwivelDataset, SwivelInputs
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError

FloatArray = npt.NDArray[np.float64]

FORMAT = "exo_ctrl.SwivelModel"
FORMAT_VERSION = 1

#: kind -> class, filled by :func:`register`.
_KINDS: dict[str, type[SwivelModel]] = {}


def register(cls: type[SwivelModel]) -> type[SwivelModel]:
    """Class decorator: make a :class:`SwivelModel` loadable by its ``kind``."""
    _KINDS[cls.kind] = cls
    return cls


def circular_mean(phi: npt.ArrayLike) -> float:
    """Circular mean of angles [rad] (the angle of the mean unit vector).

    Raises:
        InvalidInputError: No angle given.
    """
    a = np.asarray(phi, dtype=np.float64).ravel()
    if a.size == 0:
        raise InvalidInputError("circular mean of no angle", name="phi")
    return float(np.arctan2(np.mean(np.sin(a)), np.mean(np.cos(a))))


def wrap_one(x: float) -> float:
    """One angle wrapped into (-pi, pi] [rad] (plain float)."""
    if -math.pi < x <= math.pi:
        return x
    y = math.fmod(x + math.pi, 2.0 * math.pi)
    if y <= 0.0:
        y += 2.0 * math.pi
    return y - math.pi


class SwivelModel(ABC):
    """Base class of the swivel estimators (see the module docstring).

    Attributes:
        person: The wearer after :meth:`adapt` (None before).
        provenance: Free-form JSON describing how the parameters were made.
    """

    kind: ClassVar[str] = ""
    #: Whether :meth:`adapt` uses calibration frames (else only the person's constants).
    uses_calibration: ClassVar[bool] = False

    def __init__(self) -> None:
        self.person: Person | None = None
        self.provenance: dict[str, Any] = {}

    # --- the interface -------------------------------------------------------

    @abstractmethod
    def fit(self, data: SwivelDataset) -> SwivelModel:
        """Fit on frames of other people; returns self."""

    def adapt(self, person: Person, calibration: SwivelDataset | None = None) -> SwivelModel:
        """A copy made for one wearer (their constants and, optionally, calibration frames).

        The base version only records the person; contenders that calibrate override
        :meth:`_adapt`.
        """
        if not isinstance(person, Person):
            raise InvalidInputError(f"person must be a Person, got {type(person).__name__}",
                                    name="person")
        out = copy.copy(self)
        out.person = person
        if calibration is not None and calibration.n == 0:
            calibration = None
        out._adapt(calibration)
        return out

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        """Contender-specific adaptation of the copy (default: nothing)."""
        return None

    @abstractmethod
    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """Swivel estimates [rad] in (-pi, pi], (N,)."""

    @abstractmethod
    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """One swivel estimate [rad] for the adapted person (the control-cycle path).

        Args:
            p_shoulder, p_wrist: Centres [m], world, (3,).
            R_hand: Hand frame axes in the world frame, (3, 3).
            p_chest: Chest marker [m] (only the paper's phi_ref uses it).
            theta_wrist: Joints 5-7 [rad] (only the paper's delta_phi uses them).

        Raises:
            InvalidInputError: Not adapted to a person.
        """

    # --- parameters -----------------------------------------------------------

    @abstractmethod
    def params(self) -> dict[str, Any]:
        """The fitted (and adapted) parameters as plain JSON."""

    @classmethod
    @abstractmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> SwivelModel:
        """Rebuild from :meth:`params`, validating every field (ParameterFileError)."""

    def _person(self) -> Person:
        if self.person is None:
            raise InvalidInputError(f"{self.kind}: call adapt(person) before predict_one (it "
                                    "needs the wearer's U and L)", name="person")
        return self.person

    def to_dict(self) -> dict[str, Any]:
        """The whole model as plain JSON (:func:`model_from_dict` reads it)."""
        p = self.person
        return {"format": FORMAT, "version": FORMAT_VERSION, "kind": self.kind,
                "params": self.params(),
                "person": None if p is None else {
                    "participant": p.participant, "upper_arm_length": p.upper_arm_length,
                    "forearm_length": p.forearm_length,
                    "height": None if math.isnan(p.height) else p.height,
                    "weight": None if math.isnan(p.weight) else p.weight},
                "provenance": self.provenance}

    def save(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON."""
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n"
        Path(path).write_text(text, encoding="utf-8")


def model_from_dict(d: Any, where: str = "model") -> SwivelModel:
    """Rebuild any registered :class:`SwivelModel` from :meth:`SwivelModel.to_dict`.

    Raises:
        ParameterFileError: Wrong format or version, unknown kind, bad fields.
    """
    from exo_ctrl.estimation import _params

    if not isinstance(d, Mapping):
        raise ParameterFileError(f"{where}: expected a JSON object, got {type(d).__name__}")
    if d.get("format") != FORMAT or d.get("version") != FORMAT_VERSION:
        raise ParameterFileError(f"{where}: expected format {FORMAT!r} version {FORMAT_VERSION}, "
                                 f"got {d.get('format')!r} version {d.get('version')!r}")
    import exo_ctrl.estimation.contenders  # noqa: F401  (registers the kinds)

    kind = d.get("kind")
    if kind not in _KINDS:
        raise ParameterFileError(f"{where}.kind: unknown {kind!r}; known: {sorted(_KINDS)}")
    model = _KINDS[kind].from_params(_params.section(d, "params", where), f"{where}.params")
    if "person" not in d:
        raise ParameterFileError(f"{where}: missing field 'person' (null for none)")
    if d["person"] is not None:
        pd = _params.section(d, "person", where)
        w = f"{where}.person"
        try:
            model.person = Person(_params.string(pd, "participant", w),
                                  _params.number(pd, "upper_arm_length", w, positive=True),
                                  _params.number(pd, "forearm_length", w, positive=True),
                                  _params.number(pd, "height", w, positive=True,
                                                 allow_nan=True),
                                  _params.number(pd, "weight", w, positive=True,
                                                 allow_nan=True))
        except InvalidInputError as err:
            raise ParameterFileError(f"{w}: {err}") from err
    prov = d.get("provenance", {})
    if not isinstance(prov, Mapping):
        raise ParameterFileError(f"{where}.provenance: expected a JSON object")
    model.provenance = dict(prov)
    return model


def load_model(path: str | Path) -> SwivelModel:
    """Read a model written by :meth:`SwivelModel.save`.

    The file is read defensively (:func:`exo_ctrl.estimation._params.read_json`: a regular
    UTF-8 file of at most 1 MB, no NaN literals or duplicate keys, nested at most 16 deep).

    Raises:
        ParameterFileError: Missing file, not JSON, or invalid fields (the message names it).
    """
    from exo_ctrl.estimation import _params

    p = Path(path)
    d = _params.read_json(p, "swivel estimator")
    try:
        return model_from_dict(d, p.name)
    except ParameterFileError as err:
        raise ParameterFileError(str(err), file=str(p)) from err


def float_list(d: Mapping[str, Any], key: str, where: str, shape: tuple[int, ...] | None = None
               ) -> FloatArray:
    """A nested list of finite numbers as a read-only float array (optionally of a shape)."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    try:
        a = np.array(d[key], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ParameterFileError(f"{where}.{key}: expected numbers: {err}") from err
    if a.dtype != np.float64 or not np.all(np.isfinite(a)):
        raise ParameterFileError(f"{where}.{key}: entries must be finite numbers")
    if shape is not None and a.shape != shape:
        raise ParameterFileError(f"{where}.{key}: expected shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


def int_list(d: Mapping[str, Any], key: str, where: str, length: int | None = None
             ) -> npt.NDArray[np.int64]:
    """A flat list of integers as a read-only int64 array."""
    if key not in d:
        raise ParameterFileError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, int) for x in v):
        raise ParameterFileError(f"{where}.{key}: expected a list of integers")
    a = np.array(v, dtype=np.int64)
    if length is not None and a.shape != (length,):
        raise ParameterFileError(f"{where}.{key}: expected {length} entries, got {a.size}")
    a.setflags(write=False)
    return a
