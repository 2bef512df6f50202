"""Benchmarks of exo_ctrl, as ratios to a reference measured in the same run.

Every figure is printed beside its ratio to one Pinocchio ``forwardKinematics``
call on the same arm (and to a peer library where one is installed), measured
in this run: the machines are shared and noisy, so absolute times are only
indicative. Each ``scripts/benchmarks/bench_<topic>.py`` module contributes rows
through ``run(ctx)``; ``--only TOPIC`` runs one.

    python scripts/bench.py [--only ik] [--quick] [--json PATH]
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pinocchio as pin  # noqa: E402

sys.modules.setdefault("bench", sys.modules[__name__])

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402

BENCH_DIR = Path(__file__).resolve().parent / "benchmarks"


@dataclass
class Row:
    """One benchmark figure."""

    topic: str
    name: str
    value: float  # the figure, in ``unit``
    unit: str  # "us", "poses/s", "frames/s", ...
    ratio_fk: float | None = None  # time / one pin.forwardKinematics (None for rates)
    goal: str = ""
    note: str = ""


@dataclass
class Context:
    """What the benchmark modules share: the arm, the FK reference time, the rng."""

    arm: exo_ctrl.Arm
    fk_us: float
    rng: np.random.Generator
    quick: bool
    extras: dict = field(default_factory=dict)

    def ratio(self, us: float) -> float:
        """``us`` as a multiple of one Pinocchio forwardKinematics call."""
        return us / self.fk_us


def median_time_us(fn: Callable[[], object], *, repeat: int = 7, number: int | None = None,
                   budget_s: float = 0.2) -> float:
    """Median over ``repeat`` runs of the time per call of ``fn`` [us]."""
    if number is None:
        t0 = time.perf_counter()
        fn()
        dt = max(time.perf_counter() - t0, 1e-7)
        number = max(1, int(budget_s / dt / repeat))
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    return float(np.median(runs) * 1e6)


def reference_fk_us(arm: exo_ctrl.Arm, rng: np.random.Generator) -> float:
    """Median time of one ``pin.forwardKinematics`` call on ``arm`` [us]."""
    model, data = arm.model, arm.create_data()
    q = arm.random_configurations(1, rng)[0]
    return median_time_us(lambda: pin.forwardKinematics(model, data, q), budget_s=0.3)


def load_modules(only: str | None) -> list:
    mods = []
    for path in sorted(BENCH_DIR.glob("bench_*.py")):
        topic = path.stem.removeprefix("bench_")
        if only and topic != only:
            continue
        spec = importlib.util.spec_from_file_location(f"bench_{topic}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
        mods.append((topic, mod))
    return mods


def format_table(rows: list[Row], fk_us: float) -> str:
    lines = [f"reference: one pin.forwardKinematics = {fk_us:.3f} us", ""]
    head = f"{'topic':<10} {'figure':<52} {'value':>14} {'x FK':>9}  {'goal':<18} note"
    lines += [head, "-" * len(head)]
    for r in rows:
        val = f"{r.value:,.3f} {r.unit}" if r.value < 1e4 else f"{r.value:,.0f} {r.unit}"
        ratio = f"{r.ratio_fk:,.1f}" if r.ratio_fk is not None else "-"
        lines.append(f"{r.topic:<10} {r.name:<52} {val:>14} {ratio:>9}  {r.goal:<18} {r.note}")
    return "\n".join(lines)


def topics() -> list[str]:
    """The benchmark topics: the part after ``bench_`` of scripts/benchmarks/bench_*.py."""
    return [p.stem.removeprefix("bench_") for p in sorted(BENCH_DIR.glob("bench_*.py"))]


def _main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=topics(),
                        help="run one topic (the part after bench_ in the file name)")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke test")
    parser.add_argument("--json", type=cli.output_file, help="write the rows as JSON here")
    parser.add_argument("--seed", type=cli.integer(0, 2**32 - 1), default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    arm = exo_ctrl.load_arm()
    fk_us = reference_fk_us(arm, rng)
    ctx = Context(arm=arm, fk_us=fk_us, rng=rng, quick=args.quick)
    rows: list[Row] = []
    for topic, mod in load_modules(args.only):
        print(f"[bench] {topic} ...", file=sys.stderr, flush=True)
        rows += mod.run(ctx)
    print(format_table(rows, fk_us))
    if args.json:
        args.json.write_text(json.dumps({"fk_us": fk_us, "rows": [asdict(r) for r in rows]},
                                        indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; exit status 2 for a bad option or a project error."""
    return cli.run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
