"""A recorded trial as the person's motion: body-frame joint angles and shoulder displacement.

The trial's joint centres and hand frame are expressed in the participant's body frame
(:func:`exo_ctrl.mocap.human_arm.to_arm_frame`, the default ``frame="body"``), turned
into the subject-scaled arm's joint angles (:func:`~exo_ctrl.mocap.human_arm.human_joint_angles`),
and the shoulder centre's own motion relative to the thorax (its body-frame position
minus its mean over the trial) becomes the displacement d of
:class:`~exo_ctrl.interaction.motion.PersonMotion`. The exoskeleton's base sits at the
mean shoulder centre. The body frame is taken as inertial with gravity along its -z
(a seated person with the trunk restrained, as in the paper's experiment); the trunk's
own tilt is reported, not simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import DataFormatError
from exo_ctrl.interaction.anthropometry import PersonArm
from exo_ctrl.interaction.motion import PersonMotion

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrialMotion:
    """A trial ready to simulate.

    Attributes:
        label: File stem.  task: Task letter.  number: Trial number.
        motion: The person's motion.
        p_world_chest: Chest marker (STRN) in the exoskeleton's frame [m], (3,): the
            estimator's Pch (the trunk is restrained: its mean over the first 0.5 s).
        frames_used: Frames of the longest run of usable frames simulated.
        frames_total: Frames in the recording.
        shoulder_excursion: Largest |d| of the shoulder centre from its mean [m].
        shoulder_rms: RMS of |d| [m].
    """

    label: str
    task: str
    number: int
    motion: PersonMotion
    p_world_chest: FloatArray
    frames_used: int
    frames_total: int
    shoulder_excursion: float
    shoulder_rms: float


def _longest_run(ok: npt.NDArray[np.bool_]) -> tuple[int, int]:
    """(start, stop) of the longest run of True."""
    best, start, run0 = (0, 0), None, 0
    for i, x in enumerate(np.append(ok, False)):
        if x and start is None:
            start = i
        elif not x and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    del run0
    return best


def trial_motion(person: PersonArm, arm: Arm, loaded: object, *, dt: float = 1e-3,
                 cutoff_hz: float = 6.0, shoulder_motion: bool = True) -> TrialMotion:
    """The person's motion of one loaded trial (:class:`exo_ctrl.mocap.ue_adl.LoadedTrial`).

    Args:
        person: The person's arm.  arm: The subject-scaled kinematic arm.
        loaded: The loaded trial.
        dt: Control period [s].
        cutoff_hz: Low-pass cutoff of the joint angles and shoulder displacement [Hz].
        shoulder_motion: Keep the shoulder's own motion (False: d = 0, for comparison).

    Raises:
        DataFormatError: Fewer than 50 usable consecutive frames, or no body frame.
    """
    from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame

    traj = loaded.arm  # type: ignore[attr-defined]
    trial = loaded.trial  # type: ignore[attr-defined]
    fr = to_arm_frame(traj, arm)
    h = human_joint_angles(arm, fr, respect_limits=False)
    if traj.body is None:
        raise DataFormatError(f"{trial.label}: no body frame", file=str(trial.path))
    d_body = traj.body.to_body(traj.p_shoulder)
    ok = fr.valid & h.solved & np.all(np.isfinite(d_body), axis=1) & np.all(
        np.isfinite(h.q), axis=1)
    a, b = _longest_run(ok)
    if b - a < 50:
        raise DataFormatError(f"{trial.label}: only {b - a} consecutive usable frames",
                              file=str(trial.path))
    sl = slice(a, b)
    t = np.asarray(traj.time)[sl]
    t = t - t[0]
    d = d_body[sl] - d_body[sl].mean(axis=0)
    if not shoulder_motion:
        d = np.zeros_like(d)
    motion = PersonMotion.from_samples(person, t, h.q[sl], d, fr.swivel[sl], dt=dt,
                                       cutoff_hz=cutoff_hz)
    chest = fr.p_world_chest[sl] + (d_body[sl] - d_body[sl].mean(axis=0))
    n0 = max(1, int(round(0.5 / max(float(np.median(np.diff(t))), 1e-6))))
    p_chest = chest[:n0].mean(axis=0)
    dn = np.linalg.norm(d, axis=1)
    return TrialMotion(trial.label, trial.task, trial.number, motion, p_chest, b - a,
                       int(ok.shape[0]), float(dn.max()), float(np.sqrt(np.mean(dn ** 2))))
