"""The swivel angle and its gradient with respect to the elbow and wrist centres, in floats.

The controller's swivel Jacobian J_phi = g_E^T J_E + g_W^T J_W comes from these
gradients and the Pinocchio Jacobians of the elbow and wrist centres. Plain floats
(no numpy) because the controller calls this once per 1 kHz period.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]


def swivel_gradient(p_world_shoulder: Vec3, down: Vec3, fallback: Vec3, p_world_elbow: Vec3,
                    p_world_wrist: Vec3) -> tuple[float, tuple[float, ...], tuple[float, ...],
                                                  bool]:
    """Swivel angle (Eq. 6 inverted) and its gradients in plain floats.

    phi = atan2(w . v, w . u) with w = E - S, n = (W - S)/|W - S|,
    u = (a - (a.n) n)/|a - (a.n) n| (Eq. 2), v = n x u. Its differential is
    d phi = g_E . dE + g_W . dW with g_E = (x v - y u)/r^2 and
    g_W = (I - n n^T) g_n / D, g_n = (x c_2 - y c_1)/r^2,
    c_1 = -((w.n) a + (a.n)(w - x u))/k, c_2 = u x w - (a.n)/k (m - (m.u) u), m = w x n,
    where x = w.u, y = w.v, r^2 = x^2 + y^2, k = |a - (a.n) n|, D = |W - S|.

    Args:
        p_world_shoulder: Shoulder centre S [m], three floats.
        down: Swivel reference a of Eq. 2 (unit), three floats.
        fallback: Unit reference used where n is along ``down`` (as in :mod:`exo_ctrl.swivel`).
        p_world_elbow: Elbow centre E [m], three floats.
        p_world_wrist: Wrist centre W [m], three floats.

    Returns:
        (phi [rad], g_E [rad/m] (3 floats), g_W [rad/m] (3 floats), well_defined): the
        gradients are zero and well_defined False where the swivel is undefined (wrist on
        the shoulder, elbow on the shoulder-wrist axis).
    """
    sx, sy, sz = p_world_shoulder
    ax, ay, az = down
    dx, dy, dz = p_world_wrist[0] - sx, p_world_wrist[1] - sy, p_world_wrist[2] - sz
    wx = p_world_elbow[0] - sx
    wy = p_world_elbow[1] - sy
    wz = p_world_elbow[2] - sz
    D = math.sqrt(dx * dx + dy * dy + dz * dz)
    zero = (0.0, 0.0, 0.0)
    if D < 1e-9:
        return 0.0, zero, zero, False
    nx, ny, nz = dx / D, dy / D, dz / D
    an = ax * nx + ay * ny + az * nz
    ux, uy, uz = ax - an * nx, ay - an * ny, az - an * nz
    k = math.sqrt(ux * ux + uy * uy + uz * uz)
    if k < 1e-9:  # n along the reference: the fallback axis, as in exo_ctrl.swivel
        ax, ay, az = fallback
        an = ax * nx + ay * ny + az * nz
        ux, uy, uz = ax - an * nx, ay - an * ny, az - an * nz
        k = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / k, uy / k, uz / k
    vx, vy, vz = ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux
    x = wx * ux + wy * uy + wz * uz
    y = wx * vx + wy * vy + wz * vz
    r2 = x * x + y * y
    if r2 < 1e-12:
        return 0.0, zero, zero, False
    phi = math.atan2(y, x)
    gE = ((x * vx - y * ux) / r2, (x * vy - y * uy) / r2, (x * vz - y * uz) / r2)
    wn = wx * nx + wy * ny + wz * nz
    c1x = -(wn * ax + an * (wx - x * ux)) / k
    c1y = -(wn * ay + an * (wy - x * uy)) / k
    c1z = -(wn * az + an * (wz - x * uz)) / k
    mx, my, mz = wy * nz - wz * ny, wz * nx - wx * nz, wx * ny - wy * nx
    mu = mx * ux + my * uy + mz * uz
    f = an / k
    c2x = (uy * wz - uz * wy) - f * (mx - mu * ux)
    c2y = (uz * wx - ux * wz) - f * (my - mu * uy)
    c2z = (ux * wy - uy * wx) - f * (mz - mu * uz)
    gnx, gny, gnz = (x * c2x - y * c1x) / r2, (x * c2y - y * c1y) / r2, (x * c2z - y * c1z) / r2
    gnn = gnx * nx + gny * ny + gnz * nz
    gW = ((gnx - gnn * nx) / D, (gny - gnn * ny) / D, (gnz - gnn * nz) / D)
    return (math.pi if phi == -math.pi else phi), gE, gW, True
