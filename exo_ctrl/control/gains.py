"""The controller's gains and limits (one frozen record shared by every torque law)."""

from __future__ import annotations

from dataclasses import dataclass

from exo_ctrl import _validate
from exo_ctrl.exceptions import InvalidInputError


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
        joint_damping_to_target: ``law="joint_pd"`` damps toward the IK configuration's
            own rate (differenced, within the velocity limits): K_d (q_ik' - v); off:
            -K_d v, which brakes every motion of the wearer, the hand's too.
        soft_stop_margin: Distance from a joint limit where the soft stop begins [rad].
        soft_stop_stiffness: Soft-stop spring [1/s^2]: joint i inside the margin by depth d
            gets the joint acceleration soft_stop_stiffness * d away from the limit (applied
            through M(q); :func:`exo_ctrl.control.safety.soft_stop_acceleration`).
        soft_stop_damping: Soft-stop damping [1/s] at the limit: -soft_stop_damping
            * (d / margin) * v_i while the joint moves toward the limit (zero at the edge of
            the margin, so the torque stays continuous).
        friction_gain: Fraction of the modelled friction to compensate, in [0, 1].
        coriolis: Compensate C(q, v) v.
        drift_compensation: Cancel the hand acceleration dJ/dt v (null-space law).
        swivel_feedforward: Feed the command's acceleration forward (null-space law). On:
            s = phi_cmd'' + k_p e + k_d e'; off: s = k_p e + k_d e', a support that only
            pulls and damps. The command's reference model lags a moving target, and its
            acceleration, fed forward, then pushes against a person who already moves the
            arm there (the interaction study's support turns it off).
        follow_frame_spin: Shape the command relative to the swivel coordinate's own spin
            as the wrist moves (:func:`exo_ctrl.geometry.swivel_frame_spin`), so that the
            rate and acceleration limits bound the elbow's motion about the
            shoulder-wrist axis; off: in the swivel coordinate itself, whose spin the
            limits then also bound (it reaches 11 rad/s with the hand above the shoulder).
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
    swivel_feedforward: bool = True
    follow_frame_spin: bool = True
    joint_damping_to_target: bool = False

    def __post_init__(self) -> None:
        for name in ("swivel_stiffness", "swivel_damping", "max_swivel_acceleration",
                     "swivel_rate_limit", "swivel_command_acceleration",
                     "swivel_command_bandwidth", "joint_stiffness",
                     "joint_damping", "soft_stop_margin", "soft_stop_stiffness",
                     "soft_stop_damping", "friction_gain"):
            object.__setattr__(self, name, _validate.real(getattr(self, name), name,
                                                          nonnegative=True))
        if self.friction_gain > 1.0:
            raise InvalidInputError(f"friction_gain must be in [0, 1], got {self.friction_gain}",
                                    name="friction_gain", value=self.friction_gain)
        if 0.0 in (self.swivel_rate_limit, self.max_swivel_acceleration,
                   self.swivel_command_acceleration, self.swivel_command_bandwidth):
            raise InvalidInputError("swivel_rate_limit, swivel_command_acceleration, "
                                    "swivel_command_bandwidth and max_swivel_acceleration "
                                    "must be > 0",
                                    name="swivel_rate_limit", value=self.swivel_rate_limit)

