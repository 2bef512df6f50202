"""Tests of exo_ctrl.manipulability: ellipsoids from Pinocchio Jacobians, the human arm, Lemma 1."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exo_ctrl.exceptions import FrameNotFound, InvalidInputError, JointNotFound
from exo_ctrl.kinematics import joint_centers
from exo_ctrl.manipulability import (
    Ellipsoid,
    build_human_arm,
    compare_ellipsoids,
    ellipsoid_from_jacobians,
    frame_jacobians,
    lemma1_ellipsoid,
    lemma1_sigma1,
    manipulability_ellipsoid,
    rotation_to_quaternion,
)

U, L = 0.29, 0.25


@pytest.fixture(scope="module")
def human():
    """The human-arm model with the UE-ADL subjects' segment lengths."""
    return build_human_arm(U, L)


def random_human_q(n: int, rng: np.random.Generator) -> np.ndarray:
    """Random configurations: uniform shoulder quaternions, elbow flexion in (0.05, 2.6) rad."""
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1)[:, None]
    return np.concatenate([quat, rng.uniform(0.05, 2.6, (n, 1))], axis=1)


def centres(human, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shoulder, elbow, wrist centres of the human model by Pinocchio FK."""
    data = human.create_data()
    S, E, W = (np.empty((q.shape[0], 3)) for _ in range(3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(human.model, data, qk)
        S[k] = data.oMf[human.frame_ids["shoulder_center"]].translation
        E[k] = data.oMf[human.frame_ids["elbow_center"]].translation
        W[k] = data.oMf[human.frame_ids["wrist_center"]].translation
    return S, E, W


def test_human_model_structure(human):
    """The human model has a spherical shoulder (nq 4, nv 3), a revolute elbow and U, L."""
    m = human.model
    assert m.joints[1].shortname() == "JointModelSpherical"
    assert m.joints[2].nq == 1 and m.nq == 5 and m.nv == 4
    S, E, W = centres(human, np.array([[0.0, 0.0, 0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(E[0], [0, 0, -U], atol=1e-15)
    np.testing.assert_allclose(W[0], [0, 0, -U - L], atol=1e-15)


def test_configuration_reproduces_points(human, rng):
    """configuration(E, W, S) puts the model's elbow and wrist centres on the given points."""
    q0 = random_human_q(300, rng)
    _, E, W = centres(human, q0)
    shift = rng.normal(size=(300, 3))
    q = human.configuration(E + shift, W + shift, shift)
    _, E2, W2 = centres(human, q)
    np.testing.assert_allclose(E2, E, atol=1e-12)
    np.testing.assert_allclose(W2, W, atol=1e-12)
    np.testing.assert_allclose(q[:, 4], q0[:, 4], atol=1e-9)


def test_configuration_straight_arm(human):
    """A straight arm (elbow on the shoulder-wrist line) gets a valid configuration."""
    q = human.configuration([0.0, 0.0, -U], [0.0, 0.0, -U - L])
    _, E, W = centres(human, q[None])
    np.testing.assert_allclose(W[0], [0, 0, -U - L], atol=1e-12)
    assert abs(q[4]) < 1e-12


def test_rotation_to_quaternion_matches_pinocchio(rng):
    """The batched matrix-to-quaternion conversion agrees with pin.Quaternion (up to sign)."""
    quat = rng.normal(size=(500, 4))
    quat /= np.linalg.norm(quat, axis=1)[:, None]
    R = np.array([pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix() for q in quat])
    out = rotation_to_quaternion(R)
    dots = np.abs(np.einsum("ij,ij->i", out, quat))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)


def test_lemma1_sigma1_equals_pinocchio_svd(human, rng):
    """Lemma 1's sigma1 (Eq. 25) equals the top singular value of the Pinocchio wrist Jacobian."""
    q = random_human_q(2000, rng)
    S, E, W = centres(human, q)
    ell = manipulability_ellipsoid(human, q)
    Lws = np.linalg.norm(W - S, axis=1)
    Lwe = np.linalg.norm(W - E, axis=1)
    wrist_angle = np.arccos(np.einsum("ij,ij->i", W - S, W - E) / (Lws * Lwe))
    np.testing.assert_allclose(lemma1_sigma1(Lws, Lwe, wrist_angle), ell.sigma1, atol=1e-9)
    # the same from the elbow angle: Lws sin(varphi) = U sin(interior elbow angle)
    interior = np.pi - q[:, 4]
    wrist_angle2 = np.arcsin(np.clip(U * np.sin(interior) / Lws, -1, 1))
    wrist_angle2 = np.where(Lws**2 + L**2 - U**2 < 0, np.pi - wrist_angle2, wrist_angle2)
    np.testing.assert_allclose(lemma1_sigma1(Lws, L, wrist_angle2), ell.sigma1, atol=1e-9)


def test_u1_lies_in_plane_S(human, rng):
    """The major axis u1 from the Pinocchio SVD lies in the plane of S, E, W (Lemma 1)."""
    q = random_human_q(2000, rng)
    S, E, W = centres(human, q)
    ell = manipulability_ellipsoid(human, q)
    normal = np.cross(E - S, W - S)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    assert np.max(np.abs(np.einsum("ij,ij->i", ell.major_axis, normal))) < 1e-9
    # and the axis normal to S has radius Lws (lambda3 = Lws^2, Eq. 43)
    k = np.argmax(np.abs(np.einsum("nij,nj->ni", ell.axes, normal)), axis=1)
    np.testing.assert_allclose(ell.radii[np.arange(len(k)), k], np.linalg.norm(W - S, axis=1),
                               atol=1e-9)


def test_lemma1_ellipsoid_matches_svd(human, rng):
    """The closed-form ellipsoid (radii, axes) equals Pinocchio's SVD on random configurations."""
    q = random_human_q(1000, rng)
    S, E, W = centres(human, q)
    ell = manipulability_ellipsoid(human, q)
    cf = lemma1_ellipsoid(S, E, W)
    np.testing.assert_allclose(cf.ellipsoid.radii, ell.radii, atol=1e-9)
    gap = np.min(np.abs(np.diff(ell.radii, axis=1)), axis=1)
    ok = gap > 1e-6  # axes are defined only for distinct radii
    dots = np.abs(np.einsum("nij,nij->ni", cf.ellipsoid.axes[ok], ell.axes[ok]))
    np.testing.assert_allclose(dots, 1.0, atol=1e-8)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", cf.u1, ell.major_axis)), 1.0,
                               atol=1e-8)
    assert np.all(cf.w_coef >= 0.0)


def test_single_configuration_shapes(human):
    """An unbatched q gives an unbatched ellipsoid with descending radii and orthonormal axes."""
    ell = manipulability_ellipsoid(human, np.array([0.0, 0.0, 0.0, 1.0, 1.0]))
    assert ell.axes.shape == (3, 3) and ell.radii.shape == (3,) and ell.center.shape == (3,)
    assert np.all(np.diff(ell.radii) <= 0)
    np.testing.assert_allclose(ell.axes @ ell.axes.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(ell.axes) > 0
    with pytest.raises(ValueError):
        ell.radii[0] = 1.0


def test_exo_ellipsoid_matches_finite_differences(arm, rng):
    """The UL-EXO7 wrist ellipsoid equals the SVD of a finite-difference (pin.integrate) J."""
    q = arm.random_configurations(20, rng)
    ell = manipulability_ellipsoid(arm, q, joints=arm.joint_names[:4])
    h = 1e-6
    for k in range(q.shape[0]):
        Jfd = np.empty((3, 4))
        for j in range(4):
            dv = np.zeros(7)
            dv[j] = h
            qp, qm = pin.integrate(arm.model, q[k], dv), pin.integrate(arm.model, q[k], -dv)
            Jfd[:, j] = (joint_centers(arm, qp).wrist - joint_centers(arm, qm).wrist) / (2 * h)
        ref = ellipsoid_from_jacobians(Jfd, joint_centers(arm, q[k]).wrist)
        np.testing.assert_allclose(ell.radii[k], ref.radii, atol=1e-7)
        np.testing.assert_allclose(ell.center[k], ref.center, atol=1e-12)


def test_exo_versus_human_difference_is_the_shoulder_axes(arm, rng):
    """JJ^T(exo) - JJ^T(human) = [r]x (G - I) [r]x^T at the same S, E, W; comparison consistent."""
    q = arm.random_configurations(500, rng)
    c = joint_centers(arm, q)
    human = build_human_arm(arm.upper_arm_length, arm.forearm_length)
    qh = human.configuration(c.elbow, c.wrist, c.shoulder)
    Je, _, _ = frame_jacobians(arm, q, joints=arm.joint_names[:4])
    Jh, ph, _ = frame_jacobians(human, qh)
    np.testing.assert_allclose(ph, c.wrist - c.shoulder, atol=1e-12)
    r = c.wrist - c.shoulder
    cross = np.zeros((500, 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    cross -= np.swapaxes(cross, 1, 2)
    axes = np.empty((500, 3, 3))
    data = arm.create_data()
    for k in range(500):
        pin.computeJointJacobians(arm.model, data, q[k])
        axes[k] = np.array(pin.getJointJacobian(arm.model, data, 3, pin.WORLD))[3:, :3]
    G = axes @ np.swapaxes(axes, 1, 2)
    lhs = Je @ np.swapaxes(Je, 1, 2) - Jh @ np.swapaxes(Jh, 1, 2)
    rhs = cross @ (G - np.eye(3)) @ np.swapaxes(cross, 1, 2)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    ex = ellipsoid_from_jacobians(Je, c.wrist)
    hu = ellipsoid_from_jacobians(Jh, c.wrist)
    cmp = compare_ellipsoids(ex, hu, c.shoulder, c.elbow)
    same = compare_ellipsoids(hu, hu, c.shoulder, c.elbow)
    np.testing.assert_allclose(same.major_axis_angle, 0.0, atol=1e-6)
    np.testing.assert_allclose(same.sigma1_ratio, 1.0, atol=1e-12)
    assert np.max(same.out_of_plane_angle) < 1e-8  # Lemma 1 for the human arm
    assert np.all((cmp.major_axis_angle >= 0) & (cmp.major_axis_angle <= np.pi / 2 + 1e-12))
    np.testing.assert_allclose(cmp.sigma1_ratio, ex.radii[:, 0] / hu.radii[:, 0])
    assert np.max(cmp.major_axis_angle) > 1e-3  # the exoskeleton's shoulder is not a ball joint
    print(f"exo vs human over {len(q)} configurations: major-axis angle median "
          f"{np.degrees(np.median(cmp.major_axis_angle)):.1f} deg, p95 "
          f"{np.degrees(np.percentile(cmp.major_axis_angle, 95)):.1f} deg; sigma1 ratio "
          f"median {np.median(cmp.sigma1_ratio):.3f}, range {cmp.sigma1_ratio.min():.3f}.."
          f"{cmp.sigma1_ratio.max():.3f}")


def test_joint_subset_elbow_only(arm, rng):
    """With only the elbow joint the ellipsoid is a segment of radius |omega4 x (W - E)| = L."""
    q = arm.random_configurations(10, rng)
    ell = manipulability_ellipsoid(arm, q, joints=["elbow_flexion"])
    np.testing.assert_allclose(ell.radii[:, 0], arm.forearm_length, atol=1e-12)
    np.testing.assert_allclose(ell.radii[:, 1:], 0.0, atol=1e-12)


def test_errors(arm, human):
    """Unknown frames and joints, bad q, bad lengths and bad shapes raise exo_ctrl exceptions."""
    with pytest.raises(FrameNotFound):
        manipulability_ellipsoid(arm, arm.neutral(), frame="nope")
    with pytest.raises(JointNotFound):
        manipulability_ellipsoid(arm, arm.neutral(), joints=["nope"])
    with pytest.raises(InvalidInputError):
        manipulability_ellipsoid(arm, arm.neutral(), joints=[])
    with pytest.raises(InvalidInputError, match="quaternion"):
        manipulability_ellipsoid(human, np.array([0.0, 0.0, 0.0, 2.0, 0.0]))
    with pytest.raises(InvalidInputError, match="shape"):
        manipulability_ellipsoid(human, np.zeros(7))
    with pytest.raises(InvalidInputError):
        build_human_arm(-0.3, 0.25)
    with pytest.raises(InvalidInputError):
        human.configuration([0.0, 0.0, 0.0], [0.0, 0.0, -0.5])
    with pytest.raises(InvalidInputError):
        lemma1_sigma1(-1.0, 0.2, 0.3)
    with pytest.raises(InvalidInputError):
        lemma1_sigma1(np.nan, 0.2, 0.3)
    with pytest.raises(InvalidInputError):
        lemma1_ellipsoid([0, 0, 0], [0, 0, -0.3], [0, 0, 0])
    with pytest.raises(InvalidInputError):
        ellipsoid_from_jacobians(np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(FrameNotFound):
        human.frame_id("hand")
    a = Ellipsoid(np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)), np.ones((2, 3)))
    b = Ellipsoid(np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)), np.ones((3, 3)))
    with pytest.raises(InvalidInputError):
        compare_ellipsoids(a, b, np.zeros(3), np.ones(3))
    z = Ellipsoid(np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)))
    with pytest.raises(InvalidInputError):
        compare_ellipsoids(a, z, np.zeros(3), np.ones(3))


def test_exo_wrist_jjt_depends_only_on_the_centres(arm, rng):
    """The UL-EXO7 wrist J J^T from S, E, W alone (exo_wrist_jjt of the script) is Pinocchio's."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "evaluate_reference.py"
    spec = importlib.util.spec_from_file_location("evaluate_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    q = arm.random_configurations(300, rng)
    c = joint_centers(arm, q)
    J, _, _ = frame_jacobians(arm, q, joints=arm.joint_names[:4])
    np.testing.assert_allclose(mod.exo_wrist_jjt(np.asarray(arm.axes[0]), c.shoulder, c.elbow,
                                                 c.wrist), J @ np.swapaxes(J, 1, 2), atol=1e-12)
