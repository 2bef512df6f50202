"""The two constant baselines: the population's mean swivel and the person's own."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.interface import FloatArray, SwivelModel, circular_mean, register


@register
class PopulationConstant(SwivelModel):
    """The circular mean swivel of the people it was fitted on, for everybody.

    Attributes:
        phi: The constant [rad].
    """

    kind = "population_constant"

    def __init__(self, phi: float = 0.0) -> None:
        super().__init__()
        self.phi = float(phi)

    def fit(self, data: SwivelDataset) -> PopulationConstant:
        """The circular mean of ``data.phi``."""
        self.phi = circular_mean(data.phi)
        return self

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """The constant for every frame."""
        return np.full(inputs.n, self.phi)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """The constant."""
        return self.phi

    def params(self) -> dict[str, Any]:
        """{"phi": rad}."""
        return {"phi": self.phi}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> PopulationConstant:
        """From :meth:`params`."""
        return cls(_params.number(d, "phi", where))


@register
class PersonConstant(PopulationConstant):
    """The wearer's own circular mean swivel over the calibration frames (the baseline).

    Without calibration frames (zero-shot) it is the population constant.
    """

    kind = "person_constant"
    uses_calibration = True

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        if calibration is not None:
            self.phi = circular_mean(calibration.phi)
