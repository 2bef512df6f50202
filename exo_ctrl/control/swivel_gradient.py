"""The swivel angle and its gradient with respect to the elbow and wrist centres, in floats.

The controller's swivel Jacobian J_phi = g_E^T J_E + g_W^T J_W comes from these
gradients and the Pinocchio Jacobians of the elbow and wrist centres. The formula is
:func:`exo_ctrl.geometry.swivel_gradient` (compiled, shared with the QP IK); this is
the controller's form of it (unscaled gradients).
"""

from __future__ import annotations

from exo_ctrl.geometry import swivel_gradient as _gradient

Vec3 = tuple[float, float, float]


def swivel_gradient(p_world_shoulder: Vec3, down: Vec3, fallback: Vec3, p_world_elbow: Vec3,
                    p_world_wrist: Vec3) -> tuple[float, tuple[float, ...], tuple[float, ...],
                                                  bool]:
    """Swivel angle (Eq. 6 inverted) and its gradients in plain floats.

    phi = atan2(w . v, w . u) with w = E - S, n = (W - S)/|W - S|, u the reference a
    projected normal to n (Eq. 2), v = n x u; g_E = (x v - y u)/r^2 and
    g_W = (-z (x v - y u)/r^2 + (a.n)/|a - (a.n) n| v)/|W - S| with x = w.u, y = w.v,
    z = w.n, r^2 = x^2 + y^2 (the derivation is in exo_ctrl.geometry.swivel_gradient).

    Args:
        p_world_shoulder: Shoulder centre S [m], three floats.
        down: Swivel reference a of Eq. 2 (unit), three floats.
        fallback: Unused, kept for the signature: the fallback reference where n is along
            ``down`` is :func:`exo_ctrl.geometry.fallback_reference` of ``down``.
        p_world_elbow: Elbow centre E [m], three floats.
        p_world_wrist: Wrist centre W [m], three floats.

    Returns:
        (phi [rad], g_E [rad/m] (3 floats), g_W [rad/m] (3 floats), well_defined): the
        gradients are zero and well_defined False where the swivel is undefined (wrist on
        the shoulder, elbow within 1e-12 m of the shoulder-wrist axis).
    """
    phi, r, tE, tW, defined = _gradient(tuple(p_world_shoulder), tuple(p_world_elbow),
                                        tuple(p_world_wrist), tuple(down))
    if not defined:
        zero = (0.0, 0.0, 0.0)
        return 0.0, zero, zero, False
    return (phi, (tE[0] / r, tE[1] / r, tE[2] / r), (tW[0] / r, tW[1] / r, tW[2] / r), True)
