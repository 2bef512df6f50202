"""Benchmarks of the reference swivel (Eq. 28), its numeric check, the ellipsoids and fitting Po."""

from __future__ import annotations

import time

import numpy as np

from exo_ctrl.estimation.reference import (
    HeadTarget,
    fit_head_target,
    reference_swivel,
    reference_swivel_numeric,
    reference_swivel_scalar,
    sample_reaching_workspace,
)
from exo_ctrl.manipulability import build_human_arm, lemma1_ellipsoid, manipulability_ellipsoid
from exo_ctrl.swivel import elbow_circle

U, L = 0.29, 0.25


def _recording(n: int, rng: np.random.Generator):
    """A synthetic recording of n frames: elbows at phi_ref(Po) + 1 deg noise."""
    s = sample_reaching_workspace(n, rng, U, L)
    C = s.p_shoulder + np.array([0.07, 0.18, -0.20])
    phi = reference_swivel(s.p_shoulder, s.p_wrist, HeadTarget(-0.12, 0.30).position(C), U, L)
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(
        phi + np.radians(1.0) * rng.normal(size=n))
    return s.p_shoulder, E, s.p_wrist, C


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    rng = ctx.rng
    rows = []
    n = 100_000 if ctx.quick else 1_000_000
    s = sample_reaching_workspace(n, rng, U, L)
    t = median_time_us(lambda: reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U, L),
                       repeat=3 if ctx.quick else 5)
    rows.append(Row("reference", f"reference_swivel batch N={n:,}", n / (t * 1e-6), "frames/s",
                    goal=">= 5,000,000"))
    t = median_time_us(lambda: reference_swivel(s.p_shoulder, s.p_wrist, s.p_target, U, L,
                                                return_flags=True), repeat=3)
    rows.append(Row("reference", f"reference_swivel batch + flags N={n:,}", n / (t * 1e-6),
                    "frames/s"))
    S0, W0, P0 = (tuple(float(x) for x in a[0]) for a in (s.p_shoulder, s.p_wrist, s.p_target))
    t = median_time_us(lambda: reference_swivel_scalar(S0, W0, P0, U, L))
    rows.append(Row("reference", "reference_swivel_scalar, one frame (tuples)", t, "us",
                    ctx.ratio(t), goal="<< 1 ms cycle"))
    m = 200 if ctx.quick else 1000
    t0 = time.perf_counter()
    reference_swivel_numeric(s.p_shoulder[:m], s.p_wrist[:m], s.p_target[:m], U, L, grid=36)
    t = (time.perf_counter() - t0) / m * 1e6
    rows.append(Row("reference", "reference_swivel_numeric (grid 36 + golden), per frame", t,
                    "us", ctx.ratio(t), note="check only"))
    frames = 60_000  # 10 minutes at 100 Hz
    rec = _recording(frames, rng)
    fit_head_target(*rec)  # warm up scipy
    t = median_time_us(lambda: fit_head_target(*rec), repeat=3, number=1)
    rows.append(Row("reference", "fit_head_target, 10 min at 100 Hz (60,000 frames)",
                    t * 1e-6, "s", goal="< 1 s"))
    human = build_human_arm(U, L)
    k = 2000 if ctx.quick else 10000
    q = ctx.arm.random_configurations(k, rng)
    t = median_time_us(lambda: manipulability_ellipsoid(ctx.arm, q), repeat=3) / k
    rows.append(Row("reference", f"manipulability_ellipsoid exo batch N={k}, per q", t, "us",
                    ctx.ratio(t)))
    E = elbow_circle(s.p_shoulder[:k], s.p_wrist[:k], U, L).elbow(np.zeros(k))
    qh = human.configuration(E, s.p_wrist[:k], s.p_shoulder[:k])
    t = median_time_us(lambda: manipulability_ellipsoid(human, qh), repeat=3) / k
    rows.append(Row("reference", f"manipulability_ellipsoid human batch N={k}, per q", t, "us",
                    ctx.ratio(t)))
    t = median_time_us(lambda: lemma1_ellipsoid(s.p_shoulder[:k], E, s.p_wrist[:k]),
                       repeat=5) / k
    rows.append(Row("reference", f"lemma1_ellipsoid closed form batch N={k}, per frame", t, "us",
                    ctx.ratio(t)))
    return rows
