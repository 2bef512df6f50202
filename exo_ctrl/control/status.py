"""What a controller step reports beside the torque: the flag bits and the status record."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class ControlFlag(enum.IntFlag):
    """What happened in one controller step (bit flags; see :data:`FAULTS`)."""

    OK = 0
    INPUT_NONFINITE = 1  #: a NaN or inf in q or v
    INPUT_JUMP = 2  #: q moved more than the velocity limits allow since the last valid sample
    INPUT_OUT_OF_RANGE = 4  #: q beyond the joint range, or |v| beyond the velocity limits
    TIME_INVALID = 8  #: t not finite or not increasing
    TARGET_INVALID = 16  #: the swivel source raised or returned a non-finite value
    TARGET_INFEASIBLE = 32  #: the IK found the hand unreachable or no solution within limits
    SINGULAR = 64  #: the self-motion is ill-defined here (arm stretched, singular wrist)
    HOLDING = 128  #: the safe state: gravity compensation, damping and soft stops (a fault)
    SATURATED = 256  #: at least one torque was clipped to its effort limit
    SOFT_STOP = 512  #: a joint is inside the soft-stop margin of a limit
    RATE_LIMITED = 1024  #: the swivel command moved at its rate limit
    CLAMPED = 2048  #: the target swivel was clamped into the feasible interval
    RECOVERED = 4096  #: first valid step after a fault
    OVER_SPEED = 8192  #: a joint beyond its over-speed trip: controlled stop until at rest
    SPEED_LIMITED = 16384  #: a joint above the speed-damping onset was braked


#: The fault bits: the input or target could not be used.
FAULTS = (ControlFlag.INPUT_NONFINITE | ControlFlag.INPUT_JUMP | ControlFlag.INPUT_OUT_OF_RANGE
          | ControlFlag.TIME_INVALID | ControlFlag.TARGET_INVALID
          | ControlFlag.TARGET_INFEASIBLE | ControlFlag.OVER_SPEED)
INPUT_FAULTS = (ControlFlag.INPUT_NONFINITE | ControlFlag.INPUT_JUMP
                | ControlFlag.INPUT_OUT_OF_RANGE | ControlFlag.TIME_INVALID)
#: The same bits as plain ints, for the 1 kHz path (IntFlag arithmetic costs about 1 us per
#: operation).
SATURATED = int(ControlFlag.SATURATED)
HOLDING = int(ControlFlag.HOLDING)
TIME_INVALID = int(ControlFlag.TIME_INVALID)
INPUT_NONFINITE = int(ControlFlag.INPUT_NONFINITE)
INPUT_OUT_OF_RANGE = int(ControlFlag.INPUT_OUT_OF_RANGE)
INPUT_JUMP = int(ControlFlag.INPUT_JUMP)
RECOVERED = int(ControlFlag.RECOVERED)
TARGET_INVALID = int(ControlFlag.TARGET_INVALID)
TARGET_INFEASIBLE = int(ControlFlag.TARGET_INFEASIBLE)
CLAMPED = int(ControlFlag.CLAMPED)
RATE_LIMITED = int(ControlFlag.RATE_LIMITED)
SINGULAR = int(ControlFlag.SINGULAR)
SOFT_STOP = int(ControlFlag.SOFT_STOP)
OVER_SPEED = int(ControlFlag.OVER_SPEED)
SPEED_LIMITED = int(ControlFlag.SPEED_LIMITED)


@dataclass(frozen=True, slots=True)
class ControlStatus:
    """What one controller step reports beside the torque.

    Attributes:
        flags: :class:`ControlFlag` bits.
        phi: Measured swivel angle [rad] (the last valid one during a hold).
        phi_target: Target swivel in use [rad]: the source's, after clamping; during a target
            fault the held last valid one; nan when there is none (released, input fault).
        phi_command: Rate-limited swivel command the torque law used [rad].
        swivel_rate: Measured swivel rate [rad/s].
        q_desired: IK configuration at ``phi_command`` [rad], (7,), or None (no IK, fault).
        cycles_since_valid: Periods since the last valid input (0 when this one is valid).
    """

    flags: ControlFlag
    phi: float
    phi_target: float
    phi_command: float
    swivel_rate: float
    q_desired: FloatArray | None
    cycles_since_valid: int

    @property
    def fault(self) -> bool:
        """Whether any fault bit is set."""
        return bool(self.flags & FAULTS)

