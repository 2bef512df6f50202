"""Meshcat views of an arm, live or as self-contained pages (laid out like pinocchio.visualize).

- :mod:`.viewer`: :class:`ArmViewer`, the arm with the paper's quantities drawn on it;
- :mod:`.scene`: colours and sizes, the in-process scene recording and static pages
  (:class:`SceneRecorder`, :func:`page_commands`), the arm's visual geometry
  (:func:`arm_geometry`);
- :mod:`.server`: the meshcat server on 127.0.0.1 only (``python -m exo_ctrl.viz.server``);
- :mod:`.screenshot`: a page rendered to PNG in headless Chromium.

meshcat is imported lazily; without it, an :class:`~exo_ctrl.exceptions.OptionalDependencyError`
gives the install command.
"""

from __future__ import annotations

from exo_ctrl.viz.scene import (
    ARM_RGBA,
    CIRCLE_RGBA,
    GHOST_SHRINK,
    TARGET_RGBA,
    SceneRecorder,
    arm_geometry,
    page_commands,
)
from exo_ctrl.viz.screenshot import find_chromium, screenshot_page
from exo_ctrl.viz.server import LoopbackServer, _LoopbackServer
from exo_ctrl.viz.viewer import ArmViewer

__all__ = [
    "ARM_RGBA",
    "CIRCLE_RGBA",
    "GHOST_SHRINK",
    "TARGET_RGBA",
    "ArmViewer",
    "LoopbackServer",
    "SceneRecorder",
    "_LoopbackServer",
    "arm_geometry",
    "find_chromium",
    "page_commands",
    "screenshot_page",
]
