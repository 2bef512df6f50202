"""Benchmarks of the feasible swivel intervals and clamp_swivel (exo_ctrl.ik.feasible)."""

from __future__ import annotations

import math
import time

import numpy as np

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
                    "<= 30 x FK", f"{arcs / n:.1f} arcs per pose"))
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
    nb = 500 if ctx.quick else 5000
    qb = arm.random_configurations(nb, ctx.rng)
    Tb = exo_ctrl.forward_kinematics(arm, qb)
    pb = exo_ctrl.swivel_angle(arm, qb)
    t = median_time_us(lambda: feasible.clamp_swivel_batch(arm, Tb, pb, q_ref=qb),
                       repeat=3) / nb
    rows.append(Row("feasible", f"clamp_swivel_batch N={nb}, feasible, per row", t,
                    "us", ctx.ratio(t), "", "one parallel IK call"))
    pf = pb + ctx.rng.normal(0.0, 0.5, nb)
    _x, st = feasible.clamp_swivel_batch(arm, Tb, pf, q_ref=qb)
    inside = [r for r in range(nb) if _x[r] == pf[r]]
    t = median_time_us(lambda: feasible.clamp_swivel_batch(arm, Tb, pf, q_ref=qb),
                       repeat=3) / nb
    rows.append(Row("feasible", f"clamp_swivel_batch N={nb}, swivel+N(0,0.5), per row",
                    t, "us", ctx.ratio(t), "",
                    f"{nb - len(inside)}/{nb} rows clamped"))
    rows += _ssik_rows(ctx, Row, Ts[: min(n, 20)], results[: min(n, 20)])
    return rows


def _pieces(arcs: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Arcs as sub-intervals of [-pi, pi] (an arc through +-pi split in two)."""
    out = []
    for a, b in arcs:
        width = b - a
        if width >= 2 * math.pi - 1e-12:
            return [(-math.pi, math.pi)]
        a = math.remainder(a, 2 * math.pi)
        b = a + width
        out += [(a, math.pi), (-math.pi, b - 2 * math.pi)] if b > math.pi else [(a, b)]
    return out


def _xor_measure(A: list[tuple[float, float]], B: list[tuple[float, float]]) -> float:
    """Length [rad] of the symmetric difference of two unions of intervals of [-pi, pi]."""
    cuts = sorted({x for p in A + B for x in p} | {-math.pi, math.pi})
    total = 0.0
    for x0, x1 in zip(cuts[:-1], cuts[1:], strict=True):
        m = 0.5 * (x0 + x1)
        if any(a <= m <= b for a, b in A) != any(a <= m <= b for a, b in B):
            total += x1 - x0
    return total


def _ssik_rows(ctx, Row, Ts, results) -> list:
    """ssik's self_motion(T) + Chart.in_limits() on every chart, on the same poses."""
    try:
        import ssik
    except ImportError:
        return [Row("feasible", "ssik", float("nan"), "-", None, "",
                    "ssik not installed (pip install 'ssik[urdf]', a benchmark-only extra)")]
    arm = ctx.arm
    try:
        m = ssik.Manipulator.from_urdf(arm.urdf_path, base="base_link", ee=arm.tool_frame)
    except Exception as err:  # noqa: BLE001  (a peer library's own errors)
        return [Row("feasible", "ssik", float("nan"), "-", None, "", f"cannot load: {err}")]
    times, worst, matched = [], 0.0, 0
    for T, r in zip(Ts, results, strict=True):
        t0 = time.perf_counter()
        sm = m.self_motion(T)
        arcs = [ch.in_limits() for ch in sm.charts]
        times.append(time.perf_counter() - t0)
        theirs: dict[str, list] = {}
        for ch, ch_arcs in zip(sm.charts, arcs, strict=True):
            # the chart's branch label, from a configuration on it (ssik psi = phi + pi)
            label = feasible.branch_of(arm, np.asarray(ch.q(0.3)))
            theirs.setdefault(label, []).extend((a + math.pi, b + math.pi) for a, b in ch_arcs)
        for label, mine in r.intervals.items():
            worst = max(worst, _xor_measure(_pieces(theirs.get(label, [])), _pieces(list(mine))))
            matched += bool(mine)
    t = float(np.median(times) * 1e6)
    return [Row("feasible", "ssik self_motion + in_limits (8 charts), one pose", t, "us",
                ctx.ratio(t), "", f"first call per pose (cached after); {len(Ts)} poses"),
            Row("feasible", "ssik vs exo_ctrl arcs: |symmetric difference|", worst * 1e9,
                "nrad", None, "", f"max over poses and branches; {matched} non-empty")]
