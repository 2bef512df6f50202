"""Tests of exo_ctrl.estimation.orientation: availability, sigmoid, Tikhonov W fit (Eqs 29-37)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exo_ctrl.estimation.orientation import (
    RATIO_MAX,
    OrientationOffset,
    WristRange,
    availability,
    fit_orientation_offset,
    fit_weights,
    inverse_sigmoid,
    sigmoid,
)
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError, SolverError


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def test_availability_zero_at_neutral_and_sum_at_limits(arm):
    """C is 0 at the neutral wrist posture and sum(w) at the joint limits (Eq. 29)."""
    wr = WristRange.from_limits(arm)
    w = np.array([0.3, 0.5, 0.2])
    assert availability(np.array(wr.neutral), w, wr) == pytest.approx(0.0, abs=1e-15)
    assert availability(arm.upper[4:7], w, wr) == pytest.approx(w.sum(), rel=1e-12)
    assert availability(arm.lower[4:7], w, wr) == pytest.approx(w.sum(), rel=1e-12)


def test_wrist_range_from_data_matches_min_max(rng):
    """WristRange.from_data gives the mid-range and half range of the recorded angles."""
    th = rng.uniform(-1, 1, size=(500, 3)) * [1.0, 0.5, 0.2] + [0.1, -0.2, 0.3]
    wr = WristRange.from_data(th)
    np.testing.assert_allclose(wr.neutral, (th.max(0) + th.min(0)) / 2)
    np.testing.assert_allclose(wr.half_range, (th.max(0) - th.min(0)) / 2)


def test_wrist_range_rejects_joint_without_motion():
    """A wrist joint that never moves has no range: InvalidInputError."""
    th = np.zeros((10, 3))
    th[:, 0] = np.linspace(0, 1, 10)
    with pytest.raises(InvalidInputError, match="does not move"):
        WristRange.from_data(th)


def test_inverse_sigmoid_inverts_sigmoid():
    """Eq. 32 inverts Eq. 31 over C/Cmax in [0, 1]."""
    c = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(inverse_sigmoid(sigmoid(c)), c, atol=1e-12)


def test_fit_weights_recovers_unit_norm_weights(rng):
    """Noise-free data from a unit-norm W are fitted back with lambda = 0 (Eq. 37)."""
    W = _unit([0.7, 0.2, 0.5])
    E = rng.uniform(0, 1, size=(400, 3))
    f = fit_weights(E, E @ W)
    np.testing.assert_allclose(f.weights, W, atol=1e-10)
    assert f.norm == pytest.approx(1.0, abs=1e-10)
    assert abs(f.lam) < 1e-8


def test_fit_weights_lambda_matches_direct_formula(rng):
    """The root-found lambda gives ||W|| = 1 and W equals (E^T E + lambda I)^-1 E^T C'."""
    E = rng.uniform(0, 1, size=(300, 3))
    c = E @ np.array([1.5, 0.8, 0.4]) + 0.01 * rng.standard_normal(300)  # ||W_ls|| > 1
    f = fit_weights(E, c)
    assert f.lam > 0
    direct = np.linalg.solve(E.T @ E + f.lam * np.eye(3), E.T @ c)
    np.testing.assert_allclose(f.weights, direct, atol=1e-9)
    assert np.linalg.norm(direct) == pytest.approx(1.0, abs=1e-9)


def test_fit_weights_short_least_squares_solution(rng):
    """A least-squares W shorter than 1 needs a negative lambda ('equal') or none ('at_most')."""
    E = rng.uniform(0, 1, size=(300, 3))
    c = E @ np.array([0.3, 0.2, 0.1])
    f = fit_weights(E, c)
    assert -np.linalg.svd(E, compute_uv=False)[-1] ** 2 < f.lam < 0
    assert f.norm == pytest.approx(1.0, abs=1e-9)
    direct = np.linalg.solve(E.T @ E + f.lam * np.eye(3), E.T @ c)
    np.testing.assert_allclose(f.weights, direct, atol=1e-8)
    g = fit_weights(E, c, norm_rule="at_most")
    assert g.lam == 0.0
    np.testing.assert_allclose(g.weights, [0.3, 0.2, 0.1], atol=1e-10)


def test_fit_weights_errors(rng):
    """Zero E^T C', rank-deficient E, bad shapes and unknown rules raise exo_ctrl errors."""
    E = rng.uniform(0, 1, size=(50, 3))
    with pytest.raises(SolverError, match="zero"):
        fit_weights(E, np.zeros(50))
    E2 = E.copy()
    E2[:, 2] = E2[:, 1]
    with pytest.raises(SolverError, match="rank deficient"):
        fit_weights(E2, E2 @ [0.5, 0.5, 0.5])
    with pytest.raises(InvalidInputError):
        fit_weights(E[:, :2], np.zeros(50))
    with pytest.raises(InvalidInputError, match="norm_rule"):
        fit_weights(E, E @ [1, 0, 0], norm_rule="whatever")


def _synthetic(rng, n=2000):
    wr = WristRange((0.1, -0.05, 0.05), (1.2, 1.0, 0.5), "limits")
    # theta' in [0, 0.6] so that C' = E W stays within [0, 1] (no clipping).
    dev = np.sqrt(rng.uniform(0, 0.6, size=(n, 3))) * rng.choice([-1, 1], size=(n, 3))
    th = np.array(wr.neutral) + dev * np.array(wr.half_range)
    W_lo, W_hi = _unit([0.8, 0.5, 0.2]), _unit([0.3, 0.6, 0.7])
    phi_ref = rng.uniform(-1.0, -0.3, size=n)
    above = dev[:, 0] < 0  # the truth: region "above" when theta5 is below neutral
    E = wr.normalized(th)
    lo, hi = -1.4 - phi_ref, 0.1 - phi_ref
    dphi = np.where(above, hi * sigmoid(E @ W_hi), lo * sigmoid(E @ W_lo))
    return wr, th, phi_ref, phi_ref + dphi, W_lo, W_hi


def test_fit_orientation_offset_recovers_both_regions(rng):
    """Two-region synthetic delta_phi: the fit recovers W, the rule sign and the predictions."""
    wr, th, phi_ref, phi, W_lo, W_hi = _synthetic(rng)
    model, rep = fit_orientation_offset(th, phi_ref, phi, wr, phi_bounds=(-1.4, 0.1))
    np.testing.assert_allclose(model.below.weights, W_lo, atol=1e-8)
    np.testing.assert_allclose(model.above.weights, W_hi, atol=1e-8)
    assert model.rule.sign == -1 and rep.rule_agreement == 1.0
    assert rep.n_clipped_below == 0 and rep.n_clipped_above == 0
    np.testing.assert_allclose(phi_ref + model.predict(phi_ref, th), phi, atol=1e-9)
    one = [model.predict_one(float(p), *map(float, t)) for p, t in zip(phi_ref[:50], th[:50],
                                                                         strict=True)]
    np.testing.assert_allclose(one, model.predict(phi_ref[:50], th[:50]), atol=1e-14)


def test_fit_orientation_offset_counts_clipped_samples(rng):
    """Samples beyond delta_phi_max (undefined inverse sigmoid) are clipped and counted."""
    wr, th, phi_ref, phi, _lo, _hi = _synthetic(rng, 500)
    phi = phi.copy()
    below = phi < phi_ref
    idx = np.flatnonzero(below)[:7]
    phi[idx] = phi_ref[idx] + (-1.4 - phi_ref[idx]) * (RATIO_MAX + 1e-3)
    phi = np.maximum(phi, -1.6)
    _model, rep = fit_orientation_offset(th, phi_ref, phi, wr, phi_bounds=(-1.4, 0.1))
    assert rep.n_clipped_below == 7
    assert rep.n_clipped_above == 0


def test_fit_orientation_offset_needs_both_regions(rng):
    """Measured swivels all on one side of phi_ref leave a region empty: InvalidInputError."""
    wr, th, phi_ref, _phi, _lo, _hi = _synthetic(rng, 100)
    with pytest.raises(InvalidInputError, match="region"):
        fit_orientation_offset(th, phi_ref, phi_ref - 0.1, wr)


def test_orientation_offset_dict_round_trip_and_validation(rng):
    """to_dict/from_dict round-trips through JSON; a bad field raises ParameterFileError."""
    wr, th, phi_ref, phi, _lo, _hi = _synthetic(rng, 300)
    model, _ = fit_orientation_offset(th, phi_ref, phi, wr)
    d = json.loads(json.dumps(model.to_dict()))
    back = OrientationOffset.from_dict(d)
    np.testing.assert_array_equal(back.predict(phi_ref, th), model.predict(phi_ref, th))
    d["below"]["weights"] = [1.0, "x", 0.0]
    with pytest.raises(ParameterFileError, match="below.weights"):
        OrientationOffset.from_dict(d)
    d = model.to_dict()
    del d["rule"]
    with pytest.raises(ParameterFileError, match="rule"):
        OrientationOffset.from_dict(d)
    d = model.to_dict()
    d["phi_min"] = math.inf
    with pytest.raises(ParameterFileError, match="phi_min"):
        OrientationOffset.from_dict(d)


def test_wrist_range_from_data_handles_wrap_through_pi(rng):
    """Angles straddling +-pi (pronation near 180 deg) give one contiguous range, not [-pi, pi]."""
    th = rng.uniform(2.6, 3.6, size=(400, 3))
    wrapped = np.mod(th + np.pi, 2 * np.pi) - np.pi
    wr = WristRange.from_data(wrapped)
    assert np.allclose(np.mod(np.array(wr.neutral), 2 * np.pi), (th.max(0) + th.min(0)) / 2)
    np.testing.assert_allclose(wr.half_range, (th.max(0) - th.min(0)) / 2)
    np.testing.assert_allclose(wr.normalized(wrapped), wr.normalized(th), atol=1e-12)


def test_swivel_bounds_do_not_split_at_pi(rng):
    """Swivels wrapping through +-pi give bounds on one branch (a span of ~1.4 rad, not ~2 pi)."""
    n = 400
    th = rng.uniform(-1, 1, size=(n, 3))
    wr = WristRange((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    pr = np.pi - 0.05 + 0.1 * rng.standard_normal(n)
    pm = pr + 0.2 * rng.standard_normal(n)
    wrap = lambda x: np.mod(x + np.pi, 2 * np.pi) - np.pi  # noqa: E731
    model, _ = fit_orientation_offset(th, wrap(pr), wrap(pm), wr)
    assert model.phi_max - model.phi_min < 2.0  # about 6.6 sd of the samples, not 2 pi
    lo, hi = model.delta_phi_max(wrap(pr))
    assert np.all(lo >= -2.0) and np.all(hi <= 2.0)


def test_region_rule_best_joint_is_found(rng):
    """With region_joint=None the rule picks the wrist joint that separates the regions."""
    wr, th, phi_ref, phi, _lo, _hi = _synthetic(rng, 800)
    th = th[:, [1, 0, 2]]  # the deciding joint (theta5 in _synthetic) is now the second
    wr = WristRange((wr.neutral[1], wr.neutral[0], wr.neutral[2]),
                    (wr.half_range[1], wr.half_range[0], wr.half_range[2]))
    model, rep = fit_orientation_offset(th, phi_ref, phi, wr, region_joint=None)
    assert model.rule.joint == 1 and model.rule.sign == -1 and rep.rule_agreement == 1.0


def test_joint5_neutral_of_the_limits_is_the_anatomical_neutral(arm):
    """With the UL-EXO7's joint 5 range (-5..185 deg) the availability neutral is 90 deg,
    thumb forward, and the range is 190 deg of travel."""
    wr = WristRange.from_limits(arm)
    assert np.degrees(wr.neutral[0]) == pytest.approx(90.0, abs=1e-9)
    assert np.degrees(2 * wr.half_range[0]) == pytest.approx(190.0, abs=1e-9)
