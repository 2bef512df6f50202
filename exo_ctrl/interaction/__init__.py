"""The person strapped to the exoskeleton: anthropometry, motion, straps, plant, simulator.

The interaction-energy study of Kim & Rosen 2015 (Table 3) in simulation: a
subject-scaled human arm (:mod:`.anthropometry`) moves as recorded (:mod:`.motion`)
and drags the exoskeleton through three straps (:mod:`.straps`); the exoskeleton is a
plant that is not the controller's model (:mod:`.plant`), simulated behind the
hardware boundary (:mod:`.coupled`).
"""

from __future__ import annotations

from exo_ctrl.interaction.anthropometry import (
    DE_LEVA_1996,
    Anthropometry,
    PersonArm,
    SegmentParameters,
    person_arm,
    read_anthropometry,
)
from exo_ctrl.interaction.coupled import CoupledResult, StrappedSimulator
from exo_ctrl.interaction.motion import PersonMotion
from exo_ctrl.interaction.plant import ROTOR_INERTIA, PlantParameters
from exo_ctrl.interaction.straps import CUFF_FRAMES, Strap, StrapParameters, limb_straps

__all__ = [
    "CUFF_FRAMES",
    "DE_LEVA_1996",
    "ROTOR_INERTIA",
    "Anthropometry",
    "CoupledResult",
    "PersonArm",
    "PersonMotion",
    "PlantParameters",
    "SegmentParameters",
    "StrappedSimulator",
    "Strap",
    "StrapParameters",
    "limb_straps",
    "person_arm",
    "read_anthropometry",
]
