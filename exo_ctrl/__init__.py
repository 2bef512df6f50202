"""exo_ctrl: swivel-angle estimation, closed-form IK and control for a 7-DOF arm exoskeleton.

Built on Pinocchio, after Kim & Rosen, "Predicting redundancy of a 7 DOF upper
limb exoskeleton toward improved transparency between human and robot" (J Intell
Robot Syst, 2015).
"""

from __future__ import annotations

from exo_ctrl.arm import UL_EXO7_JOINTS, Arm, embedded_urdf_path, load_arm
from exo_ctrl.exceptions import (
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
    OrientationUnreachableError,
    ParameterFileError,
    SolverError,
    UnreachableError,
    URDFError,
)
from exo_ctrl.ik import (
    BRANCHES,
    IKFlag,
    IKSolution,
    IKStatus,
    natural_branch,
    solve_ik,
    solve_ik_batch,
    solve_ik_branches_batch,
)
from exo_ctrl.kinematics import JointCenters, forward_kinematics, joint_centers
from exo_ctrl.swivel import (
    ElbowCircle,
    SwivelFlag,
    elbow_circle,
    swivel_angle,
    swivel_frame,
    swivel_from_points,
)

__version__ = "0.1.0"

__all__ = [
    "BRANCHES",
    "IKFlag",
    "IKSolution",
    "IKStatus",
    "OrientationUnreachableError",
    "natural_branch",
    "solve_ik",
    "solve_ik_batch",
    "solve_ik_branches_batch",
    "UL_EXO7_JOINTS",
    "Arm",
    "DataFormatError",
    "ElbowCircle",
    "ExoCtrlError",
    "FrameNotFound",
    "InvalidInputError",
    "JointCenters",
    "JointLimitError",
    "JointNotFound",
    "MarkerMissing",
    "ModelError",
    "NameNotFound",
    "NoFeasibleSolution",
    "NotSRSError",
    "ParameterFileError",
    "SolverError",
    "SwivelFlag",
    "URDFError",
    "UnreachableError",
    "elbow_circle",
    "embedded_urdf_path",
    "forward_kinematics",
    "joint_centers",
    "load_arm",
    "swivel_angle",
    "swivel_frame",
    "swivel_from_points",
]

# --- manipulability and reference swivel (issue 5) ---
from exo_ctrl.estimation.reference import (  # noqa: E402
    HeadTarget,
    HeadTargetFit,
    ReferenceFlag,
    chest_rotation,
    fit_head_target,
    reference_swivel,
    reference_swivel_numeric,
    reference_swivel_scalar,
)
from exo_ctrl.manipulability import (  # noqa: E402
    Ellipsoid,
    HumanArm,
    build_human_arm,
    lemma1_sigma1,
    manipulability_ellipsoid,
)

__all__ += [
    "Ellipsoid",
    "HeadTarget",
    "HeadTargetFit",
    "HumanArm",
    "ReferenceFlag",
    "build_human_arm",
    "chest_rotation",
    "fit_head_target",
    "lemma1_sigma1",
    "manipulability_ellipsoid",
    "reference_swivel",
    "reference_swivel_numeric",
    "reference_swivel_scalar",
]
# --- end manipulability and reference swivel ---

# --- mocap pipeline, delta_phi and the swivel estimator (issue 6) ---
from exo_ctrl.estimation.estimator import SwivelEstimator  # noqa: E402
from exo_ctrl.estimation.orientation import (  # noqa: E402
    OrientationOffset,
    WristRange,
    availability,
    fit_orientation_offset,
    fit_weights,
)
from exo_ctrl.mocap.anatomy import (  # noqa: E402
    ArmTrajectory,
    reconstruct_arm,
    segment_lengths,
    static_calibration,
)
from exo_ctrl.mocap.gaps import fill_gaps  # noqa: E402
from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame  # noqa: E402
from exo_ctrl.mocap.markers import MarkerSet  # noqa: E402
from exo_ctrl.mocap.readers import read_c3d, read_markers, read_vicon_csv  # noqa: E402
from exo_ctrl.mocap.rigid import register_cluster  # noqa: E402
from exo_ctrl.mocap.score import score_center  # noqa: E402
from exo_ctrl.mocap.ue_adl import load_participant_arm  # noqa: E402

__all__ += [
    "ArmTrajectory",
    "MarkerSet",
    "OrientationOffset",
    "SwivelEstimator",
    "WristRange",
    "availability",
    "fill_gaps",
    "fit_orientation_offset",
    "fit_weights",
    "human_joint_angles",
    "load_participant_arm",
    "read_c3d",
    "read_markers",
    "read_vicon_csv",
    "reconstruct_arm",
    "register_cluster",
    "score_center",
    "segment_lengths",
    "static_calibration",
    "to_arm_frame",
]
# --- end mocap pipeline ---

# --- dynamics, swivel controller, simulation (issue 7) ---
from exo_ctrl.control import (  # noqa: E402
    ControlFlag,
    ControllerGains,
    ControlStatus,
    EstimatorSwivel,
    FeasibleSwivelClamp,
    FixedSwivel,
    ReferenceSwivel,
    SwivelContext,
    SwivelController,
    SwivelSource,
    SwivelTrajectory,
)
from exo_ctrl.dynamics import (  # noqa: E402
    FrictionModel,
    compensation_torque,
    coriolis_matrix,
    forward_dynamics,
    gravity_torque,
    mass_matrix,
    mechanical_energy,
    nonlinear_effects,
)
from exo_ctrl.simulation import (  # noqa: E402
    FixedPose,
    MinimumJerkPose,
    SimulationResult,
    Simulator,
    WearerModel,
)

__all__ += [
    "ControlFlag",
    "ControlStatus",
    "ControllerGains",
    "EstimatorSwivel",
    "FeasibleSwivelClamp",
    "FixedPose",
    "FixedSwivel",
    "FrictionModel",
    "MinimumJerkPose",
    "ReferenceSwivel",
    "SimulationResult",
    "Simulator",
    "SwivelContext",
    "SwivelController",
    "SwivelSource",
    "SwivelTrajectory",
    "WearerModel",
    "compensation_torque",
    "coriolis_matrix",
    "forward_dynamics",
    "gravity_torque",
    "mass_matrix",
    "mechanical_energy",
    "nonlinear_effects",
]
# --- end dynamics, swivel controller, simulation ---

# --- feasible swivel intervals and clamping (exo_ctrl.ik.feasible) ---
from exo_ctrl.ik.feasible import (  # noqa: E402
    SwivelIntervals,
    clamp_swivel,
    feasible_swivel_intervals,
)

__all__ += ["SwivelIntervals", "clamp_swivel", "feasible_swivel_intervals"]
