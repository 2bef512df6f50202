"""Hybrids: any model plus the wearer's offset from calibration; a model plus a learned residual."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.interface import (
    FloatArray,
    SwivelModel,
    circular_mean,
    model_from_dict,
    register,
    wrap_one,
)


@register
class PersonOffset(SwivelModel):
    """``base`` plus the circular mean of the wearer's residual on the calibration frames.

    Zero-shot (no calibration) the offset is 0 and the model is ``base``.

    Attributes:
        base: The wrapped model.  offset: [rad].
    """

    kind = "person_offset"
    uses_calibration = True

    def __init__(self, base: SwivelModel, offset: float = 0.0) -> None:
        super().__init__()
        self.base = base
        self.offset = float(offset)

    def fit(self, data: SwivelDataset) -> PersonOffset:
        """Fit ``base``; the offset is 0 until :meth:`adapt`."""
        self.base.fit(data)
        self.offset = 0.0
        return self

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        self.base = self.base.adapt(self._person(), calibration)
        self.offset = 0.0
        if calibration is not None:
            self.offset = circular_mean(calibration.phi - self.base.predict(calibration.inputs()))

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """wrap(base + offset)."""
        return wrap_angle(self.base.predict(inputs) + self.offset)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """wrap(base + offset) for one frame."""
        return wrap_one(self.base.predict_one(p_shoulder, p_wrist, R_hand, p_chest, theta_wrist)
                        + self.offset)

    def params(self) -> dict[str, Any]:
        """The base model and the offset."""
        return {"base": self.base.to_dict(), "offset": self.offset}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> PersonOffset:
        """From :meth:`params`."""
        return cls(model_from_dict(_params.section(d, "base", where), f"{where}.base"),
                   _params.number(d, "offset", where))


@register
class Residual(SwivelModel):
    """``base`` plus ``learner`` fitted on the residual swivel wrap(phi - base).

    Attributes:
        base: The first model (e.g. a physiological criterion).
        learner: The model of the residual.
    """

    kind = "residual"

    def __init__(self, base: SwivelModel, learner: SwivelModel) -> None:
        super().__init__()
        self.base = base
        self.learner = learner

    def _residual(self, data: SwivelDataset) -> SwivelDataset:
        return dataclasses.replace(data, phi=wrap_angle(data.phi
                                                        - self.base.predict(data.inputs())))

    def fit(self, data: SwivelDataset) -> Residual:
        """Fit ``base`` on ``data``, then ``learner`` on the residual."""
        self.base.fit(data)
        self.learner.fit(self._residual(data))
        return self

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        self.base = self.base.adapt(self._person(), calibration)
        self.learner = self.learner.adapt(
            self._person(), None if calibration is None else self._residual(calibration))

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """wrap(base + learner)."""
        return wrap_angle(self.base.predict(inputs) + self.learner.predict(inputs))

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """wrap(base + learner) for one frame."""
        args = (p_shoulder, p_wrist, R_hand, p_chest, theta_wrist)
        return wrap_one(self.base.predict_one(*args) + self.learner.predict_one(*args))

    def params(self) -> dict[str, Any]:
        """Both models."""
        return {"base": self.base.to_dict(), "learner": self.learner.to_dict()}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> Residual:
        """From :meth:`params`."""
        return cls(model_from_dict(_params.section(d, "base", where), f"{where}.base"),
                   model_from_dict(_params.section(d, "learner", where), f"{where}.learner"))
