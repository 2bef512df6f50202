"""exo_ctrl: swivel-angle estimation, closed-form IK and control for a 7-DOF arm exoskeleton.

Built on Pinocchio, after Kim & Rosen, "Predicting redundancy of a 7 DOF upper
limb exoskeleton toward improved transparency between human and robot" (J Intell
Robot Syst, 2015). The controller's data path is the package layout: arm (model,
FK, swivel geometry) -> estimation (reference swivel, wrist offset) -> ik (closed
form, feasible arcs) -> dynamics -> control -> simulation; mocap feeds the
estimator with real recordings and viz draws all of it.

The top level holds what a controller author, a viewer user and a validation
script need; everything else (result and implementation types, flags, fitting
helpers, mocap readers, screenshot helpers, the rest of the exceptions) is in its
module: ``exo_ctrl.ik.qp.QPIKResult``, ``exo_ctrl.swivel.SwivelFlag``,
``exo_ctrl.viz.screenshot.screenshot_page``, ``exo_ctrl.exceptions.FrameNotFound``, ...
"""

from __future__ import annotations

# the modules behind the names below, reachable as exo_ctrl.<module> after import exo_ctrl
import exo_ctrl.estimation.orientation
import exo_ctrl.manipulability
import exo_ctrl.mocap.anatomy
import exo_ctrl.mocap.gaps
import exo_ctrl.mocap.markers
import exo_ctrl.mocap.rigid
import exo_ctrl.mocap.score
import exo_ctrl.viz.screenshot  # noqa: F401
from exo_ctrl.arm import Arm, load_arm
from exo_ctrl.control import (
    ControlFlag,
    ControllerGains,
    ControlStatus,
    EstimatorSwivel,
    FixedSwivel,
    Measurement,
    ReferenceSwivel,
    RobotInterface,
    SwivelController,
    SwivelSource,
    SwivelTrajectory,
)
from exo_ctrl.dynamics import compensation_torque, gravity_torque
from exo_ctrl.estimation.dataset import Person, load_swivel_dataset
from exo_ctrl.estimation.estimator import SwivelEstimator
from exo_ctrl.estimation.interface import SwivelModel, load_model
from exo_ctrl.estimation.reference import HeadTarget, reference_swivel
from exo_ctrl.estimation.registry import load_estimator
from exo_ctrl.exceptions import (
    ExoCtrlError,
    InvalidInputError,
    ModelError,
    NoFeasibleSolution,
    OptionalDependencyError,
    OrientationUnreachableError,
    UnreachableError,
)
from exo_ctrl.ik.closed_form import (
    BRANCHES,
    IKStatus,
    natural_branch,
    solve_ik,
    solve_ik_batch,
    solve_ik_branches_batch,
)
from exo_ctrl.ik.feasible import clamp_swivel, feasible_swivel_intervals
from exo_ctrl.ik.qp import solve_ik_qp
from exo_ctrl.kinematics import forward_kinematics, joint_centers
from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame
from exo_ctrl.mocap.readers import read_markers
from exo_ctrl.mocap.ue_adl import load_participant_arm
from exo_ctrl.simulation import FixedPose, MinimumJerkPose, Simulator, WearerModel
from exo_ctrl.swivel import swivel_angle, swivel_from_points
from exo_ctrl.viz import ArmViewer

__version__ = "0.1.0"

__all__ = [
    "Person",
    "SwivelModel",
    "load_estimator",
    "load_model",
    "load_swivel_dataset",
    "BRANCHES",
    "Arm",
    "ArmViewer",
    "ControlFlag",
    "ControlStatus",
    "ControllerGains",
    "EstimatorSwivel",
    "ExoCtrlError",
    "FixedPose",
    "FixedSwivel",
    "HeadTarget",
    "IKStatus",
    "InvalidInputError",
    "Measurement",
    "MinimumJerkPose",
    "ModelError",
    "NoFeasibleSolution",
    "OptionalDependencyError",
    "OrientationUnreachableError",
    "ReferenceSwivel",
    "RobotInterface",
    "Simulator",
    "SwivelController",
    "SwivelEstimator",
    "SwivelSource",
    "SwivelTrajectory",
    "UnreachableError",
    "WearerModel",
    "clamp_swivel",
    "compensation_torque",
    "feasible_swivel_intervals",
    "forward_kinematics",
    "gravity_torque",
    "human_joint_angles",
    "joint_centers",
    "load_arm",
    "load_participant_arm",
    "natural_branch",
    "read_markers",
    "reference_swivel",
    "solve_ik",
    "solve_ik_batch",
    "solve_ik_branches_batch",
    "solve_ik_qp",
    "swivel_angle",
    "swivel_from_points",
    "to_arm_frame",
]
