"""Arm: a Pinocchio model of a 7-DOF S-R-S arm plus the geometry read from its URDF.

An S-R-S arm has three shoulder axes meeting in the shoulder centre S, one
elbow axis, and three wrist axes meeting in the wrist centre W. Everything the
swivel-angle code needs (zero-pose axes and points, S, elbow centre E, W, the
segment lengths U = |E - S| and L = |W - E|, limits, the tool placement) is
derived here from the URDF, so any such arm works, not only the UL-EXO7. The
elbow centre is the point of the elbow axis nearest to S; it is fixed in both
segments, so the triangle S-E-W keeps its sides U and L in every configuration.
"""

from __future__ import annotations

import math
import threading
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl._files import regular_file_size
from exo_ctrl.exceptions import (
    FrameNotFound,
    JointLimitError,
    JointNotFound,
    ModelError,
    NotSRSError,
    URDFError,
)

FloatArray = npt.NDArray[np.float64]

URDF_DIR = Path(__file__).resolve().parent / "urdf"

#: The UL-EXO7 joints in the paper's order (Section 2.1).
UL_EXO7_JOINTS: tuple[str, ...] = (
    "shoulder_abduction",
    "shoulder_flexion",
    "shoulder_rotation",
    "elbow_flexion",
    "wrist_pronation",
    "wrist_flexion",
    "wrist_deviation",
)
UL_EXO7_TOOL_FRAME = "hand"

SIDES = ("right", "left")
CENTER_FRAMES = ("shoulder_center", "elbow_center", "wrist_center")


def embedded_urdf_path(side: str = "right") -> Path:
    """Path of the embedded UL-EXO7 URDF for ``side`` ("right" or "left")."""
    if not isinstance(side, str) or side not in SIDES:
        raise ModelError(f"side must be one of {SIDES}, got {side!r}")
    return URDF_DIR / f"ul_exo7_{side}.urdf"


def _readonly(a: npt.ArrayLike) -> FloatArray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Arm:
    """A 7-DOF S-R-S arm: the Pinocchio model and its derived swivel geometry.

    Immutable once built (arrays are read-only). Create one ``pin.Data`` per
    caller with :meth:`create_data`; functions that take ``data=None`` use a
    per-thread buffer owned by the arm.

    Attributes:
        model: The reduced 7-DOF ``pin.Model`` (other URDF joints locked at neutral),
            with frames ``shoulder_center``, ``elbow_center``, ``wrist_center`` and the tool.
        visual_model: Visual ``pin.GeometryModel`` of the reduced model, or None if the
            URDF's meshes could not be loaded.
        urdf_path: The URDF the arm was built from.
        side: "right" or "left".
        joint_names: The seven joint names, base to tip (the order of q).
        lower, upper: Joint position limits [rad], shape (7,).
        velocity_limit: [rad/s], shape (7,).  effort_limit: [N m], shape (7,).
        damping: Viscous friction [N m s/rad], shape (7,).  friction: Coulomb friction
            [N m], shape (7,) (both from the URDF ``<dynamics>``).
        tool_frame: Name of the tool frame; ``tool_frame_id`` its index in ``model``.
        T_flange_tool: Pose of the tool in the frame of joint 7 (4x4).
        M_flange_tool: The same as a ``pin.SE3`` (do not modify it).
        axes: Joint axes in the world frame at q = 0, unit, shape (7, 3).
        points: Joint origins in the world frame at q = 0 (a point on each axis) [m], (7, 3).
        p_world_shoulder: Shoulder centre S [m], fixed in the world, shape (3,).
        p_world_elbow0, p_world_wrist0: Elbow and wrist centres at q = 0 [m], (3,).
        T_world_tool0: Tool pose at q = 0 (4x4).
        p_j3_elbow: Elbow centre in the frame of joint 3 [m], (3,).
        p_j4_wrist: Wrist centre in the frame of joint 4 [m], (3,).
        upper_arm_length: U = |E - S| [m].  forearm_length: L = |W - E| [m].
        elbow_axis_offset: Signed offset of W from E along the elbow axis [m] (0 when the
            elbow axis is normal to the forearm, as on the UL-EXO7).
        reach: (min, max) shoulder-wrist distance the elbow can produce [m].
        down: The swivel reference vector a of Eq. 2 in the world frame, unit, (3,).
        srs_miss: Largest distance [m] of a shoulder or wrist axis from its common point.
        carrying_angle: The forearm's tilt out of the plane normal to the elbow axis [rad]
            added by ``load_arm(carrying_angle=...)`` (0: as in the URDF).
        R_carrying: The rotation of the forearm and hand about the elbow centre, world, at
            q = 0, that made it (identity without one), (3, 3): the zero-pose tool of the
            URDF's arm is ``R_carrying.T @ T_world_tool0[:3, :3]``.
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    urdf_path: str
    side: str
    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity_limit: FloatArray
    effort_limit: FloatArray
    damping: FloatArray
    friction: FloatArray
    tool_frame: str
    tool_frame_id: int
    T_flange_tool: FloatArray
    M_flange_tool: pin.SE3
    axes: FloatArray
    points: FloatArray
    p_world_shoulder: FloatArray
    p_world_elbow0: FloatArray
    p_world_wrist0: FloatArray
    T_world_tool0: FloatArray
    p_j3_elbow: FloatArray
    p_j4_wrist: FloatArray
    upper_arm_length: float
    forearm_length: float
    elbow_axis_offset: float
    reach: tuple[float, float]
    down: FloatArray
    srs_miss: float
    frame_ids: dict[str, int] = field(repr=False)
    carrying_angle: float = 0.0
    R_carrying: FloatArray = field(default_factory=lambda: _readonly(np.eye(3)), repr=False)
    _local: threading.local = field(default_factory=threading.local, repr=False, compare=False)

    @property
    def nq(self) -> int:
        """Number of joints (7)."""
        return 7

    def create_data(self) -> pin.Data:
        """A new ``pin.Data`` work buffer for this arm's model."""
        return self.model.createData()

    def default_data(self) -> pin.Data:
        """The per-thread ``pin.Data`` buffer used when a function is given ``data=None``."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def frame_id(self, name: str) -> int:
        """Index of a frame of ``model`` by name.

        Raises:
            FrameNotFound: ``name`` is not a frame of the model (the message lists them).
        """
        if not self.model.existFrame(name):
            raise FrameNotFound(name, [f.name for f in self.model.frames])
        return int(self.model.getFrameId(name))

    def within_limits(self, q: npt.ArrayLike, tol: float = 0.0) -> npt.NDArray[np.bool_]:
        """Whether each configuration is inside the position limits (shape () or (N,))."""
        qa = np.asarray(q, dtype=np.float64)
        return np.all((qa >= self.lower - tol) & (qa <= self.upper + tol), axis=-1)

    def check_limits(self, q: npt.ArrayLike, tol: float = 0.0) -> None:
        """Raise if a configuration is outside the position limits.

        Args:
            q: Joint positions [rad], shape (7,) or (N, 7).
            tol: Allowed excess [rad].

        Raises:
            JointLimitError: The first joint (of the first offending row) outside its
                limits, with its value and limits.
            InvalidInputError: ``q`` has the wrong shape or is not finite.
        """
        qs, _ = _validate.joint_vectors(q, 7)
        bad = (qs < self.lower - tol) | (qs > self.upper + tol)
        if np.any(bad):
            row, j = (int(i) for i in np.argwhere(bad)[0])
            raise JointLimitError(self.joint_names[j], qs[row, j], self.lower[j], self.upper[j])

    def random_configurations(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` configurations drawn uniformly inside the joint limits, shape (n, 7)."""
        return rng.uniform(self.lower, self.upper, size=(n, 7))

    def neutral(self) -> FloatArray:
        """The mid-range configuration, shape (7,)."""
        return 0.5 * (self.lower + self.upper)


# --- loading ----------------------------------------------------------------


#: Largest URDF file read [bytes].
URDF_MAX_BYTES = 64 << 20
#: Relative tolerance of the inertia checks (positive definite, triangle inequality).
INERTIA_TOLERANCE = 1e-9


def _urdf_number(elem: ET.Element, attr: str, where: str, path: Path, *,
                 positive: bool = False, nonnegative: bool = False) -> float | None:
    """A numeric attribute of a URDF element (None if absent), finite and signed as asked."""
    raw = elem.get(attr)
    if raw is None:
        return None
    try:
        x = float(raw)
    except ValueError:
        x = math.nan
    ok = math.isfinite(x) and (not positive or x > 0.0) and (not nonnegative or x >= 0.0)
    if not ok:
        want = "a finite number > 0" if positive else \
            "a finite number >= 0" if nonnegative else "a finite number"
        raise URDFError(f"URDF {path}: {where} {attr}={raw!r}; expected {want}", path=str(path))
    return x


def _check_urdf_physics(root: ET.Element, path: Path) -> None:
    """Masses, inertias and joint limits of a URDF, from the raw XML.

    urdfdom drops an inertial it cannot parse without a word (a mass "nan" makes a 3 kg
    link massless) and accepts negative masses, so the values are read here: a mass is
    finite and > 0 (0 only with a zero inertia: a massless placeholder link), an
    inertia finite, symmetric positive definite and with principal moments obeying the
    triangle inequality; joint effort and velocity limits finite and > 0, position
    limits finite, damping and friction finite and >= 0.

    Raises:
        URDFError: The first offending value, naming the link or joint.
    """
    for link in root.iter("link"):
        name = link.get("name", "?")
        for inertial in link.findall("inertial"):
            where = f"link {name!r}"
            mass_el = inertial.find("mass")
            if mass_el is None or mass_el.get("value") is None:
                raise URDFError(f"URDF {path}: {where} has an <inertial> without <mass value>",
                                path=str(path))
            m = _urdf_number(mass_el, "value", f"{where} mass", path, nonnegative=True)
            inertia = inertial.find("inertia")
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            vals = {k: 0.0 for k in keys}
            if inertia is not None:
                for k in keys:
                    x = _urdf_number(inertia, k, f"{where} inertia", path)
                    vals[k] = 0.0 if x is None else x
            inertia_matrix = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]],
                                       [vals["ixy"], vals["iyy"], vals["iyz"]],
                                       [vals["ixz"], vals["iyz"], vals["izz"]]])
            if m == 0.0:
                if np.any(inertia_matrix != 0.0):
                    raise URDFError(f"URDF {path}: {where} has mass 0 but a non-zero inertia; "
                                    "expected a mass > 0", path=str(path))
                continue
            ev = np.linalg.eigvalsh(inertia_matrix)
            scale = max(float(np.abs(ev).max()), 1e-300)
            tol = INERTIA_TOLERANCE * scale
            if ev[0] <= tol:
                raise URDFError(f"URDF {path}: {where} inertia is not positive definite "
                                f"(principal moments {ev.tolist()} kg m^2)", path=str(path))
            if ev[0] + ev[1] < ev[2] - tol:
                raise URDFError(f"URDF {path}: {where} principal moments {ev.tolist()} kg m^2 "
                                "violate the triangle inequality (I1 + I2 >= I3): no rigid "
                                "body has this inertia", path=str(path))
    for joint in root.iter("joint"):
        name, kind = joint.get("name", "?"), joint.get("type", "")
        where = f"joint {name!r}"
        limit = joint.find("limit")
        if limit is not None and kind in ("revolute", "prismatic", "continuous"):
            for attr in ("effort", "velocity"):
                if kind != "continuous" and limit.get(attr) is None:
                    raise URDFError(f"URDF {path}: {where} <limit> lacks {attr}=; expected a "
                                    "finite number > 0", path=str(path))
                _urdf_number(limit, attr, f"{where} limit", path, positive=True)
            for attr in ("lower", "upper"):
                _urdf_number(limit, attr, f"{where} limit", path)
        dyn = joint.find("dynamics")
        if dyn is not None:
            for attr in ("damping", "friction"):
                _urdf_number(dyn, attr, f"{where} dynamics", path, nonnegative=True)


def _read_urdf(path: Path) -> str:
    regular_file_size(path, URDF_MAX_BYTES, "URDF",
                      lambda msg: URDFError(msg, path=str(path)))
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise URDFError(f"URDF file not found: {path}", path=str(path)) from err
    except (OSError, UnicodeDecodeError) as err:
        raise URDFError(f"cannot read URDF file {path}: {err}", path=str(path)) from err
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise URDFError(f"URDF file {path} is not well-formed XML: {err}", path=str(path)) from err
    if root.tag != "robot":
        raise URDFError(f"URDF file {path} has root element <{root.tag}>, expected <robot>",
                        path=str(path))
    _check_urdf_physics(root, path)
    return text


def _build_full_model(text: str, path: Path) -> tuple[pin.Model, pin.GeometryModel | None]:
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as err:
        raise URDFError(f"Pinocchio cannot parse URDF {path}: {err}", path=str(path)) from err
    visual: pin.GeometryModel | None
    try:
        visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL,
                                             package_dirs=[str(path.parent)])
    except (RuntimeError, ValueError) as err:
        warnings.warn(f"visual geometry of {path} not loaded ({err}); viewers will draw none",
                      stacklevel=3)
        visual = None
    return model, visual


def _chain_joint_ids(model: pin.Model, joints: Sequence[str] | None, path: Path) -> list[int]:
    names = list(model.names)[1:]
    if joints is None:
        movable = [i for i in range(1, model.njoints) if model.joints[i].nv > 0]
        if len(movable) != 7:
            raise ModelError(
                f"{path} has {len(movable)} movable joints; pass joints=[...] naming the seven "
                f"of the arm, base to tip, from: {', '.join(names)}")
        return movable
    joints = list(joints)
    if len(joints) != 7:
        raise ModelError(f"joints must name 7 joints, got {len(joints)}: {joints}")
    ids = []
    for name in joints:
        if not model.existJointName(name):
            raise JointNotFound(name, names)
        ids.append(int(model.getJointId(name)))
    if len(set(ids)) != 7:
        raise ModelError(f"joints must be 7 distinct joints, got {joints}")
    return ids


def _check_serial(model: pin.Model, ids: list[int]) -> list[int]:
    """Order the joints base to tip and check that each is an ancestor of the next."""
    depth = {}
    for i in ids:
        d, j = 0, i
        while j != 0:
            j = model.parents[j]
            d += 1
        depth[i] = d
    ordered = sorted(ids, key=lambda i: depth[i])
    for a, b in zip(ordered, ordered[1:], strict=False):
        j = b
        while j != 0 and j != a:
            j = model.parents[j]
        if j != a:
            raise ModelError(
                f"joints {model.names[a]!r} and {model.names[b]!r} are not on one serial chain")
    for i in ordered:
        jm = model.joints[i]
        if jm.nq != 1 or jm.nv != 1 or "Prismatic" in jm.shortname() or jm.shortname().endswith(
                ("PX", "PY", "PZ")):
            raise ModelError(
                f"joint {model.names[i]!r} is {jm.shortname()}; an S-R-S arm needs seven "
                "revolute joints with limits (continuous and prismatic joints are not supported)")
    return ordered


def _common_point(points: FloatArray, axes: FloatArray) -> tuple[FloatArray, float]:
    """Least-squares common point of three lines, and the largest line distance to it."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for p, w in zip(points, axes, strict=True):
        P = np.eye(3) - np.outer(w, w)
        A += P
        b += P @ p
    if np.linalg.cond(A) > 1e10:
        return points[0].copy(), float("inf")
    x = np.linalg.solve(A, b)
    miss = max(float(np.linalg.norm((np.eye(3) - np.outer(w, w)) @ (x - p)))
               for p, w in zip(points, axes, strict=True))
    return x, miss


def _zero_pose_axes(model: pin.Model, data: pin.Data) -> tuple[FloatArray, FloatArray]:
    q0 = np.zeros(model.nq)
    J = pin.computeJointJacobians(model, data, q0)  # 6 x nv, WORLD
    axes = np.array(J[3:, :].T)
    norms = np.linalg.norm(axes, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        raise ModelError("every arm joint must be a revolute joint with a unit axis")
    points = np.array([data.oMi[i].translation for i in range(1, 8)])
    return axes / norms[:, None], points


def _scale_segment(model: pin.Model, visual: pin.GeometryModel | None, joint: int,
                   p_start: FloatArray, direction: FloatArray, length: float,
                   delta: float) -> None:
    """Lengthen the segment carried by ``joint`` by ``delta`` along ``direction``.

    Points of the segment (child joint origin, centre of mass, frames, visuals) at
    fraction s of the segment from ``p_start`` move by clip(s, 0, 1) * delta, as on
    an adjustable telescopic link; masses and rotational inertias are kept.
    All vectors are in the frame of ``joint``.
    """

    def moved(p: FloatArray) -> FloatArray:
        s = float(np.clip(np.dot(p - p_start, direction) / length, 0.0, 1.0))
        return p + s * delta * direction

    child = joint + 1
    M = model.jointPlacements[child]
    model.jointPlacements[child] = pin.SE3(M.rotation, M.translation + delta * direction)
    inertia = model.inertias[joint]
    model.inertias[joint] = pin.Inertia(inertia.mass, moved(np.array(inertia.lever)),
                                        inertia.inertia)
    for fid in range(model.nframes):
        frame = model.frames[fid]
        if frame.parentJoint == joint:
            X = frame.placement
            frame.placement = pin.SE3(X.rotation, moved(np.array(X.translation)))
            model.frames[fid] = frame
    if visual is not None:
        for gid in range(visual.ngeoms):
            g = visual.geometryObjects[gid]
            if g.parentJoint == joint:
                X = g.placement
                g.placement = pin.SE3(X.rotation, moved(np.array(X.translation)))


def _rotate_segment(model: pin.Model, visual: pin.GeometryModel | None, joint: int,
                    M: pin.SE3) -> None:
    """Move the body of ``joint`` and everything after it rigidly by ``M`` (frame of ``joint``):
    the child joint's placement, the body's inertia, frames and visuals."""
    child = joint + 1
    model.jointPlacements[child] = M * model.jointPlacements[child]
    inertia = model.inertias[joint]
    R = np.array(M.rotation)
    model.inertias[joint] = pin.Inertia(inertia.mass, M.act(np.array(inertia.lever)),
                                        R @ np.array(inertia.inertia) @ R.T)
    for fid in range(model.nframes):
        frame = model.frames[fid]
        if frame.parentJoint == joint:
            frame.placement = M * frame.placement
            model.frames[fid] = frame
    if visual is not None:
        for gid in range(visual.ngeoms):
            g = visual.geometryObjects[gid]
            if g.parentJoint == joint:
                g.placement = M * g.placement


def load_arm(
    urdf_path: str | Path | None = None,
    *,
    joints: Sequence[str] | None = None,
    tool_frame: str | None = None,
    down: npt.ArrayLike = (0.0, 0.0, -1.0),
    side: str = "right",
    upper_arm_length: float | None = None,
    forearm_length: float | None = None,
    carrying_angle: float | None = None,
    srs_tolerance: float = 1e-6,
) -> Arm:
    """Load a 7-DOF S-R-S arm from a URDF (by default the embedded UL-EXO7).

    Args:
        urdf_path: URDF file; None for the embedded UL-EXO7 of ``side``.
        joints: The seven joints of the arm chain (any order; sorted base to tip). Other
            joints of the URDF are locked at their neutral value. None: the URDF must have
            exactly seven movable joints (the embedded model's are known).
        tool_frame: Name of the tool frame, rigidly attached after the seventh joint.
            None: ``hand`` for the embedded model, else the link of the seventh joint.
        down: Swivel reference vector a of Eq. 2 in the URDF's world frame, shape (3,);
            normalised. Swivel 0 puts the elbow as far along ``down`` as it goes.
        side: "right" or "left": which embedded arm, and which arm a custom URDF is.
        upper_arm_length: Rescale the upper arm to this U [m] (subject scaling).
        forearm_length: Rescale the forearm to this L [m].
        carrying_angle: Turn the forearm and hand (and everything they carry) rigidly about
            the elbow centre, at q = 0, by this angle [rad] about f x w4 (right arm) or
            w4 x f (left), f the forearm direction and w4 the elbow axis: the forearm then
            leaves the plane normal to the elbow axis by that angle, as a person's carrying
            angle does; on the UL-EXO7 positive is lateral (valgus). Applied after the
            length scaling; the hinge, the S-R-S structure and U, L are kept.
        srs_tolerance: Largest accepted distance [m] of a shoulder (wrist) axis from the
            common point of the three.

    Returns:
        The immutable :class:`Arm`.

    Raises:
        URDFError: The file is missing, not XML, or rejected by Pinocchio.
        JointNotFound: A name in ``joints`` is not a joint of the URDF.
        FrameNotFound: ``tool_frame`` is not a frame of the URDF.
        NotSRSError: Shoulder or wrist axes do not meet in a point within ``srs_tolerance``.
        ModelError: The joints are not a serial chain of seven revolute joints, the tool
            frame is not after joint 7, limits are missing, or ``side`` is unknown.
        InvalidInputError: ``down`` is zero or non-finite; a length is not positive; the
            carrying angle is not a real number within +-pi/2 rad.
    """
    if not isinstance(side, str) or side not in SIDES:
        raise ModelError(f"side must be one of {SIDES}, got {side!r}")
    a = _validate.unit_vector(down, "down")
    U_new = None if upper_arm_length is None else _validate.positive_length(
        upper_arm_length, "upper_arm_length")
    L_new = None if forearm_length is None else _validate.positive_length(
        forearm_length, "forearm_length")
    c_new = 0.0 if carrying_angle is None else _validate.real(
        carrying_angle, "carrying_angle", bound=math.pi / 2, unit="rad")
    embedded = urdf_path is None
    path = embedded_urdf_path(side) if embedded else Path(urdf_path)
    if embedded and joints is None:
        joints = UL_EXO7_JOINTS
    if embedded and tool_frame is None:
        tool_frame = UL_EXO7_TOOL_FRAME

    text = _read_urdf(path)
    full, full_visual = _build_full_model(text, path)
    ids = _check_serial(full, _chain_joint_ids(full, joints, path))
    if tool_frame is not None and not full.existFrame(tool_frame):
        raise FrameNotFound(tool_frame, [f.name for f in full.frames])
    lock = [i for i in range(1, full.njoints) if i not in ids]
    q_lock = pin.neutral(full)
    try:
        if full_visual is not None:
            model, (visual,) = pin.buildReducedModel(full, [full_visual], lock, q_lock)
        else:
            model, visual = pin.buildReducedModel(full, lock, q_lock), None
    except (RuntimeError, ValueError) as err:
        raise ModelError(f"cannot reduce {path} to the joints {joints}: {err}") from err
    if model.njoints != 8 or any(model.parents[i] != i - 1 for i in range(1, 8)):
        raise ModelError(f"the joints of {path} do not reduce to one 7-joint serial chain")
    joint_names = tuple(model.names[i] for i in range(1, 8))

    if tool_frame is None:
        tool_frame = next((f.name for f in model.frames
                           if f.parentJoint == 7 and f.type == pin.FrameType.BODY),
                          model.frames[-1].name)
    tool_id = int(model.getFrameId(tool_frame))
    if model.frames[tool_id].parentJoint != 7:
        raise ModelError(
            f"tool frame {tool_frame!r} is attached to joint "
            f"{model.names[model.frames[tool_id].parentJoint]!r}; it must move with the "
            f"seventh joint {joint_names[6]!r}")

    lower = np.array(model.lowerPositionLimit)
    upper = np.array(model.upperPositionLimit)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ModelError(f"joints of {path} need finite position limits with lower < upper, "
                         f"got lower={lower.tolist()} upper={upper.tolist()}")

    data = model.createData()
    axes, points = _zero_pose_axes(model, data)
    S, miss_s = _common_point(points[:3], axes[:3])
    W, miss_w = _common_point(points[4:], axes[4:])
    for group, miss, names in (("shoulder", miss_s, joint_names[:3]),
                               ("wrist", miss_w, joint_names[4:])):
        if miss > _validate.real(srs_tolerance, "srs_tolerance", unit="m", positive=True):
            raise NotSRSError(
                f"not an S-R-S arm: the {group} axes {', '.join(names)} do not meet in a point "
                f"(largest miss {miss:.3g} m > tolerance {srs_tolerance:.3g} m)",
                group=group, axes=names, miss_distance=miss, tolerance=srs_tolerance)

    def elbow_geometry(S: FloatArray, W: FloatArray) -> tuple[FloatArray, float, float]:
        w4, p4 = axes[3], points[3]
        E = p4 + w4 * np.dot(S - p4, w4)
        U = float(np.linalg.norm(E - S))
        if U < 1e-9:
            raise ModelError("the elbow axis passes through the shoulder centre (U = 0)")
        if np.linalg.norm(np.cross(W - E, w4)) < 1e-9:
            raise ModelError("the wrist centre lies on the elbow axis: the elbow cannot move it")
        return E, U, float(np.linalg.norm(W - E))

    E, U, L = elbow_geometry(S, W)

    # Subject scaling: move the joint placements, inertias, frames and visuals.
    if U_new is not None or L_new is not None:
        model = pin.Model(model)
        visual = visual.copy() if visual is not None else None
        pin.forwardKinematics(model, data, np.zeros(7))
        if U_new is not None and abs(U_new - U) > 0.0:
            M3 = data.oMi[3]
            R3 = np.array(M3.rotation)
            _scale_segment(model, visual, 3, R3.T @ (S - M3.translation), R3.T @ (E - S) / U, U,
                           U_new - U)
        if L_new is not None:
            data = model.createData()
            pin.forwardKinematics(model, data, np.zeros(7))
            axes, points = _zero_pose_axes(model, data)
            S, _ = _common_point(points[:3], axes[:3])
            W, _ = _common_point(points[4:], axes[4:])
            E, U, L = elbow_geometry(S, W)
            if abs(L_new - L) > 0.0:
                M4 = data.oMi[4]
                R4 = np.array(M4.rotation)
                _scale_segment(model, visual, 4, R4.T @ (E - M4.translation), R4.T @ (W - E) / L,
                               L, L_new - L)
        data = model.createData()
        axes, points = _zero_pose_axes(model, data)
        S, miss_s = _common_point(points[:3], axes[:3])
        W, miss_w = _common_point(points[4:], axes[4:])
        E, U, L = elbow_geometry(S, W)

    R_carry = np.eye(3)
    if c_new != 0.0:
        model = pin.Model(model)
        visual = visual.copy() if visual is not None else None
        data = model.createData()
        pin.forwardKinematics(model, data, np.zeros(7))
        f = (W - E) / L
        turn = np.cross(f, axes[3]) * (1.0 if side == "right" else -1.0)
        if np.linalg.norm(turn) < 1e-9:
            raise ModelError("the forearm lies along the elbow axis: no carrying angle to add")
        R_carry = pin.exp3(turn / np.linalg.norm(turn) * c_new)
        M4 = data.oMi[4]
        R4 = np.array(M4.rotation)
        R_local = R4.T @ R_carry @ R4
        e_local = np.array(M4.actInv(E))
        _rotate_segment(model, visual, 4, pin.SE3(R_local, e_local - R_local @ e_local))
        data = model.createData()
        axes, points = _zero_pose_axes(model, data)
        S, miss_s = _common_point(points[:3], axes[:3])
        W, miss_w = _common_point(points[4:], axes[4:])
        E, U, L = elbow_geometry(S, W)

    pin.forwardKinematics(model, data, np.zeros(7))
    h = float(np.dot(W - E, axes[3]))
    r_w = float(np.linalg.norm((W - E) - h * axes[3]))
    reach = (float(np.hypot(U - r_w, h)), float(np.hypot(U + r_w, h)))
    p_j3_elbow = np.array(data.oMi[3].actInv(E))
    p_j4_wrist = np.array(data.oMi[4].actInv(W))

    # Centre frames: use the URDF's when they are where the geometry says, else add them.
    frame_ids: dict[str, int] = {}
    for name, parent, p_world in (("shoulder_center", 0, S), ("elbow_center", 3, E),
                                  ("wrist_center", 4, W)):
        local = np.array(data.oMi[parent].actInv(p_world))
        if model.existFrame(name):
            fid = int(model.getFrameId(name))
            fr = model.frames[fid]
            pin.updateFramePlacement(model, data, fid)
            if np.linalg.norm(data.oMf[fid].translation - p_world) > max(srs_tolerance, 1e-9):
                raise ModelError(
                    f"frame {name!r} of {path} is at {np.round(data.oMf[fid].translation, 6)}, "
                    f"but the derived {name.replace('_', ' ')} is at {np.round(p_world, 6)}")
            if fr.parentJoint != parent:
                fr.parentJoint = parent
                fr.placement = pin.SE3(np.eye(3), local)
                model.frames[fid] = fr
        else:
            fid = int(model.addFrame(pin.Frame(name, parent, pin.SE3(np.eye(3), local),
                                               pin.FrameType.OP_FRAME)))
        frame_ids[name] = fid
    frame_ids[tool_frame] = tool_id
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(7))
    T_flange_tool = model.frames[tool_id].placement.homogeneous
    T_world_tool0 = (data.oMi[7] * model.frames[tool_id].placement).homogeneous

    return Arm(
        model=model,
        visual_model=visual,
        urdf_path=str(path),
        side=side,
        joint_names=joint_names,
        lower=_readonly(lower),
        upper=_readonly(upper),
        velocity_limit=_readonly(model.velocityLimit),
        effort_limit=_readonly(model.effortLimit),
        damping=_readonly(model.damping),
        friction=_readonly(model.friction),
        tool_frame=tool_frame,
        tool_frame_id=tool_id,
        T_flange_tool=_readonly(T_flange_tool),
        M_flange_tool=pin.SE3(model.frames[tool_id].placement),
        axes=_readonly(axes),
        points=_readonly(points),
        p_world_shoulder=_readonly(S),
        p_world_elbow0=_readonly(E),
        p_world_wrist0=_readonly(W),
        T_world_tool0=_readonly(T_world_tool0),
        p_j3_elbow=_readonly(p_j3_elbow),
        p_j4_wrist=_readonly(p_j4_wrist),
        upper_arm_length=U,
        forearm_length=L,
        elbow_axis_offset=h,
        reach=reach,
        down=_readonly(a),
        srs_miss=max(miss_s, miss_w),
        frame_ids=frame_ids,
        carrying_angle=c_new,
        R_carrying=_readonly(R_carry),
    )
