"""Benchmarks of the closed-form swivel IK, beside Pinocchio FK and the peer library ssik.

Figures: scalar ``solve_ik`` (all 8 branches) per call, with and without q_ref;
its compiled kernel alone; ``solve_ik_batch`` and ``solve_ik_branches_batch`` at
N = 1,000,000 (``--quick``: 20,000) per pose; the first use in a fresh process, with
the compiled code loaded from numba's cache and (not with ``--quick``) compiled cold;
ssik's Python ``Manipulator.solve`` and its native ``self_motion(T)`` plus one chart
evaluation ``chart.q(t)`` per pose
(ssik's swivel is the paper's plus pi, except within ~8 deg of vertical shoulder-wrist
axes where its reference switches to world x). Both libraries' accuracy is measured
on the same poses through Pinocchio FK and exo_ctrl's swivel angle.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import exo_ctrl
from exo_ctrl.ik import _kernel
from exo_ctrl.ik.closed_form import ik_constants

GOAL_SCALAR_FK = 8.0  # solve_ik, one pose, all branches [x FK]
GOAL_BATCH_FK = 0.3  # solve_ik_batch per pose at N = 1e6 [x FK]
GOAL_FIRST_S = 3.0  # a fresh process: import exo_ctrl and solve one IK (cache warm) [s]
_FIRST_USE = ("import time; t0 = time.perf_counter(); import numpy as np; import exo_ctrl; "
              "arm = exo_ctrl.load_arm(); q = np.radians([20, 30, 10, 70, 100, 10, 0]); "
              "exo_ctrl.solve_ik(arm, exo_ctrl.forward_kinematics(arm, q), 0.1); "
              "print(time.perf_counter() - t0)")


def first_use_s(cache_dir: str | None = None) -> float:
    """Wall time [s] of a fresh process that imports exo_ctrl and solves one IK.

    Args:
        cache_dir: NUMBA_CACHE_DIR for the process (an empty folder: a cold compile);
            None: numba's default cache (warm after any earlier run).
    """
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _FIRST_USE], env=env, capture_output=True,
                         text=True, check=True, cwd=root)
    return float(out.stdout.strip().splitlines()[-1])
PICO = 1e12  # accuracy rows in pm / prad, so that the table's 3 decimals show them


def _wrap(x: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(x)))


def _accuracy(arm: exo_ctrl.Arm, Q: np.ndarray, T: np.ndarray, phi: np.ndarray
              ) -> tuple[float, float, float]:
    """Max position [m], rotation [rad] and swivel [rad] error of rows Q against (T, phi)."""
    ok = np.all(np.isfinite(Q), axis=1)
    Q, T, phi = Q[ok], T[ok], phi[ok]
    Tq = exo_ctrl.forward_kinematics(arm, Q)
    dp = np.linalg.norm(Tq[:, :3, 3] - T[:, :3, 3], axis=1).max()
    dr = (np.linalg.norm(Tq[:, :3, :3] - T[:, :3, :3], axis=(1, 2)) / np.sqrt(2.0)).max()
    dphi = np.abs(_wrap(exo_ctrl.swivel_angle(arm, Q) - phi)).max()
    return float(dp), float(dr), float(dphi)


def _cpu_us(fn, number: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` CPU time per call [us] (process time: steadier on a shared host)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(number):
            fn()
        best = min(best, time.process_time() - t0)
    return best / number * 1e6


def _median_over_poses(fn, poses, median_time_us, budget_s: float = 0.05) -> float:
    return float(np.median([median_time_us(lambda p=p: fn(*p), repeat=5, budget_s=budget_s)
                            for p in poses]))


def run(ctx) -> list:
    """Rows of the IK benchmark (see the module docstring)."""
    from bench import Row, median_time_us  # provided by scripts/bench.py

    arm = ctx.arm
    rng = ctx.rng
    rows: list = []
    n_poses = 20 if ctx.quick else 200
    q = arm.random_configurations(n_poses, rng)
    T = exo_ctrl.forward_kinematics(arm, q)
    phi = np.asarray(exo_ctrl.swivel_angle(arm, q))
    timed = [(T[i], float(phi[i])) for i in range(min(n_poses, 5 if ctx.quick else 20))]

    # --- exo_ctrl scalar -------------------------------------------------------
    t_scalar = _median_over_poses(lambda Ti, p: exo_ctrl.solve_ik(arm, Ti, p), timed,
                                  median_time_us)
    t_arrays = _median_over_poses(
        lambda Ti, p: exo_ctrl.solve_ik(arm, Ti, p).all_solutions, timed, median_time_us)
    t_ref = _median_over_poses(
        lambda Ti, p: exo_ctrl.solve_ik(arm, Ti, p, q_ref=q[0]), timed, median_time_us)
    rec = ik_constants(arm).record
    buf = np.empty(_kernel.OUT_SIZE)
    z7 = np.zeros(7)
    core = [(rec, np.ascontiguousarray(Ti), p, z7, 2, buf) for Ti, p in timed]
    t_core = _median_over_poses(_kernel.solve_one, core, median_time_us)

    # the same figures in CPU time, beside a CPU-time FK measured now (robust to host load)
    import pinocchio as pin

    data = arm.create_data()
    fk_cpu = _cpu_us(lambda: pin.forwardKinematics(arm.model, data, q[0]), 20_000)
    T0, p0 = timed[0]
    cpu_scalar = _cpu_us(lambda: exo_ctrl.solve_ik(arm, T0, p0), 500 if ctx.quick else 3000)

    # --- exo_ctrl batch --------------------------------------------------------
    n_batch = 20_000 if ctx.quick else 1_000_000
    qb = arm.random_configurations(n_batch, rng)
    Tb = exo_ctrl.forward_kinematics(arm, qb)
    phib = np.asarray(exo_ctrl.swivel_angle(arm, qb))
    exo_ctrl.solve_ik_batch(arm, Tb[:10], phib[:10])

    def best_of(fn, reps: int = 3) -> float:
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    t_batch = best_of(lambda: exo_ctrl.solve_ik_batch(arm, Tb, phib))
    t0 = time.process_time()
    exo_ctrl.solve_ik_batch(arm, Tb, phib)
    cpu_batch = (time.process_time() - t0) / n_batch * 1e6
    t_batch_ref = best_of(lambda: exo_ctrl.solve_ik_batch(arm, Tb, phib, q_ref=qb))
    t_branches = best_of(lambda: exo_ctrl.solve_ik_branches_batch(arm, Tb, phib))
    t_validate = best_of(lambda: exo_ctrl._validate.poses(Tb))

    # --- accuracy of exo_ctrl on the n_poses poses -----------------------------
    Q, valid = exo_ctrl.solve_ik_branches_batch(arm, T, phi)
    exo_acc = _accuracy(arm, Q.reshape(-1, 7), np.repeat(T, 8, axis=0), np.repeat(phi, 8))
    exo_found = float(np.mean(np.abs(_wrap(Q - q[:, None])).max(axis=2).min(axis=1) < 1e-9))

    # --- ssik -------------------------------------------------------------------
    ss = _ssik_figures(arm, T, phi, q, timed, median_time_us, ctx.quick)

    def vs(t_us: float) -> str:
        parts = []
        if ss.get("solve_us"):
            parts.append(f"{ss['solve_us'] / t_us:,.0f}x faster than ssik solve")
        if ss.get("chart_us"):
            parts.append(f"{ss['chart_us'] / t_us:.2f}x ssik self_motion+q")
        return "; ".join(parts)

    rows.append(Row("ik", "solve_ik, one pose, all 8 branches", t_scalar, "us",
                    ctx.ratio(t_scalar), f"<= {GOAL_SCALAR_FK:.0f} x FK", vs(t_scalar)))
    rows.append(Row("ik", "solve_ik + reading .all_solutions (lazy array)", t_arrays, "us",
                    ctx.ratio(t_arrays), "", "the arrays of IKSolution are built on access"))
    rows.append(Row("ik", "solve_ik with q_ref", t_ref, "us", ctx.ratio(t_ref), "", vs(t_ref)))
    rows.append(Row("ik", "  of which the compiled kernel (_kernel.solve_one)", t_core, "us",
                    ctx.ratio(t_core), "", "rest: input checks, the call, IKSolution"))
    rows.append(Row("ik", "pin.forwardKinematics, CPU time (reference below)", fk_cpu, "us",
                    ctx.ratio(fk_cpu), "", "process time, best of 5"))
    rows.append(Row("ik", "solve_ik, CPU time", cpu_scalar, "us", ctx.ratio(cpu_scalar),
                    f"<= {GOAL_SCALAR_FK:.0f} x FK", f"{cpu_scalar / fk_cpu:.1f} x FK(cpu)"))
    rows.append(Row("ik", f"solve_ik_batch N={n_batch}, CPU time per pose", cpu_batch, "us",
                    ctx.ratio(cpu_batch), "", f"{cpu_batch / fk_cpu:.2f} x FK(cpu), all cores"))
    for name, t in ((f"solve_ik_batch N={n_batch}, per pose", t_batch),
                    (f"solve_ik_batch N={n_batch}, q_ref (N,7), per pose", t_batch_ref),
                    (f"solve_ik_branches_batch N={n_batch}, per pose", t_branches)):
        per = t / n_batch * 1e6
        rows.append(Row("ik", name, per, "us", ctx.ratio(per),
                        f"<= {GOAL_BATCH_FK} x FK" if "solve_ik_batch" in name else "",
                        f"{n_batch / t:,.0f} poses/s; " + vs(per)))
    rows.append(Row("ik", f"  beside: _validate.poses N={n_batch}", t_validate / n_batch * 1e6,
                    "us", ctx.ratio(t_validate / n_batch * 1e6), "", "per pose (not called)"))
    warm = first_use_s()
    rows.append(Row("ik", "fresh process: import exo_ctrl + first solve_ik, cache warm",
                    warm * 1e6, "us", None, f"<= {GOAL_FIRST_S:.0f} s", f"{warm:.2f} s"))
    if not ctx.quick:
        with tempfile.TemporaryDirectory() as tmp:
            cold = first_use_s(tmp)
        rows.append(Row("ik", "fresh process: the same, compiled cold (empty cache)",
                        cold * 1e6, "us", None, "", f"{cold:.1f} s: the IK kernels only"))
    rows.append(Row("ik", f"exo_ctrl accuracy, {n_poses} poses x 8 branches: position",
                    exo_acc[0] * PICO, "pm", None, "<= 100 pm", f"q among branches: "
                    f"{exo_found:.1%}; max {exo_acc[0]:.2g} m"))
    rows.append(Row("ik", "exo_ctrl accuracy: rotation", exo_acc[1] * PICO, "prad", None,
                    "<= 100 prad", f"max {exo_acc[1]:.2g} rad"))
    rows.append(Row("ik", "exo_ctrl accuracy: swivel", exo_acc[2] * PICO, "prad", None,
                    "<= 100 prad", f"max {exo_acc[2]:.2g} rad"))
    if ss.get("error"):
        rows.append(Row("ik", "ssik", float("nan"), "-", None, "", ss["error"]))
        return rows
    rows.append(Row("ik", "ssik Manipulator.solve (Python), one pose", ss["solve_us"], "us",
                    ctx.ratio(ss["solve_us"]), "", f"{ss['solve_count']:.1f} solutions/pose"))
    rows.append(Row("ik", "ssik native self_motion(T) + one chart.q(t)", ss["chart_us"], "us",
                    ctx.ratio(ss["chart_us"]), "", f"self_motion alone {ss['sm_us']:.1f} us"))
    rows.append(Row("ik", "ssik self_motion + charts[k].q(t) (public, all charts)",
                    ss["charts_us"], "us", ctx.ratio(ss["charts_us"]), "",
                    "enumerating .charts computes every domain"))
    rows.append(Row("ik", f"ssik accuracy, {n_poses} poses x 8 charts at its psi: position",
                    ss["acc"][0] * PICO, "pm", None, "", f"q among charts: {ss['found']:.1%}; "
                    f"max {ss['acc'][0]:.2g} m"))
    rows.append(Row("ik", "ssik accuracy: rotation", ss["acc"][1] * PICO, "prad", None, "",
                    f"max {ss['acc'][1]:.2g} rad"))
    rows.append(Row("ik", "ssik accuracy: swivel", ss["acc"][2] * PICO,
                    "prad", None, "", f"max {ss['acc'][2]:.2g} rad; psi = phi + pi on "
                    f"{ss['plus_pi']:.1%} of the poses (elsewhere ssik's reference is x)"))
    rows.append(Row("ik", "ssik solve accuracy: position", ss["solve_acc"][0] * PICO, "pm",
                    None, "", f"rotation {ss['solve_acc'][1]:.2g} rad"))
    return rows


def _ssik_swivel(arm: exo_ctrl.Arm, q: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, float]:
    """ssik's swivel psi of the elbow that exo_ctrl places at phi, and the share of poses
    where psi = phi + pi.

    ssik (solvers/seven_r/srs.py, ``_swivel_basis``) measures psi from the world z axis
    projected normal to the shoulder-wrist axis n, switching to world x when
    |n_z| >= 0.99; with down = -z this is the paper's phi + pi away from that cone.
    """
    c = exo_ctrl.joint_centers(arm, q)
    circle = exo_ctrl.swivel.elbow_circle(c.shoulder, c.wrist, arm.upper_arm_length,
                                   arm.forearm_length, arm.down)
    n = circle.n
    e = np.cos(phi)[:, None] * circle.u + np.sin(phi)[:, None] * circle.v
    ref = np.where((np.abs(n[:, 2]) < 0.99)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    p1 = ref - np.einsum("ni,ni->n", ref, n)[:, None] * n
    p1 /= np.linalg.norm(p1, axis=1)[:, None]
    p2 = np.cross(n, p1)
    psi = np.arctan2(np.einsum("ni,ni->n", e, p2), np.einsum("ni,ni->n", e, p1))
    plus_pi = float(np.mean(np.abs(_wrap(psi - phi - np.pi)) < 1e-9))
    return psi, plus_pi


def _ssik_figures(arm, T, phi, q, timed, median_time_us, quick: bool) -> dict:
    """Timings and accuracy of ssik on the same poses; {'error': ...} if it is unavailable."""
    try:
        import ssik
    except ImportError:
        return {"error": "ssik not installed (pip install 'ssik[urdf]', a benchmark-only extra)"}
    try:
        m = ssik.Manipulator.from_urdf(arm.urdf_path, base="base_link", ee=arm.tool_frame)
    except Exception as err:  # noqa: BLE001  (a peer library's own errors)
        return {"error": f"ssik cannot load {arm.urdf_path}: {err}"}
    if np.abs(m.fk(q[0]) - T[0]).max() > 1e-9:
        return {"error": "ssik's base/tool frames differ from exo_ctrl's; not comparable"}
    out: dict = {}
    n_solve = 3 if quick else 10
    ts, counts, sol_q, sol_T = [], [], [], []
    for i in range(n_solve):
        t0 = time.perf_counter()
        sols = m.solve(T[i])
        ts.append(time.perf_counter() - t0)
        counts.append(len(sols))
        for s in sols:
            sol_q.append(s.q)
            sol_T.append(T[i])
    out["solve_us"] = float(np.median(ts) * 1e6)
    out["solve_count"] = float(np.mean(counts))
    sq = np.array(sol_q)
    if len(sq):
        Tq = exo_ctrl.forward_kinematics(arm, sq)
        sT = np.array(sol_T)
        out["solve_acc"] = (float(np.linalg.norm(Tq[:, :3, 3] - sT[:, :3, 3], axis=1).max()),
                            float((np.linalg.norm(Tq[:, :3, :3] - sT[:, :3, :3], axis=(1, 2))
                                   / np.sqrt(2.0)).max()))
    else:
        out["solve_acc"] = (float("nan"), float("nan"))
    # native self-motion + one chart evaluation at psi = phi + pi
    sm0 = m.self_motion(timed[0][0])
    k = 0
    out["chart_us"] = float(np.median([median_time_us(
        lambda Ti=Ti, p=p: m.self_motion(Ti)._chart(k).q(p + np.pi), repeat=5, budget_s=0.05)
        for Ti, p in timed]))
    out["sm_us"] = float(np.median([median_time_us(lambda Ti=Ti: m.self_motion(Ti), repeat=5,
                                                   budget_s=0.05) for Ti, _ in timed]))
    out["charts_us"] = float(np.median([median_time_us(
        lambda Ti=Ti, p=p: m.self_motion(Ti).charts[0].q(p + np.pi), repeat=3, budget_s=0.05)
        for Ti, p in timed[:5]]))
    del sm0
    # accuracy: every chart at every pose, at ssik's swivel of the same elbow position
    psi, n_plus_pi = _ssik_swivel(arm, q, phi)
    out["plus_pi"] = n_plus_pi
    rows_q, rows_T, rows_phi, found = [], [], [], []
    for i in range(len(T)):
        sm = m.self_motion(T[i])
        qs = np.array([ch.q(psi[i]) for ch in sm.charts])
        rows_q.append(qs)
        rows_T.append(np.repeat(T[i][None], len(qs), axis=0))
        rows_phi.append(np.full(len(qs), phi[i]))
        ok = np.all(np.isfinite(qs), axis=1)
        found.append(bool(ok.any() and np.abs(_wrap(qs[ok] - q[i])).max(axis=1).min() < 1e-9))
    out["acc"] = _accuracy(arm, np.concatenate(rows_q), np.concatenate(rows_T),
                           np.concatenate(rows_phi))
    out["found"] = float(np.mean(found))
    return out
