"""The swivel controller (Fig. 2) as a package, along its data path.

Measured joints come in through the hardware boundary (:mod:`.hardware`: a
:class:`RobotInterface` that the simulator and a robot driver implement); the swivel
target comes from a source (:mod:`.sources`), is clamped into the feasible arcs and
optionally solved by the IK (:mod:`.ik_hooks`) and shaped into a smooth command
(:mod:`.command`); the swivel angle's gradient (:mod:`.swivel_gradient`) feeds the torque
law (:mod:`.laws`); the safety layer (:mod:`.safety`) checks the input, brakes to the
safe state on faults and over-speed, adds the speed brake and soft stops and saturates;
:mod:`.status` reports what happened; :mod:`.controller` ties them together in
:class:`SwivelController`, with its :class:`ControllerGains` (:mod:`.gains`).
"""

from __future__ import annotations

from exo_ctrl.control.command import shape_command, wrap_angle
from exo_ctrl.control.controller import SwivelController
from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.hardware import (
    Measurement,
    MeasurementController,
    RobotInterface,
    control_loop,
    joint_controller,
)
from exo_ctrl.control.ik_hooks import (
    ClampFunction,
    FeasibleSwivelClamp,
    IKFunction,
    default_clamp,
    default_ik,
)
from exo_ctrl.control.laws import LAWS, joint_pd_acceleration, null_space_acceleration
from exo_ctrl.control.safety import SafetyLimits
from exo_ctrl.control.sources import (
    EstimatorSwivel,
    FixedSwivel,
    ModelSwivel,
    ReferenceSwivel,
    SwivelContext,
    SwivelSource,
    SwivelTrajectory,
)
from exo_ctrl.control.status import FAULTS, INPUT_FAULTS, ControlFlag, ControlStatus
from exo_ctrl.control.swivel_gradient import swivel_gradient
from exo_ctrl.control.transparency import ForceFeedbackGains, InteractionController

__all__ = [
    "FAULTS",
    "INPUT_FAULTS",
    "LAWS",
    "ClampFunction",
    "ControlFlag",
    "ControlStatus",
    "ControllerGains",
    "EstimatorSwivel",
    "FeasibleSwivelClamp",
    "ForceFeedbackGains",
    "FixedSwivel",
    "IKFunction",
    "InteractionController",
    "Measurement",
    "MeasurementController",
    "ModelSwivel",
    "ReferenceSwivel",
    "RobotInterface",
    "SafetyLimits",
    "SwivelContext",
    "SwivelController",
    "SwivelSource",
    "SwivelTrajectory",
    "control_loop",
    "default_clamp",
    "default_ik",
    "joint_controller",
    "joint_pd_acceleration",
    "null_space_acceleration",
    "shape_command",
    "swivel_gradient",
    "wrap_angle",
]
