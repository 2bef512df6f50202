"""Tests of exo_ctrl.mocap.elbow (flexion axis, anatomical angles), the IK's elbow plane from
the axis, and exo_ctrl.mocap.validation (alignment, agreement with the authors' angles)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.ik import solve_ik_batch
from exo_ctrl.kinematics import forward_kinematics, joint_centers
from exo_ctrl.mocap.anatomy import ArmTrajectory
from exo_ctrl.mocap.elbow import (
    carrying_angle,
    elbow_flexion,
    fit_flexion_axis,
    fit_hinge_cone,
    forearm_rotation,
    segment_flexion,
)
from exo_ctrl.mocap.human_arm import R_ARM_LAB, human_joint_angles, to_arm_frame, tool_offset
from exo_ctrl.mocap.validation import agreement, align_lag, lowpass
from exo_ctrl.swivel import swivel_angle


def _rot(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis)[None] * np.asarray(angle)[:, None]).as_matrix()


def test_flexion_axis_recovers_a_known_axis_from_noisy_rigid_motion(rng):
    """A hinge with a known axis in the humerus, clusters moving rigidly, 2 mm marker noise."""
    n = 3000
    k = np.array([0.25, -0.95, 0.0])
    k /= np.linalg.norm(k)  # lateral-ish, normal to the humerus (z)
    S0, E0 = np.zeros(3), np.array([0.0, 0.0, -0.29])
    theta = rng.uniform(np.radians(5), np.radians(140), n)
    W0 = E0 + np.einsum("nij,j->ni", _rot(k, theta), [0.0, 0.0, -0.25])
    Ru = Rotation.random(n, random_state=3).as_matrix()
    t = rng.uniform(-1, 1, (n, 3))

    def world(p):
        return np.einsum("nij,nj->ni", Ru, np.broadcast_to(p, (n, 3))) + t + rng.normal(
            0, 0.002, (n, 3))

    ax = fit_flexion_axis(Ru, world(S0), world(E0), world(W0), k + [0.0, 0.0, 0.3])
    err = np.degrees(np.arccos(np.clip(np.dot(ax.axis, k), -1, 1)))
    assert err < 0.5 and ax.rms_deg < 2.0 and ax.n_frames > 0.7 * n
    assert ax.epicondyle_angle_deg == pytest.approx(np.degrees(np.arctan(0.3)), abs=0.5)
    # the sense follows k_init
    ax2 = fit_flexion_axis(Ru, world(S0), world(E0), world(W0), -k)
    assert np.dot(ax2.axis, k) < -0.99
    with pytest.raises(InvalidInputError, match="flexed"):
        fit_flexion_axis(Ru[:20], world(S0)[:20], world(E0)[:20], world(W0)[:20], k)


def test_hinge_cone_recovers_a_known_axis_and_carrying_angle(rng):
    """A hinge with a 12 deg carrying angle, 2 mm marker noise: the cone fit recovers the axis
    and the angle; the mean arm-plane normal (normal to the forearm in every frame) tilts
    away from the axis and reads about no carrying angle."""
    n = 3000
    k = np.array([0.25, -0.95, 0.0])
    k /= np.linalg.norm(k)  # normal to the humerus (z)
    c = np.radians(12.0)
    E0 = np.array([0.0, 0.0, -0.29])
    f0 = np.cos(c) * np.array([0.0, 0.0, -1.0]) + np.sin(c) * k  # forearm toward the axis
    theta = rng.uniform(np.radians(5), np.radians(140), n)
    W0 = E0 + 0.25 * np.einsum("nij,j->ni", _rot(k, theta), f0)
    Ru = Rotation.random(n, random_state=5).as_matrix()
    t = rng.uniform(-1, 1, (n, 3))

    def world(p):
        return np.einsum("nij,nj->ni", Ru, np.broadcast_to(p, (n, 3))) + t + rng.normal(
            0, 0.002, (n, 3))

    cone = fit_hinge_cone(Ru, world(E0), world(W0), k + [0.0, 0.0, 0.3])
    assert np.degrees(np.arccos(np.clip(np.dot(cone.axis, k), -1, 1))) < 0.5
    assert cone.carrying_angle_deg == pytest.approx(12.0, abs=0.5)
    assert cone.rms_deg < 1.0 and cone.n_frames == n and cone.conditioning < 0.2
    plane = fit_flexion_axis(Ru, world(np.zeros(3)), world(E0), world(W0), k)
    assert np.degrees(np.arccos(np.dot(plane.axis, k))) > 8.0
    with pytest.raises(InvalidInputError, match="hinge cone"):
        fit_hinge_cone(Ru[:20], world(E0)[:20], world(W0)[:20], k)


def test_segment_flexion_is_the_twist_about_the_axis(rng):
    """Forearm cluster = upper-arm cluster turned by a known flexion about k, after a swing
    about an axis normal to k: the twist is the flexion; identical clusters give 0."""
    n = 500
    k = np.array([0.2, -0.9, 0.3])
    k /= np.linalg.norm(k)
    s = np.cross(k, [0.0, 0.0, 1.0])
    s /= np.linalg.norm(s)
    theta = rng.uniform(-0.3, 2.6, n)
    beta = rng.uniform(-0.3, 0.3, n)
    Ru = Rotation.random(n, random_state=7).as_matrix()
    Rrel = np.einsum("nij,njk->nik", _rot(s, beta), _rot(k, theta))  # swing after twist
    Rf = np.einsum("nij,njk->nik", Ru, Rrel)
    np.testing.assert_allclose(segment_flexion(Ru, Rf, k), theta, atol=1e-12)
    np.testing.assert_allclose(segment_flexion(Ru, Ru, k), 0.0, atol=1e-12)
    Rf[3] = np.nan
    assert np.isnan(segment_flexion(Ru, Rf, k)[3])
    with pytest.raises(InvalidInputError, match="R_forearm"):
        segment_flexion(Ru, Rf[:10], k)


@pytest.mark.parametrize("side", ["right", "left"])
def test_forearm_turned_by_a_known_pronation_gives_that_angle(rng, side):
    """Styloid line turned about the forearm by psi (pronation sense of each side): psi."""
    n = 200
    psi = rng.uniform(np.radians(-20), np.radians(190), n)
    lateral = np.array([0.0, -1.0, 0.0]) if side == "right" else np.array([0.0, 1.0, 0.0])
    E = np.zeros((n, 3))
    W = np.tile([0.0, 0.0, -0.25], (n, 1))
    axis = [0.0, 0.0, 1.0] if side == "right" else [0.0, 0.0, -1.0]  # pronation sense
    s = np.einsum("nij,j->ni", _rot(axis, psi), lateral)
    R = Rotation.random(random_state=5).as_matrix()  # any common frame
    got = forearm_rotation(E @ R.T, W @ R.T, s @ R.T, np.tile(lateral, (n, 1)) @ R.T, side)
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - psi))), 0.0, atol=1e-12)


def test_elbow_flexion_ignores_the_carrying_angle(rng):
    """Flexion about k is recovered whatever the forearm's tilt out of the flexion plane."""
    n = 100
    k = np.tile([0.0, -1.0, 0.0], (n, 1))
    theta = rng.uniform(0.0, 2.5, n)
    alpha = rng.uniform(-0.3, 0.3, n)
    f = np.einsum("nij,j->ni", _rot([0.0, -1.0, 0.0], theta), [0.0, 0.0, -1.0])
    f = np.cos(alpha)[:, None] * f + np.sin(alpha)[:, None] * k
    S = np.tile([0.0, 0.0, 0.3], (n, 1))
    E = np.zeros((n, 3))
    np.testing.assert_allclose(elbow_flexion(S, E, 0.25 * f, k), theta, atol=1e-12)
    # a constant lateral tilt is the carrying angle, measured on the frames near extension
    f2 = np.einsum("nij,j->ni", _rot([0.0, -1.0, 0.0], theta), [0.0, 0.0, -1.0])
    f2 = np.cos(0.2) * f2 + np.sin(0.2) * k
    flex = elbow_flexion(S, E, 0.25 * f2, k)
    assert carrying_angle(E, 0.25 * f2, k, flex) == pytest.approx(0.2, abs=1e-12)
    with pytest.raises(InvalidInputError, match="extension"):
        carrying_angle(E, 0.25 * f2, k, flex + 1.0)


def test_ik_elbow_plane_from_the_axis_is_defined_at_a_straight_elbow(arm, rng):
    """Nearly straight elbow, 3 mm noise on the elbow centre: the flexion axis still gives the
    posture (humeral rotation and pronation), the measured elbow does not."""
    q = arm.random_configurations(200, rng)
    q[:, 3] = 0.03  # 1.7 deg of flexion
    # the same postures on the branch the IK picks without a reference (compared as angles)
    q, st = solve_ik_batch(arm, forward_kinematics(arm, q), swivel_angle(arm, q),
                           respect_limits=False)
    q = np.asarray(q)[np.asarray(st) == 0]
    c = joint_centers(arm, q)
    T = np.asarray(forward_kinematics(arm, q))
    R0, _ = tool_offset(arm)
    R_hand = np.einsum("nij,kj->nik", T[:, :3, :3], R0)
    k_world = np.cross(c.elbow - c.shoulder, c.wrist - c.elbow)
    k_world /= np.linalg.norm(k_world, axis=1, keepdims=True)
    S0 = np.asarray(arm.p_world_shoulder)

    def lab(p):
        return (p - S0) @ R_ARM_LAB

    E_noisy = c.elbow + rng.normal(0.0, 0.003, c.elbow.shape)
    n = q.shape[0]
    traj = ArmTrajectory(np.arange(n) / 100.0, np.zeros((n, 3)), lab(E_noisy), lab(c.wrist),
                         np.einsum("ji,njk->nik", R_ARM_LAB, R_hand), lab(c.wrist),
                         np.ones(n, bool), {}, "right", "synthetic", elbow_axis=k_world @ R_ARM_LAB)
    fr = to_arm_frame(traj, arm, frame="lab")
    def err(plane):
        return np.abs(np.angle(np.exp(1j * (human_joint_angles(arm, fr, elbow_plane=plane).q
                                             - q))))

    err_axis, err_elbow = err("axis"), err("elbow")
    assert n > 150
    assert np.degrees(err_axis[:, [2, 4]].max()) < 0.5
    assert np.degrees(np.median(err_elbow[:, [2, 4]])) > 5.0
    with pytest.raises(InvalidInputError, match="elbow_plane"):
        human_joint_angles(arm, fr, elbow_plane="nope")


def test_alignment_finds_a_known_lag_and_agreement_its_offset(rng):
    """A trimmed, offset copy of a signal: align_lag finds the lag; agreement the offset."""
    t = np.arange(800) / 100.0
    sig = lowpass(rng.normal(size=800).cumsum(), 100.0)
    k0, n = 137, 400
    lag, r = align_lag(sig, sig[k0:k0 + n] * 0.05)
    assert lag == k0 and r == pytest.approx(1.0)
    a = agreement(sig[k0:k0 + n] + 12.5 + 0.1 * np.sin(2 * np.pi * t[:n]), sig[k0:k0 + n])
    assert a.offset_deg == pytest.approx(12.5, abs=0.02) and a.rms_deg < 0.08 and a.r > 0.99
    with pytest.raises(InvalidInputError):
        align_lag(sig[:10], sig)
