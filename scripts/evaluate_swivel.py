"""Score the swivel estimator (Kim & Rosen 2015, Eq. 24) on UE-ADL motion capture, like Table 1.

For one participant and arm: reconstruct joint centres and hand frames from the
markers, solve the closed-form IK of the subject-scaled UL-EXO7 with the measured
swivel (human joint angles), fit the head target Po (Eq. 39) and delta_phi
(Eqs 32-37) on calibration frames, and score |phi_measured - phi_ref| and
|phi_measured - phi_fin| per task on the other frames, beside two baselines: the
participant's mean swivel as a constant, and phi_ref with the unfitted default Po.

Calibration (--protocol): first-fifth (default, the paper's) calibrates on the first
fifth of every recording and scores the remaining four fifths; trial1 calibrates on the
whole trial 1 of every task and scores the other trials (--calibrate-on-trials N: trial
N); zero-shot scores the same frames as trial1 but gives the chosen --estimator nothing
of this person (the paper's columns and the constant still use trial 1).

--estimator NAME|PATH (default paper) adds the column "estimate": a shipped model
(exo_ctrl.load_estimator: "default", "paper") or a model JSON file, adapted to this
participant (U, L, height and weight, and the calibration frames unless zero-shot).
A shipped model fitted on this participant is flagged as in-sample.

Frames with marker gaps, an ill-conditioned
swivel (|n . down| > 0.95) or the elbow within 15 deg of straight (no elbow plane: the
measured swivel is the carrying angle and skin motion there; --score-straight keeps
them) are not scored and are counted. The human joint angles, their 0.1 / 99.9
percentiles and the agreement with the dataset authors' own angles are reported too.

Frames. Everything about the person is expressed in the participant's body frame
(exo_ctrl.mocap.body_frame: sternum and both acromion clusters; --frame body, the
default), so the figures are the same whichever way the person faces in the lab;
the swivel keeps gravity as its reference (world down expressed in the body
frame). --frame lab is the earlier lab-fixed frame (the person facing lab +Y).

Defaults (each with the earlier choice behind a flag): Po searched in the
anthropometric head region (--po-region head; a Po on its edge is reported), the
delta_phi weights bounded by ||W|| <= 1 with lambda >= 0 (--norm-rule at_most), and
the chest frame of Eq. 38 = the body frame (--chest-frame body; lab: upright and fixed
in the frame of --frame, the earlier default; tilt and level: per frame from the two
acromion clusters and gravity).

    python scripts/evaluate_swivel.py --data ../shared/data/ue_adl --participant ADL001
    python scripts/evaluate_swivel.py --data ../shared/data/ue_adl --participant ADL002 \\
        --calibrate-on-trials 1 --json out.json --plots figs/
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from exo_ctrl import cli, load_arm  # noqa: E402
from exo_ctrl.estimation.estimator import (  # noqa: E402
    SwivelEstimator,
    default_head_target,
    wrap_angle,
)
from exo_ctrl.estimation.orientation import WristRange  # noqa: E402
from exo_ctrl.estimation.reference import (  # noqa: E402
    DEFAULT_Y_RANGE,
    DEFAULT_Z_RANGE,
    HEAD_Y_RANGE,
    HEAD_Z_RANGE,
    R_WORLD_CHEST_UPRIGHT,
    chest_rotation_from_shoulders,
)
from exo_ctrl.exceptions import InvalidInputError  # noqa: E402
from exo_ctrl.mocap.body_frame import median_direction  # noqa: E402
from exo_ctrl.mocap.gaps import DEFAULT_MAX_GAP_FRAMES  # noqa: E402
from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame  # noqa: E402
from exo_ctrl.mocap.ue_adl import TASKS, load_participant_arm, with_elbow_axis  # noqa: E402

#: The paper's mean absolute errors [deg]: phi_ref on reaching (Table 1, A-C), delta_phi on
#: wrist-rotation tasks (Pm1-Pd3), 10 subjects.
PAPER_PHI_REF_DEG = 3.98
PAPER_DELTA_PHI_DEG = 3.77
CALIBRATION_FRACTION = 0.2
TASK_KEYS = {"F": "forward_reach", "A": "reach_across", "D": "drinking", "C": "comb_hair"}


@dataclass
class TrialData:
    """Per-frame arrays of one trial in the arm's world frame."""

    label: str
    task: str
    number: int
    time: np.ndarray
    S: np.ndarray
    E: np.ndarray
    W: np.ndarray
    C: np.ndarray
    R: np.ndarray | None  # chest orientation per frame (None: the lab-fixed upright one)
    theta_wrist: np.ndarray
    phi: np.ndarray
    usable: np.ndarray  # valid markers, IK solved, well-conditioned
    gap: np.ndarray  # marker gap or IK failure
    ill: np.ndarray  # ill-conditioned swivel (and no gap)
    extended: np.ndarray  # elbow nearly straight (only with --exclude-extended-deg)
    straight: np.ndarray  # elbow within 15 deg of straight: no elbow plane (not scored)
    calib: np.ndarray
    score: np.ndarray


def _mae_sd(err_rad: np.ndarray) -> tuple[float, float]:
    if err_rad.size == 0:
        return math.nan, math.nan
    e = np.degrees(np.abs(err_rad))
    return float(e.mean()), float(e.std())


def _fmt(m: float, s: float) -> str:
    return "   n/a     " if math.isnan(m) else f"{m:5.2f}±{s:5.2f}"


def _circular_mean(phi: np.ndarray) -> float:
    return float(np.angle(np.mean(np.exp(1j * phi))))


def _trial_list(text: str) -> list[int]:
    """--trials: comma-separated trial numbers >= 1."""
    parse = cli.integer(1, 1000)
    return [parse(x.strip()) for x in text.split(",")]


def _task_letters(text: str) -> str:
    """--tasks: letters of TASKS, at least one, no others."""
    bad = sorted(set(text) - set(TASKS))
    if not text or bad:
        raise argparse.ArgumentTypeError(f"expected task letters from {''.join(TASKS)}, got "
                                         f"{text!r}")
    return text


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = cli.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "ue_adl",
                   help="folder laid out like shared/data/ue_adl (default: %(default)s)")
    p.add_argument("--participant", required=True, help="participant id, e.g. ADL001")
    p.add_argument("--side", choices=("right", "left"), default="right")
    p.add_argument("--protocol", choices=("first-fifth", "trial1", "zero-shot"),
                   default=None, help="calibration protocol (default first-fifth; see above)")
    p.add_argument("--calibrate-on-trials", type=cli.integer(1, 1000), default=None, metavar="N",
                   help="calibrate on whole trial N of every task and score the others "
                        "(--protocol trial1 is N = 1)")
    p.add_argument("--estimator", default="paper", metavar="NAME|PATH",
                   help="estimator of the 'estimate' column: a shipped name (default, paper) "
                        "or a model JSON file (default: %(default)s)")
    p.add_argument("--tasks", default="".join(TASKS), type=_task_letters,
                   help="task letters to load (F forward reach, A reach across, D drinking, "
                        "C comb hair; default %(default)s)")
    p.add_argument("--trials", default=None, type=_trial_list,
                   help="comma-separated trial numbers to load (default: all)")
    p.add_argument("--wrist-range", choices=("data", "limits"), default="data",
                   help="neutral and range of joints 5-7 in Eq. 29: from the calibration "
                        "angles (default) or from the UL-EXO7 joint limits")
    p.add_argument("--elbow-side", choices=("criterion", "away"), default="away",
                   help="phi_ref: always on the side of f' (Eq. 28 as printed, continuous; "
                        "default) or the elbow maximising Eq. 26 (flips by pi when the hand "
                        "passes the head target, e.g. comb hair)")
    p.add_argument("--exclude-extended-deg", type=cli.real(0.0, 180.0), default=0.0, metavar="DEG",
                   help="also leave out frames whose elbow angle 180 - angle(S, E, W) is below "
                        "DEG (near full extension the swivel is set by the carrying angle; "
                        "default 0: none left out)")
    p.add_argument("--score-straight", action="store_true",
                   help="also score (and calibrate on) frames with the elbow within 15 deg of "
                        "straight, where the markers do not define the elbow plane and so the "
                        "measured swivel (default: flagged, counted, not scored)")
    p.add_argument("--norm-rule", choices=("equal", "at_most"), default="at_most",
                   help="lambda of Eq. 37: ||W|| <= 1 with lambda >= 0 (default: plain least "
                        "squares when it is inside the bound; on the UE-ADL it always is, and "
                        "||W|| = 1 then needs a negative lambda that inflates W) or equal: "
                        "||W|| = 1 exactly (the paper's text)")
    p.add_argument("--region-joint", choices=("5", "6", "7", "best"), default="5",
                   help="wrist joint whose deviation from neutral picks the sigmoid region "
                        "(default 5, the paper's Fig. 12; best: the best-agreeing joint)")
    p.add_argument("--human-arm", choices=("plain", "carrying"), default="plain",
                   help="arm of the human joint angles: the subject-scaled UL-EXO7 with the elbow "
                        "plane of the mean arm-plane normal (default) or, in addition, the "
                        "participant's carrying angle and the hinge axis of the forearm's "
                        "cone (exo_ctrl.mocap.elbow.fit_hinge_cone)")
    p.add_argument("--frame", choices=("body", "lab"), default="body",
                   help="frame the person is expressed in: the body frame from STRN and the "
                        "acromion clusters (default; the same results whichever way the "
                        "person faces) or the lab-fixed one (person facing lab +Y)")
    p.add_argument("--chest-frame", choices=("body", "lab", "tilt", "level"), default="body",
                   help="chest orientation T_sh^ch(t) of Eq. 38: the body frame (default), "
                        "upright and fixed in the frame of --frame (lab; the earlier "
                        "default), or per frame from the two acromion clusters (x = "
                        "left-to-right shoulder line; tilt: gravity's up made normal to it; "
                        "level: the line made horizontal)")
    p.add_argument("--po-region", choices=("head", "wide"), default="head",
                   help="search region of Po (Eq. 39): head: y -0.20..-0.05, z 0.15..0.40 m "
                        "(default; where a head centre is relative to a sternum marker: the "
                        "paper's Table 1 and the ktk head markers, see "
                        "exo_ctrl.estimation.reference.HEAD_Y_RANGE) or wide: y -0.30..0.10, "
                        "z 0..0.50 m (the earlier default)")
    p.add_argument("--max-gap-frames", type=cli.integer(0, 10**6), default=DEFAULT_MAX_GAP_FRAMES,
                   help="longest marker gap filled by a cubic spline [frames]")
    p.add_argument("--json", type=cli.output_file, default=None,
                   help="write the results as JSON here")
    p.add_argument("--save-params", type=cli.output_file, default=None,
                   help="write the fitted estimator's JSON parameters here")
    p.add_argument("--plots", type=cli.output_dir, default=None,
                   help="write PNG figures like the paper's Fig. 8 into this folder")
    return p


def _load(args: argparse.Namespace) -> tuple[Any, Any, list[TrialData], dict[str, Any]]:
    from tqdm import tqdm

    trials = args.trials
    tasks = [t for t in args.tasks if t in TASKS]
    pa = load_participant_arm(args.data, args.participant, args.side, tasks=tasks,
                              trials=trials, max_gap_frames=args.max_gap_frames,
                              progress=True)
    U, L = pa.lengths.upper_arm_length, pa.lengths.forearm_length
    arm = load_arm(side=args.side, upper_arm_length=U, forearm_length=L)
    arm_h, cone = arm, None
    if args.human_arm == "carrying":
        if pa.cone is None:
            raise InvalidInputError("--human-arm carrying: the hinge cone could not be fitted",
                                    name="human_arm")
        cone = pa.cone
        arm_h = load_arm(side=args.side, upper_arm_length=U, forearm_length=L,
                         carrying_angle=math.radians(cone.carrying_angle_deg))
    out = []
    inlim, per_joint, elbow, handp, handa, clamped, n_solved = [], [], [], [], [], 0, 0
    forward = []
    human_q = []
    forearm = []
    for lt in tqdm(pa.trials, desc="human IK", unit="file"):
        fr = to_arm_frame(lt.arm, arm, frame=args.frame)
        if cone is None:
            h = human_joint_angles(arm, fr, respect_limits=False)
        else:
            h = human_joint_angles(arm_h, to_arm_frame(with_elbow_axis(lt.arm, cone.axis), arm_h,
                                                       frame=args.frame), respect_limits=False)
        T = fr.valid.shape[0]
        gap = ~(fr.valid & h.solved)
        if lt.arm.body is not None and lt.arm.body.valid.any():
            forward.append(lt.arm.body.R_lab_body[lt.arm.body.valid][:, :, 0])
        # the estimator takes a constant down (0, 0, -1): turn each frame about the shoulder
        # so that gravity is that down (no swivel quantity changes; identity in a lab frame)
        G = fr.levelling()
        S0 = np.asarray(arm.p_world_shoulder)

        def level(p: np.ndarray, G: np.ndarray = G, S0: np.ndarray = S0) -> np.ndarray:
            return np.einsum("nij,nj->ni", G, p - S0) + S0

        R_chest = None
        if args.chest_frame == "body":
            if fr.R_world_body is None:
                raise SystemExit(f"--chest-frame body needs the body frame (STRN, RSHO1-4, "
                                 f"LSHO1-4); {lt.trial.label} has none")
            R_chest = np.einsum("nij,njk,kl->nil", G, fr.R_world_body, R_WORLD_CHEST_UPRIGHT)
            gap |= ~np.all(np.isfinite(R_chest), axis=(1, 2))
        elif args.chest_frame != "lab":
            if fr.p_world_right_acromion is None:
                raise SystemExit(f"--chest-frame {args.chest_frame} needs both acromion "
                                 f"clusters (RSHO1-4, LSHO1-4); {lt.trial.label} lacks one")
            R_chest = np.full((T, 3, 3), np.nan)
            okr = (np.all(np.isfinite(fr.p_world_right_acromion), axis=1)
                   & np.all(np.isfinite(fr.p_world_left_acromion), axis=1))
            if okr.any():
                R_chest[okr] = chest_rotation_from_shoulders(
                    level(fr.p_world_right_acromion)[okr], level(fr.p_world_left_acromion)[okr],
                    -np.asarray(arm.down), mode=args.chest_frame)
            gap |= ~okr
        ill = fr.ill_conditioned & ~gap
        a = fr.p_world_shoulder - fr.p_world_elbow
        b = fr.p_world_wrist - fr.p_world_elbow
        with np.errstate(invalid="ignore"):
            cosang = np.sum(a * b, 1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        flexion = 180.0 - np.degrees(np.arccos(np.clip(cosang, -1.0, 1.0)))
        ext = ~gap & ~ill & (flexion < args.exclude_extended_deg)
        straight = (np.zeros(T, bool) if fr.straight is None or args.score_straight
                    else fr.straight & ~gap & ~ill & ~ext)
        usable = ~gap & ~ill & ~ext & ~straight
        if args.calibrate_on_trials is None:
            k = int(round(CALIBRATION_FRACTION * T))
            calib = np.arange(T) < k
        else:
            calib = np.full(T, lt.trial.number == args.calibrate_on_trials)
        out.append(TrialData(lt.trial.label, lt.trial.task, lt.trial.number, lt.arm.time,
                             level(fr.p_world_shoulder), level(fr.p_world_elbow),
                             level(fr.p_world_wrist), level(fr.p_world_chest), R_chest,
                             h.q[:, 4:7], fr.swivel, usable, gap, ill, ext, straight, calib,
                             ~calib))
        # human angles need no elbow plane from the markers (the flexion axis gives it):
        # straight frames count here
        human_ok = ~gap & ~calib
        human_q.append(h.q[human_ok])
        if fr.forearm_rotation is not None:
            forearm.append(fr.forearm_rotation[human_ok])
        ok = h.solved
        n_solved += int(ok.sum())
        inlim.append(h.within_limits[ok])
        per_joint.append((h.q[ok] >= arm.lower) & (h.q[ok] <= arm.upper))
        elbow.append(h.elbow_residual[ok])
        handp.append(h.hand_residual[ok])
        handa.append(h.hand_angle_residual[ok])
        clamped += int(h.clamped.sum())
    cat = np.concatenate
    pj = cat(per_joint)
    e = cat(elbow)
    model = {
        "upper_arm_length_m": U, "forearm_length_m": L,
        "upper_arm_std_m": pa.lengths.upper_arm_std, "forearm_std_m": pa.lengths.forearm_std,
        "shoulder_method": pa.shoulder.method,
        "shoulder_score_rms_m": None if math.isnan(pa.shoulder.rms) else pa.shoulder.rms,
        "shoulder_note": pa.shoulder.note,
        "ik_frames_solved": n_solved,
        "ik_wrist_targets_clamped_into_reach": clamped,
        "fraction_within_ul_exo7_limits": float(cat(inlim).mean()) if n_solved else None,
        "fraction_within_limits_per_joint": pj.mean(axis=0).tolist() if n_solved else None,
        "elbow_residual_median_m": float(np.median(e)) if e.size else None,
        "elbow_residual_p95_m": float(np.percentile(e, 95)) if e.size else None,
        "hand_position_residual_max_m": float(cat(handp).max()) if n_solved else None,
        "hand_angle_residual_max_deg": float(np.degrees(cat(handa).max())) if n_solved else None,
        "marker_gap_frames_filled": int(sum(lt.gaps.n_filled for lt in pa.trials)),
        "marker_gap_frames_left": int(sum(lt.gaps.n_unfilled for lt in pa.trials)),
    }
    fw = median_direction(cat(forward)).tolist() if forward else None
    hq = cat(human_q) if human_q else np.zeros((0, 7))
    inside = (hq >= arm.lower) & (hq <= arm.upper)
    model["body_frame"] = {"forward_world": fw, "frame": args.frame}
    model["human_angles"] = {
        "frames": int(hq.shape[0]),
        "p001_deg": np.degrees(np.percentile(hq, 0.1, axis=0)).tolist() if hq.size else None,
        "p999_deg": np.degrees(np.percentile(hq, 99.9, axis=0)).tolist() if hq.size else None,
        "within_limits_fraction": float(inside.all(axis=1).mean()) if hq.size else None,
        "within_limits_fraction_per_joint": inside.mean(axis=0).tolist() if hq.size else None,
        "lower_limits_deg": np.degrees(arm.lower).tolist(),
        "upper_limits_deg": np.degrees(arm.upper).tolist(),
        "elbow_plane": "flexion axis" if pa.elbow is not None else "measured elbow",
    }
    fa = cat(forearm) if forearm else np.zeros(0)
    fa = np.degrees(fa[np.isfinite(fa)])
    if fa.size:
        lo, hi = np.percentile(fa, [0.1, 99.9])
        model["human_angles"]["forearm_rotation"] = {"p001_deg": float(lo), "p999_deg": float(hi),
                                                     "span_deg": float(hi - lo)}
    model["elbow"] = None if pa.elbow is None else {
        "flexion_axis_rms_deg": pa.elbow.rms_deg, "n_frames": pa.elbow.n_frames,
        "angle_to_epicondyle_line_deg": pa.elbow.epicondyle_angle_deg,
        "static_flexion_deg": math.degrees(pa.static_elbow_flexion()),
        "carrying_angle_deg": _carrying_angle_deg(pa)}
    model["human_arm"] = args.human_arm
    model["hinge_cone"] = None if pa.cone is None else {
        "carrying_angle_deg": pa.cone.carrying_angle_deg, "rms_deg": pa.cone.rms_deg,
        "n_frames": pa.cone.n_frames, "conditioning": pa.cone.conditioning,
        "angle_to_flexion_axis_deg": None if pa.elbow is None else math.degrees(math.acos(min(
            1.0, abs(float(np.dot(pa.cone.axis, pa.elbow.axis))))))}
    tw = pa.calibration.hand_twist
    model["hand_twist"] = None if tw is None else {
        "twist_deg": tw.twist_deg, "thumb_deg": tw.thumb_deg, "hand_cluster_deg": tw.cluster_deg,
        "note": tw.note}
    model["validation"] = _validation(pa)
    return pa, arm, out, model


def _carrying_angle_deg(pa: Any) -> float | None:
    """Median carrying angle over the frames within 30 deg of extension, or None without any."""
    from exo_ctrl.exceptions import InvalidInputError as _Invalid
    from exo_ctrl.mocap.elbow import carrying_angle

    arms = [lt.arm for lt in pa.trials if lt.arm.lateral_axis() is not None]
    if not arms:
        return None
    cat = np.concatenate
    try:
        return math.degrees(carrying_angle(cat([a.p_elbow for a in arms]),
                                           cat([a.p_wrist for a in arms]),
                                           cat([a.lateral_axis() for a in arms]),
                                           cat([a.elbow_flexion() for a in arms])))
    except _Invalid:
        return None


def _validation(pa: Any) -> dict[str, Any]:
    """Our angles against the authors' ``...angles.csv`` (exo_ctrl.mocap.validation)."""
    from exo_ctrl.exceptions import ExoCtrlError
    from exo_ctrl.mocap.validation import MIN_SPEED_R, agreement, align_trial

    ours: dict[str, list[np.ndarray]] = {}
    theirs: dict[str, list[np.ndarray]] = {}
    per_trial: dict[str, list[float]] = {}
    skipped = []
    speed_r = []
    for lt in pa.trials:
        try:
            al = align_trial(lt.arm, lt.markers, lt.trial.path)
        except ExoCtrlError as err:
            skipped.append(f"{lt.trial.label}: {err}")
            continue
        speed_r.append(al.speed_r)
        if al.speed_r < MIN_SPEED_R:
            skipped.append(f"{lt.trial.label}: finger speeds correlate at only "
                           f"{al.speed_r:.2f} (< {MIN_SPEED_R}) at the best lag: not aligned")
            continue
        for k, v in al.ours.items():
            ours.setdefault(k, []).append(v)
            theirs.setdefault(k, []).append(al.theirs[k])
            if np.count_nonzero(np.isfinite(v) & np.isfinite(al.theirs[k])) >= 3:
                per_trial.setdefault(k, []).append(agreement(v, al.theirs[k]).offset_deg)
    out: dict[str, Any] = {}
    for k in ours:
        a = agreement(np.concatenate(ours[k]), np.concatenate(theirs[k])).to_dict()
        a["trial_offset_sd_deg"] = float(np.std(per_trial[k])) if per_trial.get(k) else None
        out[k] = a
    if "elbow_flexion" in out:
        # their zero: the regression theirs = slope * ours + b evaluated at our flexion of
        # the static trial (0 when they measure from the static posture)
        o, t = np.concatenate(ours["elbow_flexion"]), np.concatenate(theirs["elbow_flexion"])
        ok = np.isfinite(o) & np.isfinite(t)
        slope, b = np.polyfit(o[ok], t[ok], 1)
        st = math.degrees(pa.static_elbow_flexion())
        out["elbow_flexion"].update({
            "static_flexion_deg": st, "offset_minus_static_flexion_deg":
            out["elbow_flexion"]["offset_deg"] - st, "slope_theirs_vs_ours": float(slope),
            "theirs_at_our_static_flexion_deg": float(slope * st + b)})
    return {"vs_authors": out, "trials": len(speed_r) - sum("not aligned" in x for x in skipped),
            "finger_speed_r_min": min(speed_r) if speed_r else None, "skipped": skipped}


def _main(argv: list[str] | None) -> int:
    """Run the evaluation; print the table; write JSON and plots when asked."""
    args = build_parser().parse_args(argv)
    if args.protocol is not None and args.calibrate_on_trials is not None:
        raise InvalidInputError("give --protocol or --calibrate-on-trials, not both",
                                name="protocol")
    if args.protocol in ("trial1", "zero-shot"):
        args.calibrate_on_trials = 1
    if args.protocol is None:
        args.protocol = "first-fifth" if args.calibrate_on_trials is None else "trial1"
    from exo_ctrl import load_estimator

    chosen = load_estimator(args.estimator)
    t0 = time.perf_counter()
    pa, arm, trials, model = _load(args)
    est_scores = _estimate_errors(args, chosen)

    cat = np.concatenate
    cal = [t.calib & t.usable for t in trials]
    fit_mask = [t.calib & t.usable for t in trials]
    S = cat([t.S[m] for t, m in zip(trials, fit_mask, strict=True)])
    E = cat([t.E[m] for t, m in zip(trials, fit_mask, strict=True)])
    W = cat([t.W[m] for t, m in zip(trials, fit_mask, strict=True)])
    C = cat([t.C[m] for t, m in zip(trials, fit_mask, strict=True)])
    TH = cat([t.theta_wrist[m] for t, m in zip(trials, fit_mask, strict=True)])
    RC = (None if args.chest_frame == "lab"
          else cat([t.R[m] for t, m in zip(trials, fit_mask, strict=True)]))
    if S.shape[0] < 10:
        print(f"error: only {S.shape[0]} calibration frames", file=sys.stderr)
        return 2
    U, L = model["upper_arm_length_m"], model["forearm_length_m"]
    wr = WristRange.from_limits(arm) if args.wrist_range == "limits" else None
    y_rng, z_rng = ((HEAD_Y_RANGE, HEAD_Z_RANGE) if args.po_region == "head"
                    else (DEFAULT_Y_RANGE, DEFAULT_Z_RANGE))
    fit_kw = {"upper_arm_length": U, "forearm_length": L, "R_world_chest": RC,
              "down": tuple(arm.down), "side": args.side, "wrist_range": wr,
              "norm_rule": args.norm_rule, "elbow_side": args.elbow_side,
              "region_joint": None if args.region_joint == "best"
              else int(args.region_joint) - 5, "y_range": y_rng, "z_range": z_rng}
    delta_phi_note = ""
    try:
        est, rep = SwivelEstimator.fit(S, E, W, C, TH, **fit_kw)
    except InvalidInputError as err:
        if "region" not in str(err):
            raise
        # too few calibration frames on one side of phi_ref: no delta_phi (phi_fin = phi_ref)
        delta_phi_note = f"delta_phi not fitted ({err}); phi_fin = phi_ref"
        est, rep = SwivelEstimator.fit(S, E, W, C, None, **fit_kw)
    est0 = SwivelEstimator(default_head_target(), None, U, L, tuple(arm.down), args.side,
                           args.elbow_side)
    po_at_bound = bool(min(abs(est.head_target.y - b) for b in y_rng) < 1e-6
                       or min(abs(est.head_target.z - b) for b in z_rng) < 1e-6)
    phi_const = _circular_mean(cat([t.phi[m] for t, m in zip(trials, cal, strict=True)]))

    per_task: dict[str, Any] = {}
    all_err: dict[str, list[np.ndarray]] = {"const": [], "ref0": [], "ref": [], "fin": []}
    series = {}
    for task in TASKS:
        rows = [t for t in trials if t.task == task]
        if not rows:
            continue
        errs: dict[str, list[np.ndarray]] = {k: [] for k in all_err}
        n_ill = n_gap = n_ext = n_str = 0
        for t in rows:
            m = t.score & t.usable
            n_str += int((t.score & t.straight).sum())
            n_ill += int((t.score & t.ill).sum())
            n_gap += int((t.score & t.gap).sum())
            n_ext += int((t.score & t.extended).sum())
            ok = ~t.gap
            ref = np.full(t.phi.shape, np.nan)
            fin = np.full(t.phi.shape, np.nan)
            ref0 = np.full(t.phi.shape, np.nan)
            if ok.any():
                Rk = None if t.R is None else t.R[ok]
                ref[ok] = est.phi_ref(t.S[ok], t.W[ok], t.C[ok], Rk)
                fin[ok] = est.predict(t.S[ok], t.W[ok], t.C[ok], t.theta_wrist[ok], Rk)
                ref0[ok] = est0.phi_ref(t.S[ok], t.W[ok], t.C[ok], Rk)
            series[t.label] = (t, ref, fin, ref0)
            errs["const"].append(wrap_angle(t.phi[m] - phi_const))
            errs["ref0"].append(wrap_angle(t.phi[m] - ref0[m]))
            errs["ref"].append(wrap_angle(t.phi[m] - ref[m]))
            errs["fin"].append(wrap_angle(t.phi[m] - fin[m]))
        res: dict[str, Any] = {"task": TASKS[task], "letter": task,
                               "trials": [t.label for t in rows]}
        for k, name in (("const", "constant"), ("ref0", "phi_ref_default_po"),
                        ("ref", "phi_ref"), ("fin", "phi_fin")):
            e = cat(errs[k])
            all_err[k].append(e)
            res[f"{name}_mae_deg"], res[f"{name}_sd_deg"] = _mae_sd(e)
        e_est = est_scores.get(task, np.zeros(0))
        res["estimate_mae_deg"], res["estimate_sd_deg"] = _mae_sd(e_est)
        res["estimate_frames"] = int(e_est.size)
        res["frames"] = int(cat(errs["ref"]).size)
        res["excluded_ill_conditioned"] = n_ill
        res["excluded_gaps"] = n_gap
        res["excluded_extended"] = n_ext
        res["excluded_straight_elbow"] = n_str
        per_task[TASK_KEYS[task]] = res

    overall: dict[str, Any] = {}
    for k, name in (("const", "constant"), ("ref0", "phi_ref_default_po"), ("ref", "phi_ref"),
                    ("fin", "phi_fin")):
        overall[f"{name}_mae_deg"], overall[f"{name}_sd_deg"] = _mae_sd(cat(all_err[k]))
    e_all = cat([*est_scores.values(), np.zeros(0)])
    overall["estimate_mae_deg"], overall["estimate_sd_deg"] = _mae_sd(e_all)
    overall["estimate_frames"] = int(e_all.size)
    overall["frames"] = int(cat(all_err["ref"]).size)
    overall["excluded_ill_conditioned"] = sum(r["excluded_ill_conditioned"]
                                              for r in per_task.values())
    overall["excluded_gaps"] = sum(r["excluded_gaps"] for r in per_task.values())
    overall["excluded_extended"] = sum(r["excluded_extended"] for r in per_task.values())
    overall["excluded_straight_elbow"] = sum(r["excluded_straight_elbow"]
                                             for r in per_task.values())
    elapsed = time.perf_counter() - t0

    protocol = ("first 1/5 of every recording (paper, Eq. 39)" if args.calibrate_on_trials is None
                else f"whole trial {args.calibrate_on_trials} of every task")
    if args.protocol == "zero-shot":
        protocol += " (zero-shot: nothing of it given to the estimate)"
    po = est.head_target
    o = rep.orientation
    print(f"\n{args.participant} {args.side} arm - calibration: {protocol}")
    print(f"U = {U:.3f} m (sd {model['upper_arm_std_m'] * 1000:.1f} mm), L = {L:.3f} m "
          f"(sd {model['forearm_std_m'] * 1000:.1f} mm); shoulder: "
          + (f"SCoRE (rms {pa.shoulder.rms * 1000:.1f} mm)" if pa.shoulder.method == "score"
             else f"GTH offset ({pa.shoulder.note})"))
    print(f"Po = (y, z) = ({po.y:+.3f}, {po.z:+.3f}) m in the chest frame (STRN)"
          + (" [on the edge of the search region]" if po_at_bound else "")
          + f" [region {args.po_region}: y {y_rng[0]:+.2f}..{y_rng[1]:+.2f}, z "
          f"{z_rng[0]:+.2f}..{z_rng[1]:+.2f} m; chest frame {args.chest_frame}]"
          + f"; elbow side {args.elbow_side}; calibration frames {rep.n_used}, fit error "
          f"{rep.head.error_deg:.2f} deg")
    if o is not None and est.orientation is not None:
        ow = est.orientation
        print(f"delta_phi: W_below = {np.round(ow.below.weights, 3).tolist()} (lambda "
              f"{ow.below.lam:.3g}), W_above = {np.round(ow.above.weights, 3).tolist()} "
              f"(lambda {ow.above.lam:.3g}); clipped {o.n_clipped_below}/{o.n_below} and "
              f"{o.n_clipped_above}/{o.n_above}; region rule (joint {ow.rule.joint + 5}) "
              f"agreement {o.rule_agreement:.2f}")
    if delta_phi_note:
        print(delta_phi_note)
    print(f"human IK: {model['ik_frames_solved']} frames, within UL-EXO7 limits "
          f"{model['fraction_within_ul_exo7_limits']:.3f} (per joint "
          f"{np.round(model['fraction_within_limits_per_joint'], 3).tolist()}); elbow "
          f"residual median {model['elbow_residual_median_m'] * 1000:.1f} mm, "
          f"p95 {model['elbow_residual_p95_m'] * 1000:.1f} mm; hand pose residual max "
          f"{model['hand_position_residual_max_m'] * 1000:.2g} mm, "
          f"{model['hand_angle_residual_max_deg']:.2g} deg; wrist targets moved into reach "
          f"{model['ik_wrist_targets_clamped_into_reach']}")
    tw = model["hand_twist"]
    if tw is not None:
        print(f"hand frame turned {tw['twist_deg']:+.1f} deg about its long axis (median of the "
              f"styloid line 0, the thumb " + ("-" if tw["thumb_deg"] is None else
                                               f"{tw['thumb_deg']:+.1f}")
              + f" and the hand cluster {tw['hand_cluster_deg']:+.1f} deg)")
    hc = model["hinge_cone"]
    if hc is not None:
        print(f"hinge cone: carrying angle {hc['carrying_angle_deg']:+.1f} deg, rms "
              f"{hc['rms_deg']:.1f} deg, {hc['angle_to_flexion_axis_deg']:.1f} deg from the "
              f"flexion axis; human angles on the {model['human_arm']} arm")
    ext_col = args.exclude_extended_deg > 0
    head = (f"{'task':<14}{'frames':>7}{'ill':>6}{'gaps':>6}{'str':>6}"
            + (f"{'ext':>6}" if ext_col else "")
            + f"   {'constant':<12}"
            f"{'ref (Po0)':<12}{'phi_ref':<12}{'phi_fin':<12}{'estimate':<12}")
    print("\nmean ± sd of |phi_measured - estimate| [deg] on the scored frames")
    print(head)
    print("-" * len(head))
    for r in [*per_task.values(), {**overall, "task": "overall"}]:
        print(f"{r['task']:<14}{r['frames']:>7}{r['excluded_ill_conditioned']:>6}"
              f"{r['excluded_gaps']:>6}{r['excluded_straight_elbow']:>6}"
              + (f"{r['excluded_extended']:>6}" if ext_col else "")
              + f"   {_fmt(r['constant_mae_deg'], r['constant_sd_deg'])} "
              f"{_fmt(r['phi_ref_default_po_mae_deg'], r['phi_ref_default_po_sd_deg'])} "
              f"{_fmt(r['phi_ref_mae_deg'], r['phi_ref_sd_deg'])} "
              f"{_fmt(r['phi_fin_mae_deg'], r['phi_fin_sd_deg'])} "
              f"{_fmt(r['estimate_mae_deg'], r['estimate_sd_deg'])}")
    print(f"{'paper':<14}{'':>7}{'':>6}{'':>6}{'':>6}" + ("      " if ext_col else "")
          + f"   {'':<12}{'':<12}{PAPER_PHI_REF_DEG:5.2f}"
          f"{'':7}{PAPER_DELTA_PHI_DEG:5.2f}   (Kim & Rosen 2015, 10 subjects, own tasks)")
    in_sample = args.participant in str(chosen.provenance.get("data", ""))
    print(f"estimate = {args.estimator} ({chosen.kind}"
          + (f", {chosen.provenance['contender']}" if "contender" in chosen.provenance else "")
          + ")" + (f" [IN-SAMPLE: {args.participant} is in its fitting data]" if in_sample
                   else ""))
    ha = model["human_angles"]
    if ha["p001_deg"] is not None:
        print(f"\nhuman joint angles on the scored frames ({ha['frames']}), 0.1 / 99.9 "
              f"percentiles [deg]: {np.round(ha['p001_deg'], 0).tolist()} / "
              f"{np.round(ha['p999_deg'], 0).tolist()}; all seven inside the limits "
              f"{ha['within_limits_fraction']:.3f}" + (
                  f"; forearm rotation (forearm cluster) {ha['forearm_rotation']['p001_deg']:.0f}"
                  f"..{ha['forearm_rotation']['p999_deg']:.0f}" if "forearm_rotation" in ha
                  else ""))
    va = model["validation"]["vs_authors"]
    if va:
        print("vs the authors' angles (aligned by finger speed): " + "; ".join(
            f"{k} r {v['r']:.4f}, rms {v['rms_deg']:.1f}, offset {v['offset_deg']:+.1f} deg"
            for k, v in va.items()))

    print(f"\nconstant = participant's mean swivel on the calibration frames "
          f"({math.degrees(phi_const):.1f} deg); ref (Po0) = phi_ref with the default "
          f"Po = ({default_head_target().y}, {default_head_target().z}) m; {elapsed:.1f} s")

    result = {
        "participant": args.participant, "side": args.side,
        "protocol": "first_fifth" if args.calibrate_on_trials is None
        else ("zero_shot" if args.protocol == "zero-shot"
              else f"calibrate_on_trial_{args.calibrate_on_trials}"),
        "estimator": {"name": args.estimator, "kind": chosen.kind,
                      "provenance": chosen.provenance, "in_sample": in_sample},
        "per_task": per_task, "overall": overall,
        "baseline": {"constant_mae_deg": overall["constant_mae_deg"],
                     "constant_swivel_deg": math.degrees(phi_const),
                     "phi_ref_default_po_mae_deg": overall["phi_ref_default_po_mae_deg"],
                     "default_po_m": [default_head_target().y, default_head_target().z]},
        "paper": {"phi_ref_mae_deg": PAPER_PHI_REF_DEG, "delta_phi_mae_deg": PAPER_DELTA_PHI_DEG},
        "params": est.to_dict(),
        "fit": {"calibration_frames": rep.n_used, "head_target_error_deg": rep.head.error_deg,
                "po_at_search_bound": po_at_bound, "elbow_side": args.elbow_side,
                "norm_rule": args.norm_rule, "wrist_range": args.wrist_range,
                "delta_phi_note": delta_phi_note or None,
                "po_region": args.po_region, "po_search_y_m": list(y_rng),
                "po_search_z_m": list(z_rng), "chest_frame": args.chest_frame,
                "frame": args.frame,
                "exclude_extended_deg": args.exclude_extended_deg,
                "phi_ref_calibration_mae_deg": math.degrees(rep.phi_ref_mae),
                "phi_fin_calibration_mae_deg": math.degrees(rep.phi_fin_mae),
                "orientation": None if o is None else {
                    "n_below": o.n_below, "n_above": o.n_above,
                    "n_clipped_below": o.n_clipped_below,
                    "n_clipped_above": o.n_clipped_above,
                    "rule_agreement": o.rule_agreement}},
        "model": model,
        "body_frame": model["body_frame"],
        "human_angles": model["human_angles"],
        "validation": model["validation"],
        "elapsed_s": elapsed,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if args.save_params is not None:
        est.save(args.save_params)
    if args.plots is not None:
        _plots(args, series, phi_const)
    return 0


def _estimate_errors(args: argparse.Namespace, chosen: Any) -> dict[str, np.ndarray]:
    """|phi - estimate| [rad] per task letter on the scored frames, for the chosen estimator.

    The frames are those of :func:`exo_ctrl.estimation.dataset.load_swivel_dataset` (valid
    markers, IK solved, well-conditioned, elbow not straight), the same as the script's
    scored frames unless --exclude-extended-deg or --score-straight change the others.
    """
    from exo_ctrl.estimation.dataset import load_swivel_dataset

    ds = load_swivel_dataset(args.data, [args.participant], args.side)
    keep = np.isin(ds.task, [t for t in args.tasks if t in TASKS])
    if args.trials is not None:
        keep &= np.isin(ds.trial, list(args.trials))
    ds = ds.subset(keep)
    if ds.n == 0:
        return {}
    if args.calibrate_on_trials is None:
        calib = ds.calibration_mask("first-fifth")
    else:
        calib = ds.trial == args.calibrate_on_trials
    person = ds.persons[args.participant]
    given = None if args.protocol == "zero-shot" or not calib.any() else ds.subset(calib)
    adapted = chosen.adapt(person, given)
    sc = ds.subset(~calib)
    err = np.abs(wrap_angle(sc.phi - adapted.predict(sc.inputs())))
    return {t: err[sc.task == t] for t in TASKS if np.any(sc.task == t)}


def _plots(args: argparse.Namespace, series: dict[str, Any], phi_const: float) -> None:
    """Measured vs estimated swivel over time, one scored trial per task (like Fig. 8)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit(f"--plots needs matplotlib (pip install matplotlib): {err}") from err
    args.plots.mkdir(parents=True, exist_ok=True)
    for task in TASKS:
        rows = [v for v in series.values() if v[0].task == task and v[0].score.any()]
        if not rows:
            continue
        t, ref, fin, ref0 = rows[0]
        fig, ax = plt.subplots(figsize=(8, 3.5))
        # one branch for every series: (c - 180, c + 180] deg around the trial's mean swivel
        c = _circular_mean(t.phi[t.usable]) if t.usable.any() else 0.0

        def branch(y: np.ndarray, c: float = c) -> np.ndarray:
            return np.degrees(c + wrap_angle(y - c))

        meas = branch(t.phi)
        ax.plot(t.time, meas, "k-", lw=2, label="measured")
        for y, kw in ((ref, {"color": "C0", "lw": 1.2, "label": "phi_ref"}),
                      (fin, {"color": "C3", "lw": 1.2, "ls": "--", "label": "phi_fin"}),
                      (ref0, {"color": "C2", "lw": 0.8, "ls": ":",
                              "label": "phi_ref, default Po"}),
                      (np.full_like(t.phi, phi_const), {"color": "0.5", "lw": 0.8,
                                                         "label": "constant"})):
            ax.plot(t.time, branch(y), **kw)
        if t.calib.any():
            tc = t.time[t.calib]
            ax.axvspan(tc.min(), tc.max(), color="0.9", label="calibration")
        bad = ~t.usable
        if bad.any():
            ax.plot(t.time[bad], meas[bad], "x", color="C1", ms=3, label="not scored")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("swivel angle [deg]")
        ax.set_title(f"{t.label}: {TASKS[task]}")
        ax.legend(fontsize=7, ncol=3)
        fig.tight_layout()
        fig.savefig(args.plots / f"{args.participant}_{args.side}_{task}_swivel.png", dpi=120)
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error (bad file, bad pose, ...) exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
