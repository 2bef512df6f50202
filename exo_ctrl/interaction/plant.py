"""The plant that is not the controller's model: rotor inertia, friction, noise, delay.

The controller compensates the URDF's dynamics; the simulated robot differs from it
the way a real one does. Stated values and why:

- **Reflected rotor inertia** (Pinocchio ``armature``, added to the diagonal of M):
  the UL-EXO7 is cable driven (CADEN-7 lineage) with brushless motors through
  reductions of order 10-50; a flat brushless rotor of 1.5e-5 to 3e-5 kg m^2 times
  N^2 gives 0.02-0.05 kg m^2 at the shoulder, less distally. Assumed: 0.04, 0.04, 0.02,
  0.02, 0.004, 0.002, 0.002 kg m^2. The controller does not know it (its M is the URDF's).
- **Friction**: viscous and Coulomb 25 % and 30 % above the URDF values the controller
  compensates (same smooth Coulomb transition, 20 mrad/s, which keeps RK4 at 1 kHz
  stable on the light wrist joints): friction identified on a drive drifts by tens of
  percent with temperature and cable tension.
- **Sensor noise**: joint encoders 5e-5 rad (a 17-bit encoder's quantisation order),
  velocities 5e-3 rad/s (differentiated and filtered encoders), cuff force/torque
  sensors 0.05 N and 2e-3 N m (ATI Mini40 resolution order), white, Gaussian.
- **Delay**: the torque computed from the sample at period k is applied during period
  k + 1 (one sample at 1 kHz: the xPC target's read-compute-write cycle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl.arm import Arm
from exo_ctrl.dynamics import FrictionModel
from exo_ctrl.exceptions import InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Reflected rotor inertia per joint [kg m^2] (see the module docstring).
ROTOR_INERTIA = (0.04, 0.04, 0.02, 0.02, 0.004, 0.002, 0.002)


@dataclass(frozen=True, eq=False)
class PlantParameters:
    """How the simulated robot differs from the controller's model.

    Attributes:
        rotor_inertia: Reflected rotor inertia per joint [kg m^2], (7,).
        friction: The plant's friction model.
        q_noise: Encoder noise standard deviation [rad].
        v_noise: Velocity noise standard deviation [rad/s].
        force_noise: Cuff force noise standard deviation [N].
        moment_noise: Cuff moment noise standard deviation [N m].
        delay: Periods between the sample and the torque it produces (0 or 1).
        seed: Seed of the noise generator.
    """

    rotor_inertia: FloatArray
    friction: FrictionModel
    q_noise: float = 5e-5
    v_noise: float = 5e-3
    force_noise: float = 0.05
    moment_noise: float = 2e-3
    delay: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        r = np.array(self.rotor_inertia, dtype=np.float64)
        if r.shape != (7,) or not np.all(np.isfinite(r)) or np.any(r < 0.0):
            raise InvalidInputError(f"rotor_inertia must be 7 finite values >= 0 kg m^2, got "
                                    f"{self.rotor_inertia!r}", name="rotor_inertia",
                                    value=self.rotor_inertia)
        r.setflags(write=False)
        object.__setattr__(self, "rotor_inertia", r)
        for name in ("q_noise", "v_noise", "force_noise", "moment_noise"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x >= 0.0):
                raise InvalidInputError(f"{name} must be >= 0, got {x!r}", name=name, value=x)
        if self.delay not in (0, 1):
            raise InvalidInputError(f"delay must be 0 or 1 period, got {self.delay!r}",
                                    name="delay", value=self.delay)

    @classmethod
    def realistic(cls, arm: Arm, *, seed: int = 0) -> PlantParameters:
        """The stated plant of the module docstring for ``arm``."""
        fr = FrictionModel.from_model(arm)
        plant_fr = FrictionModel(1.25 * fr.damping, 1.3 * fr.coulomb, fr.smoothing_velocity)
        return cls(np.array(ROTOR_INERTIA), plant_fr, seed=seed)

    @classmethod
    def ideal(cls, arm: Arm) -> PlantParameters:
        """The controller's own model: no rotor inertia, URDF friction, no noise, no delay."""
        return cls(np.zeros(7), FrictionModel.from_model(arm), 0.0, 0.0, 0.0, 0.0, 0)

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON description."""
        return {"rotor_inertia_kgm2": self.rotor_inertia.tolist(),
                "friction_viscous_Nms": self.friction.damping.tolist(),
                "friction_coulomb_Nm": self.friction.coulomb.tolist(),
                "friction_smoothing_velocity": self.friction.smoothing_velocity,
                "q_noise_rad": self.q_noise, "v_noise_rad_s": self.v_noise,
                "force_noise_N": self.force_noise, "moment_noise_Nm": self.moment_noise,
                "delay_periods": self.delay, "seed": self.seed}
