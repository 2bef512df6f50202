"""Tests of exo_ctrl.control.safety in the loop: the safe state, over-speed, recovery, the brake."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from _scripts import load_script

from exo_ctrl import dynamics as dy
from exo_ctrl.control import ControlFlag, FixedSwivel, SafetyLimits, SwivelController
from exo_ctrl.control.safety import law_weight, speed_damping_acceleration
from exo_ctrl.exceptions import InvalidInputError
from exo_ctrl.kinematics import joint_centers
from exo_ctrl.simulation import Simulator
from exo_ctrl.swivel import swivel_angle

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _bent(arm):
    """A regular pose: mid-range, elbow bent 1.2 rad."""
    q = arm.neutral().copy()
    q[3] = 1.2
    return q


def _bent_configurations(arm, rng, n):
    qs = arm.random_configurations(4 * n, rng)
    mid = arm.neutral()
    qs = mid + 0.6 * (qs - mid)
    c = joint_centers(arm, qs)
    bent = np.linalg.norm(np.cross(c.elbow - c.shoulder, c.wrist - c.shoulder), axis=1) > 0.02
    return qs[bent][:n]


def _controller(arm, q, **kw):
    return SwivelController(arm, FixedSwivel(float(swivel_angle(arm, q))), ik=None, clamp=None,
                            **kw)


@pytest.mark.parametrize("kind", ["v_nan", "time_frozen", "q_nan"])
def test_fault_hold_brings_a_moving_arm_to_rest(arm, rng, kind):
    """A fault while every joint moves at half its limit: at rest within 0.5 s, and it stays."""
    q0 = _bent(arm)
    ctl = _controller(arm, q0)
    sim = Simulator(arm)
    sim.reset(q0, 0.5 * arm.velocity_limit * rng.choice([-1.0, 1.0], 7))
    ctl.step(sim.q, sim.v, 0.0)
    speeds, qs = [], []
    for _ in range(1000):  # 1 s of a permanent fault
        q, v, t = sim.q.copy(), sim.v.copy(), sim.t
        if kind == "v_nan":
            v[2] = np.nan
        elif kind == "q_nan":
            q[0] = np.nan
        else:
            t = 0.0
        tau, st = ctl.step(q, v, t)
        assert st.flags & ControlFlag.HOLDING and st.fault
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= arm.effort_limit + 1e-12)
        sim.step(tau)
        speeds.append(np.abs(sim.v).max())
        qs.append(sim.q.copy())
    assert speeds[0] > 1.0  # it really was moving
    assert max(speeds[499:]) < 1e-3  # at rest after 0.5 s ...
    assert np.abs(qs[-1] - qs[499]).max() < 1e-3  # ... and kept there
    assert np.abs(qs[-1] - q0).max() < 0.3  # stopped near where the fault began


def test_over_speed_stops_then_recovers(arm):
    """A joint at 1.3 x its limit: controlled stop (no jump), RECOVERED once, then control."""
    q0 = _bent(arm)
    ctl = _controller(arm, q0)
    sim = Simulator(arm)
    v0 = np.zeros(7)
    v0[1] = 1.3 * arm.velocity_limit[1]
    sim.reset(q0, v0)
    res = sim.run(ctl.step, 1.0)
    flags = [int(st.flags) for st in res.statuses]
    stop = [bool(f & ControlFlag.OVER_SPEED) for f in flags]
    assert stop[0] and flags[0] & ControlFlag.HOLDING and res.statuses[0].fault
    assert not any(f & (ControlFlag.INPUT_JUMP | ControlFlag.INPUT_OUT_OF_RANGE) for f in flags)
    n_stop = sum(stop)
    assert stop[:n_stop] == [True] * n_stop  # one stop, from the start
    limits = ctl.safety
    assert limits.resume_time <= n_stop * 1e-3 < 0.5
    recovered = [k for k, f in enumerate(flags) if f & ControlFlag.RECOVERED]
    assert recovered == [n_stop]
    speed_ratio = np.abs(res.v) / arm.velocity_limit
    assert speed_ratio[n_stop].max() < limits.resume_speed  # calm when it resumed
    assert np.all(np.diff(speed_ratio[:n_stop // 2, 1]) < 0.0)  # braking all along
    assert not any(f & ControlFlag.HOLDING for f in flags[n_stop:])


def test_genuine_fast_motion_is_over_speed_not_a_jump(arm):
    """q moving as its velocity says at 1.9 x the limit: OVER_SPEED; with v = 0 measured: JUMP."""
    q0 = _bent(arm)
    ctl = _controller(arm, q0)
    v = np.zeros(7)
    v[0] = 1.9 * arm.velocity_limit[0]
    ctl.step(q0, v, 0.0)
    for k in range(1, 5):
        _tau, st = ctl.step(q0 + v * k * 1e-3, v, k * 1e-3)
        assert st.flags & ControlFlag.OVER_SPEED and not st.flags & ControlFlag.INPUT_JUMP
    glitch = _controller(arm, q0)
    glitch.step(q0, np.zeros(7), 0.0)
    _tau, st = glitch.step(q0 + v * 1e-3, np.zeros(7), 1e-3)
    assert st.flags & ControlFlag.INPUT_JUMP and st.flags & ControlFlag.HOLDING


def test_single_glitch_recovers_on_the_next_consistent_sample(arm):
    """One sample 0.3 rad off: INPUT_JUMP and HOLDING; the next true sample: RECOVERED, no fault."""
    q0 = _bent(arm)
    ctl = _controller(arm, q0)
    ctl.step(q0, np.zeros(7), 0.0)
    bad = q0.copy()
    bad[4] += 0.3
    _tau, st = ctl.step(bad, np.zeros(7), 1e-3)
    assert st.flags & ControlFlag.INPUT_JUMP and st.flags & ControlFlag.HOLDING
    tau, st = ctl.step(q0, np.zeros(7), 2e-3)
    assert not st.fault and st.flags & ControlFlag.RECOVERED
    np.testing.assert_allclose(tau, dy.gravity_torque(arm, q0), atol=1e-9)  # at rest, on target


def test_speed_brake_acts_above_its_onset_only(arm):
    """A joint at 0.9 x its limit is braked (SPEED_LIMITED, decelerating); at 0.5 x it is not."""
    q = _bent(arm)
    fr = dy.FrictionModel.from_model(arm)
    data = arm.create_data()
    for j in (0, 3, 5):
        for frac, braked in ((0.5, False), (0.9, True)):
            ctl = _controller(arm, q)
            v = np.zeros(7)
            v[j] = frac * arm.velocity_limit[j]
            tau, st = ctl.step(q, v, 0.0)
            assert bool(st.flags & ControlFlag.SPEED_LIMITED) == braked
            a = pin.aba(arm.model, data, q, v, tau - fr.torque(v))
            if braked:  # at least the brake's share of the deceleration (the law faded)
                brake = speed_damping_acceleration(v.tolist(), arm.velocity_limit.tolist(),
                                                   ctl.safety)[j]
                assert a[j] * np.sign(v[j]) <= 0.5 * brake * np.sign(v[j]) < 0.0


def test_saturated_brake_keeps_its_direction(arm, rng):
    """A safe-state brake beyond the effort limits is scaled, not clipped: a parallel to -v."""
    for q in _bent_configurations(arm, rng, 3):
        ctl = _controller(arm, q)
        ctl.step(q, np.zeros(7), 0.0)  # at rest on target: the held command is pure gravity
        v = 1.9 * arm.velocity_limit * rng.choice([-1.0, 1.0], 7)
        tau, st = ctl.step(q, v, 0.0)  # time not increasing: the safe state
        assert st.flags & ControlFlag.TIME_INVALID and st.flags & ControlFlag.SATURATED
        assert np.all(np.abs(tau) <= arm.effort_limit + 1e-9)
        data = arm.create_data()
        a = pin.aba(arm.model, data, q, np.zeros(7), tau)  # M^-1 (tau - g)
        cos = a @ v / (np.linalg.norm(a) * np.linalg.norm(v))
        assert cos == pytest.approx(-1.0, abs=1e-9)


def test_self_motion_gain_fades_near_a_singularity(arm, rng):
    """Swivel acceleration scales by (top - max|z|) / (top - onset); no hand acceleration."""
    data = arm.create_data()
    fr = dy.FrictionModel.from_model(arm)
    for q in _bent_configurations(arm, rng, 20):
        J = pin.computeFrameJacobian(arm.model, data, q, arm.tool_frame_id, LWA)
        c = joint_centers(arm, q)
        ctl0 = _controller(arm, q)
        _phi, gE, gW, _ok = ctl0.swivel_gradient(tuple(c.elbow), tuple(c.wrist))
        pin.computeJointJacobians(arm.model, data, q)
        JE = pin.getFrameJacobian(arm.model, data, arm.frame_ids["elbow_center"], LWA)[:3]
        JW = pin.getFrameJacobian(arm.model, data, arm.frame_ids["wrist_center"], LWA)[:3]
        J_phi = np.asarray(gE) @ JE + np.asarray(gW) @ JW
        z = np.linalg.solve(np.vstack([J, J_phi]), np.eye(7)[6])  # independent of the law
        zmax = np.abs(z).max()
        if zmax < 1.5:
            continue
        onset, top = 0.5 * zmax, 2.0 * zmax
        w = (top - zmax) / (top - onset)
        phi_goal = float(swivel_angle(arm, q)) + 0.2
        accs = []
        for limits in (SafetyLimits(self_motion_gain_onset=onset, max_self_motion_gain=top),
                       SafetyLimits(self_motion_gain_onset=top, max_self_motion_gain=2 * top)):
            ctl = SwivelController(arm, FixedSwivel(phi_goal), ik=None, clamp=None,
                                   safety=limits)
            tau, _st = ctl.step(q, np.zeros(7), 0.0)
            a = pin.aba(arm.model, data, q, np.zeros(7), tau - fr.torque(np.zeros(7)))
            assert np.abs(J @ a).max() < 1e-8  # null space: no hand acceleration
            accs.append(J_phi @ a)
        assert accs[1] != 0.0
        assert accs[0] / accs[1] == pytest.approx(w, rel=1e-9)
        return
    pytest.skip("no pose with |z| > 1.5 drawn")


def test_law_weight_and_brake_are_continuous_at_their_edges():
    """The law's weight is 1 at the onset and 0 at the trip; the brake is 0 at the onset."""
    lim = SafetyLimits()
    vlim = [3.0] * 7
    assert law_weight(lim.speed_damping_onset, lim) == 1.0
    assert law_weight(lim.over_speed, lim) == 0.0
    assert speed_damping_acceleration([lim.speed_damping_onset * 3.0] * 7, vlim, lim) is None
    a = speed_damping_acceleration([-(lim.speed_damping_onset * 3.0 + 1e-6)] + [0.0] * 6, vlim,
                                   lim)
    assert 0.0 < a[0] < 1e-3 and a[1:] == [0.0] * 6


def test_bad_safety_limits_raise(arm):
    """Out-of-order speeds, a non-finite gain or a wrong type raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match="resume_speed < speed_damping_onset"):
        SafetyLimits(over_speed=0.5)
    with pytest.raises(InvalidInputError, match="stop_damping"):
        SafetyLimits(stop_damping=float("nan"))
    with pytest.raises(InvalidInputError, match="max_self_motion_gain"):
        SafetyLimits(self_motion_gain_onset=20.0)
    with pytest.raises(InvalidInputError, match="safety"):
        SwivelController(arm, FixedSwivel(0.0), safety={"over_speed": 1.2})
    with pytest.raises(InvalidInputError, match="self_motion_speed"):
        SafetyLimits(self_motion_speed=0.0)
    with pytest.raises(InvalidInputError, match="self_motion_speed < speed_damping_onset"):
        SafetyLimits(self_motion_speed=0.8)


def test_swivel_rate_cap_follows_self_motion_speed(arm, rng):
    """The command's rate cap is min_i (f v_lim,i - |v_i - z_i phi'|) / |z_i|, floored at 0.

    z = dq/dphi and J_phi are computed here independently: the hand Jacobian's null
    vector, scaled so that the finite-difference swivel gradient gives J_phi z = 1.
    """
    vlim = np.array(arm.velocity_limit)
    for q in _bent_configurations(arm, rng, 3):
        v = 0.45 * vlim * rng.choice([-1.0, 1.0], size=7)
        data = arm.create_data()
        J = pin.computeFrameJacobian(arm.model, data, q, arm.tool_frame_id, LWA)
        n = np.linalg.svd(J)[2][-1]
        h = 1e-6
        J_phi = np.array([(swivel_angle(arm, q + h * e) - swivel_angle(arm, q - h * e)) / (2 * h)
                          for e in np.eye(7)])
        z = n / float(J_phi @ n)
        rest = np.abs(v - z * float(J_phi @ v))
        for f in (0.3, 0.6, 4.5):
            safety = SafetyLimits(self_motion_speed=f, speed_damping_onset=5.0, over_speed=10.0)
            ctl = _controller(arm, q, safety=safety)
            ctl.step(q, v, 0.0)
            expected = max(float(((f * vlim - rest) / np.abs(z)).min()), 0.0)
            assert ctl.swivel_rate_cap == pytest.approx(expected, rel=1e-4, abs=1e-6)
        assert ctl.swivel_rate_cap > 0.0  # 4.5: beyond the joints' speeds, the cap opens


def _soak():
    return load_script("soak_control")


def test_short_soak_stays_within_the_limits(tmp_path, capsys):
    """scripts/soak_control.py on 1500 steps: table, JSON, and every goal of issue 15 met."""
    out = tmp_path / "soak.json"
    assert _soak().main(["--steps", "1500", "--no-progress", "--memory-samples", "3",
                         "--json", str(out)]) == 0
    assert "peak speed / velocity limit" in capsys.readouterr().out
    report = json.loads(out.read_text())
    assert report["steps"] == 1500 and report["target_draws"] >= 1
    assert report["limit_excess_rad"] <= 0.05
    assert report["peak_speed_ratio"] <= 1.5
    assert report["hold_fraction"] < 0.01
    assert set(report["step_us"]) == {"median", "p99", "p99.9", "max", "mean"}
    assert len(report["memory"]) >= 2 and all(m["rss_mib"] > 0 for m in report["memory"])
    assert all(report["goals"].values())


def test_soak_rejects_bad_options(tmp_path, capsys):
    """--steps 0, a negative noise, a directory as --json: exit 2 with one line on stderr."""
    mod = _soak()
    for argv in (["--steps", "0"], ["--noise-rad", "-1"], ["--steps", "5", "--json",
                                                           str(tmp_path)]):
        assert mod.main(argv + ["--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error:") and err.count("\n") == 1
