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
damping acts on every joint, so it resists the wearer's hand motion
(``gains.joint_damping_to_target`` damps toward the IK configuration's own rate,
K_d (q_ik' - v), instead), and its
straight joint-space path to q_ik moves the hand for large swivel errors.

Safety (:mod:`exo_ctrl.control.safety`; IEC 80601-2-78 terms in the README). The
controller never returns a non-finite torque. In every mode it adds a light joint
damping, soft stops near the limits, and a speed brake on any joint above
``speed_damping_onset`` of its velocity limit (the law fading out toward the
over-speed trip); the law's swivel gain fades near self-motion singularities and the
command's rate is capped so that the self-motion and the rest of the motion together
stay within ``safety.self_motion_speed`` of every velocity limit. Torques saturate
along their direction. When the input is unusable (a NaN or inf in q, v or t, q outside the joint
range by more than ``range_tolerance``, |v| above ``velocity_margin`` times the
velocity limit, or a jump: q away from where the measured velocities put it by more
than ``jump_margin`` times the velocity limit times the time since the last valid
sample, so that a persistent offset is accepted once that much time has passed), it
enters the safe state: gravity compensation of the measured pose when q is
trustworthy (else of the last trustworthy one, moved on by the measured velocity when
that is plausible), the joint damping ``stop_damping`` on the
measured velocity (differenced from the trustworthy positions when v is not
plausible) and soft stops, plus the active part of the last command fading with time
constant ``fade_time``; HOLDING and the fault bits are set. A genuine over-speed (a
consistent sample faster than ``over_speed`` times a velocity limit) starts a
controlled stop in the same safe state (OVER_SPEED, HOLDING) that ends, with
RECOVERED, once every joint has stayed below ``resume_speed`` for ``resume_time``.
When the target is unusable (the source raises or returns a non-finite value, the
clamp or the IK finds the pose unreachable or no swivel within the limits), the
controller keeps pulling toward the last valid target with a gain fading over
``fade_time``, then releases it: the torque is the compensation plus a damping of the
swivel rate, and the command follows the measured swivel so that recovery is smooth.
After an input fault the controller recovers on the first consistent input.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.control.command import shape_command, wrap_angle
from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.ik_hooks import (
    ClampFunction,
    FeasibleSwivelClamp,
    IKFunction,
    default_clamp,
    default_ik,
)
from exo_ctrl.control.laws import LAWS, joint_pd_acceleration, null_space_acceleration
from exo_ctrl.control.safety import (
    SafetyLimits,
    check_input,
    fade,
    law_weight,
    saturate,
    saturate_along,
    soft_stop_acceleration,
    speed_damping_acceleration,
    speed_ratio,
)
from exo_ctrl.control.sources import SwivelContext, SwivelSource
from exo_ctrl.control.status import CLAMPED as _CLAMPED
from exo_ctrl.control.status import HOLDING as _HOLDING
from exo_ctrl.control.status import INPUT_NONFINITE as _INPUT_NONFINITE
from exo_ctrl.control.status import OVER_SPEED as _OVER_SPEED
from exo_ctrl.control.status import RATE_LIMITED as _RATE_LIMITED
from exo_ctrl.control.status import RECOVERED as _RECOVERED
from exo_ctrl.control.status import SINGULAR as _SINGULAR
from exo_ctrl.control.status import SOFT_STOP as _SOFT_STOP
from exo_ctrl.control.status import SPEED_LIMITED as _SPEED_LIMITED
from exo_ctrl.control.status import TARGET_INFEASIBLE as _TARGET_INFEASIBLE
from exo_ctrl.control.status import TARGET_INVALID as _TARGET_INVALID
from exo_ctrl.control.status import TIME_INVALID as _TIME_INVALID
from exo_ctrl.control.status import ControlFlag, ControlStatus
from exo_ctrl.control.swivel_gradient import swivel_gradient as _swivel_gradient
from exo_ctrl.dynamics import FrictionModel
from exo_ctrl.exceptions import (
    ExoCtrlError,
    InvalidInputError,
    NoFeasibleSolution,
    UnreachableError,
)
from exo_ctrl.geometry import swivel_frame_spin as _frame_spin

FloatArray = npt.NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_AUTO = "auto"


def _crba_is_symmetric(arm: Arm) -> bool:
    """Whether this Pinocchio's ``crba`` returns the full symmetric M (checked at 5 poses)."""
    data = arm.create_data()
    rng = np.random.default_rng(0)
    for q in arm.random_configurations(5, rng):
        M = np.array(pin.crba(arm.model, data, q))
        if not np.array_equal(M, M.T) or np.count_nonzero(np.tril(M, -1)) == 0:
            return False
    return True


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
        fade_time: Time constant [s] of the fade of the last command's active part in the
            safe state (input faults) and of the fading pull toward the last valid target
            (target faults).
        safety: :class:`~exo_ctrl.control.safety.SafetyLimits` (speed brake, over-speed
            trip, the safe state's damping, self-motion gain fade).

    Raises:
        InvalidInputError: A bad law, dt, margin, or an IK-less "joint_pd" controller.
    """

    def __init__(self, arm: Arm, source: SwivelSource, *, gains: ControllerGains | None = None,
                 law: str = "null_space", dt: float = 1e-3,
                 friction: FrictionModel | None = None, ik: IKFunction | None | str = None,
                 clamp: ClampFunction | None | str = _AUTO, jump_margin: float = 1.5,
                 velocity_margin: float = 2.0, range_tolerance: float = 0.2,
                 fade_time: float = 0.05, safety: SafetyLimits | None = None) -> None:
        if not isinstance(law, str) or law not in LAWS:
            raise InvalidInputError(f"law must be one of {LAWS}, got {law!r}", name="law",
                                    value=law)
        for name, x in (("dt", dt), ("jump_margin", jump_margin),
                        ("velocity_margin", velocity_margin), ("fade_time", fade_time)):
            _validate.real(x, name, bound=1e6, positive=True)
        _validate.real(range_tolerance, "range_tolerance", unit="rad", nonnegative=True)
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
        #: Time constant of the low-pass on the target swivel's rate [s].
        self.target_rate_filter = 0.02
        if safety is not None and not isinstance(safety, SafetyLimits):
            raise InvalidInputError(f"safety must be SafetyLimits, got {safety!r}",
                                    name="safety", value=safety)
        self.safety = SafetyLimits() if safety is None else safety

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
        self._spin_prev = 0.0
        self._q_des_prev: FloatArray | None = None
        self._last_target: float | None = None
        self._target_faults = 0
        self._rate_cap = math.inf
        self._stopping = False
        self._calm = 0
        self._v_valid_list: list[float] = [0.0] * 7
        self._q_seen: FloatArray | None = None
        self._seen_age = 0

    @property
    def swivel_rate_cap(self) -> float:
        """The current cap on the command's swivel rate from the joint velocity limits [rad/s].

        min_i (self_motion_speed velocity_limit_i - |v_i - z_i phi'|) / |z_i| (>= 0) with
        z = dq/dphi the self-motion of the last step and v - z phi' the rest of the motion
        (inf before the first): small near singular poses and while the hand moves fast.
        """
        return self._rate_cap

    # helpers ---------------------------------------------------------------------

    def swivel_gradient(self, p_world_elbow: tuple[float, float, float],
                        p_world_wrist: tuple[float, float, float]
                        ) -> tuple[float, tuple[float, ...], tuple[float, ...], bool]:
        """Swivel angle (Eq. 6 inverted) and its gradients in plain floats.

        :func:`exo_ctrl.control.swivel_gradient.swivel_gradient` (the compiled formula of
        :func:`exo_ctrl.geometry.swivel_gradient`, shared with the QP IK).

        Args:
            p_world_elbow: Elbow centre E [m], three floats.
            p_world_wrist: Wrist centre W [m], three floats.

        Returns:
            (phi [rad], g_E [rad/m] (3 floats), g_W [rad/m] (3 floats), well_defined): the
            gradients are zero and well_defined False where the swivel is undefined (wrist on
            the shoulder, elbow on the shoulder-wrist axis). Where n is along the reference a,
            the fallback reference of :mod:`exo_ctrl.swivel` is used.
        """
        return _swivel_gradient(self._S, self._a, self._fallback, p_world_elbow,
                                p_world_wrist)

    def _shape(self, phi_target: float, frame_rate: float
               ) -> tuple[float, float, float, bool]:
        """Next swivel command (:func:`exo_ctrl.control.command.shape_command`).

        ``frame_rate`` is the swivel coordinate's spin from the wrist's motion
        (:func:`exo_ctrl.geometry.swivel_frame_spin`; zero unless
        ``gains.follow_frame_spin``). Returns (phi_cmd [rad], its rate [rad/s], its
        acceleration relative to the spin [rad/s^2], whether the rate or acceleration limit
        was active).
        """
        gains = self.gains
        phi_cmd, rate, acc, limited, self._target_rate = shape_command(
            self._phi_cmd, self._phi_cmd_dot, phi_target, self._target_prev, self._target_rate,
            dt=self.dt, bandwidth=gains.swivel_command_bandwidth,
            rate_limit=min(gains.swivel_rate_limit, self._rate_cap),
            acceleration_limit=gains.swivel_command_acceleration,
            rate_filter=self.target_rate_filter, frame_rate=frame_rate,
            frame_rate_prev=self._spin_prev)
        self._target_prev = phi_target
        return phi_cmd, rate, acc, limited

    def _saturate(self, tau: FloatArray, flags: int) -> tuple[FloatArray, int]:
        return saturate(tau, self._effort, self._effort_list, flags)

    def _brake(self, q: FloatArray, v: FloatArray, flags: int,
               extra: FloatArray | None = None) -> tuple[FloatArray, int]:
        """The safe state's torque: g(q) + M(q) (-stop_damping v + soft stop) [+ extra].

        Saturated along its direction; it brings the arm to rest at q and keeps it there,
        with no stale torque. ``extra`` [N m] joins the active part (the fading last
        command).
        """
        model, data = self._model, self._data
        g = pin.computeGeneralizedGravity(model, data, q)
        M = pin.crba(model, data, q)
        if not self._crba_symmetric:
            M = np.triu(M) + np.triu(M, 1).T
        a = -self.safety.stop_damping * v
        m = self.gains.soft_stop_margin
        if m > 0.0 and (np.any(q - self._lower < m) or np.any(self._upper - q < m)):
            flags |= _SOFT_STOP
            a = a + soft_stop_acceleration(q, v, self._lower, self._upper, self.gains)
        active = M @ a
        if extra is not None:
            active = active + extra
        return saturate_along(g, active, self._effort, self._effort_list, flags)

    def _hold(self, flags: int, q: FloatArray | None, v: FloatArray | None
              ) -> tuple[FloatArray, ControlStatus]:
        """The safe state for an unusable input: brake to rest at the best known pose.

        Args:
            flags: The fault bits of this step.
            q: The measured q when trustworthy (finite, in range, no jump), else None: the
                last trustworthy q is used instead, moved on by the measured velocity when
                that is plausible (dead reckoning).
            v: The measured v when plausible (finite, within ``velocity_margin`` times the
                velocity limits), else None: the velocity is then differenced from the
                trustworthy positions, or taken as zero when there are none (no damping
                without a velocity one can trust).
        """
        self._since_valid += 1
        flags |= _HOLDING
        if q is not None:
            if v is None and self._q_seen is not None:
                v = (q - self._q_seen) / ((self._seen_age + 1) * self.dt)
            self._q_seen, self._seen_age = q, 0
            qh = q
        else:
            self._seen_age += 1
            qh = self._q_seen
            if qh is not None and v is not None:  # dead reckoning on the trusted velocity
                qh = np.clip(qh + v * self.dt, self._lo_tol, self._hi_tol)
                self._q_seen, self._seen_age = qh, 0
        if qh is None:  # nothing trustworthy yet: no pose to compensate, no torque at all
            tau = np.zeros(7)
        else:
            vh = self._zeros if v is None else v
            extra = None
            if self._tau_safe is not None and not self._stopping and self._q_valid is not None:
                if self._g_hold is None:  # the last command's active part (beyond gravity)
                    self._g_hold = self._tau_safe - np.array(pin.computeGeneralizedGravity(
                        self._model, self._data, self._q_valid))
                extra = fade(self._since_valid, self.dt, self.fade_time) * self._g_hold
            tau, flags = self._brake(qh, vh, flags, extra)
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
        if (getattr(q, "dtype", None) is not None and q.dtype.kind not in "fiu") or (
                getattr(v, "dtype", None) is not None and v.dtype.kind not in "fiu"):
            raise InvalidInputError(f"q and v must be real numbers (float or integer arrays), got "
                                    f"dtypes {getattr(q, 'dtype', None)} and "
                                    f"{getattr(v, 'dtype', None)}", name="q", value=q)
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
        q_fin = math.isfinite(float(qa.dot(qa)))
        v_fin = math.isfinite(float(va.dot(va)))
        if not (q_fin and v_fin):
            flags |= _INPUT_NONFINITE
        vl = va.tolist() if v_fin else None
        if not q_fin:
            plausible = v_fin and bool(np.all(np.abs(va) <= self._vcap))
            return self._hold(flags, None, va if plausible else None)
        ql = qa.tolist()
        bad, q_ok, v_ok, near = check_input(
            ql, vl, self._lo_tol_list, self._hi_tol_list, self._vcap_list, self._lower_list,
            self._upper_list, self.gains.soft_stop_margin,
            None if self._q_valid is None else self._q_valid_list, self._v_valid_list,
            self._vlim_list, self.dt * (self._since_valid + 1), self.jump_margin)
        flags |= bad
        if flags:
            return self._hold(flags, qa if q_ok else None, va if v_ok else None)
        vl = cast(list, vl)  # no fault bit: v is finite and plausible
        safety = self.safety
        ratio = speed_ratio(vl, self._vlim_list)
        if self._stopping or ratio > safety.over_speed:
            # controlled stop: brake to rest, resume once every joint has been slow a while
            self._stopping = True
            self._calm = self._calm + 1 if ratio < safety.resume_speed else 0
            if self._calm * self.dt < safety.resume_time:
                tau, flags = self._brake(qa, va, flags | _OVER_SPEED | _HOLDING)
                self._since_valid = 0
                self._accept(qa, ql, vl, tf, tau)
                cmd = self._phi_cmd if self._phi_cmd is not None else self._phi_valid
                return tau.copy(), ControlStatus(ControlFlag(flags), self._phi_valid, math.nan,
                                                 cmd, 0.0, None, 0)
            self._stopping = False
            self._calm = 0
            flags |= _RECOVERED
            self._phi_cmd = None  # restart the command from the measurement
            self._target_prev, self._target_rate = None, 0.0
            self._q_des_prev = None
        if self._since_valid > 0:
            flags |= _RECOVERED
            if self._since_valid * self.dt > self.fade_time:
                self._phi_cmd = None  # long outage: restart the command from the measurement
                self._target_prev, self._target_rate = None, 0.0
                self._q_des_prev = None
        tau, status = self._control(qa, va, tf, flags, near, vl, ratio)
        self._since_valid = 0
        self._accept(qa, ql, vl, tf, tau)
        self._phi_valid = status.phi
        return tau.copy(), status

    def _accept(self, q: FloatArray, ql: list[float], vl: list[float], t: float,
                tau: FloatArray) -> None:
        """Remember a valid sample and the torque sent for it."""
        self._q_valid = q
        self._q_valid_list = ql
        self._v_valid_list = vl
        self._q_seen, self._seen_age = q, 0
        self._t_valid = t
        self._g_hold = None
        self._tau_safe = tau

    def _control(self, q: FloatArray, v: FloatArray, t: float, flags: int, near_limit: bool,
                 vl: list[float], ratio: float) -> tuple[FloatArray, ControlStatus]:
        model, data, gains = self._model, self._data, self.gains
        # kinematics and Jacobians (one pass)
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, self._tool, _LWA)
        JE = pin.getFrameJacobian(model, data, self._f_elbow, _LWA)[:3]
        JW = pin.getFrameJacobian(model, data, self._f_wrist, _LWA)[:3]
        pE = data.oMf[self._f_elbow].translation
        pW = data.oMf[self._f_wrist].translation
        wrist = tuple(pW.tolist())
        phi, gE, gW, well_defined = self.swivel_gradient(tuple(pE.tolist()), wrist)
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
            self._phi_cmd, self._phi_cmd_dot, self._spin_prev = phi, 0.0, 0.0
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
            pull = fade(self._target_faults, self.dt, self.fade_time)
            if self._last_target is None or pull < 0.01:
                pull = 0.0
            else:
                phi_target = self._last_target
        phi_cmd_dot = phi_cmd_ddot = 0.0
        q_des: FloatArray | None = None
        spin = 0.0  # the swivel coordinate's spin from the wrist's motion
        if gains.follow_frame_spin:
            spin = _frame_spin(self._S, wrist, tuple((JW @ v).tolist()), self._a)
        if pull > 0.0:
            phi_cmd, phi_cmd_dot, phi_cmd_ddot, limited = self._shape(phi_target, spin)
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
        self._spin_prev = spin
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
            v_des = None
            if gains.joint_damping_to_target and q_des is not None:
                # the IK configuration's own rate, differenced, within the velocity limits
                v_des = (np.zeros(7) if self._q_des_prev is None else
                         np.clip((q_des - self._q_des_prev) / self.dt, -self._vlim, self._vlim))
            self._q_des_prev = q_des
            a_des = joint_pd_acceleration(q, v, q_des, gains, v_des)
        else:
            a_des = None
            if well_defined:
                ff = phi_cmd_ddot if gains.swivel_feedforward else 0.0
                s = (pull * (ff + gains.swivel_stiffness
                             * wrap_angle(self._phi_cmd - phi) + gains.swivel_damping
                             * phi_cmd_dot) - gains.swivel_damping * phi_dot)
                a_des = self._null_space_acceleration(q, v, J, J_phi, s, phi_dot)
            if a_des is None:
                flags |= _SINGULAR
                a_des = self._zeros
        # safety in every mode (exo_ctrl.control.safety): light joint damping; above the
        # speed-damping onset the law fades toward the over-speed trip and the speed brake
        # takes over; soft stops near the limits; all as joint accelerations through M(q)
        safety = self.safety
        if safety.base_damping > 0.0:
            a_des = a_des - safety.base_damping * v
        brake = speed_damping_acceleration(vl, self._vlim_list, safety)
        if brake is not None:
            flags |= _SPEED_LIMITED
            a_des = law_weight(ratio, safety) * a_des + np.array(brake)
        if near_limit and gains.soft_stop_margin > 0.0:
            flags |= _SOFT_STOP
            a_des = a_des + soft_stop_acceleration(q, v, self._lower, self._upper, gains)
        M = pin.crba(model, data, q)
        if self._crba_symmetric:
            active = M @ a_des
        else:
            active = (M * self._upper_mask) @ a_des + a_des @ (M * self._strict_mask)
        tau, flags = saturate_along(comp, active, self._effort, self._effort_list, flags)
        if not math.isfinite(float(tau.dot(tau))):  # cannot happen for finite inputs; never NaN
            g = pin.computeGeneralizedGravity(model, data, q)
            tau, flags = self._saturate(np.nan_to_num(g, posinf=0.0, neginf=0.0), flags)
            flags |= _SINGULAR
        return tau, ControlStatus(ControlFlag(flags), phi, phi_target, self._phi_cmd, phi_dot,
                                  q_des, 0)

    def _null_space_acceleration(self, q: FloatArray, v: FloatArray, J: FloatArray,
                                 J_phi: FloatArray, s: float, phi_dot: float
                                 ) -> FloatArray | None:
        """a_des of the null-space law (:func:`exo_ctrl.control.laws.null_space_acceleration`).

        None where the self-motion is ill-conditioned. Also caps the next command's swivel
        rate so that the self-motion's joint rates z phi' plus the rest of the motion
        (v - z phi', the hand's) stay within safety.self_motion_speed of every velocity limit.
        """
        out = null_space_acceleration(self._model, self._data, self._tool, q, v, J, J_phi, s,
                                      self.gains, self.safety, self._jaug, self._rhs,
                                      self._zeros)
        if out is None:
            return None
        a_des, z = out
        room = self.safety.self_motion_speed * self._vlim - np.abs(v - z * phi_dot)
        self._rate_cap = max(float((room / (np.abs(z) + 1e-9)).min()), 0.0)
        return a_des
