"""Swivel target sources: what the controller's swivel law may use, and the laws themselves.

A source maps a :class:`SwivelContext` (everything the robot knows from its own joint
measurement) to a target swivel angle phi [rad]: fixed, a function of time, phi_ref of
Eqs 26-28 toward a head target, or a fitted phi_fin estimator (Eq. 24).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class SwivelContext:
    """What a swivel source may use, all from the measured configuration.

    Attributes:
        t: Time [s].
        q: Measured joint positions [rad], (7,) (read-only).
        T_world_tool: Hand pose (4, 4).
        p_world_shoulder, p_world_elbow, p_world_wrist: Joint centres [m], (3,) each.
        phi: Measured swivel angle [rad].
    """

    t: float
    q: FloatArray
    T_world_tool: FloatArray
    p_world_shoulder: FloatArray
    p_world_elbow: FloatArray
    p_world_wrist: FloatArray
    phi: float


class SwivelSource(Protocol):
    """The swivel law: ``source(ctx) -> phi_target`` [rad] for a :class:`SwivelContext`.

    It may raise an :class:`~exo_ctrl.exceptions.ExoCtrlError` or return a non-finite
    value when it has no answer; the controller treats both as a target fault.
    """

    def __call__(self, ctx: SwivelContext) -> float: ...


@dataclass(frozen=True)
class FixedSwivel:
    """A constant target swivel angle.

    Attributes:
        phi: The target [rad].
    """

    phi: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "phi", _validate.angle(self.phi, "phi"))

    def __call__(self, ctx: SwivelContext) -> float:
        """The constant target."""
        return self.phi


@dataclass(frozen=True)
class SwivelTrajectory:
    """A target swivel given as a function of time.

    Attributes:
        function: ``t -> phi`` [s -> rad].
    """

    function: Callable[[float], float]

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise InvalidInputError(f"function must be callable t -> phi [s -> rad], got "
                                    f"{type(self.function).__name__}", name="function",
                                    value=self.function)

    def __call__(self, ctx: SwivelContext) -> float:
        """``function(ctx.t)``."""
        return float(self.function(ctx.t))


@dataclass(frozen=True)
class ReferenceSwivel:
    """phi_ref toward a head target Pm (Eqs 26-28; Pm = Pch + R_chest Po, Eq. 38).

    The reference swivel of the paper's wrist-position part: the elbow plane turned so
    that the arm's longest manipulability axis points from the wrist toward Pm. Uses
    :func:`exo_ctrl.estimation.reference.reference_swivel_scalar` with the measured
    shoulder and wrist centres.

    Attributes:
        p_world_target: Pm [m], world, (3,): fixed, or updated by the caller through
            :meth:`with_target` (a moving head).
        upper_arm_length: U [m].  forearm_length: L [m].
        down: Swivel reference a of Eq. 2, (3,).
    """

    p_world_target: tuple[float, float, float]
    upper_arm_length: float
    forearm_length: float
    down: tuple[float, float, float] = (0.0, 0.0, -1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_world_target",
                           _validate.point(self.p_world_target, "p_world_target"))
        object.__setattr__(self, "upper_arm_length",
                           _validate.positive_length(self.upper_arm_length, "upper_arm_length"))
        object.__setattr__(self, "forearm_length",
                           _validate.positive_length(self.forearm_length, "forearm_length"))
        object.__setattr__(self, "down",
                           tuple(_validate.unit_vector(self.down, "down").tolist()))
        from exo_ctrl.estimation.reference import reference_swivel_scalar

        object.__setattr__(self, "_phi_ref", reference_swivel_scalar)

    @classmethod
    def for_arm(cls, arm: Arm, p_world_target: npt.ArrayLike) -> ReferenceSwivel:
        """The reference swivel with the arm's U, L and down."""
        return cls(_validate.point(p_world_target, "p_world_target"),
                   arm.upper_arm_length, arm.forearm_length, tuple(arm.down.tolist()))

    def with_target(self, p_world_target: npt.ArrayLike) -> ReferenceSwivel:
        """The same law toward another head target Pm [m]."""
        return ReferenceSwivel(_validate.point(p_world_target, "p_world_target"),
                               self.upper_arm_length, self.forearm_length, self.down)

    def __call__(self, ctx: SwivelContext) -> float:
        """phi_ref [rad] for the measured shoulder and wrist centres."""
        phi, _flags = self._phi_ref(ctx.p_world_shoulder.tolist(), ctx.p_world_wrist.tolist(),
                                    self.p_world_target, self.upper_arm_length,
                                    self.forearm_length, self.down)
        return phi


@dataclass(frozen=True)
class EstimatorSwivel:
    """The swivel target of a fitted estimator: phi_fin (Eq. 24) or any benchmark model.

    Takes the paper's :class:`~exo_ctrl.estimation.estimator.SwivelEstimator`, called as
    ``predict_one(p_shoulder, p_wrist, p_chest, theta5, theta6, theta7)``, or a
    :class:`~exo_ctrl.estimation.interface.SwivelModel` (``exo_ctrl.load_estimator(...)``
    adapted to the wearer), called through :class:`ModelSwivel` with the hand frame (the
    tool frame turned by ``R_tool_hand``). The wrist angles passed are the exoskeleton's
    measured joints 5-7 (the wearer's wrist is strapped to them).

    Attributes:
        estimator: The fitted estimator.
        p_world_chest: Chest marker Pch [m], world, (3,) (torso restrained, as in the paper).
        R_tool_hand: Hand axes in the tool frame, (3, 3) (identity for the embedded
            UL-EXO7; :meth:`for_arm` takes ``R_world_tool0^T`` of any arm).
    """

    estimator: Any
    p_world_chest: tuple[float, float, float]
    R_tool_hand: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                  (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        if not callable(getattr(self.estimator, "predict_one", None)):
            raise InvalidInputError("estimator must have predict_one (a SwivelEstimator or a "
                                    "SwivelModel)", name="estimator", value=self.estimator)
        object.__setattr__(self, "p_world_chest",
                           _validate.point(self.p_world_chest, "p_world_chest"))
        from exo_ctrl.estimation.interface import SwivelModel

        model = (ModelSwivel(self.estimator, self.p_world_chest, self.R_tool_hand)
                 if isinstance(self.estimator, SwivelModel) else None)
        object.__setattr__(self, "_model", model)

    @classmethod
    def for_arm(cls, arm: Any, estimator: Any,
                p_world_chest: npt.ArrayLike = (0.0, 0.0, 0.0)) -> EstimatorSwivel:
        """The source with the arm's tool-to-hand rotation (its tool zero pose, transposed)."""
        R0 = np.asarray(arm.T_world_tool0)[:3, :3]
        return cls(estimator, tuple(np.asarray(p_world_chest, dtype=np.float64).tolist()),
                   tuple(tuple(r) for r in R0.T.tolist()))

    def __call__(self, ctx: SwivelContext) -> float:
        """The estimate [rad] for the measured centres (and hand frame) and wrist joints."""
        if self._model is not None:  # type: ignore[attr-defined]
            return self._model(ctx)  # type: ignore[attr-defined]
        q = ctx.q
        return float(self.estimator.predict_one(
            tuple(ctx.p_world_shoulder.tolist()), tuple(ctx.p_world_wrist.tolist()),
            self.p_world_chest, float(q[4]), float(q[5]), float(q[6])))


@dataclass(frozen=True)
class ModelSwivel:
    """The swivel of an adapted estimator model with the per-frame interface of the benchmark.

    Works with any model offering ``predict_one(p_shoulder, p_wrist, R_hand, p_chest,
    theta_wrist) -> phi`` (the estimators' ``SwivelModel``, adapted to the wearer). The
    hand frame is the exoskeleton's tool frame turned by the constant ``R_tool_hand``;
    the wrist angles are the exoskeleton's measured joints 5-7.

    Attributes:
        model: The adapted model.
        p_world_chest: Chest marker Pch [m], world, (3,) (torso restrained).
        R_tool_hand: Hand axes in the tool frame, (3, 3) (``R_world_tool0^T`` for an arm
            whose mocap hand frame is the world axes at the zero pose).
    """

    model: Any
    p_world_chest: tuple[float, float, float]
    R_tool_hand: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                  (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        if not callable(getattr(self.model, "predict_one", None)):
            raise InvalidInputError("model must have predict_one(p_shoulder, p_wrist, R_hand, "
                                    "p_chest, theta_wrist)", name="model", value=self.model)
        p = np.asarray(self.p_world_chest, dtype=np.float64)
        R = np.asarray(self.R_tool_hand, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)) or R.shape != (3, 3):
            raise InvalidInputError("p_world_chest must be a finite (3,) point and R_tool_hand "
                                    "a (3, 3) rotation", name="p_world_chest",
                                    value=self.p_world_chest)
        R.setflags(write=False)
        object.__setattr__(self, "p_world_chest", tuple(p.tolist()))
        object.__setattr__(self, "_R", R)

    def __call__(self, ctx: SwivelContext) -> float:
        """The model's phi [rad] for the measured centres, hand frame and wrist joints."""
        q = ctx.q
        R_hand = ctx.T_world_tool[:3, :3] @ self._R
        return float(self.model.predict_one(
            tuple(ctx.p_world_shoulder.tolist()), tuple(ctx.p_world_wrist.tolist()),
            R_hand.tolist(), self.p_world_chest, (float(q[4]), float(q[5]), float(q[6]))))
