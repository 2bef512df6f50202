"""Benchmarks of the strapped-human simulation: wall time per simulated second at 1 kHz."""

from __future__ import annotations

import time

import numpy as np

import exo_ctrl
from exo_ctrl.control import (
    ForceFeedbackGains,
    InteractionController,
    SwivelController,
    control_loop,
)
from exo_ctrl.interaction import (
    Anthropometry,
    PersonMotion,
    PlantParameters,
    StrappedSimulator,
    limb_straps,
    person_arm,
)
from exo_ctrl.interaction.study import measured_swivel_source


def run(ctx) -> list:
    from bench import Row  # provided by scripts/bench.py

    arm = exo_ctrl.load_arm(upper_arm_length=0.29, forearm_length=0.25)
    person = person_arm(arm, Anthropometry(75.0, 1.75, "male"))
    q0 = np.radians([10.0, 30.0, 0.0, 80.0, 20.0, 0.0, 0.0])
    q1 = np.radians([30.0, 70.0, 20.0, 50.0, 30.0, 10.0, 0.0])
    dur = 0.5 if ctx.quick else 2.0
    t = np.linspace(0.0, dur, int(dur * 100) + 1)
    s = np.clip(t / dur, 0.0, 1.0)
    s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    motion = PersonMotion.from_samples(person, t, q0 + s[:, None] * (q1 - q0), cutoff_hz=None)
    rows = []
    plant = PlantParameters.realistic(arm)
    for name, support in (("transparent (compensation + cuff force feedback)", None),
                          ("ideal support, null-space law",
                           SwivelController(arm, measured_swivel_source(motion, arm)))):
        sim = StrappedSimulator(arm, motion, limb_straps(arm), plant)
        ctl = InteractionController(arm, sim.cuff_frames, support=support,
                                    gains=ForceFeedbackGains(1.0))
        t0 = time.perf_counter()
        c0 = time.process_time()
        control_loop(sim, ctl.step, motion.periods)
        wall = (time.perf_counter() - t0) / motion.duration
        cpu = (time.process_time() - c0) / motion.duration
        us = 1e6 * wall / 1000.0
        rows.append(Row("interaction", f"strapped sim, 1 kHz period: {name}", us, "us",
                        ctx.ratio(us), "<= 2000 us (2 s per simulated s)",
                        f"{wall:.2f} s wall ({cpu:.2f} s CPU) per simulated second"))
    return rows
