"""Soak the swivel controller: a long free-hand run with random swivel targets and sensor noise.

The controller (:class:`exo_ctrl.control.SwivelController`, default gains, feasible
clamp) runs at 1 kHz on the simulated UL-EXO7 (Pinocchio ABA, RK4, URDF friction,
mechanical end stops unless ``--no-end-stops``) from the mid-range pose. By default
nobody holds the hand (``--wearer`` puts a wearer's hand on it, held where it
starts): nothing but the controller keeps the hand and elbow in check. The swivel
target is redrawn uniformly in [-pi, pi) every 0.2-2 s (uniform); the controller
sees the joint positions with Gaussian noise N(0, ``--noise-rad``^2) and the true
joint velocities (plus N(0, ``--velocity-noise``^2) if given).

Reported: the fraction of steps in a fault hold (HOLDING), of steps stopping after an
over-speed, the largest excursion past a joint limit [rad], the peak joint speed as a
multiple of its velocity limit, the controller step time (median, p99, p99.9, max;
only the ``step`` call, after 10 warm-up steps; wall clock, and the thread's CPU time,
which a loaded machine disturbs less), the process memory (RSS, and tracemalloc with
``--tracemalloc``) sampled along the run with the same figures per stretch between
samples, and the count of every status flag. The
goals of issue 15: never more than 0.05 rad past a limit, never above 1.5 x a velocity
limit, in a fault hold less than 1 % of the time, memory flat. Exit status 1 when a
goal is missed.

    python scripts/soak_control.py --steps 1000000 --json soak.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import exo_ctrl  # noqa: E402
from exo_ctrl.control import ControlFlag, SwivelContext, SwivelController  # noqa: E402
from exo_ctrl.exceptions import InvalidInputError  # noqa: E402
from exo_ctrl.simulation import FixedPose, Simulator, WearerModel  # noqa: E402

DT = 1e-3
#: The goals of issue 15 for the free-hand soak.
MAX_LIMIT_EXCESS_RAD = 0.05
MAX_SPEED_RATIO = 1.5
MAX_HOLD_FRACTION = 0.01
#: RSS growth from the first to the last sample counted as "flat" [MiB].
MAX_RSS_GROWTH_MIB = 16.0
#: Steps left out of the step-time percentiles (compilation, cold caches).
WARMUP_STEPS = 10


class RandomSwivelTargets:
    """A swivel source whose target jumps to a uniform angle in [-pi, pi) every 0.2-2 s.

    Args:
        rng: The generator of the targets and of the hold times.
        hold_s: (shortest, longest) time between two draws [s].
    """

    def __init__(self, rng: np.random.Generator, hold_s: tuple[float, float] = (0.2, 2.0)
                 ) -> None:
        self.rng = rng
        self.hold_s = hold_s
        self.next_t = -math.inf
        self.phi = 0.0
        self.draws = 0

    def __call__(self, ctx: SwivelContext) -> float:
        """The current target [rad]; a new one once its hold time has passed."""
        if ctx.t >= self.next_t:
            self.phi = float(self.rng.uniform(-math.pi, math.pi))
            self.next_t = ctx.t + float(self.rng.uniform(*self.hold_s))
            self.draws += 1
        return self.phi


def _rss_mib() -> float:
    """Resident set size of this process [MiB] (Linux /proc; else the peak from getrusage)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _flag_names(flags: int) -> list[str]:
    return [f.name for f in ControlFlag if f.value and flags & f.value and f.name]


def soak(steps: int, *, seed: int = 0, noise_rad: float = 1e-4, velocity_noise: float = 0.0,
         wearer: bool = False, end_stops: bool = True, trace_memory: bool = False,
         memory_samples: int = 20, progress: bool = True,
         checkpoint: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run the soak and return its figures (see the module docstring).

    ``checkpoint``, if given, receives the figures so far (``partial`` True) at every
    memory sample, so that an interrupted long run keeps them.
    """
    rng = np.random.default_rng(seed)
    arm = exo_ctrl.load_arm()
    source = RandomSwivelTargets(np.random.default_rng(seed + 1))
    ctl = SwivelController(arm, source, dt=DT)
    q0 = arm.neutral()
    hand = None
    if wearer:
        hand = WearerModel(FixedPose(exo_ctrl.forward_kinematics(arm, q0)))
    sim = Simulator(arm, dt=DT, wearer=hand, **({} if end_stops else {"end_stops": None}))
    sim.reset(q0)
    lower, upper, vlim = arm.lower, arm.upper, arm.velocity_limit
    holding, over_speed = int(ControlFlag.HOLDING), int(getattr(ControlFlag, "OVER_SPEED", 0))
    braked = int(getattr(ControlFlag, "SPEED_LIMITED", 0))
    soft, singular = int(ControlFlag.SOFT_STOP), int(ControlFlag.SINGULAR)
    win = {"holding": 0, "braked": 0, "soft_stop": 0, "singular": 0, "steps": 0,
           "speed": 0.0, "excess": 0.0}
    # written through now, so that their pages are resident before the first memory sample
    # (an np.empty array's pages would be touched one by one and look like a leak of
    # 16 bytes a step)
    step_ns = np.full(steps, -1, dtype=np.int64)
    cpu_ns = np.full(steps, -1, dtype=np.int64)
    flag_counts: dict[int, int] = {}
    n_hold = n_stop = hold_runs = 0
    longest_hold = run = 0
    excess = -math.inf
    speed = 0.0
    worst_excess_joint = worst_speed_joint = -1
    t_excess = t_speed = 0.0
    memory: list[dict[str, float]] = []
    every = max(1, steps // max(1, memory_samples))
    if trace_memory:
        tracemalloc.start()
    it: Any = range(steps)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="soak", unit="step", mininterval=1.0, smoothing=0.05)
    noise = rng.normal(0.0, noise_rad, size=(4096, 7)) if noise_rad > 0.0 else np.zeros((1, 7))
    wall0 = time.perf_counter()

    def report(done: int) -> dict[str, Any]:
        # the first steps compile and warm caches (numba, Pinocchio): reported apart
        warm = min(WARMUP_STEPS, done - 1)
        us = step_ns[warm:done] / 1e3
        cpu_us = cpu_ns[warm:done] / 1e3
        per_flag: dict[str, int] = {}
        for flags, count in flag_counts.items():
            for name in _flag_names(flags):
                per_flag[name] = per_flag.get(name, 0) + count
        rss = [m["rss_mib"] for m in memory]
        # growth over the second half: the first samples include caches warming up
        half = rss[len(rss) // 2:] if len(rss) > 1 else rss
        return {
            "steps": done, "steps_requested": steps, "partial": done < steps,
            "simulated_s": done * DT, "seed": seed, "noise_rad": noise_rad,
            "velocity_noise_rad_s": velocity_noise, "wearer": wearer, "end_stops": end_stops,
            "target_draws": source.draws,
            "hold_fraction": n_hold / done, "hold_episodes": hold_runs,
            "longest_hold_s": longest_hold * DT,
            "over_speed_fraction": n_stop / done,
            "limit_excess_rad": max(excess, 0.0), "limit_excess_joint": worst_excess_joint + 1,
            "limit_excess_t_s": t_excess,
            "peak_speed_ratio": speed, "peak_speed_joint": worst_speed_joint + 1,
            "peak_speed_t_s": t_speed,
            "step_us": _percentiles(us),
            "step_cpu_us": _percentiles(cpu_us),
            "warmup_steps": warm, "first_step_us": float(step_ns[0] / 1e3),
            "memory": list(memory),
            "rss_growth_mib": (rss[-1] - rss[0]) if rss else 0.0,
            "rss_growth_second_half_mib": (half[-1] - half[0]) if half else 0.0,
            "flag_counts": dict(sorted(per_flag.items(), key=lambda kv: -kv[1])),
            "wall_time_s": time.perf_counter() - wall0,
        }

    perf, cpu = time.perf_counter_ns, time.thread_time_ns
    for k in it:
        if k % 4096 == 0 and noise_rad > 0.0:
            noise = rng.normal(0.0, noise_rad, size=(4096, 7))
        q = sim.q + noise[k % len(noise)]
        v = sim.v + rng.normal(0.0, velocity_noise, 7) if velocity_noise > 0.0 else sim.v.copy()
        c0, t0 = cpu(), perf()
        tau, status = ctl.step(q, v, sim.t)
        step_ns[k] = perf() - t0
        cpu_ns[k] = cpu() - c0
        flags = int(status.flags)
        flag_counts[flags] = flag_counts.get(flags, 0) + 1
        if flags & holding:
            n_hold += 1
            run += 1
            if run == 1:
                hold_runs += 1
            longest_hold = max(longest_hold, run)
        else:
            run = 0
        if flags & over_speed:
            n_stop += 1
        win["steps"] += 1
        win["holding"] += bool(flags & holding)
        win["braked"] += bool(flags & braked)
        win["soft_stop"] += bool(flags & soft)
        win["singular"] += bool(flags & singular)
        sim.step(tau)
        qs, vs = sim.q, sim.v
        e = np.maximum(lower - qs, qs - upper)
        j = int(np.argmax(e))
        win["excess"] = max(win["excess"], float(e[j]))
        if e[j] > excess:
            excess, worst_excess_joint, t_excess = float(e[j]), j, sim.t
        r = np.abs(vs) / vlim
        j = int(np.argmax(r))
        win["speed"] = max(win["speed"], float(r[j]))
        if r[j] > speed:
            speed, worst_speed_joint, t_speed = float(r[j]), j, sim.t
        if k % every == 0 or k == steps - 1:
            m = max(win["steps"], 1)
            sample = {"step": k + 1, "rss_mib": _rss_mib(),
                      "hold_fraction": win["holding"] / m,
                      "speed_limited_fraction": win["braked"] / m,
                      "soft_stop_fraction": win["soft_stop"] / m,
                      "singular_fraction": win["singular"] / m,
                      "peak_speed_ratio": win["speed"], "limit_excess_rad": max(win["excess"], 0.0)}
            win = {"holding": 0, "braked": 0, "soft_stop": 0, "singular": 0, "steps": 0,
                   "speed": 0.0, "excess": 0.0}
            if checkpoint is not None and k < steps - 1:
                checkpoint(report(k + 1))
            if trace_memory:
                sample["traced_mib"] = tracemalloc.get_traced_memory()[0] / 2**20
            memory.append(sample)
    if trace_memory:
        tracemalloc.stop()
    return report(steps)


def _percentiles(x: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)),
            "p99.9": float(np.percentile(x, 99.9)), "max": float(x.max()),
            "mean": float(x.mean())}


def goals(report: dict[str, Any]) -> dict[str, bool]:
    """Which of the issue's goals the soak met."""
    return {
        "limit_excess": report["limit_excess_rad"] <= MAX_LIMIT_EXCESS_RAD,
        "peak_speed": report["peak_speed_ratio"] <= MAX_SPEED_RATIO,
        "hold_fraction": report["hold_fraction"] < MAX_HOLD_FRACTION,
        "memory_flat": report["rss_growth_second_half_mib"] <= MAX_RSS_GROWTH_MIB,
    }


def table(report: dict[str, Any]) -> str:
    """The soak's figures as a text table."""
    ok = goals(report)
    s, c = report["step_us"], report["step_cpu_us"]
    mem = report["memory"]
    rows = [
        ("steps (simulated time)", f"{report['steps']:,d} ({report['simulated_s']:g} s)", "", ""),
        ("target draws", f"{report['target_draws']:,d}", "", ""),
        ("fault hold (HOLDING) fraction", f"{100 * report['hold_fraction']:.3f} %", "< 1 %",
         ok["hold_fraction"]),
        ("  of which over-speed stop", f"{100 * report['over_speed_fraction']:.3f} %", "", ""),
        ("  hold episodes, longest", f"{report['hold_episodes']:,d}, "
         f"{report['longest_hold_s']:.3f} s", "", ""),
        ("largest excursion past a limit", f"{report['limit_excess_rad']:.4f} rad "
         f"(joint {report['limit_excess_joint']})", "<= 0.05 rad", ok["limit_excess"]),
        ("peak speed / velocity limit", f"{report['peak_speed_ratio']:.3f} "
         f"(joint {report['peak_speed_joint']})", "<= 1.5", ok["peak_speed"]),
        ("step time median / p99 / p99.9 / max",
         f"{s['median']:.0f} / {s['p99']:.0f} / {s['p99.9']:.0f} / {s['max']:.0f} us", "", ""),
        ("  CPU time of the step (same)",
         f"{c['median']:.0f} / {c['p99']:.0f} / {c['p99.9']:.0f} / {c['max']:.0f} us", "", ""),
        ("RSS first / last sample",
         f"{mem[0]['rss_mib']:.1f} / {mem[-1]['rss_mib']:.1f} MiB" if mem else "-",
         "flat", ok["memory_flat"]),
    ]
    if mem and "traced_mib" in mem[0]:
        rows.append(("tracemalloc first / last sample",
                     f"{mem[0]['traced_mib']:.2f} / {mem[-1]['traced_mib']:.2f} MiB", "", ""))
    head = f"{'figure':<40} {'value':>34}  {'goal':<12} ok"
    lines = [head, "-" * len(head)]
    for name, val, goal, good in rows:
        mark = "" if goal == "" else ("yes" if good else "NO")
        lines.append(f"{name:<40} {val:>34}  {goal:<12} {mark}")
    flags = ", ".join(f"{k} {v:,d}" for k, v in report["flag_counts"].items())
    lines.append(f"\nstatus flags (steps): {flags or 'none'}")
    return "\n".join(lines)


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000,
                        help="control periods of 1 ms (default 10^6, about 1000 s simulated)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise-rad", type=float, default=1e-4,
                        help="standard deviation of the joint-position noise [rad]")
    parser.add_argument("--velocity-noise", type=float, default=0.0,
                        help="standard deviation of the joint-velocity noise [rad/s]")
    parser.add_argument("--wearer", action="store_true",
                        help="a wearer holds the hand where it starts (spring-damper)")
    parser.add_argument("--no-end-stops", action="store_true",
                        help="a plant without mechanical end stops (joints run past their "
                        "limits freely; the issue's original setting)")
    parser.add_argument("--tracemalloc", action="store_true",
                        help="also trace Python allocations (slows the run)")
    parser.add_argument("--memory-samples", type=int, default=20,
                        help="memory samples along the run")
    parser.add_argument("--json", type=Path, help="write the figures as JSON here (also the "
                        "figures so far at every memory sample, marked partial)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.steps < 1:
        raise InvalidInputError(f"--steps must be >= 1, got {args.steps}", name="steps",
                                value=args.steps)
    if args.seed < 0:
        raise InvalidInputError(f"--seed must be >= 0, got {args.seed}", name="seed",
                                value=args.seed)
    for name in ("noise_rad", "velocity_noise"):
        x = getattr(args, name)
        if not (math.isfinite(x) and 0.0 <= x <= 1.0):
            raise InvalidInputError(f"--{name.replace('_', '-')} must be in [0, 1], got {x}",
                                    name=name, value=x)
    if args.memory_samples < 1:
        raise InvalidInputError(f"--memory-samples must be >= 1, got {args.memory_samples}",
                                name="memory_samples", value=args.memory_samples)
    if args.json is not None and args.json.is_dir():
        raise InvalidInputError(f"--json {args.json} is a directory; give a file path",
                                name="json", value=str(args.json))
    def write(report: dict[str, Any]) -> None:
        if "hold_fraction" in report:
            report["goals"] = goals(report)
        if args.json is None:
            return
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(report, indent=2))
        except OSError as err:
            raise InvalidInputError(f"cannot write --json {args.json}: {err.strerror}",
                                    name="json", value=str(args.json)) from err

    if args.json is not None:
        write({"steps": 0, "partial": True})  # an unwritable path fails now, not at the end
    report = soak(args.steps, seed=args.seed, noise_rad=args.noise_rad,
                  velocity_noise=args.velocity_noise, wearer=args.wearer,
                  end_stops=not args.no_end_stops,
                  trace_memory=args.tracemalloc, memory_samples=args.memory_samples,
                  progress=not args.no_progress, checkpoint=write)
    write(report)
    print(table(report))
    print(f"\n({report['wall_time_s']:.1f} s wall time)")
    return 0 if all(report["goals"].values()) else 1


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
