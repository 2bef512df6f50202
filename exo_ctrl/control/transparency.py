"""Transparency: compensation plus force feedback on the cuff wrenches, under optional support.

What the robot does without a swivel prediction (the ``transparent`` condition of the
interaction study): gravity, Coriolis and friction compensation from the controller's
model, plus force feedback on the wrenches the cuff force/torque sensors measure,
tau_ff = k_f sum_i J_i(q)^T W_i (each cuff's body Jacobian and its wrench in the cuff
frame, low-passed): the motors add k_f times what the person pushes, so the person
moves the robot's uncompensated inertia and friction with 1 / (1 + k_f) of the effort.
With a support controller (a :class:`~exo_ctrl.control.controller.SwivelController`,
whose torque already contains the same compensation) the force feedback is added to
its torque. Near full elbow extension the elbow circle shrinks to a point and the swivel
is undefined, and so it is when the shoulder-wrist line runs along the swivel reference
(|n . down| near 1; the estimators' scoring excludes both): the support's share of the
torque (its torque minus the compensation) fades out by smoothsteps, from full weight
at ``support_full_elbow`` to zero at ``support_min_elbow``, and from |n . down| = 0.90
to 0.95. The controller sees only
:class:`~exo_ctrl.control.hardware.Measurement`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl.arm import Arm
from exo_ctrl.control.controller import SwivelController
from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.hardware import Measurement
from exo_ctrl.control.safety import saturate
from exo_ctrl.control.status import ControlFlag
from exo_ctrl.dynamics import FrictionModel, compensation_torque
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

_LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class ForceFeedbackGains:
    """Gains of the cuff force feedback.

    Attributes:
        force_gain: k_f, the multiple of the person's cuff wrench the motors add, >= 0.
        filter_hz: Cutoff of the first-order low-pass on the measured wrenches [Hz], > 0.
    """

    force_gain: float = 1.0
    filter_hz: float = 30.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.force_gain) and self.force_gain >= 0.0):
            raise InvalidInputError(f"force_gain must be >= 0, got {self.force_gain!r}",
                                    name="force_gain", value=self.force_gain)
        if not (math.isfinite(self.filter_hz) and self.filter_hz > 0.0):
            raise InvalidInputError(f"filter_hz must be > 0 Hz, got {self.filter_hz!r}",
                                    name="filter_hz", value=self.filter_hz)


class InteractionController:
    """Compensation + cuff force feedback (+ the torque of a swivel support controller).

    Args:
        arm: The arm (the controller's model).
        cuff_frames: The frames of the cuff sensors, in the order of the measurement.
        support: A :class:`SwivelController` adding swivel support, or None (transparent).
        gains: :class:`ForceFeedbackGains`.
        controller_gains: Compensation settings when there is no support (friction_gain,
            coriolis); the support controller's own gains otherwise.
        friction: The friction model to compensate; default the URDF's.
        dt: Control period [s].
        support_min_elbow, support_full_elbow: Elbow angles |q_4| [rad] where the support
            fades out (0 weight) and where it has full weight.

    Raises:
        InvalidInputError: A cuff frame not in the model, or a bad dt.
    """

    def __init__(self, arm: Arm, cuff_frames: Sequence[str], *,
                 support: SwivelController | None = None,
                 gains: ForceFeedbackGains | None = None,
                 controller_gains: ControllerGains | None = None,
                 friction: FrictionModel | None = None, dt: float = 1e-3,
                 support_min_elbow: float = math.radians(15.0),
                 support_full_elbow: float = math.radians(30.0)) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidInputError(f"dt must be > 0 s, got {dt!r}", name="dt", value=dt)
        if not (0.0 <= support_min_elbow < support_full_elbow):
            raise InvalidInputError("need 0 <= support_min_elbow < support_full_elbow [rad], got "
                                    f"{support_min_elbow!r}, {support_full_elbow!r}",
                                    name="support_min_elbow", value=support_min_elbow)
        self.support_min_elbow = float(support_min_elbow)
        self.support_full_elbow = float(support_full_elbow)
        self.arm = arm
        self.support = support
        self.gains = ForceFeedbackGains() if gains is None else gains
        self.controller_gains = (support.gains if support is not None else
                                 ControllerGains() if controller_gains is None
                                 else controller_gains)
        self.friction = FrictionModel.from_model(arm) if friction is None else friction
        self.dt = float(dt)
        self.cuff_frames = tuple(cuff_frames)
        self._model = arm.model
        self._data = arm.create_data()
        self._fids = []
        for name in self.cuff_frames:
            fid = self._model.getFrameId(name)
            if fid >= len(self._model.frames):
                raise InvalidInputError(f"cuff frame {name!r} is not in the model",
                                        name="cuff_frames", value=name)
            self._fids.append(fid)
        self._f_wrist = arm.frame_ids["wrist_center"]
        self._S = np.array(arm.p_world_shoulder, dtype=np.float64)
        self._down = np.array(arm.down, dtype=np.float64)
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.gains.filter_hz * self.dt)
        self._effort = np.array(arm.effort_limit)
        self._effort_list = [float(x) for x in arm.effort_limit]
        self.reset()

    def reset(self) -> None:
        """Forget the filtered wrenches and the support controller's state."""
        self._w: FloatArray | None = None
        if self.support is not None:
            self.support.reset()

    def support_weight(self, elbow: float, n_dot_down: float = 0.0) -> float:
        """Weight of the support in [0, 1] at elbow angle ``elbow`` [rad] and |n . down|.

        0 near the straight elbow and where the shoulder-wrist line n is along the swivel
        reference (smoothsteps; see the module docstring).
        """
        x = (abs(elbow) - self.support_min_elbow) / (self.support_full_elbow
                                                       - self.support_min_elbow)
        y = (0.95 - abs(n_dot_down)) / 0.05
        x, y = min(max(x, 0.0), 1.0), min(max(y, 0.0), 1.0)
        return x * x * (3.0 - 2.0 * x) * y * y * (3.0 - 2.0 * y)

    def _n_dot_down(self, q: FloatArray) -> float:
        """|n . down| of the measured pose (n the unit shoulder -> wrist direction)."""
        pin.forwardKinematics(self._model, self._data, q)
        W = pin.updateFramePlacement(self._model, self._data, self._f_wrist).translation
        d = W - self._S
        n = float(np.linalg.norm(d))
        return abs(float(d @ self._down)) / n if n > 1e-9 else 1.0

    def force_feedback(self, q: FloatArray, wrenches: FloatArray) -> FloatArray:
        """tau_ff = k_f sum_i J_i(q)^T W_i [N m] (7,) for wrenches in the cuff frames (C, 6)."""
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, q)
        tau = np.zeros(7)
        for c, f in enumerate(self._fids):
            J = pin.getFrameJacobian(model, data, f, _LOCAL)
            tau += J.T @ wrenches[c]
        return self.gains.force_gain * tau

    def step(self, m: Measurement) -> tuple[FloatArray, Any]:
        """One period: torque [N m] (7,) and the support's status (None when transparent)."""
        w = m.cuff_wrenches
        if w.shape != (len(self._fids), 6):
            raise InvalidInputError(f"expected {len(self._fids)} cuff wrenches, got {w.shape}",
                                    name="cuff_wrenches", value=w.shape)
        if np.all(np.isfinite(w)):  # a non-finite sample keeps the last filtered wrench
            self._w = w.copy() if self._w is None else self._w + self._alpha * (w - self._w)
        status = None
        q = m.q
        if self.support is not None:
            tau_s, status = self.support.step(m.q, m.v, m.t)
            if status.flags & ControlFlag.HOLDING:  # unusable input: only the held command
                return tau_s, status
        elif not (np.all(np.isfinite(q)) and np.all(np.isfinite(m.v))):
            return np.zeros(7), None
        g = self.controller_gains
        tau = compensation_torque(self.arm, q, m.v, friction=self.friction,
                                  friction_gain=g.friction_gain, coriolis=g.coriolis,
                                  data=self._data)
        if self.support is not None:
            tau = tau + self.support_weight(float(q[3]), self._n_dot_down(q)) * (tau_s - tau)
        if self._w is not None and self.gains.force_gain > 0.0:
            tau = tau + self.force_feedback(q, self._w)
        tau, _ = saturate(tau, self._effort, self._effort_list, 0)
        return tau, status
