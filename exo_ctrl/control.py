"""The swivel controller: from measured joints to torques that set the elbow (Fig. 2).

Kim & Rosen 2015 (Section 3, Eq. 24, Fig. 2): the estimated swivel angle
phi_fin is "converted to the joint torque to configure the desired swivel angle
on the exoskeleton", on top of gravity and friction compensation running in the
background (Section 4.3). One :meth:`SwivelController.step` at 1 kHz does:

1. check the measurement (finite, inside the joint range, no jump larger than
   the velocity limits allow since the last valid sample);
2. kinematics from the measured q (Pinocchio): hand pose T_world_tool, shoulder,
   elbow and wrist centres, their Jacobians, the swivel angle phi (Eq. 6
   inverted) and its rate;
3. the target swivel from a pluggable :class:`SwivelSource` (fixed, a function
   of time, phi_ref of Eqs 26-28 from a head target, or a fitted phi_fin
   estimator), clamped into the feasible swivel arcs of the current hand pose
   and IK branch, and shaped by a critically damped second-order reference
   model with rate and acceleration limits (the rate also capped so that the
   self-motion's joint rates stay within the velocity limits);
4. optionally the closed-form IK at the commanded swivel with q_ref = q (the
   desired configuration; its failure marks the target infeasible). The
   null-space law below needs no IK: its desired self-motion comes in closed
   form from the Jacobians, and the feasible arcs (computed from the IK
   equations by :mod:`exo_ctrl.ik.feasible`) keep the command inside the
   joint limits;
5. compensation g(q) + C(q, v) v + tau_f(v) from :mod:`exo_ctrl.dynamics`;
6. the torque law, a soft stop near the joint limits, saturation to the URDF
   effort limits.

Torque law (``law="null_space"``, the default). The desired motion is the
self-motion: the elbow turns about the shoulder-wrist axis while the hand stays
where the wearer holds it. With the 6x7 hand Jacobian J and the swivel
gradient J_phi = d phi / d q, the square augmented Jacobian [J; J_phi] maps
joint rates to (hand twist, swivel rate); its inverse gives the self-motion
direction z (J z = 0, J_phi z = 1) and a right inverse J# of J. The
controller asks for the joint acceleration

    a_des = z s + J# (-dJ/dt v),
    s = d2phi_cmd + k_p (phi_cmd - phi) + k_d (dphi_cmd - dphi)  (|s| limited),

and applies tau = M(q) a_des + g(q) + C(q, v) v + tau_f(v). The swivel part
M z s lies in the dynamically consistent null space of the hand: M^-1 (M z s)
= z s gives J a = 0, so it produces no force at the hand and the wearer does not
feel it (transparency), whatever the stiffness of their grip; the swivel
error then obeys the decoupled linear law d2e + k_d de + k_p e = 0. The second
term cancels the hand acceleration dJ/dt v that moving along the curved
self-motion manifold would otherwise cause. The alternative
``law="joint_pd"``, a joint-space PD toward the IK configuration
tau = M (K_p (q_ik - q) - K_d v) + compensation, is kept for comparison: its
damping acts on every joint, so it resists the wearer's hand motion, and its
straight joint-space path to q_ik moves the hand for large swivel errors.

Faults. The controller never returns a non-finite torque. When the input is
unusable (a NaN or inf in q, v or t, q outside the joint range by more than
``range_tolerance``, |v| above ``velocity_margin`` times the velocity limit,
or a jump |q - q_last_valid| larger than ``jump_margin`` times the velocity
limit times the periods since the last valid sample, so that a persistent
offset is accepted once that much time has passed), it holds the last safe
command, fading it with time constant ``fade_time`` toward gravity compensation
at the last valid q, and sets the fault bits and HOLDING in the status. When the target is
unusable (the source raises or returns a non-finite value, the clamp or the IK
finds the pose unreachable or no swivel within the limits), the controller keeps
pulling toward the last valid target with a gain fading over ``fade_time``, then
releases it: the torque is the compensation plus a damping of the swivel rate,
and the command follows the measured swivel so that recovery is smooth. The
controller recovers on the first valid input.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from exo_ctrl.arm import Arm
from exo_ctrl.dynamics import FrictionModel
from exo_ctrl.exceptions import (
    ExoCtrlError,
    InvalidInputError,
    ModelError,
    NoFeasibleSolution,
    UnreachableError,
)

FloatArray = npt.NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_TWO_PI = 2.0 * math.pi
LAWS = ("null_space", "joint_pd")


def wrap_angle(x: float) -> float:
    """``x`` wrapped into [-pi, pi) [rad]."""
    return (x + math.pi) % _TWO_PI - math.pi


# --- status -------------------------------------------------------------------


class ControlFlag(enum.IntFlag):
    """What happened in one controller step (bit flags; see :data:`FAULTS`)."""

    OK = 0
    INPUT_NONFINITE = 1  #: a NaN or inf in q or v
    INPUT_JUMP = 2  #: q moved more than the velocity limits allow since the last valid sample
    INPUT_OUT_OF_RANGE = 4  #: q beyond the joint range, or |v| beyond the velocity limits
    TIME_INVALID = 8  #: t not finite or not increasing
    TARGET_INVALID = 16  #: the swivel source raised or returned a non-finite value
    TARGET_INFEASIBLE = 32  #: the IK found the hand unreachable or no solution within limits
    SINGULAR = 64  #: the self-motion is ill-defined here (arm stretched, singular wrist)
    HOLDING = 128  #: the torque is the held last safe command fading to gravity compensation
    SATURATED = 256  #: at least one torque was clipped to its effort limit
    SOFT_STOP = 512  #: a joint is inside the soft-stop margin of a limit
    RATE_LIMITED = 1024  #: the swivel command moved at its rate limit
    CLAMPED = 2048  #: the target swivel was clamped into the feasible interval
    RECOVERED = 4096  #: first valid step after a fault


#: The fault bits: the input or target could not be used.
FAULTS = (ControlFlag.INPUT_NONFINITE | ControlFlag.INPUT_JUMP | ControlFlag.INPUT_OUT_OF_RANGE
          | ControlFlag.TIME_INVALID | ControlFlag.TARGET_INVALID
          | ControlFlag.TARGET_INFEASIBLE)
INPUT_FAULTS = (ControlFlag.INPUT_NONFINITE | ControlFlag.INPUT_JUMP
                | ControlFlag.INPUT_OUT_OF_RANGE | ControlFlag.TIME_INVALID)
# plain ints for the 1 kHz path (IntFlag arithmetic costs about 1 us per operation)
_SATURATED = int(ControlFlag.SATURATED)
_HOLDING = int(ControlFlag.HOLDING)
_TIME_INVALID = int(ControlFlag.TIME_INVALID)
_INPUT_NONFINITE = int(ControlFlag.INPUT_NONFINITE)
_INPUT_OUT_OF_RANGE = int(ControlFlag.INPUT_OUT_OF_RANGE)
_INPUT_JUMP = int(ControlFlag.INPUT_JUMP)
_RECOVERED = int(ControlFlag.RECOVERED)
_TARGET_INVALID = int(ControlFlag.TARGET_INVALID)
_TARGET_INFEASIBLE = int(ControlFlag.TARGET_INFEASIBLE)
_CLAMPED = int(ControlFlag.CLAMPED)
_RATE_LIMITED = int(ControlFlag.RATE_LIMITED)
_SINGULAR = int(ControlFlag.SINGULAR)
_SOFT_STOP = int(ControlFlag.SOFT_STOP)


@dataclass(frozen=True, slots=True)
class ControlStatus:
    """What one controller step reports beside the torque.

    Attributes:
        flags: :class:`ControlFlag` bits.
        phi: Measured swivel angle [rad] (the last valid one during an input fault).
        phi_target: Target swivel in use [rad]: the source's, after clamping; during a target
            fault the held last valid one; nan when there is none (released, input fault).
        phi_command: Rate-limited swivel command the torque law used [rad].
        swivel_rate: Measured swivel rate [rad/s].
        q_desired: IK configuration at ``phi_command`` [rad], (7,), or None (no IK, fault).
        cycles_since_valid: Periods since the last valid input (0 when this one is valid).
    """

    flags: ControlFlag
    phi: float
    phi_target: float
    phi_command: float
    swivel_rate: float
    q_desired: FloatArray | None
    cycles_since_valid: int

    @property
    def fault(self) -> bool:
        """Whether any fault bit is set."""
        return bool(self.flags & FAULTS)


# --- swivel target sources ----------------------------------------------------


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
        p = np.asarray(self.p_world_target, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidInputError(f"p_world_target must be a finite (3,) point [m], got "
                                    f"{self.p_world_target!r}", name="p_world_target",
                                    value=self.p_world_target)
        object.__setattr__(self, "p_world_target", tuple(p.tolist()))
        object.__setattr__(self, "down", tuple(float(x) for x in self.down))
        from exo_ctrl.estimation.reference import reference_swivel_scalar

        object.__setattr__(self, "_phi_ref", reference_swivel_scalar)

    @classmethod
    def for_arm(cls, arm: Arm, p_world_target: npt.ArrayLike) -> ReferenceSwivel:
        """The reference swivel with the arm's U, L and down."""
        return cls(tuple(np.asarray(p_world_target, dtype=np.float64).tolist()),
                   arm.upper_arm_length, arm.forearm_length, tuple(arm.down.tolist()))

    def with_target(self, p_world_target: npt.ArrayLike) -> ReferenceSwivel:
        """The same law toward another head target Pm [m]."""
        return ReferenceSwivel(tuple(np.asarray(p_world_target, dtype=np.float64).tolist()),
                               self.upper_arm_length, self.forearm_length, self.down)

    def __call__(self, ctx: SwivelContext) -> float:
        """phi_ref [rad] for the measured shoulder and wrist centres."""
        phi, _flags = self._phi_ref(ctx.p_world_shoulder.tolist(), ctx.p_world_wrist.tolist(),
                                    self.p_world_target, self.upper_arm_length,
                                    self.forearm_length, self.down)
        return phi


@dataclass(frozen=True)
class EstimatorSwivel:
    """The swivel target from a fitted estimator, per control cycle.

    Takes either a :class:`~exo_ctrl.estimation.interface.SwivelModel` (every contender
    of the benchmark and ``exo_ctrl.load_estimator(...)``, adapted to the wearer with
    ``.adapt(person, calibration)``), called as ``predict_one(p_shoulder, p_wrist,
    R_world_hand, p_chest, theta_wrist)``, or the paper's
    :class:`~exo_ctrl.estimation.estimator.SwivelEstimator`, called as
    ``predict_one(p_shoulder, p_wrist, p_chest, theta5, theta6, theta7)``. The wrist
    angles passed are the exoskeleton's measured joints 5-7 (the wearer's wrist is
    strapped to them); the hand frame is the tool frame turned by ``R_tool_hand``.

    Attributes:
        estimator: The fitted estimator.
        p_world_chest: Chest marker Pch [m], world, (3,) (torso restrained, as in the paper).
        R_tool_hand: Hand axes in the tool frame, (3, 3) (:meth:`for_arm` takes the arm's;
            identity for the embedded UL-EXO7, whose tool frame is aligned with the hand
            frame of :mod:`exo_ctrl.mocap.anatomy` at the zero pose).
    """

    estimator: Any
    p_world_chest: tuple[float, float, float] = (0.0, 0.0, 0.0)
    R_tool_hand: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                           (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        if not callable(getattr(self.estimator, "predict_one", None)):
            raise InvalidInputError("estimator must have predict_one (a SwivelModel or a "
                                    "SwivelEstimator)", name="estimator", value=self.estimator)
        p = np.asarray(self.p_world_chest, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidInputError(f"p_world_chest must be a finite (3,) point [m], got "
                                    f"{self.p_world_chest!r}", name="p_world_chest",
                                    value=self.p_world_chest)
        object.__setattr__(self, "p_world_chest", tuple(p.tolist()))
        R = np.asarray(self.R_tool_hand, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
            raise InvalidInputError("R_tool_hand must be a (3, 3) rotation", name="R_tool_hand",
                                    value=self.R_tool_hand)
        object.__setattr__(self, "R_tool_hand", tuple(tuple(r) for r in R.tolist()))
        from exo_ctrl.estimation.interface import SwivelModel

        object.__setattr__(self, "_model", isinstance(self.estimator, SwivelModel))
        object.__setattr__(self, "_R", R)

    @classmethod
    def for_arm(cls, arm: Arm, estimator: Any,
                p_world_chest: npt.ArrayLike = (0.0, 0.0, 0.0)) -> EstimatorSwivel:
        """The source with the arm's tool-to-hand rotation (tool zero pose^T)."""
        R0 = np.asarray(arm.T_world_tool0)[:3, :3]
        return cls(estimator, tuple(np.asarray(p_world_chest, dtype=np.float64).tolist()),
                   tuple(tuple(r) for r in R0.T.tolist()))

    def __call__(self, ctx: SwivelContext) -> float:
        """The estimate [rad] for the measured centres, hand frame and wrist joints."""
        q = ctx.q
        if self._model:  # type: ignore[attr-defined]
            R_hand = ctx.T_world_tool[:3, :3] @ self._R  # type: ignore[attr-defined]
            return float(self.estimator.predict_one(
                ctx.p_world_shoulder, ctx.p_world_wrist, R_hand, self.p_world_chest,
                (float(q[4]), float(q[5]), float(q[6]))))
        return float(self.estimator.predict_one(
            tuple(ctx.p_world_shoulder.tolist()), tuple(ctx.p_world_wrist.tolist()),
            self.p_world_chest, float(q[4]), float(q[5]), float(q[6])))


# --- gains ----------------------------------------------------------------------


@dataclass(frozen=True)
class ControllerGains:
    """Gains and limits of :class:`SwivelController`.

    Attributes:
        swivel_stiffness: k_p of the swivel error law [1/s^2] (natural frequency^2).
        swivel_damping: k_d [1/s] (2 zeta omega).
        max_swivel_acceleration: |s| limit [rad/s^2]: bounds the swivel torque.
        swivel_rate_limit: Largest rate of the swivel command [rad/s].
        swivel_command_acceleration: Largest acceleration of the swivel command [rad/s^2].
        swivel_command_bandwidth: Natural frequency of the command's reference model [rad/s].
        joint_stiffness: K_p of ``law="joint_pd"`` [1/s^2].
        joint_damping: K_d of ``law="joint_pd"`` [1/s].
        soft_stop_margin: Distance from a joint limit where the soft stop begins [rad].
        soft_stop_stiffness: Soft-stop spring [1/s^2]: joint i inside the margin by depth d
            gets M_ii * soft_stop_stiffness * d away from the limit.
        soft_stop_damping: Soft-stop damping [1/s] at the limit: -M_ii * soft_stop_damping
            * (d / margin) * v_i while the joint moves toward the limit (zero at the edge of
            the margin, so the torque stays continuous).
        friction_gain: Fraction of the modelled friction to compensate, in [0, 1].
        coriolis: Compensate C(q, v) v.
        drift_compensation: Cancel the hand acceleration dJ/dt v (null-space law).
    """

    swivel_stiffness: float = 400.0
    swivel_damping: float = 40.0
    max_swivel_acceleration: float = 80.0
    swivel_rate_limit: float = 2.0
    swivel_command_acceleration: float = 40.0
    swivel_command_bandwidth: float = 20.0
    joint_stiffness: float = 400.0
    joint_damping: float = 40.0
    soft_stop_margin: float = 0.1
    soft_stop_stiffness: float = 900.0
    soft_stop_damping: float = 60.0
    friction_gain: float = 1.0
    coriolis: bool = True
    drift_compensation: bool = True

    def __post_init__(self) -> None:
        for name in ("swivel_stiffness", "swivel_damping", "max_swivel_acceleration",
                     "swivel_rate_limit", "swivel_command_acceleration",
                     "swivel_command_bandwidth", "joint_stiffness",
                     "joint_damping", "soft_stop_margin", "soft_stop_stiffness",
                     "soft_stop_damping", "friction_gain"):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0.0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {x!r}",
                                        name=name, value=x)
        if self.friction_gain > 1.0:
            raise InvalidInputError(f"friction_gain must be in [0, 1], got {self.friction_gain}",
                                    name="friction_gain", value=self.friction_gain)
        if 0.0 in (self.swivel_rate_limit, self.max_swivel_acceleration,
                   self.swivel_command_acceleration, self.swivel_command_bandwidth):
            raise InvalidInputError("swivel_rate_limit, swivel_command_acceleration, "
                                    "swivel_command_bandwidth and max_swivel_acceleration "
                                    "must be > 0",
                                    name="swivel_rate_limit", value=self.swivel_rate_limit)


# --- IK and clamp hooks -----------------------------------------------------------

#: ``ik(arm, T_world_tool, phi, q_ref) -> q`` (7,); raises UnreachableError/NoFeasibleSolution.
IKFunction = Callable[[Arm, FloatArray, float, FloatArray], FloatArray]
#: ``clamp(arm, T_world_tool, phi, q) -> phi'``: the nearest feasible swivel for the hand pose
#: and the branch of the measured q; raises UnreachableError/NoFeasibleSolution.
ClampFunction = Callable[[Arm, FloatArray, float, FloatArray], float]


def _find(*names: str) -> Any:
    """The first attribute ``module:attr`` of exo_ctrl that exists, or None."""
    import importlib

    for spec in names:
        mod_name, attr = spec.split(":")
        try:
            mod = importlib.import_module(mod_name)
        except ImportError:
            continue
        fn = getattr(mod, attr, None)
        if fn is not None:
            return fn
    return None


def default_ik() -> IKFunction | None:
    """The closed-form IK of :mod:`exo_ctrl.ik` as an :data:`IKFunction`, None if absent."""
    solve = _find("exo_ctrl.ik:solve_ik", "exo_ctrl.ik.closed_form:solve_ik")
    if solve is None:
        return None

    def ik(arm: Arm, T: FloatArray, phi: float, q_ref: FloatArray) -> FloatArray:
        return solve(arm, T, phi, q_ref=q_ref, respect_limits=True).q

    return ik


def _crba_is_symmetric(arm: Arm) -> bool:
    """Whether this Pinocchio's ``crba`` returns the full symmetric M (checked at 5 poses)."""
    data = arm.create_data()
    rng = np.random.default_rng(0)
    for q in arm.random_configurations(5, rng):
        M = np.array(pin.crba(arm.model, data, q))
        if not np.array_equal(M, M.T) or np.count_nonzero(np.tril(M, -1)) == 0:
            return False
    return True


class FeasibleSwivelClamp:
    """Clamp into the feasible swivel arcs of the IK branch the arm is on (a :data:`ClampFunction`).

    The arcs (:func:`exo_ctrl.ik.feasible.feasible_swivel_intervals`, about 0.3 ms) and
    the branch of the measured q (the branch whose solution at the measured swivel is
    nearest to q) are recomputed every ``period`` calls; in between, the call only
    clamps to the cached arcs (a few us). At 1 kHz and ``period`` = 20 the arcs are at
    most 20 ms old: the hand moves little in that time, and the soft stops take what
    the stale arcs miss.

    The arcs are shrunk by ``margin`` at both ends: an arc ends where a joint reaches a
    limit or where two IK branches merge, and a branch merge is a singularity of the
    self-motion (joint rates per unit swivel rate grow without bound there). The swivel
    therefore stays on the arm's current branch: a target beyond a merge is held
    ``margin`` short of it (CLAMPED in the status) rather than driven through the
    singular configuration.

    Args:
        period: Calls between refreshes, >= 1.
        margin: Inward margin at each arc end [rad], >= 0.

    Raises:
        ModelError: exo_ctrl.ik.feasible is not installed.
        InvalidInputError: ``period`` < 1 or a negative margin.
    """

    def __init__(self, period: int = 20, margin: float = 0.05) -> None:
        intervals = _find("exo_ctrl.ik.feasible:feasible_swivel_intervals")
        branches = _find("exo_ctrl.ik.feasible:branch_configurations")
        to_arcs = _find("exo_ctrl.ik.feasible:clamp_to_arcs")
        if intervals is None or branches is None or to_arcs is None:
            raise ModelError("FeasibleSwivelClamp needs exo_ctrl.ik.feasible "
                             "(feasible_swivel_intervals, branch_configurations, clamp_to_arcs)")
        if not (isinstance(period, int) and period >= 1):
            raise InvalidInputError(f"period must be an int >= 1, got {period!r}",
                                    name="period", value=period)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInputError(f"margin must be a finite angle >= 0 rad, got {margin!r}",
                                    name="margin", value=margin)
        self.period = period
        self.margin = float(margin)
        self._intervals = intervals
        self._branches = branches
        self._to_arcs = to_arcs
        self.reset()

    def reset(self) -> None:
        """Drop the cached arcs: the next call recomputes them."""
        self._arcs: tuple[tuple[float, float], ...] | None = None
        self._count = 0
        self.branch: str | None = None

    def refresh(self, arm: Arm, T_world_tool: FloatArray, q: FloatArray) -> None:
        """Recompute the arcs of the pose and the branch of ``q``.

        Raises:
            UnreachableError: The wrist is out of reach.
        """
        from exo_ctrl.ik.closed_form import BRANCHES
        from exo_ctrl.swivel import swivel_angle

        self._arcs = None
        result = self._intervals(arm, T_world_tool)
        qs, exists = self._branches(arm, T_world_tool, float(swivel_angle(arm, q)))
        x = qs[0] - q
        x = x - _TWO_PI * np.ceil((x - math.pi) / _TWO_PI)
        d = np.where(exists[0], np.einsum("bi,bi->b", x, x), np.inf)
        label = BRANCHES[int(np.argmin(d))]
        self.branch = label
        m = self.margin
        arcs = []
        for a, b in result.intervals[label]:
            if b - a >= _TWO_PI - 1e-12:  # the whole circle
                arcs.append((a, b))
            elif b - a > 2.0 * m:
                arcs.append((a + m, b - m))
            else:
                arcs.append((0.5 * (a + b), 0.5 * (a + b)))
        self._arcs = tuple(arcs)

    def __call__(self, arm: Arm, T_world_tool: FloatArray, phi: float, q: FloatArray) -> float:
        """The feasible swivel nearest to ``phi`` on the cached arcs [rad].

        Raises:
            UnreachableError: The wrist is out of reach (at a refresh).
            NoFeasibleSolution: The branch has no feasible swivel at this pose.
        """
        if self._arcs is None or self._count % self.period == 0:
            self._count = 0
            self.refresh(arm, T_world_tool, q)
        self._count += 1
        out = self._to_arcs(self._arcs, phi)
        if out is None:
            raise NoFeasibleSolution({self.branch or "?": []},
                                     f"IK branch {self.branch!r} has no feasible swivel angle "
                                     "at this hand pose")
        return float(out)


def default_clamp() -> ClampFunction | None:
    """A :class:`FeasibleSwivelClamp` when exo_ctrl.ik.feasible is installed, else None."""
    try:
        return FeasibleSwivelClamp()
    except ModelError:
        return None


_AUTO = "auto"


# --- the controller ---------------------------------------------------------------


class SwivelController:
    """Sets the elbow to a target swivel angle while the wearer holds the hand (Fig. 2).

    Holds only its own state (last safe command, last valid sample, swivel command)
    and its own ``pin.Data``. Call :meth:`step` once per period ``dt``.

    Args:
        arm: The arm.
        source: The swivel law (:class:`SwivelSource`).
        gains: :class:`ControllerGains`.
        law: "null_space" (default) or "joint_pd" (needs an IK); see the module docstring.
        dt: Control period [s] (the jump check and the rate limit use it).
        friction: The friction model to compensate; default: the URDF's.
        ik: An :data:`IKFunction` called every step at the commanded swivel with q_ref = q
            (its result is ``status.q_desired``, the target of ``law="joint_pd"``, and its
            failure a TARGET_INFEASIBLE fault); "auto": :func:`default_ik`; None (the
            default): no IK in the loop, as the null-space law needs none.
        clamp: A :data:`ClampFunction`, None for no clamping, or "auto" (the default):
            :class:`FeasibleSwivelClamp` when exo_ctrl.ik.feasible is installed.
        jump_margin: Factor on velocity_limit * dt of the largest accepted change of q.
        velocity_margin: Factor on the velocity limit of the largest accepted |v|.
        range_tolerance: How far outside the joint limits q is still accepted [rad].
        fade_time: Time constant [s] of the held command's fade to gravity compensation
            (input faults) and of the fading pull toward the last valid target (target
            faults).

    Raises:
        InvalidInputError: A bad law, dt, margin, or an IK-less "joint_pd" controller.
    """

    def __init__(self, arm: Arm, source: SwivelSource, *, gains: ControllerGains | None = None,
                 law: str = "null_space", dt: float = 1e-3,
                 friction: FrictionModel | None = None, ik: IKFunction | None | str = None,
                 clamp: ClampFunction | None | str = _AUTO, jump_margin: float = 1.5,
                 velocity_margin: float = 2.0, range_tolerance: float = 0.2,
                 fade_time: float = 0.05) -> None:
        if law not in LAWS:
            raise InvalidInputError(f"law must be one of {LAWS}, got {law!r}", name="law",
                                    value=law)
        for name, x in (("dt", dt), ("jump_margin", jump_margin),
                        ("velocity_margin", velocity_margin), ("fade_time", fade_time)):
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0.0):
                raise InvalidInputError(f"{name} must be a finite number > 0, got {x!r}",
                                        name=name, value=x)
        if not (math.isfinite(range_tolerance) and range_tolerance >= 0.0):
            raise InvalidInputError(f"range_tolerance must be >= 0 rad, got {range_tolerance!r}",
                                    name="range_tolerance", value=range_tolerance)
        if not callable(source):
            raise InvalidInputError("source must be callable: SwivelContext -> phi [rad]",
                                    name="source", value=source)
        self.arm = arm
        self.source = source
        self.gains = ControllerGains() if gains is None else gains
        self.law = law
        self.dt = float(dt)
        self.friction = FrictionModel.from_model(arm) if friction is None else friction
        self.ik: IKFunction | None = default_ik() if ik == _AUTO else ik  # type: ignore[assignment]
        self.clamp: ClampFunction | None = (default_clamp() if clamp == _AUTO
                                            else clamp)  # type: ignore[assignment]
        if law == "joint_pd" and self.ik is None:
            raise InvalidInputError("law='joint_pd' needs an IK function: pass ik='auto' or "
                                    "an IKFunction (exo_ctrl.ik must be installed for 'auto')",
                                    name="ik", value=ik)
        self.jump_margin = float(jump_margin)
        self.velocity_margin = float(velocity_margin)
        self.range_tolerance = float(range_tolerance)
        self.fade_time = float(fade_time)
        #: Fraction of the joint velocity limits the commanded self-motion may use.
        self.velocity_fraction = 0.8
        #: Time constant of the low-pass on the target swivel's rate [s].
        self.target_rate_filter = 0.02
        #: Largest |dq/dphi| of the self-motion [rad/rad] before the pose counts as singular.
        self.max_self_motion_gain = 25.0

        self._model = arm.model
        self._data = arm.create_data()
        self._tool = arm.tool_frame_id
        self._f_elbow = arm.frame_ids["elbow_center"]
        self._f_wrist = arm.frame_ids["wrist_center"]
        self._S = tuple(float(x) for x in arm.p_world_shoulder)
        self._S_arr = np.array(arm.p_world_shoulder)
        self._S_arr.setflags(write=False)
        self._a = tuple(float(x) for x in arm.down)
        e = np.zeros(3)
        e[int(np.argmin(np.abs(arm.down)))] = 1.0
        b = e - np.dot(e, arm.down) * arm.down
        self._fallback = tuple(float(x) for x in b / np.linalg.norm(b))
        self._lower = np.array(arm.lower)
        self._upper = np.array(arm.upper)
        self._effort = np.array(arm.effort_limit)
        self._vlim = np.array(arm.velocity_limit)
        self._vcap = self.velocity_margin * self._vlim
        self._lo_tol = self._lower - self.range_tolerance
        self._hi_tol = self._upper + self.range_tolerance
        self._effort_list = [float(x) for x in arm.effort_limit]
        self._lower_list = self._lower.tolist()
        self._upper_list = self._upper.tolist()
        self._lo_tol_list = self._lo_tol.tolist()
        self._hi_tol_list = self._hi_tol.tolist()
        self._vcap_list = self._vcap.tolist()
        self._vlim_list = self._vlim.tolist()
        fr = self.friction
        self._fr_on = self.gains.friction_gain > 0.0
        self._fr_b = self.gains.friction_gain * fr.damping
        self._fr_c = self.gains.friction_gain * fr.coulomb
        self._fr_inv = 1.0 / fr.smoothing_velocity
        self._g6 = np.zeros(6)
        self._JEW = np.zeros((6, 7))
        self._crba_symmetric = _crba_is_symmetric(arm)
        self._upper_mask = np.triu(np.ones((7, 7)))
        self._strict_mask = np.triu(np.ones((7, 7)), 1)
        self._zeros = np.zeros(7)
        self._jaug = np.zeros((7, 7))
        self._rhs = np.zeros((7, 2), order="F")
        self._rhs[6, 1] = 1.0
        self.reset()

    # state ---------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the last valid sample, the held command, the swivel command, cached arcs."""
        if isinstance(self.clamp, FeasibleSwivelClamp):
            self.clamp.reset()
        self._q_valid: FloatArray | None = None
        self._q_valid_list: list[float] = []
        self._t_valid = -math.inf
        self._tau_safe: FloatArray | None = None
        self._g_hold: FloatArray | None = None
        self._since_valid = 0
        self._phi_cmd: float | None = None
        self._phi_cmd_dot = 0.0
        self._phi_valid = 0.0
        self._target_prev: float | None = None
        self._target_rate = 0.0
        self._last_target: float | None = None
        self._target_faults = 0
        self._rate_cap = math.inf

    @property
    def swivel_rate_cap(self) -> float:
        """The current cap on the command's swivel rate from the joint velocity limits [rad/s].

        velocity_fraction * min_i(velocity_limit_i / |z_i|) with z = dq/dphi the self-motion
        of the last step (inf before the first): small near singular poses.
        """
        return self._rate_cap

    # helpers ---------------------------------------------------------------------

    def swivel_gradient(self, p_world_elbow: tuple[float, float, float],
                        p_world_wrist: tuple[float, float, float]
                        ) -> tuple[float, tuple[float, ...], tuple[float, ...], bool]:
        """Swivel angle (Eq. 6 inverted) and its gradients in plain floats.

        phi = atan2(w . v, w . u) with w = E - S, n = (W - S)/|W - S|,
        u = (a - (a.n) n)/|a - (a.n) n| (Eq. 2), v = n x u. Its differential is
        d phi = g_E . dE + g_W . dW with g_E = (x v - y u)/r^2 and
        g_W = (I - n n^T) g_n / D, g_n = (x c_2 - y c_1)/r^2,
        c_1 = -((w.n) a + (a.n)(w - x u))/k, c_2 = u x w - (a.n)/k (m - (m.u) u), m = w x n,
        where x = w.u, y = w.v, r^2 = x^2 + y^2, k = |a - (a.n) n|, D = |W - S|.

        Args:
            p_world_elbow: Elbow centre E [m], three floats.
            p_world_wrist: Wrist centre W [m], three floats.

        Returns:
            (phi [rad], g_E [rad/m] (3 floats), g_W [rad/m] (3 floats), well_defined): the
            gradients are zero and well_defined False where the swivel is undefined (wrist on
            the shoulder, elbow on the shoulder-wrist axis). Where n is along the reference a,
            the fallback reference of :mod:`exo_ctrl.swivel` is used.
        """
        sx, sy, sz = self._S
        ax, ay, az = self._a
        dx, dy, dz = p_world_wrist[0] - sx, p_world_wrist[1] - sy, p_world_wrist[2] - sz
        wx = p_world_elbow[0] - sx
        wy = p_world_elbow[1] - sy
        wz = p_world_elbow[2] - sz
        D = math.sqrt(dx * dx + dy * dy + dz * dz)
        zero = (0.0, 0.0, 0.0)
        if D < 1e-9:
            return 0.0, zero, zero, False
        nx, ny, nz = dx / D, dy / D, dz / D
        an = ax * nx + ay * ny + az * nz
        ux, uy, uz = ax - an * nx, ay - an * ny, az - an * nz
        k = math.sqrt(ux * ux + uy * uy + uz * uz)
        if k < 1e-9:  # n along the reference: the fallback axis, as in exo_ctrl.swivel
            ax, ay, az = self._fallback
            an = ax * nx + ay * ny + az * nz
            ux, uy, uz = ax - an * nx, ay - an * ny, az - an * nz
            k = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / k, uy / k, uz / k
        vx, vy, vz = ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux
        x = wx * ux + wy * uy + wz * uz
        y = wx * vx + wy * vy + wz * vz
        r2 = x * x + y * y
        if r2 < 1e-12:
            return 0.0, zero, zero, False
        phi = math.atan2(y, x)
        gE = ((x * vx - y * ux) / r2, (x * vy - y * uy) / r2, (x * vz - y * uz) / r2)
        wn = wx * nx + wy * ny + wz * nz
        c1x = -(wn * ax + an * (wx - x * ux)) / k
        c1y = -(wn * ay + an * (wy - x * uy)) / k
        c1z = -(wn * az + an * (wz - x * uz)) / k
        mx, my, mz = wy * nz - wz * ny, wz * nx - wx * nz, wx * ny - wy * nx
        mu = mx * ux + my * uy + mz * uz
        f = an / k
        c2x = (uy * wz - uz * wy) - f * (mx - mu * ux)
        c2y = (uz * wx - ux * wz) - f * (my - mu * uy)
        c2z = (ux * wy - uy * wx) - f * (mz - mu * uz)
        gnx, gny, gnz = (x * c2x - y * c1x) / r2, (x * c2y - y * c1y) / r2, (x * c2z - y * c1z) / r2
        gnn = gnx * nx + gny * ny + gnz * nz
        gW = ((gnx - gnn * nx) / D, (gny - gnn * ny) / D, (gnz - gnn * nz) / D)
        return (math.pi if phi == -math.pi else phi), gE, gW, True

    def _shape(self, phi_target: float) -> tuple[float, float, float, bool]:
        """Next swivel command: a critically damped second-order reference model.

        phi_cmd'' = clip(w^2 wrap(phi_target - phi_cmd) - 2 w phi_cmd', +-a_max) with the
        rate clipped to +-v_max (w = ``swivel_command_bandwidth``): a smooth command whose
        acceleration, fed forward, has no jumps unless the target jumps.

        Returns (phi_cmd [rad], its rate [rad/s], its acceleration [rad/s^2], whether the
        rate or acceleration limit was active).
        """
        gains, dt = self.gains, self.dt
        w = gains.swivel_command_bandwidth
        vmax, amax = min(gains.swivel_rate_limit, self._rate_cap), gains.swivel_command_acceleration
        p0, v0 = self._phi_cmd, self._phi_cmd_dot
        # the target's rate, differenced, clipped to the rate limit and low-passed (20 ms):
        # fed forward so that a moving target is followed without the model's ramp lag
        r = self._target_rate
        if self._target_prev is not None:
            raw = wrap_angle(phi_target - self._target_prev) / dt
            raw = min(max(raw, -vmax), vmax)
            r += (dt / (dt + self.target_rate_filter)) * (raw - r)
        self._target_prev, self._target_rate = phi_target, r
        a = w * w * wrap_angle(phi_target - p0) + 2.0 * w * (r - v0)
        limited = False
        if a > amax or a < -amax:
            a = math.copysign(amax, a)
            limited = True
        v1 = v0 + a * dt
        if v1 > vmax or v1 < -vmax:
            v1 = math.copysign(vmax, v1)
            limited = True
        return wrap_angle(p0 + 0.5 * (v0 + v1) * dt), v1, (v1 - v0) / dt, limited

    def _saturate(self, tau: FloatArray, flags: int) -> tuple[FloatArray, int]:
        eff = self._effort_list
        for x, e in zip(tau.tolist(), eff, strict=True):
            if x > e or x < -e:
                flags |= _SATURATED
                return np.minimum(np.maximum(tau, -self._effort), self._effort), flags
        return tau, flags

    def _hold(self, flags: int) -> tuple[FloatArray, ControlStatus]:
        """The held last safe command fading to gravity compensation at the last valid q."""
        self._since_valid += 1
        flags |= _HOLDING
        if self._q_valid is None:  # nothing valid yet: no torque at all
            tau = np.zeros(7)
        else:
            if self._g_hold is None:
                self._g_hold = np.array(pin.computeGeneralizedGravity(
                    self._model, self._data, self._q_valid))
            g = self._g_hold
            safe = g if self._tau_safe is None else self._tau_safe
            alpha = math.exp(-self._since_valid * self.dt / self.fade_time)
            tau, flags = self._saturate(g + alpha * (safe - g), flags)
        cmd = self._phi_cmd if self._phi_cmd is not None else self._phi_valid
        return tau, ControlStatus(ControlFlag(flags), self._phi_valid, math.nan, cmd, 0.0, None,
                                  self._since_valid)

    # the step ---------------------------------------------------------------------

    def step(self, q: npt.ArrayLike, v: npt.ArrayLike, t: float
             ) -> tuple[FloatArray, ControlStatus]:
        """One control period: torques for the measured state.

        Args:
            q: Measured joint positions [rad], shape (7,).
            v: Measured joint velocities [rad/s], shape (7,).
            t: Time [s], increasing from step to step.

        Returns:
            (tau, status): joint torques [N m] (7,), always finite and within the effort
            limits, and the :class:`ControlStatus`.

        Raises:
            InvalidInputError: ``q`` or ``v`` is not a sequence of 7 numbers (a wiring
                error, unlike a NaN or a jump, which are handled as faults).
        """
        try:
            qa = np.array(q, dtype=np.float64)
            va = np.array(v, dtype=np.float64)
            qa.setflags(write=False)  # handed to the swivel source (SwivelContext.q)
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f"q and v must be numeric sequences of 7, got {q!r}, {v!r}",
                                    name="q", value=q) from err
        if qa.shape != (7,) or va.shape != (7,):
            raise InvalidInputError(f"q and v must have shape (7,), got {qa.shape} and "
                                    f"{va.shape}", name="q", value=q)
        flags = 0
        try:
            tf = float(t)
        except (TypeError, ValueError):
            tf = math.nan
        if not math.isfinite(tf) or tf <= self._t_valid:
            flags |= _TIME_INVALID
        if not math.isfinite(float(qa.dot(qa) + va.dot(va))):
            return self._hold(flags | _INPUT_NONFINITE)
        # range, velocity and jump checks in plain floats (7 joints: cheaper than numpy)
        ql, vl = qa.tolist(), va.tolist()
        lo_tol, hi_tol, vcap = self._lo_tol_list, self._hi_tol_list, self._vcap_list
        lo, hi = self._lower_list, self._upper_list
        margin = self.gains.soft_stop_margin
        near = False
        for i in range(7):
            x = ql[i]
            if x < lo_tol[i] or x > hi_tol[i] or abs(vl[i]) > vcap[i]:
                flags |= _INPUT_OUT_OF_RANGE
            if x - lo[i] < margin or hi[i] - x < margin:
                near = True
        if self._q_valid is not None:
            f = self.jump_margin * self.dt * (self._since_valid + 1)
            qv, vlim = self._q_valid_list, self._vlim_list
            for i in range(7):
                if abs(ql[i] - qv[i]) > f * vlim[i] + 1e-12:
                    flags |= _INPUT_JUMP
                    break
        if flags:
            return self._hold(flags)
        if self._since_valid > 0:
            flags |= _RECOVERED
            if self._since_valid * self.dt > self.fade_time:
                self._phi_cmd = None  # long outage: restart the command from the measurement
                self._target_prev, self._target_rate = None, 0.0
        tau, status = self._control(qa, va, tf, flags, near)
        self._q_valid = qa
        self._q_valid_list = ql
        self._t_valid = tf
        self._since_valid = 0
        self._g_hold = None
        self._tau_safe = tau
        self._phi_valid = status.phi
        return tau.copy(), status

    def _control(self, q: FloatArray, v: FloatArray, t: float, flags: int, near_limit: bool
                 ) -> tuple[FloatArray, ControlStatus]:
        model, data, gains = self._model, self._data, self.gains
        # kinematics and Jacobians (one pass)
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, self._tool, _LWA)
        JE = pin.getFrameJacobian(model, data, self._f_elbow, _LWA)[:3]
        JW = pin.getFrameJacobian(model, data, self._f_wrist, _LWA)[:3]
        pE = data.oMf[self._f_elbow].translation
        pW = data.oMf[self._f_wrist].translation
        phi, gE, gW, well_defined = self.swivel_gradient(pE.tolist(), pW.tolist())
        g6, JEW = self._g6, self._JEW
        g6[:3] = gE
        g6[3:] = gW
        JEW[:3] = JE
        JEW[3:] = JW
        J_phi = g6 @ JEW
        phi_dot = float(J_phi @ v)
        T_world_tool = data.oMf[self._tool].homogeneous

        # target swivel: source, clamp, rate and acceleration limits, IK
        if self._phi_cmd is None:
            self._phi_cmd, self._phi_cmd_dot = phi, 0.0
        target_ok = True
        try:
            phi_target = float(self.source(SwivelContext(t, q, T_world_tool, self._S_arr, pE,
                                                         pW, phi)))
        except (ExoCtrlError, ArithmeticError, ValueError, TypeError):
            phi_target = math.nan
        if not math.isfinite(phi_target):
            flags |= _TARGET_INVALID
            target_ok = False
        if target_ok and self.clamp is not None:
            try:
                clamped = self.clamp(self.arm, T_world_tool, phi_target, q)
            except (UnreachableError, NoFeasibleSolution):
                flags |= _TARGET_INFEASIBLE
                target_ok = False
            else:
                if abs(wrap_angle(clamped - phi_target)) > 1e-9:
                    flags |= _CLAMPED
                phi_target = clamped
        # a target fault holds the last valid target with a pull fading over fade_time,
        # then releases it (compensation and swivel damping only)
        pull = 1.0
        if target_ok:
            self._target_faults = 0
            self._last_target = phi_target
        else:
            self._target_faults += 1
            pull = math.exp(-self._target_faults * self.dt / self.fade_time)
            if self._last_target is None or pull < 0.01:
                pull = 0.0
            else:
                phi_target = self._last_target
        phi_cmd_dot = phi_cmd_ddot = 0.0
        q_des: FloatArray | None = None
        if pull > 0.0:
            phi_cmd, phi_cmd_dot, phi_cmd_ddot, limited = self._shape(phi_target)
            if limited:
                flags |= _RATE_LIMITED
            if self.ik is not None:
                try:
                    q_des = np.asarray(self.ik(self.arm, T_world_tool, phi_cmd, q))
                except (UnreachableError, NoFeasibleSolution):
                    flags |= _TARGET_INFEASIBLE
                    pull = 0.0
                    q_des = None
            if pull > 0.0:
                self._phi_cmd, self._phi_cmd_dot = phi_cmd, phi_cmd_dot
        if pull == 0.0:  # no pull: follow the measured swivel
            self._phi_cmd, self._phi_cmd_dot = phi, phi_dot
            self._target_prev, self._target_rate = None, 0.0
            self._last_target = None
            phi_target = math.nan
            phi_cmd_dot = phi_cmd_ddot = 0.0

        # compensation
        if gains.coriolis:
            comp = pin.rnea(model, data, q, v, self._zeros)
        else:
            comp = pin.computeGeneralizedGravity(model, data, q)
        if self._fr_on:
            comp = comp + self._fr_b * v + self._fr_c * np.tanh(v * self._fr_inv)

        # torque law: tau = M a_des + compensation
        if self.law == "joint_pd":
            a_des = -gains.joint_damping * v
            if q_des is not None:
                a_des = a_des + gains.joint_stiffness * (q_des - q)
        else:
            a_des = None
            if well_defined:
                s = (pull * (phi_cmd_ddot + gains.swivel_stiffness
                             * wrap_angle(self._phi_cmd - phi) + gains.swivel_damping
                             * phi_cmd_dot) - gains.swivel_damping * phi_dot)
                a_des = self._null_space_acceleration(q, v, J, J_phi, s)
            if a_des is None:
                flags |= _SINGULAR
                a_des = self._zeros
        M = pin.crba(model, data, q)
        if self._crba_symmetric:
            tau = M @ a_des + comp
        else:
            tau = (M * self._upper_mask) @ a_des + a_des @ (M * self._strict_mask) + comp

        # soft stop near the joint limits: a spring-damper in joint acceleration, scaled
        # by each joint's own inertia M_ii so that light wrist joints are not kicked
        m = gains.soft_stop_margin
        if near_limit and m > 0.0:
            flags |= _SOFT_STOP
            lo = q - self._lower
            hi = self._upper - q
            d_lo = np.maximum(m - lo, 0.0)
            d_hi = np.maximum(m - hi, 0.0)
            # damping only toward the limit, growing with the depth (continuous at the edge)
            toward = d_lo * (v < 0.0) + d_hi * (v > 0.0)
            tau = tau + M.diagonal() * (gains.soft_stop_stiffness * (d_lo - d_hi)
                                        - (gains.soft_stop_damping / m) * toward * v)

        tau, flags = self._saturate(tau, flags)
        if not math.isfinite(float(tau.dot(tau))):  # cannot happen for finite inputs; never NaN
            g = pin.computeGeneralizedGravity(model, data, q)
            tau, flags = self._saturate(np.nan_to_num(g, posinf=0.0, neginf=0.0), flags)
            flags |= _SINGULAR
        return tau, ControlStatus(ControlFlag(flags), phi, phi_target, self._phi_cmd, phi_dot,
                                  q_des, 0)

    def _null_space_acceleration(self, q: FloatArray, v: FloatArray, J: FloatArray,
                                 J_phi: FloatArray, s: float) -> FloatArray | None:
        """a_des = z s + J# (-dJ/dt v) from the augmented Jacobian [J; J_phi], or None.

        None where the self-motion is ill-conditioned: |z| = |dq/dphi| above
        ``max_self_motion_gain`` or [J; J_phi] singular.
        """
        gains = self.gains
        Jaug = self._jaug
        Jaug[:6] = J
        Jaug[6] = J_phi
        rhs = self._rhs  # columns: the desired (hand, swivel) acceleration, and e_7
        lim = gains.max_swivel_acceleration
        rhs[6, 0] = min(max(s, -lim), lim)
        if gains.drift_compensation:
            pin.forwardKinematics(self._model, self._data, q, v, self._zeros)
            acc = pin.getFrameClassicalAcceleration(self._model, self._data, self._tool, _LWA)
            np.negative(acc.vector, out=rhs[:6, 0])
        _lu, _piv, sol, info = _dgesv(Jaug, rhs)
        if info != 0:
            return None
        if not math.isfinite(float(sol.sum())) or np.abs(sol[:, 1]).max() > \
                self.max_self_motion_gain:
            return None
        # the self-motion's joint rates z phi' must stay within the velocity limits: cap the
        # command rate of the next step at velocity_fraction of the tightest joint
        zabs = np.abs(sol[:, 1])
        self._rate_cap = self.velocity_fraction * float((self._vlim / (zabs + 1e-9)).min())
        return sol[:, 0]
