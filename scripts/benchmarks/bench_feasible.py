"""Benchmarks of the feasible swivel intervals and clamp_swivel (exo_ctrl.ik.feasible)."""

from __future__ import annotations

import math

import exo_ctrl
from exo_ctrl.ik import feasible


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    arm = ctx.arm
    n = 20 if ctx.quick else 200
    qs = arm.random_configurations(n, ctx.rng)
    Ts = exo_ctrl.forward_kinematics(arm, qs)
    phis = exo_ctrl.swivel_angle(arm, qs)
    branches = [feasible.branch_of(arm, q) for q in qs]
    results = [exo_ctrl.feasible_swivel_intervals(arm, T) for T in Ts]
    # a request 1 rad away from the configuration's own swivel: often outside the arcs
    far = [float(p) + 1.0 for p in phis]
    outside = sum(not r.contains(x, b) for r, x, b in zip(results, far, branches, strict=True))
    arcs = sum(len(a) for r in results for a in r.intervals.values())
    repeat = 3 if ctx.quick else 5

    def per_pose(fn) -> float:
        return median_time_us(lambda: [fn(i) for i in range(n)], repeat=repeat) / n

    rows = []
    t = per_pose(lambda i: exo_ctrl.feasible_swivel_intervals(arm, Ts[i]))
    rows.append(Row("feasible", "feasible_swivel_intervals, one pose", t, "us", ctx.ratio(t),
                    "< 1000 us", f"{arcs / n:.1f} arcs per pose"))
    t = per_pose(lambda i: exo_ctrl.clamp_swivel(arm, Ts[i], float(phis[i]),
                                                 branch=branches[i]))
    rows.append(Row("feasible", "clamp_swivel, swivel already feasible", t, "us", ctx.ratio(t),
                    "", "early exit: one branch evaluation"))
    t = per_pose(lambda i: exo_ctrl.clamp_swivel(arm, Ts[i], far[i], branch=branches[i]))
    rows.append(Row("feasible", "clamp_swivel, swivel + 1 rad", t, "us", ctx.ratio(t), "",
                    f"{outside}/{n} requests outside the arcs"))
    t = per_pose(lambda i: exo_ctrl.clamp_swivel(arm, Ts[i], far[i], q_ref=qs[i]))
    rows.append(Row("feasible", "clamp_swivel with q_ref, swivel + 1 rad", t, "us",
                    ctx.ratio(t), "", "branch from branch_of(q_ref)"))
    t = per_pose(lambda i: results[i].clamp(far[i], branches[i]))
    rows.append(Row("feasible", "SwivelIntervals.clamp (precomputed arcs)", t, "us",
                    ctx.ratio(t), "", "per-cycle fast path"))
    t = per_pose(lambda i: feasible.clamp_to_arcs(results[i].intervals[branches[i]],
                                                  far[i] % (2 * math.pi) - math.pi))
    rows.append(Row("feasible", "clamp_to_arcs (one branch's arcs)", t, "us", ctx.ratio(t)))
    return rows
