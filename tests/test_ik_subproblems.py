"""Property tests of the Paden-Kahan subproblems 1, 2 and 3 (exo_ctrl.ik.subproblems)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.ik.subproblems import rotate, subproblem1, subproblem2, subproblem3

SETTINGS = settings(max_examples=200, deadline=None)

coord = st.floats(-2.0, 2.0, allow_nan=False)
vec3 = st.tuples(coord, coord, coord).map(np.array)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
unit3 = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 0.2).map(lambda v: np.array(v) / np.linalg.norm(v))


def _wrap(x: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(x)))


def _about(w: np.ndarray, r: np.ndarray, theta: float, p: np.ndarray) -> np.ndarray:
    """Rotate p about the line (w, r) with an independent implementation (scipy Rotation)."""
    return r + Rotation.from_rotvec(theta * np.asarray(w)).apply(p - r)


@SETTINGS
@given(w=unit3, r=vec3, p=vec3, theta=angle)
def test_subproblem1_recovers_the_rotation(w, r, p, theta):
    """Subproblem 1 returns the angle that rotated p onto d (checked with expm), off the axis."""
    d = _about(w, r, theta, p)
    th, deg = subproblem1(w, p, d, r)
    radius = np.linalg.norm(np.cross(w, p - r))
    if radius < 1e-3:
        assert deg[0] == (radius <= 1e-12 * np.linalg.norm(p - r))
        return
    assert not deg[0]
    assert abs(_wrap(th[0] - theta)) < 1e-9 / radius
    np.testing.assert_allclose(_about(w, r, th[0], p), d, atol=1e-10)


def test_subproblem1_on_the_axis_is_flagged():
    """A point on the axis fits every angle: flagged degenerate, theta = 0, no NaN."""
    th, deg = subproblem1([0, 0, 1], [0, 0, 2], [0, 0, 2])
    assert deg[0] and th[0] == 0.0


@SETTINGS
@given(wi=unit3, wj=unit3, r=vec3, p=vec3, ti=angle, tj=angle)
def test_subproblem2_solutions_reach_the_target(wi, wj, r, p, ti, tj):
    """Every subproblem-2 solution maps p onto d (expm check), and the generating pair is one."""
    if np.linalg.norm(np.cross(wi, wj)) < 0.1 or np.linalg.norm(p - r) < 0.05:
        return
    d = _about(wi, r, ti, _about(wj, r, tj, p))
    sol = subproblem2(wi, wj, p, d, r)
    assert sol.count[0] in (1, 2)
    # a double root (count 1, gamma = 0) is only determined to about sqrt(eps) (Eq. 17),
    # amplified by the cone geometry: hypothesis found 1.04e-7 |p - r| with p on axis j
    atol = 1e-6 * np.linalg.norm(p - r) if sol.count[0] == 1 else 1e-9
    for k in range(2):
        got = _about(wi, r, sol.theta_i[0, k], _about(wj, r, sol.theta_j[0, k], p))
        np.testing.assert_allclose(got, d, atol=atol)
    well_posed = (np.linalg.norm(np.cross(wj, p - r)) > 0.05
                  and np.linalg.norm(np.cross(wi, d - r)) > 0.05)
    if well_posed and sol.count[0] == 2:
        # the generating pair is one of the two roots
        err = np.abs(_wrap(sol.theta_i[0] - ti)) + np.abs(_wrap(sol.theta_j[0] - tj))
        assert err.min() < 1e-6


def test_subproblem2_counts_zero_one_two():
    """Eq. 14's 0 / 1 / 2 solution cases: a target off both cones, tangent, and generic."""
    wi, wj = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    p = np.array([0.0, 1.0, 0.0])  # rotating about x keeps p in the y-z plane
    # generic: two solutions
    d2 = _about(wi, np.zeros(3), 0.4, _about(wj, np.zeros(3), 0.7, p))
    # tangent: d on the z axis is reachable only with p rotated onto +z (gamma = 0)
    d1 = np.array([0.0, 0.0, 1.0])
    # unreachable: p keeps x = 0 under wj, so after wi its z is within the unit disc
    # and the circle about z at height z_d requires |z_d| <= 1; use |d| != |p|: none
    d0 = np.array([0.0, 0.0, 1.5])
    sol = subproblem2(wi, wj, p, np.stack([d2, d1, d0]))
    assert sol.count.tolist() == [2, 1, 0]
    assert np.all(np.isfinite(sol.theta_i)) and np.all(np.isfinite(sol.theta_j))
    np.testing.assert_allclose(sol.theta_i[1, 0], sol.theta_i[1, 1])
    assert sol.singular[1]  # d1 lies on w_i: theta_i undetermined


def test_subproblem2_singular_uses_the_default():
    """With the target on the outer axis, theta_i is the given default and d is still reached."""
    wi, wj = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    p = np.array([0.0, 1.0, 0.0])
    d = np.array([0.0, 0.0, 1.0])
    sol = subproblem2(wi, wj, p, d, default_i=0.8)
    assert sol.singular[0]
    np.testing.assert_allclose(sol.theta_i[0], 0.8)
    got = _about(wi, np.zeros(3), 0.8, _about(wj, np.zeros(3), sol.theta_j[0, 0], p))
    np.testing.assert_allclose(got, d, atol=1e-12)


@SETTINGS
@given(w=unit3, r=vec3, p=vec3, q=vec3, theta=angle)
def test_subproblem3_solutions_have_the_distance(w, r, p, q, theta):
    """Both subproblem-3 roots put p at the asked distance from q, and theta is one of them."""
    if (np.linalg.norm(np.cross(w, p - r)) < 0.05 or np.linalg.norm(np.cross(w, q - r)) < 0.05):
        return
    delta = np.linalg.norm(_about(w, r, theta, p) - q)
    sol = subproblem3(w, p, q, delta, r)
    assert sol.count[0] in (1, 2)
    for k in range(2):
        got = np.linalg.norm(_about(w, r, sol.theta[0, k], p) - q)
        assert abs(got - delta) < 1e-7
    if sol.count[0] == 2:
        assert np.abs(_wrap(sol.theta[0] - theta)).min() < 1e-5


def test_subproblem3_counts_and_degenerate():
    """Too far gives count 0 (nearest approach), tangent 1, generic 2; p on the axis is flagged."""
    w = np.array([0.0, 0.0, 1.0])
    p, q = np.array([1.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0])
    sol = subproblem3(w, p, q, [2.0, 3.0, 4.0, 5.0])  # min 2, max 4
    assert sol.count.tolist() == [1, 2, 1, 0]
    np.testing.assert_allclose(abs(_wrap(sol.theta[3, 0])), np.pi)  # farthest approach
    deg = subproblem3(w, [0.0, 0.0, 1.0], q, 3.0)
    assert deg.degenerate[0] and np.all(np.isfinite(deg.theta))


def test_rotate_matches_scipy():
    """The batched Rodrigues rotation equals scipy's rotation-vector rotation."""
    rng = np.random.default_rng(0)
    w = rng.normal(size=(20, 3))
    w /= np.linalg.norm(w, axis=1)[:, None]
    x = rng.normal(size=(20, 3))
    th = rng.uniform(-4, 4, 20)
    got = rotate(w, th, x)
    want = np.array([_about(w[i], np.zeros(3), th[i], x[i]) for i in range(20)])
    np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("call", [
    lambda: subproblem1([0, 0, 2], [1, 0, 0], [0, 1, 0]),
    lambda: subproblem1([0, 0, 1], [np.nan, 0, 0], [0, 1, 0]),
    lambda: subproblem1([0, 0, 1], [1, 0], [0, 1, 0]),
    lambda: subproblem2([0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0]),
    lambda: subproblem2([0, 0, 1], [1, 0, 0], [1, 0, 0], [0, 1, 0], default_i=np.inf),
    lambda: subproblem3([0, 0, 1], [1, 0, 0], [0, 1, 0], -1.0),
    lambda: subproblem3([0, 0, 1], [1, 0, 0], [0, 1, 0], np.nan),
])
def test_subproblems_reject_bad_input(call):
    """Non-unit or parallel axes, NaN, wrong shapes, negative distances: InvalidInputError."""
    with pytest.raises(InvalidInputError):
        call()
