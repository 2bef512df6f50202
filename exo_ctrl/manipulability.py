"""Translational manipulability ellipsoids from Pinocchio Jacobians; the human-arm model; Lemma 1.

The paper's reference swivel (Section 3.1, Eqs 25-28) is about the *wearer's*
arm: a ball-and-socket shoulder (three orthonormal rotation axes through the
shoulder centre S) and an elbow hinge normal to the plane S of shoulder S,
elbow E and wrist W. For that arm Lemma 1 (Eq. 25, appendix Eqs 40-47) says
that the longest axis u1 of the wrist's manipulability ellipsoid lies in
plane S, with

    sigma1^2 = lambda1 = (Lws^2 + Lwe^2) (1 + sqrt(1 - c2)) / 2,
    c2 = 4 Lwe^2 Lws^2 sin(varphi)^2 / (Lws^2 + Lwe^2)^2,

where Lws = |W - S|, Lwe = |W - E| and varphi is the angle of the triangle at
the wrist, between W - S and W - E (Eq. 42: J4 = omega4 x (W - E) makes the
angle varphi with the x axis W - S). The third radius, normal to plane S, is
Lws.

:func:`build_human_arm` builds that arm as a Pinocchio model. The shoulder is
one ``JointModelSpherical`` (configuration a unit quaternion, velocity the
angular velocity in the joint frame), not three revolute joints in series:
the velocity basis of a spherical joint is orthonormal in every configuration,
which is exactly Lemma 1's assumption (omega1 = x, omega2 = y, omega3 = z of
Eq. 42), so ||v||^2 = ||omega||^2 and the ellipsoid is the same whatever the
shoulder rotation. Three revolutes (Euler angles) have orthonormal axes only
where the middle angle is zero and a gimbal lock inside the workspace; their
ellipsoid depends on the Euler parametrisation, not on the arm. The elbow is a
revolute joint normal to the upper arm and the forearm, so it is normal to
plane S in every configuration.

The UL-EXO7's shoulder axes are tilted: axis 1 is not orthogonal to axis 3
(|omega1 . omega3| = 0.62 at q = 0 and varying with q2), so its ellipsoid
differs from the wearer's: J J^T of the exoskeleton minus that of the human arm
at the same S, E, W is [r]x (G - I) [r]x^T with r = W - S and G = sum of
omega_i omega_i^T over the three shoulder axes (see :func:`compare_ellipsoids`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.exceptions import FrameNotFound, InvalidInputError, JointNotFound

FloatArray = npt.NDArray[np.float64]

#: Joint names of the human-arm model (:func:`build_human_arm`).
HUMAN_SHOULDER_JOINT = "shoulder"
HUMAN_ELBOW_JOINT = "elbow"
#: Elbow hinge axis of the human-arm model in its own frames (zero pose: arm hanging along -z
#: of the world, forearm flexing forward to +x, world x forward, y left, z up).
HUMAN_ELBOW_AXIS = (0.0, -1.0, 0.0)
_EPS = 1e-12


def _readonly(a: npt.ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


# --- the human-arm model ----------------------------------------------------


@dataclass(frozen=True, eq=False)
class HumanArm:
    """Pinocchio model of the wearer's arm: spherical shoulder, revolute elbow (Lemma 1's arm).

    The model's world frame has its origin at the shoulder centre S, x forward, y left,
    z up. In the zero configuration (identity quaternion, elbow 0) the arm hangs straight
    down: elbow centre at (0, 0, -U), wrist centre at (0, 0, -U - L). The same model serves
    the right and the left arm (the elbow hinge is a pseudo-vector along y, unchanged by the
    mirror about the sagittal plane; swivel signs are handled by the swivel code).

    Attributes:
        model: The ``pin.Model``: joint 1 ``shoulder`` (JointModelSpherical, nq 4 = quaternion
            x, y, z, w; nv 3 = angular velocity in the joint frame), joint 2 ``elbow``
            (revolute about :data:`HUMAN_ELBOW_AXIS`, flexion >= 0 brings the forearm
            forward); frames ``shoulder_center``, ``elbow_center``, ``wrist_center``.
        upper_arm_length: U = |E - S| [m].
        forearm_length: L = |W - E| [m].
        frame_ids: Frame indices by name.
    """

    model: pin.Model
    upper_arm_length: float
    forearm_length: float
    frame_ids: dict[str, int] = field(repr=False)

    @property
    def nq(self) -> int:
        """Configuration size (5: shoulder quaternion x, y, z, w and the elbow angle)."""
        return 5

    def create_data(self) -> pin.Data:
        """A new ``pin.Data`` work buffer for the model."""
        return self.model.createData()

    def frame_id(self, name: str) -> int:
        """Index of a frame of the model by name.

        Raises:
            FrameNotFound: ``name`` is not a frame of the model.
        """
        if not self.model.existFrame(name):
            raise FrameNotFound(name, [f.name for f in self.model.frames])
        return int(self.model.getFrameId(name))

    def configuration(self, p_elbow: npt.ArrayLike, p_wrist: npt.ArrayLike,
                      p_shoulder: npt.ArrayLike = (0.0, 0.0, 0.0)) -> FloatArray:
        """Configuration putting the arm along measured shoulder, elbow and wrist centres.

        The upper arm points along E - S, the elbow hinge is normal to the plane S of
        the three points, the forearm points along W - E. Positions are reproduced exactly
        (relative to S) when |E - S| = U and |W - E| = L; otherwise the directions are.
        A straight arm (E on the line S-W) takes the hinge normal to E - S and the world
        axis least aligned with it.

        Args:
            p_elbow: Elbow centre E [m], world frame, shape (3,) or (N, 3).
            p_wrist: Wrist centre W [m], shape (3,) or (N, 3).
            p_shoulder: Shoulder centre S [m], shape (3,) or (N, 3).

        Returns:
            q, shape (5,) or (N, 5): unit quaternion (x, y, z, w) of the shoulder, elbow
            flexion in [0, pi] [rad].

        Raises:
            InvalidInputError: Wrong shapes, non-finite values, or E = S or W = E.
        """
        S, bs = _validate.vectors(p_shoulder, "p_shoulder", 3)
        E, be = _validate.vectors(p_elbow, "p_elbow", 3)
        W, bw = _validate.vectors(p_wrist, "p_wrist", 3)
        S, E, W = np.broadcast_arrays(S, E, W)
        e1 = E - S
        f = W - E
        ne, nf = np.linalg.norm(e1, axis=1), np.linalg.norm(f, axis=1)
        for arr, name in ((ne, "|p_elbow - p_shoulder|"), (nf, "|p_wrist - p_elbow|")):
            if np.any(arr < _EPS):
                i = int(np.argmax(arr < _EPS))
                raise InvalidInputError(f"{name} must be > 0 m (a segment of the arm); frame {i} "
                                        f"has {arr[i]:.3g} m", name=name, value=arr[i])
        e1 = e1 / ne[:, None]
        f = f / nf[:, None]
        cos_t = np.clip(np.einsum("ij,ij->i", e1, f), -1.0, 1.0)
        theta = np.arccos(cos_t)
        x = f - cos_t[:, None] * e1  # forearm component normal to the upper arm: local +x
        nx = np.linalg.norm(x, axis=1)
        straight = nx < 1e-9
        if np.any(straight):
            ex = e1[straight]
            ref = np.zeros_like(ex)
            ref[np.arange(ex.shape[0]), np.argmin(np.abs(ex), axis=1)] = 1.0
            xs = ref - np.einsum("ij,ij->i", ref, ex)[:, None] * ex
            x[straight] = xs
            nx[straight] = np.linalg.norm(xs, axis=1)
        x = x / nx[:, None]
        z = -e1
        y = np.cross(z, x)
        R = np.stack([x, y, z], axis=2)  # columns: local axes in the world
        quat = rotation_to_quaternion(R)
        q = np.concatenate([quat, theta[:, None]], axis=1)
        return q if (bs or be or bw) else q[0]


def rotation_to_quaternion(R: npt.ArrayLike) -> FloatArray:
    """Unit quaternions (x, y, z, w) of rotation matrices, batched (Pinocchio's order).

    Args:
        R: Rotation matrices, shape (N, 3, 3) (orthonormal, det +1; not checked).

    Returns:
        Quaternions with w >= 0, shape (N, 4).
    """
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    # Squared magnitudes of the four components, then the largest one sets the others.
    q2 = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22, 1 + tr], axis=1)
    k = np.argmax(q2, axis=1)
    out = np.empty((R.shape[0], 4))
    d21, d02, d10 = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    s01, s02, s12 = R[:, 0, 1] + R[:, 1, 0], R[:, 0, 2] + R[:, 2, 0], R[:, 1, 2] + R[:, 2, 1]
    for idx, cols in ((0, (None, s01, s02, d21)), (1, (s01, None, s12, d02)),
                      (2, (s02, s12, None, d10)), (3, (d21, d02, d10, None))):
        sel = k == idx
        if not np.any(sel):
            continue
        big = 0.5 * np.sqrt(q2[sel, idx])
        for j in range(4):
            out[sel, j] = big if j == idx else cols[j][sel] / (4.0 * big)
    out *= np.where(out[:, 3:4] < 0.0, -1.0, 1.0)
    return out


def _segment_inertia(mass: float, length: float, direction_z: float) -> pin.Inertia:
    """A thin rod of ``mass`` [kg] and ``length`` [m] along local z, centre at z = +-length / 2."""
    c = np.array([0.0, 0.0, direction_z * 0.5 * length])
    i = mass * length * length / 12.0
    return pin.Inertia(mass, c, np.diag([i, i, 1e-6 * i + 1e-9]))


def build_human_arm(upper_arm_length: float, forearm_length: float, *,
                    upper_arm_mass: float = 1.8, forearm_mass: float = 1.73) -> HumanArm:
    """The wearer's arm for the paper's criterion: spherical shoulder and revolute elbow.

    This is the one place where the human-arm model is built; the reference swivel
    (:func:`exo_ctrl.estimation.reference.reference_swivel_numeric`), the estimator and the
    viewer take the :class:`HumanArm` it returns.

    Args:
        upper_arm_length: U, shoulder centre to elbow centre [m], > 0.
        forearm_length: L, elbow centre to wrist centre [m], > 0.
        upper_arm_mass: Segment mass [kg] (default 1.8 kg, Gepetto human model); a thin rod.
        forearm_mass: Forearm plus hand [kg] (default 1.28 + 0.45 kg, same source).

    Returns:
        The :class:`HumanArm` (world origin at the shoulder centre, x forward, y left, z up).

    Raises:
        InvalidInputError: A length or mass is not finite and positive.
    """
    U = _validate.positive_length(upper_arm_length, "upper_arm_length")
    L = _validate.positive_length(forearm_length, "forearm_length")
    m_u = _validate.positive_length(upper_arm_mass, "upper_arm_mass")
    m_f = _validate.positive_length(forearm_mass, "forearm_mass")
    model = pin.Model()
    model.name = "human_arm"
    j1 = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), HUMAN_SHOULDER_JOINT)
    model.appendBodyToJoint(j1, _segment_inertia(m_u, U, -1.0), pin.SE3.Identity())
    elbow = pin.JointModelRevoluteUnaligned(np.array(HUMAN_ELBOW_AXIS))
    j2 = model.addJoint(j1, elbow, pin.SE3(np.eye(3), np.array([0.0, 0.0, -U])),
                        HUMAN_ELBOW_JOINT)
    model.appendBodyToJoint(j2, _segment_inertia(m_f, L, -1.0), pin.SE3.Identity())
    model.lowerPositionLimit = np.array([-1.0, -1.0, -1.0, -1.0, 0.0])
    model.upperPositionLimit = np.array([1.0, 1.0, 1.0, 1.0, math.radians(150.0)])
    ids = {}
    for name, parent, p in (("shoulder_center", j1, (0.0, 0.0, 0.0)),
                            ("elbow_center", j2, (0.0, 0.0, 0.0)),
                            ("wrist_center", j2, (0.0, 0.0, -L))):
        ids[name] = int(model.addFrame(pin.Frame(name, parent, pin.SE3(np.eye(3), np.array(p)),
                                                 pin.FrameType.OP_FRAME)))
    return HumanArm(model=model, upper_arm_length=U, forearm_length=L, frame_ids=ids)


# --- ellipsoids -------------------------------------------------------------


@dataclass(frozen=True)
class Ellipsoid:
    """A translational manipulability ellipsoid {J qdot : ||qdot|| <= 1} (Section 3.1.1).

    Attributes:
        center: Position of the frame (the ellipsoid's centre) [m], world, (3,) or (N, 3).
        axes: Unit principal axes as rows, world frame: ``axes[..., i, :]`` has radius
            ``radii[..., i]``; shape (3, 3) or (N, 3, 3); right-handed; each row's
            largest-magnitude component is made positive (an axis has no sign).
        radii: Singular values sigma1 >= sigma2 >= sigma3 >= 0 [m/rad], (3,) or (N, 3).
    """

    center: FloatArray
    axes: FloatArray
    radii: FloatArray

    def __post_init__(self) -> None:
        for name in ("center", "axes", "radii"):
            arr = getattr(self, name)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)

    @property
    def major_axis(self) -> FloatArray:
        """u1, the unit axis of largest radius, (3,) or (N, 3)."""
        return self.axes[..., 0, :]

    @property
    def sigma1(self) -> FloatArray:
        """The largest radius sigma1 [m/rad], () or (N,)."""
        return self.radii[..., 0]


def _canonical_axes(axes: FloatArray) -> FloatArray:
    """Flip rows (N, 3, 3) so each row's largest-magnitude entry is positive; keep det +1."""
    idx = np.argmax(np.abs(axes), axis=2)
    sign = np.sign(np.take_along_axis(axes, idx[..., None], axis=2))
    sign[sign == 0.0] = 1.0
    axes = axes * sign
    det = np.linalg.det(axes)
    axes[:, 2, :] *= np.where(det < 0.0, -1.0, 1.0)[:, None]
    return axes


def ellipsoid_from_jacobians(J: npt.ArrayLike, center: npt.ArrayLike) -> Ellipsoid:
    """The ellipsoid of translational Jacobians by SVD, J = U diag(sigma) V^T.

    Args:
        J: Linear Jacobians, world-aligned [m/rad], shape (3, k) or (N, 3, k).
        center: The frame positions [m], shape (3,) or (N, 3).

    Returns:
        The :class:`Ellipsoid` (radii padded with zeros when k < 3).

    Raises:
        InvalidInputError: Wrong shapes or non-finite values.
    """
    Ja = _validate.as_float_array(J, "J")
    batched = Ja.ndim == 3
    if Ja.ndim == 2:
        Ja = Ja[None]
    if Ja.ndim != 3 or Ja.shape[1] != 3 or Ja.shape[2] < 1:
        raise InvalidInputError(f"J must have shape (3, k) or (N, 3, k), got {Ja.shape}",
                                name="J", value=J)
    _validate.check_finite(Ja, "J")
    C, _ = _validate.vectors(center, "center", 3)
    C = np.broadcast_to(C, (Ja.shape[0], 3)).copy()
    Uo, s, _ = np.linalg.svd(Ja, full_matrices=True)
    radii = np.zeros((Ja.shape[0], 3))
    radii[:, : s.shape[1]] = s
    axes = _canonical_axes(np.swapaxes(Uo, 1, 2).copy())
    if batched:
        return Ellipsoid(C, axes, radii)
    return Ellipsoid(C[0], axes[0], radii[0])


def _velocity_columns(model: pin.Model, joints: Sequence[str] | None) -> list[int]:
    if joints is None:
        return list(range(model.nv))
    names = list(model.names)[1:]
    cols: list[int] = []
    for name in joints:
        if not model.existJointName(name):
            raise JointNotFound(name, names)
        jid = model.getJointId(name)
        start, nv = model.idx_vs[jid], model.nvs[jid]
        cols.extend(range(start, start + nv))
    if not cols:
        raise InvalidInputError("joints must name at least one joint with a velocity",
                                name="joints", value=joints)
    return cols


def _check_quaternions(model: pin.Model, qs: FloatArray) -> None:
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.nq == jm.nv:
            continue
        block = qs[:, jm.idx_q: jm.idx_q + jm.nq]
        if jm.nq == 4:
            err = np.abs(np.linalg.norm(block, axis=1) - 1.0)
            if np.any(err > 1e-6):
                i = int(np.argmax(err > 1e-6))
                raise InvalidInputError(
                    f"q[{i}] quaternion of joint {model.names[jid]!r} (entries "
                    f"{jm.idx_q}..{jm.idx_q + 3}) must have unit norm, got "
                    f"{np.linalg.norm(block[i]):.9g}", name="q", value=qs[i])


def frame_jacobians(robot: Any, q: npt.ArrayLike, *, frame: str = "wrist_center",
                    joints: Sequence[str] | None = None,
                    data: pin.Data | None = None) -> tuple[FloatArray, FloatArray, bool]:
    """Linear part of the Pinocchio frame Jacobian, LOCAL_WORLD_ALIGNED, for chosen joints.

    Args:
        robot: An :class:`~exo_ctrl.arm.Arm` or a :class:`HumanArm` (anything with ``model``
            and ``frame_id``).
        q: Configurations, shape (nq,) or (N, nq).
        frame: Frame name.
        joints: Joint names whose velocity columns are kept (None: all).
        data: Pinocchio work buffer; None creates one.

    Returns:
        (J, p, batched): J (N, 3, k) [m/rad], frame positions p (N, 3) [m], and whether ``q``
        was batched.

    Raises:
        InvalidInputError: ``q`` has the wrong shape, is not finite, or has a non-unit
            quaternion.
        FrameNotFound: ``frame`` is not in the model.
        JointNotFound: A name in ``joints`` is not in the model.
    """
    model = robot.model
    qs, batched = _validate.joint_vectors(q, model.nq)
    _check_quaternions(model, qs)
    fid = robot.frame_id(frame)
    cols = _velocity_columns(model, joints)
    data = model.createData() if data is None else data
    n = qs.shape[0]
    J = np.empty((n, 3, len(cols)))
    p = np.empty((n, 3))
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    all_cols = len(cols) == model.nv
    for k in range(n):
        Jk = pin.computeFrameJacobian(model, data, qs[k], fid, lwa)
        J[k] = Jk[:3] if all_cols else Jk[:3, cols]
        p[k] = data.oMf[fid].translation
    return J, p, batched


def manipulability_ellipsoid(robot: Any, q: npt.ArrayLike, *, frame: str = "wrist_center",
                             joints: Sequence[str] | None = None,
                             data: pin.Data | None = None) -> Ellipsoid:
    """Translational manipulability ellipsoid of a frame, from the SVD of its Jacobian.

    The ellipsoid {v = J qdot : ||qdot|| <= 1} of Section 3.1.1, J the linear part of the
    Pinocchio frame Jacobian in LOCAL_WORLD_ALIGNED (world axes, at the frame's origin),
    restricted to the velocity columns of ``joints``.

    Args:
        robot: An :class:`~exo_ctrl.arm.Arm` (q shape (7,)/(N, 7)) or a :class:`HumanArm`
            (q shape (5,)/(N, 5)).
        q: Configurations, shape (nq,) or (N, nq) (Pinocchio's, quaternions unit).
        frame: Frame whose linear velocity is mapped (default the wrist centre).
        joints: Joint names taken into account (None: all joints of the model; for the
            wrist centre of the UL-EXO7 the wrist joints have zero columns anyway).
        data: Pinocchio work buffer; None creates one.

    Returns:
        The :class:`Ellipsoid`, batched like ``q``.

    Raises:
        InvalidInputError: Bad ``q``.
        FrameNotFound: Unknown ``frame``.
        JointNotFound: Unknown name in ``joints``.
    """
    J, p, batched = frame_jacobians(robot, q, frame=frame, joints=joints, data=data)
    ell = ellipsoid_from_jacobians(J, p)
    if batched:
        return ell
    return Ellipsoid(ell.center[0], ell.axes[0], ell.radii[0])


# --- Lemma 1 ----------------------------------------------------------------


def lemma1_sigma1(wrist_shoulder_distance: npt.ArrayLike, wrist_elbow_distance: npt.ArrayLike,
                  wrist_angle: npt.ArrayLike) -> FloatArray:
    """sigma1 of Lemma 1 (Eqs 25 / 40 / 45): the longest radius of the human wrist ellipsoid.

    sigma1 = sqrt((Lws^2 + Lwe^2) (1 + sqrt(1 - c2)) / 2),
    c2 = 4 Lwe^2 Lws^2 sin(varphi)^2 / (Lws^2 + Lwe^2)^2.

    Note Lws Lwe sin(varphi) = U L sin(elbow interior angle) (twice the triangle's area),
    so the same value follows from the elbow flexion.

    Args:
        wrist_shoulder_distance: Lws = |W - S| [m], scalar or (N,).
        wrist_elbow_distance: Lwe = |W - E| [m] (the forearm L), scalar or (N,).
        wrist_angle: varphi, the triangle's angle at the wrist between W - S and W - E
            [rad], scalar or (N,).

    Returns:
        sigma1 [m/rad], shape of the broadcast inputs.

    Raises:
        InvalidInputError: Non-finite values or negative distances.
    """
    a = _validate.as_float_array(wrist_shoulder_distance, "wrist_shoulder_distance")
    b = _validate.as_float_array(wrist_elbow_distance, "wrist_elbow_distance")
    t = _validate.as_float_array(wrist_angle, "wrist_angle")
    for arr, name in ((a, "wrist_shoulder_distance"), (b, "wrist_elbow_distance"),
                      (t, "wrist_angle")):
        _validate.check_finite(arr, name)
    if np.any(a < 0.0) or np.any(b < 0.0):
        raise InvalidInputError("distances must be >= 0 m", name="distance", value=(a, b))
    # in units of the longer distance m, so that no square under- or overflows
    m = np.maximum(a, b)
    safe = np.where(m > 0.0, m, 1.0)
    an, bn = a / safe, b / safe
    T = an * an + bn * bn  # in [1, 2] where m > 0
    c2 = np.where(m > 0.0, 4.0 * an * an * bn * bn * np.sin(t) ** 2 / np.where(m > 0.0, T, 1.0)
                  ** 2, 0.0)
    return m * np.sqrt(T * (1.0 + np.sqrt(np.clip(1.0 - c2, 0.0, 1.0))) / 2.0)


class Lemma1Axes(NamedTuple):
    """Closed-form human wrist ellipsoid in the plane S basis (Lemma 1, Eqs 42-47)."""

    ellipsoid: Ellipsoid  #: sorted radii and axes, as from the SVD
    u1: FloatArray  #: in-plane major axis (N, 3) or (3,): a n + b w, with b >= 0
    n_coef: FloatArray  #: a = u1 . n, (N,) or ()
    w_coef: FloatArray  #: b = u1 . w >= 0, (N,) or ()


def lemma1_ellipsoid(p_shoulder: npt.ArrayLike, p_elbow: npt.ArrayLike,
                     p_wrist: npt.ArrayLike) -> Lemma1Axes:
    """The human wrist ellipsoid in closed form (Lemma 1 generalised to all three axes).

    In the orthonormal basis n = (W - S)/|W - S|, w = unit component of E - S normal to n
    (towards the elbow), z = n x w, the human arm's J J^T is
    [[Lwe^2 s^2, Lwe^2 s c, 0], [Lwe^2 s c, Lws^2 + Lwe^2 c^2, 0], [0, 0, Lws^2]] with
    c, s the cosine and sine of the wrist angle varphi. Its top eigenvalue is Lemma 1's
    lambda1 (in plane S, Eq. 47) and the third is Lws^2 (Eq. 43). Pure numpy, batched.

    Args:
        p_shoulder: S [m], (3,) or (N, 3).
        p_elbow: E [m], (3,) or (N, 3).
        p_wrist: W [m], (3,) or (N, 3).

    Returns:
        :class:`Lemma1Axes`. A straight or folded arm (E on the line S-W) takes w normal to
        n along the world axis least aligned with n.

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, W = S or W = E.
    """
    S, bs = _validate.vectors(p_shoulder, "p_shoulder", 3)
    E, be = _validate.vectors(p_elbow, "p_elbow", 3)
    W, bw = _validate.vectors(p_wrist, "p_wrist", 3)
    S, E, W = np.broadcast_arrays(S, E, W)
    d = W - S
    g = W - E
    Lws, Lwe = np.linalg.norm(d, axis=1), np.linalg.norm(g, axis=1)
    if np.any(Lws < _EPS) or np.any(Lwe < _EPS):
        raise InvalidInputError("the wrist must differ from the shoulder and from the elbow",
                                name="p_wrist", value=W)
    n = d / Lws[:, None]
    w = (E - S) - np.einsum("ij,ij->i", E - S, n)[:, None] * n
    nw = np.linalg.norm(w, axis=1)
    straight = nw < 1e-12
    if np.any(straight):
        ns = n[straight]
        ref = np.zeros_like(ns)
        ref[np.arange(ns.shape[0]), np.argmin(np.abs(ns), axis=1)] = 1.0
        ws = ref - np.einsum("ij,ij->i", ref, ns)[:, None] * ns
        w[straight] = ws
        nw[straight] = np.linalg.norm(ws, axis=1)
    w = w / nw[:, None]
    z = np.cross(n, w)
    c = np.einsum("ij,ij->i", d, g) / (Lws * Lwe)
    s = np.linalg.norm(np.cross(d, g), axis=1) / (Lws * Lwe)
    # (W - E) = Lwe (c n - s w); J4 = omega4 x (W - E) is in-plane, along s n + c w.
    p = Lwe**2 * s * s
    r = Lwe**2 * s * c
    t = Lws**2 + Lwe**2 * c * c
    half_tr, disc = 0.5 * (p + t), np.sqrt(0.25 * (p - t) ** 2 + r * r)
    lam1, lam2 = half_tr + disc, half_tr - disc
    # eigenvector of [[p, r], [r, t]] for lam1, the better-conditioned of two forms
    va = np.where(p >= t, lam1 - t, r)
    vb = np.where(p >= t, r, lam1 - p)
    zero = (np.abs(va) + np.abs(vb)) < 1e-300
    va = np.where(zero, 0.0, va)
    vb = np.where(zero, 1.0, vb)
    nv = np.hypot(va, vb)
    a_coef, b_coef = va / nv, vb / nv
    flip = b_coef < 0.0
    a_coef = np.where(flip, -a_coef, a_coef)
    b_coef = np.where(flip, -b_coef, b_coef)
    u1 = a_coef[:, None] * n + b_coef[:, None] * w
    u2 = -b_coef[:, None] * n + a_coef[:, None] * w
    lam3 = Lws**2
    lams = np.stack([lam1, lam2, lam3], axis=1)
    vecs = np.stack([u1, u2, z], axis=1)
    order = np.argsort(-lams, axis=1, kind="stable")
    lams = np.take_along_axis(lams, order, axis=1)
    vecs = np.take_along_axis(vecs, order[:, :, None], axis=1)
    radii = np.sqrt(np.maximum(lams, 0.0))
    ell = Ellipsoid(W.copy(), _canonical_axes(vecs), radii)
    if bs or be or bw:
        return Lemma1Axes(ell, u1, a_coef, b_coef)
    return Lemma1Axes(Ellipsoid(ell.center[0], ell.axes[0], ell.radii[0]), u1[0], a_coef[0],
                      b_coef[0])


# --- exoskeleton versus human -----------------------------------------------


class EllipsoidComparison(NamedTuple):
    """How far one ellipsoid is from another, per configuration (arrays of shape (N,))."""

    major_axis_angle: FloatArray  #: angle between the major axes [rad], in [0, pi/2]
    sigma1_ratio: FloatArray  #: sigma1 of the first / sigma1 of the second
    out_of_plane_angle: FloatArray  #: angle of the first's major axis out of plane S [rad]


def compare_ellipsoids(first: Ellipsoid, second: Ellipsoid, p_shoulder: npt.ArrayLike,
                       p_elbow: npt.ArrayLike) -> EllipsoidComparison:
    """Compare two batched wrist ellipsoids (e.g. the exoskeleton's to the wearer's).

    Args:
        first: Ellipsoids (N configurations), e.g. of the UL-EXO7 at q.
        second: Ellipsoids at the same wrist positions, e.g. of the :class:`HumanArm`.
        p_shoulder: Shoulder centres [m], (3,) or (N, 3) (defines plane S with the elbow
            and the ellipsoid centre).
        p_elbow: Elbow centres [m], (3,) or (N, 3).

    Returns:
        :class:`EllipsoidComparison`.

    Raises:
        InvalidInputError: Shapes that do not match.
    """
    a1 = np.atleast_2d(first.major_axis)
    a2 = np.atleast_2d(second.major_axis)
    if a1.shape != a2.shape:
        raise InvalidInputError(f"the ellipsoids must have the same batch, got {a1.shape} and "
                                f"{a2.shape}", name="second", value=a2.shape)
    S, _ = _validate.vectors(p_shoulder, "p_shoulder", 3)
    E, _ = _validate.vectors(p_elbow, "p_elbow", 3)
    W = np.atleast_2d(first.center)
    S, E = np.broadcast_to(S, W.shape), np.broadcast_to(E, W.shape)
    cos = np.clip(np.abs(np.einsum("ij,ij->i", a1, a2)), 0.0, 1.0)
    r1, r2 = np.atleast_2d(first.radii), np.atleast_2d(second.radii)
    normal = np.cross(E - S, W - S)
    nn = np.linalg.norm(normal, axis=1)
    normal = normal / np.where(nn > 0, nn, 1.0)[:, None]
    out = np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", a1, normal)), 0.0, 1.0))
    if np.any(r2[:, 0] <= 0.0):
        raise InvalidInputError("the second ellipsoids must have sigma1 > 0", name="second",
                                value=r2[:, 0])
    return EllipsoidComparison(np.arccos(cos), r1[:, 0] / r2[:, 0], out)
