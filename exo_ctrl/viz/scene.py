"""The scene of an arm view: colours, sizes, the recorded meshcat commands, the arm's geometry.

The colours and sizes of the overlays, the in-process recording of every meshcat
command and the self-contained static page built from it, the overlays' geometry
helpers and the arm's visual geometry (:func:`arm_geometry`).
"""

from __future__ import annotations

import base64
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, OptionalDependencyError, ViewerError

FloatArray = npt.NDArray[np.float64]

MESHCAT_HINT = "pip install 'meshcat>=0.3.2'"

#: Colours (r, g, b, a) in [0, 1]. ARM_RGBA is the URDF's segment blue; no overlay uses a blue.
ARM_RGBA = (0.20, 0.45, 0.85, 1.0)
JOINT_RGBA = (0.55, 0.58, 0.62, 1.0)
CUFF_RGBA = (0.86, 0.84, 0.78, 1.0)
GHOST_RGBA = (0.62, 0.42, 0.78, 0.35)
GHOST_SHRINK = 0.96  # ghost parts are drawn at this scale inside the arm's
AXIS_RGBA = (0.15, 0.15, 0.15, 1.0)
CIRCLE_RGBA = (0.85, 0.15, 0.55, 1.0)
ZERO_RGBA = (0.35, 0.35, 0.35, 1.0)
ELBOW_RGBA = (0.98, 0.78, 0.10, 1.0)
TARGET_RGBA = (0.90, 0.12, 0.10, 1.0)
ELLIPSOID_RGBA = (0.20, 0.75, 0.30, 0.30)
FEASIBLE_RGBA = (0.10, 0.70, 0.25, 1.0)
MARKER_RGBA = (0.95, 0.45, 0.05, 1.0)
BACKGROUND_RGB = (1.0, 1.0, 1.0)

#: Scene paths (under meshcat's root "/meshcat") of the arm, the ghosts and the overlays.
ARM_NODE = "arm"
GHOST_NODE = "ghosts"
OVERLAY_NODE = "overlays"
MARKER_NODE = "markers"

#: Radii of the overlay tubes. The elbow circle is drawn in its own frame scaled by
#: its radius R, so its parts have sizes relative to R (fractions of R).
AXIS_RADIUS = 0.004  # [m]
CIRCLE_TUBE_REL = 0.02
ARC_TUBE_REL = 0.035
FEASIBLE_RADIUS_REL = 1.08  # feasible arcs run just outside the circle
SPOKE_RADIUS_REL = 0.016
ELBOW_BALL_REL = 0.1
TARGET_RADIUS = 0.025  # [m]
ARROW_RADIUS = 0.005  # [m]
TRIAD_LENGTH = 0.08  # [m]
TRIAD_RADIUS = 0.004  # [m]
MARKER_RADIUS = 0.018  # [m]

#: Vertical field of view of meshcat's default camera [deg] (its PerspectiveCamera(75, ...)).
CAMERA_FOV_DEG = 75.0

_SCENE_TAG = "exo-ctrl-scene"


# --- lazy imports -------------------------------------------------------------


def _meshcat() -> tuple[ModuleType, ModuleType, ModuleType, Any]:
    """meshcat, meshcat.geometry, meshcat.animation and Pinocchio's MeshcatVisualizer class.

    Raises:
        OptionalDependencyError: meshcat is not installed.
    """
    try:
        import meshcat
        import meshcat.animation as animation
        import meshcat.geometry as geometry
    except ImportError as err:
        raise OptionalDependencyError("meshcat", MESHCAT_HINT, feature="the arm viewer") from err
    from pinocchio.visualize import MeshcatVisualizer

    return meshcat, geometry, animation, MeshcatVisualizer


def _hex(rgba: Sequence[float]) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _material(rgba: Sequence[float]) -> Any:
    _, mg, _, _ = _meshcat()
    mat = mg.MeshPhongMaterial(color=_hex(rgba))
    if rgba[3] < 1.0:
        mat.transparent = True
        mat.opacity = float(rgba[3])
    return mat


# --- in-process scene recording and static pages -----------------------------


class _SceneNode:
    __slots__ = ("children", "object", "properties", "transform")

    def __init__(self) -> None:
        self.children: dict[str, _SceneNode] = {}
        self.object: bytes | None = None
        self.properties: dict[str, bytes] = {}  # the last value of each property
        self.transform: bytes | None = None


class SceneRecorder:
    """Records the meshcat commands sent to a scene and writes them as a static page.

    It stands in for meshcat's server window (``meshcat.Visualizer(window=...)``)
    and keeps, per scene path, the last object, the last value of each of its
    properties and the last transform, plus the last animation (the meshcat
    server keeps the same, with every property value in turn).
    """

    web_url: str | None = None

    def __init__(self) -> None:
        self._root = _SceneNode()
        self._animation: bytes | None = None

    def send(self, command: Any) -> None:
        """Record one meshcat command (an object with ``lower()``, as meshcat sends them)."""
        import umsgpack

        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        parts = [p for p in str(data.get("path", "")).split("/") if p]
        if kind == "set_animation":
            self._animation = packed
            return
        if kind == "delete":
            if not parts:
                self._root = _SceneNode()
                return
            parent = self._find(parts[:-1])
            parent.children.pop(parts[-1], None)
            return
        node = self._find(parts)
        if kind == "set_object":
            node.object = packed
            node.properties = {}
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.pop(data["property"], None)
            node.properties[data["property"]] = packed

    def _find(self, parts: Sequence[str]) -> _SceneNode:
        node = self._root
        for p in parts:
            node = node.children.setdefault(p, _SceneNode())
        return node

    def commands(self) -> list[bytes]:
        """The msgpack-encoded commands that rebuild the scene, parents before children."""
        out: list[bytes] = []
        stack = [self._root]
        while stack:
            node = stack.pop()
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties.values())
            if node.transform is not None:
                out.append(node.transform)
            stack.extend(reversed(list(node.children.values())))
        if self._animation is not None:
            out.append(self._animation)
        return out

    def static_html(self, title: str = "exo_ctrl arm") -> str:
        """A self-contained HTML page: meshcat's viewer script and the scene, no network needed."""
        meshcat, _, _, _ = _meshcat()
        js_path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        try:
            js = js_path.read_text(encoding="utf-8")
        except OSError as err:
            raise ViewerError(f"meshcat's viewer script {js_path} cannot be read: {err}") from err
        js = js.replace("</script", "<\\/script")
        scene = json.dumps([base64.b64encode(c).decode("ascii") for c in self.commands()])
        safe_title = (title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;"))
        return _PAGE.format(title=safe_title, js=js, tag=_SCENE_TAG, scene=scene)


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{js}</script>
<script id="{tag}" type="application/json">{scene}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
JSON.parse(document.getElementById("{tag}").textContent).forEach(function (b64) {{
  var s = atob(b64), bytes = new Uint8Array(s.length);
  for (var i = 0; i < s.length; i++) {{ bytes[i] = s.charCodeAt(i); }}
  viewer.handle_command_bytearray(bytes);
}});
</script>
</body>
</html>
"""


def page_commands(html: str) -> list[dict[str, Any]]:
    """Decode the meshcat commands embedded in a static page (this module's or meshcat's).

    Args:
        html: The page text.

    Returns:
        The commands as dicts (``type``, ``path``, ``object`` / ``matrix`` / ...), in page order.

    Raises:
        InvalidInputError: The page holds no meshcat scene.
    """
    import umsgpack

    m = re.search(rf'<script id="{_SCENE_TAG}" type="application/json">(.*?)</script>', html,
                  re.S)
    if m is not None:
        blobs = json.loads(m.group(1))
    else:
        blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
        if not blobs:
            raise InvalidInputError("the page holds no meshcat scene (neither an exo_ctrl scene "
                                    "block nor meshcat server commands)", name="html")
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


class _TeeWindow:
    """A meshcat window that records every command and forwards it to a live window."""

    def __init__(self, live: Any, recorder: SceneRecorder) -> None:
        self._live = live
        self._recorder = recorder

    def send(self, command: Any) -> None:
        self._recorder.send(command)
        self._live.send(command)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._live, name)


# --- geometry helpers ---------------------------------------------------------


def _rotation_y_to(d: FloatArray) -> FloatArray:
    """A rotation taking the y axis to the unit vector ``d`` (3,)."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(y, d))
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(y, d)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def segment_matrix(p0: npt.ArrayLike, p1: npt.ArrayLike) -> FloatArray:
    """The transform taking meshcat's unit cylinder (height 1 along y, centred) onto p0-p1.

    Args:
        p0, p1: Segment ends in the world frame [m], shape (3,).

    Returns:
        4x4 matrix R diag(1, |p1 - p0|, 1) with translation (p0 + p1)/2; a zero-length
        segment keeps a 1e-9 m length so that the matrix stays invertible.
    """
    a = np.asarray(p0, dtype=np.float64)
    b = np.asarray(p1, dtype=np.float64)
    d = b - a
    length = float(np.linalg.norm(d))
    R = _rotation_y_to(d / length) if length > 1e-12 else np.eye(3)
    M = np.eye(4)
    M[:3, :3] = R @ np.diag([1.0, max(length, 1e-9), 1.0])
    M[:3, 3] = 0.5 * (a + b)
    return M


def circle_matrix(center: FloatArray, u: FloatArray, v: FloatArray, n: FloatArray,
                  radius: float) -> FloatArray:
    """The transform of the elbow circle's frame: columns R u, R v, R n, origin Pc (Eqs 2-4).

    A point (cos(phi), sin(phi), 0) of the unit circle maps to Pe(phi) of Eq. 6.
    """
    M = np.eye(4)
    s = max(float(radius), 1e-9)
    M[:3, 0], M[:3, 1], M[:3, 2] = s * u, s * v, s * n
    M[:3, 3] = center
    return M


def _rot_z(phi: float) -> FloatArray:
    c, s = math.cos(phi), math.sin(phi)
    M = np.eye(4)
    M[:2, :2] = [[c, -s], [s, c]]
    return M


def _arc_mesh(phi0: float, phi1: float, tube: float, *, closed: bool = False,
              radius: float = 1.0, sides: int = 12, per_rad: float = 16.0
              ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """A tube of radius ``tube`` along the circle of ``radius`` from phi0 to phi1 (local xy)."""
    if phi1 < phi0:
        phi0, phi1 = phi1, phi0
    m = max(4, int(math.ceil(abs(phi1 - phi0) * per_rad)))
    t = np.linspace(phi0, phi1, m, endpoint=not closed)
    s = np.linspace(0.0, 2.0 * math.pi, sides, endpoint=False)
    ct, st = np.cos(t)[:, None], np.sin(t)[:, None]
    cs, ss = np.cos(s)[None, :], np.sin(s)[None, :]
    radial = radius + tube * cs
    x, y = radial * ct, radial * st
    verts = np.stack([x, y, np.broadcast_to(tube * ss, x.shape)], -1)
    verts = verts.reshape(-1, 3)
    rings = m if closed else m - 1
    i = np.arange(rings)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b = ((i + 1) % m) * sides + j
    c = ((i + 1) % m) * sides + (j + 1) % sides
    d = i * sides + (j + 1) % sides
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts.astype(np.float32), faces.astype(np.int64)


def _trs(M: FloatArray) -> tuple[list[float], list[float], list[float]]:
    """Position, quaternion (x, y, z, w) and scale of M = [R diag(s) | t] for meshcat tracks."""
    A = M[:3, :3]
    scale = np.linalg.norm(A, axis=0)
    R = A / scale
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1.0
        scale[2] *= -1.0
    U, _, Vt = np.linalg.svd(R)
    quat = pin.Quaternion(U @ Vt).coeffs()
    return M[:3, 3].tolist(), [float(x) for x in quat], scale.tolist()


# --- the arm's visual geometry ------------------------------------------------


def _placement_in_joint(arm: Arm, data: pin.Data, joint: int, p_world: FloatArray,
                        d_world: FloatArray | None = None) -> pin.SE3:
    """SE3 in the frame of ``joint`` (at q = 0) of a point and (optionally) a z axis along d."""
    M = data.oMi[joint]
    R = np.eye(3)
    if d_world is not None:
        z = d_world / np.linalg.norm(d_world)
        R = _rotation_y_to(z) @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return M.inverse() * pin.SE3(R, np.asarray(p_world, dtype=np.float64))


def _geometry(name: str, joint: int, placement: pin.SE3, shape: Any,
              rgba: Sequence[float]) -> pin.GeometryObject:
    g = pin.GeometryObject(name, joint, placement, shape)
    g.meshColor = np.array(rgba, dtype=np.float64)
    return g


def arm_geometry(arm: Arm) -> pin.GeometryModel:
    """The visual geometry the viewer draws: the URDF's visuals plus two cuffs.

    The URDF's visual ``pin.GeometryModel`` (``arm.visual_model``) is copied; when
    it is None or empty (meshes that could not be loaded, a URDF without visuals),
    primitive segments are drawn instead: spheres at S, E and W, cylinders S-E,
    E-W and W-tool. Cuffs (short wide cylinders) sit at 55 % of the upper arm and
    60 % of the forearm, where the UL-EXO7 straps to the wearer.

    Args:
        arm: The arm.

    Returns:
        A new ``pin.GeometryModel`` attached to ``arm.model``.
    """
    import coal

    data = arm.create_data()
    pin.forwardKinematics(arm.model, data, np.zeros(7))
    S, E, W = arm.p_world_shoulder, arm.p_world_elbow0, arm.p_world_wrist0
    p_tool = arm.T_world_tool0[:3, 3]
    base = arm.visual_model
    geom = pin.GeometryModel()
    if base is not None and base.ngeoms > 0:
        for g in base.geometryObjects:
            geom.addGeometryObject(pin.GeometryObject(g))
    else:
        U, L = arm.upper_arm_length, arm.forearm_length
        parts = [
            ("shoulder_ball", 1, S, None, coal.Sphere(0.16 * U), JOINT_RGBA),
            ("upper_arm_segment", 3, 0.5 * (S + E), E - S, coal.Cylinder(0.08 * U, U), ARM_RGBA),
            ("elbow_ball", 3, E, None, coal.Sphere(0.1 * U), JOINT_RGBA),
            ("forearm_segment", 4, 0.5 * (E + W), W - E, coal.Cylinder(0.07 * L, L), ARM_RGBA),
            ("wrist_ball", 4, W, None, coal.Sphere(0.1 * L), JOINT_RGBA),
        ]
        hand = p_tool - W
        if np.linalg.norm(hand) > 1e-6:
            parts.append(("hand_segment", 7, 0.5 * (W + p_tool), hand,
                          coal.Cylinder(0.05 * L, float(np.linalg.norm(hand))), JOINT_RGBA))
        for name, joint, p, d, shape, rgba in parts:
            placement = _placement_in_joint(arm, data, joint, p, d)
            geom.addGeometryObject(_geometry(name, joint, placement, shape, rgba))
    for name, joint, a, b, frac, radius in (
            ("upper_arm_cuff", 3, S, E, 0.55, 0.045), ("forearm_cuff", 4, E, W, 0.60, 0.040)):
        p = a + frac * (b - a)
        geom.addGeometryObject(_geometry(
            name, joint, _placement_in_joint(arm, data, joint, p, b - a),
            coal.Cylinder(radius, 0.06), CUFF_RGBA))
    return geom


