"""Hybrids: any model plus the wearer's offset from calibration; a model plus a learned residual."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.features import (
    N_CIRCLE_FEATURES,
    N_POSE_FEATURES,
    circle_hand_features,
    circle_hand_features_one,
    pose_features,
    pose_features_one,
)
from exo_ctrl.estimation.interface import (
    FloatArray,
    SwivelModel,
    circular_mean,
    float_list,
    model_from_dict,
    register,
    wrap_one,
)
from exo_ctrl.exceptions import ParameterFileError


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


#: Candidate ridge weights of :class:`PersonLinear` (per calibration frame, on standardised
#: features).
PERSON_RIDGES = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
#: The calibration protocols simulated on the fitting people to choose the ridge weight.
SELECTION_PROTOCOLS = ("trial1", "first-fifth")


def _correction_features(inputs: SwivelInputs) -> FloatArray:
    return np.hstack([pose_features(inputs.p_shoulder, inputs.p_wrist, inputs.R_hand,
                                    inputs.upper_arm_length, inputs.forearm_length),
                      circle_hand_features(inputs.p_shoulder, inputs.p_wrist, inputs.R_hand)])


def _ridge_fit(A: FloatArray, r: FloatArray, ridge: float) -> FloatArray:
    reg = np.full(A.shape[1], ridge * A.shape[0])
    reg[0] = 0.0
    return np.linalg.solve(A.T @ A + np.diag(reg) + 1e-9 * np.eye(A.shape[1]), A.T @ r)


@register
class PersonLinear(SwivelModel):
    """``base`` plus a linear correction of the wearer's residual fitted on calibration frames.

    The correction is c + beta . z, z the standardised pose and circle-frame hand features
    (:mod:`exo_ctrl.estimation.features`, 22 numbers), a ridge fit on wrap(phi - base) of
    the wearer's calibration frames with weight ``ridge`` times their number (so it is
    pulled toward no correction, i.e. toward ``base``). ``fit`` chooses ``ridge`` from
    :data:`PERSON_RIDGES` by simulating the adaptation on each fitting person
    (:data:`SELECTION_PROTOCOLS`, calibration frames fitted, the others scored; the base's
    residual there is in-sample), never on the person it will be scored on. Zero-shot
    the correction is 0.

    Attributes:
        base: The population model.  ridge: The chosen weight.
        mean, scale: Feature standardisation from the fitting data, (22,).
        beta: (23,), intercept first (zeros until adapted).
    """

    kind = "person_linear"
    uses_calibration = True

    def __init__(self, base: SwivelModel, ridge: float | None = None) -> None:
        super().__init__()
        self.base = base
        self.ridge = ridge
        n = N_POSE_FEATURES + N_CIRCLE_FEATURES
        self.mean = np.zeros(n)
        self.scale = np.ones(n)
        self.beta = np.zeros(n + 1)
        self.selection: dict[str, float] = {}

    def _design(self, inputs: SwivelInputs) -> FloatArray:
        Z = (_correction_features(inputs) - self.mean) / self.scale
        return np.hstack([np.ones((Z.shape[0], 1)), Z])

    def fit(self, data: SwivelDataset) -> PersonLinear:
        """Fit ``base``, the standardisation, and choose the ridge weight (see the class)."""
        self.base.fit(data)
        inputs = data.inputs()
        X = _correction_features(inputs)
        self.mean = X.mean(axis=0)
        sd = X.std(axis=0)
        self.scale = np.where(sd > 1e-9, sd, 1.0)
        self.beta = np.zeros(X.shape[1] + 1)
        if self.ridge is None:
            A = self._design(inputs)
            r = wrap_angle(data.phi - self.base.predict(inputs))
            errs = {lam: [] for lam in PERSON_RIDGES}
            for p in data.participants:
                mine = data.participant == p
                sub = data.subset(mine)
                for proto in SELECTION_PROTOCOLS:
                    cal = sub.calibration_mask(proto)
                    if cal.sum() < A.shape[1] or cal.all():
                        continue
                    Ap, rp = A[mine], r[mine]
                    for lam in PERSON_RIDGES:
                        b = _ridge_fit(Ap[cal], rp[cal], lam)
                        errs[lam].append(float(np.mean(np.abs(wrap_angle(rp[~cal]
                                                                         - Ap[~cal] @ b)))))
            self.selection = {str(lam): float(np.degrees(np.mean(e))) if e else math.inf
                              for lam, e in errs.items()}
            self.ridge = min(PERSON_RIDGES, key=lambda lam: self.selection[str(lam)])
        return self

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        self.base = self.base.adapt(self._person(), None)
        self.beta = np.zeros_like(self.beta)
        if calibration is not None:
            inputs = calibration.inputs()
            r = wrap_angle(calibration.phi - self.base.predict(inputs))
            self.beta = _ridge_fit(self._design(inputs), r,
                                   PERSON_RIDGES[2] if self.ridge is None else self.ridge)

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """wrap(base + correction)."""
        return wrap_angle(self.base.predict(inputs) + self._design(inputs) @ self.beta)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """wrap(base + correction) for one frame."""
        p = self._person()
        phi = self.base.predict_one(p_shoulder, p_wrist, R_hand, p_chest, theta_wrist)
        f = pose_features_one(p_shoulder, p_wrist, R_hand,
                              p.upper_arm_length + p.forearm_length)
        f += circle_hand_features_one(p_shoulder, p_wrist, R_hand)
        b, m, s = self._beta_list, self._mean_list, self._scale_list
        c = b[0]
        for i in range(len(f)):
            c += b[i + 1] * (f[i] - m[i]) / s[i]
        return wrap_one(phi + c)

    @property
    def _beta_list(self) -> list[float]:
        return self.beta.tolist()

    @property
    def _mean_list(self) -> list[float]:
        return self.mean.tolist()

    @property
    def _scale_list(self) -> list[float]:
        return self.scale.tolist()

    def params(self) -> dict[str, Any]:
        """Base, ridge, standardisation, correction and the selection table."""
        return {"base": self.base.to_dict(), "ridge": self.ridge, "mean": self.mean.tolist(),
                "scale": self.scale.tolist(), "beta": self.beta.tolist(),
                "selection_mae_deg": self.selection}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> PersonLinear:
        """From :meth:`params`."""
        n = N_POSE_FEATURES + N_CIRCLE_FEATURES
        ridge = None if d.get("ridge") is None else _params.number(d, "ridge", where,
                                                                    nonnegative=True)
        m = cls(model_from_dict(_params.section(d, "base", where), f"{where}.base"), ridge)
        m.mean = float_list(d, "mean", where, (n,))
        m.scale = float_list(d, "scale", where, (n,))
        if np.any(m.scale <= 0):
            raise ParameterFileError(f"{where}.scale: entries must be > 0")
        m.beta = float_list(d, "beta", where, (n + 1,))
        sel = d.get("selection_mae_deg", {})
        if not isinstance(sel, Mapping):
            raise ParameterFileError(f"{where}.selection_mae_deg: expected an object")
        m.selection = {str(k): float(v) for k, v in sel.items()}
        return m


@register
class CalibrationSwitch(SwivelModel):
    """``calibrated`` when the wearer gave calibration frames, else ``zero_shot``.

    The person-specific model needs calibration frames and falls back to a population
    constant without them; a population model of the pose does better zero-shot. Both
    are fitted on the same people.

    Attributes:
        calibrated: Used after ``adapt`` with frames.  zero_shot: Used otherwise.
        active: Which one predicts ("calibrated" or "zero_shot").
    """

    kind = "calibration_switch"
    uses_calibration = True

    def __init__(self, calibrated: SwivelModel, zero_shot: SwivelModel) -> None:
        super().__init__()
        self.calibrated = calibrated
        self.zero_shot = zero_shot
        self.active = "zero_shot"

    def fit(self, data: SwivelDataset) -> CalibrationSwitch:
        """Fit both models on ``data``."""
        self.calibrated.fit(data)
        self.zero_shot.fit(data)
        return self

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        p = self._person()
        self.active = "zero_shot" if calibration is None else "calibrated"
        if calibration is None:
            self.zero_shot = self.zero_shot.adapt(p, None)
        else:
            self.calibrated = self.calibrated.adapt(p, calibration)

    def _model(self) -> SwivelModel:
        return self.calibrated if self.active == "calibrated" else self.zero_shot

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """The active model's estimate."""
        return self._model().predict(inputs)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """The active model's estimate for one frame."""
        return self._model().predict_one(p_shoulder, p_wrist, R_hand, p_chest, theta_wrist)

    def params(self) -> dict[str, Any]:
        """Both models and which one is active."""
        return {"calibrated": self.calibrated.to_dict(), "zero_shot": self.zero_shot.to_dict(),
                "active": self.active}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> CalibrationSwitch:
        """From :meth:`params`."""
        m = cls(model_from_dict(_params.section(d, "calibrated", where), f"{where}.calibrated"),
                model_from_dict(_params.section(d, "zero_shot", where), f"{where}.zero_shot"))
        m.active = _params.string(d, "active", where, choices=("calibrated", "zero_shot"))
        return m
