"""Swivel geometry (Eqs 1-6): round trips, invariances, the sign convention, degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import exo_ctrl
from exo_ctrl.swivel import SwivelFlag, elbow_circle, swivel_frame, swivel_from_points

coord = st.floats(-1.0, 1.0, allow_nan=False)
point = st.tuples(coord, coord, coord).map(np.array)
length = st.floats(0.1, 0.5)
angle = st.floats(-np.pi, np.pi)
unit = st.tuples(coord, coord, coord).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: np.array(v) / np.linalg.norm(v))


def wrap(x):
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


@st.composite
def arm_geometry(draw):
    """A shoulder, a reachable (non-degenerate) wrist, U, L and a down vector."""
    S = draw(point)
    U, L = draw(length), draw(length)
    n = draw(unit)
    lo, hi = abs(U - L), U + L
    D = draw(st.floats(lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo)))
    a = draw(unit)
    if abs(n @ a) > 0.9:
        a = np.cross(n, [0.3, 0.5, 0.7])
        a /= np.linalg.norm(a)
    return S, S + D * n, U, L, a


@settings(max_examples=300, deadline=None)
@given(arm_geometry(), angle)
def test_swivel_of_elbow_position_returns_phi(geom, phi):
    """swivel_from_points(Pe(phi)) == phi, and Pe(phi) keeps |E-S| = U and |W-E| = L (Eq. 5)."""
    S, W, U, L, a = geom
    circle = elbow_circle(S, W, U, L, a)
    E = circle.elbow(phi)
    assert np.linalg.norm(E - S) == pytest.approx(U, abs=1e-12)
    assert np.linalg.norm(W - E) == pytest.approx(L, abs=1e-12)
    assert abs(wrap(swivel_from_points(S, E, W, a) - phi)) < 1e-9
    assert circle.flags == 0


@settings(max_examples=200, deadline=None)
@given(arm_geometry(), angle, st.tuples(coord, coord, coord), point)
def test_rigid_motion_invariance(geom, phi, rotvec, shift):
    """Rotating and translating shoulder, elbow, wrist and down together leaves phi unchanged."""
    S, W, U, L, a = geom
    E = elbow_circle(S, W, U, L, a).elbow(phi)
    R = Rotation.from_rotvec(np.array(rotvec) * 3).as_matrix()
    moved = swivel_from_points(R @ S + shift, R @ E + shift, R @ W + shift, R @ a)
    assert abs(wrap(moved - phi)) < 1e-9


@settings(max_examples=200, deadline=None)
@given(arm_geometry(), angle, angle)
def test_rotation_about_n_adds_to_phi(geom, phi, theta):
    """Rotating the elbow by theta about the shoulder-wrist axis n adds theta to phi."""
    S, W, U, L, a = geom
    E = elbow_circle(S, W, U, L, a).elbow(phi)
    n = (W - S) / np.linalg.norm(W - S)
    R = Rotation.from_rotvec(theta * n).as_matrix()
    E2 = S + R @ (E - S)
    assert abs(wrap(swivel_from_points(S, E2, W, a) - phi - theta)) < 1e-9


@settings(max_examples=100, deadline=None)
@given(arm_geometry())
def test_phi_zero_is_the_lowest_elbow(geom):
    """Over a dense sweep of phi, the elbow is furthest along down at phi = 0."""
    S, W, U, L, a = geom
    circle = elbow_circle(S, W, U, L, a)
    phis = np.linspace(-np.pi, np.pi, 3601)
    E = circle.elbow(np.zeros_like(phis) + phis)  # broadcast one circle over many phi
    assert abs(phis[np.argmax(E @ a)]) < 2 * np.pi / 3600 + 1e-12


def test_sign_right_elbow_out_to_the_side_is_negative(arm):
    """For the right arm reaching forward, a lateral (-y) elbow gives phi < 0, a medial one > 0."""
    S, W = np.zeros(3), np.array([0.45, -0.05, -0.15])
    out = swivel_from_points(S, np.array([0.15, -0.2, -0.15]), W)
    inward = swivel_from_points(S, np.array([0.15, 0.2, -0.15]), W)
    assert out < 0 < inward
    # on the exoskeleton: hanging upper arm, forearm flexed forward: the elbow is the lowest
    q = np.zeros(7)
    q[3] = 1.2
    assert abs(exo_ctrl.swivel_angle(arm, q)) < 1e-12


def test_batched_matches_scalar(rng):
    """Batched swivel_from_points, swivel_frame and elbow_circle equal row-by-row calls."""
    S = rng.normal(size=(50, 3)) * 0.1
    W = S + rng.normal(size=(50, 3)) * 0.3
    E = S + rng.normal(size=(50, 3)) * 0.3
    phi, flags = swivel_from_points(S, E, W, return_flags=True)
    n, u, v, fl = swivel_frame(S, W)
    circle = elbow_circle(S, W, 0.3, 0.28)
    for k in range(50):
        p, f = swivel_from_points(S[k], E[k], W[k], return_flags=True)
        assert p == pytest.approx(phi[k], abs=1e-14) and f == flags[k]
        nk, uk, vk, _ = swivel_frame(S[k], W[k])
        np.testing.assert_allclose([nk, uk, vk], [n[k], u[k], v[k]], atol=1e-15)
        ck = elbow_circle(S[k], W[k], 0.3, 0.28)
        assert ck.radius == pytest.approx(circle.radius[k], abs=1e-15)
        assert ck.flags == circle.flags[k]
    np.testing.assert_allclose(np.cross(n, u), v, atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, u), 0, atol=1e-15)


def test_swivel_angle_of_configurations(arm, other_arm, rng):
    """swivel_angle(arm, q) equals swivel_from_points on Pinocchio joint centres, batched too."""
    for a in (arm, other_arm):
        qs = a.random_configurations(40, rng)
        c = exo_ctrl.joint_centers(a, qs)
        phi = exo_ctrl.swivel_angle(a, qs)
        np.testing.assert_allclose(phi, swivel_from_points(c.shoulder, c.elbow, c.wrist, a.down),
                                   atol=1e-15)
        for k in range(5):
            assert exo_ctrl.swivel_angle(a, qs[k]) == pytest.approx(phi[k], abs=1e-14)


# --- degenerate geometry: defined values and flags, never NaN -----------------


def test_axis_along_down_uses_fallback_reference():
    """Arm straight down: u is world x (the fallback), flagged, and phi is finite."""
    S, W = np.zeros(3), np.array([0, 0, -0.5])
    n, u, v, flags = swivel_frame(S, W)
    np.testing.assert_allclose(u, [1, 0, 0], atol=1e-15)
    assert flags & SwivelFlag.AXIS_ALONG_DOWN and flags & SwivelFlag.ILL_CONDITIONED
    phi, f = swivel_from_points(S, [0.1, 0.0, -0.2], W, return_flags=True)
    assert phi == pytest.approx(0.0, abs=1e-15) and f & SwivelFlag.AXIS_ALONG_DOWN
    # arm straight up: u is again world x
    n, u, v, flags = swivel_frame(S, -W)
    np.testing.assert_allclose(u, [1, 0, 0], atol=1e-15)


def test_near_vertical_is_flagged_ill_conditioned():
    """|n . down| > 0.95 sets ILL_CONDITIONED without the fallback."""
    _, _, _, flags = swivel_frame(np.zeros(3), np.array([0.1, 0.0, -0.5]))
    assert flags == SwivelFlag.ILL_CONDITIONED
    _, _, _, flags = swivel_frame(np.zeros(3), np.array([0.4, 0.0, -0.3]))
    assert flags == SwivelFlag.OK


def test_wrist_on_shoulder():
    """D = 0: n is taken as down, and every output is finite."""
    circle = elbow_circle(np.zeros(3), np.zeros(3), 0.3, 0.28)
    assert circle.flags & SwivelFlag.WRIST_AT_SHOULDER and circle.flags & SwivelFlag.UNREACHABLE
    np.testing.assert_allclose(circle.n, [0, 0, -1])
    assert np.all(np.isfinite(circle.elbow(0.3)))
    phi, f = swivel_from_points(np.zeros(3), [0.1, 0.2, 0.0], np.zeros(3), return_flags=True)
    assert np.isfinite(phi) and f & SwivelFlag.WRIST_AT_SHOULDER


@pytest.mark.parametrize("D, expect", [(0.58, SwivelFlag.STRETCHED),
                                       (0.70, SwivelFlag.STRETCHED | SwivelFlag.UNREACHABLE),
                                       (0.02, SwivelFlag.STRETCHED),
                                       (0.01, SwivelFlag.STRETCHED | SwivelFlag.UNREACHABLE)])
def test_stretched_and_unreachable_circles(D, expect):
    """R = 0 when the arm is straight or folded; beyond reach the nearest circle is returned."""
    W = np.array([D, 0.0, 0.0])
    circle = elbow_circle(np.zeros(3), W, 0.3, 0.28)
    assert circle.radius == pytest.approx(0.0, abs=1e-7)
    assert circle.flags & expect == expect
    E = circle.elbow(1.0)
    assert np.all(np.isfinite(E))
    assert np.linalg.norm(E) == pytest.approx(0.3, abs=1e-7)


def test_elbow_on_axis_gives_zero():
    """An elbow on the shoulder-wrist line gives phi = 0 and ELBOW_ON_AXIS."""
    phi, f = swivel_from_points(np.zeros(3), [0.3, 0, 0], [0.58, 0, 0], return_flags=True)
    assert phi == 0.0 and f & SwivelFlag.ELBOW_ON_AXIS


@settings(max_examples=300, deadline=None)
@given(point, point, point, unit)
def test_never_nan(S, E, W, a):
    """Any finite input, degenerate or not, gives finite outputs."""
    phi = swivel_from_points(S, E, W, a)
    assert np.isfinite(phi)
    c = elbow_circle(S, W, 0.3, 0.28, a)
    for x in (c.n, c.u, c.v, c.center, c.radius):
        assert np.all(np.isfinite(x))
    assert np.all(np.isfinite(c.elbow(0.7)))


def test_phi_range_is_half_open():
    """phi lies in (-pi, pi]: the elbow straight 'up' of the circle gives +pi."""
    phi = swivel_from_points(np.zeros(3), [0.1, 0.0, 0.1], [0.5, 0, 0])
    assert phi == pytest.approx(np.pi)


@pytest.mark.parametrize("args", [
    (np.zeros(2), np.zeros(3), np.zeros(3)),
    (np.zeros(3), np.full(3, np.nan), np.zeros(3)),
    (np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 3))),
    (np.zeros(3), [[0, 0, np.inf]], np.zeros(3)),
])
def test_bad_points_raise(args):
    """Wrong shapes, mismatched batches and NaN raise InvalidInputError."""
    with pytest.raises(exo_ctrl.InvalidInputError):
        swivel_from_points(*args)


def test_bad_lengths_and_down_raise():
    """Non-positive segment lengths, a zero down vector and a NaN phi raise InvalidInputError."""
    with pytest.raises(exo_ctrl.InvalidInputError):
        elbow_circle(np.zeros(3), np.ones(3), 0.0, 0.3)
    with pytest.raises(exo_ctrl.InvalidInputError):
        elbow_circle(np.zeros(3), np.ones(3), 0.3, -1)
    with pytest.raises(exo_ctrl.InvalidInputError):
        swivel_frame(np.zeros(3), np.ones(3), down=(0, 0, 0))
    with pytest.raises(exo_ctrl.InvalidInputError):
        elbow_circle(np.zeros(3), np.ones(3) * 0.2, 0.3, 0.3).elbow(np.nan)
