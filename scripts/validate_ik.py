"""Validate the closed-form swivel IK against Pinocchio FK and an independent proxsuite QP IK.

Two sets of targets (tool pose + swivel angle):

* random: configurations drawn uniformly inside the joint limits; target = Pinocchio
  FK of the configuration, swivel = its swivel angle (Eq. 6).
* workspace: the reaching workspace of the paper's Fig. 7 (a seated subject, targets
  on a table top and on a shelf about 0.5 m above it). In the body frame at the
  shoulder centre (forward, left, up = -down) the wrist centre is drawn uniformly in
  the box forward 0.30..0.55 m, left -0.30..+0.20 m (mirrored for a left arm),
  up -0.30..+0.20 m (table top about 0.3 m below the shoulder, shelf top 0.2 m above),
  scaled by (U + L) / 0.58 m for other arms; the swivel uniformly in -70..+10 deg (the
  right-arm range of the UE-ADL reaching and drinking recordings, see the paper notes;
  mirrored for a left arm); the hand orientation is the forearm's, whose frame follows
  from the elbow Pe(phi) of Eq. 6, composed with wrist rotations about the wrist axes
  of the mid-range pose, each drawn in the central 80 % of its joint's range. Targets
  the closed form finds out of reach or outside the joint limits are counted and not
  given to the QP IK.

For every target the closed-form IK gives all branches: each is checked through
Pinocchio FK (position, rotation, swivel errors; tolerances 1e-10 m, 1e-10 rad,
1e-10 rad), the random configuration must be among them (recovered). Then the QP IK
(exo_ctrl.ik.qp, no code shared with the closed form) starts from the closed-form
solution perturbed by up to 0.5 rad per joint, and from the neutral pose on a subset.
The exit status is 1 if any closed-form error exceeds its tolerance.

    python scripts/validate_ik.py [--samples 10000] [--json out.json] [--plots DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
import pinocchio as pin  # noqa: E402
from tqdm import tqdm  # noqa: E402

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402
from exo_ctrl.ik import IKStatus, solve_ik, solve_ik_batch, solve_ik_branches_batch  # noqa: E402
from exo_ctrl.ik.qp import QPIKWorkspace, solve_ik_qp  # noqa: E402

FloatArray = npt.NDArray[np.float64]

#: Closed-form tolerances: position [m], rotation [rad], swivel [rad].
TOLERANCES = {"position": 1e-10, "rotation": 1e-10, "swivel": 1e-10}
#: Joint-space distance [rad] under which a branch counts as the random configuration.
RECOVER_TOLERANCE = 1e-6
#: Perturbation of the QP start around the closed-form solution [rad per joint].
PERTURBATION = 0.5
#: Fig. 7 workspace box for the wrist centre, body frame [m] (for U + L = 0.58 m).
WORKSPACE_FORWARD = (0.30, 0.55)
WORKSPACE_LEFT = (-0.30, 0.20)
WORKSPACE_UP = (-0.30, 0.20)
WORKSPACE_REACH = 0.58
#: Realistic right-arm swivel range [rad] (UE-ADL reaching and drinking trials).
SWIVEL_RANGE = (math.radians(-70.0), math.radians(10.0))


def _clock() -> float:
    """CPU time of this process [s]: on a shared machine it does not count the time the
    process waits for a core, which wall-clock time would."""
    return time.process_time()


# --- target sets ------------------------------------------------------------------------


def body_frame(arm: exo_ctrl.Arm) -> FloatArray:
    """Rows forward, left, up of the subject's body frame in the world, (3, 3).

    up = -down; forward = world x made normal to up (world y when x is along up);
    left = up x forward. For the embedded arms this is the world frame itself.
    """
    up = -np.asarray(arm.down, dtype=float)
    fwd = np.array([1.0, 0.0, 0.0])
    if abs(fwd @ up) > 0.9:
        fwd = np.array([0.0, 1.0, 0.0])
    fwd = fwd - (fwd @ up) * up
    fwd /= np.linalg.norm(fwd)
    return np.array([fwd, np.cross(up, fwd), up])


def _rotation(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotations about one unit axis (3,) by angles (N,), shape (N, 3, 3) (Rodrigues)."""
    K = pin.skew(axis)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _frames(first: FloatArray, second: FloatArray) -> FloatArray:
    """Orthonormal frames (N, 3, 3) with columns (f, n, f x n), n = second made normal to f."""
    f = first / np.linalg.norm(first, axis=-1, keepdims=True)
    n = second - np.einsum("ni,ni->n", second, f)[:, None] * f
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.stack([f, n, np.cross(f, n)], axis=-1)


def workspace_targets(arm: exo_ctrl.Arm, n: int, rng: np.random.Generator
                      ) -> tuple[FloatArray, FloatArray]:
    """Tool poses (n, 4, 4) and swivel angles (n,) in the Fig. 7 reaching workspace.

    See the module docstring for the distributions. The forearm frame has the axes
    f = (W - E) / |W - E| and the elbow axis direction n along (E - S) x (W - E) (signed
    as the arm's elbow axis at its neutral pose); the tool rotation is that frame's rotation
    from the zero pose, times the sampled wrist rotations, times the zero-pose tool
    rotation.
    """
    B = body_frame(arm)
    scale = (arm.upper_arm_length + arm.forearm_length) / WORKSPACE_REACH
    mirror = -1.0 if arm.side == "left" else 1.0
    fwd = rng.uniform(*WORKSPACE_FORWARD, n) * scale
    left = mirror * rng.uniform(*WORKSPACE_LEFT, n) * scale
    up = rng.uniform(*WORKSPACE_UP, n) * scale
    S = np.asarray(arm.p_world_shoulder)
    W = S + fwd[:, None] * B[0] + left[:, None] * B[1] + up[:, None] * B[2]
    lo, hi = SWIVEL_RANGE
    phi = rng.uniform(lo, hi, n) if mirror > 0 else -rng.uniform(lo, hi, n)
    circle = exo_ctrl.swivel.elbow_circle(S, W, arm.upper_arm_length, arm.forearm_length, arm.down)
    E = circle.elbow(phi)

    # Forearm frame at the target and at the neutral pose (where the elbow is bent).
    data = arm.create_data()
    q_mid = arm.neutral()
    pin.computeJointJacobians(arm.model, data, q_mid)
    axis4_mid = np.array(data.J[3:, 3])
    c_mid = exo_ctrl.joint_centers(arm, q_mid)
    n_mid = np.cross(c_mid.elbow - S, c_mid.wrist - c_mid.elbow)
    sign = 1.0 if n_mid @ axis4_mid >= 0.0 else -1.0
    F_mid = _frames((c_mid.wrist - c_mid.elbow)[None], axis4_mid[None])[0]
    R_world_tool_mid = exo_ctrl.forward_kinematics(arm, q_mid)[:3, :3]
    # (E - S) x (W - E) = R D (e_r x n) with e_r = cos(phi) u + sin(phi) v (Eq. 6): use
    # the right-hand side, defined also when the arm is stretched (R = 0).
    e_r = np.cos(phi)[:, None] * circle.u + np.sin(phi)[:, None] * circle.v
    F = _frames(W - E, sign * np.cross(e_r, circle.n))
    # Wrist rotation about the neutral pose's wrist axes, central 80 % of each range.
    R_wrist = np.broadcast_to(np.eye(3), (n, 3, 3))
    for j in (4, 5, 6):
        axis = np.array(data.J[3:, j])
        mid, half = 0.5 * (arm.lower[j] + arm.upper[j]), 0.4 * (arm.upper[j] - arm.lower[j])
        R_wrist = R_wrist @ _rotation(axis / np.linalg.norm(axis),
                                      rng.uniform(mid - half, mid + half, n) - q_mid[j])
    R = F @ F_mid.T @ R_wrist @ R_world_tool_mid
    # The wrist centre is fixed in the tool frame: p_tool = W - R p_tool_wrist.
    T_mid = exo_ctrl.forward_kinematics(arm, q_mid)
    p_tool_wrist = T_mid[:3, :3].T @ (c_mid.wrist - T_mid[:3, 3])
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = W - R @ p_tool_wrist
    T[:, 3, 3] = 1.0
    return T, phi


# --- error measures ---------------------------------------------------------------------


def rotation_angle(R_a: FloatArray, R_b: FloatArray) -> FloatArray:
    """Angle of R_a^T R_b [rad], accurate for small angles (atan2 form), shape (...)."""
    M = np.swapaxes(R_a, -1, -2) @ R_b
    s = 0.5 * np.linalg.norm(np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0],
                                       M[..., 1, 0] - M[..., 0, 1]], axis=-1), axis=-1)
    c = 0.5 * (np.trace(M, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(s, c)


def wrapped(x: FloatArray) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def pose_errors(arm: exo_ctrl.Arm, q: FloatArray, T: FloatArray, phi: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position [m], rotation [rad], swivel [rad] errors of q (N, 7) through Pinocchio FK."""
    T_q = exo_ctrl.forward_kinematics(arm, q)
    dp = np.linalg.norm(T_q[:, :3, 3] - T[:, :3, 3], axis=1)
    dr = rotation_angle(T[:, :3, :3], T_q[:, :3, :3])
    ds = np.abs(wrapped(exo_ctrl.swivel_angle(arm, q) - phi))
    return dp, dr, ds


# --- the checks -------------------------------------------------------------------------


@dataclass
class ClosedForm:
    """Closed-form results on one target set."""

    q: FloatArray  # (N, 7) commanded solution (respect_limits), valid where status OK
    status: FloatArray  # (N,) IKStatus
    branches: FloatArray  # (N, 8, 7)
    valid: FloatArray  # (N, 8) branch exists
    in_limits: FloatArray  # (N, 8) branch exists and is within the limits
    dp: FloatArray  # (M,) errors of every existing branch
    dr: FloatArray
    ds: FloatArray
    recovered: FloatArray | None  # (N,) random set: q_true among the branches
    recover_distance: FloatArray | None
    batch_s: float


def check_closed_form(arm: exo_ctrl.Arm, T: FloatArray, phi: FloatArray,
                      q_true: FloatArray | None) -> ClosedForm:
    """All branches of every target, their FK errors and (random set) recovery."""
    t0 = _clock()
    q, status = solve_ik_batch(arm, T, phi)
    batch_s = _clock() - t0
    branches, valid = solve_ik_branches_batch(arm, T, phi)
    in_limits = valid & arm.within_limits(branches, tol=1e-12)
    rows, cols = np.nonzero(valid)
    if rows.size:
        dp, dr, ds = pose_errors(arm, branches[rows, cols], T[rows], phi[rows])
    else:
        dp = dr = ds = np.zeros(0)
    recovered = dist = None
    if q_true is not None:
        d = np.abs(wrapped(branches - q_true[:, None, :])).max(axis=2)
        d = np.where(valid, d, np.inf)
        dist = d.min(axis=1)
        recovered = dist <= RECOVER_TOLERANCE
    return ClosedForm(q, status, branches, valid, in_limits, dp, dr, ds, recovered, dist,
                      batch_s)


def perturbed_starts(arm: exo_ctrl.Arm, q: FloatArray, rng: np.random.Generator) -> FloatArray:
    """q + U(-0.5, 0.5) rad per joint, reflected back inside the limits, (N, 7)."""
    q0 = q + rng.uniform(-PERTURBATION, PERTURBATION, q.shape)
    q0 = np.where(q0 < arm.lower, 2.0 * arm.lower - q0, q0)
    q0 = np.where(q0 > arm.upper, 2.0 * arm.upper - q0, q0)
    return np.clip(q0, arm.lower, arm.upper)


def fixed_seeds(arm: exo_ctrl.Arm) -> FloatArray:
    """Start configurations of the multi-start figure, (5, 7) [rad], fixed per arm.

    The mid-range (neutral) pose first, then the same with joint 1 and with joint 2
    moved by +-1/4 of its range. They depend on the joint limits only, never on the
    target: a multi-start of a local method, reported beside the single neutral start.
    """
    mid = arm.neutral()
    quarter = 0.25 * (arm.upper - arm.lower)
    seeds = [mid]
    for j in (0, 1):
        for sign in (1.0, -1.0):
            q = mid.copy()
            q[j] += sign * quarter[j]
            seeds.append(q)
    return np.stack(seeds)


@dataclass
class QPRun:
    """QP IK results for a list of starts."""

    q: FloatArray
    converged: FloatArray
    iterations: FloatArray
    errors: FloatArray  # (N, 3) position, rotation, swivel
    seconds: float


def run_qp(arm: exo_ctrl.Arm, T: FloatArray, phi: FloatArray, q0: FloatArray,
           ws: QPIKWorkspace, desc: str, progress: bool) -> QPRun:
    """solve_ik_qp on each row (one workspace, warm across rows)."""
    n = len(T)
    q = np.empty((n, 7))
    conv = np.zeros(n, dtype=bool)
    its = np.zeros(n, dtype=np.int64)
    err = np.zeros((n, 3))
    t0 = _clock()
    for k in tqdm(range(n), desc=desc, disable=not progress, leave=False, mininterval=0.5):
        res = solve_ik_qp(arm, T[k], phi[k], q0[k], workspace=ws)
        q[k], conv[k], its[k] = res.q, res.converged, res.iterations
        err[k] = (res.position_error, res.rotation_error, res.swivel_error)
    return QPRun(q, conv, its, err, _clock() - t0)


def branch_difference(q: FloatArray, branches: FloatArray, valid: FloatArray) -> FloatArray:
    """Max-abs wrapped joint difference [rad] of q (N, 7) to the nearest valid branch, (N,)."""
    d = np.abs(wrapped(branches - q[:, None, :])).max(axis=2)
    return np.where(valid, d, np.inf).min(axis=1)


# --- report -----------------------------------------------------------------------------


def _stats(x: FloatArray) -> dict:
    if x.size == 0:
        return {"max": None, "median": None}
    return {"max": float(np.max(x)), "median": float(np.median(x))}


def _fmt(x: float | None, spec: str = ".2e") -> str:
    return "-" if x is None else format(x, spec)


def build_report(args: argparse.Namespace, arm: exo_ctrl.Arm, sets: dict, timing: dict
                 ) -> dict:
    """The JSON document (see the README for the keys)."""
    cf_all = {k: np.concatenate([s["cf"].__dict__[k] for s in sets.values()])
              for k in ("dp", "dr", "ds")}
    rand = sets["random"]["cf"]
    out: dict = {
        "samples": int(args.samples),
        "workspace_samples": int(args.workspace_samples),
        "arm": {"urdf": str(arm.urdf_path), "joints": list(arm.joint_names),
                "tool_frame": arm.tool_frame, "down": arm.down.tolist(), "side": arm.side},
        "seed": int(args.seed),
        "tolerances": {"position_m": TOLERANCES["position"],
                       "rotation_rad": TOLERANCES["rotation"],
                       "swivel_rad": TOLERANCES["swivel"],
                       "recovered_joint_distance_rad": RECOVER_TOLERANCE},
    }
    n_fail = int(np.sum((cf_all["dp"] > TOLERANCES["position"])
                        | (cf_all["dr"] > TOLERANCES["rotation"])
                        | (cf_all["ds"] > TOLERANCES["swivel"])))
    out["closed_form"] = {
        "recovered_fraction": float(np.mean(rand.recovered)) if rand.recovered.size else None,
        "max_recover_distance_rad": float(np.max(rand.recover_distance))
        if rand.recover_distance.size else None,
        "solutions_checked": int(cf_all["dp"].size),
        "solutions_over_tolerance": n_fail,
        "max_position_error_m": _stats(cf_all["dp"])["max"],
        "median_position_error_m": _stats(cf_all["dp"])["median"],
        "max_rotation_error_rad": _stats(cf_all["dr"])["max"],
        "median_rotation_error_rad": _stats(cf_all["dr"])["median"],
        "max_swivel_error_rad": _stats(cf_all["ds"])["max"],
        "median_swivel_error_rad": _stats(cf_all["ds"])["median"],
    }
    by_set = {}
    qp_conv, qp_its, qp_diff, nconv, nstart, mconv = [], [], [], [], [], []
    for name, s in sets.items():
        cf, pert, neut = s["cf"], s["qp"], s["neutral"]
        status = cf.status
        branch_hist = np.bincount(cf.valid.sum(axis=1), minlength=9)
        limit_hist = np.bincount(cf.in_limits.sum(axis=1), minlength=9)
        diff = s["qp_branch_difference"]
        entry = {
            "targets": int(len(status)),
            "ok": int(np.sum(status == IKStatus.OK)),
            "unreachable": int(np.sum(status == IKStatus.UNREACHABLE)),
            "infeasible_limits": int(np.sum(status == IKStatus.LIMITS)),
            "branch_counts": {str(k): int(v) for k, v in enumerate(branch_hist) if v},
            "branches_within_limits_counts": {str(k): int(v) for k, v in enumerate(limit_hist)
                                              if v},
            "max_position_error_m": _stats(cf.dp)["max"],
            "max_rotation_error_rad": _stats(cf.dr)["max"],
            "max_swivel_error_rad": _stats(cf.ds)["max"],
            "qp_starts": int(len(pert.converged)),
            "qp_converged_fraction": float(np.mean(pert.converged)) if len(pert.converged)
            else None,
            "qp_median_iterations": float(np.median(pert.iterations[pert.converged]))
            if pert.converged.any() else None,
            "qp_max_joint_difference_rad": float(np.max(diff[pert.converged]))
            if pert.converged.any() else None,
            "qp_converged_to_start_branch_fraction": float(np.mean(
                s["qp_start_difference"][pert.converged] <= RECOVER_TOLERANCE))
            if pert.converged.any() else None,
            "neutral_starts": int(len(neut.converged)),
            "neutral_start_converged_fraction": float(np.mean(neut.converged))
            if len(neut.converged) else None,
            "neutral_failures_ending_at_a_joint_limit": int(np.sum(
                ~neut.converged & s["neutral_at_limit"])),
            "neutral_median_iterations": float(np.median(neut.iterations[neut.converged]))
            if neut.converged.any() else None,
            "multistart_seeds": int(len(fixed_seeds(arm))),
            "multistart_converged_fraction": float(np.mean(s["multistart"]))
            if len(s["multistart"]) else None,
        }
        if cf.recovered is not None:
            entry["recovered_fraction"] = float(np.mean(cf.recovered))
        by_set[name] = entry
        qp_conv.append(pert.converged)
        qp_its.append(pert.iterations[pert.converged])
        qp_diff.append(diff[pert.converged])
        nconv.append(neut.converged)
        mconv.append(s["multistart"])
        nstart.append(len(neut.converged))
    conv = np.concatenate(qp_conv)
    its = np.concatenate(qp_its)
    diffs = np.concatenate(qp_diff)
    ncv = np.concatenate(nconv)
    mcv = np.concatenate(mconv)
    out["closed_form"]["unreachable"] = sum(e["unreachable"] for e in by_set.values())
    out["closed_form"]["infeasible_limits"] = sum(e["infeasible_limits"]
                                                  for e in by_set.values())
    out["qp"] = {
        "tolerance": 1e-10,
        "starts": int(conv.size),
        "converged_fraction": float(np.mean(conv)) if conv.size else None,
        "median_iterations": float(np.median(its)) if its.size else None,
        "max_iterations": int(np.max(its)) if its.size else None,
        "max_joint_difference_rad": float(np.max(diffs)) if diffs.size else None,
        "neutral_starts": int(ncv.size),
        "neutral_start_converged_fraction": float(np.mean(ncv)) if ncv.size else None,
        "multistart_seeds": int(len(fixed_seeds(arm))),
        "multistart_converged_fraction": float(np.mean(mcv)) if mcv.size else None,
    }
    out["by_set"] = by_set
    out["timing"] = timing
    out["passed"] = n_fail == 0
    return out


def format_table(rep: dict) -> str:
    """The report as a text table."""
    cf, qp, tm = rep["closed_form"], rep["qp"], rep["timing"]
    tol = rep["tolerances"]
    rows = [
        ("closed form", "solutions checked (all existing branches)",
         f"{cf['solutions_checked']}", ""),
        ("closed form", "random configurations recovered",
         _fmt(cf["recovered_fraction"], ".4%"), "100 %"),
        ("closed form", "max position error [m]", _fmt(cf["max_position_error_m"]),
         f"<= {tol['position_m']:.0e}"),
        ("closed form", "median position error [m]", _fmt(cf["median_position_error_m"]), ""),
        ("closed form", "max rotation error [rad]", _fmt(cf["max_rotation_error_rad"]),
         f"<= {tol['rotation_rad']:.0e}"),
        ("closed form", "median rotation error [rad]", _fmt(cf["median_rotation_error_rad"]),
         ""),
        ("closed form", "max swivel error [rad]", _fmt(cf["max_swivel_error_rad"]),
         f"<= {tol['swivel_rad']:.0e}"),
        ("closed form", "median swivel error [rad]", _fmt(cf["median_swivel_error_rad"]), ""),
        ("closed form", "solutions over tolerance", f"{cf['solutions_over_tolerance']}", "0"),
    ]
    for name, e in rep["by_set"].items():
        rows += [
            (name, "targets / ok / unreachable / outside limits",
             f"{e['targets']} / {e['ok']} / {e['unreachable']} / {e['infeasible_limits']}", ""),
            (name, "branch counts {k: targets}", json.dumps(e["branch_counts"]), ""),
            (name, "within-limit branch counts", json.dumps(e["branches_within_limits_counts"]),
             ""),
            (name, "QP converged from perturbed starts", _fmt(e["qp_converged_fraction"], ".4%")
             + f" of {e['qp_starts']}", ">= 99.9 %"),
            (name, "QP median iterations", _fmt(e["qp_median_iterations"], ".1f"), "<= 20"),
            (name, "QP max |q_qp - nearest branch| [rad]",
             _fmt(e["qp_max_joint_difference_rad"]), ""),
            (name, "QP ended on the start's branch",
             _fmt(e["qp_converged_to_start_branch_fraction"], ".2%"), ""),
            (name, "QP converged from the neutral pose",
             _fmt(e["neutral_start_converged_fraction"], ".2%") + f" of {e['neutral_starts']}",
             ">= 95 %"),
            (name, "  of the failures, ending with a joint on a limit",
             f"{e['neutral_failures_ending_at_a_joint_limit']}", ""),
            (name, f"QP converged from {e['multistart_seeds']} fixed seeds (multi-start)",
             _fmt(e["multistart_converged_fraction"], ".2%"), "(not the goal's figure)"),
        ]
    rows += [
        ("qp", "converged from perturbed starts (all)", _fmt(qp["converged_fraction"], ".4%"),
         ">= 99.9 %"),
        ("qp", "median / max iterations",
         f"{_fmt(qp['median_iterations'], '.1f')} / {qp['max_iterations']}", "median <= 20"),
        ("qp", "converged from the neutral pose (all)",
         _fmt(qp["neutral_start_converged_fraction"], ".2%"), ">= 95 %"),
        ("qp", f"converged from {qp['multistart_seeds']} fixed seeds (multi-start, all)",
         _fmt(qp["multistart_converged_fraction"], ".2%"), ""),
        ("timing", "closed form, solve_ik one pose [us]",
         _fmt(tm["closed_form_us_per_pose"], ".1f"), ""),
        ("timing", "closed form, solve_ik_batch per pose [us]",
         _fmt(tm["closed_form_batch_us_per_pose"], ".2f"), ""),
        ("timing", "QP IK, one iteration [us] (CPU time)", _fmt(tm["qp_us_per_iteration"], ".1f"),
         "<= 40"),
        ("timing", "QP IK, one solve from a perturbed start [us]",
         _fmt(tm["qp_us_per_solve"], ".1f"), ""),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    w2 = max(len(r[2]) for r in rows)
    head = f"{'part':<{w0}}  {'figure':<{w1}}  {'value':>{w2}}  goal"
    lines = [head, "-" * (len(head) + 10)]
    lines += [f"{a:<{w0}}  {b:<{w1}}  {c:>{w2}}  {d}" for a, b, c, d in rows]
    verdict = "PASSED" if rep["passed"] else "FAILED"
    lines.append(f"\nclosed form {verdict}: {cf['solutions_over_tolerance']} of "
                 f"{cf['solutions_checked']} solutions over tolerance "
                 f"({tol['position_m']:.0e} m, {tol['rotation_rad']:.0e} rad, "
                 f"{tol['swivel_rad']:.0e} rad swivel)")
    return "\n".join(lines)


def make_plots(directory: Path, sets: dict) -> list[Path]:
    """PNG histograms of the errors and a scatter of QP vs closed-form joint values."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit(f"--plots needs matplotlib ({err}); pip install matplotlib") from err
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    floor = 1e-18
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, key, label, tol in zip(
            axes, ("dp", "dr", "ds"), ("position [m]", "rotation [rad]", "swivel [rad]"),
            (TOLERANCES["position"], TOLERANCES["rotation"], TOLERANCES["swivel"]),
            strict=True):
        for name, s in sets.items():
            x = np.maximum(getattr(s["cf"], key), floor)
            if x.size:
                ax.hist(np.log10(x), bins=60, alpha=0.6, label=f"closed form, {name}")
            qp_err = s["qp"].errors[s["qp"].converged, ("dp", "dr", "ds").index(key)]
            if qp_err.size:
                ax.hist(np.log10(np.maximum(qp_err, floor)), bins=60, alpha=0.4,
                        histtype="step", label=f"QP, {name}")
        ax.axvline(np.log10(tol), color="k", ls="--", lw=1)
        ax.set_xlabel(f"log10 {label} error")
        ax.set_ylabel("count")
    axes[0].legend(fontsize=7)
    fig.suptitle("IK errors through Pinocchio FK (dashed: tolerance; 0 shown as 1e-18)")
    fig.tight_layout()
    p = directory / "ik_errors.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.6))
    for name, s in sets.items():
        conv = s["qp"].converged
        q_cf = s["qp_reference"][conv]
        ax.scatter(q_cf.ravel(), s["qp"].q[conv].ravel(), s=2, alpha=0.4, label=name)
        diff = s["qp_branch_difference"][conv]
        if diff.size:
            ax2.hist(np.log10(np.maximum(diff, floor)), bins=60, alpha=0.6, label=name)
    lim = ax.get_xlim()
    ax.plot(lim, lim, "k--", lw=0.8)
    ax.set_xlabel("closed-form joint value (nearest branch) [rad]")
    ax.set_ylabel("QP IK joint value [rad]")
    ax.set_title("QP IK vs closed form, perturbed starts")
    ax.legend(markerscale=5)
    ax2.set_xlabel("log10 max |q_QP - q_closed form| [rad]")
    ax2.set_ylabel("count")
    ax2.set_title("joint-space difference (task errors <= 1e-10)")
    ax2.legend()
    fig.tight_layout()
    p = directory / "qp_vs_closed_form.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    return paths


# --- main -------------------------------------------------------------------------------


def _nearest_branch(q: FloatArray, branches: FloatArray, valid: FloatArray) -> FloatArray:
    d = np.abs(wrapped(branches - q[:, None, :])).max(axis=2)
    idx = np.argmin(np.where(valid, d, np.inf), axis=1)
    return branches[np.arange(len(q)), idx]


def _main(argv: list[str] | None) -> int:
    parser = cli.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=cli.integer(1, 10**7), default=10000,
                        help="random in-limit configurations (default 10000)")
    parser.add_argument("--workspace-samples", type=cli.integer(0, 10**7), default=None,
                        help="Fig. 7 workspace targets (default: samples / 5)")
    parser.add_argument("--neutral-samples", type=cli.integer(0, 10**7), default=None,
                        help="targets of each set solved from the neutral pose "
                             "(default: min(1000, set size))")
    parser.add_argument("--seed", type=cli.integer(0, 2**32 - 1), default=0)
    parser.add_argument("--urdf", type=Path, help="URDF of another S-R-S arm")
    parser.add_argument("--joints", nargs=7, metavar="NAME", help="its seven joints")
    parser.add_argument("--tool-frame", help="its tool frame")
    parser.add_argument("--down", nargs=3, type=cli.real(-1e3, 1e3), metavar=("X", "Y", "Z"),
                        default=(0.0, 0.0, -1.0), help="swivel reference vector (Eq. 2)")
    parser.add_argument("--side", choices=("right", "left"), default="right")
    parser.add_argument("--json", type=cli.output_file, help="write the report as JSON here")
    parser.add_argument("--plots", type=cli.output_dir, help="write PNG figures into this folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error("--samples must be >= 1")
    if args.workspace_samples is None:
        args.workspace_samples = max(1, args.samples // 5)
    progress = not args.no_progress

    wall0 = time.perf_counter()
    arm = exo_ctrl.load_arm(args.urdf, joints=args.joints, tool_frame=args.tool_frame,
                            down=args.down, side=args.side)
    rng = np.random.default_rng(args.seed)
    q_true = arm.random_configurations(args.samples, rng)
    targets = {
        "random": (exo_ctrl.forward_kinematics(arm, q_true),
                   np.asarray(exo_ctrl.swivel_angle(arm, q_true)), q_true),
        "workspace": (*workspace_targets(arm, args.workspace_samples, rng), None),
    }
    ws = QPIKWorkspace(arm)
    sets: dict = {}
    cf_seconds, cf_poses, qp_seconds, qp_solves, qp_iters = 0.0, 0, 0.0, 0, 0
    overhead = []
    for name, (T, phi, qt) in targets.items():
        cf = check_closed_form(arm, T, phi, qt)
        cf_seconds += cf.batch_s
        cf_poses += len(T)
        ok = cf.status == IKStatus.OK
        idx = np.nonzero(ok)[0]
        # QP from the closed-form solution (for the random set: the recovered branch)
        q_start_ref = cf.q[idx] if qt is None else _nearest_branch(qt[idx], cf.branches[idx],
                                                                   cf.in_limits[idx])
        q0 = perturbed_starts(arm, q_start_ref, rng)
        pert = run_qp(arm, T[idx], phi[idx], q0, ws, f"QP IK {name}", progress)
        qp_seconds += pert.seconds
        qp_solves += len(idx)
        qp_iters += int(pert.iterations.sum())
        n_neutral = min(len(idx), 1000 if args.neutral_samples is None else args.neutral_samples)
        sub = idx[:n_neutral]
        neutral = run_qp(arm, T[sub], phi[sub], np.broadcast_to(arm.neutral(), (n_neutral, 7)),
                         ws, f"QP IK {name} from neutral", progress)
        # Multi-start from the fixed seeds: the next seed only where the previous failed.
        multi = neutral.converged.copy()
        for seed in fixed_seeds(arm)[1:]:
            todo = np.nonzero(~multi)[0]
            if not todo.size:
                break
            again = run_qp(arm, T[sub[todo]], phi[sub[todo]],
                           np.broadcast_to(seed, (len(todo), 7)), ws, "", False)
            multi[todo] = again.converged
        # Per-call cost without iterations: start at the exact solution (0 QPs).
        m = min(len(idx), 500)
        if m:
            zero = run_qp(arm, T[idx[:m]], phi[idx[:m]], q_start_ref[:m], ws, "", False)
            overhead.append(zero.seconds / m)
        sets[name] = {
            "cf": cf, "qp": pert, "neutral": neutral, "qp_reference": _nearest_branch(
                pert.q, cf.branches[idx], cf.in_limits[idx]),
            "qp_branch_difference": branch_difference(pert.q, cf.branches[idx],
                                                      cf.in_limits[idx]),
            "qp_start_difference": np.abs(wrapped(pert.q - q_start_ref)).max(axis=1),
            "multistart": multi,
            "neutral_at_limit": np.any((neutral.q <= arm.lower + 1e-9)
                                       | (neutral.q >= arm.upper - 1e-9), axis=1),
        }
    # Scalar closed form, one pose per call.
    T_r, phi_r, _ = targets["random"]
    m = min(len(T_r), 300)
    t0 = _clock()
    for k in range(m):
        with contextlib.suppress(exo_ctrl.ExoCtrlError):  # unreachable or outside limits
            solve_ik(arm, T_r[k], float(phi_r[k]))
    scalar_us = (_clock() - t0) / m * 1e6
    per_call = float(np.mean(overhead)) if overhead else 0.0
    timing = {
        "closed_form_us_per_pose": scalar_us,
        "closed_form_batch_us_per_pose": cf_seconds / max(cf_poses, 1) * 1e6,
        "qp_us_per_iteration": (qp_seconds - qp_solves * per_call) / max(qp_iters, 1) * 1e6,
        "qp_us_per_solve": qp_seconds / max(qp_solves, 1) * 1e6,
        "qp_us_per_call_overhead": per_call * 1e6,
        "qp_us_per_iteration_including_overhead": qp_seconds / max(qp_iters, 1) * 1e6,
        "clock": "process CPU time (time.process_time)",
        "wall_clock_s": time.perf_counter() - wall0,
        "qp_proxsuite_iterations_per_qp": ws.qp_iterations / max(ws.qp_solves, 1),
        "qp_retried_qps": ws.qp_retries,
    }
    rep = build_report(args, arm, sets, timing)
    print(format_table(rep))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rep, indent=2))
    if args.plots:
        for p in make_plots(args.plots, sets):
            print(f"wrote {p}")
    return 0 if rep["passed"] else 1


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error (bad file, bad pose, ...) exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
