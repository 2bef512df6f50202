"""The paper's estimator behind the interface: phi_ref (Eqs 26-28, 38-39), phi_fin (Eq. 24).

Wraps :class:`~exo_ctrl.estimation.estimator.SwivelEstimator` with the choices of
``scripts/evaluate_swivel.py`` (head search region, elbow side "away", ||W|| <= 1,
region rule on joint 5, the body frame as the chest frame of Eq. 38, per frame in
the batched path; ``predict_one`` uses the fixed upright one of a restrained torso).

- ``fit`` fits Po (and for ``variant="fin"`` delta_phi) on the population's frames with
  the median U and L of the people in it (one head target for everybody).
- ``adapt`` uses the wearer's U and L; with calibration frames and ``calibrate`` it
  refits Po (and delta_phi) on them, as the paper does (Eq. 39); otherwise it keeps
  the population's fit (zero-shot).
- ``fit_po=False`` keeps the unfitted default head target (the "default Po" baseline).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import SwivelEstimator, default_head_target
from exo_ctrl.estimation.interface import FloatArray, SwivelModel, register
from exo_ctrl.estimation.reference import HEAD_Y_RANGE, HEAD_Z_RANGE
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError, SolverError

VARIANTS = ("ref", "fin")
ELBOW_SIDE = "away"


def _fit(data: SwivelDataset, variant: str, U: float, L: float) -> SwivelEstimator:
    th = data.theta_wrist if variant == "fin" else None
    kw = {"upper_arm_length": U, "forearm_length": L, "down": (0.0, 0.0, -1.0),
          "side": data.side, "norm_rule": "at_most", "elbow_side": ELBOW_SIDE,
          "region_joint": 0, "y_range": HEAD_Y_RANGE, "z_range": HEAD_Z_RANGE}
    try:
        est, _rep = SwivelEstimator.fit(data.p_shoulder, data.p_elbow, data.p_wrist,
                                        data.p_chest, th, R_world_chest=data.R_chest, **kw)
    except (InvalidInputError, SolverError) as err:
        if th is None or (isinstance(err, InvalidInputError) and "region" not in str(err)
                          and "move" not in str(err)):
            raise
        # too few frames on one side of phi_ref, or no residual to fit: no delta_phi
        # (phi_fin = phi_ref)
        est, _rep = SwivelEstimator.fit(data.p_shoulder, data.p_elbow, data.p_wrist,
                                        data.p_chest, None, R_world_chest=data.R_chest, **kw)
    return est


@register
class PaperModel(SwivelModel):
    """phi_ref or phi_fin of Kim & Rosen (2015).

    Attributes:
        variant: "ref" (phi_ref) or "fin" (phi_ref + delta_phi).
        fit_po: Fit the head target (False: the default Po, nothing fitted).
        calibrate: Refit on the wearer's calibration frames in :meth:`adapt`.
        estimator: The fitted :class:`SwivelEstimator`.
    """

    kind = "paper"
    uses_calibration = True

    def __init__(self, variant: str = "fin", fit_po: bool = True, calibrate: bool = True,
                 side: str = "right") -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise InvalidInputError(f"variant must be one of {VARIANTS}, got {variant!r}",
                                    name="variant")
        self.variant = variant
        self.fit_po = bool(fit_po)
        self.calibrate = bool(calibrate)
        self.estimator = SwivelEstimator(default_head_target(), None, 0.29, 0.25,
                                         side=side, elbow_side=ELBOW_SIDE)

    def fit(self, data: SwivelDataset) -> PaperModel:
        """Fit Po (and delta_phi) on the population (median U, L)."""
        U = float(np.median([p.upper_arm_length for p in data.persons.values()]))
        L = float(np.median([p.forearm_length for p in data.persons.values()]))
        if self.fit_po:
            self.estimator = _fit(data, self.variant, U, L)
        else:
            self.estimator = SwivelEstimator(default_head_target(), None, U, L,
                                             side=data.side, elbow_side=ELBOW_SIDE)
        return self

    def _adapt(self, calibration: SwivelDataset | None) -> None:
        p = self._person()
        e = self.estimator
        if calibration is not None and self.calibrate and self.fit_po:
            self.estimator = _fit(calibration, self.variant, p.upper_arm_length,
                                  p.forearm_length)
        else:
            self.estimator = SwivelEstimator(e.head_target, e.orientation, p.upper_arm_length,
                                             p.forearm_length, e.down, e.side, e.elbow_side)

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """Batched estimate [rad] (the adapted U, L; before adapt the fitted ones)."""
        e = self.estimator
        th = inputs.theta_wrist if e.orientation is not None else None
        return np.asarray(e.predict(inputs.p_shoulder, inputs.p_wrist, inputs.p_chest, th,
                                    inputs.R_chest), dtype=np.float64)

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """One estimate [rad] (chest marker and wrist joints used, hand frame not; the chest
        orientation is the head target's fixed upright one, the torso restrained)."""
        self._person()
        t5, t6, t7 = theta_wrist
        return self.estimator.predict_one(tuple(p_shoulder), tuple(p_wrist), tuple(p_chest),
                                          float(t5), float(t6), float(t7))

    def params(self) -> dict[str, Any]:
        """Variant, switches and the SwivelEstimator's own JSON."""
        return {"variant": self.variant, "fit_po": self.fit_po, "calibrate": self.calibrate,
                "estimator": self.estimator.to_dict()}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> PaperModel:
        """From :meth:`params`."""
        variant = _params.string(d, "variant", where, choices=VARIANTS)
        flags = []
        for k in ("fit_po", "calibrate"):
            if not isinstance(d.get(k), bool):
                raise ParameterFileError(f"{where}.{k}: expected true or false")
            flags.append(d[k])
        m = cls(variant, flags[0], flags[1])
        m.estimator = SwivelEstimator.from_dict(_params.section(d, "estimator", where))
        return m
