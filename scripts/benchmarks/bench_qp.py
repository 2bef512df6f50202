"""Benchmarks of the proxsuite QP IK (exo_ctrl.ik.qp), beside pink on the same arm and targets.

Per-iteration time is the marginal cost of one iteration (Pinocchio Jacobians, the
error terms, one proxsuite QP): the time of solves from perturbed starts minus the
time of the same calls started at the exact solution (0 iterations: input checks
and one error evaluation), divided by the number of iterations. Times here are
process CPU time (the machine is shared: wall-clock time also counts waiting for a
core), and the "x FK" ratios are to one pin.forwardKinematics timed the same way.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pinocchio as pin

import exo_ctrl
from exo_ctrl.ik.qp import QPIKWorkspace, solve_ik_qp


def _targets(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int):
    q = arm.random_configurations(n, rng)
    T = exo_ctrl.forward_kinematics(arm, q)
    phi = np.asarray(exo_ctrl.swivel_angle(arm, q))
    q0 = np.clip(q + rng.uniform(-0.5, 0.5, q.shape), arm.lower, arm.upper)
    return q, T, phi, q0


_clock = time.process_time


def _fk_cpu_us(arm: exo_ctrl.Arm, q: np.ndarray) -> float:
    """CPU time of one pin.forwardKinematics [us] (best of 5 runs of 20000 calls)."""
    model, data = arm.model, arm.create_data()
    best = float("inf")
    for _ in range(5):
        t0 = _clock()
        for _ in range(20000):
            pin.forwardKinematics(model, data, q)
        best = min(best, (_clock() - t0) / 20000 * 1e6)
    return best


def _qp_rows(ctx, fk, Row, arm, q, T, phi, q0, initial_guess: str = "equality_constrained",
             ) -> list:
    ws = QPIKWorkspace(arm, initial_guess=initial_guess)
    n = len(q)
    best = None
    for _ in range(3):
        t0 = _clock()
        res = [solve_ik_qp(arm, T[k], phi[k], q0[k], workspace=ws) for k in range(n)]
        t1 = _clock()
        for k in range(n):
            solve_ik_qp(arm, T[k], phi[k], q[k], workspace=ws)
        t2 = _clock()
        its = sum(r.iterations for r in res)
        per_it = ((t1 - t0) - (t2 - t1)) / its * 1e6
        if best is None or per_it < best[0]:
            best = (per_it, (t1 - t0) / n * 1e6, (t2 - t1) / n * 1e6, res)
    per_it, per_solve, per_call, res = best
    conv = np.mean([r.converged for r in res])
    med = float(np.median([r.iterations for r in res]))
    if initial_guess != "equality_constrained":
        return [Row("qp", f"solve_ik_qp, one iteration, initial guess {initial_guess}", per_it,
                    "us", fk(per_it), note=f"{ws.qp_iterations / ws.qp_solves:.1f} "
                    f"proxsuite iterations per QP; {conv:.1%} to 1e-10")]
    rows = [
        Row("qp", "solve_ik_qp, one iteration (marginal)", per_it, "us", fk(per_it),
            goal="<= 40 us", note=f"{ws.qp_iterations / max(ws.qp_solves, 1):.2f} proxsuite "
            "iterations per QP"),
        Row("qp", "solve_ik_qp, one solve from q* + U(-0.5, 0.5) rad", per_solve, "us",
            fk(per_solve), note=f"{conv:.1%} to 1e-10, median {med:.0f} iterations"),
        Row("qp", "solve_ik_qp, call without iteration (checks + 1 eval)", per_call, "us",
            fk(per_call)),
    ]
    # proxsuite alone on a QP of the same shape (7 variables, box).
    A = np.random.default_rng(0).normal(size=(7, 7))
    H = A.T @ A + np.eye(7)
    g = A.T @ np.ones(7)
    lo, hi = -np.ones(7), np.ones(7)
    ws.solve_qp(H, g, lo, hi)
    t = float("inf")
    for _ in range(5):
        t0 = _clock()
        for _ in range(2000):
            ws.solve_qp(H, g, lo, hi)
        t = min(t, (_clock() - t0) / 2000 * 1e6)
    rows.append(Row("qp", "proxsuite dense update + solve (7 vars, box)", t, "us", fk(t)))
    return rows


def _pink_rows(ctx, fk, Row, arm, q, T, q0) -> list:
    try:
        import pink
        from pink.tasks import FrameTask
    except ImportError:
        return [Row("qp", "pink (pin-pink) per iteration", float("nan"), "us",
                    note="pin-pink not installed: pip install pin-pink")]
    logging.getLogger().setLevel(logging.ERROR)  # pink logs each limit clip as a warning
    n = len(q)
    iters = 60 if ctx.quick else 200
    dt = 1e-2
    total_t, total_it, reached, failed = 0.0, 0, 0, 0
    for k in range(n):
        # pink rejects starts on or outside the limits: start strictly inside them.
        margin = 1e-6 * (arm.upper - arm.lower)
        start = np.clip(q0[k], arm.lower + margin, arm.upper - margin)
        conf = pink.Configuration(arm.model, arm.create_data(), start)
        task = FrameTask(arm.tool_frame, position_cost=1.0, orientation_cost=1.0)
        task.set_target(pin.SE3(T[k]))
        t0 = _clock()
        done = 0
        try:
            for _ in range(iters):
                v = pink.solve_ik(conf, [task], dt, solver="proxqp", safety_break=False)
                conf.integrate_inplace(v, dt)
                done += 1
        except pink.exceptions.NoSolutionFound:
            failed += 1
        total_t += _clock() - t0
        total_it += done
        reached += bool(np.linalg.norm(task.compute_error(conf)) <= 1e-6)
    per_it = total_t / total_it * 1e6
    return [Row("qp", "pink solve_ik + integrate, one iteration", per_it, "us",
                fk(per_it), note=f"pose task only (pink has no swivel task), proxqp; "
                f"{reached}/{n} reached 1e-6 in {iters} iterations from the same starts"
                + (f", {failed} stopped by NoSolutionFound" if failed else ""))]


def run(ctx) -> list:
    from bench import Row  # provided by scripts/bench.py

    arm = ctx.arm
    fk_us = _fk_cpu_us(arm, arm.neutral())

    def fk(us: float) -> float:
        return us / fk_us

    n = 100 if ctx.quick else 400
    q, T, phi, q0 = _targets(arm, ctx.rng, n)
    rows_fk = [Row("qp", "pin.forwardKinematics, CPU time (reference of this topic)", fk_us,
                   "us", 1.0)]
    rows = rows_fk + _qp_rows(ctx, fk, Row, arm, q, T, phi, q0)
    rows += _qp_rows(ctx, fk, Row, arm, q, T, phi, q0, initial_guess="warm_start")
    m = 10 if ctx.quick else 30
    rows += _pink_rows(ctx, fk, Row, arm, q[:m], T[:m], q0[:m])
    return rows
