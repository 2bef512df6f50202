"""Tests of exo_ctrl.dynamics: hand-computed one-link cases, Pinocchio identities on the UL-EXO7."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exo_ctrl import dynamics as dy
from exo_ctrl.exceptions import InvalidInputError, ModelError

FIXTURES = Path(__file__).resolve().parent / "fixtures"
ONE_LINK = FIXTURES / "one_link.urdf"
G = 9.81


def _urdf_one_link() -> dict[str, float]:
    """The one-link fixture's numbers read straight from its XML."""
    root = ET.parse(ONE_LINK).getroot()
    inertial = root.find("link[@name='pendulum']/inertial")
    com = [float(x) for x in inertial.find("origin").get("xyz").split()]
    dyn = root.find("joint/dynamics")
    return {
        "m": float(inertial.find("mass").get("value")),
        "cx": com[0],
        "cz": com[2],
        "iyy": float(inertial.find("inertia").get("iyy")),
        "damping": float(dyn.get("damping")),
        "friction": float(dyn.get("friction")),
    }


@pytest.fixture(scope="module")
def one_link() -> pin.Model:
    """The one-link pendulum fixture as a bare Pinocchio model."""
    return pin.buildModelFromUrdf(str(ONE_LINK))


def _joint_dynamics_from_urdf(path: str, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    root = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    b = [float(joints[n].find("dynamics").get("damping")) for n in names]
    f = [float(joints[n].find("dynamics").get("friction")) for n in names]
    return np.array(b), np.array(f)


# --- one-link, hand-computed -----------------------------------------------


def test_one_link_gravity_matches_hand_formula(one_link):
    """g(theta) = m g (-cx cos(theta) - cz sin(theta)) for a COM at (cx, 0, cz), y-axis joint."""
    p = _urdf_one_link()
    theta = np.linspace(-2.0, 2.0, 41)
    # COM after rotating by theta about y: z = -cx sin(theta) + cz cos(theta); V = m g z.
    expected = p["m"] * G * (-p["cx"] * np.cos(theta) - p["cz"] * np.sin(theta))
    got = dy.gravity_torque(one_link, theta[:, None])[:, 0]
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_one_link_mass_matrix_is_parallel_axis_inertia(one_link):
    """M = Iyy + m (cx^2 + cz^2), independent of the angle."""
    p = _urdf_one_link()
    expected = p["iyy"] + p["m"] * (p["cx"] ** 2 + p["cz"] ** 2)
    M = dy.mass_matrix(one_link, np.array([[-1.0], [0.0], [1.3]]))
    np.testing.assert_allclose(M[:, 0, 0], expected, rtol=1e-12)


def test_one_link_friction_from_urdf_and_formula(one_link):
    """Friction parameters come from <dynamics>; torque = b v + f_c tanh(v / v_s)."""
    p = _urdf_one_link()
    fr = dy.FrictionModel.from_model(one_link, smoothing_velocity=0.05)
    assert fr.damping.tolist() == [p["damping"]]
    assert fr.coulomb.tolist() == [p["friction"]]
    v = np.array([-2.0, -0.05, 0.0, 0.01, 0.05, 3.0])
    expected = p["damping"] * v + p["friction"] * np.tanh(v / 0.05)
    np.testing.assert_allclose(fr.torque(v[:, None])[:, 0], expected, rtol=1e-14)
    # far from rest the smooth Coulomb term is the plain one, f_c sign(v)
    assert abs(fr.torque([3.0])[0] - (p["damping"] * 3.0 + p["friction"])) < 1e-12
    assert fr.torque([0.0])[0] == 0.0
    np.testing.assert_allclose(fr.torque_unchecked(v), expected, rtol=1e-14)


def test_one_link_coriolis_vanishes_and_compensation_adds_terms(one_link):
    """A single revolute joint has C = 0; compensation = g + k_f tau_f (with or without C v)."""
    p = _urdf_one_link()
    q, v = np.array([0.7]), np.array([1.5])
    assert dy.coriolis_matrix(one_link, q, v)[0, 0] == pytest.approx(0.0, abs=1e-14)
    g = p["m"] * G * (-p["cx"] * np.cos(0.7) - p["cz"] * np.sin(0.7))
    f = p["damping"] * 1.5 + p["friction"] * np.tanh(1.5 / dy.DEFAULT_SMOOTHING_VELOCITY)
    assert dy.nonlinear_effects(one_link, q, v)[0] == pytest.approx(g, abs=1e-12)
    for cor in (False, True):
        tau = dy.compensation_torque(one_link, q, v, coriolis=cor, friction_gain=0.5)
        assert tau[0] == pytest.approx(g + 0.5 * f, abs=1e-12)


def test_one_link_forward_dynamics_is_newton(one_link):
    """ABA gives a = (tau - g(theta)) / I on the pendulum."""
    p = _urdf_one_link()
    inertia = p["iyy"] + p["m"] * (p["cx"] ** 2 + p["cz"] ** 2)
    theta, tau = 0.4, 1.2
    g = p["m"] * G * (-p["cx"] * np.cos(theta) - p["cz"] * np.sin(theta))
    a = dy.forward_dynamics(one_link, [theta], [0.3], [tau])
    assert a[0] == pytest.approx((tau - g) / inertia, rel=1e-12)


def test_one_link_energy_hand_computed(one_link):
    """Kinetic 1/2 I v^2 and potential m g z_com with the joint 1 m above the origin."""
    p = _urdf_one_link()
    inertia = p["iyy"] + p["m"] * (p["cx"] ** 2 + p["cz"] ** 2)
    theta, v = 0.9, -2.0
    kin, pot = dy.mechanical_energy(one_link, [theta], [v])
    z = 1.0 - p["cx"] * np.sin(theta) + p["cz"] * np.cos(theta)
    assert kin == pytest.approx(0.5 * inertia * v * v, rel=1e-12)
    assert pot == pytest.approx(p["m"] * G * z, rel=1e-12)


# --- UL-EXO7: identities against independent Pinocchio computations -------


def test_friction_of_arm_is_the_urdf_dynamics_tags(arm):
    """FrictionModel.from_model(arm) holds the <dynamics> values of the URDF, in joint order."""
    b, f = _joint_dynamics_from_urdf(arm.urdf_path, arm.joint_names)
    fr = dy.FrictionModel.from_model(arm)
    np.testing.assert_array_equal(fr.damping, b)
    np.testing.assert_array_equal(fr.coulomb, f)


def test_gravity_is_gradient_of_potential(arm, rng):
    """g(q) equals central finite differences of the potential energy."""
    for q in arm.random_configurations(5, rng):
        g = dy.gravity_torque(arm, q)
        h = 1e-6
        fd = np.empty(7)
        for i in range(7):
            e = np.zeros(7)
            e[i] = h
            fd[i] = (dy.mechanical_energy(arm, q + e, np.zeros(7))[1]
                     - dy.mechanical_energy(arm, q - e, np.zeros(7))[1]) / (2 * h)
        np.testing.assert_allclose(g, fd, atol=1e-6)


def test_mass_matrix_symmetric_positive_and_consistent_with_rnea(arm, rng):
    """M is symmetric positive definite, M a = rnea(q, 0, a) - g, and 1/2 v^T M v is the KE."""
    qs = arm.random_configurations(5, rng)
    Ms = dy.mass_matrix(arm, qs)
    for q, M in zip(qs, Ms, strict=True):
        np.testing.assert_allclose(M, M.T, atol=0)
        assert np.linalg.eigvalsh(M).min() > 0.0
        a, v = rng.normal(size=7), rng.normal(size=7)
        data = arm.create_data()
        rn = pin.rnea(arm.model, data, q, np.zeros(7), a) - dy.gravity_torque(arm, q)
        np.testing.assert_allclose(M @ a, rn, atol=1e-10)
        assert dy.mechanical_energy(arm, q, v)[0] == pytest.approx(0.5 * v @ M @ v, rel=1e-10)


def test_coriolis_matrix_identities(arm, rng):
    """C v + g = RNEA(q, v, 0), and dM/dt - 2 C is skew (dM/dt by finite differences)."""
    q, v = arm.random_configurations(1, rng)[0], rng.normal(size=7)
    C = dy.coriolis_matrix(arm, q, v)
    np.testing.assert_allclose(C @ v + dy.gravity_torque(arm, q),
                               dy.nonlinear_effects(arm, q, v), atol=1e-10)
    h = 1e-6
    Mdot = (dy.mass_matrix(arm, q + h * v) - dy.mass_matrix(arm, q - h * v)) / (2 * h)
    S = Mdot - 2.0 * C
    np.testing.assert_allclose(S + S.T, 0.0, atol=1e-6)


def test_forward_dynamics_inverts_inverse_dynamics(arm, rng):
    """M a + C v + g = tau for a = ABA(q, v, tau), batched."""
    qs = arm.random_configurations(4, rng)
    vs, taus = rng.normal(size=(4, 7)), rng.normal(size=(4, 7))
    a = dy.forward_dynamics(arm, qs, vs, taus)
    for k in range(4):
        lhs = dy.mass_matrix(arm, qs[k]) @ a[k] + dy.nonlinear_effects(arm, qs[k], vs[k])
        np.testing.assert_allclose(lhs, taus[k], atol=1e-9)


def test_compensation_cancels_gravity_in_aba(arm, rng):
    """ABA with tau = g(q) at rest gives zero acceleration."""
    for q in arm.random_configurations(5, rng):
        a = dy.forward_dynamics(arm, q, np.zeros(7), dy.compensation_torque(arm, q, np.zeros(7)))
        assert np.abs(a).max() < 1e-9


# --- errors -----------------------------------------------------------------


def test_bad_inputs_raise_invalid_input(arm):
    """Wrong shapes, NaN, mismatched batches and bad friction settings raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match="shape"):
        dy.gravity_torque(arm, np.zeros(6))
    with pytest.raises(InvalidInputError, match="finite"):
        dy.mass_matrix(arm, [0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="batch"):
        dy.nonlinear_effects(arm, np.zeros((3, 7)), np.zeros((2, 7)))
    with pytest.raises(InvalidInputError, match="batch"):
        dy.forward_dynamics(arm, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((2, 7)))
    with pytest.raises(InvalidInputError, match="friction_gain"):
        dy.compensation_torque(arm, np.zeros(7), np.zeros(7), friction_gain=1.5)
    with pytest.raises(InvalidInputError, match="joints"):
        dy.compensation_torque(arm, np.zeros(7), np.zeros(7), friction=dy.FrictionModel.none(3))
    with pytest.raises(InvalidInputError, match=">= 0"):
        dy.FrictionModel(np.array([-1.0]), np.array([0.0]))
    with pytest.raises(InvalidInputError, match="smoothing_velocity"):
        dy.FrictionModel(np.array([1.0]), np.array([0.0]), smoothing_velocity=0.0)
    with pytest.raises(InvalidInputError, match="one length"):
        dy.FrictionModel(np.array([1.0]), np.array([0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="finite"):
        dy.FrictionModel(np.array([np.inf]), np.array([0.0]))


def test_unsupported_models_raise_model_error():
    """A free-flyer model (nq != nv) or a non-model object raises ModelError."""
    ff = pin.buildModelFromUrdf(str(ONE_LINK), pin.JointModelFreeFlyer())
    with pytest.raises(ModelError, match="nq"):
        dy.gravity_torque(ff, np.zeros(ff.nq))
    with pytest.raises(ModelError, match="Arm or a pinocchio Model"):
        dy.model_of("arm.urdf")
