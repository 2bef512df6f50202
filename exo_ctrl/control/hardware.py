"""The hardware boundary: what a controller reads from the robot and writes to it.

A robot driver and the simulator both implement :class:`RobotInterface`: ``read()``
returns one :class:`Measurement` (time, joint positions and velocities, the wrench
each cuff's force/torque sensor measures) and ``write(tau)`` commands the joint
torques for the next period. Controllers see only this boundary, never the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Measurement:
    """One sample of the robot's sensors.

    Attributes:
        t: Time stamp [s].
        q: Joint positions [rad], (7,) (read-only).
        v: Joint velocities [rad/s], (7,) (read-only).
        cuff_wrenches: Wrench [f; m] the wearer applies on each cuff [N, N m], at the cuff
            frame's origin in the cuff frame (what a force/torque sensor in the cuff reads),
            (n_cuffs, 6) in the order of :attr:`RobotInterface.cuff_frames` (read-only).
    """

    t: float
    q: FloatArray
    v: FloatArray
    cuff_wrenches: FloatArray

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64)
        v = np.array(self.v, dtype=np.float64)
        w = np.array(self.cuff_wrenches, dtype=np.float64).reshape(-1, 6) \
            if np.size(self.cuff_wrenches) else np.zeros((0, 6))
        if q.shape != (7,) or v.shape != (7,):
            raise InvalidInputError(f"q and v must have shape (7,), got {q.shape} and {v.shape}",
                                    name="q", value=self.q)
        if not math.isfinite(float(self.t)):
            raise InvalidInputError(f"t must be finite, got {self.t!r}", name="t", value=self.t)
        for a in (q, v, w):
            a.setflags(write=False)
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "v", v)
        object.__setattr__(self, "cuff_wrenches", w)


@runtime_checkable
class RobotInterface(Protocol):
    """A robot (real driver or simulator) as a controller sees it.

    Attributes:
        dt: Control period [s].
        cuff_frames: Names of the URDF frames of the cuffs, in the order of
            :attr:`Measurement.cuff_wrenches` (empty without cuff sensors).
    """

    dt: float
    cuff_frames: tuple[str, ...]

    def read(self) -> Measurement:
        """The current sensor sample."""
        ...

    def write(self, tau: npt.ArrayLike) -> None:
        """Command joint torques tau [N m] (7,) for the next period; returns after it."""
        ...


#: A controller at the boundary: ``step(measurement) -> tau`` or ``(tau, status, ...)``.
MeasurementController = Callable[[Measurement], Any]


def joint_controller(step: Callable[[FloatArray, FloatArray, float], Any]
                     ) -> MeasurementController:
    """Adapts a ``step(q, v, t)`` controller (such as SwivelController.step) to a Measurement."""

    def from_measurement(m: Measurement) -> Any:
        return step(m.q, m.v, m.t)

    return from_measurement


def control_loop(robot: RobotInterface, controller: MeasurementController, periods: int
                 ) -> list[Any]:
    """Run ``periods`` control periods: read, compute, write.

    Args:
        robot: The robot (:class:`RobotInterface`).
        controller: ``controller(measurement)`` returning the torque (7,) or a tuple
            (torque, status, ...).
        periods: Number of periods, >= 0.

    Returns:
        The status of each period (None where the controller returned only a torque).

    Raises:
        InvalidInputError: A negative number of periods.
    """
    if not (isinstance(periods, int) and periods >= 0):
        raise InvalidInputError(f"periods must be an int >= 0, got {periods!r}",
                                name="periods", value=periods)
    statuses: list[Any] = []
    for _ in range(periods):
        out = controller(robot.read())
        if isinstance(out, tuple):
            robot.write(out[0])
            statuses.append(out[1] if len(out) > 1 else None)
        else:
            robot.write(out)
            statuses.append(None)
    return statuses
