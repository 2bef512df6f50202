"""Tests of exo_ctrl.control.hardware: the boundary the simulator implements, and the split."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import exo_ctrl
from exo_ctrl.control import (
    FixedSwivel,
    Measurement,
    RobotInterface,
    SwivelController,
    control_loop,
    joint_controller,
)
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.simulation import FixedPose, Simulator, WearerModel

CONTROL = Path(exo_ctrl.__file__).parent / "control"


def test_control_package_never_imports_the_simulator():
    """No module of exo_ctrl.control imports exo_ctrl.simulation (the boundary is one-way)."""
    for path in CONTROL.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert "simulation" not in (node.module or ""), path.name
            elif isinstance(node, ast.Import):
                assert all("simulation" not in a.name for a in node.names), path.name


def test_public_names_importable_from_both_places():
    """Every name of exo_ctrl.control's __all__ is the same object from exo_ctrl where exported."""
    import exo_ctrl.control as control

    for name in control.__all__:
        assert getattr(control, name) is not None
        if name in exo_ctrl.__all__:
            assert getattr(exo_ctrl, name) is getattr(control, name)


def test_simulator_loop_matches_run(arm):
    """control_loop over the Simulator's read/write gives the trajectory of Simulator.run."""
    q0 = arm.neutral()
    phi0 = float(exo_ctrl.swivel_angle(arm, q0))
    T0 = exo_ctrl.forward_kinematics(arm, q0)

    def make():
        sim = Simulator(arm, wearer=WearerModel(FixedPose(T0)))
        sim.reset(q0)
        ctl = SwivelController(arm, FixedSwivel(phi0 - 0.3), clamp=None)
        return sim, ctl

    sim_a, ctl_a = make()
    res = sim_a.run(ctl_a.step, 0.05)
    sim_b, ctl_b = make()
    assert isinstance(sim_b, RobotInterface)
    statuses = control_loop(sim_b, joint_controller(ctl_b.step), 50)
    assert len(statuses) == 50
    assert np.array_equal(sim_b.q, res.q[-1]) and np.array_equal(sim_b.v, res.v[-1])


def test_simulator_reads_the_hand_wrench_in_the_hand_frame(arm):
    """read() gives the wearer's world-aligned hand wrench rotated into the hand frame."""
    q0 = arm.neutral()
    T0 = exo_ctrl.forward_kinematics(arm, q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.01, -0.02, 0.005]
    sim = Simulator(arm, wearer=WearerModel(FixedPose(T1)))
    sim.reset(q0, 0.1 * np.ones(7))
    m = sim.read()
    assert sim.cuff_frames == ("hand",) and m.cuff_wrenches.shape == (1, 6)
    _, w = sim.external(sim.q, sim.v, sim.t)
    R = exo_ctrl.forward_kinematics(arm, sim.q)[:3, :3]
    np.testing.assert_allclose(R @ m.cuff_wrenches[0, :3], w[:3], atol=1e-12)
    np.testing.assert_allclose(R @ m.cuff_wrenches[0, 3:], w[3:], atol=1e-12)
    assert Simulator(arm).read().cuff_wrenches.shape == (0, 6)


def test_measurement_and_loop_reject_bad_input():
    """A Measurement of the wrong shape or time, and a negative period count, raise."""
    with pytest.raises(InvalidInputError, match=r"shape \(7,\)"):
        Measurement(0.0, np.zeros(6), np.zeros(7), np.zeros((0, 6)))
    with pytest.raises(InvalidInputError, match="finite"):
        Measurement(float("nan"), np.zeros(7), np.zeros(7), np.zeros((0, 6)))
    with pytest.raises(InvalidInputError, match="periods"):
        control_loop(None, lambda m: np.zeros(7), -1)  # type: ignore[arg-type]
