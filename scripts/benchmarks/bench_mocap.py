"""Benchmarks of the mocap pipeline and the swivel estimator (issue 6)."""

from __future__ import annotations


def run(ctx) -> list:
    from bench import Row, median_time_us  # provided by scripts/bench.py

    from exo_ctrl.estimation.estimator import SwivelEstimator
    from exo_ctrl.estimation.reference import sample_reaching_workspace
    from exo_ctrl.mocap.rigid import register_cluster
    from exo_ctrl.swivel import elbow_circle

    rng = ctx.rng
    n = 1000 if ctx.quick else 10000
    s = sample_reaching_workspace(n, rng)
    U, L = s.upper_arm_length, s.forearm_length
    phi = rng.uniform(-1.0, 0.2, n)
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(phi)
    th = rng.uniform(-1, 1, size=(n, 3)) * [1.2, 0.9, 0.4]
    est, _ = SwivelEstimator.fit(s.p_shoulder, E, s.p_wrist, s.p_chest, th,
                                 upper_arm_length=U, forearm_length=L)
    rows = []
    S0, W0, C0 = (tuple(map(float, x[0])) for x in (s.p_shoulder, s.p_wrist, s.p_chest))
    t5, t6, t7 = map(float, th[0])
    t = median_time_us(lambda: est.predict_one(S0, W0, C0, t5, t6, t7))
    rows.append(Row("mocap", "SwivelEstimator.predict_one (phi_ref + delta_phi)", t, "us",
                    ctx.ratio(t)))
    t = median_time_us(lambda: est.predict(s.p_shoulder, s.p_wrist, s.p_chest, th),
                       repeat=5) / n
    rows.append(Row("mocap", f"SwivelEstimator.predict batch N={n}, per frame", t, "us",
                    ctx.ratio(t)))
    ref = rng.uniform(-0.05, 0.05, size=(4, 3))
    P = ref[None] + 0.001 * rng.standard_normal((n, 4, 3))
    t = median_time_us(lambda: register_cluster(ref, P), repeat=5) / n
    rows.append(Row("mocap", f"register_cluster (Kabsch) batch N={n}, per frame", t, "us",
                    ctx.ratio(t)))
    return rows
