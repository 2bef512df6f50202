"""The interaction-energy study (Kim & Rosen 2015, Table 3): conditions, one trial, the summary.

Every condition runs the same controller gains: ``transparent`` is compensation plus
cuff force feedback (:class:`~exo_ctrl.control.transparency.InteractionController`);
``paper``, ``default`` and ``ideal`` add swivel support (a
:class:`~exo_ctrl.control.controller.SwivelController`, null-space or joint-PD law)
toward the paper's estimator, the shipped default estimator, and the person's measured
swivel. The metric, per trial: E = sum over the three cuffs of int |F.v| dt, F the
person's wrench on the cuff and v the exoskeleton cuff frame's twist; the peak cuff
force; per task the mean over trials, overall the mean over tasks (as Table 3's
15.62 J is the mean of its four sets), and the reduction against ``transparent``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl.arm import Arm
from exo_ctrl.control.controller import SwivelController
from exo_ctrl.control.gains import ControllerGains
from exo_ctrl.control.hardware import control_loop
from exo_ctrl.control.safety import SafetyLimits
from exo_ctrl.control.sources import SwivelContext, SwivelSource
from exo_ctrl.control.transparency import ForceFeedbackGains, InteractionController
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.geometry import swivel_point
from exo_ctrl.interaction.anthropometry import PersonArm
from exo_ctrl.interaction.coupled import CoupledResult, StrappedSimulator
from exo_ctrl.interaction.motion import PersonMotion
from exo_ctrl.interaction.plant import PlantParameters
from exo_ctrl.interaction.recording import TrialMotion
from exo_ctrl.interaction.straps import StrapParameters, limb_straps

FloatArray = npt.NDArray[np.float64]

CONDITIONS = ("transparent", "paper", "default", "ideal")
SUPPORT_LAWS = ("null_space", "joint_pd")
#: Table 3 of the paper, labels un-swapped (NOTES.md): sets 1-4 = tasks F, A, D, C.
PAPER_TABLE3 = {"without_J": {"F": 10.84, "A": 13.77, "D": 19.01, "C": 18.87},
                "with_J": {"F": 8.53, "A": 12.32, "D": 16.34, "C": 12.45},
                "reduction_pct": {"F": 21.3, "A": 10.5, "D": 14.0, "C": 34.0},
                "overall_without_J": 15.62, "overall_with_J": 12.41,
                "overall_reduction_pct": 20.6}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def support_gains(stiffness: float = 0.0, damping: float = 10.0) -> ControllerGains:
    """The study's swivel support: a yielding one, s = k_p e + k_d (phi_cmd' - phi').

    Chosen on ADL007 trial 2 (first 3 s of each task; the participant then left out of
    every reported figure) over k_p in {0, 25, 100, 400, 1600} 1/s^2 and k_d in
    {5..80} 1/s, by the held-out default estimator's energy: stiffer support follows an
    exact swivel better (the ideal condition's E falls as k_p grows) but pulls the elbow
    toward every error of an estimate, and the estimators' errors then cost more than the
    support gives (see the README). Not fed forward: the command's reference model lags a
    moving target, and its acceleration, fed forward, pushed against a person who already
    moved the arm there. No drift compensation: the support acts on the swivel only; the
    hand is the person's. Rate limit 20 rad/s: beyond the recorded swivel rates, as the
    study's speed limits (:class:`StudySettings`). The command's limits bind relative to
    the swivel coordinate's spin (``follow_frame_spin``, the controller's default); the
    choice of 0/10 held when the grid was run again with it (held-out default +0.4 / +0.2 %
    at k_f = 1 / 0, every stiffer support -6 % or worse). The paper's law (joint PD,
    400/40) damps toward the IK configuration's rate (``joint_damping_to_target``): damping
    the absolute joint velocity brakes all of the person's motion (ADL007 slice, k_f = 1,
    ideal target: E 18.7 J against 3.0 J, transparent 3.07 J).
    """
    return ControllerGains(swivel_stiffness=stiffness, swivel_damping=damping,
                           swivel_feedforward=False, drift_compensation=False,
                           swivel_rate_limit=20.0, joint_damping_to_target=True)


@dataclass(frozen=True)
class StudySettings:
    """What every condition shares.

    Attributes:
        strap: Strap parameters of all three cuffs.
        force: Cuff force-feedback gains.
        gains: Swivel controller gains (default :func:`support_gains`).
        realistic_plant: The plant of :meth:`PlantParameters.realistic` (else the
            controller's own model).
        plant_seed: Seed of the sensor noise.
        safety: The support controller's safety layer. The transparent condition has none,
            so by default its everyday joint damping (base_damping) is off and its speed
            brake and over-speed stop sit beyond the recorded speeds (onset 5, trip 10 times
            the velocity limits: the person's forearm rotation reaches 5.4 rad/s in comb
            hair, above the UL-EXO7's 4 rad/s, and a controlled stop would brake the person):
            the conditions then differ by the swivel support alone. The swivel command's
            rate cap (self_motion_speed, 4.5 times the limits) moves with them: at the
            UL-EXO7's 0.6 the cap reached zero whenever the person moved a joint faster than
            0.6 of its limit, the command stopped, and the support held the elbow against
            the person (ADL007 trial 2, first 3 s: rate-limited in 17 % of the periods).
    """

    strap: StrapParameters = field(default_factory=StrapParameters)
    force: ForceFeedbackGains = field(default_factory=ForceFeedbackGains)
    gains: ControllerGains = field(default_factory=support_gains)
    realistic_plant: bool = True
    plant_seed: int = 0
    safety: SafetyLimits = field(default_factory=lambda: SafetyLimits(
        base_damping=0.0, speed_damping_onset=5.0, over_speed=10.0, self_motion_speed=4.5))


@dataclass(frozen=True)
class TrialOutcome:
    """One trial under one condition.

    Attributes:
        label, task: The trial.  condition: One of :data:`CONDITIONS`.  law: Support law
            ("-" for transparent).
        energy: E [J].  cuff_energy: Per cuff [J], (3,).  peak_force: Per cuff [N], (3,).
        balance: Relative energy-balance residual.
        swivel_error_rms: RMS of the exoskeleton's swivel minus the person's [rad], over
            the frames with the person's elbow bent more than 30 deg (swivel defined).
        person_torque_rms: RMS of the person's joint torques [N m], (7,).
        simulated: Simulated time [s].  wall: Wall time [s].
    """

    label: str
    task: str
    condition: str
    law: str
    energy: float
    cuff_energy: tuple[float, ...]
    peak_force: tuple[float, ...]
    balance: float
    swivel_error_rms: float
    person_torque_rms: tuple[float, ...]
    simulated: float
    wall: float


def exo_for_person(arm: Arm, motions: Sequence[PersonMotion], margin: float = 0.15
                   ) -> tuple[Arm, dict[str, tuple[float, float]]]:
    """The exoskeleton with its joint range widened to hold the person's recorded motion.

    The person's joint angles can leave the UL-EXO7's range (e.g. forearm pronation past
    210 deg): the controller would then flag the input as out of range and hold, and the
    soft stops and the feasible-swivel clamp would fight the straps. The study is about
    the interaction inside the range, so each joint's range is widened, where needed, to
    the recorded extremes plus ``margin`` [rad].

    Returns:
        (the widened arm, {joint name: (new lower, new upper)} for the joints widened).
    """
    import dataclasses

    q = np.concatenate([m.q for m in motions])
    lo = np.minimum(arm.lower, q.min(axis=0) - margin)
    hi = np.maximum(arm.upper, q.max(axis=0) + margin)
    changed = {arm.joint_names[i]: (float(lo[i]), float(hi[i])) for i in range(7)
               if lo[i] < arm.lower[i] or hi[i] > arm.upper[i]}
    if not changed:
        return arm, {}
    model = arm.model.copy()
    model.lowerPositionLimit[:] = lo
    model.upperPositionLimit[:] = hi
    for a in (lo, hi):
        a.setflags(write=False)
    return dataclasses.replace(arm, model=model, lower=lo, upper=hi), changed


@dataclass(frozen=True, eq=False)
class MeasuredElbowSwivel:
    """The ``ideal`` target: the person's measured elbow, as a swivel in the robot's frame.

    phi_target = the swivel of the person's elbow centre at the sample's time about the
    exoskeleton's own shoulder and wrist centres (the context's), so that the target names
    the elbow point that sits on the person's. The person's swivel about their own wrist
    (:attr:`PersonMotion.swivel_at_base`) names a different point wherever the straps let
    the two wrists part, most with the hand near straight above or below the shoulder,
    where the swivel's frame turns fastest with the shoulder-wrist axis (ADL007 trial 2,
    first 3 s of combing, stiff 1600/80 support, k_f = 0: E 7.78 J against 8.30 J, 9.78 J
    transparent).

    Attributes:
        motion: The person's motion.  down: The exoskeleton's swivel reference (unit).
    """

    motion: PersonMotion
    down: tuple[float, float, float]

    def __call__(self, ctx: SwivelContext) -> float:
        """The swivel of the person's elbow at ``ctx.t`` in the robot's shoulder-wrist frame."""
        E = self.motion.p_elbow[self.motion.index(ctx.t)]
        S, W = ctx.p_world_shoulder, ctx.p_world_wrist
        phi, _flags = swivel_point((float(S[0]), float(S[1]), float(S[2])),
                                   (float(E[0]), float(E[1]), float(E[2])),
                                   (float(W[0]), float(W[1]), float(W[2])), self.down)
        return phi


def measured_swivel_source(motion: PersonMotion, arm: Arm) -> SwivelSource:
    """The ``ideal`` target for the exoskeleton ``arm``: :class:`MeasuredElbowSwivel`."""
    return MeasuredElbowSwivel(motion, tuple(float(x) for x in arm.down))


def person_joint_torques(person: PersonArm, motion: PersonMotion, result: CoupledResult,
                         every: int = 10) -> FloatArray:
    """The person's joint torques [N m], (K, 7), every ``every`` periods.

    tau_h = RNEA(q_h, v_h, a_h) with gravity g - d'' (the shoulder's acceleration), minus
    sum_i J_i^T W_i for the straps' wrenches on the person, W = -F at the person's cuff
    point (the moment carried over the strap: m_h = -m - (p_exo - p_person) x f).
    """
    model = person.model.copy()
    data = model.createData()
    fids = [model.getFrameId(f) for f in motion.cuff_frames]
    g0 = np.array(model.gravity.linear)
    ks = np.arange(0, result.t.shape[0], every)
    out = np.empty((ks.shape[0], 7))
    for i, k in enumerate(ks):
        kk = 2 * int(k)
        model.gravity.linear = g0 - motion.d_ddot[kk]
        tau = np.array(pin.rnea(model, data, motion.q[kk], motion.v[kk], motion.a[kk]))
        pin.computeJointJacobians(model, data, motion.q[kk])
        pin.updateFramePlacements(model, data)
        for c, f in enumerate(fids):
            J = pin.getFrameJacobian(model, data, f, _LWA)
            fw, mw = result.cuff_wrench_world[k, c, :3], result.cuff_wrench_world[k, c, 3:]
            r = result.p_world_cuff[k, c] - motion.p_cuff[kk, c]
            wh = np.concatenate([-fw, -mw - np.cross(r, fw)])
            tau -= J.T @ wh
        out[i] = tau
    return out


def simulate_trial(arm: Arm, person: PersonArm, trial: TrialMotion, condition: str,
                   source: SwivelSource | None, *, law: str = "null_space",
                   settings: StudySettings | None = None
                   ) -> tuple[TrialOutcome, CoupledResult]:
    """Simulate one trial under one condition.

    Args:
        arm: The exoskeleton (subject-scaled), the controller's model.
        person: The person's arm.
        trial: The trial's motion.
        condition: Its name (one of :data:`CONDITIONS`).
        source: The support's swivel source; None for no support (transparent).
        law: "null_space" or "joint_pd" (the paper's IK + joint impedance).
        settings: :class:`StudySettings`.

    Raises:
        InvalidInputError: Unknown condition or law.
    """
    from exo_ctrl.swivel import swivel_angle

    if condition not in CONDITIONS:
        raise InvalidInputError(f"condition must be one of {CONDITIONS}, got {condition!r}",
                                name="condition", value=condition)
    if law not in SUPPORT_LAWS:
        raise InvalidInputError(f"law must be one of {SUPPORT_LAWS}, got {law!r}",
                                name="law", value=law)
    st = StudySettings() if settings is None else settings
    motion = trial.motion
    plant = (PlantParameters.realistic(arm, seed=st.plant_seed) if st.realistic_plant
             else PlantParameters.ideal(arm))
    sim = StrappedSimulator(arm, motion, limb_straps(arm, st.strap, motion.cuff_frames), plant)
    support = None
    if source is not None:
        support = SwivelController(arm, source, gains=st.gains, law=law,
                                   ik="auto" if law == "joint_pd" else None, dt=motion.dt,
                                   safety=st.safety)
    ctl = InteractionController(arm, sim.cuff_frames, support=support, gains=st.force,
                                controller_gains=st.gains, dt=motion.dt)
    t0 = time.perf_counter()
    control_loop(sim, ctl.step, motion.periods)
    wall = time.perf_counter() - t0
    res = sim.result()
    phi_exo = np.unwrap(np.asarray(swivel_angle(arm, res.q[:-1]), dtype=np.float64))
    phi_h = motion.swivel_at_base[0:2 * res.t.shape[0]:2]
    err = (phi_exo - phi_h + math.pi) % (2.0 * math.pi) - math.pi
    bent = np.abs(motion.q[0:2 * res.t.shape[0]:2, 3]) > math.radians(30.0)
    err = err[bent] if np.any(bent) else np.zeros(1)
    tau_h = person_joint_torques(person, motion, res)
    force = np.linalg.norm(res.cuff_wrench_world[:, :, :3], axis=2).max(axis=0)
    out = TrialOutcome(trial.label, trial.task, condition, "-" if source is None else law,
                       res.interaction_energy, tuple(res.cuff_work_abs.tolist()),
                       tuple(force.tolist()), res.balance_relative,
                       float(np.sqrt(np.mean(err ** 2))),
                       tuple(np.sqrt(np.mean(tau_h ** 2, axis=0)).tolist()),
                       float(res.t.shape[0] * motion.dt), wall)
    return out, res


def summarize(outcomes: Sequence[TrialOutcome], tasks: Sequence[str]) -> dict[str, Any]:
    """Per condition (and law): mean energy per task and overall, peak forces, reductions.

    Returns a dict keyed "<condition>" for transparent and "<condition>/<law>" for the
    supported ones, each with energy_J (mean over tasks of the per-task means), per_task,
    peak_force_N (max over trials, per cuff), person_torque_rms_Nm (mean over trials),
    swivel_error_rms_deg, trials.
    """
    groups: dict[str, list[TrialOutcome]] = {}
    for o in outcomes:
        key = o.condition if o.law == "-" else f"{o.condition}/{o.law}"
        groups.setdefault(key, []).append(o)
    out: dict[str, Any] = {}
    for key, os_ in groups.items():
        per_task = {}
        for t in tasks:
            sel = [o for o in os_ if o.task == t]
            if sel:
                per_task[t] = {"energy_J": float(np.mean([o.energy for o in sel])),
                               "peak_force_N": np.max([o.peak_force for o in sel],
                                                      axis=0).tolist(),
                               "trials": len(sel)}
        out[key] = {
            "energy_J": float(np.mean([v["energy_J"] for v in per_task.values()])),
            "per_task": per_task,
            "cuff_energy_J": np.mean([o.cuff_energy for o in os_], axis=0).tolist(),
            "peak_force_N": np.max([o.peak_force for o in os_], axis=0).tolist(),
            "person_torque_rms_Nm": np.mean([o.person_torque_rms for o in os_],
                                            axis=0).tolist(),
            "swivel_error_rms_deg": float(np.degrees(np.mean([o.swivel_error_rms
                                                               for o in os_]))),
            "max_balance_residual": float(max(o.balance for o in os_)),
            "trials": len(os_)}
    return out


def reduction_pct(summary: dict[str, Any], key: str, task: str | None = None) -> float | None:
    """100 (E_transparent - E_key) / E_transparent, overall or for one task; None if absent."""
    if key not in summary or "transparent" not in summary:
        return None
    if task is None:
        e0, e1 = summary["transparent"]["energy_J"], summary[key]["energy_J"]
    else:
        if task not in summary[key]["per_task"] or task not in summary["transparent"]["per_task"]:
            return None
        e0 = summary["transparent"]["per_task"][task]["energy_J"]
        e1 = summary[key]["per_task"][task]["energy_J"]
    return 100.0 * (e0 - e1) / e0 if e0 > 0.0 else None
