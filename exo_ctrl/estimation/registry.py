"""Named contenders of the benchmark and the shipped estimators (``load_estimator``).

:data:`CONTENDERS` maps a benchmark name to a factory of an unfitted
:class:`~exo_ctrl.estimation.interface.SwivelModel`. :func:`load_estimator` reads
a shipped model by name ("default": the benchmark's winner, "paper": the paper's
phi_fin, both fitted on all eight UE-ADL participants; the JSON records how) or a
model file by path.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from exo_ctrl.estimation.contenders import (
    CalibrationSwitch,
    GradientBoosting,
    GravityCriterion,
    PaperModel,
    PersonConstant,
    PersonLinear,
    PersonOffset,
    PopulationConstant,
    PoseRegression,
    Residual,
)
from exo_ctrl.estimation.interface import SwivelModel, load_model
from exo_ctrl.exceptions import EstimatorNotFound

#: Folder of the shipped models (package data).
MODELS_DIR = Path(__file__).resolve().parent / "models"

CONTENDERS: dict[str, Callable[[], SwivelModel]] = {
    "population_constant": PopulationConstant,
    "person_constant": PersonConstant,
    "paper_ref_default_po": lambda: PaperModel("ref", fit_po=False),
    "paper_ref": lambda: PaperModel("ref"),
    "paper_fin": lambda: PaperModel("fin"),
    "zanchettin": lambda: PoseRegression(1, ridge=1.0),
    "ridge_quadratic": lambda: PoseRegression(2, ridge=10.0),
    "gbm": GradientBoosting,
    "gravity": GravityCriterion,
    "gravity+gbm": lambda: Residual(GravityCriterion(), GradientBoosting()),
    "zanchettin+offset": lambda: PersonOffset(PoseRegression(1, ridge=1.0)),
    "ridge_quadratic+offset": lambda: PersonOffset(PoseRegression(2, ridge=10.0)),
    "gbm+offset": lambda: PersonOffset(GradientBoosting()),
    "gravity+offset": lambda: PersonOffset(GravityCriterion()),
    "gravity+gbm+offset": lambda: PersonOffset(Residual(GravityCriterion(),
                                                        GradientBoosting())),
    "person_linear": lambda: PersonLinear(PopulationConstant()),
    "zanchettin+linear": lambda: PersonLinear(PoseRegression(1, ridge=1.0)),
    "gbm+linear": lambda: PersonLinear(GradientBoosting()),
    "gravity+gbm+linear": lambda: PersonLinear(Residual(GravityCriterion(),
                                                        GradientBoosting())),
    "person_linear|gbm": lambda: CalibrationSwitch(PersonLinear(PopulationConstant()),
                                                   GradientBoosting()),
}


def make_contender(name: str) -> SwivelModel:
    """A fresh, unfitted contender by benchmark name.

    Raises:
        EstimatorNotFound: Unknown name (lists the known ones).
    """
    if name not in CONTENDERS:
        raise EstimatorNotFound(name, sorted(CONTENDERS))
    return CONTENDERS[name]()


def shipped_names() -> list[str]:
    """Names of the models shipped in the package."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.json"))


def load_estimator(name_or_path: str | Path = "default") -> SwivelModel:
    """A fitted swivel estimator: "default", "paper", or a JSON file written by ``save``.

    Call ``.adapt(person, calibration)`` on the result before ``predict_one``.

    Raises:
        EstimatorNotFound: Not a shipped name and not an existing file.
        ParameterFileError: The file is invalid.
    """
    s = str(name_or_path)
    shipped = MODELS_DIR / f"{s}.json"
    if "/" not in s and "\\" not in s and not s.endswith(".json") and shipped.exists():
        return load_model(shipped)
    p = Path(s)
    if p.is_file():
        return load_model(p)
    raise EstimatorNotFound(s, shipped_names())
