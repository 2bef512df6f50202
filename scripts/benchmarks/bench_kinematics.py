"""Benchmarks of the foundation: FK, joint centres, swivel angle."""

from __future__ import annotations

import exo_ctrl


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    arm = ctx.arm
    q = arm.random_configurations(1, ctx.rng)[0]
    n = 1000 if ctx.quick else 10000
    qs = arm.random_configurations(n, ctx.rng)
    rows = []
    t = median_time_us(lambda: exo_ctrl.forward_kinematics(arm, q))
    rows.append(Row("kinematics", "forward_kinematics, one q", t, "us", ctx.ratio(t)))
    t = median_time_us(lambda: exo_ctrl.swivel_angle(arm, q))
    rows.append(Row("kinematics", "swivel_angle, one q", t, "us", ctx.ratio(t)))
    t = median_time_us(lambda: exo_ctrl.joint_centers(arm, qs), repeat=3) / n
    rows.append(Row("kinematics", f"joint_centers batch N={n}, per q", t, "us", ctx.ratio(t)))
    c = exo_ctrl.joint_centers(arm, qs)
    t = median_time_us(lambda: exo_ctrl.swivel_from_points(c.shoulder, c.elbow, c.wrist),
                       repeat=5) / n
    rows.append(Row("kinematics", f"swivel_from_points batch N={n}, per frame", t, "us",
                    ctx.ratio(t)))
    return rows
