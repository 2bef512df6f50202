"""Benchmarks of the controller: one SwivelController.step, dynamics.

Goals: step median <= 40 x FK, p99 <= 3 x median.
"""

from __future__ import annotations

import math
import time

import numpy as np

import exo_ctrl
from exo_ctrl import dynamics as dy
from exo_ctrl.control import FixedSwivel, ReferenceSwivel, SwivelController


def _step_times(ctl: SwivelController, q: np.ndarray, v: np.ndarray, n: int,
                clock=time.perf_counter) -> np.ndarray:
    """Per-call times [us] of n consecutive steps at one state (a 1 kHz loop's view).

    ``clock``: wall time (perf_counter), or the thread's CPU time (thread_time), which
    leaves out the time the shared machine's scheduler gives to other processes: the
    spikes of the code itself, which a loop on a dedicated core would see.
    """
    out = np.empty(n)
    t = 0.0
    for k in range(n):
        t += 1e-3
        t0 = clock()
        ctl.step(q, v, t)
        out[k] = clock() - t0
    return out * 1e6


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    arm = ctx.arm
    rng = ctx.rng
    mid = arm.neutral()
    q = mid + 0.5 * (arm.random_configurations(1, rng)[0] - mid)
    q[3] = max(q[3], 1.0)
    v = 0.05 * rng.normal(size=7)
    phi = float(exo_ctrl.swivel_angle(arm, q))
    n = 2000 if ctx.quick else 10000
    rows = []
    p_target = arm.p_world_shoulder + np.array([-0.065, 0.18, 0.18])
    cases = [
        ("step: null-space law, phi_ref source, feasible clamp (default)",
         SwivelController(arm, ReferenceSwivel.for_arm(arm, p_target)), "<= 40 x FK median"),
        ("step: null-space law, fixed swivel, no clamp",
         SwivelController(arm, FixedSwivel(phi - 0.2), clamp=None), ""),
    ]
    for name, ctl, goal in cases:
        ts = _step_times(ctl, q, v, n)
        med = float(np.median(ts))
        p99 = float(np.percentile(ts, 99))
        rows.append(Row("control", name, med, "us", ctx.ratio(med), goal,
                        f"p90 {np.percentile(ts, 90):.0f} us, p99 {p99:.0f} us"))
        rows.append(Row("control", "  p99 / median of the same steps (wall)", p99 / med, "ratio",
                        None, "", "includes the shared host's scheduling"))
        cpu = _step_times(ctl, q, v, n, time.thread_time)
        cmed, c99 = float(np.median(cpu)), float(np.percentile(cpu, 99))
        rows.append(Row("control", "  p99 / median, thread CPU time", c99 / cmed, "ratio", None,
                        "<= 3" if goal else "", f"median {cmed:.1f} us, p99 {c99:.1f} us"))
    from exo_ctrl.control import FeasibleSwivelClamp

    clamp = FeasibleSwivelClamp()
    T = exo_ctrl.forward_kinematics(arm, q)
    t = median_time_us(lambda: clamp(arm, T, phi + 0.3, q))
    rows.append(Row("control", "  of which FeasibleSwivelClamp (exact arcs every call)", t, "us",
                    ctx.ratio(t), "", "one compiled kernel: arcs, branch of q, clamp"))
    ct = np.empty(n)
    for k in range(n):
        t0 = time.thread_time()
        clamp(arm, T, phi + 0.3, q)
        ct[k] = time.thread_time() - t0
    rows.append(Row("control", "  FeasibleSwivelClamp p99 / median, thread CPU time",
                    float(np.percentile(ct, 99) / np.median(ct)), "ratio", None, "",
                    f"median {np.median(ct) * 1e6:.1f} us, "
                    f"p99 {np.percentile(ct, 99) * 1e6:.1f} us"))
    # the closed-form IK in the loop (status.q_desired, the joint-PD law)
    n_ik = 200 if ctx.quick else 1000
    ctl = SwivelController(arm, FixedSwivel(phi - 0.2), clamp=None, ik="auto")
    if ctl.ik is not None:
        ts = _step_times(ctl, q, v, n_ik)
        med = float(np.median(ts))
        rows.append(Row("control", "step: null-space law + closed-form IK each step", med, "us",
                        ctx.ratio(med), "", "exo_ctrl.ik.solve_ik dominates"))
        ctl = SwivelController(arm, FixedSwivel(phi - 0.2), clamp=None, ik="auto",
                               law="joint_pd")
        ts = _step_times(ctl, q, v, n_ik)
        med = float(np.median(ts))
        rows.append(Row("control", "step: joint-space PD law (IK each step)", med, "us",
                        ctx.ratio(med)))
    # one fault step (held command)
    ctl = SwivelController(arm, FixedSwivel(phi), clamp=None)
    ctl.step(q, v, 0.0)
    bad = q.copy()
    bad[2] = math.nan
    t = median_time_us(lambda: ctl.step(bad, v, 1.0))
    rows.append(Row("control", "step with a NaN input (held command)", t, "us", ctx.ratio(t)))
    data = arm.create_data()
    t = median_time_us(lambda: dy.compensation_torque(arm, q, v, data=data))
    rows.append(Row("control", "compensation_torque (g + friction), validated", t, "us",
                    ctx.ratio(t)))
    t = median_time_us(lambda: dy.mass_matrix(arm, q, data=data))
    rows.append(Row("control", "mass_matrix (CRBA), validated", t, "us", ctx.ratio(t)))
    from exo_ctrl.simulation import Simulator

    sim = Simulator(arm)
    sim.reset(q)
    tau = dy.gravity_torque(arm, q)
    t = median_time_us(lambda: sim.step(tau))
    rows.append(Row("control", "Simulator.step (RK4, 1 ms, URDF friction)", t, "us",
                    ctx.ratio(t)))
    return rows
