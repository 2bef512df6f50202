"""The public face of exo_ctrl: a small top level, everything else in its module."""

from __future__ import annotations

import importlib

import exo_ctrl

#: Names that left the top level (issue 14) and the module that holds them now.
MOVED = {
    "IKSolution": "exo_ctrl.ik.closed_form", "IKFlag": "exo_ctrl.ik.closed_form",
    "SwivelIntervals": "exo_ctrl.ik.feasible", "clamp_swivel_batch": "exo_ctrl.ik.feasible",
    "QPIKResult": "exo_ctrl.ik.qp", "swivel_jacobian": "exo_ctrl.ik.qp",
    "SwivelFlag": "exo_ctrl.swivel", "elbow_circle": "exo_ctrl.swivel",
    "screenshot_page": "exo_ctrl.viz.screenshot", "find_chromium": "exo_ctrl.viz.screenshot",
    "page_commands": "exo_ctrl.viz", "arm_geometry": "exo_ctrl.viz",
    "FeasibleSwivelClamp": "exo_ctrl.control", "SafetyLimits": "exo_ctrl.control",
    "FrameNotFound": "exo_ctrl.exceptions", "JointLimitError": "exo_ctrl.exceptions",
    "mass_matrix": "exo_ctrl.dynamics", "FrictionModel": "exo_ctrl.dynamics",
    "fit_head_target": "exo_ctrl.estimation.reference", "MarkerSet": "exo_ctrl.mocap.markers",
    "manipulability_ellipsoid": "exo_ctrl.manipulability", "EndStops": "exo_ctrl.simulation",
}


def test_top_level_is_small_and_complete():
    """__all__ has at most 50 names, each defined, and nothing public beyond it but modules."""
    assert len(exo_ctrl.__all__) <= 50
    for name in exo_ctrl.__all__:
        assert hasattr(exo_ctrl, name), name
    extra = {n for n in dir(exo_ctrl) if not n.startswith("_") and n not in exo_ctrl.__all__
             and not isinstance(getattr(exo_ctrl, n), type(exo_ctrl))} - {"annotations"}
    assert extra == set(), extra


def test_moved_names_are_importable_from_their_modules():
    """Every name that left the top level is importable from its module, and only there."""
    for name, module in MOVED.items():
        assert hasattr(importlib.import_module(module), name), (module, name)
        assert name not in exo_ctrl.__all__


def test_viz_is_a_package_like_pinocchio_visualize():
    """exo_ctrl.viz has viewer, scene, server and screenshot modules; ArmViewer is its face."""
    for sub in ("viewer", "scene", "server", "screenshot"):
        importlib.import_module(f"exo_ctrl.viz.{sub}")
    from exo_ctrl.viz import ArmViewer
    from exo_ctrl.viz.viewer import ArmViewer as Viewer

    assert ArmViewer is Viewer is exo_ctrl.ArmViewer
