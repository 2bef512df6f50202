"""Leave-one-participant-out benchmark of swivel estimators on UE-ADL recordings.

For each participant given: fit every contender on the other participants, adapt
it to the one left out and score |phi_measured - estimate| on its frames, in three
protocols: zero-shot (nothing from the new person but U, L, height, weight),
trial1 (trial 1 of each task may be used to adapt; trials 2-5 scored) and the
paper's first-fifth (the first fifth of each recording adapts; the rest scored).
Prints, per protocol, a table of every contender per task and overall (mean and
sd over participants); --json writes estimators.<name>.<protocol>.overall_mae_deg
and the same per task and per participant. --fit-out refits one contender on every
participant given and writes its JSON with how it was made (the shipped default is
made this way).

    python scripts/benchmark_estimators.py --data ../shared/data/ue_adl \\
        --participants ADL001 ADL002 ADL003 ADL004 ADL005 ADL006 ADL007 ADL008 --json loo.json
"""

from __future__ import annotations

import argparse
import datetime
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import exo_ctrl  # noqa: E402
from exo_ctrl.estimation.benchmark import run_loo, summarise  # noqa: E402
from exo_ctrl.estimation.dataset import (  # noqa: E402
    PROTOCOLS,
    SwivelDataset,
    load_swivel_dataset,
)
from exo_ctrl.estimation.registry import CONTENDERS, make_contender  # noqa: E402
from exo_ctrl.mocap.ue_adl import TASKS  # noqa: E402

TASK_KEYS = {"F": "forward_reach", "A": "reach_across", "D": "drinking", "C": "comb_hair"}


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data" / "ue_adl",
                   help="folder laid out like shared/data/ue_adl (default: %(default)s)")
    p.add_argument("--participants", nargs="+", required=True, metavar="ID",
                   help="participant ids (at least two)")
    p.add_argument("--side", choices=("right", "left"), default="right")
    p.add_argument("--estimators", nargs="+", default=list(CONTENDERS), metavar="NAME",
                   help=f"contenders (default: all): {', '.join(CONTENDERS)}")
    p.add_argument("--protocols", nargs="+", default=list(PROTOCOLS), choices=PROTOCOLS)
    p.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    p.add_argument("--plots", type=Path, default=None,
                   help="write a PNG bar chart per protocol into this folder")
    p.add_argument("--fit-out", type=Path, default=None, metavar="PATH",
                   help="refit --fit-name on every participant given and save it here")
    p.add_argument("--fit-name", default=None, metavar="NAME",
                   help="the contender to refit for --fit-out (default: the best trial1 one)")
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write the derived arrays under /tmp")
    return p


def _git_commit() -> str | None:
    try:
        r = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                           text=True, timeout=10, check=False)
    except OSError:
        return None
    return r.stdout.strip() or None


def _fmt(m: float, s: float) -> str:
    return "    n/a    " if math.isnan(m) else f"{m:5.2f}±{s:4.2f}"


def _table(results: dict[str, Any], protocol: str, tasks: list[str]) -> str:
    head = f"{'estimator':<24}" + "".join(f"{TASKS[t]:>15}" for t in tasks) + f"{'overall':>15}"
    lines = [head, "-" * len(head)]
    for name, res in results.items():
        r = res.get(protocol)
        if r is None:
            continue
        cells = "".join(f"{_fmt(r['per_task'][t]['mae_deg'], r['per_task'][t]['sd_deg']):>15}"
                        for t in tasks)
        lines.append(f"{name:<24}{cells}{_fmt(r['overall_mae_deg'], r['overall_sd_deg']):>15}")
    return "\n".join(lines)


def _per_participant_table(results: dict[str, Any], protocol: str, people: list[str]) -> str:
    head = f"{'estimator':<24}" + "".join(f"{p:>8}" for p in people)
    lines = [head, "-" * len(head)]
    for name, res in results.items():
        r = res.get(protocol)
        if r is None:
            continue
        lines.append(f"{name:<24}" + "".join(
            f"{r['per_participant'][p]['overall_mae_deg']:8.2f}" for p in people))
    return "\n".join(lines)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    from tqdm import tqdm

    for name in args.estimators:
        make_contender(name)  # unknown names fail before any work
    t0 = time.perf_counter()
    data = load_swivel_dataset(args.data, args.participants, args.side,
                               cache_dir=None if args.no_cache else
                               exo_ctrl.estimation.dataset.DEFAULT_CACHE_DIR, progress=True)
    tasks = [t for t in TASKS if np.any(data.task == t)]
    people = data.participants
    results: dict[str, Any] = {}
    timings: dict[str, float] = {}
    with tqdm(total=len(args.estimators) * len(people), desc="leave-one-out", unit="fold") as bar:
        for name in args.estimators:
            bar.set_postfix_str(name)
            t = time.perf_counter()
            scores = run_loo(data, CONTENDERS[name], args.protocols, progress=bar)
            results[name] = summarise(scores, tasks)
            timings[name] = time.perf_counter() - t
    print(f"\n{len(people)} participants ({', '.join(people)}), {args.side} arm, "
          f"{data.n} usable frames ({sum(data.dropped.values())} dropped: gaps, IK failures, "
          f"ill-conditioned swivel)")
    print("mean ± sd over the left-out participants of each one's mean |phi - estimate| [deg]")
    for proto in args.protocols:
        print(f"\n== {proto} ==")
        print(_table(results, proto, tasks))
    for proto in args.protocols:
        print(f"\n== {proto}: overall MAE [deg] per left-out participant ==")
        print(_per_participant_table(results, proto, people))
    elapsed = time.perf_counter() - t0
    print(f"\n{elapsed:.0f} s")

    out: dict[str, Any] = {
        "participants": people, "side": args.side, "frames": data.n,
        "dropped_frames": data.dropped, "protocols": list(args.protocols),
        "tasks": {t: TASK_KEYS[t] for t in tasks}, "exo_ctrl_version": exo_ctrl.__version__,
        "git_commit": _git_commit(), "elapsed_s": elapsed, "fit_and_score_s": timings,
        "estimators": {name: {proto: {
            "overall_mae_deg": r["overall_mae_deg"], "overall_sd_deg": r["overall_sd_deg"],
            "per_task": {TASK_KEYS[t]: v for t, v in r["per_task"].items()},
            "per_participant": {p: {"overall_mae_deg": v["overall_mae_deg"],
                                    "frames": v["frames"],
                                    "per_task": {TASK_KEYS[t]: x
                                                 for t, x in v["per_task"].items()}}
                                for p, v in r["per_participant"].items()}}
            for proto, r in res.items()} for name, res in results.items()},
    }
    if args.fit_out is not None:
        name = args.fit_name
        if name is None:
            ranked = sorted(results, key=lambda n: results[n].get("trial1", {}).get(
                "overall_mae_deg", math.inf))
            name = ranked[0]
        out["fitted"] = _fit_and_save(name, data, args, argv, results.get(name))
        print(f"{name} refitted on {len(people)} participants -> {args.fit_out}")
    if args.json is not None:
        import json

        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2, allow_nan=True) + "\n", encoding="utf-8")
    if args.plots is not None:
        _plots(args.plots, results, args.protocols)
    return 0


def _fit_and_save(name: str, data: SwivelDataset, args: argparse.Namespace,
                  argv: list[str] | None, loo: dict[str, Any] | None) -> dict[str, Any]:
    model = make_contender(name).fit(data)
    model.provenance = {
        "contender": name,
        "made_by": "scripts/benchmark_estimators.py " + " ".join(
            sys.argv[1:] if argv is None else argv),
        "data": f"UE-ADL ({args.data.name}), {args.side} arm, participants "
                f"{' '.join(data.participants)}, {data.n} frames",
        "exo_ctrl_version": exo_ctrl.__version__, "git_commit": _git_commit(),
        "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%MZ"),
        "leave_one_out_mae_deg": None if loo is None else {
            p: r["overall_mae_deg"] for p, r in loo.items()},
        "note": "call adapt(person, calibration_frames_or_None) before predict_one",
    }
    args.fit_out.parent.mkdir(parents=True, exist_ok=True)
    model.save(args.fit_out)
    return {"name": name, "path": str(args.fit_out)}


def _plots(folder: Path, results: dict[str, Any], protocols: list[str]) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit(f"--plots needs matplotlib (pip install matplotlib): {err}") from err
    folder.mkdir(parents=True, exist_ok=True)
    names = list(results)
    for proto in protocols:
        fig, ax = plt.subplots(figsize=(9, 4))
        m = [results[n][proto]["overall_mae_deg"] for n in names]
        s = [results[n][proto]["overall_sd_deg"] for n in names]
        ax.bar(range(len(names)), m, yerr=s, color="C0", capsize=3)
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
        ax.set_ylabel("MAE [deg], mean ± sd over participants")
        ax.set_title(f"leave-one-participant-out, {proto}")
        fig.tight_layout()
        fig.savefig(folder / f"loo_{proto}.png", dpi=120)
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
