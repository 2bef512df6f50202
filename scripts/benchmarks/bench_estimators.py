"""Benchmarks of the shipped swivel estimators: one control cycle (predict_one) and batches."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import exo_ctrl
from exo_ctrl.estimation.dataset import SwivelInputs
from exo_ctrl.estimation.reference import R_WORLD_CHEST_UPRIGHT, sample_reaching_workspace

U, L = 0.29, 0.25


def _inputs(n: int, rng: np.random.Generator) -> SwivelInputs:
    """n reaching poses with random hand orientations (person U = 0.29, L = 0.25 m)."""
    s = sample_reaching_workspace(n, rng, U, L)
    R = np.array([pin.exp3(w) for w in rng.normal(scale=0.5, size=(min(n, 4096), 3))])
    R = R[np.arange(n) % R.shape[0]]
    C = s.p_shoulder + np.array([0.07, 0.18, -0.20])
    one = np.ones(n)
    return SwivelInputs(s.p_shoulder, s.p_wrist, C, R, np.zeros((n, 3)),
                        np.repeat(R_WORLD_CHEST_UPRIGHT[None], n, 0), U * one, L * one,
                        1.7 * one, 70.0 * one, np.zeros(n, dtype=np.int64))


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    rng = ctx.rng
    rows = []
    n = 20_000 if ctx.quick else 1_000_000
    x = _inputs(n, rng)
    person = exo_ctrl.Person("bench", U, L, 1.7, 70.0)
    cal_n = 500 if ctx.quick else 2000
    xc = _inputs(cal_n, rng)
    for name in ("default", "paper"):
        m = exo_ctrl.load_estimator(name)
        # the calibrated state (trial1-like): a few seconds of frames of the wearer
        from exo_ctrl.estimation.dataset import SwivelDataset

        cal = SwivelDataset(
            side="right", participant=np.full(cal_n, "bench"), task=np.full(cal_n, "F"),
            trial=np.ones(cal_n, dtype=np.int64), frame=np.arange(cal_n),
            trial_frames=np.full(cal_n, cal_n), sequence=np.zeros(cal_n, dtype=np.int64),
            phi=np.full(cal_n, -0.5), p_shoulder=xc.p_shoulder,
            p_elbow=exo_ctrl.swivel.elbow_circle(xc.p_shoulder, xc.p_wrist, U, L).elbow(
                np.full(cal_n, -0.5)),
            p_wrist=xc.p_wrist, p_chest=xc.p_chest, R_hand=xc.R_hand,
            theta_wrist=rng.normal(scale=0.3, size=(cal_n, 3)), R_chest=xc.R_chest,
            persons={"bench": person}, dropped={"bench": 0})
        kind = m.provenance.get("contender", m.kind)
        for label, a in (("zero-shot", m.adapt(person)), ("calibrated", m.adapt(person, cal))):
            S, W, R, C = (np.ascontiguousarray(v[0]) for v in (x.p_shoulder, x.p_wrist,
                                                                 x.R_hand, x.p_chest))
            a.predict_one(S, W, R, C, (0.0, 0.0, 0.0))  # compile / warm up
            t = median_time_us(lambda a=a, S=S, W=W, R=R, C=C: a.predict_one(
                S, W, R, C, (0.0, 0.0, 0.0)))
            rows.append(Row("estimators", f"{name} ({kind}, {label}) predict_one", t, "us",
                            ctx.ratio(t), goal="<= 20 us"))
            a.predict(SwivelInputs(*(getattr(x, f)[:100] for f in x.__dataclass_fields__)))
            t = median_time_us(lambda a=a: a.predict(x), repeat=3)
            rows.append(Row("estimators", f"{name} ({kind}, {label}) predict N={n:,}",
                            n / (t * 1e-6), "frames/s", goal=">= 1,000,000",
                            note=f"{ctx.ratio(t / n):.2f} x FK per frame"))
    return rows
