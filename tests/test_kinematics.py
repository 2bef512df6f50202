"""Forward kinematics and joint centres against an independent product of exponentials."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl


def _twist_exp(w: np.ndarray, p: np.ndarray, theta: float) -> np.ndarray:
    """4x4 rigid motion of a rotation by theta about the line through p along w (Rodrigues)."""
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p - R @ p
    return T


def _poe(arm: exo_ctrl.Arm, q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for i in range(7):
        T = T @ _twist_exp(arm.axes[i], arm.points[i], q[i])
    return T @ arm.T_world_tool0


@pytest.mark.parametrize("which", ["arm", "other_arm", "left_arm"])
def test_fk_matches_product_of_exponentials(which, request, rng):
    """Pinocchio FK of the tool equals the product of exponentials of the derived zero-pose axes."""
    arm = request.getfixturevalue(which)
    qs = arm.random_configurations(200, rng)
    T = exo_ctrl.forward_kinematics(arm, qs)
    for k in range(len(qs)):
        np.testing.assert_allclose(T[k], _poe(arm, qs[k]), atol=1e-12)


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_batch_equals_single(which, request, rng):
    """(N, 7) input gives the same poses and centres as N calls with (7,)."""
    arm = request.getfixturevalue(which)
    qs = arm.random_configurations(20, rng)
    T = exo_ctrl.forward_kinematics(arm, qs)
    c = exo_ctrl.joint_centers(arm, qs)
    assert T.shape == (20, 4, 4) and c.elbow.shape == (20, 3)
    for k in range(20):
        np.testing.assert_array_equal(T[k], exo_ctrl.forward_kinematics(arm, qs[k]))
        ck = exo_ctrl.joint_centers(arm, qs[k])
        np.testing.assert_array_equal(ck.elbow, c.elbow[k])
        np.testing.assert_array_equal(ck.wrist, c.wrist[k])
        np.testing.assert_array_equal(ck.shoulder, c.shoulder[k])


def test_centres_match_urdf_frames(arm, rng):
    """On the UL-EXO7, the derived centres coincide with the URDF's named frames."""
    data = arm.create_data()
    for q in arm.random_configurations(50, rng):
        pin.framesForwardKinematics(arm.model, data, q)
        c = exo_ctrl.joint_centers(arm, q)
        for name, p in (("shoulder_center", c.shoulder), ("elbow_center", c.elbow),
                        ("wrist_center", c.wrist)):
            np.testing.assert_allclose(data.oMf[arm.frame_id(name)].translation, p, atol=1e-14)


def test_wrist_centre_is_fixed_in_the_hand(arm, other_arm, rng):
    """The wrist centre expressed in the tool frame is the same in every configuration."""
    for a in (arm, other_arm):
        qs = a.random_configurations(30, rng)
        T = exo_ctrl.forward_kinematics(a, qs)
        W = exo_ctrl.joint_centers(a, qs).wrist
        local = np.einsum("nji,nj->ni", T[:, :3, :3], W - T[:, :3, 3])
        np.testing.assert_allclose(local, np.broadcast_to(local[0], local.shape), atol=1e-12)


def test_explicit_data_buffer(arm, rng):
    """A caller's own pin.Data gives the same result as the default buffer."""
    q = arm.random_configurations(1, rng)[0]
    np.testing.assert_array_equal(exo_ctrl.forward_kinematics(arm, q, data=arm.create_data()),
                                  exo_ctrl.forward_kinematics(arm, q))


@pytest.mark.parametrize("q", [np.zeros(6), np.zeros((3, 8)), np.zeros((2, 3, 7)), "abc",
                               [0, 0, 0, np.nan, 0, 0, 0], [0, 0, np.inf, 0, 0, 0, 0],
                               np.array([[0.0] * 7, [0.0] * 6 + [np.nan]])])
def test_bad_q_raises(arm, q):
    """Wrong shapes, non-numbers, NaN and inf raise InvalidInputError, for FK and centres."""
    with pytest.raises(exo_ctrl.InvalidInputError):
        exo_ctrl.forward_kinematics(arm, q)
    with pytest.raises(exo_ctrl.InvalidInputError):
        exo_ctrl.joint_centers(arm, q)
    with pytest.raises(exo_ctrl.InvalidInputError):
        exo_ctrl.swivel_angle(arm, q)


def test_lists_and_ints_are_accepted(arm):
    """Plain Python sequences of ints work as q."""
    T = exo_ctrl.forward_kinematics(arm, [0, 0, 0, 1, 0, 0, 0])
    assert T.shape == (4, 4)
