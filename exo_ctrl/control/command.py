"""The swivel command: a rate- and acceleration-limited second-order reference model.

Between the target swivel (a source, clamped) and the torque law sits a critically
damped reference model, so that the command fed forward is smooth even when the
target jumps, and never faster than the joints' velocity limits allow.
"""

from __future__ import annotations

import math

from exo_ctrl.geometry import wrap_angle as wrap_angle  # the package's one wrap, (-pi, pi]


def shape_command(phi_cmd: float, phi_cmd_dot: float, phi_target: float,
                  target_prev: float | None, target_rate: float, *, dt: float,
                  bandwidth: float, rate_limit: float, acceleration_limit: float,
                  rate_filter: float) -> tuple[float, float, float, bool, float]:
    """Next swivel command: a critically damped second-order reference model.

    phi_cmd'' = clip(w^2 wrap(phi_target - phi_cmd) + 2 w (r - phi_cmd'), +-a_max) with
    the rate clipped to +-v_max (w = ``bandwidth``), where r is the target's rate,
    differenced, clipped to the rate limit and low-passed with time constant
    ``rate_filter``: fed forward so that a moving target is followed without the model's
    ramp lag. A smooth command whose acceleration, fed forward, has no jumps unless the
    target jumps.

    Args:
        phi_cmd, phi_cmd_dot: The current command [rad] and its rate [rad/s].
        phi_target: The target [rad].
        target_prev: The previous period's target [rad], None at the start.
        target_rate: The low-passed target rate so far [rad/s].
        dt: Period [s].
        bandwidth: w [rad/s].  rate_limit: v_max [rad/s].
        acceleration_limit: a_max [rad/s^2].  rate_filter: Low-pass time constant [s].

    Returns:
        (phi_cmd [rad], its rate [rad/s], its acceleration [rad/s^2], whether the rate or
        acceleration limit was active, the updated low-passed target rate [rad/s]).
    """
    w, vmax, amax = bandwidth, rate_limit, acceleration_limit
    p0, v0 = phi_cmd, phi_cmd_dot
    r = target_rate
    if target_prev is not None:
        raw = wrap_angle(phi_target - target_prev) / dt
        raw = min(max(raw, -vmax), vmax)
        r += (dt / (dt + rate_filter)) * (raw - r)
    a = w * w * wrap_angle(phi_target - p0) + 2.0 * w * (r - v0)
    limited = False
    if a > amax or a < -amax:
        a = math.copysign(amax, a)
        limited = True
    v1 = v0 + a * dt
    if v1 > vmax or v1 < -vmax:
        v1 = math.copysign(vmax, v1)
        limited = True
    return wrap_angle(p0 + 0.5 * (v0 + v1) * dt), v1, (v1 - v0) / dt, limited, r
