"""Tests of the meshcat arm viewer: scene against Pinocchio, pages, server, real browser."""

from __future__ import annotations

import math
import re
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl.exceptions import InvalidInputError, OptionalDependencyError, ViewerError
from exo_ctrl.viz import (
    ARM_RGBA,
    CIRCLE_RGBA,
    GHOST_SHRINK,
    TARGET_RGBA,
    ArmViewer,
    SceneRecorder,
    _LoopbackServer,
    arm_geometry,
    page_commands,
)
from exo_ctrl.viz.screenshot import CHROMIUM_ENV, find_chromium, screenshot_page

ROOT = "/meshcat"


# --- reading a page back --------------------------------------------------------


def _matrix(cmd: dict) -> np.ndarray:
    return np.array(cmd["matrix"], dtype=np.float64).reshape(4, 4).T


class Scene:
    """The scene a static page rebuilds: objects, transforms and the animation, by path."""

    def __init__(self, html: str) -> None:
        self.objects: dict[str, dict] = {}
        self.matrices: dict[str, np.ndarray] = {}
        self.properties: dict[str, dict] = {}
        self.animation: list | None = None
        for cmd in page_commands(html):
            path = cmd["path"]
            if cmd["type"] == "set_object":
                self.objects[path] = cmd["object"]
            elif cmd["type"] == "set_transform":
                self.matrices[path] = _matrix(cmd)
            elif cmd["type"] == "set_property":
                self.properties.setdefault(path, {})[cmd["property"]] = cmd["value"]
            elif cmd["type"] == "set_animation":
                self.animation = cmd["animations"]

    def world(self, path: str) -> np.ndarray:
        """Pose of ``path`` in the world: the product of its ancestors' transforms below /meshcat.

        The root /meshcat itself only shifts the whole scene for the camera (checked apart).
        """
        parts = path.strip("/").split("/")
        assert parts[0] == "meshcat"
        M = np.eye(4)
        for k in range(2, len(parts) + 1):
            M = M @ self.matrices.get("/" + "/".join(parts[:k]), np.eye(4))
        return M


def _point(M: np.ndarray, p: tuple[float, float, float]) -> np.ndarray:
    return (M @ np.array([*p, 1.0]))[:3]


def _frames(arm: exo_ctrl.Arm, q: np.ndarray) -> dict[str, np.ndarray]:
    """S, E, W and the tool pose from Pinocchio's frame placements (independent of viz)."""
    model = arm.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    out = {k: np.array(data.oMf[arm.frame_id(f)].translation) for k, f in
           (("S", "shoulder_center"), ("E", "elbow_center"), ("W", "wrist_center"))}
    out["T_tool"] = np.array(data.oMf[arm.tool_frame_id].homogeneous)
    return out


def _viewer_at(arm: exo_ctrl.Arm, q: np.ndarray, **kw) -> tuple[ArmViewer, Scene]:
    viewer = ArmViewer(arm)
    viewer.show(q, **kw)
    return viewer, Scene(viewer.static_html())


# --- scene contents ----------------------------------------------------------------


def test_page_holds_every_object_of_the_scene(arm, rng):
    """The static page defines the arm's visuals and cuffs, the ghosts and every overlay."""
    q, *others = arm.random_configurations(3, rng)
    Pm = arm.p_world_shoulder + np.array([-0.05, 0.15, 0.25])
    viewer, scene = _viewer_at(arm, q, ghosts=np.array(others), p_world_target=Pm,
                               swivel_intervals=[(-1.0, 0.3), (2.5, -2.8)])
    names = [g.name for g in viewer.geometry.geometryObjects]
    assert {"upper_arm_cuff", "forearm_cuff"} <= set(names)
    assert len(names) == arm.visual_model.ngeoms + 2
    for name in names:
        assert f"{ROOT}/arm/visuals/{name}" in scene.objects
        for k in range(2):
            assert f"{ROOT}/ghosts/{k}/visuals/{name}" in scene.objects
    for path in ("overlays/shoulder_wrist_axis", "overlays/swivel/circle",
                 "overlays/swivel/zero/ball", "overlays/swivel/current/ball",
                 "overlays/swivel/feasible/0", "overlays/swivel/feasible/1",
                 "overlays/swivel/reference/ball",
                 "overlays/head_target", "overlays/target_vector/shaft",
                 "overlays/target_vector/head", "overlays/ellipsoid",
                 "overlays/tool_frame/x", "overlays/tool_frame/y", "overlays/tool_frame/z"):
        assert f"{ROOT}/{path}" in scene.objects, path


def test_page_is_self_contained(arm):
    """The page inlines the viewer script and loads nothing: no src/href, no URL but XML's."""
    viewer, _ = _viewer_at(arm, arm.neutral())
    html = viewer.static_html()
    assert "MeshCat.Viewer" in html and len(html) > 500_000
    assert not re.search(r"""(src|href)\s*=\s*["'][^"']""", html)
    urls = set(re.findall(r"(?:https?|wss?)://[^\s\"'<>)]+", html))
    # The XHTML namespace name, and the template of the viewer's websocket connect(),
    # which a static page never calls.
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}, urls


def test_arm_colour_is_the_urdf_segment_colour(arm):
    """The arm's segments are drawn in ARM_RGBA, the URDF's blue; ghosts are translucent."""
    q = arm.neutral()
    _, scene = _viewer_at(arm, q, ghosts=q[None] + 0.2)
    obj = scene.objects[f"{ROOT}/arm/visuals/upper_arm_0"]
    colour = obj["materials"][0]["color"]
    channels = [(colour >> 16) & 255, (colour >> 8) & 255, colour & 255]
    np.testing.assert_allclose(channels, 255 * np.array(ARM_RGBA[:3]), atol=1.0)
    ghost = scene.objects[f"{ROOT}/ghosts/0/visuals/upper_arm_0"]["materials"][0]
    assert ghost["transparent"] and ghost["opacity"] < 0.5
    G = scene.world(f"{ROOT}/ghosts/0/visuals/upper_arm_0")[:3, :3]
    np.testing.assert_allclose(np.linalg.norm(G, axis=0), GHOST_SHRINK, atol=1e-9)


def test_drawing_into_a_given_meshcat_visualizer(arm):
    """With viewer=..., every command reaches that visualizer and is also recorded."""
    import meshcat

    outer = SceneRecorder()
    viewer = ArmViewer(arm, viewer=meshcat.Visualizer(window=outer))
    viewer.show(arm.neutral(), p_world_target=[0.0, 0.1, 0.3])
    mine = Scene(viewer.static_html())
    theirs = Scene(outer.static_html())
    assert mine.objects.keys() == theirs.objects.keys()
    assert f"{ROOT}/overlays/head_target" in theirs.objects
    for path, M in mine.matrices.items():
        np.testing.assert_array_equal(theirs.matrices[path], M)


@pytest.mark.parametrize("which", ["arm", "other_arm"])
def test_elbow_circle_and_swivel_marks_match_pinocchio(which, request, rng):
    """Circle points lie at U from S, L from W; 'current' is Pinocchio's elbow; 'zero' is lowest."""
    arm = request.getfixturevalue(which)
    U, L = arm.upper_arm_length, arm.forearm_length
    for q in arm.random_configurations(4, rng):
        f = _frames(arm, q)
        viewer, scene = _viewer_at(arm, q)
        M = scene.world(f"{ROOT}/overlays/swivel")
        ts = np.linspace(-math.pi, math.pi, 721)
        pts = np.array([_point(M, (math.cos(t), math.sin(t), 0.0)) for t in ts])
        np.testing.assert_allclose(np.linalg.norm(pts - f["S"], axis=1), U, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(pts - f["W"], axis=1), L, atol=1e-9)
        current = _point(scene.world(f"{ROOT}/overlays/swivel/current"), (1.0, 0.0, 0.0))
        np.testing.assert_allclose(current, f["E"], atol=1e-9)
        zero = _point(scene.world(f"{ROOT}/overlays/swivel/zero"), (1.0, 0.0, 0.0))
        lowest = pts[np.argmax(pts @ arm.down)]
        assert np.linalg.norm(zero - lowest) < U * math.radians(0.5) + 1e-9
        assert zero @ arm.down >= (pts @ arm.down).max() - 1e-12


def test_stretched_arm_along_down_gives_a_finite_scene(arm):
    """q = 0 (arm straight down: R = 0, n along down) draws without NaN or a singular matrix."""
    _, scene = _viewer_at(arm, np.zeros(7), p_world_target=[0.0, 0.1, 0.3], ellipsoid=True)
    assert scene.matrices
    for path, M in scene.matrices.items():
        assert np.all(np.isfinite(M)), path
    M = scene.world(f"{ROOT}/overlays/swivel")
    assert np.linalg.norm(M[:3, 0]) < 1e-6  # zero radius: the circle collapses on its centre


def test_axis_target_vector_and_tool_frame_match_pinocchio(arm, rng):
    """The S-W axis joins Pinocchio's S and W; the arrow runs W to Pm; the triad is the tool."""
    q = arm.random_configurations(1, rng)[0]
    Pm = np.array([-0.1, 0.2, 0.3])
    f = _frames(arm, q)
    _, scene = _viewer_at(arm, q, p_world_target=Pm)
    A = scene.world(f"{ROOT}/overlays/shoulder_wrist_axis")
    ends = [_point(A, (0.0, -0.5, 0.0)), _point(A, (0.0, 0.5, 0.0))]
    np.testing.assert_allclose(ends[0], f["S"], atol=1e-9)
    np.testing.assert_allclose(ends[1], f["W"], atol=1e-9)
    shaft = scene.world(f"{ROOT}/overlays/target_vector/shaft")
    head = scene.world(f"{ROOT}/overlays/target_vector/head")
    np.testing.assert_allclose(_point(shaft, (0.0, -0.5, 0.0)), f["W"], atol=1e-9)
    np.testing.assert_allclose(_point(shaft, (0.0, 0.5, 0.0)), _point(head, (0.0, -0.5, 0.0)),
                               atol=1e-9)
    np.testing.assert_allclose(_point(head, (0.0, 0.5, 0.0)), Pm, atol=1e-9)
    np.testing.assert_allclose(scene.world(f"{ROOT}/overlays/head_target")[:3, 3], Pm, atol=1e-12)
    np.testing.assert_allclose(scene.world(f"{ROOT}/overlays/tool_frame"), f["T_tool"], atol=1e-9)


def test_reference_elbow_plane_contains_the_head_target(arm, rng):
    """The phi_ref mark is an elbow on the circle whose plane (S, E, W) contains Pm (Eq. 28)."""
    for q in arm.random_configurations(4, rng):
        Pm = arm.p_world_shoulder + rng.uniform([-0.2, 0.0, 0.1], [0.1, 0.3, 0.4])
        f = _frames(arm, q)
        _, scene = _viewer_at(arm, q, p_world_target=Pm)
        E_ref = _point(scene.world(f"{ROOT}/overlays/swivel/reference"), (1.0, 0.0, 0.0))
        assert abs(np.linalg.norm(E_ref - f["S"]) - arm.upper_arm_length) < 1e-9
        assert abs(np.linalg.norm(E_ref - f["W"]) - arm.forearm_length) < 1e-9
        normal = np.cross(E_ref - f["S"], f["W"] - f["S"])
        dist = abs(normal @ (Pm - f["S"])) / np.linalg.norm(normal)
        assert dist < 1e-9, f"Pm is {dist:.2e} m off the plane of S, E_ref, W"


def test_ellipsoid_is_the_wrist_jacobian_image_of_the_unit_ball(arm, rng):
    """The drawn ellipsoid's matrix A satisfies A A^T = s^2 J J^T (J: Pinocchio wrist Jacobian)."""
    for q in arm.random_configurations(3, rng):
        viewer, scene = _viewer_at(arm, q)
        M = scene.world(f"{ROOT}/overlays/ellipsoid")
        data = arm.model.createData()
        J = pin.computeFrameJacobian(arm.model, data, q, arm.frame_id("wrist_center"),
                                     pin.LOCAL_WORLD_ALIGNED)[:3]
        s = viewer.ellipsoid_scale
        np.testing.assert_allclose(M[:3, :3] @ M[:3, :3].T, s * s * J @ J.T, atol=1e-10)
        np.testing.assert_allclose(M[:3, 3], _frames(arm, q)["W"], atol=1e-9)


def test_arm_visuals_follow_pinocchio_geometry_placements(arm, rng):
    """Each arm visual node's pose is the geometry placement Pinocchio computes at q."""
    q = arm.random_configurations(1, rng)[0]
    viewer, scene = _viewer_at(arm, q)
    model, data = arm.model, arm.model.createData()
    gdata = viewer.geometry.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, viewer.geometry, gdata)
    for gid, g in enumerate(viewer.geometry.geometryObjects):
        M = scene.world(f"{ROOT}/arm/visuals/{g.name}")
        np.testing.assert_allclose(M[:3, 3], gdata.oMg[gid].translation, atol=1e-9)


def test_primitive_segments_join_the_joint_centres_without_urdf_visuals(other_arm, rng):
    """An arm without visuals gets cylinders whose ends are S-E and E-W at any q."""
    assert other_arm.visual_model is None or other_arm.visual_model.ngeoms == 0
    geom = arm_geometry(other_arm)
    names = [g.name for g in geom.geometryObjects]
    assert {"upper_arm_segment", "forearm_segment", "shoulder_ball", "wrist_ball"} <= set(names)
    model, data = other_arm.model, other_arm.model.createData()
    gdata = geom.createData()
    for q in other_arm.random_configurations(5, rng):
        f = _frames(other_arm, q)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        for name, a, b in (("upper_arm_segment", "S", "E"), ("forearm_segment", "E", "W")):
            gid = geom.getGeometryId(name)
            M = gdata.oMg[gid]
            h = geom.geometryObjects[gid].geometry.halfLength
            ends = sorted([M.act(np.array([0.0, 0.0, -h])), M.act(np.array([0.0, 0.0, h]))],
                          key=lambda p: np.linalg.norm(p - f[a]))
            np.testing.assert_allclose(ends[0], f[a], atol=1e-9)
            np.testing.assert_allclose(ends[1], f[b], atol=1e-9)
    viewer = ArmViewer(other_arm)
    viewer.show(other_arm.neutral())
    scene = Scene(viewer.static_html())
    assert f"{ROOT}/arm/visuals/forearm_segment" in scene.objects


def test_trajectory_animation_tracks_swivel_and_markers(arm, rng):
    """Animation: 'current' turns by Pinocchio's swivel per sample; markers shift by the offset."""
    n = 8
    q = arm.neutral() + np.cumsum(rng.normal(0.0, 0.05, (n, 7)), axis=0)
    t = 0.1 * np.arange(n)
    c = exo_ctrl.joint_centers(arm, q)
    elbow = c.elbow.copy()
    elbow[3] = np.nan  # a gap, bridged linearly for display
    offset = np.array([0.0, -0.3, 0.0])
    viewer = ArmViewer(arm)
    frames = viewer.play(q, t=t, fps=10.0, markers={"shoulder": c.shoulder, "elbow": elbow,
                                                    "wrist": c.wrist}, marker_offset=offset,
                         p_world_target=[0.0, 0.1, 0.3])
    assert frames == n
    scene = Scene(viewer.static_html())
    clips = {a["path"]: a["clip"] for a in scene.animation}
    tracks = {tr["name"]: tr["keys"] for tr in clips[f"{ROOT}/overlays/swivel/current"]["tracks"]}
    assert [k["time"] for k in tracks[".quaternion"]] == list(range(n))
    for k in range(n):
        f = _frames(arm, q[k])
        phi = exo_ctrl.swivel_from_points(f["S"], f["E"], f["W"], arm.down)
        x, y, z, w = tracks[".quaternion"][k]["value"]
        assert abs(x) < 1e-9 and abs(y) < 1e-9
        assert abs(math.remainder(2.0 * math.atan2(z, w) - phi, 2.0 * math.pi)) < 1e-9
    mt = {tr["name"]: tr["keys"] for tr in clips[f"{ROOT}/markers/elbow"]["tracks"]}
    pos = np.array([k["value"] for k in mt[".position"]])
    np.testing.assert_allclose(pos[[0, 1, 2, 4, 5]], c.elbow[[0, 1, 2, 4, 5]] + offset,
                               atol=1e-9)
    np.testing.assert_allclose(pos[3], 0.5 * (c.elbow[2] + c.elbow[4]) + offset, atol=1e-9)
    assert f"{ROOT}/markers/shoulder-elbow" in scene.objects
    assert f"{ROOT}/arm/visuals/forearm_0" in clips


def test_trajectory_bridges_nan_rows_and_joins_only_the_chain(arm, rng):
    """A NaN row of q is shown as the mean of its neighbours; only chain markers get segments."""
    q = arm.neutral() + rng.normal(0.0, 0.1, (5, 7))
    q_nan = q.copy()
    q_nan[2] = np.nan
    c = exo_ctrl.joint_centers(arm, q)
    viewer = ArmViewer(arm)
    viewer.play(q_nan, dt=0.1, fps=10.0, markers={"elbow": c.elbow, "wrist": c.wrist,
                                                  "chest": c.shoulder + 0.2})
    scene = Scene(viewer.static_html())
    clips = {a["path"]: a["clip"] for a in scene.animation}
    keys = {tr["name"]: tr["keys"] for tr in clips[f"{ROOT}/overlays/swivel/current"]["tracks"]}
    x, y, z, w = keys[".quaternion"][2]["value"]
    mid = 0.5 * (q[1] + q[3])
    assert abs(math.remainder(2.0 * math.atan2(z, w) - float(exo_ctrl.swivel_angle(arm, mid)),
                              2.0 * math.pi)) < 1e-9
    assert f"{ROOT}/markers/elbow-wrist" in scene.objects
    assert f"{ROOT}/markers/chest" in scene.objects
    assert not any("chest-" in p or "-chest" in p for p in scene.objects)


def test_markers_only_playback_draws_the_swivel_of_the_measured_centres(arm, rng):
    """Without q the arm is hidden; the circle and swivel come from the measured S, E, W."""
    q = arm.neutral() + np.cumsum(rng.normal(0.0, 0.08, (6, 7)), axis=0)
    c = exo_ctrl.joint_centers(arm, q)
    offset = np.array([0.0, -0.3, 0.0])
    viewer = ArmViewer(arm)
    viewer.play(None, dt=0.1, fps=10.0, marker_offset=offset,
                markers={"shoulder": c.shoulder, "elbow": c.elbow, "wrist": c.wrist})
    scene = Scene(viewer.static_html())
    assert scene.properties[f"{ROOT}/arm"]["visible"] is False
    S0, W0 = c.shoulder[0] + offset, c.wrist[0] + offset
    M = scene.world(f"{ROOT}/overlays/swivel")
    ring = np.array([_point(M, (math.cos(a), math.sin(a), 0.0)) for a in np.linspace(0, 6, 13)])
    np.testing.assert_allclose(np.linalg.norm(ring - S0, axis=1), arm.upper_arm_length, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ring - W0, axis=1), arm.forearm_length, atol=1e-9)
    clips = {a["path"]: a["clip"] for a in scene.animation}
    keys = {tr["name"]: tr["keys"] for tr in clips[f"{ROOT}/overlays/swivel/current"]["tracks"]}
    for k in range(6):
        x, y, z, w = keys[".quaternion"][k]["value"]
        phi = float(exo_ctrl.swivel_angle(arm, q[k]))
        assert abs(math.remainder(2.0 * math.atan2(z, w) - phi, 2.0 * math.pi)) < 1e-9
    assert not any(p.startswith(f"{ROOT}/arm/") for p in clips)
    viewer.show(q[0])  # showing a configuration afterwards brings the arm back
    assert Scene(viewer.static_html()).properties[f"{ROOT}/arm"]["visible"] is True


def test_root_shift_and_projection_agree(arm):
    """/meshcat is shifted by -target and project() puts the target at the image centre."""
    viewer, scene = _viewer_at(arm, arm.neutral())
    target, cam = viewer.camera
    np.testing.assert_allclose(scene.matrices[ROOT][:3, 3], -target, atol=1e-12)
    pos = scene.properties["/Cameras/default/rotated/<object>"]["position"]
    d = cam - target
    np.testing.assert_allclose(pos, [d[0], d[2], -d[1]], atol=1e-12)
    np.testing.assert_allclose(viewer.project(target, 800, 600), [400.0, 300.0], atol=1e-9)
    assert np.all(np.isnan(viewer.project(cam + (cam - target), 800, 600)))


# --- errors ------------------------------------------------------------------------


def test_bad_inputs_raise_invalid_input(arm):
    """Wrong shapes, NaN, missing configuration, bad labels, bad timings raise InvalidInputError."""
    viewer = ArmViewer(arm)
    q = arm.neutral()
    with pytest.raises(InvalidInputError, match="no configuration"):
        viewer.draw_swivel()
    with pytest.raises(InvalidInputError, match="shape"):
        viewer.display(np.zeros(6))
    with pytest.raises(InvalidInputError, match="finite"):
        viewer.display(np.full(7, np.nan))
    viewer.display(q)
    with pytest.raises(InvalidInputError, match="finite"):
        viewer.draw_head_target([0.0, np.inf, 0.0])
    with pytest.raises(InvalidInputError, match="labels"):
        viewer.show_ghosts(np.zeros((2, 7)), labels=["a"])
    with pytest.raises(InvalidInputError, match=r"\(k, 7\)"):
        viewer.show_ghosts(np.zeros((2, 6)))
    with pytest.raises(InvalidInputError, match="lo, hi"):
        viewer.draw_feasible_arcs([(0.0, 1.0, 2.0)])
    with pytest.raises(InvalidInputError, match="one Ellipsoid"):
        viewer.draw_ellipsoid(ellipsoid=object())
    with pytest.raises(InvalidInputError, match="camera"):
        viewer.look_at([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="increasing"):
        viewer.play(np.zeros((3, 7)), t=[0.0, 0.2, 0.1])
    with pytest.raises(InvalidInputError, match="no finite row"):
        viewer.play(np.zeros((2, 7)), markers={"elbow": np.full((2, 3), np.nan)})
    with pytest.raises(InvalidInputError, match="no finite row"):
        viewer.play(np.full((2, 7), np.nan))
    with pytest.raises(InvalidInputError, match="without q, markers must hold"):
        viewer.play(None, markers={"elbow": np.zeros((2, 3))})
    with pytest.raises(InvalidInputError, match="repetitions"):
        viewer.play(np.zeros((2, 7)), repetitions=0)
    with pytest.raises(InvalidInputError, match="no meshcat scene"):
        page_commands("<html><body>nothing</body></html>")
    with pytest.raises(InvalidInputError, match="no camera"):
        ArmViewer(arm).project([0.0, 0.0, 0.0], 10, 10)


def test_missing_meshcat_gives_install_hint(arm, monkeypatch):
    """Without meshcat the viewer raises OptionalDependencyError naming the pip command."""
    for name in [m for m in sys.modules if m == "meshcat" or m.startswith("meshcat.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(OptionalDependencyError, match="pip install") as info:
        ArmViewer(arm)
    assert info.value.package == "meshcat"


def test_screenshot_errors(tmp_path, monkeypatch):
    """A missing page, a missing browser and a failing browser each raise their own error."""
    page = tmp_path / "p.html"
    with pytest.raises(InvalidInputError, match="does not exist"):
        screenshot_page(page, tmp_path / "p.png", chromium="/bin/true")
    page.write_text("<html></html>")
    monkeypatch.setenv(CHROMIUM_ENV, str(tmp_path / "no-such-browser"))
    assert find_chromium() is None
    with pytest.raises(OptionalDependencyError, match="apt-get install -y chromium"):
        screenshot_page(page, tmp_path / "p.png")
    with pytest.raises(ViewerError, match="status 1"):
        screenshot_page(page, tmp_path / "p.png", chromium="/bin/false")


def test_server_that_does_not_start_in_time_raises():
    """A server not up within its start timeout raises ViewerError (and is stopped)."""
    with pytest.raises(ViewerError, match="did not start"):
        _LoopbackServer(timeout_s=0.0)


# --- live server ---------------------------------------------------------------------


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of sockets listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        p = Path(table)
        if not p.exists():
            continue
        for line in p.read_text().splitlines()[1:]:
            fields = line.split()
            addr, hexport = fields[1].split(":")
            if int(hexport, 16) == port and fields[3] == "0A":
                out.append(addr)
    return out


def test_live_server_listens_on_loopback_only(arm):
    """Both the web and the ZMQ sockets of the live server are bound to 127.0.0.1 only."""
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux /proc/net/tcp to list listening sockets")
    with ArmViewer(arm, serve=True) as viewer:
        viewer.show(arm.neutral())
        url = viewer.url
        assert url is not None and url.startswith("http://127.0.0.1:")
        proc = viewer._server.process
        web_port = int(url.split(":")[2].split("/")[0])
        zmq_port = int(viewer._server.zmq_url.rsplit(":", 1)[1])
        for port in (web_port, zmq_port):
            addrs = _listening(port)
            assert addrs, f"nothing listens on {port}"
            assert set(addrs) == {"0100007F"}, addrs  # 127.0.0.1, little-endian hex
        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200 and b"MeshCat" in resp.read()
        ours = Scene(viewer.static_html())
        assert f"{ROOT}/overlays/swivel/circle" in ours.objects
        # meshcat's own static export (the server's scene) holds the same objects.
        theirs = Scene(viewer.vis.window.get_scene())
        assert theirs.objects.keys() == ours.objects.keys()
    assert proc.poll() is not None


# --- real browser ----------------------------------------------------------------------


def _near(rgb: np.ndarray, rgba: tuple[float, ...], tol: float) -> np.ndarray:
    """Pixels within ``tol`` (0-255 scale) of the colour's hue direction at any shading."""
    c = np.array(rgba[:3]) * 255.0
    x = rgb.astype(np.float64)
    norm = np.linalg.norm(x, axis=-1, keepdims=True) + 1e-9
    cos = (x / norm) @ (c / np.linalg.norm(c))
    return (cos > 1.0 - tol) & (norm[..., 0] > 60.0)


@pytest.fixture(scope="module")
def chromium() -> str:
    """Path of a headless-capable Chromium; skips the browser tests when there is none."""
    path = find_chromium()
    if path is None:
        pytest.skip("no chromium binary found (install Debian's chromium: apt-get install -y "
                    f"chromium, or set {CHROMIUM_ENV}); the real-browser test cannot run")
    return path


def test_browser_renders_arm_circle_and_target_where_projected(arm, chromium, tmp_path):
    """Headless Chromium draws the arm's blue in the arm's projected box, the circle and Pm."""
    from PIL import Image

    q = np.radians([20.0, 30.0, 10.0, 70.0, 0.0, 10.0, 0.0])
    Pm = arm.p_world_shoulder + np.array([-0.05, 0.15, 0.25])
    viewer = ArmViewer(arm)
    viewer.show(q, p_world_target=Pm, ellipsoid=False)
    page = viewer.save_html(tmp_path / "arm.html")
    width, height = 800, 600
    png = screenshot_page(page, tmp_path / "arm.png", width=width, height=height,
                          chromium=chromium)
    rgb = np.asarray(Image.open(png).convert("RGB"))
    assert rgb.shape == (height, width, 3)

    f = _frames(arm, q)
    pts = np.array([f["S"], f["E"], f["W"], f["T_tool"][:3, 3]])
    uv = viewer.project(pts, width, height)
    blue = _near(rgb, ARM_RGBA, 0.02)
    vs, us = np.nonzero(blue)
    assert len(us) > 1500, f"only {len(us)} arm-coloured pixels"
    lo, hi = uv.min(axis=0) - 40, uv.max(axis=0) + 40
    inside = (us >= lo[0]) & (us <= hi[0]) & (vs >= lo[1]) & (vs <= hi[1])
    assert inside.mean() > 0.97, f"{inside.mean():.1%} of arm pixels in the projected box"
    for a, b, frac in ((0, 1, 0.3), (0, 1, 0.8), (1, 2, 0.3)):  # segments, off the cuffs
        p = viewer.project(pts[a] + frac * (pts[b] - pts[a]), width, height)
        d = np.hypot(us - p[0], vs - p[1])
        assert d.min() < 5.0, f"no arm pixel at {frac:.0%} of segment {a}-{b} ({p})"

    circ = exo_ctrl.swivel.elbow_circle(f["S"], f["W"], arm.upper_arm_length, arm.forearm_length,
                                 arm.down)
    ring = viewer.project(circ.elbow(np.linspace(-math.pi, math.pi, 36, endpoint=False)),
                          width, height)
    magenta = _near(rgb, CIRCLE_RGBA, 0.02)
    mv, mu = np.nonzero(magenta)
    assert len(mu) > 300, f"only {len(mu)} circle-coloured pixels"
    hits = [np.hypot(mu - x, mv - y).min() < 6.0 for x, y in ring]
    assert np.mean(hits) > 0.6, f"circle drawn near {np.mean(hits):.0%} of its projected points"
    red = _near(rgb, TARGET_RGBA, 0.02)
    rv, ru = np.nonzero(red)
    x, y = viewer.project(Pm, width, height)
    assert np.hypot(ru - x, rv - y).min() < 4.0, "no head-target pixel at the projected Pm"
