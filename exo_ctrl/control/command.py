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
                  rate_filter: float, frame_rate: float = 0.0, frame_rate_prev: float = 0.0
                  ) -> tuple[float, float, float, bool, float]:
    """Next swivel command: a critically damped second-order reference model.

    The model runs relative to the swivel coordinate's own spin f = ``frame_rate``
    (:func:`exo_ctrl.geometry.swivel_frame_spin`: what the swivel of an elbow carried
    with the shoulder-wrist axis, without turning about it, does as the wrist moves). With
    the relative rate c = phi_cmd' - f (the previous period's rate less its spin),

        c'' = clip(w^2 wrap(phi_target - phi_cmd) + 2 w (r - c), +-a_max),

    c clipped to +-v_max (w = ``bandwidth``), phi_cmd' = f + c (the spin's own rate and
    acceleration pass unlimited), where r is the target's
    rate relative to the spin, differenced, clipped to the rate limit and low-passed with
    time constant ``rate_filter``: fed forward so that a moving target is followed without
    the model's ramp lag. The limits thus bound the elbow's own motion about the axis and
    not the coordinate's: with the hand above the shoulder the swivel measured from "down"
    spins at rates to 11 rad/s while the elbow moves at 0.4 m/s (recorded comb hair), and a
    command limited in that coordinate falls behind the person. f = 0 gives the plain
    model. A smooth command whose acceleration, fed forward, has no jumps unless the
    target jumps.

    Args:
        phi_cmd, phi_cmd_dot: The current command [rad] and its rate [rad/s].
        phi_target: The target [rad].
        target_prev: The previous period's target [rad], None at the start.
        target_rate: The low-passed relative target rate so far [rad/s].
        dt: Period [s].
        bandwidth: w [rad/s].  rate_limit: v_max [rad/s].
        acceleration_limit: a_max [rad/s^2].  rate_filter: Low-pass time constant [s].
        frame_rate: f [rad/s], the swivel coordinate's spin at this period.
        frame_rate_prev: The spin that ``phi_cmd_dot`` includes (the previous period's f).

    Returns:
        (phi_cmd [rad], its rate [rad/s], its acceleration relative to the spin [rad/s^2],
        whether the rate or acceleration limit was active, the updated low-passed relative
        target rate [rad/s]).
    """
    w, vmax, amax, f = bandwidth, rate_limit, acceleration_limit, frame_rate
    p0, c0 = phi_cmd, phi_cmd_dot - frame_rate_prev
    r = target_rate
    if target_prev is not None:
        raw = wrap_angle(phi_target - target_prev) / dt - f
        raw = min(max(raw, -vmax), vmax)
        r += (dt / (dt + rate_filter)) * (raw - r)
    a = w * w * wrap_angle(phi_target - p0) + 2.0 * w * (r - c0)
    limited = False
    if a > amax or a < -amax:
        a = math.copysign(amax, a)
        limited = True
    c1 = c0 + a * dt
    if c1 > vmax or c1 < -vmax:
        c1 = math.copysign(vmax, c1)
        limited = True
    v0, v1 = phi_cmd_dot, f + c1
    return wrap_angle(p0 + 0.5 * (v0 + v1) * dt), v1, (c1 - c0) / dt, limited, r
