"""The torque laws: the desired joint acceleration, applied as tau = M a_des + compensation.

``null_space`` (the default): the self-motion. With the 6x7 hand Jacobian J and the
swivel gradient J_phi = d phi / d q, the square augmented Jacobian [J; J_phi] maps joint
rates to (hand twist, swivel rate); its inverse gives the self-motion direction z
(J z = 0, J_phi z = 1) and a right inverse J# of J, and a_des = w z s + J# (-dJ/dt v)
(w fades the swivel gain out near self-motion singularities).
M z s lies in the dynamically consistent null space of the hand, so it produces no force
at the hand. ``joint_pd``: a joint-space PD toward the IK configuration,
a_des = K_p (q_ik - q) - K_d v.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg.lapack import dgesv as _dgesv

from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.safety import SafetyLimits

FloatArray = npt.NDArray[np.float64]

LAWS = ("null_space", "joint_pd")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def joint_pd_acceleration(q: FloatArray, v: FloatArray, q_des: FloatArray | None,
                          gains: ControllerGains, v_des: FloatArray | None = None
                          ) -> FloatArray:
    """a_des = K_p (q_des - q) + K_d (v_des - v) [rad/s^2] (7,).

    v_des None damps the absolute velocity (v_des = 0); q_des None gives the damping only.
    """
    a_des = -gains.joint_damping * v
    if v_des is not None:
        a_des = a_des + gains.joint_damping * v_des
    if q_des is not None:
        a_des = a_des + gains.joint_stiffness * (q_des - q)
    return a_des


def null_space_acceleration(model: pin.Model, data: pin.Data, tool: int, q: FloatArray,
                            v: FloatArray, J: FloatArray, J_phi: FloatArray, s: float,
                            gains: ControllerGains, limits: SafetyLimits,
                            jaug: FloatArray, rhs: FloatArray, zeros: FloatArray
                            ) -> tuple[FloatArray, FloatArray] | None:
    """a_des = w z s + J# (-dJ/dt v) from the augmented Jacobian [J; J_phi], or None.

    Near a self-motion singularity the joint rates per unit swivel rate |z| grow without
    bound; the swivel gain w fades linearly from 1 at max|z_i| =
    ``limits.self_motion_gain_onset`` to 0 at ``limits.max_self_motion_gain``, and the
    drift term is scaled down to at most ``limits.drift_limit`` per joint, so that the
    law does not itself drive a joint to over-speed there.

    Args:
        model, data: The arm's Pinocchio model and the caller's work buffer.
        tool: Hand frame id.
        q, v: Joint positions [rad] and velocities [rad/s], (7,).
        J: Hand Jacobian, world-aligned at the hand origin, (6, 7).
        J_phi: Swivel gradient d phi / d q [rad/rad], (7,).
        s: Desired swivel acceleration [rad/s^2] (limited to gains.max_swivel_acceleration).
        gains: The gains (max_swivel_acceleration, drift_compensation).
        limits: The safety limits (self-motion gain fade, drift limit).
        jaug: Work buffer (7, 7).  rhs: Work buffer (7, 2), Fortran order, rhs[6, 1] = 1.
        zeros: Zero vector (7,).

    Returns:
        (a_des [rad/s^2] (7,), z = dq/dphi (7,)), or None where the self-motion is
        ill-conditioned: max|z_i| above ``limits.max_self_motion_gain`` or [J; J_phi]
        singular.
    """
    jaug[:6] = J
    jaug[6] = J_phi
    lim = gains.max_swivel_acceleration
    s_lim = min(max(s, -lim), lim)
    rhs[6, 0] = 0.0  # columns: the drift-cancelling (hand, swivel) acceleration, and e_7
    if gains.drift_compensation:
        pin.forwardKinematics(model, data, q, v, zeros)
        acc = pin.getFrameClassicalAcceleration(model, data, tool, _LWA)
        np.negative(acc.vector, out=rhs[:6, 0])
    else:
        rhs[:6, 0] = 0.0
    _lu, _piv, sol, info = _dgesv(jaug, rhs)
    if info != 0 or not math.isfinite(float(sol.sum())):
        return None
    z = sol[:, 1]
    zmax = float(np.abs(z).max())
    top, onset = limits.max_self_motion_gain, limits.self_motion_gain_onset
    if zmax > top:
        return None
    w = 1.0 if zmax <= onset else (top - zmax) / (top - onset)
    drift = sol[:, 0]
    dmax = float(np.abs(drift).max())
    if dmax > limits.drift_limit:
        drift = drift * (limits.drift_limit / dmax)
    return drift + (w * s_lim) * z, z.copy()
