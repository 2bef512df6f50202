"""Tests of exo_ctrl.simulation: integrator accuracy, energy, gravity hold, friction, the wearer."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exo_ctrl import dynamics as dy
from exo_ctrl.exceptions import InvalidInputError, SolverError
from exo_ctrl.kinematics import forward_kinematics
from exo_ctrl.simulation import (
    EndStops,
    FixedPose,
    MinimumJerkPose,
    Simulator,
    WearerModel,
    minimum_jerk,
)


def _zero(q, v, t):
    return np.zeros(7)


def test_gravity_compensation_holds_the_arm_still(arm, rng):
    """tau = g(q): ABA acceleration below 1e-9 rad/s^2 at rest, drift below 1e-6 rad over 0.5 s."""
    sim = Simulator(arm)  # URDF friction on: it is zero at rest
    data = arm.create_data()
    for q0 in arm.random_configurations(3, rng):
        a = sim.acceleration(q0, np.zeros(7), dy.gravity_torque(arm, q0), 0.0)
        assert np.abs(a).max() < 1e-9
        sim.reset(q0)
        res = sim.run(lambda q, v, t: dy.gravity_torque(arm, q, data=data), 0.5)
        assert np.abs(res.q - q0).max() < 1e-6


def test_passive_arm_conserves_energy_with_rk4(arm, rng):
    """Zero torque, no friction, no end stops: energy stays within 0.1 % of the peak kinetic."""
    sim = Simulator(arm, friction=None, end_stops=None)
    q0 = arm.random_configurations(1, rng)[0]
    sim.reset(q0)
    e0 = sim.energy()
    res = sim.run(_zero, 0.5)
    kin, pot = dy.mechanical_energy(arm, res.q, res.v)
    assert kin.max() > 0.5  # the arm really moved
    assert np.abs(kin + pot - e0).max() < 1e-3 * kin.max()


def test_rk4_is_fourth_order(arm, rng):
    """Halving the step divides the RK4 state error (vs a fine reference) by about 16."""
    q0 = arm.random_configurations(1, rng)[0]

    def final(substeps: int) -> np.ndarray:
        sim = Simulator(arm, dt=4e-3, substeps=substeps, friction=None, end_stops=None)
        sim.reset(q0)
        sim.run(_zero, 0.2)
        return np.concatenate([sim.q, sim.v])

    ref = final(32)
    e1 = np.abs(final(1) - ref).max()
    e2 = np.abs(final(2) - ref).max()
    assert 10.0 < e1 / e2 < 24.0


def test_friction_dissipates_energy(arm, rng):
    """With URDF friction and zero torque the energy never increases (dE/dt = -v^T tau_f)."""
    sim = Simulator(arm)
    sim.reset(arm.random_configurations(1, rng)[0])
    res = sim.run(_zero, 0.3)
    kin, pot = dy.mechanical_energy(arm, res.q, res.v)
    e = kin + pot
    assert np.all(np.diff(e) < 1e-9)
    assert e[-1] < e[0] - 1e-3


def test_wearer_torque_is_gradient_of_spring_energy(arm, rng):
    """At rest, the wearer's J^T w equals -d/dq of 1/2 K |p_t - p(q)|^2 + 1/2 K_r |log R|^2."""
    q = arm.random_configurations(1, rng)[0]
    T = forward_kinematics(arm, q)
    T_target = T.copy()
    T_target[:3, 3] += [0.02, -0.01, 0.015]
    T_target[:3, :3] = pin.exp3(np.array([0.05, -0.03, 0.02])) @ T[:3, :3]
    wearer = WearerModel(FixedPose(T_target), stiffness=300.0, rotational_stiffness=4.0)
    sim = Simulator(arm, wearer=wearer)

    def energy(qq: np.ndarray) -> float:
        Tq = forward_kinematics(arm, qq)
        dp = T_target[:3, 3] - Tq[:3, 3]
        rot = pin.log3(T_target[:3, :3] @ Tq[:3, :3].T)
        return 0.5 * 300.0 * dp @ dp + 0.5 * 4.0 * rot @ rot

    tau, w = sim.external(q, np.zeros(7), 0.0)
    np.testing.assert_allclose(w[:3], 300.0 * (T_target[:3, 3] - T[:3, 3]), atol=1e-12)
    h = 1e-6
    fd = np.array([(energy(q + h * e) - energy(q - h * e)) / (2 * h) for e in np.eye(7)])
    # the rotational part is the gradient only to first order in the rotation error
    np.testing.assert_allclose(tau, -fd, atol=2e-3 * np.abs(fd).max())


def test_wearer_pulls_a_compensated_arm_to_the_target(arm):
    """Gravity compensated arm and a target 3 cm away: the hand ends within 1 mm of it."""
    q0 = arm.neutral()
    T = forward_kinematics(arm, q0)
    T_target = T.copy()
    T_target[:3, 3] += [0.03, 0.0, 0.0]
    sim = Simulator(arm, wearer=WearerModel(FixedPose(T_target)))
    sim.reset(q0)
    data = arm.create_data()
    res = sim.run(lambda q, v, t: dy.compensation_torque(arm, q, v, data=data), 1.5)
    assert np.linalg.norm(res.p_world_hand[-1] - T_target[:3, 3]) < 1e-3
    assert np.linalg.norm(res.wrench[0, :3]) == pytest.approx(0.03 * 400.0, rel=1e-9)


def test_minimum_jerk_pose_endpoints_and_twist(arm, rng):
    """The reaching target starts and ends at its poses and its twist is the time derivative."""
    qa, qb = arm.random_configurations(2, rng)
    Ta, Tb = forward_kinematics(arm, qa), forward_kinematics(arm, qb)
    traj = MinimumJerkPose(Ta, Tb, t_start=0.2, duration=1.0)
    np.testing.assert_allclose(traj(0.0)[0], Ta, atol=1e-12)
    np.testing.assert_allclose(traj(1.5)[0], Tb, atol=1e-12)
    assert np.abs(traj(1.5)[1]).max() == 0.0
    for t in (0.35, 0.7, 1.05):
        h = 1e-6
        (Tm, _), (_T0, tw), (Tp, _) = traj(t - h), traj(t), traj(t + h)
        np.testing.assert_allclose(tw[:3], (Tp[:3, 3] - Tm[:3, 3]) / (2 * h), atol=1e-6)
        w_fd = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
        np.testing.assert_allclose(tw[3:], w_fd, atol=1e-6)
    s, ds, dds = minimum_jerk(0.5)
    assert (s, ds, dds) == pytest.approx((0.5, 1.875, 0.0))


def test_run_keeps_controller_statuses(arm):
    """A controller returning (tau, status) has its statuses recorded once per period."""
    sim = Simulator(arm)
    sim.reset(arm.neutral())
    res = sim.run(lambda q, v, t: (dy.gravity_torque(arm, q), round(t, 6)), 0.005)
    assert res.statuses == (0.0, 0.001, 0.002, 0.003, 0.004)
    assert res.tau.shape == (5, 7) and res.q.shape == (6, 7)


def test_bad_arguments_raise(arm):
    """Bad dt, substeps, integrator, friction, state, torque and wearer settings are rejected."""
    with pytest.raises(InvalidInputError, match="dt"):
        Simulator(arm, dt=0.0)
    with pytest.raises(InvalidInputError, match="substeps"):
        Simulator(arm, substeps=0)
    with pytest.raises(InvalidInputError, match="integrator"):
        Simulator(arm, integrator="euler")
    with pytest.raises(InvalidInputError, match="friction"):
        Simulator(arm, friction="coulomb")
    with pytest.raises(InvalidInputError, match="joints"):
        Simulator(arm, friction=dy.FrictionModel.none(3))
    sim = Simulator(arm)
    with pytest.raises(InvalidInputError, match="shape"):
        sim.reset(np.zeros(6))
    with pytest.raises(InvalidInputError, match="one state"):
        sim.reset(np.zeros((2, 7)))
    with pytest.raises(InvalidInputError, match="t must be finite"):
        sim.reset(np.zeros(7), t=float("nan"))
    with pytest.raises(InvalidInputError, match="finite"):
        sim.step([0, 0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="shape"):
        sim.step(np.zeros((2, 7)))
    with pytest.raises(InvalidInputError, match="duration"):
        sim.run(_zero, -1.0)
    with pytest.raises(InvalidInputError, match="stiffness"):
        WearerModel(FixedPose(np.eye(4)), stiffness=-1.0)
    with pytest.raises(InvalidInputError, match="callable"):
        WearerModel(np.eye(4))
    with pytest.raises(InvalidInputError, match="duration"):
        MinimumJerkPose(np.eye(4), np.eye(4), duration=0.0)
    with pytest.raises(InvalidInputError, match="t_start"):
        MinimumJerkPose(np.eye(4), np.eye(4), t_start=float("inf"))


def test_divergence_raises_solver_error(arm):
    """A torque that blows the state up raises SolverError instead of returning NaN."""
    sim = Simulator(arm, dt=10.0, friction=None)
    sim.reset(arm.neutral())
    with pytest.raises(SolverError, match="diverged"):
        for _ in range(50):
            sim.step(np.full(7, 1e9))


def test_absurd_torque_is_refused_at_the_boundary(arm):
    """A torque beyond the magnitude rule (1e300 N m) raises InvalidInputError, not a NaN state."""
    sim = Simulator(arm, friction=None)
    sim.reset(arm.neutral())
    with pytest.raises(InvalidInputError, match="tau must be finite"):
        sim.step(np.full(7, 1e300))


def test_fixed_pose_rejects_a_non_rigid_transform():
    """FixedPose validates its pose: a scaled rotation raises InvalidInputError."""
    with pytest.raises(InvalidInputError, match="orthonormal"):
        FixedPose(np.diag([2.0, 1.0, 1.0, 1.0]))


def test_end_stop_holds_a_pushed_joint_at_the_static_depth(arm):
    """A joint pushed into its stop by a constant torque rests where k d = tau - g(q)."""
    stops = EndStops.for_arm(arm)
    sim = Simulator(arm, end_stops=stops)
    q0 = arm.neutral().copy()
    q0[3] = arm.upper[3] - 0.05  # elbow near full flexion
    sim.reset(q0)
    data = arm.create_data()
    push = np.zeros(7)
    push[3] = 0.5 * arm.effort_limit[3]

    def ctl(q, v, t):
        return dy.gravity_torque(arm, q, data=data) * (np.arange(7) != 3) + push

    sim.run(ctl, 1.5)
    depth = sim.q[3] - arm.upper[3]
    assert np.abs(sim.v).max() < 1e-3  # at rest in the stop
    g3 = dy.gravity_torque(arm, sim.q, data=data)[3]
    assert depth > 0.0
    assert depth == pytest.approx((push[3] - g3) / stops.stiffness[3], rel=1e-3)


def test_end_stops_keep_a_fast_joint_near_its_range(arm):
    """Every joint driven at 1.5 x its velocity limit into each stop ends < 0.05 rad past it."""
    sim = Simulator(arm)
    for j in range(7):
        for side in (-1.0, 1.0):
            q0 = arm.neutral().copy()
            q0[j] = (arm.upper[j] if side > 0 else arm.lower[j]) - side * 0.02
            v0 = np.zeros(7)
            v0[j] = side * 1.5 * arm.velocity_limit[j]
            sim.reset(q0, v0)
            res = sim.run(lambda q, v, t: dy.gravity_torque(arm, q), 0.12)
            past = np.maximum(res.q - arm.upper, arm.lower - res.q).max()
            assert 0.0 < past < 0.05, (j, side, past)
            assert abs(res.v[-1, j]) < abs(v0[j])  # the stop took the joint's speed


def test_end_stops_never_pull_and_vanish_inside_the_range(arm, rng):
    """Inside the limits the stop torque is zero; outside it only pushes back toward the range."""
    stops = EndStops.for_arm(arm)
    for q in arm.random_configurations(20, rng):
        assert np.all(stops.torque(arm, q, rng.normal(size=7)) == 0.0)
    q = arm.upper + 0.01
    tau = stops.torque(arm, q, np.full(7, -100.0))  # leaving fast: damping would pull
    assert np.all(tau <= 0.0)
    assert np.all(stops.torque(arm, arm.lower - 0.01, np.zeros(7)) > 0.0)
    with pytest.raises(InvalidInputError, match="stiffness"):
        EndStops((1.0,) * 6, (0.0,) * 7)
    with pytest.raises(InvalidInputError, match="end_stops"):
        Simulator(arm, end_stops="rubber")
