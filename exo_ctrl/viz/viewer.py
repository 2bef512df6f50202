"""The arm viewer: a meshcat view of an arm with the paper's quantities drawn on it.

:class:`ArmViewer` shows the arm through Pinocchio's ``MeshcatVisualizer`` with
the URDF's visual geometry (or primitive segments when the URDF has none) plus
cuffs on the upper arm and forearm, and overlays of Section 2-3 of Kim & Rosen
2015: the shoulder-wrist axis n (Eq. 1), the elbow circle (Eqs 3-5) with the
swivel reference phi = 0 (Eq. 2) and the current elbow Pe(phi) (Eq. 6), the
head target Pm (Eq. 38), the vector Pm - Pw of the criterion (Eq. 26) and the
reference elbow at phi_ref (Eq. 28), the wrist's translational manipulability
ellipsoid (Section 3.1.1, Lemma 1 / Eq. 25), the tool frame and the feasible
swivel arcs. Several configurations can be shown at once (the IK branches of
Eqs 7-23 as ghosts) and trajectories play as meshcat animations.

Every command sent to meshcat is also recorded in-process, so
:meth:`ArmViewer.static_html` writes a self-contained page (meshcat's viewer
JavaScript and the scene inlined, no network, opens from file://) whether or not
a server runs. A live server (``serve=True``) listens on 127.0.0.1 only.
meshcat is imported lazily; without it, an :class:`OptionalDependencyError`
gives the install command.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.swivel import elbow_circle, swivel_from_points
from exo_ctrl.viz.scene import (
    ARC_TUBE_REL,
    ARM_NODE,
    ARROW_RADIUS,
    AXIS_RADIUS,
    AXIS_RGBA,
    BACKGROUND_RGB,
    CAMERA_FOV_DEG,
    CIRCLE_RGBA,
    CIRCLE_TUBE_REL,
    ELBOW_BALL_REL,
    ELBOW_RGBA,
    ELLIPSOID_RGBA,
    FEASIBLE_RADIUS_REL,
    FEASIBLE_RGBA,
    GHOST_NODE,
    GHOST_RGBA,
    GHOST_SHRINK,
    MARKER_NODE,
    MARKER_RADIUS,
    MARKER_RGBA,
    OVERLAY_NODE,
    SPOKE_RADIUS_REL,
    TARGET_RADIUS,
    TARGET_RGBA,
    TRIAD_LENGTH,
    TRIAD_RADIUS,
    ZERO_RGBA,
    FloatArray,
    SceneRecorder,
    _arc_mesh,
    _material,
    _meshcat,
    _rot_z,
    _TeeWindow,
    _trs,
    arm_geometry,
    circle_matrix,
    segment_matrix,
)
from exo_ctrl.viz.server import LoopbackServer

# --- the viewer ---------------------------------------------------------------


def _point(value: npt.ArrayLike, name: str) -> FloatArray:
    arr, batched = _validate.vectors(value, name, 3)
    if batched:
        raise InvalidInputError(f"{name} must have shape (3,), got {arr.shape}", name=name,
                                value=value)
    return arr[0]


def _joint_vector(value: npt.ArrayLike, name: str = "q") -> FloatArray:
    arr, batched = _validate.joint_vectors(value, 7, name)
    if batched:
        raise InvalidInputError(f"{name} must have shape (7,), got {arr.shape}", name=name,
                                value=value)
    return arr[0]


class ArmViewer:
    """A meshcat view of an arm with the swivel geometry of the paper drawn on it.

    Scene paths (under meshcat's root ``/meshcat``): ``arm/visuals/<geometry>`` the
    arm, ``ghosts/<label>/visuals/...`` extra configurations, ``overlays/...`` the
    drawn quantities (``shoulder_wrist_axis``, ``swivel`` with children
    ``circle``, ``zero``, ``current``, ``arc``, ``reference``, ``feasible/<k>``, then
    ``head_target``, ``target_vector``, ``ellipsoid``, ``tool_frame``), and
    ``markers/<name>`` measured joint centres of a played trajectory.

    Args:
        arm: The arm to show.
        serve: Start a meshcat server on 127.0.0.1 (see :attr:`url`); otherwise the scene
            is only recorded in-process for :meth:`static_html`.
        viewer: An existing ``meshcat.Visualizer`` to draw into (overrides ``serve``).
        grid: Show meshcat's ground grid and world axes.
        ellipsoid_scale: Drawn length [m] of one unit [m/rad] of ellipsoid radius.

    Raises:
        OptionalDependencyError: meshcat is not installed.
        ViewerError: The server did not start.
    """

    def __init__(self, arm: Arm, *, serve: bool = False, viewer: Any = None, grid: bool = False,
                 ellipsoid_scale: float = 0.25) -> None:
        meshcat, _, _, MeshcatVisualizer = _meshcat()
        self.arm = arm
        self.ellipsoid_scale = _validate.positive_length(ellipsoid_scale, "ellipsoid_scale")
        self.recorder = SceneRecorder()
        self._server: LoopbackServer | None = None
        if viewer is not None:
            self.vis = meshcat.Visualizer.view_into(_TeeWindow(viewer.window, self.recorder),
                                                    viewer.path)
        elif serve:
            self._server = LoopbackServer()
            live = meshcat.Visualizer(zmq_url=self._server.zmq_url)
            self.vis = meshcat.Visualizer.view_into(_TeeWindow(live.window, self.recorder),
                                                    live.path)
        else:
            self.vis = meshcat.Visualizer(window=self.recorder)
        self.geometry = arm_geometry(arm)
        self._data = arm.create_data()
        self._viz = self._pin_visualizer(ARM_NODE, None)
        self._ghosts: list[Any] = []
        self._ghost_geometry: pin.GeometryModel | None = None
        self.vis["/Background"].set_property("top_color", list(BACKGROUND_RGB))
        self.vis["/Background"].set_property("bottom_color", list(BACKGROUND_RGB))
        self.vis["/Grid"].set_property("visible", bool(grid))
        self.vis["/Axes"].set_property("visible", bool(grid))
        self.q: FloatArray | None = None
        self.camera: tuple[FloatArray, FloatArray] | None = None

    # -- plumbing

    def _pin_visualizer(self, root: str, rgba: Sequence[float] | None,
                        geometry: pin.GeometryModel | None = None) -> Any:
        _, _, _, MeshcatVisualizer = _meshcat()
        viz = MeshcatVisualizer(self.arm.model, None, self.geometry if geometry is None
                                else geometry)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=root,
                            visual_color=None if rgba is None else list(rgba))
        return viz

    @property
    def url(self) -> str | None:
        """The live viewer's address (http://127.0.0.1:PORT/static/), or None when not serving."""
        return None if self._server is None else self._server.web_url

    def close(self) -> None:
        """Stop the server this viewer started (if any)."""
        if self._server is not None:
            self._server.close()
            self._server = None

    def __enter__(self) -> ArmViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def static_html(self, title: str = "exo_ctrl arm") -> str:
        """The current scene as a self-contained page (script and scene inlined, no network)."""
        return self.recorder.static_html(title)

    def save_html(self, path: str | Path, title: str = "exo_ctrl arm") -> Path:
        """Write :meth:`static_html` to ``path``; returns the path."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(self.static_html(title), encoding="utf-8")
        return out

    def _set(self, path: str, geometry: Any, rgba: Sequence[float],
             matrix: FloatArray | None = None) -> None:
        node = self.vis[path]
        node.set_object(geometry, _material(rgba))
        if matrix is not None:
            node.set_transform(matrix)

    # -- the arm and ghosts

    def display(self, q: npt.ArrayLike) -> None:
        """Place the arm at configuration ``q`` [rad], shape (7,).

        Raises:
            InvalidInputError: ``q`` is not a finite (7,) vector.
        """
        self.q = _joint_vector(q)
        self._viz.display(self.q)
        self.vis[ARM_NODE].set_property("visible", True)  # a markers-only playback hides it

    def show_ghosts(self, qs: npt.ArrayLike, labels: Sequence[str] | None = None,
                    rgba: Sequence[float] = GHOST_RGBA) -> None:
        """Draw extra configurations as translucent ghosts (e.g. the other IK branches).

        Args:
            qs: Configurations [rad], shape (k, 7); k = 0 removes the ghosts.
            labels: Scene names of the ghosts (default ``0``, ``1``, ...), k of them.
            rgba: Ghost colour and opacity.

        Raises:
            InvalidInputError: ``qs`` is not (k, 7) finite, or the labels do not match.
        """
        arr = _validate.as_float_array(qs, "qs")
        if arr.size == 0:
            arr = arr.reshape(0, 7)
        if arr.ndim != 2 or arr.shape[1] != 7:
            raise InvalidInputError(f"qs must have shape (k, 7), got {arr.shape}", name="qs",
                                    value=qs)
        _validate.check_finite(arr, "qs")
        names = [str(i) for i in range(len(arr))] if labels is None else [str(s) for s in labels]
        if len(names) != len(arr) or any(not s or "/" in s for s in names):
            raise InvalidInputError(f"labels must be {len(arr)} non-empty names without '/', "
                                    f"got {labels!r}", name="labels", value=labels)
        self.vis[GHOST_NODE].delete()
        self._ghosts = []
        if len(arr) and self._ghost_geometry is None:
            # Ghost parts are shrunk about their own origins so that where a ghost
            # coincides with the arm (branches sharing joints) the opaque arm hides it.
            self._ghost_geometry = self.geometry.copy()
            for g in self._ghost_geometry.geometryObjects:
                g.meshScale = np.asarray(g.meshScale) * GHOST_SHRINK
        for name, qk in zip(names, arr, strict=True):
            viz = self._pin_visualizer(f"{GHOST_NODE}/{name}", rgba, self._ghost_geometry)
            viz.display(qk)
            self._ghosts.append(viz)

    # -- overlays

    def _swivel_parts(self, q: FloatArray) -> dict[str, Any]:
        from exo_ctrl.kinematics import joint_centers

        c = joint_centers(self.arm, q, data=self._data)
        return self._parts_from_points(c.shoulder, c.elbow, c.wrist)

    def _parts_from_points(self, S: FloatArray, E: FloatArray, W: FloatArray,
                           lengths: tuple[float, float] | None = None) -> dict[str, Any]:
        U, L = (self.arm.upper_arm_length, self.arm.forearm_length) if lengths is None \
            else lengths
        circ = elbow_circle(S, W, U, L, self.arm.down)
        phi = float(swivel_from_points(S, E, W, self.arm.down))
        M = circle_matrix(circ.center, circ.u, circ.v, circ.n, float(circ.radius))
        return {"S": S, "E": E, "W": W, "circle": circ, "phi": phi, "M": M, "UL": (U, L)}

    def draw_swivel(self, q: npt.ArrayLike | None = None) -> float:
        """Draw the shoulder-wrist axis, the elbow circle, phi = 0 and the current elbow.

        The circle (Eqs 3-5) is drawn in its frame (u, v, n) scaled by its radius R:
        child ``zero`` marks Pe(0) (Eq. 2's reference direction u), ``current`` the
        elbow at the configuration's swivel phi (Eq. 6), ``arc`` the sweep from 0 to phi.

        Args:
            q: Configuration [rad], shape (7,); None uses the last :meth:`display`.

        Returns:
            The swivel angle phi [rad] of the configuration.

        Raises:
            InvalidInputError: ``q`` is not a finite (7,) vector, or no configuration yet.
        """
        return self._draw_swivel_parts(self._swivel_parts(self._current(q)))

    def _draw_swivel_parts(self, p: dict[str, Any]) -> float:
        _, mg, _, _ = _meshcat()
        base = f"{OVERLAY_NODE}/swivel"
        self._set(f"{OVERLAY_NODE}/shoulder_wrist_axis", mg.Cylinder(1.0, AXIS_RADIUS), AXIS_RGBA,
                  segment_matrix(p["S"], p["W"]))
        self.vis[base].set_transform(p["M"])
        v, f = _arc_mesh(0.0, 2.0 * math.pi, CIRCLE_TUBE_REL, closed=True)
        self._set(f"{base}/circle", mg.TriangularMeshGeometry(v, f), CIRCLE_RGBA)
        for name, rgba in (("zero", ZERO_RGBA), ("current", ELBOW_RGBA)):
            self._spoke(f"{base}/{name}", rgba)
        self.vis[f"{base}/current"].set_transform(_rot_z(p["phi"]))
        if abs(p["phi"]) > 1e-3:
            v, f = _arc_mesh(0.0, p["phi"], ARC_TUBE_REL)
            self._set(f"{base}/arc", mg.TriangularMeshGeometry(v, f), ELBOW_RGBA)
        else:
            self.vis[f"{base}/arc"].delete()
        return p["phi"]

    def draw_feasible_arcs(self, intervals: Sequence[Sequence[float]],
                           q: npt.ArrayLike | None = None) -> None:
        """Draw feasible swivel intervals as arcs just outside the elbow circle.

        Args:
            intervals: (lo, hi) swivel intervals [rad] of the shown branch; hi < lo means the
                interval wraps through +-pi. An empty sequence removes the arcs.
            q: Configuration whose circle carries the arcs; None uses the last display.

        Raises:
            InvalidInputError: An interval is not two finite numbers.
        """
        qv = self._current(q)
        _, mg, _, _ = _meshcat()
        base = f"{OVERLAY_NODE}/swivel"
        self.vis[f"{base}/feasible"].delete()
        self.vis[base].set_transform(self._swivel_parts(qv)["M"])
        for k, iv in enumerate(intervals):
            arr = _validate.as_float_array(iv, f"intervals[{k}]")
            if arr.shape != (2,):
                raise InvalidInputError(f"intervals[{k}] must be (lo, hi), got shape {arr.shape}",
                                        name="intervals", value=intervals)
            _validate.check_finite(arr, f"intervals[{k}]")
            lo, hi = float(arr[0]), float(arr[1])
            if hi < lo:
                hi += 2.0 * math.pi
            v, f = _arc_mesh(lo, hi, ARC_TUBE_REL, radius=FEASIBLE_RADIUS_REL)
            self._set(f"{base}/feasible/{k}", mg.TriangularMeshGeometry(v, f), FEASIBLE_RGBA)

    def _arrow(self, name: str, p0: FloatArray, p1: FloatArray, rgba: Sequence[float]) -> None:
        _, mg, _, _ = _meshcat()
        shaft, head = self._arrow_matrices(p0, p1)
        self._set(f"{name}/shaft", mg.Cylinder(1.0, ARROW_RADIUS), rgba, shaft)
        self._set(f"{name}/head", mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=3 * ARROW_RADIUS),
                  rgba, head)

    @staticmethod
    def _arrow_matrices(p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
        d = p1 - p0
        length = float(np.linalg.norm(d))
        head_len = min(0.03, 0.4 * length)
        tip_base = p1 - (d / length if length > 1e-12 else np.zeros(3)) * head_len
        return segment_matrix(p0, tip_base), segment_matrix(tip_base, p1)

    def _reference_swivel(self, p: dict[str, Any], Pm: FloatArray) -> float:
        from exo_ctrl.estimation.reference import reference_swivel

        U, L = p["UL"]
        return float(reference_swivel(p["S"], p["W"], Pm, U, L, self.arm.down))

    def draw_head_target(self, p_world_target: npt.ArrayLike,
                         q: npt.ArrayLike | None = None) -> float:
        """Draw the head target Pm, the vector Pm - Pw, and phi_ref on the elbow circle.

        phi_ref (Eq. 28, :func:`~exo_ctrl.estimation.reference.reference_swivel`) is the
        swivel at which the wrist's manipulability ellipsoid points most toward Pm; it is
        marked on the circle as ``overlays/swivel/reference`` in the target's red.

        Args:
            p_world_target: Pm in the world frame [m], shape (3,) (for a
                :class:`~exo_ctrl.estimation.reference.HeadTarget`, its ``position(p_chest)``).
            q: Configuration giving the wrist centre Pw; None uses the last display.

        Returns:
            phi_ref [rad].

        Raises:
            InvalidInputError: ``p_world_target`` is not a finite (3,) vector.
        """
        Pm = _point(p_world_target, "p_world_target")
        return self._draw_head_target_parts(self._swivel_parts(self._current(q)), Pm)

    def _draw_head_target_parts(self, p: dict[str, Any], Pm: FloatArray) -> float:
        _, mg, _, _ = _meshcat()
        ball = np.eye(4)
        ball[:3, 3] = Pm
        self._set(f"{OVERLAY_NODE}/head_target", mg.Sphere(TARGET_RADIUS), TARGET_RGBA, ball)
        self.vis[f"{OVERLAY_NODE}/target_vector"].delete()
        self._arrow(f"{OVERLAY_NODE}/target_vector", p["W"], Pm, TARGET_RGBA)
        phi_ref = self._reference_swivel(p, Pm)
        base = f"{OVERLAY_NODE}/swivel"
        self.vis[base].set_transform(p["M"])
        self._spoke(f"{base}/reference", TARGET_RGBA, 0.8)
        self.vis[f"{base}/reference"].set_transform(_rot_z(phi_ref))
        return phi_ref

    def _spoke(self, path: str, rgba: Sequence[float], ball_scale: float = 1.0) -> None:
        """A spoke from the circle centre to (1, 0, 0) with a ball at its end (circle units)."""
        _, mg, _, _ = _meshcat()
        self._set(f"{path}/spoke", mg.Cylinder(1.0, SPOKE_RADIUS_REL), rgba,
                  segment_matrix([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]))
        ball = np.eye(4)
        ball[0, 3] = 1.0
        self._set(f"{path}/ball", mg.Sphere(ELBOW_BALL_REL * ball_scale), rgba, ball)

    def _ellipsoid_matrix(self, q: FloatArray, ellipsoid: Any = None) -> FloatArray:
        from exo_ctrl.manipulability import manipulability_ellipsoid

        ell = manipulability_ellipsoid(self.arm, q, data=self._data) if ellipsoid is None \
            else ellipsoid
        M = np.eye(4)
        # Ellipsoid.axes holds the unit principal axes as rows, right-handed.
        M[:3, :3] = np.asarray(ell.axes).T * (self.ellipsoid_scale
                                              * np.maximum(np.asarray(ell.radii), 1e-6))
        M[:3, 3] = ell.center
        return M

    def draw_ellipsoid(self, q: npt.ArrayLike | None = None, *, ellipsoid: Any = None
                       ) -> FloatArray:
        """Draw the wrist's translational manipulability ellipsoid (Section 3.1.1).

        Args:
            q: Configuration [rad], (7,); None uses the last display.
            ellipsoid: An :class:`~exo_ctrl.manipulability.Ellipsoid` to draw instead (e.g.
                the human-arm model's); None computes the arm's at its wrist centre with
                :func:`~exo_ctrl.manipulability.manipulability_ellipsoid`.

        Returns:
            The drawn 4x4 transform of the unit sphere: columns are the principal axes
            times the radii times ``ellipsoid_scale``, origin the ellipsoid's centre.

        Raises:
            InvalidInputError: ``q`` is bad, or ``ellipsoid`` is not one (3, 3) ellipsoid.
        """
        qv = self._current(q)
        if ellipsoid is not None:
            axes = np.asarray(getattr(ellipsoid, "axes", None), dtype=np.float64)
            radii = np.asarray(getattr(ellipsoid, "radii", None), dtype=np.float64)
            center = np.asarray(getattr(ellipsoid, "center", None), dtype=np.float64)
            if axes.shape != (3, 3) or radii.shape != (3,) or center.shape != (3,):
                raise InvalidInputError("ellipsoid must be one Ellipsoid with axes (3, 3), radii "
                                        f"(3,) and center (3,), got {ellipsoid!r}",
                                        name="ellipsoid")
        _, mg, _, _ = _meshcat()
        M = self._ellipsoid_matrix(qv, ellipsoid)
        self._set(f"{OVERLAY_NODE}/ellipsoid", mg.Sphere(1.0), ELLIPSOID_RGBA, M)
        return M

    def draw_tool_frame(self, q: npt.ArrayLike | None = None) -> None:
        """Draw the tool frame as a triad (x red, y green, z blue) at T_world_tool."""
        from exo_ctrl.kinematics import forward_kinematics

        qv = self._current(q)
        _, mg, _, _ = _meshcat()
        base = f"{OVERLAY_NODE}/tool_frame"
        self.vis[base].set_transform(forward_kinematics(self.arm, qv, data=self._data))
        for k, (name, rgba) in enumerate((("x", (0.9, 0.1, 0.1, 1.0)), ("y", (0.1, 0.7, 0.1, 1.0)),
                                          ("z", (0.1, 0.1, 0.9, 1.0)))):
            e = np.zeros(3)
            e[k] = TRIAD_LENGTH
            self._set(f"{base}/{name}", mg.Cylinder(1.0, TRIAD_RADIUS), rgba,
                      segment_matrix(np.zeros(3), e))

    def _current(self, q: npt.ArrayLike | None) -> FloatArray:
        if q is not None:
            return _joint_vector(q)
        if self.q is None:
            raise InvalidInputError("no configuration to draw on: pass q or call display(q) "
                                    "first", name="q")
        return self.q

    def clear_overlays(self) -> None:
        """Remove every overlay and marker (the arm and ghosts stay)."""
        self.vis[OVERLAY_NODE].delete()
        self.vis[MARKER_NODE].delete()

    # -- everything at once

    def show(self, q: npt.ArrayLike, *, ghosts: npt.ArrayLike | None = None,
             ghost_labels: Sequence[str] | None = None,
             p_world_target: npt.ArrayLike | None = None,
             swivel_intervals: Sequence[Sequence[float]] | None = None,
             ellipsoid: bool = True, tool_frame: bool = True, camera: bool = True) -> float:
        """Show a configuration with all overlays; returns its swivel angle [rad].

        Args:
            q: The configuration [rad], shape (7,).
            ghosts: Other configurations drawn as ghosts, (k, 7) (e.g. all IK branches).
            ghost_labels: Their scene names.
            p_world_target: Head target Pm [m], (3,), or None for none.
            swivel_intervals: Feasible swivel intervals [rad] to draw as arcs, or None.
            ellipsoid: Draw the wrist manipulability ellipsoid.
            tool_frame: Draw the tool frame.
            camera: Aim the camera at the arm (:meth:`frame_camera`).

        Raises:
            InvalidInputError: Bad shapes or non-finite values.
        """
        self.clear_overlays()
        self.display(q)
        self.show_ghosts(np.zeros((0, 7)) if ghosts is None else ghosts, ghost_labels)
        phi = self.draw_swivel()
        extra = []
        if p_world_target is not None:
            self.draw_head_target(p_world_target)
            extra.append(_point(p_world_target, "p_world_target"))
        if swivel_intervals is not None:
            self.draw_feasible_arcs(swivel_intervals)
        if ellipsoid:
            self.draw_ellipsoid()
        if tool_frame:
            self.draw_tool_frame()
        if camera:
            self.frame_camera(extra_points=extra)
        return phi

    # -- camera

    def look_at(self, p_world_target: npt.ArrayLike, p_world_camera: npt.ArrayLike) -> None:
        """Place meshcat's camera at ``p_world_camera`` looking at ``p_world_target`` [m], (3,).

        meshcat 0.3.2's viewer always aims its orbit camera at the three.js origin, so
        the scene root ``/meshcat`` is translated by -p_world_target (a world point p
        is drawn at p - p_world_target) and the camera, which sits in a frame rotated
        +90 deg about x under ``/Cameras/default`` (three.js y up = world z up), is
        placed at p_world_camera - p_world_target.

        Raises:
            InvalidInputError: Non-finite or coincident points.
        """
        t = _point(p_world_target, "p_world_target")
        c = _point(p_world_camera, "p_world_camera")
        if np.linalg.norm(c - t) < 1e-6:
            raise InvalidInputError("the camera must not sit on its target", name="p_world_camera")
        M = np.eye(4)
        M[:3, 3] = -t
        self.vis.set_transform(M)
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        d = c - t
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(d[0]), float(d[2]), float(-d[1])])
        self.camera = (t, c)

    def project(self, p_world: npt.ArrayLike, width: int, height: int) -> FloatArray:
        """Pixel coordinates of world points in a ``width`` x ``height`` view of the page.

        The model of meshcat's camera set by :meth:`look_at`: a three.js perspective
        camera (vertical field of view 75 deg, aspect width/height) with world z up.

        Args:
            p_world: Points in the world frame [m], shape (3,) or (N, 3).
            width, height: Size of the rendered page [px].

        Returns:
            (u, v) [px] from the top-left corner, u to the right, v down; (2,) or (N, 2).
            Points behind the camera get NaN.

        Raises:
            InvalidInputError: No camera has been placed yet, or bad points.
        """
        if self.camera is None:
            raise InvalidInputError("no camera yet: call look_at, frame_camera or show first",
                                    name="camera")
        P, batched = _validate.vectors(p_world, "p_world", 3)
        t, c = self.camera
        f = (t - c) / np.linalg.norm(t - c)
        r = np.cross(f, [0.0, 0.0, 1.0])
        if np.linalg.norm(r) < 1e-9:
            r = np.cross(f, [0.0, 1.0, 0.0])
        r /= np.linalg.norm(r)
        up = np.cross(r, f)
        d = P - c
        x, y, z = d @ r, d @ up, d @ f
        tan_half = math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            zz = np.where(z > 1e-9, z, np.nan)
            u = (x / (zz * tan_half * width / height) + 1.0) * 0.5 * width
            v = (1.0 - y / (zz * tan_half)) * 0.5 * height
        out = np.stack([u, v], axis=1)
        return out if batched else out[0]

    def frame_camera(self, extra_points: Sequence[FloatArray] = (), *,
                     direction: npt.ArrayLike | None = None, margin: float = 1.0) -> None:
        """Aim the camera so that the arm (and ``extra_points``) fill the view.

        Args:
            extra_points: More world points [m] to keep in view (e.g. the head target);
                the only ones when no configuration is displayed.
            direction: World direction from the scene centre to the camera; default: in
                front of the arm and more to its outer side, from above (right arm: +x, -y, +z).
            margin: Distance factor over the tightest fit (> 1 leaves a border).
        """
        from exo_ctrl.kinematics import forward_kinematics

        pts_list = [np.asarray(x, dtype=np.float64) for x in extra_points]
        if self.q is not None:
            p = self._swivel_parts(self.q)
            tool = forward_kinematics(self.arm, self.q, data=self._data)[:3, 3]
            pts_list += [p["S"], p["E"], p["W"], tool]
        if not pts_list:
            raise InvalidInputError("nothing to frame: display a configuration or give points",
                                    name="extra_points")
        pts = np.array(pts_list)
        center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        radius = max(float(np.max(np.linalg.norm(pts - center, axis=1))), 0.1) + 0.06
        if direction is None:
            up = -np.asarray(self.arm.down)
            front = np.array([1.0, 0.0, 0.0]) - up[0] * up
            if np.linalg.norm(front) < 1e-6:
                front = np.array([0.0, 1.0, 0.0]) - up[1] * up
            front /= np.linalg.norm(front)
            left = np.cross(up, front)
            outer = -left if self.arm.side == "right" else left
            d = 0.6 * front + 1.0 * outer + 0.5 * up
        else:
            d = _validate.unit_vector(direction, "direction")
        d = d / np.linalg.norm(d)
        dist = margin * radius / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)
        self.look_at(center, center + dist * d)

    # -- trajectories

    def play(self, q: npt.ArrayLike | None, *, t: npt.ArrayLike | None = None,
             dt: float | None = None, fps: float = 30.0,
             markers: Mapping[str, npt.ArrayLike] | None = None,
             marker_offset: npt.ArrayLike = (0.0, 0.0, 0.0),
             chain: Sequence[str] = ("shoulder", "elbow", "wrist"),
             p_world_target: npt.ArrayLike | None = None, ellipsoid: bool = True,
             repetitions: int = 1, play: bool = True, progress: bool = False) -> int:
        """Play a trajectory as a meshcat animation (kept in the static page).

        With ``q``, the arm, the shoulder-wrist axis, the elbow circle with phi = 0 and
        the current elbow, the tool frame, the ellipsoid and the head target vector
        follow q; measured joint centres (``markers``) are drawn beside the model as
        spheres, those named in ``chain`` joined in that order. Without ``q`` (measured
        joint centres only) the arm is hidden and the axis, circle, swivel and head
        target are drawn from the markers ``shoulder``, ``elbow`` and ``wrist`` (circle
        of the measured segment lengths, their median over the recording). The
        trajectory is resampled at ``fps`` (linear in time); gaps (rows of q or markers
        with NaN) are bridged linearly for display.

        Args:
            q: Joint positions [rad], shape (T, 7), T >= 1; NaN rows are bridged. None:
                play the markers only.
            t: Sample times [s], (T,), strictly increasing; or give ``dt``.
            dt: Sample period [s] (when ``t`` is None; default 1/fps).
            fps: Animation frame rate [Hz].
            markers: Measured points [m] by name (e.g. shoulder, elbow, wrist), each (T, 3).
            marker_offset: Shift [m] (3,) added to the markers so they sit beside the model.
            chain: Marker names joined by segments, in order (missing names are skipped).
            p_world_target: Head target Pm [m], (3,) or (T, 3), or None (shifted by
                ``marker_offset`` too when there is no q).
            ellipsoid: Animate the wrist ellipsoid (needs q).
            repetitions: How many times the animation plays.
            play: Start playing when the page opens.
            progress: Show a tqdm progress bar over the frames.

        Returns:
            The number of animation frames.

        Raises:
            InvalidInputError: Bad shapes, inf in q, q or a marker without any finite row,
                non-finite or non-increasing t, no q and not the three joint-centre markers.
        """
        _, mg, animation, _ = _meshcat()
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform
        from tqdm import tqdm

        from exo_ctrl.kinematics import forward_kinematics

        qs: FloatArray | None = None
        if q is not None:
            qs = _validate.as_float_array(q, "q")
            if qs.ndim == 1:
                qs = qs[None]
            if qs.ndim != 2 or qs.shape[1] != 7 or qs.shape[0] < 1:
                raise InvalidInputError(f"q must have shape (T, 7), got {qs.shape}", name="q",
                                        value=q)
            if np.any(np.isinf(qs)):
                raise InvalidInputError("q must not contain inf", name="q")
            T = qs.shape[0]
        else:
            need = ("shoulder", "elbow", "wrist")
            if markers is None or any(k not in markers for k in need):
                raise InvalidInputError("without q, markers must hold 'shoulder', 'elbow' and "
                                        f"'wrist' (T, 3); got {sorted(markers or {})}",
                                        name="markers")
            T = int(np.shape(markers["wrist"])[0]) if np.ndim(markers["wrist"]) == 2 else 0
            if T < 1:
                raise InvalidInputError("markers['wrist'] must have shape (T, 3) with T >= 1",
                                        name="markers")
        rate = _validate.positive_length(fps, "fps")
        if t is None:
            period = 1.0 / rate if dt is None else _validate.positive_length(dt, "dt")
            times = period * np.arange(T)
        else:
            times = _validate.as_float_array(t, "t")
            if times.shape != (T,):
                raise InvalidInputError(f"t must have shape ({T},), got {times.shape}", name="t")
            _validate.check_finite(times, "t")
            if T > 1 and np.any(np.diff(times) <= 0):
                raise InvalidInputError("t must be strictly increasing", name="t")
        n_frames = max(1, int(math.floor((times[-1] - times[0]) * rate + 1e-9)) + 1)
        tf = times[0] + np.arange(n_frames) / rate

        def bridge(x: FloatArray, name: str) -> FloatArray:
            """Resample (T, d) at the frame times, bridging NaN rows linearly."""
            ok = np.all(np.isfinite(x), axis=1)
            if not np.any(ok):
                raise InvalidInputError(f"{name} has no finite row", name=name)
            if T == 1:
                return np.repeat(x[:1], n_frames, axis=0)
            return np.stack([np.interp(tf, times[ok], x[ok, j]) for j in range(x.shape[1])], 1)

        qf = None if qs is None else bridge(qs, "q")
        mk: dict[str, FloatArray] = {}
        offset = _point(marker_offset, "marker_offset")
        for name, val in (markers or {}).items():
            arr = _validate.as_float_array(val, f"markers[{name!r}]")
            if arr.shape != (T, 3):
                raise InvalidInputError(f"markers[{name!r}] must have shape ({T}, 3), got "
                                        f"{arr.shape}", name="markers")
            if np.any(np.isinf(arr)):
                raise InvalidInputError(f"markers[{name!r}] must not contain inf", name="markers")
            if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(name)):
                raise InvalidInputError(f"marker name {name!r} must be letters, digits, _ . -",
                                        name="markers")
            mk[str(name)] = bridge(arr, f"markers[{name!r}]") + offset
        target: FloatArray | None = None
        if p_world_target is not None:
            tg = _validate.as_float_array(p_world_target, "p_world_target")
            if tg.shape == (3,):
                tg = np.broadcast_to(tg, (T, 3))
            if tg.shape != (T, 3):
                raise InvalidInputError(f"p_world_target must be (3,) or ({T}, 3), got "
                                        f"{tg.shape}", name="p_world_target")
            _validate.check_finite(tg, "p_world_target")
            target = bridge(np.array(tg), "p_world_target") + (0.0 if qf is not None else offset)
        reps = int(repetitions)
        if reps < 1:
            raise InvalidInputError(f"repetitions must be >= 1, got {repetitions!r}",
                                    name="repetitions")
        lengths = None
        if qf is None:
            lengths = (float(np.median(np.linalg.norm(mk["elbow"] - mk["shoulder"], axis=1))),
                       float(np.median(np.linalg.norm(mk["wrist"] - mk["elbow"], axis=1))))

        def parts(k: int) -> dict[str, Any]:
            if qf is not None:
                return self._swivel_parts(qf[k])
            return self._parts_from_points(mk["shoulder"][k], mk["elbow"][k], mk["wrist"][k],
                                           lengths)

        # Static scene at the first frame (what the page shows before it plays).
        self.clear_overlays()
        self.show_ghosts(np.zeros((0, 7)))
        if qf is not None:
            self.display(qf[0])
            self.draw_tool_frame()
            if ellipsoid:
                self.draw_ellipsoid()
        else:
            self.q = None
        self.vis[ARM_NODE].set_property("visible", qf is not None)
        self._draw_swivel_parts(parts(0))
        if target is not None:
            self._draw_head_target_parts(parts(0), target[0])
        names = list(mk)
        links = [(a, b) for a, b in zip(chain, chain[1:], strict=False) if a in mk and b in mk]
        for name in names:
            ball = np.eye(4)
            ball[:3, 3] = mk[name][0]
            self._set(f"{MARKER_NODE}/{name}", mg.Sphere(MARKER_RADIUS), MARKER_RGBA, ball)
        for a, b in links:
            self._set(f"{MARKER_NODE}/{a}-{b}", mg.Cylinder(1.0, AXIS_RADIUS * 1.5), MARKER_RGBA,
                      segment_matrix(mk[a][0], mk[b][0]))

        anim = animation.Animation(default_framerate=rate)
        model, data = self.arm.model, self._data
        gdata = self.geometry.createData()
        base = f"{OVERLAY_NODE}/swivel"
        seen: list[FloatArray] = []
        for k in tqdm(range(n_frames), desc="frames", unit="frame", disable=not progress):
            fv = anim.at_frame(self.vis, k)

            def put(path: str, M: FloatArray, fv: Any = fv) -> None:
                pos, quat, scale = _trs(M)
                node = fv[path]
                node.set_property("position", "vector3", pos)
                node.set_property("quaternion", "quaternion", quat)
                node.set_property("scale", "vector3", scale)

            p = parts(k)
            if qf is not None:
                pin.forwardKinematics(model, data, qf[k])
                pin.updateGeometryPlacements(model, data, self.geometry, gdata)
                for gid, g in enumerate(self.geometry.geometryObjects):
                    M = applyScalingOnHomegeneousTransform(gdata.oMg[gid].homogeneous,
                                                           g.meshScale)
                    put(self._viz.getViewerNodeName(g, pin.GeometryType.VISUAL), M)
                T_tool = forward_kinematics(self.arm, qf[k], data=data)
                put(f"{OVERLAY_NODE}/tool_frame", T_tool)
                if ellipsoid:
                    put(f"{OVERLAY_NODE}/ellipsoid", self._ellipsoid_matrix(qf[k]))
                seen.append(T_tool[:3, 3])
            put(f"{OVERLAY_NODE}/shoulder_wrist_axis", segment_matrix(p["S"], p["W"]))
            put(base, p["M"])
            put(f"{base}/current", _rot_z(p["phi"]))
            if target is not None:
                ball = np.eye(4)
                ball[:3, 3] = target[k]
                put(f"{OVERLAY_NODE}/head_target", ball)
                shaft, head = self._arrow_matrices(p["W"], target[k])
                put(f"{OVERLAY_NODE}/target_vector/shaft", shaft)
                put(f"{OVERLAY_NODE}/target_vector/head", head)
                put(f"{base}/reference", _rot_z(self._reference_swivel(p, target[k])))
            for name in names:
                ball = np.eye(4)
                ball[:3, 3] = mk[name][k]
                put(f"{MARKER_NODE}/{name}", ball)
            for a, b in links:
                put(f"{MARKER_NODE}/{a}-{b}", segment_matrix(mk[a][k], mk[b][k]))
            seen.extend([p["S"], p["E"], p["W"]])
        self.vis.set_animation(anim, play=play, repetitions=reps)
        for m in mk.values():
            seen.extend([m.min(axis=0), m.max(axis=0)])
        if target is not None:
            seen.extend([target.min(axis=0), target.max(axis=0)])
        self.frame_camera(extra_points=[np.min(seen, axis=0), np.max(seen, axis=0)])
        return n_frames

