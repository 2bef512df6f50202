"""Show the feasible swivel arcs of every IK branch for one tool pose.

The pose is the forward kinematics of a configuration (given with --q, else drawn
at random inside the limits with --seed). Prints one row per branch (its feasible
arcs in degrees and their total length), and with --plots DIR draws each joint of
the branches that have feasible arcs over the swivel angle, with the joint limits
and the arcs shaded, from the IK sampled densely (an independent check of the arcs).

    python scripts/show_feasible_swivel.py --seed 3 --plots out/
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402
from exo_ctrl.ik.closed_form import BRANCHES, solve_ik_branches_batch  # noqa: E402


def _arc_text(arcs: tuple[tuple[float, float], ...]) -> str:
    if not arcs:
        return "none"
    return ", ".join(f"[{math.degrees(a):.3f}, {math.degrees(b):.3f}]" for a, b in arcs)


def _plot(arm: exo_ctrl.Arm, T: np.ndarray, result: exo_ctrl.ik.feasible.SwivelIntervals,
          phi0: float, samples: int, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit(f"--plots needs matplotlib ({err}); pip install matplotlib") from err
    labels = result.feasible_branches or (result.natural,)
    phi = np.linspace(-math.pi, math.pi, samples)
    q, valid = solve_ik_branches_batch(arm, np.broadcast_to(T, (samples, 4, 4)), phi)
    fig, axes = plt.subplots(7, len(labels), figsize=(max(6.0, 4.5 * len(labels)), 12),
                             sharex=True, squeeze=False)
    for col, label in enumerate(labels):
        b = BRANCHES.index(label)
        for j in range(7):
            ax = axes[j, col]
            y = np.where(valid[:, b], q[:, b, j], np.nan)
            y[1:][np.abs(np.diff(y)) > math.pi] = np.nan  # do not draw the 2 pi wraps
            ax.plot(np.degrees(phi), np.degrees(y), lw=1.0, color="C0")
            for lim in (arm.lower[j], arm.upper[j]):
                ax.axhline(math.degrees(lim), color="k", lw=0.8, ls="--")
            for a, e in result.intervals[label]:
                for shift in (-2 * math.pi, 0.0):
                    ax.axvspan(math.degrees(a + shift), math.degrees(e + shift), color="C2",
                               alpha=0.2, lw=0)
            ax.axvline(math.degrees(phi0), color="C3", lw=0.8)
            ax.set_xlim(-180, 180)
            if col == 0:
                ax.set_ylabel(f"{arm.joint_names[j]} [deg]", fontsize=7)
            if j == 0:
                ax.set_title(label, fontsize=9)
        axes[-1, col].set_xlabel("swivel angle [deg]")
    fig.suptitle("joint angles over the swivel angle (IK, sampled)\nlimits dashed, "
                 "feasible arcs shaded, the configuration's own swivel in red", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _main(argv: list[str] | None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--q", type=cli.real(-1e3, 1e3), nargs=7, metavar="RAD",
                        help="configuration [rad] whose tool pose is used")
    parser.add_argument("--seed", type=cli.integer(0, 2**32 - 1), default=0,
                        help="seed of the random configuration")
    parser.add_argument("--side", choices=("right", "left"), default="right")
    parser.add_argument("--samples", type=cli.integer(2, 10**7), default=3601,
                        help="swivel samples of the plot (IK reference)")
    parser.add_argument("--json", type=cli.output_file, help="write the arcs as JSON here")
    parser.add_argument("--plots", type=cli.output_dir,
                        help="write feasible_swivel.png into this folder")
    args = parser.parse_args(argv)

    arm = exo_ctrl.load_arm(side=args.side)
    if args.q is not None:
        q = np.array(args.q)
    else:
        q = arm.random_configurations(1, np.random.default_rng(args.seed))[0]
    T = exo_ctrl.forward_kinematics(arm, q)
    phi0 = float(exo_ctrl.swivel_angle(arm, q))
    result = exo_ctrl.feasible_swivel_intervals(arm, T)

    print(f"configuration [deg]: {np.round(np.degrees(q), 2).tolist()}; its swivel "
          f"{math.degrees(phi0):.3f} deg; natural branch: {result.natural}")
    head = f"{'branch':<26} {'q4 [deg]':>9} {'feasible [deg]':>15}  arcs [deg]"
    print(head)
    print("-" * len(head))
    for label in BRANCHES:
        q4 = result.q4[(BRANCHES.index(label) >> 1) & 1]
        print(f"{label:<26} {math.degrees(q4):9.3f} {math.degrees(result.measure(label)):15.3f}"
              f"  {_arc_text(result.intervals[label])}")
    if args.json:
        args.json.write_text(json.dumps({
            "q": q.tolist(), "swivel": phi0, "natural": result.natural,
            "intervals": {k: [list(a) for a in v] for k, v in result.intervals.items()}},
            indent=2))
    if args.plots:
        args.plots.mkdir(parents=True, exist_ok=True)
        _plot(arm, T, result, phi0, args.samples, args.plots / "feasible_swivel.png")
        print(f"wrote {args.plots / 'feasible_swivel.png'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error (bad file, bad pose, ...) exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
