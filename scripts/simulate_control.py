"""Validate gravity/friction compensation and the swivel controller in Pinocchio forward dynamics.

Scenarios (issue 7), all on the UL-EXO7 simulated with ABA and RK4 at 1 kHz:

- gravity: compensation alone holds the arm still at random configurations
  (ABA acceleration, drift over the run);
- passive: zero torque, no friction, no end stops: total energy drift (validates
  integrator and model), with semi-implicit Euler beside RK4 for comparison;
- swivel: regulation from a 30 deg swivel error with the hand held in place by the
  wearer model (settling to 1 deg, final error, hand drift, saturation), the
  null-space law and, with --joint-pd, the joint-space PD law for comparison;
- tracking: a reaching motion of the hand (minimum jerk) with the estimated swivel
  phi_fin of a SwivelEstimator (Eq. 24; unfitted by default, i.e. phi_ref toward
  the default head target, Eqs 26-28, 38), against compensation only;
- faults: a campaign of injected faults (NaN/inf inputs, impossible jumps,
  non-finite and infeasible/unreachable targets) during reaching motions:
  NaN torques, limit violations, the largest torque step.

    python scripts/simulate_control.py [--quick] [--json PATH] [--plots DIR]
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402
from exo_ctrl import dynamics as dy  # noqa: E402
from exo_ctrl.control import (  # noqa: E402
    ControlFlag,
    EstimatorSwivel,
    FeasibleSwivelClamp,
    FixedSwivel,
    ReferenceSwivel,
    SwivelController,
    wrap_angle,
)
from exo_ctrl.exceptions import (  # noqa: E402
    NoFeasibleSolution,
    SolverError,
    UnreachableError,
)
from exo_ctrl.simulation import (  # noqa: E402
    FixedPose,
    MinimumJerkPose,
    Simulator,
    WearerModel,
)

DT = 1e-3
#: Head-target Pm for the reaching scenarios: the chest marker 5 cm forward, 18 cm medial
#: and 10 cm below the shoulder centre, Po = the estimator's unfitted default (y = -0.115 m,
#: z = 0.28 m in the upright chest frame facing +x).
P_SHOULDER_CHEST = np.array([0.05, 0.18, -0.10])
PO_BACK, PO_UP = -0.115, 0.28
#: Wrist-centre positions of the reaching motion relative to the shoulder [m].
P_REACH_START = np.array([0.30, -0.20, -0.20])
P_REACH_END = np.array([0.45, -0.05, 0.05])


def _progress(iterable: Any, desc: str, total: int | None = None, enabled: bool = True) -> Any:
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, desc=desc, total=total, leave=False)


# --- helpers -----------------------------------------------------------------------


def head_target(arm: exo_ctrl.Arm) -> np.ndarray:
    """Pm [m] of the reaching scenarios (Eq. 38 with the fixed, upright chest)."""
    p_chest = arm.p_world_shoulder + P_SHOULDER_CHEST
    return p_chest + np.array([PO_BACK, 0.0, PO_UP])


def pose_at_swivel(arm: exo_ctrl.Arm, p_world_wrist: np.ndarray, phi: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A configuration with the wrist centre at ``p_world_wrist``, swivel ``phi`` and the
    wrist joints at mid-range, and its hand pose: (q (7,), T_world_tool (4, 4))."""
    from exo_ctrl.ik import solve_ik

    T0 = exo_ctrl.forward_kinematics(arm, arm.neutral())
    W0 = exo_ctrl.joint_centers(arm, arm.neutral()).wrist
    offset = T0[:3, :3].T @ (T0[:3, 3] - W0)
    T = T0.copy()
    T[:3, 3] = p_world_wrist + T0[:3, :3] @ offset
    sol = solve_ik(arm, T, phi, respect_limits=False)
    mid = arm.neutral()
    best = None
    for q in sol.all_solutions:
        qq = q.copy()
        qq[4:] = mid[4:]
        if np.all(qq[:4] >= arm.lower[:4] + 0.15) and np.all(qq[:4] <= arm.upper[:4] - 0.15):
            best = qq
            break
    if best is None:
        raise UnreachableError(float(np.linalg.norm(p_world_wrist - arm.p_world_shoulder)),
                               arm.reach)
    return best, exo_ctrl.forward_kinematics(arm, best)


def reaching_motion(arm: exo_ctrl.Arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start configuration and the start and end hand poses of the reaching motion,
    each at the reference swivel phi_ref of its wrist position."""
    from exo_ctrl.estimation.reference import reference_swivel

    Pm = head_target(arm)
    out = []
    for p in (P_REACH_START, P_REACH_END):
        W = arm.p_world_shoulder + p
        phi = float(reference_swivel(arm.p_world_shoulder, W, Pm, arm.upper_arm_length,
                                     arm.forearm_length, arm.down))
        out.append(pose_at_swivel(arm, W, phi))
    (qa, Ta), (_qb, Tb) = out
    return qa, Ta, Tb


def swivel_error_deg(phi: np.ndarray, goal: np.ndarray | float) -> np.ndarray:
    """|wrap(phi - goal)| [deg]."""
    d = np.remainder(np.asarray(phi) - goal + np.pi, 2.0 * np.pi) - np.pi
    return np.degrees(np.abs(d))


def settling_time(t: np.ndarray, err_deg: np.ndarray, band_deg: float = 1.0) -> float:
    """First time after which the error stays within the band [s] (inf if never)."""
    outside = np.nonzero(err_deg > band_deg)[0]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return math.inf
    return float(t[outside[-1] + 1])


# --- scenarios ---------------------------------------------------------------------


def scenario_gravity(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int, duration: float,
                     progress: bool) -> dict[str, Any]:
    """Gravity compensation alone at random configurations, plant with URDF friction."""
    sim = Simulator(arm)
    data = arm.create_data()
    qdd, drift, hold = [], [], []
    for q0 in _progress(arm.random_configurations(n, rng), "gravity", n, progress):
        g = dy.gravity_torque(arm, q0)
        qdd.append(float(np.abs(sim.acceleration(q0, np.zeros(7), g, 0.0)).max()))
        sim.reset(q0)
        res = sim.run(lambda q, v, t: dy.compensation_torque(arm, q, v, data=data), duration)
        drift.append(float(np.abs(res.q - q0).max()))
    # the full controller asked to hold its own swivel also holds the arm
    for q0 in _bent_configurations(arm, rng, max(1, n // 4)):
        ctl = SwivelController(arm, FixedSwivel(float(exo_ctrl.swivel_angle(arm, q0))))
        sim.reset(q0)
        res = sim.run(ctl.step, duration)
        hold.append(float(np.abs(res.q - q0).max()))
    return {"configs": n, "duration_s": duration, "max_qdd": max(qdd),
            "max_drift_rad": max(drift), "controller_hold_drift_rad": max(hold)}


def scenario_passive(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int, duration: float,
                     progress: bool) -> dict[str, Any]:
    """Zero torque, no friction: energy drift of RK4 (and semi-implicit Euler)."""
    out: dict[str, Any] = {"configs": n, "duration_s": duration}
    qs = arm.random_configurations(n, rng)
    for name in ("rk4", "semi_implicit_euler"):
        sim = Simulator(arm, friction=None, integrator=name, end_stops=None)
        rel, rel_e0, diverged = [], [], 0
        for q0 in _progress(qs, f"passive {name}", n, progress):
            sim.reset(q0)
            try:
                res = sim.run(lambda q, v, t: np.zeros(7), duration)
            except SolverError:
                diverged += 1
                continue
            kin, pot = dy.mechanical_energy(arm, res.q, res.v)
            e = kin + pot
            rel.append(float(np.abs(e - e[0]).max() / kin.max()))
            rel_e0.append(float(np.abs(e - e[0]).max() / abs(e[0])))
        key = "" if name == "rk4" else "euler_"
        out[f"{key}energy_drift_rel"] = max(rel) if rel else math.inf
        out[f"{key}energy_drift_rel_to_E0"] = max(rel_e0) if rel_e0 else math.inf
        out[f"{key}diverged"] = diverged
    return out


def _bent_configurations(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """Configurations in the inner 60 % of the range with the elbow bent at least 30 deg."""
    out: list[np.ndarray] = []
    mid = arm.neutral()
    while len(out) < n:
        q = mid + 0.6 * (arm.random_configurations(1, rng)[0] - mid)
        if q[3] > math.radians(30.0):
            out.append(q)
    return np.array(out)


def _swivel_cases(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int, error_deg: float,
                  regular: bool = True) -> list[tuple[np.ndarray, float]]:
    """(q0, goal) pairs, the goal ``error_deg`` away along a self-motion path that the IK
    solves within the joint limits (clear of the soft-stop margins) on the branch of q0.

    ``regular``: also require the self-motion to be fast enough along the path that the
    controller's rate cap (joint velocity limits over |dq/dphi|) stays above the swivel
    rate limit, i.e. no pose near a shoulder or wrist singularity.
    """
    from exo_ctrl.ik import solve_ik

    cases: list[tuple[np.ndarray, float]] = []
    tries = 0
    margin = 0.1
    candidates = [arm.neutral()] if regular else []
    while len(cases) < n and tries < 200 * n:
        tries += 1
        q0 = candidates.pop() if candidates else _bent_configurations(arm, rng, 1)[0]
        phi0 = float(exo_ctrl.swivel_angle(arm, q0))
        T0 = exo_ctrl.forward_kinematics(arm, q0)
        for sign in (-1.0, 1.0):
            goal = wrap_angle(phi0 + sign * math.radians(error_deg))
            path, q_ref = [], q0
            try:
                for s in np.linspace(0.0, 1.0, 7):
                    q_ref = solve_ik(arm, T0, wrap_angle(phi0 + s * (goal - phi0)),
                                     q_ref=q_ref).q
                    path.append(q_ref)
            except (UnreachableError, NoFeasibleSolution):
                continue
            if not all(np.all(p > arm.lower + margin) and np.all(p < arm.upper - margin)
                       for p in path):
                continue
            if regular:
                caps = []
                for p in path:
                    probe = SwivelController(arm, FixedSwivel(goal), clamp=None)
                    probe.step(p, np.zeros(7), 0.0)
                    caps.append(probe.swivel_rate_cap)
                if min(caps) < probe.gains.swivel_rate_limit:
                    continue
            cases.append((q0, goal))
            break
    return cases


def _run_swivel_case(arm: exo_ctrl.Arm, q0: np.ndarray, goal: float, duration: float,
                     law: str) -> dict[str, Any]:
    T0 = exo_ctrl.forward_kinematics(arm, q0)
    sim = Simulator(arm, wearer=WearerModel(FixedPose(T0)))
    sim.reset(q0)
    kw: dict[str, Any] = {"law": law}
    if law == "joint_pd":
        kw["ik"] = "auto"
    ctl = SwivelController(arm, FixedSwivel(goal), **kw)
    res = sim.run(ctl.step, duration)
    phi = np.asarray(exo_ctrl.swivel_angle(arm, res.q))
    err = swivel_error_deg(phi, goal)
    flags = np.array([int(st.flags) for st in res.statuses])
    return {
        "t": res.t, "phi": phi, "goal": goal,
        "settling_time_s": settling_time(res.t, err),
        "final_error_deg": float(err[-1]),
        "hand_drift_m": float(np.linalg.norm(res.p_world_hand - T0[:3, 3], axis=1).max()),
        "saturated_steps": int(np.count_nonzero(flags & int(ControlFlag.SATURATED))),
        "soft_stop_steps": int(np.count_nonzero(flags & int(ControlFlag.SOFT_STOP))),
        "clamped_at_end": bool(flags[-1] & int(ControlFlag.CLAMPED)),
        "fault_steps": int(np.count_nonzero(flags & int(exo_ctrl.control.FAULTS))),
        "max_torque_ratio": float((np.abs(res.tau) / arm.effort_limit).max()),
    }


def scenario_swivel(arm: exo_ctrl.Arm, rng: np.random.Generator, n: int, duration: float,
                    error_deg: float, joint_pd: int, irregular: int, progress: bool
                    ) -> tuple[dict, list]:
    """Swivel regulation from ``error_deg`` with the hand held; worst case over the cases
    (regular poses), plus ``irregular`` cases drawn without the regularity condition."""
    cases = _swivel_cases(arm, rng, n, error_deg)
    runs = [_run_swivel_case(arm, q0, goal, duration, "null_space")
            for q0, goal in _progress(cases, "swivel", len(cases), progress)]
    out: dict[str, Any] = {
        "cases": len(runs), "error_deg": error_deg, "duration_s": duration,
        "settling_time_s": max(r["settling_time_s"] for r in runs),
        "final_error_deg": max(r["final_error_deg"] for r in runs),
        "hand_drift_m": max(r["hand_drift_m"] for r in runs),
        "saturated_steps": sum(r["saturated_steps"] for r in runs),
        "soft_stop_steps": sum(r["soft_stop_steps"] for r in runs),
        "fault_steps": sum(r["fault_steps"] for r in runs),
        "max_torque_ratio": max(r["max_torque_ratio"] for r in runs),
    }
    if irregular > 0:
        hard = _swivel_cases(arm, rng, irregular, error_deg, regular=False)
        hard_runs = [_run_swivel_case(arm, q0, goal, duration, "null_space")
                     for q0, goal in _progress(hard, "swivel (any pose)", len(hard), progress)]
        out["any_pose"] = {
            "cases": len(hard_runs),
            "settling_time_s": max(r["settling_time_s"] for r in hard_runs),
            "final_error_deg": max(r["final_error_deg"] for r in hard_runs),
            "hand_drift_m": max(r["hand_drift_m"] for r in hard_runs),
            "saturated_steps": sum(r["saturated_steps"] for r in hard_runs),
            "fault_steps": sum(r["fault_steps"] for r in hard_runs),
            "settled_within_0_5_s": sum(r["settling_time_s"] <= 0.5 for r in hard_runs),
            "clamped_cases": sum(r["clamped_at_end"] for r in hard_runs),
        }
    if joint_pd > 0:
        pd_runs = [_run_swivel_case(arm, q0, goal, duration, "joint_pd")
                   for q0, goal in _progress(cases[:joint_pd], "swivel joint_pd",
                                             min(joint_pd, len(cases)), progress)]
        out["joint_pd"] = {
            "cases": len(pd_runs),
            "settling_time_s": max(r["settling_time_s"] for r in pd_runs),
            "final_error_deg": max(r["final_error_deg"] for r in pd_runs),
            "hand_drift_m": max(r["hand_drift_m"] for r in pd_runs),
            "saturated_steps": sum(r["saturated_steps"] for r in pd_runs),
        }
        out["null_space_same_cases_hand_drift_m"] = max(
            r["hand_drift_m"] for r in runs[:len(pd_runs)])
    return out, runs


def _interaction(res: Any) -> tuple[float, float]:
    """Mean wearer force [N] and interaction energy sum |f . v_hand| dt [J]."""
    f = res.wrench[:, :3]
    vh = np.gradient(res.p_world_hand, res.t, axis=0)
    power = np.abs(np.einsum("ij,ij->i", f, vh))
    energy = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(res.t)))
    return float(np.linalg.norm(f, axis=1).mean()), energy


def default_estimator(arm: exo_ctrl.Arm) -> Any:
    """The unfitted swivel estimator (Eq. 24 with delta_phi = 0, default Po) for ``arm``."""
    from exo_ctrl.estimation.estimator import SwivelEstimator
    from exo_ctrl.estimation.reference import HeadTarget

    return SwivelEstimator(HeadTarget(PO_BACK, PO_UP), None, arm.upper_arm_length,
                           arm.forearm_length, tuple(arm.down.tolist()), arm.side)


def scenario_tracking(arm: exo_ctrl.Arm, duration: float, estimator: Any = None
                      ) -> tuple[dict, dict]:
    """A reaching motion with the estimated swivel (EstimatorSwivel) vs compensation only.

    The error is |measured swivel - the estimator's phi_fin at the measured state|.
    """
    qa, Ta, Tb = reaching_motion(arm)
    traj = MinimumJerkPose(Ta, Tb, t_start=0.2, duration=duration)
    total = duration + 0.6
    est = default_estimator(arm) if estimator is None else estimator
    p_chest = tuple((arm.p_world_shoulder + P_SHOULDER_CHEST).tolist())
    source = EstimatorSwivel(est, p_chest)
    out: dict[str, Any] = {"duration_s": duration,
                           "estimator": "default (phi_ref, unfitted Po)" if estimator is None
                           else "fitted (--estimator)"}
    curves: dict[str, Any] = {}
    data = arm.create_data()
    for name, make in (("swivel", lambda: SwivelController(arm, source).step),
                       ("compensation_only",
                        lambda: (lambda q, v, t: dy.compensation_torque(arm, q, v, data=data)))):
        sim = Simulator(arm, wearer=WearerModel(traj))
        sim.reset(qa)
        res = sim.run(make(), total)
        c = exo_ctrl.joint_centers(arm, res.q)
        phi = np.asarray(exo_ctrl.swivel_angle(arm, res.q))
        phi_est = np.array([est.predict_one(tuple(ps), tuple(pw), p_chest, *qk[4:7])
                            for ps, pw, qk in zip(c.shoulder, c.wrist, res.q, strict=True)])
        err = swivel_error_deg(phi, phi_est)
        hand_err = np.array([np.linalg.norm(res.p_world_hand[k] - traj(res.t[k])[0][:3, 3])
                             for k in range(len(res.t))])
        force, energy = _interaction(res)
        rec = {"swivel_rms_deg": float(np.sqrt(np.mean(err ** 2))),
               "swivel_max_deg": float(err.max()),
               "hand_error_max_m": float(hand_err.max()),
               "interaction_force_mean_N": force, "interaction_energy_J": energy}
        if name == "swivel":
            flags = np.array([int(st.flags) for st in res.statuses])
            rec["fault_steps"] = int(np.count_nonzero(flags & int(exo_ctrl.control.FAULTS)))
            rec["saturated_steps"] = int(np.count_nonzero(flags & int(ControlFlag.SATURATED)))
            rec["clamped_steps"] = int(np.count_nonzero(flags & int(ControlFlag.CLAMPED)))
            out.update(rec)
        else:
            out["compensation_only"] = rec
        curves[name] = {"t": res.t, "phi": phi, "phi_ref": phi_est}
    return out, curves


FAULT_KINDS = ("nonfinite", "jump", "target_nan", "target_infeasible")


class _FaultySource:
    """The phi_ref source, returning NaN while ``nan`` is set (an injected target fault)."""

    def __init__(self, source: Callable) -> None:
        self.source = source
        self.nan = False

    def __call__(self, ctx: Any) -> float:
        return math.nan if self.nan else self.source(ctx)


class _FaultyClamp:
    """The feasible-arc clamp, raising while ``fail`` is set (an injected infeasible target)."""

    def __init__(self, clamp: FeasibleSwivelClamp, arm: exo_ctrl.Arm) -> None:
        self.clamp = clamp
        self.fail = False
        self.toggle = False
        self.arm = arm

    def __call__(self, arm: Any, T: np.ndarray, phi: float, q: np.ndarray) -> float:
        if self.fail:
            self.toggle = not self.toggle
            if self.toggle:
                raise UnreachableError(arm.reach[1] + 0.1, arm.reach)
            raise NoFeasibleSolution({"injected": []}, "injected: no feasible swivel")
        return self.clamp(arm, T, phi, q)


def _fault_schedule(rng: np.random.Generator, per_kind: int) -> list[str | None]:
    """Per cycle the injected fault kind or None: bursts of 1-5 cycles, gaps of 5-30."""
    counts = dict.fromkeys(FAULT_KINDS, 0)
    sched: list[str | None] = [None] * 200  # settle first
    while min(counts.values()) < per_kind:
        kind = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        if counts[kind] >= per_kind:
            kind = min(counts, key=counts.get)
        burst = int(rng.integers(1, 6))
        sched += [kind] * burst
        counts[kind] += burst
        sched += [None] * int(rng.integers(5, 31))
    return sched + [None] * 100


def scenario_faults(arm: exo_ctrl.Arm, rng: np.random.Generator, per_kind: int,
                    duration: float, progress: bool) -> tuple[dict, dict]:
    """Reaching back and forth with injected faults, vs the same run without faults."""
    qa, Ta, Tb = reaching_motion(arm)
    schedule = _fault_schedule(rng, per_kind)
    n = len(schedule)
    period = 2.0 * (duration + 0.4)

    def target(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = t % period
        if s < period / 2:
            return MinimumJerkPose(Ta, Tb, 0.2, duration)(s)
        return MinimumJerkPose(Tb, Ta, 0.2, duration)(s - period / 2)

    Pm = head_target(arm)
    results: dict[str, Any] = {}
    traces: dict[str, Any] = {}
    for label, inject in (("nominal", False), ("faults", True)):
        src = _FaultySource(ReferenceSwivel.for_arm(arm, Pm))
        clamp = _FaultyClamp(FeasibleSwivelClamp(), arm)
        ctl = SwivelController(arm, src, clamp=clamp)
        sim = Simulator(arm, wearer=WearerModel(target))
        sim.reset(qa)
        taus = np.empty((n, 7))
        detected = missed = false_alarms = nan_torques = 0
        missed_kinds: dict[str, int] = {}
        alarm_flags: dict[str, int] = {}
        limit_q = limit_tau = 0
        for k in _progress(range(n), f"faults {label}", n, progress):
            kind = schedule[k] if inject else None
            q, v = sim.q.copy(), sim.v.copy()
            src.nan = kind == "target_nan"
            clamp.fail = kind == "target_infeasible"
            if kind == "nonfinite":
                j = int(rng.integers(7))
                if rng.random() < 0.5:
                    q[j] = math.nan if rng.random() < 0.5 else math.inf
                else:
                    v[j] = -math.inf if rng.random() < 0.5 else math.nan
            elif kind == "jump":
                j = int(rng.integers(7))
                q[j] += float(rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.5))
            tau, st = ctl.step(q, v, sim.t)
            if not np.all(np.isfinite(tau)):
                nan_torques += 1
                tau = np.nan_to_num(tau)
            if np.any(np.abs(tau) > arm.effort_limit + 1e-12):
                limit_tau += 1
            if kind is not None:
                detected += int(st.fault)
                missed += int(not st.fault)
                if not st.fault:
                    missed_kinds[kind] = missed_kinds.get(kind, 0) + 1
            elif st.fault:
                false_alarms += 1
                name = str(ControlFlag(int(st.flags) & int(exo_ctrl.control.FAULTS)))
                alarm_flags[name] = alarm_flags.get(name, 0) + 1
            taus[k] = tau
            sim.step(tau)
            if not bool(arm.within_limits(sim.q)):
                limit_q += 1
        steps = np.abs(np.diff(taus, axis=0))
        results[label] = {
            "cycles": n, "nan_torques": nan_torques,
            "limit_violations": limit_q + limit_tau,
            "joint_limit_violations": limit_q, "torque_limit_violations": limit_tau,
            "max_torque_step_Nm": float(steps.max()),
            "max_torque_step_rel": float((steps / arm.effort_limit).max()),
            "detected": detected, "missed": missed, "false_alarms": false_alarms,
            "missed_kinds": missed_kinds, "false_alarm_flags": alarm_flags,
        }
        traces[label] = taus
    counts = {k: sum(1 for s in schedule if s == k) for k in FAULT_KINDS}
    f = results["faults"]
    out = {"injected": sum(counts.values()), "injected_per_kind": counts,
           "nan_torques": f["nan_torques"], "limit_violations": f["limit_violations"],
           "joint_limit_violations": f["joint_limit_violations"],
           "torque_limit_violations": f["torque_limit_violations"],
           "max_torque_step_Nm": f["max_torque_step_Nm"],
           "max_torque_step_rel": f["max_torque_step_rel"],
           "detected": f["detected"], "missed": f["missed"], "false_alarms": f["false_alarms"],
           "missed_kinds": f["missed_kinds"], "false_alarm_flags": f["false_alarm_flags"],
           "nominal": results["nominal"]}
    return out, {"schedule": schedule, **traces}


# --- output ------------------------------------------------------------------------


def _fmt(x: Any) -> str:
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return f"{x:,d}"
    if isinstance(x, float):
        if math.isinf(x):
            return "inf"
        return f"{x:.3g}" if (abs(x) < 1e-2 and x != 0.0) or abs(x) >= 1e4 else f"{x:.4f}"
    return str(x)


def table(report: dict[str, Any]) -> str:
    """The result table: scenario, figure, value, goal, pass."""
    g, p, s, tr, f = (report[k] for k in ("gravity", "passive", "swivel", "tracking", "faults"))
    rows: list[tuple[str, str, Any, str, str]] = [
        ("gravity", "max |qdd| at rest under g(q) [rad/s^2]", g["max_qdd"], "< 1e-9",
         _ok(g["max_qdd"] < 1e-9)),
        ("gravity", f"max drift over {g['duration_s']:g} s [rad]", g["max_drift_rad"], "< 1e-6",
         _ok(g["max_drift_rad"] < 1e-6)),
        ("gravity", "controller holding its swivel: drift [rad]",
         g["controller_hold_drift_rad"], "< 1e-6", _ok(g["controller_hold_drift_rad"] < 1e-6)),
        ("passive", f"RK4 energy drift / peak KE over {p['duration_s']:g} s",
         p["energy_drift_rel"], "< 1e-3", _ok(p["energy_drift_rel"] < 1e-3)),
        ("passive", "RK4 energy drift / |E0|", p["energy_drift_rel_to_E0"], "< 1e-3",
         _ok(p["energy_drift_rel_to_E0"] < 1e-3)),
        ("passive", "semi-implicit Euler drift / peak KE (diverged runs)",
         f"{_fmt(p['euler_energy_drift_rel'])} ({p['euler_diverged']})", "(comparison)", ""),
        ("swivel", f"settling to 1 deg from {s['error_deg']:g} deg, worst of {s['cases']} "
         "regular poses [s]",
         s["settling_time_s"], "<= 0.5", _ok(s["settling_time_s"] <= 0.5)),
        ("swivel", "final error [deg]", s["final_error_deg"], "< 1",
         _ok(s["final_error_deg"] < 1.0)),
        ("swivel", "hand drift, hand held [m]", s["hand_drift_m"], "< 0.005",
         _ok(s["hand_drift_m"] < 5e-3)),
        ("swivel", "saturated steps", s["saturated_steps"], "0", _ok(s["saturated_steps"] == 0)),
        ("swivel", "largest |tau| / effort limit", s["max_torque_ratio"], "< 1", ""),
    ]
    if "any_pose" in s:
        ap = s["any_pose"]
        rows += [
            ("swivel", f"any pose ({ap['cases']}, near-singular too): settled by 0.5 s",
             f"{ap['settled_within_0_5_s']} of {ap['cases']}", "(info)", ""),
            ("swivel", "any pose: worst settling [s] / hand drift [m]",
             f"{_fmt(ap['settling_time_s'])} / {_fmt(ap['hand_drift_m'])}", "(info)", ""),
            ("swivel", "any pose: goal clamped (across a branch merge or limit)",
             ap["clamped_cases"], "(info)", ""),
            ("swivel", "any pose: saturated / fault steps",
             f"{ap['saturated_steps']} / {ap['fault_steps']}", "(info)", ""),
        ]
    if "joint_pd" in s:
        jp = s["joint_pd"]
        rows += [
            ("swivel", f"joint-PD law ({jp['cases']} cases): settling [s]",
             jp["settling_time_s"], "(comparison)", ""),
            ("swivel", "joint-PD law: hand drift [m] (null-space on the same cases)",
             f"{_fmt(jp['hand_drift_m'])} ({_fmt(s['null_space_same_cases_hand_drift_m'])})",
             "(comparison)", ""),
        ]
    co = tr["compensation_only"]
    rows += [
        ("tracking", "swivel - estimate (phi_fin) RMS during reaching [deg]",
         tr["swivel_rms_deg"], "", ""),
        ("tracking", "swivel - estimate max [deg]", tr["swivel_max_deg"], "", ""),
        ("tracking", "  compensation only: RMS / max [deg]",
         f"{_fmt(co['swivel_rms_deg'])} / {_fmt(co['swivel_max_deg'])}", "(baseline)", ""),
        ("tracking", "hand lag behind the wearer's target, max [m]", tr["hand_error_max_m"],
         "", ""),
        ("tracking", "interaction energy [J] (compensation only)",
         f"{_fmt(tr['interaction_energy_J'])} ({_fmt(co['interaction_energy_J'])})", "", ""),
        ("faults", "injected faults (per kind)",
         f"{f['injected']:,d} ({', '.join(f'{k} {v}' for k, v in f['injected_per_kind'].items())})",
         ">= 1000 each", _ok(min(f["injected_per_kind"].values()) >= 1000)),
        ("faults", "NaN torques", f["nan_torques"], "0", _ok(f["nan_torques"] == 0)),
        ("faults", "limit violations (joint, torque)",
         f"{f['limit_violations']} ({f['joint_limit_violations']}, "
         f"{f['torque_limit_violations']})", "0", _ok(f["limit_violations"] == 0)),
        ("faults", "detected / missed / false alarms",
         f"{f['detected']:,d} / {f['missed']} / {f['false_alarms']}", "all / 0 / 0",
         _ok(f["missed"] == 0 and f["false_alarms"] == 0)),
        ("faults", "largest torque step [N m] (no faults)",
         f"{_fmt(f['max_torque_step_Nm'])} ({_fmt(f['nominal']['max_torque_step_Nm'])})", "",
         ""),
        ("faults", "largest torque step / effort limit (no faults)",
         f"{_fmt(f['max_torque_step_rel'])} ({_fmt(f['nominal']['max_torque_step_rel'])})", "",
         ""),
    ]
    head = f"{'scenario':<9} {'figure':<58} {'value':>24}  {'goal':<13} ok"
    lines = [head, "-" * len(head)]
    for sc, fig, val, goal, ok in rows:
        lines.append(f"{sc:<9} {fig:<58} {_fmt(val):>24}  {goal:<13} {ok}")
    return "\n".join(lines)


def _ok(x: bool) -> str:
    return "yes" if x else "NO"


def _json_ready(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.generic):
        return x.item()
    return x


def write_plots(directory: Path, swivel_runs: list, curves: dict, traces: dict) -> list[Path]:
    """PNG figures: swivel regulation, reaching tracking, fault-campaign torques."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit(f"--plots needs matplotlib ({err}); pip install matplotlib") from err
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in swivel_runs:
        ax.plot(r["t"], np.degrees(np.unwrap(r["phi"]) - r["goal"]), lw=1)
    ax.axhline(1.0, color="k", ls=":", lw=0.8)
    ax.axhline(-1.0, color="k", ls=":", lw=0.8)
    ax.axvline(0.5, color="r", ls="--", lw=0.8)
    ax.set(xlabel="t [s]", ylabel="swivel - goal [deg]", title="Swivel regulation, hand held")
    paths.append(directory / "swivel_regulation.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, c in curves.items():
        label = "swivel controller" if name == "swivel" else name.replace("_", " ")
        ax.plot(c["t"], np.degrees(c["phi"]), label=f"measured swivel, {label}")
    ax.plot(curves["swivel"]["t"], np.degrees(curves["swivel"]["phi_ref"]), "k--",
            label="estimated swivel (phi_fin)")
    ax.set(xlabel="t [s]", ylabel="[deg]", title="Reaching: measured vs estimated swivel")
    ax.legend()
    paths.append(directory / "tracking.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    n = min(3000, len(traces["faults"]))
    t = np.arange(n) * DT
    for ax, key in zip(axes, ("nominal", "faults"), strict=True):
        ax.plot(t, traces[key][:n], lw=0.7)
        ax.set(ylabel=f"tau [N m] ({key})")
    sched = traces["schedule"][:n]
    for k, s in enumerate(sched):
        if s is not None:
            axes[1].axvspan(k * DT, (k + 1) * DT, color="r", alpha=0.15, lw=0)
    axes[1].set(xlabel="t [s]")
    paths.append(directory / "faults.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    return paths


def _main(argv: list[str] | None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="short runs and few cases (a smoke test; the goals may not all be "
                        "met with the reduced sizes)")
    parser.add_argument("--seed", type=cli.integer(0, 2**32 - 1), default=7)
    parser.add_argument("--configs", type=cli.integer(1, 10**5), default=None,
                        help="configurations for gravity/passive/swivel (default 20/5/8)")
    parser.add_argument("--duration-s", type=cli.real(0.0, 3600.0, above=True), default=2.0,
                        help="gravity and passive run length [s]")
    parser.add_argument("--faults-per-kind", type=cli.integer(1, 10**6), default=None,
                        help="injected fault cycles of each kind (default 1000)")
    parser.add_argument("--joint-pd", type=cli.integer(0, 10**5), default=2,
                        help="swivel cases also run with the joint-space PD law (IK each step)")
    parser.add_argument("--any-pose", type=cli.integer(0, 10**5), default=12,
                        help="extra swivel cases drawn without the regular-pose condition")
    parser.add_argument("--estimator", type=Path,
                        help="a saved SwivelEstimator JSON for the tracking scenario (its world "
                        "frame must be the arm's: x forward, y left, z up, origin at the "
                        "shoulder's world frame); default: unfitted, phi_fin = phi_ref")
    parser.add_argument("--json", type=cli.output_file, help="write the figures as JSON here")
    parser.add_argument("--plots", type=cli.output_dir, help="write PNG figures into this folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    progress = not args.no_progress
    rng = np.random.default_rng(args.seed)
    arm = exo_ctrl.load_arm()
    quick = args.quick
    n_g, n_p, n_s = (3, 2, 2) if quick else (20, 5, 8)
    if args.configs is not None:
        n_g = n_p = n_s = args.configs
    dur = min(args.duration_s, 0.5) if quick else args.duration_s
    per_kind = args.faults_per_kind or (30 if quick else 1000)
    t0 = time.perf_counter()
    report: dict[str, Any] = {}
    report["gravity"] = scenario_gravity(arm, rng, n_g, dur, progress)
    report["passive"] = scenario_passive(arm, rng, n_p, dur, progress)
    report["swivel"], swivel_runs = scenario_swivel(
        arm, rng, n_s, 0.7 if quick else 1.0, 30.0, 0 if quick else args.joint_pd,
        0 if quick else args.any_pose, progress)
    estimator = None
    if args.estimator is not None:
        from exo_ctrl.estimation.estimator import SwivelEstimator

        estimator = SwivelEstimator.load(args.estimator)
    report["tracking"], curves = scenario_tracking(arm, 1.0 if quick else 1.5, estimator)
    report["faults"], traces = scenario_faults(arm, rng, per_kind, 1.0, progress)
    report["wall_time_s"] = time.perf_counter() - t0
    print(table(report))
    print(f"\n(simulated with RK4 at {1 / DT:g} Hz, ABA; {report['wall_time_s']:.1f} s wall time)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(_json_ready(report), indent=2))
    if args.plots:
        for p in write_plots(args.plots, swivel_runs, curves, traces):
            print(f"wrote {p}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error (bad file, bad pose, ...) exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
