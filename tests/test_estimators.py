"""The swivel-estimator interface and every contender on synthetic data with a known answer."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl.estimation import benchmark
from exo_ctrl.estimation.contenders import (
    CalibrationSwitch,
    GradientBoosting,
    GravityCriterion,
    PaperModel,
    PersonConstant,
    PersonLinear,
    PersonOffset,
    PopulationConstant,
    PoseRegression,
    Residual,
    TreeEnsemble,
)
from exo_ctrl.estimation.contenders.criterion import (
    gravity_torque_terms,
    minimum_gravity_swivel,
)
from exo_ctrl.estimation.dataset import Person, SwivelDataset
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.features import (
    circle_hand_features,
    circle_hand_features_one,
    pose_features,
    pose_features_one,
)
from exo_ctrl.estimation.interface import (
    SwivelModel,
    circular_mean,
    load_model,
    model_from_dict,
    wrap_one,
)
from exo_ctrl.estimation.reference import R_WORLD_CHEST_UPRIGHT, HeadTarget, reference_swivel
from exo_ctrl.swivel import elbow_circle

PEOPLE = ("P1", "P2", "P3")
LENGTHS = {"P1": (0.28, 0.24), "P2": (0.31, 0.26), "P3": (0.26, 0.23)}


def _rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random rotations near a hand pointing down, (n, 3, 3)."""
    w = rng.normal(scale=0.5, size=(n, 3))
    return np.array([pin.exp3(x) for x in w])


def synthetic(rng: np.random.Generator, swivel, people=PEOPLE, frames: int = 300,
              side: str = "right") -> SwivelDataset:
    """Frames of a few people whose swivel is ``swivel(participant, inputs-like dict)``.

    Four tasks x three trials of ``frames / 12`` frames each; the elbow is placed on its
    circle at the swivel, so the measured swivel is exactly the target.
    """
    parts = []
    seq = 0
    for pid in people:
        U, L = LENGTHS[pid]
        n = frames
        S = np.zeros((n, 3))
        d = rng.uniform(0.45, 0.95, n) * (U + L)
        direction = rng.normal(size=(n, 3)) + np.array([1.0, -0.3, -0.6])
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        W = S + d[:, None] * direction
        R = _rotations(rng, n)
        C = np.tile([0.05, 0.18, 0.2], (n, 1))
        th = rng.normal(scale=0.3, size=(n, 3))
        phi = wrap_angle(swivel(pid, {"S": S, "W": W, "R": R, "C": C, "U": U, "L": L}))
        E = elbow_circle(S, W, U, L).elbow(phi)
        per = n // 12
        task = np.repeat(np.array(list("FADC")), 3 * per)[:n]
        trial = np.tile(np.repeat([1, 2, 3], per), 4)[:n]
        task = np.concatenate([task, np.full(n - task.size, "C")])
        trial = np.concatenate([trial, np.full(n - trial.size, 3)])
        frame = np.concatenate([np.arange(per)] * 12 + [np.arange(per, per + n - 12 * per)])
        tf = np.full(n, per)
        tf[12 * per:] = per + n - 12 * per
        sq = np.repeat(np.arange(12), per)
        sq = np.concatenate([sq, np.full(n - sq.size, 11)]) + seq
        seq += 12
        parts.append(SwivelDataset(
            side=side, participant=np.full(n, pid), task=task, trial=trial.astype(np.int64),
            frame=frame.astype(np.int64), trial_frames=tf.astype(np.int64),
            sequence=sq.astype(np.int64), phi=phi, p_shoulder=S, p_elbow=E, p_wrist=W,
            p_chest=C, R_hand=R, theta_wrist=th,
            R_chest=np.repeat(R_WORLD_CHEST_UPRIGHT[None], n, 0),
            persons={pid: Person(pid, U, L, 1.7, 70.0)}, dropped={pid: 0}))
    return SwivelDataset.concatenate(parts)


def _mae_deg(model: SwivelModel, data: SwivelDataset) -> float:
    return math.degrees(float(np.mean(np.abs(wrap_angle(data.phi
                                                        - model.predict(data.inputs()))))))


def _feat(d: dict) -> np.ndarray:
    n = d["S"].shape[0]
    return pose_features(d["S"], d["W"], d["R"], np.full(n, d["U"]), np.full(n, d["L"]))


def _check_one_matches_batch(model: SwivelModel, data: SwivelDataset, person: str,
                             k: int = 5) -> None:
    """predict_one gives the batched predict's numbers for an adapted model."""
    sub = data.of([person])
    batch = model.predict(sub.inputs())
    for i in range(k):
        one = model.predict_one(sub.p_shoulder[i], sub.p_wrist[i], sub.R_hand[i],
                                sub.p_chest[i], sub.theta_wrist[i])
        assert abs(wrap_one(one - batch[i])) < 1e-9


# --- features -------------------------------------------------------------------


def test_pose_features_one_equals_batch(rng):
    """The plain-float feature path gives the batched features, for numpy and list inputs."""
    d = synthetic(rng, lambda p, x: np.zeros(x["S"].shape[0]), people=("P1",), frames=24)
    X = pose_features(d.p_shoulder, d.p_wrist, d.R_hand, 0.28, 0.24)
    C = circle_hand_features(d.p_shoulder, d.p_wrist, d.R_hand)
    for i in range(5):
        assert np.allclose(pose_features_one(d.p_shoulder[i], d.p_wrist[i], d.R_hand[i], 0.52),
                           X[i], atol=1e-14)
        assert np.allclose(pose_features_one(d.p_shoulder[i].tolist(), d.p_wrist[i].tolist(),
                                             d.R_hand[i].tolist(), 0.52), X[i], atol=1e-14)
        assert np.allclose(circle_hand_features_one(d.p_shoulder[i], d.p_wrist[i],
                                                    d.R_hand[i]), C[i], atol=1e-12)


def test_pose_features_reject_nan():
    """A NaN in the pose is an InvalidInputError, not a NaN feature."""
    with pytest.raises(exo_ctrl.InvalidInputError, match="non-finite"):
        pose_features(np.zeros((1, 3)), np.full((1, 3), np.nan), np.eye(3)[None], 0.3, 0.25)


# --- constants ----------------------------------------------------------------------


def test_population_and_person_constants_recover_the_means(rng):
    """Constants: the population's circular mean; the person's own from calibration (also
    across +-pi, where an arithmetic mean would be wrong)."""
    means = {"P1": -0.4, "P2": -0.6, "P3": math.pi - 0.05}
    data = synthetic(rng, lambda p, x: means[p] + rng.normal(scale=0.02, size=x["S"].shape[0]))
    pop = PopulationConstant().fit(data)
    assert abs(wrap_one(pop.phi - circular_mean(list(means.values())))) < 0.02
    pc = PersonConstant().fit(data)
    for p in PEOPLE:
        sub = data.of([p])
        a = pc.adapt(sub.persons[p], sub.subset(sub.trial == 1))
        assert abs(wrap_one(a.predict_one((0, 0, 0), (0.3, 0, -0.2), np.eye(3)) - means[p])) < 0.01
        assert _mae_deg(a, sub) < 2.0
    zero = pc.adapt(data.persons["P1"], None)
    assert zero.phi == pytest.approx(pop.phi)


# --- regression and trees ---------------------------------------------------------------


def test_pose_regression_recovers_linear_and_quadratic_laws(rng):
    """Ridge on the pose: exact for a linear law (degree 1) and a quadratic one (degree 2)."""
    wlin = rng.normal(size=13) * 0.3
    lin = synthetic(rng, lambda p, x: -0.5 + _feat(x) @ wlin, frames=240)
    m1 = PoseRegression(1, ridge=1e-8).fit(lin).adapt(lin.persons["P2"])
    assert _mae_deg(m1, lin) < 1e-4
    _check_one_matches_batch(m1, lin, "P2")
    quad = synthetic(rng, lambda p, x: -0.5 + 0.8 * _feat(x)[:, 0] * _feat(x)[:, 6]
                     - 0.4 * _feat(x)[:, 3] ** 2, frames=240)
    assert _mae_deg(PoseRegression(1, ridge=1e-8).fit(quad), quad) > 0.5
    m2 = PoseRegression(2, ridge=1e-8).fit(quad).adapt(quad.persons["P1"])
    assert _mae_deg(m2, quad) < 1e-3
    _check_one_matches_batch(m2, quad, "P1")


def test_gradient_boosting_learns_a_step_and_matches_lightgbm(rng):
    """Trees learn a step of the wrist height; the flat evaluator (compiled and numpy) equals
    LightGBM's own prediction."""
    lightgbm = pytest.importorskip("lightgbm")
    data = synthetic(rng, lambda p, x: np.where(x["W"][:, 2] > -0.2, -0.2, -0.8), frames=600)
    m = GradientBoosting({"n_estimators": 80, "learning_rate": 0.2, "num_leaves": 7,
                          "min_child_samples": 5}).fit(data)
    assert _mae_deg(m, data) < 1.0
    a = m.adapt(data.persons["P3"])
    _check_one_matches_batch(a, data, "P3")
    X = pose_features(data.p_shoulder, data.p_wrist, data.R_hand,
                      data.inputs().upper_arm_length, data.inputs().forearm_length)
    reg = lightgbm.LGBMRegressor(n_estimators=30, num_leaves=7, min_child_samples=5,
                                 verbose=-1).fit(X, data.phi)
    trees = TreeEnsemble.from_lightgbm(reg.booster_)
    ref = reg.predict(X)
    assert np.allclose(trees.predict(X), ref, atol=1e-9)
    assert np.allclose(trees.predict_numpy(X), ref, atol=1e-9)
    assert abs(trees.predict_row(X[3]) - ref[3]) < 1e-9


# --- the paper's estimator -----------------------------------------------------------------


def test_paper_model_recovers_the_head_target(rng):
    """phi_ref toward a known head target: the population fit and the per-person calibration
    recover it (error < 0.5 deg); the default-Po variant fits nothing."""
    Po = HeadTarget(y=-0.12, z=0.30)

    def law(p, x):
        return reference_swivel(x["S"], x["W"], Po.position(x["C"]), x["U"], x["L"],
                                elbow_side="away")

    data = synthetic(rng, law, frames=240)
    m = PaperModel("ref").fit(data)
    for p in PEOPLE:
        sub = data.of([p])
        a = m.adapt(sub.persons[p], sub.subset(sub.trial == 1))
        assert _mae_deg(a, sub) < 0.5
        assert abs(a.estimator.head_target.y - Po.y) < 0.01
        _check_one_matches_batch(a, data, p)
    zero = m.adapt(data.persons["P1"], None)
    assert _mae_deg(zero, data.of(["P1"])) < 1.0
    d0 = PaperModel("ref", fit_po=False).fit(data)
    assert d0.estimator.head_target.y == pytest.approx(-0.115)
    fin = PaperModel("fin").fit(data).adapt(data.persons["P2"], data.of(["P2"]))
    assert _mae_deg(fin, data.of(["P2"])) < 2.0  # delta_phi adds little where phi = phi_ref


# --- the physiological criterion -------------------------------------------------------------


def test_gravity_torque_terms_equal_pinocchio(rng):
    """The closed-form shoulder and elbow gravity torques equal Pinocchio's
    computeGeneralizedGravity on the human-arm model (random configurations)."""
    U, L = 0.29, 0.25
    human = exo_ctrl.manipulability.build_human_arm(U, L)
    model = human.model
    data = model.createData()
    for _ in range(20):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q[4] = rng.uniform(0.1, 2.5)
        pin.framesForwardKinematics(model, data, q)
        S, E, W = (data.oMf[human.frame_ids[k]].translation.copy()
                   for k in ("shoulder_center", "elbow_center", "wrist_center"))
        g = pin.computeGeneralizedGravity(model, data, q)
        ts, te = gravity_torque_terms(S, E, W)
        assert ts == pytest.approx(np.linalg.norm(g[:3]), rel=1e-9, abs=1e-9)
        assert abs(te) == pytest.approx(abs(g[3]), rel=1e-9, abs=1e-9)


def test_minimum_gravity_swivel_is_the_brute_force_minimum(rng):
    """The grid-and-parabola minimiser agrees with a 0.05 deg brute force, elbow-out half."""
    U, L = 0.29, 0.25
    S = np.zeros((12, 3))
    W = np.column_stack([rng.uniform(0.2, 0.4, 12), rng.uniform(-0.3, 0.1, 12),
                         rng.uniform(-0.3, 0.0, 12)])
    for w_e in (0.25, 4.0):
        got = minimum_gravity_swivel(S, W, U, L, w_e)
        grid = np.radians(np.arange(-180.0, 0.0001, 0.05))
        for i in range(12):
            E = elbow_circle(np.repeat(S[i:i + 1], grid.size, 0),
                             np.repeat(W[i:i + 1], grid.size, 0), U, L).elbow(grid)
            ts, te = gravity_torque_terms(S[i], E, W[i])
            best = grid[np.argmin(ts ** 2 + w_e * te ** 2)]
            assert abs(wrap_one(got[i] - best)) < math.radians(0.5)
    assert np.all(minimum_gravity_swivel(S, W, U, L, 1.0, side="left") >= -1e-12)


def test_gravity_criterion_and_residual_recover_a_criterion_law(rng):
    """A swivel equal to the criterion plus 0.2 rad: the criterion is off by 0.2 rad and the
    residual hybrid (criterion + learned constant) and the offset hybrid recover it."""
    def law(p, x):
        return minimum_gravity_swivel(x["S"], x["W"], x["U"], x["L"], 4.0) + 0.2

    data = synthetic(rng, law, frames=120)
    crit = GravityCriterion(4.0)
    assert _mae_deg(crit, data) == pytest.approx(math.degrees(0.2), abs=0.2)
    res = Residual(GravityCriterion(), PopulationConstant()).fit(data)
    assert res.base.elbow_weight == 4.0  # fit picked the true weight
    assert _mae_deg(res, data) < 0.2
    off = PersonOffset(GravityCriterion(4.0)).fit(data)
    a = off.adapt(data.persons["P1"], data.of(["P1"]).subset(data.of(["P1"]).trial == 1))
    assert a.offset == pytest.approx(0.2, abs=0.005)
    _check_one_matches_batch(a.adapt(data.persons["P1"], None), data, "P1", k=2)


# --- hybrids ------------------------------------------------------------------------------------


def test_person_linear_recovers_each_persons_linear_law(rng):
    """Each person has their own linear law of the pose; calibration on trial 1 recovers it on
    the other trials; zero-shot falls back to the base; predict_one equals predict."""
    ws = {p: rng.normal(size=13) * 0.2 for p in PEOPLE}
    data = synthetic(rng, lambda p, x: -0.5 + _feat(x) @ ws[p], frames=360)
    m = PersonLinear(PopulationConstant()).fit(data)
    assert m.ridge == min(exo_ctrl.estimation.contenders.hybrid.PERSON_RIDGES)
    for p in PEOPLE:
        sub = data.of([p])
        a = m.adapt(sub.persons[p], sub.subset(sub.trial == 1))
        assert _mae_deg(a, sub.subset(sub.trial != 1)) < 0.5 * _mae_deg(
            PersonConstant().fit(data).adapt(sub.persons[p], sub.subset(sub.trial == 1)),
            sub.subset(sub.trial != 1))
        _check_one_matches_batch(a, data, p)
    z = m.adapt(data.persons["P1"], None)
    assert np.allclose(z.predict(data.inputs()), m.base.phi)


def test_calibration_switch_uses_the_right_model(rng):
    """Zero-shot the switch predicts with its zero-shot model, calibrated with the other."""
    data = synthetic(rng, lambda p, x: {"P1": -0.3, "P2": -0.5, "P3": -0.7}[p]
                     + 0 * x["S"][:, 0], frames=120)
    sw = CalibrationSwitch(PersonConstant(), PopulationConstant()).fit(data)
    p3 = data.of(["P3"])
    assert sw.adapt(p3.persons["P3"], None).active == "zero_shot"
    cal = sw.adapt(p3.persons["P3"], p3)
    assert cal.active == "calibrated"
    assert cal.predict_one((0, 0, 0), (0.3, 0, -0.2), np.eye(3)) == pytest.approx(-0.7)


# --- interface, save / load -----------------------------------------------------------------------


def _fitted_models(rng) -> tuple[SwivelDataset, list[SwivelModel]]:
    data = synthetic(rng, lambda p, x: -0.5 + 0.3 * _feat(x)[:, 2], frames=240)
    small = {"n_estimators": 10, "num_leaves": 5, "min_child_samples": 5}
    models = [PopulationConstant(), PersonConstant(), PoseRegression(1), PoseRegression(2),
              PaperModel("ref"), PaperModel("fin"), GravityCriterion(),
              PersonOffset(PoseRegression(1)), Residual(GravityCriterion(), PoseRegression(1)),
              PersonLinear(PopulationConstant()),
              CalibrationSwitch(PersonLinear(PopulationConstant()), PoseRegression(1))]
    if _has_lightgbm():
        models.append(GradientBoosting(small))
    p1 = data.of(["P1"])
    return data, [m.fit(data).adapt(p1.persons["P1"], p1.subset(p1.trial == 1))
                  for m in models]


def _has_lightgbm() -> bool:
    try:
        import lightgbm  # noqa: F401
    except ImportError:
        return False
    return True


def test_every_model_round_trips_through_json(rng, tmp_path):
    """save then load_model gives the same kind, person and predictions for every contender."""
    data, models = _fitted_models(rng)
    x = data.inputs()
    for m in models:
        path = tmp_path / f"{m.kind}.json"
        m.provenance = {"made_by": "test"}
        m.save(path)
        back = load_model(path)
        assert type(back) is type(m) and back.person == m.person
        assert back.provenance == {"made_by": "test"}
        assert np.allclose(back.predict(x), m.predict(x), atol=1e-12)
        assert back.predict_one(data.p_shoulder[0], data.p_wrist[0], data.R_hand[0],
                                data.p_chest[0], data.theta_wrist[0]) == pytest.approx(
            m.predict_one(data.p_shoulder[0], data.p_wrist[0], data.R_hand[0],
                          data.p_chest[0], data.theta_wrist[0]), abs=1e-12)


def test_corrupted_model_files_are_rejected(rng, tmp_path):
    """Truncated JSON, a wrong format, an unknown kind, a missing, non-finite or mis-shaped
    field and a tree with a cycle each raise ParameterFileError naming the problem."""
    data, models = _fitted_models(rng)
    by_kind = {m.kind: m for m in models}
    good = by_kind["pose_regression"].to_dict()
    p = tmp_path / "m.json"
    p.write_text(json.dumps(good)[:-20])
    with pytest.raises(exo_ctrl.exceptions.ParameterFileError, match="not valid"):
        load_model(p)
    with pytest.raises(exo_ctrl.exceptions.ParameterFileError, match="cannot read"):
        load_model(tmp_path / "absent.json")
    cases = [({**good, "format": "pickle"}, "format"),
             ({**good, "kind": "oracle"}, "unknown"),
             ({**good, "params": {**good["params"], "weights": good["params"]["weights"][:-1]}},
              "shape"),
             ({**good, "params": {**good["params"], "scale": [0.0] * 13}}, "scale"),
             ({k: v for k, v in good.items() if k != "person"}, "person"),
             ({**good, "person": {**good["person"], "height": -1.0}}, "height")]
    for bad, msg in cases:
        p.write_text(json.dumps(bad))
        with pytest.raises(exo_ctrl.exceptions.ParameterFileError, match=msg):
            load_model(p)
    text = json.dumps(good).replace('"centre": ', '"centre": NaN, "x": ', 1)
    p.write_text(text)
    with pytest.raises(exo_ctrl.exceptions.ParameterFileError):
        load_model(p)
    if "gradient_boosting" in by_kind:
        g = by_kind["gradient_boosting"].to_dict()
        trees = g["params"]["trees"]
        k = next(i for i, f in enumerate(trees["feature"]) if f >= 0)
        trees["left"][k] = k  # a node that is its own child: an endless loop
        with pytest.raises(exo_ctrl.exceptions.ParameterFileError, match="cycle"):
            model_from_dict(g)
    nested = by_kind["person_offset"].to_dict()
    nested["params"]["base"]["params"]["degree"] = 3
    with pytest.raises(exo_ctrl.exceptions.ParameterFileError, match="degree"):
        model_from_dict(nested)


def test_predict_one_needs_a_person(rng):
    """predict_one before adapt raises InvalidInputError naming adapt."""
    data = synthetic(rng, lambda p, x: -0.5 + 0 * x["S"][:, 0], frames=24)
    m = PoseRegression(1).fit(data)
    with pytest.raises(exo_ctrl.InvalidInputError, match="adapt"):
        m.predict_one((0, 0, 0), (0.3, 0, -0.2), np.eye(3))
    with pytest.raises(exo_ctrl.InvalidInputError, match="Person"):
        m.adapt("P1")


# --- shipped models and the controller ---------------------------------------------------------


def test_shipped_models_load_by_name_and_record_how_they_were_made():
    """load_estimator("default") and ("paper") load, carry provenance, predict finite."""
    for name in ("default", "paper"):
        m = exo_ctrl.load_estimator(name)
        assert m.provenance["made_by"].startswith("scripts/benchmark_estimators.py")
        assert "ADL001" in m.provenance["data"]
        a = m.adapt(Person("new", 0.3, 0.26, 1.75, 75.0))
        phi = a.predict_one((0.0, 0.0, 0.0), (0.3, -0.2, -0.15), np.eye(3), (0.05, 0.18, 0.2),
                            (0.0, 0.0, 0.0))
        assert math.isfinite(phi)
    with pytest.raises(exo_ctrl.exceptions.EstimatorNotFound, match="default"):
        exo_ctrl.load_estimator("no_such_model")


def test_estimator_swivel_passes_the_hand_frame_to_a_model(arm, rng):
    """EstimatorSwivel gives a SwivelModel the measured centres, the hand frame (tool frame
    turned by the arm's zero pose) and joints 5-7; the controller steps with it."""
    from exo_ctrl.control import EstimatorSwivel, SwivelContext

    data = synthetic(rng, lambda p, x: -0.5 + 0.3 * _feat(x)[:, 6], frames=120)
    m = PoseRegression(1, ridge=1e-8).fit(data).adapt(Person("x", arm.upper_arm_length,
                                                            arm.forearm_length, 1.7, 70.0))
    src = EstimatorSwivel.for_arm(arm, m, (0.05, 0.18, 0.2))
    q = np.radians([20, 30, 10, 70, 100, 10, 0])
    T = exo_ctrl.forward_kinematics(arm, q)
    c = exo_ctrl.joint_centers(arm, q)
    ctx = SwivelContext(0.0, q, T, c.shoulder, c.elbow, c.wrist, 0.0)
    R_hand = T[:3, :3] @ np.asarray(arm.T_world_tool0)[:3, :3].T
    assert src(ctx) == pytest.approx(m.predict_one(c.shoulder, c.wrist, R_hand))
    ctl = exo_ctrl.SwivelController(arm, src)
    tau, status = ctl.step(q, np.zeros(7), 0.0)
    assert np.all(np.isfinite(tau))


# --- leave-one-out -------------------------------------------------------------------------------


class _Spy(PopulationConstant):
    """A constant that records whose frames it was fitted on."""

    kind = "spy"
    seen: list[set[str]] = []

    def fit(self, data):
        _Spy.seen.append(set(data.participant.tolist()))
        return super().fit(data)


def test_leave_one_out_never_fits_on_the_scored_person(rng):
    """Each fold fits on exactly the other participants; scores cover every protocol."""
    data = synthetic(rng, lambda p, x: -0.5 + 0 * x["S"][:, 0], frames=120)
    _Spy.seen = []
    scores = benchmark.run_loo(data, _Spy)
    assert _Spy.seen == [set(PEOPLE) - {p} for p in PEOPLE]
    assert {(s.participant, s.protocol) for s in scores} == {
        (p, pr) for p in PEOPLE for pr in ("zero-shot", "trial1", "first-fifth")}
    z = {s.participant: s for s in scores if s.protocol == "zero-shot"}
    t = {s.participant: s for s in scores if s.protocol == "trial1"}
    assert all(z[p].error.size == t[p].error.size for p in PEOPLE)  # the same scored frames
    summary = benchmark.summarise(scores, "FADC")
    assert summary["trial1"]["overall_mae_deg"] < 1e-6


def test_leave_one_out_detects_a_leak(rng, monkeypatch):
    """A fitting set that still holds the left-out participant raises LeakError."""
    data = synthetic(rng, lambda p, x: -0.5 + 0 * x["S"][:, 0], frames=24)
    monkeypatch.setattr(SwivelDataset, "without", lambda self, p: self)
    with pytest.raises(benchmark.LeakError, match="fitting set"):
        list(benchmark.leave_one_out(data))
    with pytest.raises(exo_ctrl.InvalidInputError, match="protocol"):
        benchmark.run_loo(data, PopulationConstant, ["leave-none-out"])
