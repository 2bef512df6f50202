"""Check the reference swivel's closed form (Eq. 28) against the numeric argmax of Eq. 26.

Draws random shoulder / wrist / head-target geometries of a right arm's reaching
workspace (exo_ctrl.estimation.reference.sample_reaching_workspace, several arm
sizes), computes phi_ref in closed form and as the argmax over the elbow circle of
|u1 . (Pm - W)| / |Pm - W| with u1 from the Pinocchio Jacobian of the human-arm
model, and reports: the distribution of their difference; which of the two
coplanar elbows wins and why; how far the printed Eq. 28 is off; the angle alpha
between Pm - W and plane S at the argmax (the paper claims 0); the sign of phi_ref.
It also compares the UL-EXO7's wrist manipulability ellipsoid with the wearer's over
exoskeleton configurations whose wrist is in front of the shoulder, and how far the
argmax of Eq. 26 moves when the exoskeleton's own ellipsoid replaces the wearer's.

    python scripts/evaluate_reference.py [--n 10000] [--json out.json] [--plots DIR]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tqdm import tqdm  # noqa: E402

import exo_ctrl  # noqa: E402
from exo_ctrl import cli  # noqa: E402
from exo_ctrl.estimation.reference import (  # noqa: E402
    ReferenceFlag,
    reference_swivel,
    reference_swivel_numeric,
    sample_reaching_workspace,
)
from exo_ctrl.kinematics import joint_centers  # noqa: E402
from exo_ctrl.manipulability import (  # noqa: E402
    build_human_arm,
    compare_ellipsoids,
    lemma1_ellipsoid,
    manipulability_ellipsoid,
)
from exo_ctrl.swivel import elbow_circle, swivel_frame  # noqa: E402

ARM_SIZES = ((0.26, 0.22), (0.29, 0.25), (0.32, 0.26), (0.34, 0.30))


def _wrap(x: np.ndarray) -> np.ndarray:
    return np.mod(x + np.pi, 2.0 * np.pi) - np.pi


def _pct(x: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in zip(("median", "p90", "p99", "max"),
                                        np.percentile(x, [50, 90, 99, 100]), strict=True)}


def evaluate_swivel(n: int, grid: int, rng: np.random.Generator, chunk: int = 500) -> dict:
    """Closed form vs numeric argmax on ``n`` geometries; the statistics as a dict."""
    per_size = max(1, n // len(ARM_SIZES))
    rec: dict[str, list] = {k: [] for k in ("diff", "flip", "obtuse", "beyond", "printed",
                                             "alpha", "contrast", "phi", "ambiguous")}
    bar = tqdm(total=per_size * len(ARM_SIZES), desc="geometries", unit="geom", file=sys.stderr)
    for U, L in ARM_SIZES:
        s = sample_reaching_workspace(per_size, rng, U, L)
        human = build_human_arm(U, L)
        for a in range(0, per_size, chunk):
            sl = slice(a, min(per_size, a + chunk))
            S, W, P = s.p_shoulder[sl], s.p_wrist[sl], s.p_target[sl]
            phi, fl = reference_swivel(S, W, P, U, L, return_flags=True)
            phin, _ = reference_swivel_numeric(S, W, P, U, L, human=human, grid=grid)
            n_, u, v, _ = swivel_frame(S, W)
            f = W - P
            fn = np.einsum("ij,ij->i", f, n_)
            fp = f - fn[:, None] * n_
            phi0 = np.arctan2(np.einsum("ij,ij->i", fp, v), np.einsum("ij,ij->i", fp, u))
            D2 = np.einsum("ij,ij->i", W - S, W - S)
            # alpha at the numeric argmax: angle of Pm - W out of plane S
            E = elbow_circle(S, W, U, L).elbow(phin)
            normal = np.cross(E - S, W - S)
            normal /= np.linalg.norm(normal, axis=1)[:, None]
            dh = (P - W) / np.linalg.norm(P - W, axis=1)[:, None]
            alpha = np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", normal, dh)), 0, 1))
            # contrast of Eq. 26 between the two coplanar elbows (Lemma 1 coefficients)
            l1 = lemma1_ellipsoid(S, E, W)
            dn = np.einsum("ij,ij->i", dh, n_)
            dperp = np.sqrt(np.maximum(0.0, 1.0 - dn * dn))
            A, B = np.abs(l1.n_coef * dn), np.abs(l1.w_coef * dperp)
            rec["diff"].append(np.abs(_wrap(phi - phin)))
            rec["flip"].append(np.abs(_wrap(phi - phi0)) > 1.0)
            rec["obtuse"].append(D2 + L * L - U * U < 0)
            rec["beyond"].append(fn < 0)
            rec["printed"].append(np.abs(_wrap(-phi0 - phin)))
            rec["alpha"].append(alpha)
            rec["contrast"].append(2.0 * np.minimum(A, B))
            rec["phi"].append(phi)
            rec["ambiguous"].append((fl & ReferenceFlag.AMBIGUOUS) != 0)
            bar.update(sl.stop - sl.start)
    bar.close()
    r = {k: np.concatenate(v) for k, v in rec.items()}
    diff_deg = np.degrees(r["diff"])
    return {
        "n": int(r["diff"].size),
        "grid": grid,
        "diff_rad": _pct(r["diff"]),
        "n_diff_above_1e-5_rad": int(np.count_nonzero(r["diff"] > 1e-5)),
        "max_diff_deg": float(diff_deg.max()),
        "n_ambiguous": int(r["ambiguous"].sum()),
        "n_elbow_toward_target": int(r["flip"].sum()),
        "n_obtuse_wrist_angle": int(r["obtuse"].sum()),
        "n_target_beyond_wrist_along_n": int(r["beyond"].sum()),
        "printed_eq28_error_deg": _pct(np.degrees(r["printed"])),
        "n_printed_eq28_within_1deg": int(np.count_nonzero(r["printed"] < np.radians(1.0))),
        "alpha_at_argmax_deg": _pct(np.degrees(r["alpha"])),
        "contrast": _pct(r["contrast"]) | {"min": float(r["contrast"].min())},
        "phi_ref_deg": {k: float(v) for k, v in zip(
            ("p1", "p5", "p25", "median", "p75", "p95", "p99"),
            np.degrees(np.percentile(r["phi"], [1, 5, 25, 50, 75, 95, 99])), strict=True)},
        "fraction_phi_ref_le_0": float(np.mean(r["phi"] <= 0.0)),
        "_arrays": r,
    }


def exo_wrist_jjt(axis1: np.ndarray, S: np.ndarray, E: np.ndarray, W: np.ndarray) -> np.ndarray:
    """J J^T of the UL-EXO7's wrist centre (joints 1-4) from S, E, W alone, (N, 3, 3).

    On the UL-EXO7 axis 1 is fixed in the world, axis 2 is normal to axes 1 and 3, and
    axis 3 runs along the upper arm, so the shoulder axes are omega1, +-unit(omega1 x e1),
    e1 = (E - S)/|E - S| whatever the IK branch; the elbow axis is normal to plane S.
    Checked against Pinocchio in tests/test_manipulability.py.
    """
    e1 = (E - S) / np.linalg.norm(E - S, axis=1)[:, None]
    w2 = np.cross(axis1, e1)
    w2 /= np.linalg.norm(w2, axis=1)[:, None]
    w4 = np.cross(E - S, W - S)
    w4 /= np.linalg.norm(w4, axis=1)[:, None]
    r = W - S
    J = np.stack([np.cross(np.broadcast_to(axis1, r.shape), r), np.cross(w2, r),
                  np.cross(e1, r), np.cross(w4, W - E)], axis=2)
    return J @ np.swapaxes(J, 1, 2)


def _exo_argmax(axis1: np.ndarray, S: np.ndarray, W: np.ndarray, P: np.ndarray, U: float,
                L: float, grid: int = 72, tol: float = 1e-6) -> np.ndarray:
    """argmax over phi of |u1_exo . (Pm - W)| / |Pm - W| (Eq. 26 with the exo's ellipsoid)."""
    circ = elbow_circle(S, W, U, L)
    dh = (P - W) / np.linalg.norm(P - W, axis=1)[:, None]

    def crit(idx: np.ndarray, phi: np.ndarray) -> np.ndarray:
        E = circ.center[idx] + circ.radius[idx][:, None] * (
            np.cos(phi)[:, None] * circ.u[idx] + np.sin(phi)[:, None] * circ.v[idx])
        _, vec = np.linalg.eigh(exo_wrist_jjt(axis1, S[idx], E, W[idx]))
        return np.abs(np.einsum("ij,ij->i", vec[:, :, 2], dh[idx]))

    n = S.shape[0]
    phis = -np.pi + 2.0 * np.pi * np.arange(grid) / grid
    idx = np.repeat(np.arange(n), grid)
    c = crit(idx, np.tile(phis, n)).reshape(n, grid)
    best = phis[np.argmax(c, axis=1)]
    h = 2.0 * np.pi / grid
    lo, hi = best - h, best + h
    g = (np.sqrt(5.0) - 1.0) / 2.0
    all_idx = np.arange(n)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = crit(all_idx, x1), crit(all_idx, x2)
    while np.max(hi - lo) > tol:
        left = f1 >= f2
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
        xn = np.where(left, hi - g * (hi - lo), lo + g * (hi - lo))
        fn = crit(all_idx, xn)
        x2, f2, x1, f1 = (np.where(left, x1, xn), np.where(left, f1, fn),
                          np.where(left, xn, x2), np.where(left, fn, f2))
    return _wrap(0.5 * (lo + hi))


def evaluate_exo_reference(arm: exo_ctrl.Arm, n: int, rng: np.random.Generator) -> dict:
    """How far Eq. 26 evaluated with the UL-EXO7's own ellipsoid moves phi_ref."""
    U, L = arm.upper_arm_length, arm.forearm_length
    s = sample_reaching_workspace(n, rng, U, L)
    S = np.broadcast_to(arm.p_world_shoulder, (n, 3)).copy()
    W = s.p_wrist - s.p_shoulder + S
    P = s.p_target - s.p_shoulder + S
    phi_h = reference_swivel(S, W, P, U, L)
    phi_x = _exo_argmax(np.asarray(arm.axes[0]), S, W, P, U, L)
    d = np.abs(_wrap(phi_x - phi_h))
    return {"n": n, "shift_deg": _pct(np.degrees(d)),
            "fraction_within_5deg": float(np.mean(d < np.radians(5.0))),
            "_arrays": {"shift": d}}


def evaluate_exo(arm: exo_ctrl.Arm, n: int, rng: np.random.Generator) -> dict:
    """UL-EXO7 versus human wrist ellipsoid on exoskeleton configurations in front of the body."""
    q = arm.random_configurations(4 * n, rng)
    c = joint_centers(arm, q)
    rel = c.wrist - c.shoulder
    front = (rel[:, 0] > 0.05) & (rel[:, 2] > -0.45)
    q = q[front][:n]
    c = joint_centers(arm, q)
    human = build_human_arm(arm.upper_arm_length, arm.forearm_length)
    ex = manipulability_ellipsoid(arm, q, joints=arm.joint_names[:4])
    hu = manipulability_ellipsoid(human, human.configuration(c.elbow, c.wrist, c.shoulder))
    cmp = compare_ellipsoids(ex, hu, c.shoulder, c.elbow)
    distinct = hu.radii[:, 0] > 1.2 * hu.radii[:, 1]
    return {
        "n": int(q.shape[0]),
        "major_axis_angle_deg": _pct(np.degrees(cmp.major_axis_angle)),
        "major_axis_angle_deg_where_sigma1_gt_1.2_sigma2": _pct(
            np.degrees(cmp.major_axis_angle[distinct])),
        "n_sigma1_gt_1.2_sigma2": int(distinct.sum()),
        "sigma1_ratio_exo_over_human": _pct(cmp.sigma1_ratio) | {
            "min": float(cmp.sigma1_ratio.min())},
        "exo_u1_out_of_plane_deg": _pct(np.degrees(cmp.out_of_plane_angle)),
        "_arrays": {"angle": cmp.major_axis_angle, "ratio": cmp.sigma1_ratio,
                    "distinct": distinct},
    }


def _table(sw: dict, ex: dict, xr: dict) -> str:
    d, p, a = sw["diff_rad"], sw["printed_eq28_error_deg"], sw["alpha_at_argmax_deg"]
    ang, angd = ex["major_axis_angle_deg"], ex["major_axis_angle_deg_where_sigma1_gt_1.2_sigma2"]
    rat, oop = ex["sigma1_ratio_exo_over_human"], ex["exo_u1_out_of_plane_deg"]
    rows = [
        ("geometries (4 arm sizes)", f"{sw['n']:,}"),
        ("|closed form - numeric argmax| median / p99 / max [rad]",
         f"{d['median']:.2e} / {d['p99']:.2e} / {d['max']:.2e}"),
        ("  above 1e-5 rad", f"{sw['n_diff_above_1e-5_rad']}"),
        ("flagged AMBIGUOUS (tie)", f"{sw['n_ambiguous']}"),
        ("argmax = elbow toward the target (f' elbow loses)", f"{sw['n_elbow_toward_target']}"),
        ("  target beyond the wrist along n / obtuse wrist angle",
         f"{sw['n_target_beyond_wrist_along_n']} / {sw['n_obtuse_wrist_angle']}"),
        ("printed Eq. 28 (-phi) error median / p90 / max [deg]",
         f"{p['median']:.1f} / {p['p90']:.1f} / {p['max']:.1f}"),
        ("  printed Eq. 28 within 1 deg", f"{sw['n_printed_eq28_within_1deg']}"),
        ("alpha at the numeric argmax median / max [deg]",
         f"{a['median']:.2e} / {a['max']:.2e}"),
        ("Eq. 26 contrast between the two coplanar elbows min / median",
         f"{sw['contrast']['min']:.3f} / {sw['contrast']['median']:.3f}"),
        ("fraction phi_ref <= 0", f"{sw['fraction_phi_ref_le_0']:.3f}"),
        ("phi_ref p5 / median / p95 [deg]", f"{sw['phi_ref_deg']['p5']:.1f} / "
         f"{sw['phi_ref_deg']['median']:.1f} / {sw['phi_ref_deg']['p95']:.1f}"),
        ("exo configurations (wrist in front)", f"{ex['n']:,}"),
        ("exo-human major-axis angle median / p90 / max [deg]",
         f"{ang['median']:.1f} / {ang['p90']:.1f} / {ang['max']:.1f}"),
        (f"  where human sigma1 > 1.2 sigma2 ({ex['n_sigma1_gt_1.2_sigma2']})",
         f"{angd['median']:.1f} / {angd['p90']:.1f} / {angd['max']:.1f}"),
        ("exo/human sigma1 median [min, max]",
         f"{rat['median']:.3f} [{rat['min']:.3f}, {rat['max']:.3f}]"),
        ("exo u1 out of plane S median / max [deg]", f"{oop['median']:.1f} / {oop['max']:.1f}"),
        (f"phi_ref with the exo's ellipsoid - human phi_ref (N={xr['n']:,})",
         f"median {xr['shift_deg']['median']:.1f} / p90 {xr['shift_deg']['p90']:.1f} / max "
         f"{xr['shift_deg']['max']:.1f} deg"),
        ("  within 5 deg", f"{xr['fraction_within_5deg']:.3f}"),
    ]
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


def _plots(sw: dict, ex: dict, xr: dict, out: Path) -> list[Path]:
    try:
        import matplotlib
    except ImportError as err:  # pragma: no cover - matplotlib is a dependency
        raise SystemExit("--plots needs matplotlib: pip install matplotlib") from err
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    r, e = sw["_arrays"], ex["_arrays"]
    fig, axs = plt.subplots(1, 4, figsize=(18, 4))
    axs[0].hist(np.log10(np.maximum(r["diff"], 1e-12)), bins=60)
    axs[0].set(xlabel="log10 |closed form - numeric argmax| [rad]", ylabel="geometries",
               title=f"Eq. 28 vs argmax of Eq. 26 (N={sw['n']:,})")
    axs[1].hist(np.degrees(r["phi"]), bins=90)
    axs[1].set(xlabel="phi_ref [deg]", title="reference swivel over the workspace")
    axs[2].hist([np.degrees(e["angle"][e["distinct"]]), np.degrees(e["angle"][~e["distinct"]])],
                bins=45, stacked=True, label=["sigma1 > 1.2 sigma2", "near-round"])
    axs[2].set(xlabel="angle between exo and human major axes [deg]",
               title="UL-EXO7 vs wearer wrist ellipsoid")
    axs[2].legend()
    axs[3].hist(np.degrees(xr["_arrays"]["shift"]), bins=60)
    axs[3].set(xlabel="|phi_ref(exo ellipsoid) - phi_ref(human)| [deg]",
               title="Eq. 26 with the exoskeleton's own Jacobian")
    fig.tight_layout()
    path = out / "reference_swivel_check.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def _main(argv: list[str] | None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=cli.integer(1, 10**7), default=10000,
                        help="number of geometries")
    parser.add_argument("--grid", type=cli.integer(8, 100_000), default=36,
                        help="numeric search grid points")
    parser.add_argument("--exo-configs", type=cli.integer(1, 10**7), default=5000,
                        help="exoskeleton configurations for the ellipsoid comparison")
    parser.add_argument("--seed", type=cli.integer(0, 2**32 - 1), default=0)
    parser.add_argument("--json", type=cli.output_file, help="write the statistics here")
    parser.add_argument("--plots", type=cli.output_dir, help="write PNG figures into this folder")
    args = parser.parse_args(argv)
    if args.n < len(ARM_SIZES) or args.exo_configs < 1:
        parser.error(f"--n must be >= {len(ARM_SIZES)} and --exo-configs >= 1")
    rng = np.random.default_rng(args.seed)
    sw = evaluate_swivel(args.n, args.grid, rng)
    arm = exo_ctrl.load_arm()
    ex = evaluate_exo(arm, args.exo_configs, rng)
    xr = evaluate_exo_reference(arm, args.exo_configs, rng)
    print(_table(sw, ex, xr))
    if args.json:
        clean = {"swivel": {k: v for k, v in sw.items() if not k.startswith("_")},
                 "exo_vs_human": {k: v for k, v in ex.items() if not k.startswith("_")},
                 "exo_reference_shift": {k: v for k, v in xr.items() if not k.startswith("_")}}
        args.json.write_text(json.dumps(clean, indent=2))
    if args.plots:
        for p in _plots(sw, ex, xr, args.plots):
            print(f"wrote {p}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the script; a project error (bad file, bad pose, ...) exits 2 with its message."""
    from exo_ctrl.cli import run_cli

    return run_cli(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
