"""The interaction-energy study (the paper's Table 3) with a recorded person strapped to the exo.

A subject-scaled human arm (de Leva 1996 inertias, body mass and height from
participants.csv) moves as recorded (body frame) and drags the simulated UL-EXO7
through three straps (upper arm, forearm, handle). Four conditions, same gains:
transparent (compensation + cuff force feedback), paper (+ swivel support toward the
paper's estimator, fitted on the participant's calibration trial), default (+ support
toward exo_ctrl.load_estimator(NAME)), ideal (+ support toward the measured swivel),
with the null-space and the joint-PD (IK + joint impedance) support laws. The metric:
E = sum over cuffs of int |F.v| dt per trial; table per task beside the paper's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from exo_ctrl.cli import run_cli  # noqa: E402
from exo_ctrl.control import (  # noqa: E402
    EstimatorSwivel,
    ForceFeedbackGains,
    ModelSwivel,
)
from exo_ctrl.exceptions import InvalidInputError  # noqa: E402
from exo_ctrl.interaction import (  # noqa: E402
    PlantParameters,
    StrapParameters,
    person_arm,
    read_anthropometry,
)
from exo_ctrl.interaction.study import (  # noqa: E402
    PAPER_TABLE3,
    StudySettings,
    exo_for_person,
    measured_swivel_source,
    reduction_pct,
    simulate_trial,
    summarize,
    support_gains,
)

TASK_LETTERS = "FADC"


def _trial_range(text: str) -> list[int]:
    """"2-5" or "2,3" -> [2, 3, 4, 5] / [2, 3]."""
    try:
        if "-" in text:
            a, b = (int(x) for x in text.split("-"))
            return list(range(a, b + 1))
        return [int(x) for x in text.split(",")]
    except ValueError as err:
        raise InvalidInputError(f"--trials must be like 2-5 or 2,3, got {text!r}",
                                name="trials", value=text) from err


def _swivel_gains(text: str) -> tuple[float, float]:
    """"400/40" -> (400.0, 40.0)."""
    try:
        kp, kd = (float(x) for x in text.split("/"))
        if not (kp >= 0.0 and kd >= 0.0):
            raise ValueError(text)
    except ValueError as err:
        raise InvalidInputError("--swivel-gains must be k_p/k_d, both >= 0 (e.g. 0/10), "
                                f"got {text!r}",
                                name="swivel_gains", value=text) from err
    return kp, kd


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="folder laid out like shared/data/ue_adl")
    p.add_argument("--participant", required=True, help="participant id, e.g. ADL007")
    p.add_argument("--tasks", default=TASK_LETTERS, help="task letters (default FADC)")
    p.add_argument("--trials", default="2-5", help="scored trials (default 2-5)")
    p.add_argument("--calibration-trial", type=int, default=1,
                   help="trial the paper's estimator is fitted on (default 1, never scored)")
    p.add_argument("--estimator", default="default",
                   help="name for exo_ctrl.load_estimator (the 'default' condition)")
    p.add_argument("--default-fit", choices=("shipped", "loo"), default="shipped",
                   help="default condition: the shipped model, or its contender refitted "
                        "without this participant (leave-one-out)")
    p.add_argument("--loo-contender", default="gbm+offset",
                   help="contender refitted for --default-fit loo")
    p.add_argument("--conditions", default="paper,default,ideal",
                   help="supported conditions to run (transparent always runs)")
    p.add_argument("--laws", default="null_space,joint_pd",
                   help="support laws, comma-separated (first is the headline)")
    p.add_argument("--stiffness-scales", default="1",
                   help="strap stiffness factors: the first for the main table, the others a "
                        "sweep of every condition (first law) (default 1)")
    p.add_argument("--sweep-trials", default=None,
                   help="trials of the sweep runs (default: --trials)")
    p.add_argument("--force-gain", type=float, default=1.0,
                   help="cuff force feedback k_f (0: compensation only, the paper's baseline)")
    p.add_argument("--swivel-gains", default="0/10",
                   help="support stiffness/damping k_p/k_d [1/s^2, 1/s] (default 0/10, "
                        "interaction.study.support_gains)")
    p.add_argument("--max-duration-s", type=float, default=None,
                   help="simulate at most this much of each trial [s]")
    p.add_argument("--no-shoulder-motion", action="store_true",
                   help="pin the person's shoulder at its mean (d = 0)")
    p.add_argument("--ideal-plant", action="store_true",
                   help="plant = the controller's model (no rotor inertia, noise, delay)")
    p.add_argument("--json", type=Path, help="write the results here")
    p.add_argument("--plots", type=Path, help="folder for cuff-force plots (PNG)")
    return p


def _load_default(args: argparse.Namespace, arm: Any, anthro: Any) -> tuple[Any | None, str]:
    """The 'default' condition's estimator, adapted to this person, or None and why not.

    ``--default-fit shipped``: exo_ctrl.load_estimator(NAME) as shipped (fitted on every
    participant, this one included: said in the note); ``--default-fit loo``: the
    contender ``--loo-contender`` fitted here on the other participants only. Either is
    adapted to the person (U, L, height, weight) and, if it calibrates, to the
    calibration trial's frames.
    """
    import exo_ctrl

    loader = getattr(exo_ctrl, "load_estimator", None)
    if loader is None:
        return None, ("exo_ctrl.load_estimator is not on this branch (issue 12 has not landed): "
                      "the 'default' condition is skipped")
    from exo_ctrl.estimation.dataset import Person, load_swivel_dataset

    person = Person(args.participant, arm.upper_arm_length, arm.forearm_length,
                    anthro.height, anthro.body_mass)
    data = Path(args.data)
    if args.default_fit == "loo":
        from exo_ctrl.estimation.registry import make_contender

        others = sorted(p.name for p in data.iterdir() if p.is_dir()
                        and p.name != args.participant and (p / f"{p.name}_static.csv").exists())
        train = load_swivel_dataset(data, others, "right", progress=True)
        model = make_contender(args.loo_contender).fit(train)
        note = (f"{args.loo_contender} fitted here on {others} (leave-one-out: "
                f"{args.participant} held out)")
    else:
        model = loader(args.estimator)
        note = (f"exo_ctrl.load_estimator({args.estimator!r}) as shipped (fitted on all "
                f"participants, {args.participant} included)")
    calib = None
    if getattr(model, "uses_calibration", False):
        ds = load_swivel_dataset(data, [args.participant], "right")
        calib = ds.subset(ds.trial == args.calibration_trial)
        note += f"; calibrated on trial {args.calibration_trial} ({calib.n} frames)"
    return model.adapt(person, calib), note


def _fit_paper(arm: Any, loaded: list[Any], side: str) -> tuple[Any, str]:
    """The paper's estimator (Po and W) fitted on the calibration trials of this person."""
    from exo_ctrl.estimation.estimator import SwivelEstimator
    from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame

    parts = []
    for lt in loaded:
        fr = to_arm_frame(lt.arm, arm)
        h = human_joint_angles(arm, fr)
        ok = fr.valid & h.solved & ~fr.ill_conditioned
        parts.append((fr.p_world_shoulder[ok], fr.p_world_elbow[ok], fr.p_world_wrist[ok],
                      fr.p_world_chest[ok], h.q[ok, 4:7]))
    S, E, W, C, TH = (np.concatenate([p[i] for p in parts]) for i in range(5))
    kw = {"upper_arm_length": arm.upper_arm_length, "forearm_length": arm.forearm_length,
          "down": tuple(arm.down), "side": side}
    try:
        est, rep = SwivelEstimator.fit(S, E, W, C, TH, **kw)
        note = f"phi_ref + delta_phi fitted on {S.shape[0]} calibration frames"
    except InvalidInputError as err:
        est, rep = SwivelEstimator.fit(S, E, W, C, None, **kw)
        note = f"phi_ref only ({err}); fitted on {S.shape[0]} calibration frames"
    return est, note + f", calibration MAE {math.degrees(rep.phi_fin_mae):.2f} deg"


def _table(summary: dict[str, Any], tasks: str, law: str, have_default: bool) -> str:
    names = ["paper", "default", "ideal"] if have_default else ["paper", "ideal"]
    head = (f"{'task':<6}{'paper w/o':>10}{'with':>8}{'red%':>7} | {'transp. J':>10}"
            + "".join(f"{n + ' J':>11}{'red%':>7}" for n in names))
    lines = [f"support law: {law}", head, "-" * len(head)]
    rows = list(tasks) + ["all"]
    for t in rows:
        if t == "all":
            pw, pf, pr = (PAPER_TABLE3["overall_without_J"], PAPER_TABLE3["overall_with_J"],
                          PAPER_TABLE3["overall_reduction_pct"])
            e0 = summary["transparent"]["energy_J"]
        else:
            pw, pf, pr = (PAPER_TABLE3["without_J"][t], PAPER_TABLE3["with_J"][t],
                          PAPER_TABLE3["reduction_pct"][t])
            e0 = summary["transparent"]["per_task"][t]["energy_J"]
        line = f"{t:<6}{pw:>10.2f}{pf:>8.2f}{pr:>7.1f} | {e0:>10.3f}"
        for n in names:
            key = f"{n}/{law}"
            if key not in summary:
                line += f"{'-':>11}{'-':>7}"
                continue
            e = (summary[key]["energy_J"] if t == "all"
                 else summary[key]["per_task"][t]["energy_J"])
            r = reduction_pct(summary, key, None if t == "all" else t)
            line += f"{e:>11.3f}{(r if r is not None else math.nan):>7.1f}"
        lines.append(line)
    return "\n".join(lines)


def _plot(folder: Path, traces: dict[str, dict[str, Any]]) -> list[str]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover
        raise SystemExit("--plots needs matplotlib: pip install matplotlib") from err
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for label, by_cond in traces.items():
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for cond, (t, F) in by_cond.items():
            for c, ax in enumerate(axes):
                ax.plot(t, F[:, c], label=cond, lw=1)
        for ax, name in zip(axes, ("upper-arm cuff", "forearm cuff", "handle"), strict=True):
            ax.set_ylabel(f"|F| {name} [N]")
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(f"{label}: cuff forces")
        path = folder / f"cuff_forces_{label}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(str(path))
    return out


def _per_frame_model(est: Any) -> bool:
    """Whether ``est.predict_one`` takes the benchmark's (p_shoulder, p_wrist, R_hand, ...)."""
    import inspect

    try:
        return "R_hand" in inspect.signature(est.predict_one).parameters
    except (TypeError, ValueError):
        return False


def _run_conditions(arm: Any, person: Any, motions: list[Any], sources: dict[str, Any],
                    laws: list[str], settings: StudySettings, desc: str, wanted: list[str],
                    traces: dict[str, dict[str, Any]] | None) -> list[Any]:
    from tqdm import tqdm

    jobs = [(m, "transparent", "null_space") for m in motions]
    for law in laws:
        for name in ("paper", "default", "ideal"):
            if name in wanted and (name in sources or name == "ideal"):
                jobs += [(m, name, law) for m in motions]
    outcomes = []
    bar = tqdm(total=sum(m.motion.duration for m, *_ in jobs), desc=desc, unit="sim s",
               bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]")
    for m, name, law in jobs:
        if name == "transparent":
            src = None
        elif name == "ideal":
            src = measured_swivel_source(m.motion, arm)
        elif _per_frame_model(sources[name]):
            src = ModelSwivel(sources[name], tuple(m.p_world_chest.tolist()),
                              tuple(map(tuple, np.asarray(arm.T_world_tool0)[:3, :3].T)))
        else:
            src = EstimatorSwivel(sources[name], tuple(m.p_world_chest.tolist()))
        o, res = simulate_trial(arm, person, m, name, src, law=law, settings=settings)
        outcomes.append(o)
        if traces is not None and m.label in traces:
            key = name if src is None else f"{name}/{law}"
            traces[m.label][key] = (res.t, np.linalg.norm(res.cuff_wrench_world[:, :, :3],
                                                          axis=2))
        bar.update(m.motion.duration)
    bar.close()
    return outcomes


def _main(argv: list[str] | None) -> int:
    from exo_ctrl.arm import load_arm
    from exo_ctrl.interaction.recording import trial_motion
    from exo_ctrl.mocap.ue_adl import load_participant_arm

    args = build_parser().parse_args(argv)
    gains = support_gains(*_swivel_gains(args.swivel_gains))  # bad gains fail before any work
    tasks = "".join(t for t in args.tasks.upper() if t in TASK_LETTERS)
    if not tasks:
        raise InvalidInputError(f"--tasks must contain some of {TASK_LETTERS}", name="tasks",
                                value=args.tasks)
    scored = _trial_range(args.trials)
    sweep_trials = scored if args.sweep_trials is None else _trial_range(args.sweep_trials)
    if args.calibration_trial in scored:
        raise InvalidInputError("the calibration trial must not be scored", name="trials",
                                value=args.trials)
    laws = [x.strip() for x in args.laws.split(",") if x.strip()]
    scales = [float(x) for x in args.stiffness_scales.split(",")]
    side = "right"
    data = Path(args.data)
    pa = load_participant_arm(data, args.participant, side, tasks=list(tasks),
                              trials=sorted(set(scored) | {args.calibration_trial}),
                              progress=True)
    U, L = pa.lengths.upper_arm_length, pa.lengths.forearm_length
    arm = load_arm(side=side, upper_arm_length=U, forearm_length=L)
    anthro = read_anthropometry(str(data / "participants.csv"), args.participant)
    person = person_arm(arm, anthro)
    calib = [lt for lt in pa.trials if lt.trial.number == args.calibration_trial]
    sources: dict[str, Any] = {}
    notes: dict[str, str] = {}
    if calib:
        sources["paper"], notes["paper"] = _fit_paper(arm, calib, side)
    else:
        notes["paper"] = f"no calibration trial {args.calibration_trial}: skipped"
    if "default" in args.conditions:
        default, notes["default"] = _load_default(args, arm, anthro)
    else:
        default, notes["default"] = None, "not requested (--conditions)"
    if default is not None:
        sources["default"] = default
    for k, v in notes.items():
        print(f"{k}: {v}", file=sys.stderr)
    motions = []
    for lt in pa.trials:
        if lt.trial.number not in scored:
            continue
        m = trial_motion(person, arm, lt, shoulder_motion=not args.no_shoulder_motion)
        if args.max_duration_s is not None and m.motion.duration > args.max_duration_s:
            from dataclasses import replace

            m = replace(m, motion=m.motion.truncated(args.max_duration_s))
        motions.append(m)
    exo, widened = exo_for_person(arm, [m.motion for m in motions])
    if widened:
        print("exoskeleton range widened to the person's motion: " + ", ".join(
            f"{k} [{math.degrees(a):.0f}, {math.degrees(b):.0f}] deg"
            for k, (a, b) in widened.items()), file=sys.stderr)
    settings = StudySettings(strap=StrapParameters().scaled(scales[0]),
                             force=ForceFeedbackGains(args.force_gain),
                             gains=gains, realistic_plant=not args.ideal_plant)
    traces: dict[str, dict[str, Any]] = {}
    if args.plots is not None:
        for t in tasks:
            first = next((m for m in motions if m.task == t), None)
            if first is not None:
                traces[first.label] = {}
    t0 = time.perf_counter()
    wanted = [x.strip() for x in args.conditions.split(",") if x.strip()]
    outcomes = _run_conditions(exo, person, motions, sources, laws, settings, "conditions",
                               wanted,
                               traces if args.plots is not None else None)
    wall = time.perf_counter() - t0
    summary = summarize(outcomes, tasks)
    for law in laws:
        print(_table(summary, tasks, law, "default" in sources))
        print()
    sim_s = sum(o.simulated for o in outcomes)
    wall_s = sum(o.wall for o in outcomes)
    bal = max(o.balance for o in outcomes)
    print(f"energy balance: max relative residual {bal:.2e}; "
          f"{wall_s / sim_s:.2f} s wall per simulated second at 1 kHz "
          f"({sim_s:.0f} sim s in {wall:.0f} s)")
    head = laws[0]
    for key in ["transparent"] + [f"{n}/{head}" for n in ("paper", "default", "ideal")]:
        if key in summary:
            s = summary[key]
            print(f"{key:<22} peak cuff force [N] {np.round(s['peak_force_N'], 1).tolist()}  "
                  f"person torque RMS [N m] {np.round(s['person_torque_rms_Nm'], 2).tolist()}  "
                  f"swivel error RMS {s['swivel_error_rms_deg']:.2f} deg")
    sweep: dict[str, Any] = {}
    others = scales[1:]
    if others:
        sweep_motions = [m for m in motions if m.number in sweep_trials]
        for s in others:
            st = StudySettings(strap=StrapParameters().scaled(s), force=settings.force,
                               gains=settings.gains, realistic_plant=settings.realistic_plant)
            oc = _run_conditions(exo, person, sweep_motions, sources, [head], st,
                                 f"stiffness x{s:g}", wanted, None)
            sm = summarize(oc, tasks)
            sweep[f"{s:g}"] = {"energy_J": {k: v["energy_J"] for k, v in sm.items()},
                               "reduction_pct": {n: reduction_pct(sm, f"{n}/{head}")
                                                 for n in ("paper", "default", "ideal")},
                               "max_balance_residual": max(o.balance for o in oc),
                               "trials": sorted({m.label for m in sweep_motions})}
            r = sweep[f"{s:g}"]["reduction_pct"]
            print(f"stiffness x{s:g}: " + ", ".join(
                f"{n} {v:.1f} %" if v is not None else f"{n} -" for n, v in r.items()))
    plots = _plot(args.plots, traces) if args.plots is not None else []
    if args.json is not None:
        conditions = {"transparent": summary["transparent"]}
        by_law = {law: {n: summary.get(f"{n}/{law}") for n in ("paper", "default", "ideal")}
                  for law in laws}
        for n in ("paper", "default", "ideal"):
            if f"{n}/{head}" in summary:
                conditions[n] = summary[f"{n}/{head}"]
        doc = {
            "participant": args.participant, "tasks": tasks, "trials": scored,
            "headline_law": head,
            "conditions": conditions, "conditions_by_law": by_law,
            "reduction_pct": {n: reduction_pct(summary, f"{n}/{head}")
                              for n in ("paper", "default", "ideal")},
            "reduction_pct_by_law": {law: {n: reduction_pct(summary, f"{n}/{law}")
                                           for n in ("paper", "default", "ideal")}
                                     for law in laws},
            "reduction_pct_per_task": {n: {t: reduction_pct(summary, f"{n}/{head}", t)
                                           for t in tasks} for n in ("paper", "default",
                                                                     "ideal")},
            "energy_balance": {"max_rel_residual": bal},
            "timing": {"wall_per_sim_second": wall_s / sim_s, "simulated_s": sim_s},
            "paper_table3": PAPER_TABLE3,
            "sweep": sweep,
            "trials_detail": [o.__dict__ for o in outcomes],
            "shoulder": {m.label: {"excursion_m": m.shoulder_excursion,
                                   "rms_m": m.shoulder_rms} for m in motions},
            "plots": plots,
            "params": {
                "anthropometry": anthro.__dict__, "segment_masses_kg": person.segment_masses,
                "upper_arm_length_m": U, "forearm_length_m": L,
                "strap": StrapParameters().__dict__, "stiffness_scales": scales,
                "main_table_stiffness_scale": scales[0],
                "force_feedback": settings.force.__dict__,
                "controller_gains": settings.gains.__dict__,
                "safety": settings.safety.__dict__,
                "plant": (PlantParameters.ideal(arm) if args.ideal_plant
                          else PlantParameters.realistic(arm)).to_dict(),
                "shoulder_motion": not args.no_shoulder_motion,
                "exo_range_widened_rad": widened,
                "estimators": notes, "laws": laws,
            },
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1, default=float))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point: see the module docstring."""
    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
