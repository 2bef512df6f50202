"""Rigid-body dynamics of an arm through Pinocchio: gravity, mass matrix, Coriolis, friction.

The paper's controller runs gravity and friction compensation in the background
of the swivel controller (Kim & Rosen 2015, Section 4.3 and Fig. 2). This module
gives the terms of the joint-space equation of motion

    M(q) a + C(q, v) v + g(q) = tau + tau_ext - tau_f(v)

from Pinocchio (CRBA for M, RNEA for C v + g, ``computeGeneralizedGravity`` for
g, ``computeCoriolisMatrix`` for C), and a per-joint friction model whose
parameters are the URDF's ``<dynamics damping=... friction=...>``:
tau_f(v) = b v + f_c tanh(v / v_s), viscous plus a Coulomb term smoothed over
the velocity scale v_s (a plain sign(v) would make the simulated dynamics
discontinuous at rest). The compensation torque is the sum of the terms a
controller cancels: g(q) [+ C(q, v) v] + k_f tau_f(v).

Every function takes an :class:`~exo_ctrl.arm.Arm` or a bare ``pin.Model``
whose configuration is a vector of joint angles (nq == nv), so the formulas
can be checked on one-link fixtures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, ModelError

FloatArray = npt.NDArray[np.float64]
ModelLike = Arm | pin.Model

#: Default velocity scale [rad/s] of the smooth Coulomb term tanh(v / v_s).
DEFAULT_SMOOTHING_VELOCITY = 0.02


def model_of(model: ModelLike) -> pin.Model:
    """The ``pin.Model`` of an Arm or a model, checked to have nq == nv.

    Raises:
        ModelError: ``model`` is neither, or has joints whose configuration is not one
            angle per velocity (free-flyer, spherical, continuous joints).
    """
    m = model.model if isinstance(model, Arm) else model
    if not isinstance(m, pin.Model):
        raise ModelError("expected an exo_ctrl Arm or a pinocchio Model, got "
                         f"{type(model).__name__}")
    if m.nq != m.nv:
        raise ModelError(
            f"model {m.name!r} has nq = {m.nq} != nv = {m.nv}; the dynamics functions need a "
            "configuration that is one angle per joint (revolute or prismatic joints only)")
    return m


def _data_of(model: ModelLike, m: pin.Model, data: pin.Data | None) -> pin.Data:
    if data is not None:
        return data
    if isinstance(model, Arm):
        return model.default_data()
    return m.createData()


def _rows(value: npt.ArrayLike, nv: int, name: str) -> tuple[FloatArray, bool]:
    return _validate.vectors(value, name, nv)


def _pair(q: npt.ArrayLike, v: npt.ArrayLike, nv: int) -> tuple[FloatArray, FloatArray, bool]:
    qs, bq = _rows(q, nv, "q")
    vs, bv = _rows(v, nv, "v")
    if qs.shape[0] != vs.shape[0] and 1 not in (qs.shape[0], vs.shape[0]):
        raise InvalidInputError(f"q and v must have the same batch size, got {qs.shape[0]} "
                                f"and {vs.shape[0]}", name="v", value=v)
    qs, vs = np.broadcast_arrays(qs, vs)
    return qs, vs, bq or bv


# --- friction ---------------------------------------------------------------


@dataclass(frozen=True)
class FrictionModel:
    """Per-joint viscous plus smooth Coulomb friction, tau_f(v) = b v + f_c tanh(v / v_s).

    ``torque(v)`` is the torque the friction absorbs: the joint feels -tau_f(v), and
    a compensating controller adds +tau_f(v).

    Attributes:
        damping: Viscous coefficients b [N m s/rad], shape (nv,), >= 0.
        coulomb: Coulomb levels f_c [N m], shape (nv,), >= 0.
        smoothing_velocity: v_s [rad/s], > 0: tanh(v / v_s) reaches 0.76 f_c at v = v_s.
    """

    damping: FloatArray
    coulomb: FloatArray
    smoothing_velocity: float = DEFAULT_SMOOTHING_VELOCITY

    def __post_init__(self) -> None:
        b = _validate.as_float_array(self.damping, "damping").copy()
        c = _validate.as_float_array(self.coulomb, "coulomb").copy()
        if b.ndim != 1 or b.shape != c.shape:
            raise InvalidInputError(f"damping and coulomb must be 1-D of one length, got shapes "
                                    f"{b.shape} and {c.shape}", name="damping", value=b)
        _validate.check_finite(b, "damping")
        _validate.check_finite(c, "coulomb")
        if np.any(b < 0.0) or np.any(c < 0.0):
            raise InvalidInputError(f"friction coefficients must be >= 0, got damping "
                                    f"{b.tolist()} and coulomb {c.tolist()}", name="damping",
                                    value=b)
        vs = _validate.real(self.smoothing_velocity, "smoothing_velocity", unit="rad/s")
        if not math.isfinite(vs) or vs <= 0.0:
            raise InvalidInputError(f"smoothing_velocity must be a finite velocity > 0 rad/s, "
                                    f"got {self.smoothing_velocity!r}", name="smoothing_velocity",
                                    value=self.smoothing_velocity)
        b.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "damping", b)
        object.__setattr__(self, "coulomb", c)
        object.__setattr__(self, "smoothing_velocity", vs)

    @classmethod
    def from_model(cls, model: ModelLike, *,
                   smoothing_velocity: float = DEFAULT_SMOOTHING_VELOCITY) -> FrictionModel:
        """The friction of the URDF's ``<dynamics damping friction>`` tags (Pinocchio reads them).

        Args:
            model: An Arm or a ``pin.Model`` built from a URDF.
            smoothing_velocity: v_s [rad/s] of the smooth Coulomb term.
        """
        m = model_of(model)
        return cls(np.array(m.damping), np.array(m.friction), smoothing_velocity)

    @classmethod
    def none(cls, nv: int) -> FrictionModel:
        """No friction on ``nv`` joints."""
        return cls(np.zeros(nv), np.zeros(nv))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.damping.shape[0])

    def torque(self, v: npt.ArrayLike) -> FloatArray:
        """Friction torque tau_f(v) = b v + f_c tanh(v / v_s) [N m], shape of ``v``.

        Args:
            v: Joint velocities [rad/s], shape (nv,) or (N, nv).

        Raises:
            InvalidInputError: Wrong shape or non-finite ``v``.
        """
        vs, batched = _rows(v, self.nv, "v")
        out = self.damping * vs + self.coulomb * np.tanh(vs / self.smoothing_velocity)
        return out if batched else out[0]

    def torque_unchecked(self, v: FloatArray) -> FloatArray:
        """:meth:`torque` without validation, for the 1 kHz loop (``v`` finite, (nv,))."""
        return self.damping * v + self.coulomb * np.tanh(v * (1.0 / self.smoothing_velocity))


# --- rigid-body terms -------------------------------------------------------


def gravity_torque(model: ModelLike, q: npt.ArrayLike, *, data: pin.Data | None = None
                   ) -> FloatArray:
    """Generalised gravity g(q) = dV/dq: the torque that holds the arm still [N m].

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        data: Pinocchio work buffer; None: the arm's per-thread buffer (a new one for a model).

    Returns:
        g(q) [N m], shape (nv,) or (N, nv).

    Raises:
        InvalidInputError: Wrong shape or non-finite ``q``.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, batched = _rows(q, m.nv, "q")
    out = np.empty_like(qs)
    for k in range(qs.shape[0]):
        out[k] = pin.computeGeneralizedGravity(m, d, qs[k])
    return out if batched else out[0]


def mass_matrix(model: ModelLike, q: npt.ArrayLike, *, data: pin.Data | None = None
                ) -> FloatArray:
    """Joint-space inertia matrix M(q) from CRBA, symmetric [kg m^2].

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        M(q), shape (nv, nv) or (N, nv, nv).

    Raises:
        InvalidInputError: Wrong shape or non-finite ``q``.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, batched = _rows(q, m.nv, "q")
    out = np.empty((qs.shape[0], m.nv, m.nv))
    for k in range(qs.shape[0]):
        out[k] = symmetric_crba(m, d, qs[k])
    return out if batched else out[0]


def symmetric_crba(model: pin.Model, data: pin.Data, q: FloatArray) -> FloatArray:
    """CRBA's M(q) with the lower triangle filled in (Pinocchio fills the upper one), (nv, nv).

    No validation: for inner loops with a finite ``q`` of shape (nv,).
    """
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def coriolis_matrix(model: ModelLike, q: npt.ArrayLike, v: npt.ArrayLike, *,
                    data: pin.Data | None = None) -> FloatArray:
    """Coriolis and centrifugal matrix C(q, v) with dM/dt - 2 C skew-symmetric [N m s/rad].

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        v: Joint velocities [rad/s], shape (nv,) or (N, nv).
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        C(q, v), shape (nv, nv) or (N, nv, nv); C(q, v) v is the Coriolis torque.

    Raises:
        InvalidInputError: Wrong shapes or non-finite values.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, vs, batched = _pair(q, v, m.nv)
    out = np.empty((qs.shape[0], m.nv, m.nv))
    for k in range(qs.shape[0]):
        out[k] = pin.computeCoriolisMatrix(m, d, qs[k], vs[k])
    return out if batched else out[0]


def nonlinear_effects(model: ModelLike, q: npt.ArrayLike, v: npt.ArrayLike, *,
                      data: pin.Data | None = None) -> FloatArray:
    """C(q, v) v + g(q) from RNEA at zero acceleration [N m].

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        v: Joint velocities [rad/s], shape (nv,) or (N, nv).
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        Shape (nv,) or (N, nv).

    Raises:
        InvalidInputError: Wrong shapes or non-finite values.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, vs, batched = _pair(q, v, m.nv)
    out = np.empty_like(qs)
    for k in range(qs.shape[0]):
        out[k] = pin.nonLinearEffects(m, d, qs[k], vs[k])
    return out if batched else out[0]


def compensation_torque(model: ModelLike, q: npt.ArrayLike, v: npt.ArrayLike, *,
                        friction: FrictionModel | None = None, friction_gain: float = 1.0,
                        coriolis: bool = False, data: pin.Data | None = None) -> FloatArray:
    """The torque that cancels gravity, friction and optionally Coriolis terms [N m].

    tau_comp = g(q) + k_f tau_f(v) [+ C(q, v) v]: with it the arm is weightless and,
    with k_f = 1, frictionless under the model (the background compensation of Fig. 2).

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        v: Joint velocities [rad/s], shape (nv,) or (N, nv).
        friction: Friction model; None: the URDF's (:meth:`FrictionModel.from_model`).
        friction_gain: k_f, the fraction of the modelled friction to cancel, in [0, 1].
        coriolis: Also cancel C(q, v) v.
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        Shape (nv,) or (N, nv).

    Raises:
        InvalidInputError: Wrong shapes, non-finite values, k_f outside [0, 1], or a
            friction model for another number of joints.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    friction_gain = _validate.real(friction_gain, "friction_gain")
    if not (0.0 <= friction_gain <= 1.0):
        raise InvalidInputError(f"friction_gain must be in [0, 1], got {friction_gain!r}",
                                name="friction_gain", value=friction_gain)
    fr = FrictionModel.from_model(m) if friction is None else friction
    if fr.nv != m.nv:
        raise InvalidInputError(f"friction model has {fr.nv} joints, the model {m.nv}",
                                name="friction", value=fr)
    qs, vs, batched = _pair(q, v, m.nv)
    out = (nonlinear_effects(model, qs, vs, data=data) if coriolis
           else gravity_torque(model, qs, data=data))
    out = out + float(friction_gain) * fr.torque(vs)
    return out if batched else out[0]


def mechanical_energy(model: ModelLike, q: npt.ArrayLike, v: npt.ArrayLike, *,
                      data: pin.Data | None = None) -> tuple[FloatArray, FloatArray]:
    """Kinetic energy 1/2 v^T M v and gravitational potential energy [J].

    The potential is Pinocchio's, sum of -m_i g . c_i over the links (zero at the
    world origin height).

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        v: Joint velocities [rad/s], shape (nv,) or (N, nv).
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        (kinetic, potential), each of shape () or (N,).

    Raises:
        InvalidInputError: Wrong shapes or non-finite values.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, vs, batched = _pair(q, v, m.nv)
    kin = np.empty(qs.shape[0])
    pot = np.empty(qs.shape[0])
    for k in range(qs.shape[0]):
        kin[k] = pin.computeKineticEnergy(m, d, qs[k], vs[k])
        pot[k] = pin.computePotentialEnergy(m, d, qs[k])
    if batched:
        return kin, pot
    return kin[0], pot[0]


def forward_dynamics(model: ModelLike, q: npt.ArrayLike, v: npt.ArrayLike, tau: npt.ArrayLike,
                     *, data: pin.Data | None = None) -> FloatArray:
    """Joint accelerations a = M^-1 (tau - C v - g) from Pinocchio's ABA [rad/s^2].

    Args:
        model: Arm or ``pin.Model`` (nq == nv).
        q: Joint positions [rad], shape (nv,) or (N, nv).
        v: Joint velocities [rad/s], shape (nv,) or (N, nv).
        tau: Joint torques [N m] (all of them: motors, friction, external), (nv,) or (N, nv).
        data: Pinocchio work buffer (see :func:`gravity_torque`).

    Returns:
        Shape (nv,) or (N, nv).

    Raises:
        InvalidInputError: Wrong shapes or non-finite values.
        ModelError: ``model`` is not an Arm or a model with nq == nv.
    """
    m = model_of(model)
    d = _data_of(model, m, data)
    qs, vs, bqv = _pair(q, v, m.nv)
    ts, bt = _rows(tau, m.nv, "tau")
    if ts.shape[0] not in (1, qs.shape[0]) and qs.shape[0] != 1:
        raise InvalidInputError(f"tau must have the batch size of q, got {ts.shape[0]} and "
                                f"{qs.shape[0]}", name="tau", value=tau)
    qs, vs, ts = np.broadcast_arrays(qs, vs, ts)
    out = np.empty(qs.shape)
    for k in range(qs.shape[0]):
        out[k] = pin.aba(m, d, qs[k], vs[k], ts[k])
    return out if (bqv or bt) else out[0]
