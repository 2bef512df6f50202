"""The exoskeleton strapped to a moving person: a simulator behind the hardware boundary.

The exoskeleton (the plant of :mod:`exo_ctrl.interaction.plant`: the URDF's rigid
bodies plus rotor inertia and its own friction) is integrated with RK4 over
Pinocchio's ABA at the control period; the person's cuff frames move as prescribed
(:class:`~exo_ctrl.interaction.motion.PersonMotion`) and each strap
(:class:`~exo_ctrl.interaction.straps.Strap`) applies its wrench to the exoskeleton's
cuff frame as an external force on the cuff's joint. The simulator implements
:class:`exo_ctrl.control.hardware.RobotInterface`: :meth:`read` returns noisy joint
and cuff-sensor samples, :meth:`write` applies the torque (one period late with the
plant's delay) for one period.

The energy flows into the exoskeleton are integrated with the state, by the same RK4
stages: motor work int tau.v, friction loss int tau_f.v, each cuff's work int F.v and
int |F.v| (F the person's wrench on the cuff, v the cuff frame's twist). The balance
W_motor - W_friction + sum W_cuff = Delta(T + V), with T = v^T (M + rotor) v / 2 from
Pinocchio's CRBA and V from its potential energy, is checked independently of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.control.hardware import Measurement
from exo_ctrl.exceptions import InvalidInputError, SolverError
from exo_ctrl.interaction.motion import PersonMotion
from exo_ctrl.interaction.plant import PlantParameters
from exo_ctrl.interaction.straps import Strap, strap_wrenches

FloatArray = npt.NDArray[np.float64]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL
# accumulator layout: motor work, |motor work|, friction loss, then per cuff work, |work|
_NACC_FIXED = 3


@dataclass(frozen=True, eq=False)
class CoupledResult:
    """A strapped simulation, sampled at the start of each period (and the end state).

    Attributes:
        t: Times [s], (N,).  q, v: Exoskeleton joint state, (N + 1, 7).
        tau: Torque applied in each period [N m], (N, 7).
        cuff_wrench_world: The person's wrench on each cuff [f; m], world-aligned at the
            cuff origin, (N, C, 6).
        p_world_cuff: The exoskeleton's cuff origins [m], (N, C, 3).
        cuff_power: F.v at each cuff [W], (N, C).
        motor_work, motor_work_abs, friction_loss: [J] over the run.
        cuff_work, cuff_work_abs: Per cuff [J], (C,): int F.v and int |F.v|.
        energy_start, energy_end: Kinetic plus potential energy of the exoskeleton [J].
        cuff_frames: Names, (C,).
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau: FloatArray
    cuff_wrench_world: FloatArray
    p_world_cuff: FloatArray
    cuff_power: FloatArray
    motor_work: float
    motor_work_abs: float
    friction_loss: float
    cuff_work: FloatArray
    cuff_work_abs: FloatArray
    energy_start: float
    energy_end: float
    cuff_frames: tuple[str, ...]

    @property
    def interaction_energy(self) -> float:
        """E = sum over cuffs of int |F.v| dt [J]."""
        return float(self.cuff_work_abs.sum())

    @property
    def balance_residual(self) -> float:
        """Delta(T + V) - (W_motor - W_friction + sum W_cuff) [J]."""
        flows = self.motor_work - self.friction_loss + float(self.cuff_work.sum())
        return (self.energy_end - self.energy_start) - flows

    @property
    def balance_relative(self) -> float:
        """|residual| / (int |tau.v| + friction loss + sum int |F.v|): the closure, 0 = exact."""
        scale = self.motor_work_abs + abs(self.friction_loss) + self.interaction_energy
        return abs(self.balance_residual) / max(scale, 1e-12)


class StrappedSimulator:
    """The exoskeleton strapped to a person who moves as prescribed.

    Args:
        arm: The exoskeleton, adjusted to the person (subject-scaled links).
        motion: The person's motion (its dt is the control period).
        straps: One :class:`Strap` per cuff, in the order of ``motion.cuff_frames``.
        plant: How the plant differs from the controller's model.
        q0, v0: Initial exoskeleton state; default: sitting on the person at t = 0
            (:meth:`PersonMotion.aligned_start`) with the person's joint rates.

    Raises:
        InvalidInputError: Straps that do not match the motion's cuff frames.
    """

    def __init__(self, arm: Arm, motion: PersonMotion, straps: Sequence[Strap],
                 plant: PlantParameters, q0: npt.ArrayLike | None = None,
                 v0: npt.ArrayLike | None = None) -> None:
        frames = tuple(s.frame for s in straps)
        if frames != motion.cuff_frames:
            raise InvalidInputError(f"straps {frames} must match the motion's cuff frames "
                                    f"{motion.cuff_frames}", name="straps", value=frames)
        self.arm = arm
        self.model = arm.model.copy()
        self.model.armature[:] = plant.rotor_inertia
        self.data = self.model.createData()
        self.motion = motion
        self.straps = tuple(straps)
        self.plant = plant
        self.dt = motion.dt
        self.cuff_frames = frames
        self._fids = [self.model.getFrameId(f) for f in frames]
        C = len(frames)
        self._H = np.empty((C, 4, 4))
        self._TW = np.empty((C, 6))
        self._J = np.empty((C, 6, 7))
        self._rng = np.random.default_rng(plant.seed)
        C = len(frames)
        self._nacc = _NACC_FIXED + 2 * C
        q = motion.aligned_start(arm) if q0 is None else q0
        v = motion.v[0] if v0 is None else v0
        qs, bq = _validate.joint_vectors(q, 7)
        vs, bv = _validate.joint_vectors(v, 7, "v")
        if bq or bv:
            raise InvalidInputError("q0 and v0 must have shape (7,)", name="q0", value=q0)
        self.q, self.v, self.t, self.k = qs[0].copy(), vs[0].copy(), 0.0, 0
        self._acc = np.zeros(self._nacc)
        self._pending: FloatArray | None = None
        self._cache: tuple | None = None
        n = motion.periods
        self._log_tau = np.zeros((n, 7))
        self._log_q = np.zeros((n + 1, 7))
        self._log_v = np.zeros((n + 1, 7))
        self._log_w = np.zeros((n, C, 6))
        self._log_p = np.zeros((n, C, 3))
        self._log_pow = np.zeros((n, C))
        self._log_q[0], self._log_v[0] = self.q, self.v
        self.energy_start = self.energy(self.q, self.v)

    # energy ----------------------------------------------------------------

    def energy(self, q: FloatArray, v: FloatArray) -> float:
        """Kinetic (with rotor inertia, from CRBA) plus potential energy [J]."""
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return float(0.5 * v @ M @ v + pin.computePotentialEnergy(self.model, self.data, q))

    # dynamics --------------------------------------------------------------

    def _cuffs(self, q: FloatArray, v: FloatArray, kk: int
               ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Strap wrenches at state (q, v) and grid index kk, all cuffs at once.

        Returns (wrenches in the cuff frames (C, 6), world-aligned (C, 6), cuff powers (C,),
        cuff origins (C, 3), their joint torque sum_i J_i^T W_i (7,)).
        """
        model, data, mo = self.model, self.data, self.motion
        pin.computeJointJacobians(model, data, q)
        pin.forwardKinematics(model, data, q, v)
        H, TW, J = self._H, self._TW, self._J
        for c, f in enumerate(self._fids):
            H[c] = pin.updateFramePlacement(model, data, f).homogeneous
            TW[c] = pin.getFrameVelocity(model, data, f, _LWA).vector
            J[c] = pin.getFrameJacobian(model, data, f, _LOCAL)
        local, world, power = strap_wrenches(self.straps, H, TW, mo.R_cuff[kk], mo.p_cuff[kk],
                                             mo.v_cuff[kk], mo.w_cuff[kk])
        tau_ext = np.einsum("cji,cj->i", J, local)
        return local, world, power, H[:, :3, 3].copy(), tau_ext

    def _deriv(self, q: FloatArray, v: FloatArray, tau: FloatArray, kk: int,
               cuffs: tuple | None = None) -> tuple[FloatArray, FloatArray, tuple]:
        """(a, accumulator rates, cuff values) at (q, v) under tau, grid index kk."""
        cf = self._cuffs(q, v, kk) if cuffs is None else cuffs
        tau_f = self.plant.friction.torque_unchecked(v)
        a = pin.aba(self.model, self.data, q, v, tau - tau_f + cf[4])
        pm = float(tau @ v)
        rates = np.empty(self._nacc)
        rates[0], rates[1], rates[2] = pm, abs(pm), float(tau_f @ v)
        C = len(self.straps)
        rates[3:3 + C] = cf[2]
        rates[3 + C:] = np.abs(cf[2])
        return np.array(a), rates, cf

    # the hardware boundary -------------------------------------------------

    def read(self) -> Measurement:
        """Noisy sample of q, v and the cuff wrenches (cuff frames) at the current time."""
        cf = self._cuffs(self.q, self.v, 2 * self.k)
        self._cache = (self.k, cf)
        p, rng = self.plant, self._rng
        q = self.q + (rng.normal(0.0, p.q_noise, 7) if p.q_noise else 0.0)
        v = self.v + (rng.normal(0.0, p.v_noise, 7) if p.v_noise else 0.0)
        w = cf[0].copy()
        if p.force_noise or p.moment_noise:
            w[:, :3] += rng.normal(0.0, p.force_noise, (w.shape[0], 3))
            w[:, 3:] += rng.normal(0.0, p.moment_noise, (w.shape[0], 3))
        return Measurement(self.t, q, v, w)

    def write(self, tau: npt.ArrayLike) -> None:
        """Apply ``tau`` [N m] (7,) (one period late with the plant's delay) for one period.

        Raises:
            InvalidInputError: A torque that is not 7 finite numbers, or the motion is over.
            SolverError: The integration diverged.
        """
        ts, batched = _validate.joint_vectors(tau, 7, "tau")
        if batched:
            raise InvalidInputError(f"tau must have shape (7,), got {np.shape(tau)}", name="tau",
                                    value=tau)
        k = self.k
        if k >= self.motion.periods:
            raise InvalidInputError(f"the person's motion ends after {self.motion.periods} "
                                    "periods", name="tau", value=k)
        cmd = ts[0].copy()
        if self.plant.delay:
            applied = cmd if self._pending is None else self._pending
            self._pending = cmd
        else:
            applied = cmd
        h = self.dt
        q, v = self.q, self.v
        kk = 2 * k
        cached = self._cache[1] if self._cache is not None and self._cache[0] == k else None
        a1, r1, cf = self._deriv(q, v, applied, kk, cached)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2, r2, _ = self._deriv(q2, v2, applied, kk + 1)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3, r3, _ = self._deriv(q3, v3, applied, kk + 1)
        q4, v4 = q + h * v3, v + h * a3
        a4, r4, _ = self._deriv(q4, v4, applied, kk + 2)
        qn = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        vn = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if not np.all(np.isfinite(qn)) or not np.all(np.isfinite(vn)):
            raise SolverError(f"strapped simulation diverged at t = {self.t:.4g} s",
                              status={"t": self.t, "q": qn, "v": vn})
        self._acc += (h / 6.0) * (r1 + 2.0 * r2 + 2.0 * r3 + r4)
        self._log_tau[k] = applied
        self._log_w[k] = cf[1]
        self._log_pow[k] = cf[2]
        self._log_p[k] = cf[3]
        self.q, self.v = qn, vn
        self.k = k + 1
        self.t = self.k * h
        self._log_q[self.k], self._log_v[self.k] = qn, vn
        self._cache = None

    def result(self) -> CoupledResult:
        """What has been simulated so far."""
        n, C = self.k, len(self.straps)
        acc = self._acc
        return CoupledResult(
            np.arange(n) * self.dt, self._log_q[:n + 1].copy(), self._log_v[:n + 1].copy(),
            self._log_tau[:n].copy(), self._log_w[:n].copy(), self._log_p[:n].copy(),
            self._log_pow[:n].copy(), float(acc[0]), float(acc[1]), float(acc[2]),
            acc[3:3 + C].copy(), acc[3 + C:].copy(), self.energy_start,
            self.energy(self.q, self.v), self.cuff_frames)
