"""The benchmark's swivel estimators, each a :class:`~exo_ctrl.estimation.interface.SwivelModel`.

Importing this package registers every kind so that
:func:`~exo_ctrl.estimation.interface.load_model` can read any of them.
"""

from __future__ import annotations

from exo_ctrl.estimation.contenders.constant import PersonConstant, PopulationConstant
from exo_ctrl.estimation.contenders.criterion import GravityCriterion
from exo_ctrl.estimation.contenders.hybrid import (
    CalibrationSwitch,
    PersonLinear,
    PersonOffset,
    Residual,
)
from exo_ctrl.estimation.contenders.linear import PoseRegression
from exo_ctrl.estimation.contenders.paper import PaperModel
from exo_ctrl.estimation.contenders.trees import GradientBoosting, TreeEnsemble

__all__ = ["CalibrationSwitch", "GradientBoosting", "GravityCriterion", "PaperModel",
           "PersonConstant", "PersonLinear", "PersonOffset", "PopulationConstant",
           "PoseRegression", "Residual", "TreeEnsemble"]
