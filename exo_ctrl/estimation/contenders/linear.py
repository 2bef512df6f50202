"""Ridge regression of the swivel on the wrist pose, in the style of Zanchettin et al. (2013).

Zanchettin, Bascetta, Rocco, "Achieving humanlike motion: resolving redundancy for
anthropomorphic industrial manipulators" (IEEE RAM 2013) regress the swivel on the
hand pose. Here: the pose features of :mod:`exo_ctrl.estimation.features`,
standardised, optionally expanded to all products of degree 2, and a ridge
(Tikhonov) least-squares fit of wrap(phi - c), c the population's circular mean.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.features import N_POSE_FEATURES, pose_features, pose_features_one
from exo_ctrl.estimation.interface import (
    FloatArray,
    SwivelModel,
    circular_mean,
    float_list,
    register,
    wrap_one,
)
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError


def _n_terms(degree: int) -> int:
    k = N_POSE_FEATURES
    return 1 + k + (k * (k + 1) // 2 if degree == 2 else 0)


@register
class PoseRegression(SwivelModel):
    """phi = c + w . terms(standardised pose features), a ridge fit.

    Attributes:
        degree: 1 (linear) or 2 (with every product of two features).
        ridge: Tikhonov weight on the standardised terms (not the intercept).
        centre: c [rad].  mean, scale: Standardisation of the features, (13,).
        weights: (n_terms,), intercept first.
    """

    kind = "pose_regression"

    def __init__(self, degree: int = 1, ridge: float = 1.0) -> None:
        super().__init__()
        if degree not in (1, 2):
            raise InvalidInputError(f"degree must be 1 or 2, got {degree!r}", name="degree")
        if not ridge >= 0:
            raise InvalidInputError(f"ridge must be >= 0, got {ridge!r}", name="ridge")
        self.degree = degree
        self.ridge = float(ridge)
        self.centre = 0.0
        self.mean = np.zeros(N_POSE_FEATURES)
        self.scale = np.ones(N_POSE_FEATURES)
        self.weights = np.zeros(_n_terms(degree))
        self._iu = np.triu_indices(N_POSE_FEATURES)

    def _terms(self, Z: FloatArray) -> FloatArray:
        cols = [np.ones((Z.shape[0], 1)), Z]
        if self.degree == 2:
            cols.append(Z[:, self._iu[0]] * Z[:, self._iu[1]])
        return np.hstack(cols)

    def _features(self, inputs: SwivelInputs) -> FloatArray:
        return pose_features(inputs.p_shoulder, inputs.p_wrist, inputs.R_hand,
                             inputs.upper_arm_length, inputs.forearm_length)

    def fit(self, data: SwivelDataset) -> PoseRegression:
        """Ridge least squares on every frame of ``data``."""
        X = self._features(data.inputs())
        self.centre = circular_mean(data.phi)
        y = wrap_angle(data.phi - self.centre)
        self.mean = X.mean(axis=0)
        self.scale = np.where(X.std(axis=0) > 1e-9, X.std(axis=0), 1.0)
        A = self._terms((X - self.mean) / self.scale)
        G = A.T @ A
        reg = np.full(A.shape[1], self.ridge)
        reg[0] = 0.0
        self.weights = np.linalg.solve(G + np.diag(reg) + 1e-9 * np.eye(A.shape[1]), A.T @ y)
        return self

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """Batched estimate [rad]."""
        Z = (self._features(inputs) - self.mean) / self.scale
        return wrap_angle(self.centre + self._terms(Z) @ self.weights)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """One estimate [rad] for the adapted person."""
        p = self._person()
        f = pose_features_one(p_shoulder, p_wrist, R_hand,
                              p.upper_arm_length + p.forearm_length)
        z = (np.array(f) - self.mean) / self.scale
        w = self.weights
        k = N_POSE_FEATURES
        out = w[0] + float(z @ w[1:k + 1])
        if self.degree == 2:
            out += float((z[self._iu[0]] * z[self._iu[1]]) @ w[k + 1:])
        return wrap_one(self.centre + out)

    def params(self) -> dict[str, Any]:
        """Degree, ridge, centre, standardisation and weights."""
        return {"degree": self.degree, "ridge": self.ridge, "centre": self.centre,
                "mean": self.mean.tolist(), "scale": self.scale.tolist(),
                "weights": self.weights.tolist()}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> PoseRegression:
        """From :meth:`params`."""
        degree = _params.integer(d, "degree", where, choices=(1, 2))
        m = cls(degree, _params.number(d, "ridge", where, nonnegative=True))
        m.centre = _params.number(d, "centre", where)
        m.mean = float_list(d, "mean", where, (N_POSE_FEATURES,))
        m.scale = float_list(d, "scale", where, (N_POSE_FEATURES,))
        if np.any(m.scale <= 0):
            raise ParameterFileError(f"{where}.scale: entries must be > 0")
        m.weights = float_list(d, "weights", where, (_n_terms(degree),))
        return m
