"""Tests of exo_ctrl.control: swivel gradient, null-space torque law, regulation, faults."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from exo_ctrl import dynamics as dy
from exo_ctrl.control import (
    ControlFlag,
    ControllerGains,
    FixedSwivel,
    SwivelController,
    SwivelTrajectory,
    wrap_angle,
)
from exo_ctrl.exceptions import InvalidInputError, NoFeasibleSolution, UnreachableError
from exo_ctrl.kinematics import forward_kinematics, joint_centers
from exo_ctrl.simulation import FixedPose, Simulator, WearerModel
from exo_ctrl.swivel import swivel_angle, swivel_from_points

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _bent_configurations(arm, rng, n):
    """Random configurations with the elbow bent (swivel well defined), well inside limits."""
    qs = arm.random_configurations(4 * n, rng)
    mid = arm.neutral()
    qs = mid + 0.8 * (qs - mid)
    c = joint_centers(arm, qs)
    bent = np.linalg.norm(np.cross(c.elbow - c.shoulder, c.wrist - c.shoulder), axis=1) > 0.02
    return qs[bent][:n]


def _controller(arm, phi=0.0, **kw):
    kw.setdefault("ik", None)
    kw.setdefault("clamp", None)
    return SwivelController(arm, FixedSwivel(phi), **kw)


# --- swivel angle and its gradient -----------------------------------------------


def test_swivel_gradient_matches_finite_differences(arm, rng):
    """phi equals swivel_angle, and g_E, g_W equal central differences of swivel_from_points."""
    ctl = _controller(arm)
    for q in _bent_configurations(arm, rng, 10):
        c = joint_centers(arm, q)
        phi, gE, gW, ok = ctl.swivel_gradient(tuple(c.elbow), tuple(c.wrist))
        assert ok
        assert phi == pytest.approx(float(swivel_angle(arm, q)), abs=1e-12)
        h = 1e-7
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            fdE = (swivel_from_points(c.shoulder, c.elbow + e, c.wrist, arm.down)
                   - swivel_from_points(c.shoulder, c.elbow - e, c.wrist, arm.down)) / (2 * h)
            fdW = (swivel_from_points(c.shoulder, c.elbow, c.wrist + e, arm.down)
                   - swivel_from_points(c.shoulder, c.elbow, c.wrist - e, arm.down)) / (2 * h)
            assert gE[i] == pytest.approx(fdE, abs=1e-6)
            assert gW[i] == pytest.approx(fdW, abs=1e-6)


def test_swivel_gradient_fallback_reference(arm):
    """With the wrist straight along 'down' the fallback reference is used, as in swivel.py."""
    ctl = _controller(arm)
    S = arm.p_world_shoulder
    W = S + 0.4 * arm.down
    E = S + 0.2 * arm.down + np.array([0.05, 0.08, 0.0])
    phi, _gE, _gW, ok = ctl.swivel_gradient(tuple(E), tuple(W))
    assert ok
    assert phi == pytest.approx(float(swivel_from_points(S, E, W, arm.down)), abs=1e-12)
    _phi, _gE, _gW, ok = ctl.swivel_gradient(tuple(S + 0.3 * arm.down), tuple(W))
    assert not ok  # elbow on the shoulder-wrist axis: undefined


def test_swivel_rate_matches_finite_differences(arm, rng):
    """The reported swivel rate J_phi v equals d/dt swivel_angle(q + t v) by central differences."""
    for q in _bent_configurations(arm, rng, 5):
        v = 0.3 * rng.normal(size=7)
        _tau, st = _controller(arm).step(q, v, 0.0)
        h = 1e-6
        fd = (swivel_angle(arm, q + h * v) - swivel_angle(arm, q - h * v)) / (2 * h)
        assert st.swivel_rate == pytest.approx(fd, abs=1e-6)


# --- the null-space law ------------------------------------------------------------


def test_swivel_torque_does_not_accelerate_the_hand(arm, rng):
    """Plant ABA under the torque: hand acceleration 0, swivel acceleration = the commanded s."""
    gains = ControllerGains(max_swivel_acceleration=1e3, friction_gain=0.0)
    for q in _bent_configurations(arm, rng, 5):
        phi = float(swivel_angle(arm, q))
        ctl = _controller(arm, phi + 0.2, gains=gains)
        ctl._phi_cmd, ctl._phi_cmd_dot = phi + 0.2, 0.0  # a standing 0.2 rad error
        ctl._shape = lambda target, spin: (target, 0.0, 0.0, False)
        tau, st = ctl.step(q, np.zeros(7), 0.0)
        assert not st.flags & (ControlFlag.SATURATED | ControlFlag.SOFT_STOP)
        a = pin.aba(arm.model, arm.create_data(), q, np.zeros(7), tau)
        data = arm.create_data()
        pin.computeJointJacobians(arm.model, data, q)
        J = pin.getFrameJacobian(arm.model, data, arm.tool_frame_id, LWA)
        assert np.abs(J @ a).max() < 1e-9
        h = 1e-4  # swivel acceleration at rest: second difference along a
        dd = (swivel_angle(arm, q + 0.5 * h * h * a) - phi) / (0.5 * h * h)
        assert dd == pytest.approx(gains.swivel_stiffness * 0.2, rel=1e-3)


def test_swivel_feedforward_is_the_commanded_swivel_acceleration(arm, rng):
    """Zero gains, no drift, no base damping: feedforward off is exactly the compensation
    torque; on, the hand does not accelerate and the swivel accelerates at phi_cmd''."""
    from exo_ctrl.control import SafetyLimits

    safety = SafetyLimits(base_damping=0.0)
    for q in _bent_configurations(arm, rng, 3):
        v = 0.2 * rng.normal(size=7)
        phi = float(swivel_angle(arm, q))
        torques = {}
        for ff in (True, False):
            gains = ControllerGains(swivel_stiffness=0.0, swivel_damping=0.0, friction_gain=0.0,
                                    coriolis=False, drift_compensation=False,
                                    swivel_feedforward=ff, max_swivel_acceleration=1e3)
            ctl = _controller(arm, phi, gains=gains, safety=safety)
            ctl._shape = lambda target, spin: (target, 0.0, 2.0, False)  # phi_cmd'' = 2 rad/s^2
            tau, st = ctl.step(q, v, 0.0)
            assert not st.flags & (ControlFlag.SATURATED | ControlFlag.SOFT_STOP
                                   | ControlFlag.SPEED_LIMITED | ControlFlag.SINGULAR)
            torques[ff] = tau
        g = dy.compensation_torque(arm, q, v, friction_gain=0.0, coriolis=False)
        assert np.abs(torques[False] - g).max() < 1e-10
        data = arm.create_data()
        a = pin.aba(arm.model, data, q, np.zeros(7), torques[True])  # M^-1 (tau - g(q))
        J = pin.computeFrameJacobian(arm.model, data, q, arm.tool_frame_id, LWA)
        assert np.abs(J @ a).max() < 1e-9
        h = 1e-4
        dd = (swivel_angle(arm, q + 0.5 * h * h * a) - phi) / (0.5 * h * h)
        assert dd == pytest.approx(2.0, rel=1e-3)


def test_drift_compensation_cancels_hand_acceleration_when_moving(arm, rng):
    """Same friction in plant and model: the moving hand's classical acceleration is -b J v.

    The law cancels the drift dJ/dt v exactly; what is left is the safety layer's light
    joint damping a = -b v (SafetyLimits.base_damping), seen at the hand as -b J v.
    """
    for q in _bent_configurations(arm, rng, 4):
        v = 0.5 * rng.normal(size=7)
        ctl = _controller(arm, float(swivel_angle(arm, q)) - 0.1)
        tau, st = ctl.step(q, v, 0.0)
        assert not st.flags & (ControlFlag.SATURATED | ControlFlag.SOFT_STOP
                               | ControlFlag.SPEED_LIMITED)
        fr = dy.FrictionModel.from_model(arm)
        data = arm.create_data()
        a = pin.aba(arm.model, data, q, v, tau - fr.torque(v))
        pin.forwardKinematics(arm.model, data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(arm.model, data, arm.tool_frame_id, LWA)
        J = pin.computeFrameJacobian(arm.model, data, q, arm.tool_frame_id, LWA)
        expected = -ctl.safety.base_damping * (J @ v)
        assert np.abs(acc.vector - expected).max() < 1e-8


def test_regulation_from_30_deg_with_hand_held(arm):
    """From a 30 deg swivel error: within 1 deg by 0.5 s, hand drift < 5 mm, no saturation."""
    q0 = arm.neutral()
    phi0 = float(swivel_angle(arm, q0))
    goal = phi0 - math.radians(30.0)
    T0 = forward_kinematics(arm, q0)
    sim = Simulator(arm, wearer=WearerModel(FixedPose(T0)))
    sim.reset(q0)
    ctl = _controller(arm, goal)
    res = sim.run(ctl.step, 0.7)
    err = np.degrees(np.abs([wrap_angle(p - goal) for p in swivel_angle(arm, res.q)]))
    outside = np.nonzero(err > 1.0)[0]
    settle = res.t[outside[-1] + 1] if outside.size else 0.0
    assert settle <= 0.5
    assert np.linalg.norm(res.p_world_hand - T0[:3, 3], axis=1).max() < 5e-3
    assert not any(st.flags & ControlFlag.SATURATED for st in res.statuses)
    assert not any(st.fault for st in res.statuses)


def test_gravity_compensation_only_when_target_is_unusable(arm, rng):
    """At rest with a NaN target the torque is exactly g(q): no pull toward any swivel."""
    q = _bent_configurations(arm, rng, 1)[0]
    ctl = SwivelController(arm, SwivelTrajectory(lambda t: math.nan), ik=None, clamp=None)
    tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.TARGET_INVALID and st.fault
    np.testing.assert_allclose(tau, dy.gravity_torque(arm, q), atol=1e-10)
    assert st.phi_command == pytest.approx(st.phi)


# --- limits ------------------------------------------------------------------------


def test_saturation_clips_to_effort_limits(arm, rng):
    """A huge swivel gain saturates: |tau| <= effort limits and SATURATED is reported."""
    q = _bent_configurations(arm, rng, 1)[0]
    gains = ControllerGains(swivel_stiffness=1e7, max_swivel_acceleration=1e6)
    ctl = _controller(arm, float(swivel_angle(arm, q)) + 0.5, gains=gains)
    ctl._shape = lambda target, spin: (target, 0.0, 0.0, False)
    tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.SATURATED
    assert np.all(np.abs(tau) <= arm.effort_limit)
    assert np.any(np.abs(tau) == arm.effort_limit)


def test_soft_stop_pushes_away_from_a_limit(arm):
    """Inside the soft-stop margin of the elbow's upper limit: elbow acceleration -k depth only."""
    q = arm.neutral().copy()
    q[3] = arm.upper[3] - 0.05
    margin, k = 0.1, 900.0
    phi = float(swivel_angle(arm, q))
    with_stop = _controller(arm, phi, gains=ControllerGains(soft_stop_margin=margin,
                                                            soft_stop_stiffness=k))
    without = _controller(arm, phi, gains=ControllerGains(soft_stop_margin=0.0))
    tau1, st1 = with_stop.step(q, np.zeros(7), 0.0)
    tau0, st0 = without.step(q, np.zeros(7), 0.0)
    assert st1.flags & ControlFlag.SOFT_STOP and not st0.flags & ControlFlag.SOFT_STOP
    expected = np.zeros(7)
    expected[3] = -k * (margin - 0.05)
    data = arm.create_data()
    a1 = pin.aba(arm.model, data, q, np.zeros(7), tau1)
    a0 = pin.aba(arm.model, data, q, np.zeros(7), tau0)
    np.testing.assert_allclose(a1 - a0, expected, atol=1e-8)  # no kick of the other joints


def test_singular_pose_gives_compensation_only(arm):
    """Stretched arm (elbow on the shoulder-wrist axis): SINGULAR, torque = g(q) at rest."""
    q = np.zeros(7)  # the zero pose: arm hanging straight down, elbow extended
    assert arm.lower[3] <= 0.0
    ctl = _controller(arm, 0.0, gains=ControllerGains(soft_stop_margin=0.0))
    tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.SINGULAR
    np.testing.assert_allclose(tau, dy.gravity_torque(arm, q), atol=1e-10)


# --- faults ------------------------------------------------------------------------


def _warm(arm, rng):
    q = _bent_configurations(arm, rng, 1)[0]
    ctl = _controller(arm, float(swivel_angle(arm, q)) - 0.3)
    tau, _ = ctl.step(q, np.zeros(7), 0.0)
    return ctl, q, tau


@pytest.mark.parametrize("kind", ["nan_q", "inf_v", "jump", "range", "velocity", "time"])
def test_input_faults_hold_then_recover(arm, rng, kind):
    """Each input fault: finite held torque, the fault bit and HOLDING, recovery on valid input."""
    ctl, q, tau_safe = _warm(arm, rng)
    qb, vb, tb = q.copy(), np.zeros(7), 0.001
    expected = {
        "nan_q": ControlFlag.INPUT_NONFINITE, "inf_v": ControlFlag.INPUT_NONFINITE,
        "jump": ControlFlag.INPUT_JUMP, "range": ControlFlag.INPUT_OUT_OF_RANGE,
        "velocity": ControlFlag.INPUT_OUT_OF_RANGE, "time": ControlFlag.TIME_INVALID}[kind]
    if kind == "nan_q":
        qb[2] = np.nan
    elif kind == "inf_v":
        vb[5] = -np.inf
    elif kind == "jump":
        qb[1] += 0.05  # 50 rad/s over 1 ms
    elif kind == "range":
        qb[3] = arm.upper[3] + 0.5
    elif kind == "velocity":
        vb[0] = 3.0 * arm.velocity_limit[0]
    else:
        tb = 0.0  # not increasing
    tau, st = ctl.step(qb, vb, tb)
    assert st.flags & expected and st.flags & ControlFlag.HOLDING and st.fault
    g = dy.gravity_torque(arm, q)
    alpha = math.exp(-1e-3 / ctl.fade_time)
    # at rest (an implausible v is replaced by the differenced q, here 0): gravity
    # compensation plus the last command's active part fading out
    np.testing.assert_allclose(tau, g + alpha * (tau_safe - g), atol=1e-12)
    if kind == "jump":  # a persistent offset is accepted once the velocity limits allow it
        k_accept = math.ceil(0.05 / (ctl.jump_margin * ctl.dt * arm.velocity_limit[1]))
        for k in range(2, k_accept + 1):
            tau, st = ctl.step(qb, vb, 0.001 * k)
            assert st.fault == (k < k_accept) and np.all(np.isfinite(tau))
        assert st.flags & ControlFlag.RECOVERED
        return
    else:
        for k in range(2, 400):  # a long fault fades to gravity compensation at the last q
            tau, st = ctl.step(qb, vb, tb if kind == "time" else 0.001 * k)
            assert np.all(np.isfinite(tau)) and st.fault
        np.testing.assert_allclose(tau, g, atol=1e-2)
    tau, st = ctl.step(q, np.zeros(7), 1.0)
    assert not st.fault and st.flags & ControlFlag.RECOVERED
    assert np.all(np.isfinite(tau))


def test_slow_drift_during_outage_is_accepted(arm, rng):
    """After a 20-cycle NaN outage, a q that moved at half the velocity limit is not a jump."""
    ctl, q, _ = _warm(arm, rng)
    bad = q.copy()
    bad[0] = np.nan
    for k in range(20):
        ctl.step(bad, np.zeros(7), 0.001 * (k + 1))
    moved = q + 0.5 * arm.velocity_limit * 0.021
    _tau, st = ctl.step(moved, np.zeros(7), 0.021)
    assert not st.fault


def test_fault_before_any_valid_input_gives_zero_torque(arm):
    """With no valid sample yet there is nothing to hold: the torque is zero, not NaN."""
    tau, st = _controller(arm).step(np.full(7, np.nan), np.zeros(7), 0.0)
    assert np.all(tau == 0.0) and st.flags & ControlFlag.HOLDING


def test_target_faults_from_source_ik_and_clamp(arm, rng):
    """Source raising, IK raising NoFeasibleSolution, clamp raising UnreachableError: flagged."""
    q = _bent_configurations(arm, rng, 1)[0]

    def source(ctx):
        raise UnreachableError(1.0, (0.1, 0.5))

    def ik(arm_, T, phi, q_ref):
        raise NoFeasibleSolution({"e+s+w+": []})

    def clamp(arm_, T, phi, q):
        raise UnreachableError(1.0, (0.1, 0.5))

    cases = [
        (SwivelController(arm, source, ik=None, clamp=None), ControlFlag.TARGET_INVALID),
        (SwivelController(arm, FixedSwivel(0.0), ik=ik, clamp=None),
         ControlFlag.TARGET_INFEASIBLE),
        (SwivelController(arm, FixedSwivel(0.0), ik=None, clamp=clamp),
         ControlFlag.TARGET_INFEASIBLE),
    ]
    g = dy.gravity_torque(arm, q)
    for ctl, flag in cases:
        tau, st = ctl.step(q, np.zeros(7), 0.0)
        assert st.flags & flag and not st.flags & ControlFlag.HOLDING
        np.testing.assert_allclose(tau, g, atol=1e-10)


def test_clamp_is_applied_and_reported(arm, rng):
    """A clamp that moves the target sets CLAMPED and the status carries the clamped target."""
    q = _bent_configurations(arm, rng, 1)[0]
    ctl = SwivelController(arm, FixedSwivel(1.0), ik=None,
                           clamp=lambda arm_, T, phi, q: min(phi, 0.25))
    _tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.CLAMPED and st.phi_target == 0.25


# --- arguments -----------------------------------------------------------------------


def test_bad_arguments_raise(arm):
    """Bad gains, law, periods, sources and input shapes raise InvalidInputError."""
    with pytest.raises(InvalidInputError, match="swivel_stiffness"):
        ControllerGains(swivel_stiffness=-1.0)
    with pytest.raises(InvalidInputError, match="friction_gain"):
        ControllerGains(friction_gain=2.0)
    with pytest.raises(InvalidInputError, match="> 0"):
        ControllerGains(swivel_rate_limit=0.0)
    with pytest.raises(InvalidInputError, match="law"):
        _controller(arm, law="impedance")
    with pytest.raises(InvalidInputError, match="dt"):
        _controller(arm, dt=0.0)
    with pytest.raises(InvalidInputError, match="range_tolerance"):
        _controller(arm, range_tolerance=-1.0)
    with pytest.raises(InvalidInputError, match="IK"):
        _controller(arm, law="joint_pd", ik=None)
    with pytest.raises(InvalidInputError, match="callable"):
        SwivelController(arm, 0.3, ik=None, clamp=None)
    ctl = _controller(arm)
    with pytest.raises(InvalidInputError, match="shape"):
        ctl.step(np.zeros(6), np.zeros(7), 0.0)
    with pytest.raises(InvalidInputError, match="numeric"):
        ctl.step(["a"] * 7, np.zeros(7), 0.0)


def test_sources_return_their_targets(arm):
    """FixedSwivel returns its angle, SwivelTrajectory its function of time."""
    ctl = SwivelController(arm, SwivelTrajectory(lambda t: -0.1 * t), ik=None, clamp=None)
    q = arm.neutral()
    _tau, st = ctl.step(q, np.zeros(7), 2.0)
    assert st.phi_target == pytest.approx(-0.2)
    assert FixedSwivel(0.4)(None) == 0.4


def test_target_fault_holds_last_target_then_releases(arm, rng):
    """A target fault keeps the last valid target with a fading pull, then releases to g(q)."""
    q = _bent_configurations(arm, rng, 1)[0]
    goal = float(swivel_angle(arm, q)) - 0.2
    state = {"nan": False}

    def source(ctx):
        return math.nan if state["nan"] else goal

    ctl = SwivelController(arm, source, ik=None, clamp=None)
    tau0, _ = ctl.step(q, np.zeros(7), 0.0)
    state["nan"] = True
    tau1, st = ctl.step(q, np.zeros(7), 0.001)
    assert st.flags & ControlFlag.TARGET_INVALID and st.phi_target == pytest.approx(goal)
    assert np.abs(tau1 - tau0).max() < 0.05 * np.abs(tau0 - dy.gravity_torque(arm, q)).max()
    for k in range(2, 400):
        tau, st = ctl.step(q, np.zeros(7), 0.001 * k)
    assert math.isnan(st.phi_target)
    np.testing.assert_allclose(tau, dy.gravity_torque(arm, q), atol=1e-10)
    state["nan"] = False
    _tau, st = ctl.step(q, np.zeros(7), 1.0)
    assert not st.fault and st.phi_target == pytest.approx(goal)


# --- sources, clamp and IK in the loop ------------------------------------------------


def test_reference_source_is_phi_ref_of_the_measured_wrist(arm, rng):
    """ReferenceSwivel's target equals reference_swivel (vectorised path) at the FK wrist."""
    from exo_ctrl.control import ReferenceSwivel
    from exo_ctrl.estimation.reference import reference_swivel

    Pm = arm.p_world_shoulder + np.array([-0.065, 0.18, 0.18])
    ctl = SwivelController(arm, ReferenceSwivel.for_arm(arm, Pm), clamp=None)
    for k, q in enumerate(_bent_configurations(arm, rng, 5)):
        _tau, st = ctl.step(q, np.zeros(7), float(k))
        ctl.reset()
        c = joint_centers(arm, q)
        expected = reference_swivel(c.shoulder, c.wrist, Pm, arm.upper_arm_length,
                                    arm.forearm_length, arm.down)
        assert st.phi_target == pytest.approx(float(expected), abs=1e-12)


def test_estimator_source_matches_the_estimator(arm, rng):
    """EstimatorSwivel passes the measured S, W and the chest to SwivelEstimator (phi_ref part)."""
    from exo_ctrl.control import EstimatorSwivel
    from exo_ctrl.estimation.estimator import SwivelEstimator, default_head_target
    from exo_ctrl.estimation.reference import reference_swivel

    est = SwivelEstimator(default_head_target(), None, arm.upper_arm_length,
                          arm.forearm_length)
    p_chest = arm.p_world_shoulder + np.array([0.05, 0.18, -0.10])
    ctl = SwivelController(arm, EstimatorSwivel(est, p_chest), clamp=None)
    q = _bent_configurations(arm, rng, 1)[0]
    _tau, st = ctl.step(q, np.zeros(7), 0.0)
    c = joint_centers(arm, q)
    Pm = default_head_target().position(p_chest)
    expected = reference_swivel(c.shoulder, c.wrist, Pm, arm.upper_arm_length,
                                arm.forearm_length, arm.down)
    assert st.phi_target == pytest.approx(float(expected), abs=1e-12)
    with pytest.raises(InvalidInputError, match="predict_one"):
        EstimatorSwivel(object(), p_chest)
    with pytest.raises(InvalidInputError, match="p_world_chest"):
        EstimatorSwivel(est, [0.0, np.nan, 0.0])


def test_feasible_clamp_keeps_the_ik_within_limits(arm, rng):
    """Clamped swivels solve by IK within the limits on the clamp's branch; feasible ones pass."""
    from exo_ctrl.control import FeasibleSwivelClamp
    from exo_ctrl.ik import solve_ik

    clamp = FeasibleSwivelClamp(period=1, margin=0.0)
    inner = FeasibleSwivelClamp(period=1, margin=0.05)
    for q in _bent_configurations(arm, rng, 6):
        T = forward_kinematics(arm, q)
        phi = float(swivel_angle(arm, q))
        assert clamp(arm, T, phi, q) == pytest.approx(phi)  # the measured pose is feasible
        for target in np.linspace(-math.pi, math.pi, 9)[:-1]:
            out = clamp(arm, T, target, q)
            sol = solve_ik(arm, T, out, q_ref=q, respect_limits=False)
            on_branch = [s for s, b in zip(sol.all_solutions, sol.all_branches, strict=True)
                         if b == clamp.branch]
            assert on_branch and bool(arm.within_limits(on_branch[0], tol=1e-7))
            out2 = inner(arm, T, target, q)
            for d in (-0.049, 0.049):
                sol2 = solve_ik(arm, T, out2 + d, q_ref=q, respect_limits=False)
                qb = [s for s, b in zip(sol2.all_solutions, sol2.all_branches, strict=True)
                      if b == inner.branch]
                assert qb and bool(arm.within_limits(qb[0], tol=1e-7))
    with pytest.raises(InvalidInputError, match="period"):
        FeasibleSwivelClamp(period=0)
    with pytest.raises(InvalidInputError, match="margin"):
        FeasibleSwivelClamp(margin=-1.0)


def test_ik_in_the_loop_gives_the_desired_configuration(arm, rng):
    """With ik='auto', q_desired has the measured hand pose and the commanded swivel."""
    q = _bent_configurations(arm, rng, 1)[0]
    ctl = SwivelController(arm, FixedSwivel(float(swivel_angle(arm, q)) - 0.3), ik="auto",
                           clamp=None)
    _tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.q_desired is not None
    np.testing.assert_allclose(forward_kinematics(arm, st.q_desired), forward_kinematics(arm, q),
                               atol=1e-9)
    assert float(swivel_angle(arm, st.q_desired)) == pytest.approx(st.phi_command, abs=1e-9)


def test_infeasible_swivel_is_a_target_fault_with_real_ik(arm, rng):
    """A swivel no IK branch can reach within the limits: TARGET_INFEASIBLE, torque g(q)."""
    from exo_ctrl.ik.feasible import feasible_swivel_intervals

    q = _bent_configurations(arm, rng, 1)[0]
    iv = feasible_swivel_intervals(arm, forward_kinematics(arm, q))
    grid = np.linspace(-math.pi, math.pi, 721)
    infeasible = [p for p in grid if not any(iv.contains(p, b) for b in iv.intervals)]
    assert infeasible
    ctl = SwivelController(arm, FixedSwivel(0.0), ik="auto", clamp=None)
    ctl._shape = lambda target, spin: (infeasible[0], 0.0, 0.0, False)  # command it in one step
    tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.TARGET_INFEASIBLE and st.q_desired is None
    np.testing.assert_allclose(tau, dy.gravity_torque(arm, q), atol=1e-10)


def test_joint_pd_law_also_regulates_the_swivel(arm):
    """The joint-space PD comparison law reaches the goal swivel with the hand held."""
    q0 = arm.neutral()
    goal = float(swivel_angle(arm, q0)) - math.radians(20.0)
    T0 = forward_kinematics(arm, q0)
    sim = Simulator(arm, wearer=WearerModel(FixedPose(T0)))
    sim.reset(q0)
    ctl = SwivelController(arm, FixedSwivel(goal), law="joint_pd", ik="auto", clamp=None)
    res = sim.run(ctl.step, 0.6)
    assert abs(wrap_angle(float(swivel_angle(arm, res.q[-1])) - goal)) < math.radians(1.0)


def test_feasible_clamp_raises_when_the_branch_has_no_feasible_swivel(arm):
    """Elbow beyond its limit (accepted within the range tolerance): the clamp raises, flagged."""
    from exo_ctrl.control import FeasibleSwivelClamp, ReferenceSwivel

    q = arm.neutral().copy()
    q[3] = arm.upper[3] + 0.05  # theta4 is set by the hand pose: no swivel fixes it
    clamp = FeasibleSwivelClamp()
    with pytest.raises(NoFeasibleSolution):
        clamp(arm, forward_kinematics(arm, q), 0.0, q)
    ctl = SwivelController(arm, FixedSwivel(0.0), clamp=FeasibleSwivelClamp())
    _tau, st = ctl.step(q, np.zeros(7), 0.0)
    assert st.flags & ControlFlag.TARGET_INFEASIBLE
    with pytest.raises(InvalidInputError, match="p_world_target"):
        ReferenceSwivel((0.0, np.inf, 0.0), 0.3, 0.28)


@pytest.mark.parametrize("dtype", [np.complex128, np.bool_])
def test_step_refuses_complex_and_bool_arrays(arm, dtype):
    """step() raises InvalidInputError for complex or bool q/v arrays instead of casting them."""
    ctl = SwivelController(arm, FixedSwivel(0.0))
    q = arm.neutral()
    with pytest.raises(InvalidInputError, match="real numbers"):
        ctl.step(q.astype(dtype), np.zeros(7), 0.0)
    with pytest.raises(InvalidInputError, match="real numbers"):
        ctl.step(q, np.zeros(7, dtype=dtype), 0.0)
    tau, status = ctl.step(q, np.zeros(7), 0.0)  # a real call still works
    assert np.all(np.isfinite(tau))


def _shape_run(target, spin, gains, dt=1e-3, follow=True):
    """Run shape_command over sampled targets; (commands, relative rates, any limited)."""
    from exo_ctrl.control import shape_command

    p, prev, r = float(target[0]), None, 0.0
    f_prev = float(spin[0]) if follow else 0.0
    v = float(spin[0])
    out, rel, limited = [], [], False
    for k in range(target.shape[0]):
        f = float(spin[k]) if follow else 0.0
        p, v, _a, lim, r = shape_command(
            p, v, float(target[k]), prev, r, dt=dt, bandwidth=gains.swivel_command_bandwidth,
            rate_limit=gains.swivel_rate_limit,
            acceleration_limit=gains.swivel_command_acceleration, rate_filter=0.01,
            frame_rate=f, frame_rate_prev=f_prev)
        prev, f_prev = float(target[k]), f
        out.append(p)
        rel.append(v - f)
        limited |= lim
    return np.array(out), np.array(rel), limited


def test_command_limits_bound_the_elbow_not_the_spinning_coordinate():
    """A target that only spins with the swivel coordinate (the hand above the shoulder:
    8 rad/s, 75 rad/s^2, beyond the default 2 rad/s and 40 rad/s^2 limits) is followed
    without limiting when the spin is passed in; in the coordinate itself the limits hold
    the command back by tens of degrees. Motion relative to the spin stays limited."""
    gains = ControllerGains()
    dt = 1e-3
    t = np.arange(0.0, 2.0, dt)
    w = 2 * math.pi * 1.5
    spin = 8.0 * np.sin(w * t)
    Phi = 8.0 * (1 - np.cos(w * t)) / w           # integral of the spin
    psi = 0.1 * np.sin(2.0 * t)                    # the elbow's own slow motion
    target = np.array([wrap_angle(x) for x in Phi + psi])
    cmd, _rel, limited = _shape_run(target, spin, gains)
    err = np.degrees(np.abs([wrap_angle(x) for x in cmd - target]))
    assert not limited and err.max() < 0.5
    cmd0, _rel0, limited0 = _shape_run(target, spin, gains, follow=False)
    err0 = np.degrees(np.abs([wrap_angle(x) for x in cmd0 - target]))
    assert limited0 and err0.max() > 20.0
    # a 0.5 rad step relative to the spin still meets the rate and acceleration limits
    step = np.array([wrap_angle(x) for x in Phi + 0.5 * (t > 0.5)])
    cmd2, rel2, limited2 = _shape_run(step, spin, gains)
    assert limited2
    assert np.abs(rel2).max() <= gains.swivel_rate_limit + 1e-12
    assert np.abs(np.diff(rel2)).max() / dt <= gains.swivel_command_acceleration * (1 + 1e-9)
    assert abs(wrap_angle(cmd2[-1] - step[-1])) < math.radians(0.5)


def test_joint_pd_damping_to_target_does_not_brake_motion_along_the_ik_path(arm):
    """With joint_damping_to_target the joint-PD law damps v - q_ik' instead of v: along a
    path that the IK configuration follows (the measured swivel as the target), the two
    laws' torques differ by M(q) K_d v (Pinocchio CRBA), the braking the default applies."""
    import dataclasses

    qa = arm.neutral()
    qb = qa + 0.1 * np.array([0.15, -0.1, 0.1, 0.2, -0.1, 0.1, 0.05])
    dt, n = 1e-3, 120
    s = np.linspace(0.0, 1.0, n) ** 2
    Q = qa + s[:, None] * (qb - qa)
    V = np.gradient(Q, dt, axis=0)
    phis = np.unwrap(np.asarray(swivel_angle(arm, Q), dtype=float))

    def run(to_target):
        gains = dataclasses.replace(ControllerGains(), joint_damping_to_target=to_target)
        src = SwivelTrajectory(lambda t: float(np.interp(t, np.arange(n) * dt, phis)))
        ctl = SwivelController(arm, src, law="joint_pd", ik="auto", clamp=None, gains=gains,
                               dt=dt)
        return [ctl.step(Q[k], V[k], k * dt)[0] for k in range(n)]

    on, off = run(True), run(False)
    model, data = arm.model, arm.model.createData()
    for k in range(60, n, 20):
        M = pin.crba(model, data, Q[k])
        M = np.triu(M) + np.triu(M, 1).T
        brake = M @ (ControllerGains().joint_damping * V[k])
        np.testing.assert_allclose(on[k] - off[k], brake, rtol=0.05,
                                   atol=0.05 * np.abs(brake).max())
