"""The controller's safety layer: input checks, the held command's fade, soft stops, saturation.

Faults never produce a NaN torque: an unusable input (NaN or inf, q outside the joint
range, |v| above the velocity limits, a jump larger than the velocity limits allow) is
flagged here and the controller holds its last safe command, fading it toward gravity
compensation with :func:`fade`; the soft stop pushes a joint back from a limit; the
saturation clips to the URDF effort limits.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.status import INPUT_JUMP, INPUT_OUT_OF_RANGE, SATURATED

FloatArray = npt.NDArray[np.float64]


def check_input(ql: list[float], vl: list[float], lo_tol: list[float], hi_tol: list[float],
                vcap: list[float], lower: list[float], upper: list[float], margin: float,
                q_valid: list[float] | None, vlim: list[float], jump: float
                ) -> tuple[int, bool]:
    """Range, velocity and jump checks of one finite measurement, in plain floats.

    Args:
        ql, vl: Measured q [rad] and v [rad/s], 7 floats each.
        lo_tol, hi_tol: Accepted range of q [rad] (the limits widened by the tolerance).
        vcap: Largest accepted |v| per joint [rad/s].
        lower, upper: Joint limits [rad] (for the soft-stop margin test).
        margin: Soft-stop margin [rad].
        q_valid: The last valid q [rad], or None before the first.
        vlim: Velocity limits [rad/s].
        jump: Largest accepted |q - q_valid| per unit velocity limit [s]
            (jump_margin * dt * periods since the last valid sample).

    Returns:
        (INPUT_OUT_OF_RANGE | INPUT_JUMP bits, whether a joint is inside the soft-stop margin).
    """
    flags = 0
    near = False
    for i in range(7):  # 7 joints: cheaper than numpy
        x = ql[i]
        if x < lo_tol[i] or x > hi_tol[i] or abs(vl[i]) > vcap[i]:
            flags |= INPUT_OUT_OF_RANGE
        if x - lower[i] < margin or upper[i] - x < margin:
            near = True
    if q_valid is not None:
        for i in range(7):
            if abs(ql[i] - q_valid[i]) > jump * vlim[i] + 1e-12:
                flags |= INPUT_JUMP
                break
    return flags, near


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


def soft_stop_torque(q: FloatArray, v: FloatArray, M_diagonal: FloatArray, lower: FloatArray,
                     upper: FloatArray, gains: ControllerGains) -> FloatArray:
    """Soft stop near the joint limits [N m] (7,).

    A spring-damper in joint acceleration, scaled by each joint's own inertia M_ii so that
    light wrist joints are not kicked: joint i inside the margin m by depth d gets
    M_ii (k d - (c / m) d v_i) away from the limit, the damping only while it moves toward
    the limit (growing with the depth, so the torque is continuous at the edge).
    """
    m = gains.soft_stop_margin
    lo = q - lower
    hi = upper - q
    d_lo = np.maximum(m - lo, 0.0)
    d_hi = np.maximum(m - hi, 0.0)
    toward = d_lo * (v < 0.0) + d_hi * (v > 0.0)
    return M_diagonal * (gains.soft_stop_stiffness * (d_lo - d_hi)
                         - (gains.soft_stop_damping / m) * toward * v)
