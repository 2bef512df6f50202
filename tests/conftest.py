"""Shared fixtures: the default arm, a seeded rng, the test-fixture S-R-S arm, the data folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import exo_ctrl

# CI (CI=true) runs the property tests on a fixed, derandomised set of examples so that a
# landing never depends on the draw; developers' runs keep exploring new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
# EXO_CTRL_DATA points at the shared recordings when the checkout is not beside them
DATA_DIR = Path(os.environ.get("EXO_CTRL_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def arm() -> exo_ctrl.Arm:
    """The embedded UL-EXO7 right arm."""
    return exo_ctrl.load_arm()


@pytest.fixture(scope="session")
def left_arm() -> exo_ctrl.Arm:
    """The embedded UL-EXO7 left arm."""
    return exo_ctrl.load_arm(side="left")


@pytest.fixture(scope="session")
def other_arm() -> exo_ctrl.Arm:
    """A second S-R-S arm: other axis directions, joint offsets, extra locked joints, down = +x."""
    return exo_ctrl.load_arm(FIXTURES / "srs_other.urdf", joints=OTHER_ARM_JOINTS,
                             tool_frame="tool", down=(1.0, 0.0, 0.0))


OTHER_ARM_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded random generator."""
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The shared real recordings; skips the test when the folder is absent."""
    if not DATA_DIR.is_dir():
        pytest.skip(f"shared data folder {DATA_DIR} is absent")
    return DATA_DIR
