"""exo_ctrl: swivel-angle estimation, closed-form IK and control for a 7-DOF arm exoskeleton.

Built on Pinocchio, after Kim & Rosen, "Predicting redundancy of a 7 DOF upper
limb exoskeleton toward improved transparency between human and robot" (J Intell
Robot Syst, 2015). The controller's data path is the package layout: arm (model,
FK, swivel geometry) -> estimation (reference swivel, wrist offset) -> ik (closed
form, feasible arcs) -> dynamics -> control -> simulation; mocap feeds the
estimator with real recordings and viz draws all of it.
"""

from __future__ import annotations

from exo_ctrl.arm import (
    UL_EXO7_JOINTS,
    Arm,
    embedded_urdf_path,
    load_arm,
)
from exo_ctrl.control import (
    ControlFlag,
    ControllerGains,
    ControlStatus,
    EstimatorSwivel,
    FeasibleSwivelClamp,
    FixedSwivel,
    Measurement,
    ReferenceSwivel,
    RobotInterface,
    SafetyLimits,
    SwivelContext,
    SwivelController,
    SwivelSource,
    SwivelTrajectory,
)
from exo_ctrl.dynamics import (
    FrictionModel,
    compensation_torque,
    coriolis_matrix,
    forward_dynamics,
    gravity_torque,
    mass_matrix,
    mechanical_energy,
    nonlinear_effects,
)
from exo_ctrl.estimation.estimator import SwivelEstimator
from exo_ctrl.estimation.orientation import (
    OrientationOffset,
    WristRange,
    availability,
    fit_orientation_offset,
    fit_weights,
)
from exo_ctrl.estimation.reference import (
    HeadTarget,
    HeadTargetFit,
    ReferenceFlag,
    chest_rotation,
    fit_head_target,
    reference_swivel,
    reference_swivel_numeric,
    reference_swivel_scalar,
)
from exo_ctrl.exceptions import (
    BodyFrameMissing,
    DataFormatError,
    ExoCtrlError,
    FrameNotFound,
    InvalidInputError,
    JointLimitError,
    JointNotFound,
    MarkerMissing,
    ModelError,
    NameNotFound,
    NoFeasibleSolution,
    NotSRSError,
    OptionalDependencyError,
    OrientationUnreachableError,
    ParameterFileError,
    SolverError,
    UnreachableError,
    URDFError,
    ViewerError,
)
from exo_ctrl.ik.closed_form import (
    BRANCHES,
    IKFlag,
    IKSolution,
    IKStatus,
    natural_branch,
    solve_ik,
    solve_ik_batch,
    solve_ik_branches_batch,
)
from exo_ctrl.ik.feasible import (
    SwivelIntervals,
    clamp_swivel,
    clamp_swivel_batch,
    feasible_swivel_intervals,
)
from exo_ctrl.ik.qp import (
    QPIKResult,
    QPIKWorkspace,
    solve_ik_qp,
    swivel_jacobian,
)
from exo_ctrl.kinematics import JointCenters, forward_kinematics, joint_centers
from exo_ctrl.manipulability import (
    Ellipsoid,
    HumanArm,
    build_human_arm,
    lemma1_sigma1,
    manipulability_ellipsoid,
)
from exo_ctrl.mocap.anatomy import (
    ArmTrajectory,
    reconstruct_arm,
    segment_lengths,
    static_calibration,
)
from exo_ctrl.mocap.gaps import fill_gaps
from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_c3d, read_markers, read_vicon_csv
from exo_ctrl.mocap.rigid import register_cluster
from exo_ctrl.mocap.score import score_center
from exo_ctrl.mocap.ue_adl import load_participant_arm
from exo_ctrl.simulation import (
    EndStops,
    FixedPose,
    MinimumJerkPose,
    SimulationResult,
    Simulator,
    WearerModel,
)
from exo_ctrl.swivel import (
    ElbowCircle,
    SwivelFlag,
    elbow_circle,
    swivel_angle,
    swivel_frame,
    swivel_from_points,
)
from exo_ctrl.viz import ArmViewer, arm_geometry, page_commands
from exo_ctrl.viz.screenshot import find_chromium, screenshot_page

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "ArmTrajectory",
    "ArmViewer",
    "BRANCHES",
    "ControlFlag",
    "ControlStatus",
    "ControllerGains",
    "DataFormatError",
    "ElbowCircle",
    "EndStops",
    "Ellipsoid",
    "EstimatorSwivel",
    "ExoCtrlError",
    "FeasibleSwivelClamp",
    "FixedPose",
    "FixedSwivel",
    "FrameNotFound",
    "FrictionModel",
    "HeadTarget",
    "HeadTargetFit",
    "HumanArm",
    "IKFlag",
    "IKSolution",
    "IKStatus",
    "InvalidInputError",
    "JointCenters",
    "JointLimitError",
    "JointNotFound",
    "BodyFrameMissing",
    "MarkerMissing",
    "MarkerSet",
    "Measurement",
    "MinimumJerkPose",
    "ModelError",
    "NameNotFound",
    "NoFeasibleSolution",
    "NotSRSError",
    "OptionalDependencyError",
    "OrientationOffset",
    "OrientationUnreachableError",
    "ParameterFileError",
    "QPIKResult",
    "QPIKWorkspace",
    "ReferenceFlag",
    "ReferenceSwivel",
    "RobotInterface",
    "SimulationResult",
    "SafetyLimits",
    "Simulator",
    "SolverError",
    "SwivelContext",
    "SwivelController",
    "SwivelEstimator",
    "SwivelFlag",
    "SwivelIntervals",
    "SwivelSource",
    "SwivelTrajectory",
    "UL_EXO7_JOINTS",
    "URDFError",
    "UnreachableError",
    "ViewerError",
    "WearerModel",
    "WristRange",
    "arm_geometry",
    "availability",
    "build_human_arm",
    "chest_rotation",
    "clamp_swivel",
    "clamp_swivel_batch",
    "compensation_torque",
    "coriolis_matrix",
    "elbow_circle",
    "embedded_urdf_path",
    "feasible_swivel_intervals",
    "fill_gaps",
    "find_chromium",
    "fit_head_target",
    "fit_orientation_offset",
    "fit_weights",
    "forward_dynamics",
    "forward_kinematics",
    "gravity_torque",
    "human_joint_angles",
    "joint_centers",
    "lemma1_sigma1",
    "load_arm",
    "load_participant_arm",
    "manipulability_ellipsoid",
    "mass_matrix",
    "mechanical_energy",
    "natural_branch",
    "nonlinear_effects",
    "page_commands",
    "read_c3d",
    "read_markers",
    "read_vicon_csv",
    "reconstruct_arm",
    "reference_swivel",
    "reference_swivel_numeric",
    "reference_swivel_scalar",
    "register_cluster",
    "score_center",
    "screenshot_page",
    "segment_lengths",
    "solve_ik",
    "solve_ik_batch",
    "solve_ik_branches_batch",
    "solve_ik_qp",
    "static_calibration",
    "swivel_angle",
    "swivel_frame",
    "swivel_from_points",
    "swivel_jacobian",
    "to_arm_frame",
]
