"""Tests of exo_ctrl.estimation.estimator: fit, batched and per-sample predict, JSON files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exo_ctrl.estimation.estimator import SwivelEstimator, default_head_target, wrap_angle
from exo_ctrl.estimation.reference import (
    HeadTarget,
    reference_swivel,
    sample_reaching_workspace,
)
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError
from exo_ctrl.swivel import elbow_circle

PO = (-0.10, 0.30)


def _recording(rng, n=1500, noise_deg=0.0):
    s = sample_reaching_workspace(n, rng)
    U, L = s.upper_arm_length, s.forearm_length
    C = s.p_chest[0] + 0.005 * rng.standard_normal((n, 3))  # one subject: chest nearly fixed
    Pm = HeadTarget(*PO).position(C)
    phi = reference_swivel(s.p_shoulder, s.p_wrist, Pm, U, L)
    phi = phi + np.radians(noise_deg) * rng.standard_normal(n)
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(phi)
    theta = rng.uniform(-1.0, 1.0, size=(n, 3)) * [1.2, 0.9, 0.4]
    return s.p_shoulder, E, s.p_wrist, C, theta, U, L, phi


def test_fit_recovers_head_target(rng):
    """Elbows placed at phi_ref of a known Po: the fit recovers Po and phi_ref reproduces phi."""
    S, E, W, C, _th, U, L, phi = _recording(rng)
    est, rep = SwivelEstimator.fit(S, E, W, C, None, upper_arm_length=U, forearm_length=L)
    assert est.head_target.y == pytest.approx(PO[0], abs=2e-3)
    assert est.head_target.z == pytest.approx(PO[1], abs=2e-3)
    assert est.orientation is None
    assert math.degrees(rep.phi_ref_mae) < 0.2
    assert np.degrees(np.abs(wrap_angle(est.predict(S, W, C) - phi))).mean() < 0.2


def test_predict_one_matches_batched_predict(rng):
    """The per-sample float path gives the batched result, with and without delta_phi."""
    S, E, W, C, th, U, L, _phi = _recording(rng, 800, noise_deg=4.0)
    est, rep = SwivelEstimator.fit(S, E, W, C, th, upper_arm_length=U, forearm_length=L)
    assert est.orientation is not None and rep.orientation is not None
    batch = est.predict(S[:100], W[:100], C[:100], th[:100])
    one = [est.predict_one(tuple(S[i]), tuple(W[i]), tuple(C[i]), *th[i]) for i in range(100)]
    np.testing.assert_allclose(wrap_angle(np.array(one) - batch), 0.0, atol=1e-9)
    ref_only = SwivelEstimator(est.head_target, None, U, L)
    np.testing.assert_allclose(ref_only.predict_one(tuple(S[0]), tuple(W[0]), tuple(C[0])),
                               ref_only.predict(S[0], W[0], C[0]), atol=1e-12)
    # phi_fin - phi_ref is exactly the orientation part (Eq. 24)
    d = wrap_angle(batch - est.phi_ref(S[:100], W[:100], C[:100]))
    dphi = est.orientation.predict(est.phi_ref(S[:100], W[:100], C[:100]), th[:100])
    np.testing.assert_allclose(wrap_angle(d - dphi), 0.0, atol=1e-12)


def test_predict_needs_wrist_angles(rng):
    """An estimator with a delta_phi part refuses to predict without theta5..7."""
    S, E, W, C, th, U, L, _phi = _recording(rng, 400, noise_deg=4.0)
    est, _ = SwivelEstimator.fit(S, E, W, C, th, upper_arm_length=U, forearm_length=L)
    with pytest.raises(InvalidInputError, match="theta_wrist"):
        est.predict(S, W, C)


def test_json_round_trip(rng, tmp_path):
    """save/load reproduces the parameters and predictions; the file is plain JSON."""
    S, E, W, C, th, U, L, _phi = _recording(rng, 600, noise_deg=4.0)
    est, _ = SwivelEstimator.fit(S, E, W, C, th, upper_arm_length=U, forearm_length=L)
    path = tmp_path / "est.json"
    est.save(path)
    d = json.loads(path.read_text())
    assert d["type"] == "SwivelEstimator" and d["head_target"]["type"] == "HeadTarget"
    back = SwivelEstimator.load(path)
    np.testing.assert_array_equal(back.predict(S, W, C, th), est.predict(S, W, C, th))
    plain = SwivelEstimator(default_head_target(), None, 0.3, 0.25)
    plain.save(path)
    assert SwivelEstimator.load(path).orientation is None


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("upper_arm_length"), "upper_arm_length"),
    (lambda d: d.update(forearm_length=-0.2), "forearm_length"),
    (lambda d: d.update(version=99), "version"),
    (lambda d: d.update(side="middle"), "side"),
    (lambda d: d.update(elbow_side="up"), "elbow_side"),
    (lambda d: d.update(down=[0, 0]), "down"),
    (lambda d: d.pop("orientation"), "orientation"),
    (lambda d: d["head_target"].update(y="far"), "y"),
    (lambda d: d["head_target"].update(R_world_chest=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]),
     "rotation"),
    (lambda d: d["orientation"]["above"].update(weights=[1, 2]), "above.weights"),
    (lambda d: d["orientation"]["wrist_range"].update(half_range=[0.1, 0.0, 0.2]),
     "half_range"),
])
def test_load_rejects_bad_fields(rng, tmp_path, edit, match):
    """A parameter file with a missing or bad field raises ParameterFileError naming it."""
    S, E, W, C, th, U, L, _phi = _recording(rng, 300, noise_deg=4.0)
    est, _ = SwivelEstimator.fit(S, E, W, C, th, upper_arm_length=U, forearm_length=L)
    d = est.to_dict()
    edit(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(ParameterFileError, match=match):
        SwivelEstimator.load(path)


def test_load_rejects_non_json_and_missing_file(tmp_path):
    """Not JSON, not an object, or no file at all: ParameterFileError."""
    p = tmp_path / "x.json"
    p.write_text("{not json")
    with pytest.raises(ParameterFileError, match="JSON"):
        SwivelEstimator.load(p)
    p.write_text("[1, 2]")
    with pytest.raises(ParameterFileError, match="object"):
        SwivelEstimator.load(p)
    with pytest.raises(ParameterFileError, match="cannot read"):
        SwivelEstimator.load(tmp_path / "absent.json")


def test_constructor_and_fit_validation(rng):
    """Bad lengths, sides, shapes or too few frames raise InvalidInputError."""
    with pytest.raises(InvalidInputError):
        SwivelEstimator(default_head_target(), None, -0.3, 0.25)
    with pytest.raises(InvalidInputError, match="side"):
        SwivelEstimator(default_head_target(), None, 0.3, 0.25, side="up")
    S, E, W, C, th, U, L, _phi = _recording(rng, 50)
    with pytest.raises(InvalidInputError):
        SwivelEstimator.fit(S, E[:10], W, C, None, upper_arm_length=U, forearm_length=L)
    with pytest.raises(InvalidInputError, match="theta_wrist"):
        SwivelEstimator.fit(S, E, W, C, th[:, :2], upper_arm_length=U, forearm_length=L)


def test_away_side_predictions(rng):
    """elbow_side 'away': predict is reference_swivel(elbow_side='away'); predict_one agrees."""
    s = sample_reaching_workspace(500, rng)
    U, L = s.upper_arm_length, s.forearm_length
    est = SwivelEstimator(HeadTarget(*PO), None, U, L, elbow_side="away")
    C = s.p_chest
    want = reference_swivel(s.p_shoulder, s.p_wrist, HeadTarget(*PO).position(C), U, L,
                            elbow_side="away")
    np.testing.assert_allclose(est.predict(s.p_shoulder, s.p_wrist, C), want, atol=1e-12)
    one = [est.predict_one(tuple(s.p_shoulder[i]), tuple(s.p_wrist[i]), tuple(C[i]))
           for i in range(50)]
    np.testing.assert_allclose(one, want[:50], atol=1e-12)


def test_fit_away_recovers_head_target(rng):
    """Elbows at the 'away' phi_ref of a known Po: the Eq. 39 fit on that side recovers Po."""
    s = sample_reaching_workspace(1500, rng)
    U, L = s.upper_arm_length, s.forearm_length
    C = s.p_chest[0] + 0.005 * rng.standard_normal((1500, 3))
    phi = reference_swivel(s.p_shoulder, s.p_wrist, HeadTarget(*PO).position(C), U, L,
                           elbow_side="away")
    E = elbow_circle(s.p_shoulder, s.p_wrist, U, L).elbow(phi)
    est, _rep = SwivelEstimator.fit(s.p_shoulder, E, s.p_wrist, C, None, upper_arm_length=U,
                                    forearm_length=L, elbow_side="away")
    assert est.elbow_side == "away"
    assert est.head_target.y == pytest.approx(PO[0], abs=2e-3)
    assert est.head_target.z == pytest.approx(PO[1], abs=2e-3)
    with pytest.raises(InvalidInputError, match="elbow_side"):
        SwivelEstimator.fit(s.p_shoulder, E, s.p_wrist, C, None, upper_arm_length=U,
                            forearm_length=L, elbow_side="sideways")
