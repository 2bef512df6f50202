"""Tests of exo_ctrl.interaction: straps, person model, energy balance, the study's conditions."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl.control import (
    ControllerGains,
    ForceFeedbackGains,
    InteractionController,
    control_loop,
)
from exo_ctrl.exceptions import DataFormatError, InvalidInputError
from exo_ctrl.interaction import (
    Anthropometry,
    PersonMotion,
    PlantParameters,
    Strap,
    StrapParameters,
    StrappedSimulator,
    limb_straps,
    person_arm,
    read_anthropometry,
)
from exo_ctrl.interaction.straps import log3_batch, strap_wrenches
from exo_ctrl.interaction.study import (
    StudySettings,
    person_joint_torques,
    reduction_pct,
    simulate_trial,
    summarize,
)


@pytest.fixture(scope="module")
def scaled():
    """A subject-scaled arm and a 75 kg, 1.75 m man's arm on it."""
    arm = exo_ctrl.load_arm(upper_arm_length=0.29, forearm_length=0.25)
    return arm, person_arm(arm, Anthropometry(75.0, 1.75, "male"))


Q_BENT = np.radians([20.0, 30.0, 10.0, 70.0, 20.0, 10.0, 0.0])


def _still(person, q, duration=0.3):
    """A person holding the joint angles q."""
    t = np.linspace(0.0, duration, 31)
    return PersonMotion.from_samples(person, t, np.repeat(q[None], t.size, axis=0),
                                     cutoff_hz=None)


def test_strap_wrench_on_known_displacement():
    """Across, along and twist stiffness and damping act as stated, in the cuff frame."""
    p = StrapParameters(across=3000.0, along=2000.0, bending=10.0, twist=2.0, damping_time=0.01)
    strap = Strap("c", np.array([0.0, 0.0, 1.0]), p)
    R = pin.exp3(np.array([0.3, -0.2, 0.5]))  # the cuff frame, turned in the world
    p_cuff = np.array([0.1, 0.2, 0.3])
    d_local = np.array([0.004, -0.002, 0.003])
    R_person = R @ pin.exp3(np.array([0.0, 0.0, 0.05]))  # twisted 0.05 rad about the axis
    z = np.zeros(3)
    w = strap.wrench(R, p_cuff, z, z, R_person, p_cuff + R @ d_local, z, z)
    np.testing.assert_allclose(w[:3], [3000.0 * 0.004, -3000.0 * 0.002, 2000.0 * 0.003],
                               atol=1e-12)
    np.testing.assert_allclose(w[3:], [0.0, 0.0, 2.0 * 0.05], atol=1e-12)
    bent = strap.wrench(R, p_cuff, z, z, R @ pin.exp3(np.array([0.02, 0.0, 0.0])), p_cuff,
                        z, z)
    np.testing.assert_allclose(bent[3:], [10.0 * 0.02, 0.0, 0.0], atol=1e-12)
    v_rel = np.array([0.1, 0.0, -0.2])  # the person moving relative to the cuff
    damped = strap.wrench(R, p_cuff, z, z, R, p_cuff, R @ v_rel, z)
    np.testing.assert_allclose(damped[:3], [0.01 * 3000.0 * 0.1, 0.0, -0.01 * 2000.0 * 0.2],
                               atol=1e-12)


def test_batched_straps_match_single(rng):
    """strap_wrenches of three straps equals Strap.wrench one by one; log3_batch = pin.log3."""
    straps = [Strap(f"c{i}", rng.normal(size=3), StrapParameters().scaled(0.5 + i))
              for i in range(3)]
    H = np.stack([pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)).homogeneous
                  for _ in range(3)])
    tw = rng.normal(size=(3, 6))
    Rp = np.stack([H[c, :3, :3] @ pin.exp3(0.2 * rng.normal(size=3)) for c in range(3)])
    pp, vp, wp = rng.normal(size=(3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    local, world, power = strap_wrenches(straps, H, tw, Rp, pp, vp, wp)
    for c, s in enumerate(straps):
        one = s.wrench(H[c, :3, :3], H[c, :3, 3], tw[c, :3], tw[c, 3:], Rp[c], pp[c], vp[c],
                       wp[c])
        np.testing.assert_allclose(local[c], one, atol=1e-10)
        np.testing.assert_allclose(world[c, :3], H[c, :3, :3] @ one[:3], atol=1e-10)
        assert math.isclose(power[c], world[c, :3] @ tw[c, :3] + world[c, 3:] @ tw[c, 3:],
                            abs_tol=1e-10)
    Rs = np.stack([pin.exp3(rng.normal(size=3)) for _ in range(50)] + [np.eye(3)])
    np.testing.assert_allclose(log3_batch(Rs), np.stack([pin.log3(R) for R in Rs]), atol=1e-9)


def test_limb_straps_axis_along_each_segment(scaled):
    """Each strap's long axis is the segment direction at the zero pose, in the cuff frame."""
    arm, _ = scaled
    straps = limb_straps(arm)
    assert [s.frame for s in straps] == ["upper_arm_cuff", "forearm_cuff", "hand"]
    for s in straps:  # at the zero pose the arm hangs straight down; cuff frames are unrotated
        np.testing.assert_allclose(s.axis, [0.0, 0.0, -1.0], atol=1e-12)
    with pytest.raises(InvalidInputError, match="not on the upper arm"):
        limb_straps(arm, frames=("shoulder_center",))


def test_person_arm_follows_de_leva(scaled):
    """Segment masses are de Leva's fractions; the upper arm's CoM sits 57.72 % down S->E."""
    arm, person = scaled
    np.testing.assert_allclose(person.segment_masses, [0.0271 * 75, 0.0162 * 75, 0.0061 * 75])
    model = person.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(7))
    j = model.frames[arm.frame_ids["elbow_center"]].parentJoint
    com = data.oMi[j].act(model.inertias[j].lever)
    np.testing.assert_allclose(com, [0.0, 0.0, -0.5772 * 0.29], atol=1e-12)
    total = sum(model.inertias[i].mass for i in range(1, model.njoints))
    assert math.isclose(total, sum(person.segment_masses))
    with pytest.raises(InvalidInputError, match="sex"):
        Anthropometry(70.0, 1.7, "x")


def test_read_anthropometry(tmp_path):
    """participants.csv rows become an Anthropometry; a missing participant is an error."""
    f = tmp_path / "participants.csv"
    f.write_text("participant,sex,height_m,weight_kg\nP1,F,1.6,55\n")
    a = read_anthropometry(str(f), "P1")
    assert (a.sex, a.height, a.body_mass) == ("female", 1.6, 55.0)
    with pytest.raises(DataFormatError, match="P2"):
        read_anthropometry(str(f), "P2")


def test_energy_balance_of_a_passive_coupled_system(scaled):
    """Unpowered exo released off the still person: Delta(T+V) = friction + cuff work, to 1e-6."""
    arm, person = scaled
    motion = _still(person, Q_BENT, 0.5)
    sim = StrappedSimulator(arm, motion, limb_straps(arm), PlantParameters.realistic(arm),
                            q0=Q_BENT + 0.03, v0=np.full(7, 0.2))
    for _ in range(motion.periods):
        sim.read()
        sim.write(np.zeros(7))
    r = sim.result()
    assert r.motor_work == 0.0 and r.friction_loss > 0.0
    assert abs(r.energy_end - r.energy_start) > 0.05  # something happened
    assert r.balance_relative < 1e-6


def test_still_person_in_compensated_exo_exchanges_no_energy(scaled):
    """A person holding still in an exactly compensated exoskeleton exchanges no energy."""
    arm, person = scaled
    motion = _still(person, Q_BENT, 0.3)
    sim = StrappedSimulator(arm, motion, limb_straps(arm), PlantParameters.ideal(arm))
    ctl = InteractionController(arm, sim.cuff_frames, gains=ForceFeedbackGains(1.0))
    control_loop(sim, ctl.step, motion.periods)
    r = sim.result()
    assert r.interaction_energy < 1e-8
    assert np.abs(r.cuff_wrench_world).max() < 1e-6
    assert np.abs(r.q - Q_BENT).max() < 1e-9


def test_person_torques_are_gravity_when_still_and_free(scaled):
    """With no strap wrench the still person's torques are the arm's own gravity torques."""
    arm, person = scaled
    motion = _still(person, Q_BENT, 0.3)
    sim = StrappedSimulator(arm, motion, limb_straps(arm), PlantParameters.ideal(arm))
    ctl = InteractionController(arm, sim.cuff_frames)
    control_loop(sim, ctl.step, motion.periods)
    tau = person_joint_torques(person, motion, sim.result(), every=100)
    g = pin.computeGeneralizedGravity(person.model, person.model.createData(), Q_BENT)
    np.testing.assert_allclose(tau, np.repeat(np.asarray(g)[None], tau.shape[0], 0), atol=1e-6)


def _reach_with_elbow_swing(arm, person):
    """Hand nearly still while the person swings the elbow out by 35 deg (min-jerk, 1 s)."""
    from exo_ctrl.simulation import minimum_jerk

    T0 = exo_ctrl.forward_kinematics(arm, Q_BENT)
    phi0 = float(exo_ctrl.swivel_angle(arm, Q_BENT))
    t = np.linspace(0.0, 1.4, 141)
    qs, q = [], Q_BENT
    for tk in t:
        s = minimum_jerk((tk - 0.2) / 1.0)[0]
        T = T0.copy()
        T[:3, 3] += s * np.array([0.03, 0.0, 0.02])
        q = exo_ctrl.solve_ik(arm, T, phi0 - s * math.radians(35.0), q_ref=q,
                              respect_limits=False).q
        qs.append(q)
    from exo_ctrl.interaction.recording import TrialMotion

    motion = PersonMotion.from_samples(person, t, np.array(qs), cutoff_hz=None)
    return TrialMotion("synthetic", "F", 1, motion, np.array([0.07, 0.18, -0.2]), 141, 141,
                       0.0, 0.0)


def test_ideal_support_exchanges_less_than_transparent(scaled):
    """On a reach whose elbow swings away from the free exo's, ideal support lowers E.

    Transparent here is gravity and friction compensation alone (k_f = 0): the real plant's
    rotor inertia and under-compensated friction keep the free elbow behind the person's.
    """
    from exo_ctrl.interaction.study import measured_swivel_source

    arm, person = scaled
    trial = _reach_with_elbow_swing(arm, person)
    st = StudySettings(force=ForceFeedbackGains(0.0), gains=ControllerGains())
    transparent, _ = simulate_trial(arm, person, trial, "transparent", None, settings=st)
    ideal, _ = simulate_trial(arm, person, trial, "ideal",
                              measured_swivel_source(trial.motion, arm), settings=st)
    assert transparent.balance < 0.01 and ideal.balance < 0.01
    assert ideal.energy < 0.9 * transparent.energy
    summary = summarize([transparent, ideal], "F")
    assert reduction_pct(summary, "ideal/null_space") > 10.0
    with pytest.raises(InvalidInputError, match="condition"):
        simulate_trial(arm, person, trial, "nope", None)
