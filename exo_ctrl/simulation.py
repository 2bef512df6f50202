"""Forward-dynamics simulation of the arm (Pinocchio ABA) with an optional wearer's hand.

The plant is M(q) a + C(q, v) v + g(q) = tau - tau_f(v) + J(q)^T w, with the
friction tau_f of :mod:`exo_ctrl.dynamics` and, when a :class:`WearerModel` is
given, the wrench w that the wearer's hand applies to the exoskeleton's hand
frame: a 6-D spring-damper pulling the hand frame toward a moving target pose
(the person moves the hand; the controller sets the elbow). The accelerations
come from Pinocchio's ABA. A controller is sampled at the period ``dt``
(1 kHz by default) and its torque is held over the period (zero-order hold);
within the period the state is integrated with the classic fourth-order
Runge-Kutta method over ``substeps`` equal sub-steps (or with semi-implicit
Euler, for comparison: it is symplectic for the conservative part but drifts
more in energy over a period than RK4 at the same step).

Mechanical end stops (:class:`EndStops`, on by default, as a real robot has them):
beyond a URDF joint limit the joint meets a stiff spring-damper, so that a
simulated joint cannot run past its range whatever the controller commands.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.control.hardware import Measurement
from exo_ctrl.dynamics import FrictionModel, mechanical_energy
from exo_ctrl.exceptions import InvalidInputError, SolverError

FloatArray = npt.NDArray[np.float64]

INTEGRATORS = ("rk4", "semi_implicit_euler")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _readonly(a: npt.ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


# --- the wearer's hand ------------------------------------------------------


class PoseTrajectory(Protocol):
    """A moving target pose: ``traj(t) -> (T_world_target (4, 4), twist (6,))``.

    The twist is [linear velocity of the target origin; angular velocity], both in
    the world frame [m/s, rad/s].
    """

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class FixedPose:
    """A target pose that does not move.

    Attributes:
        T_world_target: The pose (4, 4).
    """

    T_world_target: FloatArray

    def __post_init__(self) -> None:
        T, _ = _validate.poses(self.T_world_target, "T_world_target")
        object.__setattr__(self, "T_world_target", _readonly(T[0]))

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray]:
        """The fixed pose and a zero twist."""
        return self.T_world_target, np.zeros(6)


def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk profile s = 10 tau^3 - 15 tau^4 + 6 tau^5 and ds/dtau, d2s/dtau2.

    ``tau`` is clipped to [0, 1] (rest before and after).
    """
    x = min(max(tau, 0.0), 1.0)
    s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
    ds = 30.0 * x * x * (1.0 - x) * (1.0 - x)
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, dds


@dataclass(frozen=True)
class MinimumJerkPose:
    """A point-to-point hand motion: position along a line, rotation along the geodesic.

    Both follow the minimum-jerk profile s(t) from ``T_start`` at ``t_start`` to ``T_end``
    at ``t_start + duration``, at rest outside that window.

    Attributes:
        T_start, T_end: Start and end poses in the world (4, 4).
        t_start: Start time [s].
        duration: Duration [s], > 0.
    """

    T_start: FloatArray
    T_end: FloatArray
    t_start: float = 0.0
    duration: float = 1.0
    _omega: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        Ts, _ = _validate.poses(self.T_start, "T_start")
        Te, _ = _validate.poses(self.T_end, "T_end")
        object.__setattr__(self, "duration", _validate.real(self.duration, "duration",
                                                            unit="s", positive=True))
        object.__setattr__(self, "t_start", _validate.real(self.t_start, "t_start", unit="s"))
        object.__setattr__(self, "T_start", _readonly(Ts[0]))
        object.__setattr__(self, "T_end", _readonly(Te[0]))
        omega = pin.log3(Ts[0, :3, :3].T @ Te[0, :3, :3])  # body-frame rotation vector
        object.__setattr__(self, "_omega", _readonly(omega))

    def __call__(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Target pose and world twist at time ``t`` [s]."""
        s, ds, _ = minimum_jerk((t - self.t_start) / self.duration)
        sdot = ds / self.duration if self.t_start <= t <= self.t_start + self.duration else 0.0
        R0 = self.T_start[:3, :3]
        dp = self.T_end[:3, 3] - self.T_start[:3, 3]
        T = np.eye(4)
        T[:3, :3] = R0 @ pin.exp3(s * self._omega)
        T[:3, 3] = self.T_start[:3, 3] + s * dp
        twist = np.concatenate([sdot * dp, sdot * (R0 @ self._omega)])
        return T, twist


@dataclass(frozen=True)
class WearerModel:
    """The wearer's hand: a 6-D spring-damper from the exoskeleton's hand frame to a target.

    The wrench on the hand frame, at its origin with world-aligned axes, is
    f = K (p_target - p_hand) + D (v_target - v_hand) and
    m = K_r log3(R_target R_hand^T) + D_r (w_target - w_hand).

    Attributes:
        target: Where the wearer puts the hand, a :class:`PoseTrajectory`.
        stiffness: K [N/m].  damping: D [N s/m].
        rotational_stiffness: K_r [N m/rad].  rotational_damping: D_r [N m s/rad].
    """

    target: PoseTrajectory
    stiffness: float = 400.0
    damping: float = 40.0
    rotational_stiffness: float = 5.0
    rotational_damping: float = 0.2

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping", "rotational_stiffness", "rotational_damping"):
            object.__setattr__(self, name, _validate.real(getattr(self, name), name,
                                                          nonnegative=True))
        if not callable(self.target):
            raise InvalidInputError("target must be callable t -> (T_world_target, twist)",
                                    name="target", value=self.target)

    def wrench(self, T_world_hand: FloatArray, twist_hand: FloatArray, t: float) -> FloatArray:
        """Wrench [f; m] on the hand [N, N m], world-aligned at the hand origin, (6,).

        Args:
            T_world_hand: Hand pose (4, 4).
            twist_hand: Hand velocity [v; w] in the world frame at its origin, (6,).
            t: Time [s].
        """
        T_t, tw_t = self.target(t)
        out = np.empty(6)
        out[:3] = (self.stiffness * (T_t[:3, 3] - T_world_hand[:3, 3])
                   + self.damping * (tw_t[:3] - twist_hand[:3]))
        e_rot = pin.log3(T_t[:3, :3] @ T_world_hand[:3, :3].T)
        out[3:] = (self.rotational_stiffness * e_rot
                   + self.rotational_damping * (tw_t[3:] - twist_hand[3:]))
        return out


# --- mechanical end stops ---------------------------------------------------


@dataclass(frozen=True)
class EndStops:
    """Stiff spring-dampers at the URDF joint limits (the hard stops of a real joint).

    Joint i beyond a limit by the depth d_i > 0 gets the torque
    tau_i = -sign * (k_i d_i + c_i v_i), never pulling into the stop (clipped at zero),
    with k_i = ``stiffness_per_effort`` * effort_i: the joint's own effort limit pushes
    it only 1 / stiffness_per_effort rad into the stop. The damping c_i =
    2 ``damping_ratio`` sqrt(k_i I_i) uses the joint's largest diagonal inertia I_i over
    its range, estimated at construction by :meth:`for_arm`.

    Attributes:
        stiffness: k [N m/rad], (7,).
        damping: c [N m s/rad], (7,).
    """

    stiffness: tuple[float, ...]
    damping: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping"):
            x = np.asarray(getattr(self, name), dtype=np.float64)
            if x.shape != (7,) or not np.all(np.isfinite(x)) or np.any(x < 0.0):
                raise InvalidInputError(f"{name} must be 7 finite numbers >= 0, got "
                                        f"{getattr(self, name)!r}", name=name,
                                        value=getattr(self, name))
            object.__setattr__(self, name, tuple(x.tolist()))

    @classmethod
    def for_arm(cls, arm: Arm, *, stiffness_per_effort: float = 150.0,
                damping_ratio: float = 0.7) -> EndStops:
        """Stops scaled to the arm: k_i = stiffness_per_effort * effort_i, c_i as above.

        Args:
            arm: The arm (effort limits, inertias).
            stiffness_per_effort: k_i / effort_i [1/rad], > 0.
            damping_ratio: zeta of the stop with the joint's largest diagonal inertia, >= 0.

        Raises:
            InvalidInputError: A non-positive stiffness factor or a negative damping ratio.
        """
        if not (math.isfinite(stiffness_per_effort) and stiffness_per_effort > 0.0):
            raise InvalidInputError(f"stiffness_per_effort must be > 0, got "
                                    f"{stiffness_per_effort!r}", name="stiffness_per_effort",
                                    value=stiffness_per_effort)
        if not (math.isfinite(damping_ratio) and damping_ratio >= 0.0):
            raise InvalidInputError(f"damping_ratio must be >= 0, got {damping_ratio!r}",
                                    name="damping_ratio", value=damping_ratio)
        k = stiffness_per_effort * np.asarray(arm.effort_limit, dtype=np.float64)
        data = arm.create_data()
        inertia = np.zeros(7)
        # the corners and the centre of the range bound M_ii well enough for a damper
        for q in np.vstack([arm.random_configurations(64, np.random.default_rng(0)),
                            arm.lower, arm.upper, arm.neutral()]):
            inertia = np.maximum(inertia, np.diag(pin.crba(arm.model, data, q)))
        c = 2.0 * damping_ratio * np.sqrt(k * inertia)
        return cls(tuple(k.tolist()), tuple(c.tolist()))

    def torque(self, arm: Arm, q: FloatArray, v: FloatArray) -> FloatArray:
        """Stop torques [N m] (7,) at joint positions q [rad] and velocities v [rad/s]."""
        k = np.asarray(self.stiffness)
        c = np.asarray(self.damping)
        lo = np.maximum(arm.lower - q, 0.0)  # depth past the lower limit
        hi = np.maximum(q - arm.upper, 0.0)
        push_up = np.where(lo > 0.0, np.maximum(k * lo - c * v, 0.0), 0.0)
        push_down = np.where(hi > 0.0, np.maximum(k * hi + c * v, 0.0), 0.0)
        return push_up - push_down


# --- the simulator ----------------------------------------------------------


@dataclass(frozen=True)
class SimulationResult:
    """A recorded simulation, sampled at the control period.

    Attributes:
        t: Times [s], shape (N + 1,).
        q: Joint positions [rad], (N + 1, 7).  v: Joint velocities [rad/s], (N + 1, 7).
        tau: Commanded torques held over each period [N m], (N, 7).
        p_world_hand: Hand frame origin [m], (N + 1, 3).
        wrench: Wearer wrench [f; m] on the hand (world-aligned, at its origin), (N + 1, 6);
            zeros without a wearer.
        statuses: What the controller returned beside the torque each period, if anything.
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau: FloatArray
    p_world_hand: FloatArray
    wrench: FloatArray
    statuses: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        for name in ("t", "q", "v", "tau", "p_world_hand", "wrench"):
            getattr(self, name).setflags(write=False)


Controller = Callable[[FloatArray, FloatArray, float], Any]
_URDF = "urdf"


class Simulator:
    """Integrates an arm under commanded torques, friction and an optional wearer.

    It implements the controller's hardware boundary
    (:class:`exo_ctrl.control.hardware.RobotInterface`): :meth:`read` gives the true state
    and the wearer's wrench as the hand's force/torque sensor would read it, :meth:`write`
    integrates one period under the torque.

    Args:
        arm: The arm (its model is the plant).
        dt: Control period [s], > 0 (the torque is held over it).
        substeps: Integration sub-steps per period, >= 1.
        integrator: "rk4" (classic Runge-Kutta) or "semi_implicit_euler".
        friction: The plant's friction; by default the URDF's
            (:meth:`FrictionModel.from_model`); None for a frictionless plant.
        wearer: The wearer's hand model, or None for a free arm.
        end_stops: The mechanical end stops; by default :meth:`EndStops.for_arm`; None for
            none (a joint then runs freely past its limits).

    Raises:
        InvalidInputError: A bad dt, substeps, integrator, friction model or end stops.
    """

    def __init__(self, arm: Arm, *, dt: float = 1e-3, substeps: int = 1,
                 integrator: str = "rk4", friction: FrictionModel | None | str = _URDF,
                 wearer: WearerModel | None = None,
                 end_stops: EndStops | None | str = _URDF) -> None:
        dt = _validate.real(dt, "dt", bound=1e6, unit="s", positive=True)
        substeps = _validate.integer(substeps, "substeps", minimum=1, maximum=1_000_000)
        if not isinstance(integrator, str) or integrator not in INTEGRATORS:
            raise InvalidInputError(f"integrator must be one of {INTEGRATORS}, got "
                                    f"{integrator!r}", name="integrator", value=integrator)
        if isinstance(friction, str):
            if friction != _URDF:
                raise InvalidInputError(f"friction must be a FrictionModel, None or 'urdf', got "
                                        f"{friction!r}", name="friction", value=friction)
            friction = FrictionModel.from_model(arm)
        if friction is not None and friction.nv != 7:
            raise InvalidInputError(f"friction model has {friction.nv} joints, the arm 7",
                                    name="friction", value=friction)
        if isinstance(end_stops, str):
            if end_stops != _URDF:
                raise InvalidInputError(f"end_stops must be EndStops, None or 'urdf', got "
                                        f"{end_stops!r}", name="end_stops", value=end_stops)
            end_stops = EndStops.for_arm(arm)
        if end_stops is not None and not isinstance(end_stops, EndStops):
            raise InvalidInputError(f"end_stops must be EndStops, None or 'urdf', got "
                                    f"{end_stops!r}", name="end_stops", value=end_stops)
        self.end_stops = end_stops
        self._lower = np.array(arm.lower)
        self._upper = np.array(arm.upper)
        self.arm = arm
        self.model = arm.model
        self.data = arm.create_data()
        self.dt = float(dt)
        self.substeps = substeps
        self.integrator = integrator
        self.friction = friction
        self.wearer = wearer
        self._tool = arm.tool_frame_id
        self.q = arm.neutral().copy()
        self.v = np.zeros(7)
        self.t = 0.0
        #: The cuffs with a force/torque sensor: the hand, when there is a wearer.
        self.cuff_frames: tuple[str, ...] = (
            () if wearer is None else (arm.model.frames[self._tool].name,))

    # state ------------------------------------------------------------------

    def reset(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None, t: float = 0.0) -> None:
        """Set the state: joint positions [rad] (7,), velocities [rad/s] (7,), time [s].

        Raises:
            InvalidInputError: Wrong shapes or non-finite values.
        """
        qs, bq = _validate.joint_vectors(q, 7)
        vs, bv = _validate.joint_vectors(np.zeros(7) if v is None else v, 7, "v",
                                         bound=_validate.MAX_MAGNITUDE, unit="rad/s")
        if bq or bv:
            raise InvalidInputError("reset takes one state: q and v of shape (7,)", name="q",
                                    value=q)
        t = _validate.real(t, "t", unit="s")
        self.q, self.v, self.t = qs[0].copy(), vs[0].copy(), t

    def energy(self, q: FloatArray | None = None, v: FloatArray | None = None) -> float:
        """Kinetic plus gravitational potential energy of the arm [J] (current state by default)."""
        kin, pot = mechanical_energy(self.arm, self.q if q is None else q,
                                     self.v if v is None else v, data=self.data)
        return float(kin + pot)

    def hand_pose(self, q: FloatArray | None = None) -> FloatArray:
        """T_world_hand (4, 4) of the tool frame (current state by default)."""
        pin.forwardKinematics(self.model, self.data, self.q if q is None else q)
        return pin.updateFramePlacement(self.model, self.data, self._tool).homogeneous

    # the hardware boundary --------------------------------------------------

    def read(self) -> Measurement:
        """The sensor sample: t, q, v and the wearer's wrench on the hand in the hand frame."""
        if self.wearer is None:
            return Measurement(self.t, self.q, self.v, np.zeros((0, 6)))
        _, w = self.external(self.q, self.v, self.t)
        R = self.data.oMf[self._tool].rotation
        local = np.concatenate([R.T @ w[:3], R.T @ w[3:]])
        return Measurement(self.t, self.q, self.v, local[None, :])

    def write(self, tau: npt.ArrayLike) -> None:
        """Apply tau [N m] (7,) for one period (:meth:`step`)."""
        self.step(tau)

    # dynamics ---------------------------------------------------------------

    def external(self, q: FloatArray, v: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
        """Joint torque J^T w of the wearer [N m] (7,) and the wrench w (6,) (zeros if none)."""
        if self.wearer is None:
            return np.zeros(7), np.zeros(6)
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        T = pin.updateFramePlacement(model, data, self._tool).homogeneous
        J = pin.getFrameJacobian(model, data, self._tool, _LWA)
        w = self.wearer.wrench(T, J @ v, t)
        return J.T @ w, w

    def acceleration(self, q: FloatArray, v: FloatArray, tau: FloatArray, t: float) -> FloatArray:
        """ABA joint accelerations [rad/s^2] (7,) under tau, friction, end stops and the wearer."""
        total = tau
        if self.end_stops is not None and (np.any(q < self._lower) or np.any(q > self._upper)):
            total = total + self.end_stops.torque(self.arm, q, v)
        if self.friction is not None:
            total = total - self.friction.torque_unchecked(v)
        if self.wearer is not None:
            total = total + self.external(q, v, t)[0]
        return pin.aba(self.model, self.data, q, v, total)

    def step(self, tau: npt.ArrayLike) -> None:
        """Advance the state by one period ``dt`` with ``tau`` [N m] (7,) held constant.

        Raises:
            InvalidInputError: ``tau`` has the wrong shape or is not finite (a NaN torque
                is a controller bug; the plant refuses it).
            SolverError: The integration diverged (the state is no longer finite).
        """
        ts, batched = _validate.joint_vectors(tau, 7, "tau", bound=_validate.MAX_MAGNITUDE,
                                              unit="N m")
        if batched:
            raise InvalidInputError(f"tau must have shape (7,), got {np.shape(tau)}", name="tau",
                                    value=tau)
        tau_k = ts[0]
        h = self.dt / self.substeps
        q, v, t = self.q, self.v, self.t
        acc = self.acceleration
        for _ in range(self.substeps):
            if self.integrator == "rk4":
                a1 = acc(q, v, tau_k, t)
                q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
                a2 = acc(q2, v2, tau_k, t + 0.5 * h)
                q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
                a3 = acc(q3, v3, tau_k, t + 0.5 * h)
                q4, v4 = q + h * v3, v + h * a3
                a4 = acc(q4, v4, tau_k, t + h)
                q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            else:
                v = v + h * acc(q, v, tau_k, t)
                q = q + h * v
            t = t + h
        if not math.isfinite(float(q.sum() + v.sum())):
            raise SolverError(
                f"simulation diverged at t = {t:.6g} s (state not finite); use a smaller dt, "
                "more substeps or the rk4 integrator", status={"t": t, "q": q, "v": v})
        self.q, self.v, self.t = q, v, t

    def run(self, controller: Controller, duration: float, *,
            progress: bool = False) -> SimulationResult:
        """Simulate ``duration`` seconds from the current state under ``controller``.

        Args:
            controller: Called once a period as ``controller(q, v, t)`` with the true state;
                returns the torque (7,) or a tuple (torque, status, ...) whose status is kept.
            duration: Simulated time [s] (rounded to whole periods).
            progress: Show a tqdm progress bar.

        Returns:
            The :class:`SimulationResult`.

        Raises:
            InvalidInputError: A negative or non-finite duration, or a torque that is not
                finite or not of shape (7,).
            SolverError: The integration diverged.
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise InvalidInputError(f"duration must be a finite time >= 0 s, got {duration!r}",
                                    name="duration", value=duration)
        n = int(round(duration / self.dt))
        t = np.empty(n + 1)
        qs = np.empty((n + 1, 7))
        vs = np.empty((n + 1, 7))
        taus = np.empty((n, 7))
        hands = np.empty((n + 1, 3))
        wrenches = np.zeros((n + 1, 6))
        statuses: list[Any] = []
        steps: Any = range(n)
        if progress:
            from tqdm import tqdm

            steps = tqdm(steps, desc="simulate", unit="step", leave=False)

        def record(k: int) -> None:
            t[k], qs[k], vs[k] = self.t, self.q, self.v
            if self.wearer is not None:
                wrenches[k] = self.external(self.q, self.v, self.t)[1]
            hands[k] = self.hand_pose()[:3, 3]

        record(0)
        for k in steps:
            out = controller(self.q.copy(), self.v.copy(), self.t)
            if isinstance(out, tuple):
                tau_k = out[0]
                statuses.append(out[1] if len(out) > 1 else None)
            else:
                tau_k = out
            taus[k] = tau_k
            self.step(tau_k)
            record(k + 1)
        return SimulationResult(t, qs, vs, taus, hands, wrenches, tuple(statuses))
