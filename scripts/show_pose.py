"""Show an arm pose in meshcat with the elbow circle, swivel, head target and wrist ellipsoid.

The pose is joint angles (--q, degrees), a wrist-centre target and swivel angle
(--target X Y Z --swivel-deg PHI, solved by the closed-form IK; every branch is
shown, the ones not commanded as translucent ghosts, and the commanded branch's
feasible swivel arcs in green on the elbow circle), or a recording
(--trajectory FILE.npz, played as an animation). --html PATH writes a static,
self-contained page (viewer script and scene inlined; opens from file:// with no
network); --png PATH screenshots that page in headless Chromium. Without --html
or --png the viewer is served live on 127.0.0.1 and its URL printed.

    python scripts/show_pose.py --q 20 30 10 70 0 0 0 --html pose.html
    python scripts/show_pose.py --target 0.25 -0.2 -0.3 --swivel-deg -40 --html ik.html
    python scripts/show_pose.py --trajectory rec.npz            # live, Ctrl-C to stop

A trajectory file is a NumPy .npz with ``q`` (T, 7) [rad] (or, for measured joint
centres only, no q: the arm is hidden and the swivel drawn from the centres),
optionally ``t`` (T,) [s]
(or a scalar ``dt`` [s]; default 0.01 s), measured joint centres ``p_world_<name>``
(T, 3) [m] (e.g. p_world_shoulder, p_world_elbow, p_world_wrist; drawn beside the
model), a head target ``p_world_target`` (3,) or (T, 3) [m], and the subject's
segment lengths ``upper_arm_length`` and ``forearm_length`` [m] (the arm is scaled to
them; --upper-arm-m / --forearm-m override). The keys are the attribute names of
``exo_ctrl.mocap``'s ArmFrameTrajectory and HumanJointAngles (q), so a recording
saves with ``np.savez(path, q=angles.q, t=t, p_world_elbow=frames.p_world_elbow, ...)``.

The default head target Pm is 0.05 m behind, 0.15 m medial of and 0.25 m above the
shoulder centre (world x forward, y left, z up), a point near the wearer's head.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402
from exo_ctrl.exceptions import DataFormatError, InvalidInputError  # noqa: E402

#: Default head target relative to the shoulder centre [m]: behind, medial, above.
HEAD_BEHIND = 0.05
HEAD_MEDIAL = 0.15
HEAD_ABOVE = 0.25
DEFAULT_DT = 0.01  # [s] sample period of a trajectory without t or dt


def default_head_target(arm: exo_ctrl.Arm) -> np.ndarray:
    """Pm = S + (-0.05, +-0.15, 0.25) m: behind, medial (+y right arm, -y left), above."""
    medial = HEAD_MEDIAL if arm.side == "right" else -HEAD_MEDIAL
    return np.asarray(arm.p_world_shoulder) + np.array([-HEAD_BEHIND, medial, HEAD_ABOVE])


def tool_pose_for_wrist(arm: exo_ctrl.Arm, p_world_wrist: np.ndarray, swivel: float,
                        rpy_deg: list[float] | None) -> np.ndarray:
    """T_world_tool putting the wrist centre at ``p_world_wrist`` with a chosen orientation.

    The wrist centre is fixed in the tool frame (it lies on the three wrist axes), so
    the tool origin is W - R p_tool_wrist. R is given as roll-pitch-yaw angles [deg]
    (R = Rz(yaw) Ry(pitch) Rx(roll)), or by default the hand orientation with the three
    wrist joints at mid-range for the arm's natural branch at this wrist centre and swivel
    (the wrist joints do not move W, so they are free to choose).
    """
    import pinocchio as pin

    T0 = np.asarray(arm.T_world_tool0)
    p_tool_wrist = T0[:3, :3].T @ (np.asarray(arm.p_world_wrist0) - T0[:3, 3])

    def pose(R: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = p_world_wrist - R @ p_tool_wrist
        return T

    if rpy_deg is not None:
        return pose(pin.rpy.rpyToMatrix(*np.radians(rpy_deg)))
    q = np.array(exo_ctrl.solve_ik(arm, pose(T0[:3, :3]), swivel, respect_limits=False).q)
    q[4:] = arm.neutral()[4:]
    return pose(exo_ctrl.forward_kinematics(arm, q)[:3, :3])


def head_target(arm: exo_ctrl.Arm, args: argparse.Namespace,
                traj: dict[str, Any] | None) -> np.ndarray | None:
    """The head target Pm [m], (3,) or (T, 3), from the options, the recording or the default.

    In order: none with --no-head-target; --head-target; Eq. 38's Pm = Pch + R_chest Po
    with --po-m (Po forward and up of the chest marker, upright chest facing +x) and the
    chest point --chest-m or the recording's ``p_world_chest``; the recording's
    ``p_world_target``; the default point of :func:`default_head_target`.

    Raises:
        InvalidInputError: --po-m without a chest point.
    """
    if args.no_head_target:
        return None
    if args.head_target is not None:
        return np.array(args.head_target, dtype=np.float64)
    if args.po_m is not None:
        chest = args.chest_m if args.chest_m is not None else (
            None if traj is None else traj["markers"].get("chest"))
        if chest is None:
            raise InvalidInputError("--po-m needs a chest point: --chest-m X Y Z, or a "
                                    "trajectory with p_world_chest", name="chest")
        return np.asarray(exo_ctrl.HeadTarget(*args.po_m).position(chest))
    if traj is not None and traj["target"] is not None:
        return traj["target"]
    return default_head_target(arm)


def load_trajectory(path: Path) -> dict[str, Any]:
    """Read a trajectory .npz: q (T, 7) [rad], t (T,) [s], markers and head target.

    Raises:
        DataFormatError: The file is missing, not an .npz, or lacks a valid ``q``.
    """
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: np.array(f[k]) for k in f.files}
    except (OSError, ValueError) as err:
        raise DataFormatError(f"cannot read trajectory {path} as a NumPy .npz: {err}",
                              file=str(path)) from err
    centres = {"p_world_shoulder", "p_world_elbow", "p_world_wrist"}
    if "q" not in data and not centres <= set(data):
        raise DataFormatError(f"trajectory {path} has no 'q' array (T, 7) of joint positions "
                              "[rad] nor the measured centres p_world_shoulder, p_world_elbow, "
                              f"p_world_wrist; it has: {', '.join(sorted(data)) or 'nothing'}",
                              file=str(path))
    q = None
    if "q" in data:
        q = np.asarray(data["q"], dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 7 or q.shape[0] < 1:
            raise DataFormatError(f"'q' in {path} must have shape (T, 7) with T >= 1, got "
                                  f"{q.shape}", file=str(path))
    out: dict[str, Any] = {"q": q, "t": None, "dt": DEFAULT_DT, "markers": {}, "target": None,
                           "upper_arm_length": None, "forearm_length": None}
    for key in ("upper_arm_length", "forearm_length"):
        if key in data:
            out[key] = float(data[key])
    if "t" in data:
        out["t"] = np.asarray(data["t"], dtype=np.float64)
    elif "dt" in data:
        out["dt"] = float(data["dt"])
    for key, val in data.items():
        if key == "p_world_target":
            out["target"] = np.asarray(val, dtype=np.float64)
        elif key.startswith("p_world_"):
            out["markers"][key[len("p_world_"):]] = np.asarray(val, dtype=np.float64)
    return out


def feasible_swivel_intervals(arm: exo_ctrl.Arm, T: np.ndarray) -> Any:
    """The feasible swivel arcs of every branch for the tool pose T (exo_ctrl.ik.feasible)."""
    from exo_ctrl.ik.feasible import feasible_swivel_intervals as intervals

    return intervals(arm, T)


def _solve_branches(arm: exo_ctrl.Arm, T: np.ndarray, swivel: float
                    ) -> tuple[int, np.ndarray, list[str]]:
    """Every IK branch (k, 7), limits ignored, their labels, and the commanded row."""
    sol = exo_ctrl.solve_ik(arm, T, swivel, respect_limits=False)
    return int(sol.index), np.asarray(sol.solutions), [str(b) for b in sol.branches]


def _table(rows: list[dict[str, Any]]) -> str:
    head = f"{'config':<30}" + "".join(f"{f'q{i + 1}':>8}" for i in range(7)) + \
        f"{'swivel':>9}{'limits':>8}"
    lines = [head + "   [deg]", "-" * len(head)]
    for r in rows:
        q = "".join(f"{math.degrees(x):8.1f}" for x in r["q_rad"])
        lines.append(f"{r['label']:<30}{q}{math.degrees(r['swivel_rad']):9.1f}"
                     f"{'ok' if r['within_limits'] else 'OUT':>8}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = cli.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--q", type=cli.real(-1e5, 1e5), nargs=7, metavar="DEG",
                     help="joint angles [deg]")
    src.add_argument("--target", type=cli.real(-1e3, 1e3), nargs=3, metavar=("X", "Y", "Z"),
                     help="wrist-centre target in the world frame [m] (with --swivel-deg)")
    src.add_argument("--trajectory", type=Path, metavar="FILE",
                     help="recording (.npz) to play")
    p.add_argument("--swivel-deg", type=cli.real(-1e5, 1e5), help="swivel angle for --target [deg]")
    p.add_argument("--tool-rpy-deg", type=cli.real(-1e5, 1e5), nargs=3, metavar=("R", "P", "Y"),
                   help="tool orientation for --target, roll-pitch-yaw [deg] "
                        "(default: wrist joints at mid-range)")
    p.add_argument("--side", choices=("right", "left"), default="right", help="which arm")
    p.add_argument("--upper-arm-m", type=cli.real(0.0, 10.0, above=True),
                   help="scale the upper arm to this U [m]")
    p.add_argument("--forearm-m", type=cli.real(0.0, 10.0, above=True),
                   help="scale the forearm to this L [m]")
    p.add_argument("--head-target", type=cli.real(-1e3, 1e3), nargs=3, metavar=("X", "Y", "Z"),
                   help="head target Pm [m] (default: behind, medial of, above the shoulder)")
    p.add_argument("--po-m", type=cli.real(-2.0, 2.0), nargs=2, metavar=("Y", "Z"),
                   help="head target as Eq. 38: Po forward and up of the chest marker [m]")
    p.add_argument("--chest-m", type=cli.real(-1e3, 1e3), nargs=3, metavar=("X", "Y", "Z"),
                   help="chest marker Pch [m] for --po-m (a trajectory's p_world_chest "
                        "otherwise)")
    p.add_argument("--no-head-target", action="store_true", help="draw no head target")
    p.add_argument("--no-ellipsoid", action="store_true", help="draw no wrist ellipsoid")
    p.add_argument("--marker-offset-m", type=cli.real(-10.0, 10.0), nargs=3, default=(0.0, 0.0,
                   0.0),
                   metavar=("X", "Y", "Z"), help="shift of measured joint centres [m]")
    p.add_argument("--camera-dir", type=cli.real(-1e3, 1e3), nargs=3, metavar=("X", "Y", "Z"),
                   help="world direction from the scene to the camera (default: front, outer "
                        "side, above)")
    p.add_argument("--fps", type=cli.real(0.0, 1000.0, above=True), default=30.0,
                   help="animation frame rate [Hz]")
    p.add_argument("--html", type=cli.output_file, help="write a static self-contained page here")
    p.add_argument("--png", type=cli.output_file, help="screenshot of the page (headless Chromium)")
    p.add_argument("--width", type=cli.integer(16, 8192), default=900, help="screenshot width [px]")
    p.add_argument("--height", type=cli.integer(16, 8192), default=700,
                   help="screenshot height [px]")
    p.add_argument("--json", type=cli.output_file, help="write the shown configurations as JSON")
    p.add_argument("--serve-for-s", type=cli.real(0.0, 1e7), default=None,
                   help="live mode: serve this long [s] (default: until Ctrl-C)")
    return p


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from exo_ctrl.viz import ArmViewer

    if args.target is not None and args.swivel_deg is None:
        print("error: --target needs --swivel-deg", file=sys.stderr)
        return 2
    traj = None if args.trajectory is None else load_trajectory(args.trajectory)
    U = args.upper_arm_m if args.upper_arm_m is not None else (
        traj and traj["upper_arm_length"])
    L = args.forearm_m if args.forearm_m is not None else (traj and traj["forearm_length"])
    arm = exo_ctrl.load_arm(side=args.side, upper_arm_length=U, forearm_length=L)
    branches: list[str] = []
    pick = 0
    target = head_target(arm, args, traj)
    live = args.html is None and args.png is None
    viewer = ArmViewer(arm, serve=live)
    summary: dict[str, Any] = {"side": args.side, "configurations": [],
                               "upper_arm_length": arm.upper_arm_length,
                               "forearm_length": arm.forearm_length}
    try:
        rows: list[dict[str, Any]] = []
        if traj is not None:
            n = viewer.play(traj["q"], t=traj["t"], dt=traj["dt"], fps=args.fps,
                            markers=traj["markers"], marker_offset=args.marker_offset_m,
                            p_world_target=target, ellipsoid=not args.no_ellipsoid,
                            progress=True)
            mk = traj["markers"]
            if traj["q"] is not None:
                ok = np.flatnonzero(np.all(np.isfinite(traj["q"]), axis=1))
                q0 = traj["q"][ok[0]]
                rows.append({"label": "first frame", "q_rad": q0.tolist(),
                             "swivel_rad": float(exo_ctrl.swivel_angle(arm, q0)),
                             "within_limits": bool(arm.within_limits(q0))})
            samples = len(traj["q"]) if traj["q"] is not None else len(mk["wrist"])
            summary["frames"] = n
            summary["samples"] = int(samples)
            summary["markers"] = sorted(mk)
            if {"shoulder", "elbow", "wrist"} <= set(mk):
                S, E, W = (mk[k] for k in ("shoulder", "elbow", "wrist"))
                ok = np.all(np.isfinite(np.hstack([S, E, W])), axis=1)
                phi = np.full(samples, np.nan)
                if np.any(ok):
                    phi[ok] = exo_ctrl.swivel_from_points(S[ok], E[ok], W[ok], arm.down)
                    print(f"measured swivel over {int(ok.sum())} of {samples} samples: "
                          f"{np.degrees(np.nanmin(phi)):.1f} .. "
                          f"{np.degrees(np.nanmax(phi)):.1f} deg")
                summary["measured_swivel_deg"] = [None if np.isnan(x) else math.degrees(x)
                                                  for x in phi]
        else:
            ghosts = None
            labels = None
            arcs = None
            if args.q is not None:
                q = np.radians(args.q)
                rows.append({"label": "q", "q_rad": q.tolist()})
            else:
                swivel = math.radians(args.swivel_deg)
                T = tool_pose_for_wrist(arm, np.array(args.target), swivel, args.tool_rpy_deg)
                pick, sols, branches = _solve_branches(arm, T, swivel)
                q = sols[pick]
                others = [k for k in range(len(sols)) if k != pick]
                ghosts = sols[others]
                labels = [branches[k] for k in others]
                rows.append({"label": f"{branches[pick]} (cmd)", "q_rad": q.tolist()})
                rows += [{"label": branches[k], "q_rad": sols[k].tolist()} for k in others]
                summary["T_world_tool"] = T.tolist()
                feasible = feasible_swivel_intervals(arm, T)
                arcs = feasible.intervals[branches[pick]]
                summary["feasible_swivel_deg"] = {
                    b: [[math.degrees(lo), math.degrees(hi)] for lo, hi in v]
                    for b, v in feasible.intervals.items()}
            viewer.show(q, ghosts=ghosts, ghost_labels=labels, p_world_target=target,
                        swivel_intervals=arcs, ellipsoid=not args.no_ellipsoid)
            for r in rows:
                qr = np.array(r["q_rad"])
                r["swivel_rad"] = float(exo_ctrl.swivel_angle(arm, qr))
                r["within_limits"] = bool(arm.within_limits(qr))
        if args.camera_dir is not None:
            extra = [] if target is None or np.asarray(target).shape != (3,) else [target]
            viewer.frame_camera(extra_points=extra, direction=args.camera_dir)
        summary["configurations"] = rows
        summary["head_target"] = None if target is None else np.asarray(target).tolist()
        if rows:
            print(_table(rows))
        if "feasible_swivel_deg" in summary:
            shown = summary["feasible_swivel_deg"][branches[pick]]
            print(f"feasible swivel of {branches[pick]} (green arcs) [deg]: "
                  + (", ".join(f"[{lo:.1f}, {hi:.1f}]" for lo, hi in shown) or "none"))
        if target is not None and np.asarray(target).shape == (3,):
            print(f"head target Pm = {np.round(np.asarray(target), 3).tolist()} m")
        if args.html is not None:
            viewer.save_html(args.html)
            summary["html"] = str(args.html)
            print(f"page: {args.html}")
        if args.png is not None:
            from exo_ctrl.viz.screenshot import screenshot_page

            with tempfile.TemporaryDirectory() as tmp:
                page = args.html if args.html is not None else viewer.save_html(
                    Path(tmp) / "page.html")
                screenshot_page(page, args.png, width=args.width, height=args.height)
            summary["png"] = str(args.png)
            print(f"screenshot: {args.png}")
        if args.json is not None:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(summary, indent=2))
        if live:
            print(f"viewer: {viewer.url}  (serving on 127.0.0.1; Ctrl-C to stop)", flush=True)
            try:
                if args.serve_for_s is None:
                    while True:
                        time.sleep(3600)
                else:
                    time.sleep(max(0.0, args.serve_for_s))
            except KeyboardInterrupt:
                pass
    finally:
        viewer.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the script; returns the exit status (2 for a bad option or a project error)."""
    return cli.run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
