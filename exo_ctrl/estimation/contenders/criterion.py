"""A physiological criterion: the swivel that minimises the gravity torque of the wearer's arm.

For a wrist held at W, the elbow on its circle (Eqs 1-5) sets where the arm's
weight hangs. With the subject-scaled human arm of
:func:`~exo_ctrl.manipulability.build_human_arm` (spherical shoulder, revolute
elbow, thin-rod segments of masses m_u and m_f), the generalised gravity torque
g(q) has the closed form

    |tau_shoulder| = |(m_u (E - S) / 2 + m_f ((E + W) / 2 - S)) x g|,
    tau_elbow = (m_f (W - E) / 2 x g) . h,  h = unit((E - S) x (W - E)),

(checked against Pinocchio's ``computeGeneralizedGravity`` on that model in the
tests). The criterion's swivel minimises |tau_shoulder|^2 + w_e tau_elbow^2 over
the elbow circle (a 5 deg grid refined by a parabola); ``fit`` chooses the elbow
weight w_e among a few values by the population's mean error.

Gravity is vertical and phi = 0 is the lowest elbow, so this cost is always mirror
symmetric about phi = 0 (the vertical plane through the shoulder-wrist line): its
minima are phi = 0, pi or a pair +-phi*. The criterion takes the elbow-out half
(phi <= 0 for a right arm; the swivel of the left arm is mirrored), the side people use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.interface import FloatArray, SwivelModel, register
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.swivel import elbow_circle

GRAVITY = 9.81
#: Segment masses of the human-arm model [kg] (build_human_arm's defaults).
UPPER_ARM_MASS = 1.8
FOREARM_MASS = 1.73
ELBOW_WEIGHTS = (0.0, 0.25, 1.0, 4.0, 16.0)
_GRID = np.radians(np.arange(-180.0, 180.0, 5.0))
_CHUNK = 4096


def gravity_torque_terms(p_shoulder: FloatArray, p_elbow: FloatArray, p_wrist: FloatArray,
                         upper_arm_mass: float = UPPER_ARM_MASS,
                         forearm_mass: float = FOREARM_MASS,
                         down: Sequence[float] = (0.0, 0.0, -1.0)
                         ) -> tuple[FloatArray, FloatArray]:
    """(|tau_shoulder| [N m], tau_elbow [N m]) of the arm's weight, shapes (...,).

    Args:
        p_shoulder, p_elbow, p_wrist: Centres [m], world, (..., 3) (broadcast).
        upper_arm_mass, forearm_mass: [kg].  down: Unit gravity direction.
    """
    g = GRAVITY * np.asarray(down, dtype=np.float64)
    S, E, W = (np.asarray(p, dtype=np.float64) for p in (p_shoulder, p_elbow, p_wrist))
    r = 0.5 * upper_arm_mass * (E - S) + forearm_mass * (0.5 * (E + W) - S)
    tau_s = np.linalg.norm(np.cross(r, g), axis=-1)
    m_e = np.cross(0.5 * forearm_mass * (W - E), g)
    h = np.cross(E - S, W - E)
    hn = np.linalg.norm(h, axis=-1)
    tau_e = np.where(hn > 1e-12, np.sum(m_e * h, axis=-1) / np.maximum(hn, 1e-12), 0.0)
    return tau_s, tau_e


def _argmin_periodic(cost: FloatArray) -> FloatArray:
    """Grid minimum refined by a parabola through its neighbours, (N,) [rad]."""
    G = cost.shape[1]
    k = np.argmin(cost, axis=1)
    rows = np.arange(cost.shape[0])
    c0 = cost[rows, (k - 1) % G]
    c1 = cost[rows, k]
    c2 = cost[rows, (k + 1) % G]
    ok = np.isfinite(c0) & np.isfinite(c2)
    c0, c2 = np.where(ok, c0, c1), np.where(ok, c2, c1)
    den = c0 - 2.0 * c1 + c2
    step = _GRID[1] - _GRID[0]
    dx = np.where(den > 1e-15, 0.5 * (c0 - c2) / np.where(den > 1e-15, den, 1.0), 0.0)
    return wrap_angle(_GRID[k] + np.clip(dx, -1.0, 1.0) * step)


def minimum_gravity_swivel(p_shoulder: FloatArray, p_wrist: FloatArray, upper_arm_length: float,
                           forearm_length: float, elbow_weight: float = 1.0,
                           side: str = "right") -> FloatArray:
    """The elbow-out swivel [rad] minimising |tau_shoulder|^2 + w_e tau_elbow^2, (N,).

    Args:
        p_shoulder, p_wrist: (N, 3) [m].  upper_arm_length, forearm_length: U, L [m].
        elbow_weight: w_e >= 0.  side: "right" (phi <= 0 kept) or "left" (phi >= 0).
    """
    elbow_in = _GRID > 0.0 if side == "right" else _GRID < 0.0
    S = np.asarray(p_shoulder, dtype=np.float64).reshape(-1, 3)
    W = np.asarray(p_wrist, dtype=np.float64).reshape(-1, 3)
    out = np.empty(S.shape[0])
    c, s = np.cos(_GRID), np.sin(_GRID)
    for a in range(0, S.shape[0], _CHUNK):
        b = min(a + _CHUNK, S.shape[0])
        circ = elbow_circle(S[a:b], W[a:b], upper_arm_length, forearm_length)
        E = (circ.center[:, None, :] + np.asarray(circ.radius)[:, None, None]
             * (c[None, :, None] * circ.u[:, None, :] + s[None, :, None] * circ.v[:, None, :]))
        ts, te = gravity_torque_terms(S[a:b, None, :], E, W[a:b, None, :])
        cost = ts * ts + elbow_weight * te * te
        cost[:, elbow_in] = np.inf  # the elbow-in half (see the module docstring)
        out[a:b] = _argmin_periodic(cost)
    return out


@register
class GravityCriterion(SwivelModel):
    """The minimum-gravity-torque swivel on the subject-scaled arm (see the module docstring).

    Attributes:
        elbow_weight: w_e.
    """

    kind = "gravity_criterion"

    def __init__(self, elbow_weight: float = 1.0, side: str = "right") -> None:
        super().__init__()
        if not (np.isfinite(elbow_weight) and elbow_weight >= 0):
            raise InvalidInputError(f"elbow_weight must be >= 0, got {elbow_weight!r}",
                                    name="elbow_weight")
        if side not in ("right", "left"):
            raise InvalidInputError(f"side must be 'right' or 'left', got {side!r}", name="side")
        self.elbow_weight = float(elbow_weight)
        self.side = side

    def fit(self, data: SwivelDataset, max_frames: int = 4000) -> GravityCriterion:
        """Pick w_e from :data:`ELBOW_WEIGHTS` by the mean error on (a subsample of) ``data``."""
        idx = np.linspace(0, data.n - 1, min(data.n, max_frames)).astype(int)
        sub = data.subset(idx)
        self.side = data.side
        best = (np.inf, self.elbow_weight)
        for w in ELBOW_WEIGHTS:
            self.elbow_weight = w
            err = float(np.mean(np.abs(wrap_angle(sub.phi - self.predict(sub.inputs())))))
            if err < best[0]:
                best = (err, w)
        self.elbow_weight = best[1]
        return self

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """Batched estimate [rad] (each person's own U and L)."""
        out = np.empty(inputs.n)
        UL = np.stack([inputs.upper_arm_length, inputs.forearm_length], axis=1)
        for U, L in np.unique(UL, axis=0):
            m = (UL[:, 0] == U) & (UL[:, 1] == L)
            out[m] = minimum_gravity_swivel(inputs.p_shoulder[m], inputs.p_wrist[m], U, L,
                                            self.elbow_weight, self.side)
        return out

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """One estimate [rad] (the batched grid on one row)."""
        p = self._person()
        return float(minimum_gravity_swivel(np.array([p_shoulder]), np.array([p_wrist]),
                                            p.upper_arm_length, p.forearm_length,
                                            self.elbow_weight, self.side)[0])

    def params(self) -> dict[str, Any]:
        """{"elbow_weight": w_e, "side": ...}."""
        return {"elbow_weight": self.elbow_weight, "side": self.side}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> GravityCriterion:
        """From :meth:`params`."""
        return cls(_params.number(d, "elbow_weight", where, nonnegative=True),
                   _params.string(d, "side", where, choices=("right", "left")))
