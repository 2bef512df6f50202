"""The swivel controller replaying a recorded person's arm motion (real data; skips without)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from exo_ctrl.arm import load_arm
from exo_ctrl.control import ControlFlag, SwivelController
from exo_ctrl.interaction import person_arm, read_anthropometry
from exo_ctrl.interaction.recording import trial_motion
from exo_ctrl.interaction.study import (
    StudySettings,
    exo_for_person,
    measured_swivel_source,
    support_gains,
)
from exo_ctrl.mocap.ue_adl import load_participant_arm


@pytest.fixture(scope="module")
def comb_hair(data_dir):
    """ADL003 combing, trial 2, first 4 s: the hand above the shoulder, where the swivel
    measured from "down" spins at up to 11 rad/s (recorded) while the elbow hardly moves."""
    root = data_dir / "ue_adl"
    pa = load_participant_arm(root, "ADL003", "right", tasks=["C"], trials=[2])
    arm = load_arm(side="right", upper_arm_length=pa.lengths.upper_arm_length,
                   forearm_length=pa.lengths.forearm_length)
    person = person_arm(arm, read_anthropometry(str(root / "participants.csv"), "ADL003"))
    motion = trial_motion(person, arm, pa.trials[0], shoulder_motion=False).motion.truncated(4.0)
    exo, _ = exo_for_person(arm, [motion])
    return exo, motion


def _replay(exo, motion, follow):
    """Step the study's stiff support on the recorded q, v toward the measured swivel."""
    gains = dataclasses.replace(support_gains(1600.0, 80.0), follow_frame_spin=follow)
    ctl = SwivelController(exo, measured_swivel_source(motion, exo), gains=gains, dt=motion.dt,
                           safety=StudySettings().safety)
    lag, limited = [], 0
    for k in range(motion.periods):
        q, v = motion.q[2 * k], motion.v[2 * k]
        tau, st = ctl.step(q, v, k * motion.dt)
        assert np.all(np.isfinite(tau))
        if abs(q[3]) > math.radians(30.0):
            lag.append(abs(math.remainder(st.phi_command - st.phi_target, 2 * math.pi)))
        limited += bool(st.flags & ControlFlag.RATE_LIMITED)
    return math.degrees(max(lag)), limited / motion.periods


def test_command_keeps_up_with_a_recorded_swivel_that_spins_with_the_coordinate(comb_hair):
    """The command, shaped relative to the coordinate's spin from the exo's own wrist
    motion, stays within 2 deg of the person's swivel; shaped in the coordinate itself
    (the controller's 2 rad/s... here 20 rad/s and 40 rad/s^2 limits) it falls behind by
    more than 30 deg and is rate-limited most of the time the arm is raised."""
    exo, motion = comb_hair
    lag, limited = _replay(exo, motion, follow=True)
    lag0, limited0 = _replay(exo, motion, follow=False)
    assert lag < 2.0 and limited < 0.05
    assert lag0 > 30.0 and limited0 > 5 * limited
