"""The controller's safety layer: input checks, the safe state, over-speed, soft stops, saturation.

In the terms of IEC 80601-2-78 (rehabilitation robots): *unintended motion* is
prevented where it starts (a speed brake above a fraction of each velocity limit in
every mode, the swivel law's gain fading near self-motion singularities, the command's
rate capped so the self-motion stays within the velocity limits); *detected faults*
(an unusable measurement; a joint beyond its over-speed trip) lead to the *safe
state*: gravity compensation of the measured pose (of the last trustworthy one when
the measurement is not), joint damping and soft stops, never a stale constant
torque, with the fault and HOLDING reported in the status until the inputs are
consistent again. :class:`SafetyLimits` holds the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.status import INPUT_JUMP, INPUT_OUT_OF_RANGE, SATURATED
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SafetyLimits:
    """Over-speed prevention, the controlled stop and the safe state of the controller.

    Speeds are fractions of each joint's URDF velocity limit.

    Attributes:
        speed_damping_onset: Above this fraction a joint is braked, in every mode:
            a_i = -speed_damping (|v_i| - onset v_lim,i) sign(v_i); the torque law fades
            out linearly between the onset and the trip, so that the brake wins.
        speed_damping: Gain of that brake [1/s].
        over_speed: The trip: a joint faster than this fraction starts a controlled stop
            (OVER_SPEED and HOLDING in the status).
        stop_damping: Joint damping of the safe state [1/s]: a = -stop_damping v on top of
            gravity compensation (time constant 1 / stop_damping to rest).
        resume_speed: Every joint must stay below this fraction ...
        resume_time: ... for this long [s] before a controlled stop ends (RECOVERED).
        self_motion_gain_onset: |dq/dphi| [rad/rad] of the self-motion above which the
            swivel law's gain fades linearly ...
        max_self_motion_gain: ... to zero here; beyond it the pose counts as SINGULAR.
        drift_limit: Largest joint acceleration of the drift compensation J# (-dJ/dt v)
            [rad/s^2]; the vector is scaled down beyond it (near the stretched arm).
        base_damping: Joint damping in every mode [1/s] (a = -base_damping v): what the
            wearer feels of the safety layer at low speed; it brings a let-go hand to rest.
        self_motion_speed: Fraction of each velocity limit that the commanded self-motion
            may use together with the rest of the motion (the swivel command's rate cap),
            below ``speed_damping_onset``. Where the wearer already moves a joint faster,
            the cap is zero and the swivel command stops: the support then holds the elbow
            against the wearer (the interaction study sets it beyond the recorded speeds).
    """

    speed_damping_onset: float = 0.7
    speed_damping: float = 50.0
    over_speed: float = 1.2
    stop_damping: float = 20.0
    resume_speed: float = 0.2
    resume_time: float = 0.1
    self_motion_gain_onset: float = 5.0
    max_self_motion_gain: float = 15.0
    drift_limit: float = 50.0
    base_damping: float = 2.0
    self_motion_speed: float = 0.6

    def __post_init__(self) -> None:
        for name in ("speed_damping_onset", "speed_damping", "over_speed", "stop_damping",
                     "resume_speed", "resume_time", "self_motion_gain_onset",
                     "max_self_motion_gain", "drift_limit", "base_damping",
                     "self_motion_speed"):
            object.__setattr__(self, name, _validate.real(getattr(self, name), name,
                                                          nonnegative=True))
        for name in ("speed_damping_onset", "stop_damping", "resume_speed",
                     "self_motion_gain_onset"):
            if getattr(self, name) == 0.0:
                raise InvalidInputError(f"{name} must be > 0, got 0", name=name, value=0.0)
        if not self.resume_speed < self.speed_damping_onset < self.over_speed:
            raise InvalidInputError(
                "need resume_speed < speed_damping_onset < over_speed (fractions of the "
                f"velocity limit), got {self.resume_speed}, {self.speed_damping_onset}, "
                f"{self.over_speed}", name="over_speed", value=self.over_speed)
        if not 0.0 < self.self_motion_speed < self.speed_damping_onset:
            raise InvalidInputError(
                "need 0 < self_motion_speed < speed_damping_onset (fractions of the velocity "
                f"limit), got {self.self_motion_speed}, {self.speed_damping_onset}",
                name="self_motion_speed", value=self.self_motion_speed)
        if self.self_motion_gain_onset >= self.max_self_motion_gain:
            raise InvalidInputError(
                "self_motion_gain_onset must be below max_self_motion_gain, got "
                f"{self.self_motion_gain_onset} >= {self.max_self_motion_gain}",
                name="self_motion_gain_onset", value=self.self_motion_gain_onset)


def check_input(ql: list[float], vl: list[float] | None, lo_tol: list[float],
                hi_tol: list[float], vcap: list[float], lower: list[float],
                upper: list[float], margin: float, q_valid: list[float] | None,
                v_valid: list[float], vlim: list[float], h: float, jump_margin: float
                ) -> tuple[int, bool, bool, bool]:
    """Range, velocity and jump checks of one measurement with a finite q, in plain floats.

    A jump is a q that differs from where the measured velocities put it, q_valid +
    (v_valid + v) / 2 h, by more than ``jump_margin`` v_lim h: a sensor glitch. Genuine
    fast motion agrees with its velocities and is no jump (it is over-speed, handled by
    the controlled stop), and a persistent offset is accepted once that much time has
    passed.

    Args:
        ql: Measured q [rad], 7 floats (finite).
        vl: Measured v [rad/s], 7 floats, or None when not finite.
        lo_tol, hi_tol: Accepted range of q [rad] (the limits widened by the tolerance).
        vcap: Largest plausible |v| per joint [rad/s].
        lower, upper: Joint limits [rad] (for the soft-stop margin test).
        margin: Soft-stop margin [rad].
        q_valid: The last valid q [rad], or None before the first.
        v_valid: The last valid v [rad/s].
        vlim: Velocity limits [rad/s].
        h: Time since the last valid sample [s].
        jump_margin: Factor on v_lim h of the accepted prediction error.

    Returns:
        (INPUT_OUT_OF_RANGE | INPUT_JUMP bits, whether q is trustworthy (in range, no
        jump), whether v is plausible (finite, within ``vcap``), whether a joint is inside
        the soft-stop margin).
    """
    flags = 0
    near = False
    q_ok = True
    for i in range(7):  # 7 joints: cheaper than numpy
        x = ql[i]
        if x < lo_tol[i] or x > hi_tol[i]:
            q_ok = False
            flags |= INPUT_OUT_OF_RANGE
        if x - lower[i] < margin or upper[i] - x < margin:
            near = True
    v_ok = vl is not None
    if vl is not None:
        for i in range(7):
            if vl[i] > vcap[i] or vl[i] < -vcap[i]:
                v_ok = False
                flags |= INPUT_OUT_OF_RANGE
                break
    if q_ok and q_valid is not None:
        f = jump_margin * h
        for i in range(7):
            rate = 0.5 * (v_valid[i] + vl[i]) if v_ok else v_valid[i]  # type: ignore[index]
            if abs(ql[i] - q_valid[i] - rate * h) > f * vlim[i] + 1e-12:
                flags |= INPUT_JUMP
                q_ok = False
                break
    return flags, q_ok, v_ok, near


def speed_ratio(vl: list[float], vlim: list[float]) -> float:
    """max_i |v_i| / v_lim,i: the fastest joint as a fraction of its velocity limit."""
    r = 0.0
    for x, c in zip(vl, vlim, strict=True):
        y = abs(x) / c
        if y > r:
            r = y
    return r


def speed_damping_acceleration(vl: list[float], vlim: list[float], limits: SafetyLimits
                               ) -> list[float] | None:
    """The speed brake [rad/s^2] (7 floats), or None when every joint is below the onset.

    a_i = -speed_damping (|v_i| - onset v_lim,i) sign(v_i) for |v_i| > onset v_lim,i, else 0:
    zero and continuous at the onset, so that it leaves slower motion alone.
    """
    onset, k = limits.speed_damping_onset, limits.speed_damping
    out = None
    for i in range(7):
        x, c = vl[i], onset * vlim[i]
        if x > c or x < -c:
            if out is None:
                out = [0.0] * 7
            out[i] = -k * (x - math.copysign(c, x))
    return out


def law_weight(ratio: float, limits: SafetyLimits) -> float:
    """Weight of the torque law at speed ratio ``ratio``: 1 below the onset, 0 at the trip."""
    onset, trip = limits.speed_damping_onset, limits.over_speed
    if ratio <= onset:
        return 1.0
    return min(max((trip - ratio) / (trip - onset), 0.0), 1.0)


def fade(periods: int, dt: float, fade_time: float) -> float:
    """exp(-periods dt / fade_time): the weight left on a held command or a held target."""
    return math.exp(-periods * dt / fade_time)


def saturate(tau: FloatArray, effort: FloatArray, effort_list: list[float], flags: int
             ) -> tuple[FloatArray, int]:
    """tau clipped to +-effort [N m] (7,), with SATURATED set in ``flags`` if it was."""
    for x, e in zip(tau.tolist(), effort_list, strict=True):
        if x > e or x < -e:
            flags |= SATURATED
            return np.minimum(np.maximum(tau, -effort), effort), flags
    return tau, flags


def saturate_along(base: FloatArray, active: FloatArray, effort: FloatArray,
                   effort_list: list[float], flags: int) -> tuple[FloatArray, int]:
    """base + alpha active [N m] with the largest alpha in [0, 1] within the effort limits.

    Scaling the active part (M a) as a whole keeps the direction of the commanded joint
    acceleration: a saturated brake still decelerates the joints it brakes, instead of
    the clipped torque's lost decoupling accelerating the others. Whatever of ``base``
    (the compensation) alone is beyond a limit is clipped. SATURATED is set if alpha < 1
    or a clip was needed.
    """
    alpha = 1.0
    for b, a, e in zip(base.tolist(), active.tolist(), effort_list, strict=True):
        x = b + alpha * a
        if x > e:
            alpha = max((e - b) / a, 0.0)
        elif x < -e:
            alpha = max((-e - b) / a, 0.0)
    if alpha < 1.0:
        flags |= SATURATED
        return saturate(base + alpha * active, effort, effort_list, flags)
    return saturate(base + active, effort, effort_list, flags)


def soft_stop_acceleration(q: FloatArray, v: FloatArray, lower: FloatArray, upper: FloatArray,
                           gains: ControllerGains) -> FloatArray:
    """Soft stop near the joint limits, as a joint acceleration [rad/s^2] (7,).

    Joint i inside the margin m by depth d gets k d - (c / m) d v_i away from the limit,
    the damping only while it moves toward the limit (growing with the depth, so the
    torque is continuous at the edge). Applied through the full M(q) (tau = M a) it
    accelerates that joint alone: a torque scaled by the diagonal M_ii would let a heavy
    joint's stop kick the light wrist through the inertial coupling.
    """
    m = gains.soft_stop_margin
    d_lo = np.maximum(m - (q - lower), 0.0)
    d_hi = np.maximum(m - (upper - q), 0.0)
    toward = d_lo * (v < 0.0) + d_hi * (v > 0.0)
    return (gains.soft_stop_stiffness * (d_lo - d_hi)
            - (gains.soft_stop_damping / m) * toward * v)
