"""Swivel offset from the wrist orientation: delta_phi(theta5, theta6, theta7) (Eqs 29-37).

Kim & Rosen map how close the wrist joints are to their limits to a swivel
offset added to the position-based reference (Eq. 24):

- Availability (Eqs 29-30): C = sum_i w_i ((theta_i - theta_i_ref) / dtheta_i)^2 over the
  wrist joints 5-7, with theta_ref the neutral (mid-range) and dtheta the half range;
  theta_i - theta_i_ref is wrapped to [-pi, pi) (a revolute joint angle is periodic).
  The range comes from the arm's joint limits (:meth:`WristRange.from_limits`) or from
  the recorded angles (:meth:`WristRange.from_data`, min and max of each joint). The
  UL-EXO7's joint 5 range (-5 .. 185 deg: the human forearm's range, palm forward to full
  pronation, with 5 deg to spare each side; ``urdf/README.md``) puts the neutral of joint 5
  at 90 deg: the forearm's anatomical neutral, thumb forward.
- Sigmoid (Eq. 31): delta_phi = delta_phi_max / (1 + exp(-12 (C / Cmax - 0.5))), with one
  map per region: below (phi_fin <= phi_ref) delta_phi_max = phi_min - phi_ref <= 0, and
  above (phi_fin > phi_ref) delta_phi_max = phi_max - phi_ref >= 0. The paper takes
  phi_min = min(phi_fin) and phi_max = 0 (lowest elbow); here both are the extremes of the
  measured swivel over the fitting data, taken on the branch (phi_center - pi,
  phi_center + pi] around its circular mean (so that a swivel wrapping through +-pi, as
  in comb hair, does not give a bound near 2 pi), with phi_ref mapped onto the same branch;
  swivel over the fitting data (so the left arm and swivels above 0 work too).
- Region rule (not stated in the paper; Fig. 12 splits its data by the sign of the
  rotation of joint 5): region "above" when ``sign * (theta_j - theta_j_ref) > 0`` for one
  wrist joint j (default joint 5, the pronation); ``sign`` is learned in the fit as the
  polarity that best agrees with the sign of phi_measured - phi_ref, and the agreement
  is reported.
- Fit (Eqs 32-37): invert the sigmoid, C' = C/Cmax = 0.5 - ln(delta_phi_max / delta_phi
  - 1) / 12 (Eq. 32); ratios delta_phi / delta_phi_max outside the sigmoid's range over
  C' in [0, 1] (including the wrong sign) are clipped to it and counted. Then
  C' = E W with E the rows of theta'_i = ((theta_i - theta_i_ref)/dtheta_i)^2 (Eqs 33-35)
  and the Tikhonov solution W = (E^T E + lambda I)^-1 E^T C' (Eq. 37) with lambda found
  by root finding (Brent) so that ||W|| = 1 (Eq. 36). When the least-squares W is
  shorter than 1 the root is a negative lambda in (-s_min^2, 0), s_min the smallest
  singular value of E (the matrix stays positive definite); ``norm_rule="at_most"``
  keeps lambda = 0 in that case instead.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.estimation import _params
from exo_ctrl.exceptions import InvalidInputError, SolverError
from exo_ctrl.geometry import wrap_angle

FloatArray = npt.NDArray[np.float64]

#: Slope of the sigmoid of Eq. 31 (the paper's 12).
SIGMOID_GAIN = 12.0
#: Range of delta_phi / delta_phi_max produced by C/Cmax in [0, 1].
RATIO_MIN = 1.0 / (1.0 + math.exp(0.5 * SIGMOID_GAIN))
RATIO_MAX = 1.0 / (1.0 + math.exp(-0.5 * SIGMOID_GAIN))
NORM_RULES = ("equal", "at_most")
REGIONS = ("below", "above")


def sigmoid(c_ratio: npt.ArrayLike) -> FloatArray:
    """The map of Eq. 31 without its scale: 1 / (1 + exp(-12 (C/Cmax - 0.5)))."""
    c = np.asarray(c_ratio, dtype=np.float64)
    return 1.0 / (1.0 + np.exp(-SIGMOID_GAIN * (c - 0.5)))


def inverse_sigmoid(ratio: npt.ArrayLike) -> FloatArray:
    """C/Cmax from delta_phi / delta_phi_max in (0, 1) (Eq. 32): 0.5 - ln(1/ratio - 1)/12."""
    r = np.asarray(ratio, dtype=np.float64)
    return 0.5 - np.log(1.0 / r - 1.0) / SIGMOID_GAIN


def _wrap(x: FloatArray) -> FloatArray:
    """Angles wrapped to (-pi, pi] (:func:`exo_ctrl.geometry.wrap_angle`)."""
    return np.asarray(wrap_angle(np.asarray(x, dtype=np.float64)))


def _wrap1(x: float) -> float:
    """One angle wrapped to (-pi, pi]."""
    return wrap_angle(float(x))


def _wrist(theta: npt.ArrayLike, name: str = "theta_wrist") -> tuple[FloatArray, bool]:
    return _validate.vectors(theta, name, 3)


@dataclass(frozen=True)
class WristRange:
    """Neutral position and half range of the wrist joints 5-7 (Eq. 29).

    Attributes:
        neutral: theta_ref = (max + min) / 2 [rad], (3,).
        half_range: dtheta = (max - min) / 2 [rad], (3,), > 0.
        source: "limits" (the arm's joint limits) or "data" (recorded angles).
    """

    neutral: tuple[float, float, float]
    half_range: tuple[float, float, float]
    source: str = "limits"

    def __post_init__(self) -> None:
        for name in ("neutral", "half_range"):
            arr = _validate.as_float_array(getattr(self, name), name)
            if arr.shape != (3,):
                raise InvalidInputError(f"{name} needs 3 entries (joints 5-7), got shape "
                                        f"{arr.shape}", name=name)
            _validate.check_finite(arr, name, _validate.MAX_ANGLE, "rad")
            object.__setattr__(self, name, tuple(arr.tolist()))
        if not all(math.isfinite(x) for x in (*self.neutral, *self.half_range)) or min(
                self.half_range) <= 0:
            raise InvalidInputError(f"wrist range must be finite with half ranges > 0, got "
                                    f"neutral={self.neutral} half_range={self.half_range}",
                                    name="half_range")

    @classmethod
    def from_limits(cls, arm: Any) -> WristRange:
        """From the joint limits of joints 5-7 of an :class:`~exo_ctrl.arm.Arm`."""
        lo, hi = np.asarray(arm.lower)[4:7], np.asarray(arm.upper)[4:7]
        return cls(tuple(float(x) for x in 0.5 * (hi + lo)),
                   tuple(float(x) for x in 0.5 * (hi - lo)), "limits")

    @classmethod
    def from_data(cls, theta_wrist: npt.ArrayLike) -> WristRange:
        """From the min and max of recorded wrist angles [rad], shape (N, 3).

        Raises:
            InvalidInputError: Non-finite angles, or a joint that never moves.
        """
        th, _ = _wrist(theta_wrist)
        # Angles are taken on the branch centred at each joint's circular mean, so that a
        # range straddling +-pi (e.g. a pronation near 180 deg) is not split in two.
        centre = np.angle(np.mean(np.exp(1j * th), axis=0))
        th = centre + _wrap(th - centre)
        lo, hi = th.min(axis=0), th.max(axis=0)
        if np.any(hi - lo <= 1e-9):
            raise InvalidInputError("a wrist joint does not move in the data: its range is 0",
                                    name="theta_wrist")
        return cls(tuple(float(x) for x in 0.5 * (hi + lo)),
                   tuple(float(x) for x in 0.5 * (hi - lo)), "data")

    def normalized(self, theta_wrist: npt.ArrayLike) -> FloatArray:
        """theta'_i = ((theta_i - theta_i_ref) / dtheta_i)^2 (Eq. 33), shape (3,) or (N, 3)."""
        th, batched = _wrist(theta_wrist)
        e = (_wrap(th - np.array(self.neutral)) / np.array(self.half_range)) ** 2
        return e if batched else e[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"neutral": list(self.neutral), "half_range": list(self.half_range),
                "source": self.source}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "wrist_range") -> WristRange:
        """Inverse of :meth:`to_dict`; raises ParameterFileError on bad fields."""
        n = _params.vector(d, "neutral", where, 3)
        h = _params.vector(d, "half_range", where, 3, positive=True)
        s = _params.string(d, "source", where, choices=("limits", "data"))
        return cls(tuple(float(x) for x in n), tuple(float(x) for x in h), s)


def availability(theta_wrist: npt.ArrayLike, weights: npt.ArrayLike,
                 wrist_range: WristRange) -> FloatArray:
    """Joint-angle availability C over the wrist joints (Eqs 29-30).

    Args:
        theta_wrist: theta5..theta7 [rad], shape (3,) or (N, 3).
        weights: w1..w3, shape (3,).
        wrist_range: Neutral and half range of the joints.

    Returns:
        C, shape () or (N,): 0 at the neutral posture, sum(w) at the limits.
    """
    w = _validate.as_float_array(weights, "weights")
    if w.shape != (3,):
        raise InvalidInputError(f"weights must have shape (3,), got {w.shape}", name="weights")
    _validate.check_finite(w, "weights")
    return wrist_range.normalized(theta_wrist) @ w


@dataclass(frozen=True)
class WeightFit:
    """Result of the Tikhonov fit of Eq. 37.

    Attributes:
        weights: W = (w1, w2, w3) / Cmax, (3,).
        lam: The lambda of Eq. 37.
        norm: ||W||.
        residual_rms: RMS of C' - E W over the samples.
        n_samples: Samples used.
    """

    weights: tuple[float, float, float]
    lam: float
    norm: float
    residual_rms: float
    n_samples: int


def _root(brentq: Any, f: Any, a: float, b: float, **kw: float) -> float:
    """scipy's brentq, its failures (no sign change at extreme scales) as SolverError."""
    try:
        return float(brentq(f, a, b, **kw))
    except (ValueError, RuntimeError) as err:
        raise SolverError(f"no Tikhonov lambda in [{a:.6g}, {b:.6g}] reaches the target norm: "
                          f"{err}", status=(a, b)) from err


def fit_weights(E: npt.ArrayLike, c_prime: npt.ArrayLike, *, target_norm: float = 1.0,
                norm_rule: str = "equal") -> WeightFit:
    """Tikhonov weights with lambda chosen so that ||W|| = target (Eqs 35-37).

    Args:
        E: Rows theta'(t) (Eq. 35), shape (N, 3), N >= 3.
        c_prime: C'(t) = C/Cmax, shape (N,).
        target_norm: The bound on ||W|| (the paper's 1).
        norm_rule: "equal": find lambda with ||W(lambda)|| = target (negative lambda when the
            least-squares W is shorter); "at_most": lambda = 0 if the least-squares W is
            within the bound.

    Returns:
        The :class:`WeightFit`.

    Raises:
        InvalidInputError: Shapes, non-finite values, N < 3, unknown ``norm_rule``.
        SolverError: E^T C' = 0 (every W(lambda) is 0) or E is rank deficient so that
            no lambda gives the target norm.
    """
    from scipy.optimize import brentq

    A = _validate.as_float_array(E, "E")
    b = _validate.as_float_array(c_prime, "c_prime")
    if A.ndim != 2 or A.shape[1] != 3 or b.shape != (A.shape[0],) or A.shape[0] < 3:
        raise InvalidInputError(f"E must be (N, 3) with N >= 3 and c_prime (N,), got "
                                f"{A.shape} and {b.shape}", name="E")
    _validate.check_finite(A, "E")
    _validate.check_finite(b, "c_prime")
    if norm_rule not in NORM_RULES:
        raise InvalidInputError(f"norm_rule must be one of {NORM_RULES}, got {norm_rule!r}",
                                name="norm_rule")
    target = _validate.positive_length(target_norm, "target_norm")
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    beta = U.T @ b
    if np.linalg.norm(s * beta) <= 1e-15:
        raise SolverError("E^T C' is zero: every Tikhonov solution is W = 0", status=0.0)

    def weights(lam: float) -> FloatArray:
        return Vt.T @ (s * beta / (s * s + lam))

    def gap(lam: float) -> float:
        return float(np.linalg.norm(s * beta / (s * s + lam))) - target

    s_min2 = float(s[-1] ** 2)
    if s_min2 <= 1e-14 * float(s[0] ** 2):
        raise SolverError(f"E is rank deficient (singular values {s.tolist()}): the wrist "
                          "angles do not vary independently", status=s.tolist())
    g0 = gap(0.0)
    if g0 > 0.0:
        hi = float(np.linalg.norm(A.T @ b)) / target + 1.0
        lam = _root(brentq, gap, 0.0, hi, xtol=1e-14, rtol=1e-12)
    elif g0 == 0.0 or norm_rule == "at_most":
        lam = 0.0
    else:
        lo = -s_min2
        # Approach the pole from above until the norm exceeds the target.
        k, lam_lo = 1, 0.0
        while k < 60:
            lam_lo = lo * (1.0 - 2.0 ** -k)
            if gap(lam_lo) > 0.0:
                break
            k += 1
        else:
            raise SolverError("no lambda > -s_min^2 reaches ||W|| = target "
                              "(C' has no component along the weakest direction of E)",
                              status=g0)
        lam = _root(brentq, gap, lam_lo, 0.0, xtol=1e-14 * max(1.0, s_min2), rtol=1e-12)
    W = weights(lam)
    res = A @ W - b
    return WeightFit(tuple(float(x) for x in W), float(lam), float(np.linalg.norm(W)),
                     float(np.sqrt(np.mean(res ** 2))), int(A.shape[0]))


@dataclass(frozen=True)
class RegionRule:
    """Run-time choice of the sigmoid region (documented in the module docstring).

    Attributes:
        joint: Wrist joint deciding the region: 0, 1, 2 for theta5, theta6, theta7.
        sign: +1 or -1: region "above" when sign * (theta_j - theta_j_ref) > 0.
        agreement: Fraction of fitting samples whose region it predicted right.
    """

    joint: int = 0
    sign: int = 1
    agreement: float = math.nan

    def above(self, theta_wrist: FloatArray, wrist_range: WristRange) -> npt.NDArray[np.bool_]:
        """True where region "above" applies, for (N, 3) angles."""
        dev = _wrap(theta_wrist[:, self.joint] - wrist_range.neutral[self.joint])
        return self.sign * dev > 0.0


@dataclass(frozen=True)
class OrientationOffset:
    """The fitted map delta_phi(phi_ref, theta5..7) of Eqs 29-37, two regions.

    Attributes:
        wrist_range: Neutral and half range of joints 5-7.
        rule: The region rule.
        below: Weights of region phi_fin <= phi_ref.  above: of region phi_fin > phi_ref.
        phi_min, phi_max: Swivel extremes [rad] bounding delta_phi (delta_phi_max, Eq. 31),
            on the branch (phi_center - pi, phi_center + pi].
        phi_center: Centre of that branch [rad] (circular mean of the fitting swivels).
    """

    wrist_range: WristRange
    rule: RegionRule
    below: WeightFit
    above: WeightFit
    phi_min: float
    phi_max: float
    phi_center: float = 0.0

    def delta_phi_max(self, phi_ref: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(below, above) delta_phi_max of Eq. 31 [rad]: min(phi_min - phi_ref, 0), max(...)."""
        p = np.asarray(phi_ref, dtype=np.float64)
        p = self.phi_center + _wrap(p - self.phi_center)
        return np.minimum(self.phi_min - p, 0.0), np.maximum(self.phi_max - p, 0.0)

    def predict(self, phi_ref: npt.ArrayLike, theta_wrist: npt.ArrayLike) -> FloatArray:
        """delta_phi [rad] (Eq. 31 with C/Cmax from Eq. 33), batched.

        Args:
            phi_ref: Reference swivel [rad], shape () or (N,).
            theta_wrist: theta5..theta7 [rad], shape (3,) or (N, 3).

        Returns:
            delta_phi [rad], shape () or (N,).

        Raises:
            InvalidInputError: Shapes or non-finite values.
        """
        th, batched = _wrist(theta_wrist)
        p = _validate.as_float_array(phi_ref, "phi_ref")
        _validate.check_finite(p, "phi_ref")
        p = np.broadcast_to(p.reshape(-1), (th.shape[0],)) if p.size in (1, th.shape[0]) else None
        if p is None:
            raise InvalidInputError("phi_ref must be a scalar or match theta_wrist's batch",
                                    name="phi_ref")
        e = self.wrist_range.normalized(th)
        above = self.rule.above(th, self.wrist_range)
        W = np.where(above[:, None], np.array(self.above.weights), np.array(self.below.weights))
        c = np.einsum("ni,ni->n", e, W)
        lo, hi = self.delta_phi_max(p)
        out = np.where(above, hi, lo) * sigmoid(c)
        return out if batched else out[0]

    def predict_one(self, phi_ref: float, theta5: float, theta6: float, theta7: float) -> float:
        """delta_phi [rad] for one sample, in plain floats (the control-cycle path).

        Raises:
            InvalidInputError: An angle that is not a finite real number [rad].
        """
        n, h = self.wrist_range.neutral, self.wrist_range.half_range
        phi_ref = _validate.angle(phi_ref, "phi_ref")
        t = (_validate.angle(theta5, "theta5"), _validate.angle(theta6, "theta6"),
             _validate.angle(theta7, "theta7"))
        above = self.rule.sign * _wrap1(t[self.rule.joint] - n[self.rule.joint]) > 0.0
        w = self.above.weights if above else self.below.weights
        c = 0.0
        for i in range(3):
            d = _wrap1(t[i] - n[i]) / h[i]
            c += w[i] * d * d
        p = self.phi_center + _wrap1(phi_ref - self.phi_center)
        dmax = max(self.phi_max - p, 0.0) if above else min(self.phi_min - p, 0.0)
        x = -SIGMOID_GAIN * (c - 0.5)
        return dmax / (1.0 + math.exp(x)) if x < 700.0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        def fit(f: WeightFit) -> dict[str, Any]:
            return {"weights": list(f.weights), "lam": f.lam, "norm": f.norm,
                    "residual_rms": None if math.isnan(f.residual_rms) else f.residual_rms,
                    "n_samples": f.n_samples}

        return {"wrist_range": self.wrist_range.to_dict(),
                "rule": {"joint": self.rule.joint, "sign": self.rule.sign,
                         "agreement": None if math.isnan(self.rule.agreement)
                         else self.rule.agreement},
                "below": fit(self.below), "above": fit(self.above),
                "phi_min": self.phi_min, "phi_max": self.phi_max, "phi_center": self.phi_center}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "orientation") -> OrientationOffset:
        """Inverse of :meth:`to_dict`; raises ParameterFileError on bad or missing fields."""
        from exo_ctrl.exceptions import ParameterFileError

        wr = WristRange.from_dict(_params.section(d, "wrist_range", where),
                                  f"{where}.wrist_range")
        r = _params.section(d, "rule", where)
        rule = RegionRule(_params.integer(r, "joint", f"{where}.rule", choices=(0, 1, 2)),
                          _params.integer(r, "sign", f"{where}.rule", choices=(-1, 1)),
                          _params.number(r, "agreement", f"{where}.rule", allow_nan=True))
        fits = {}
        for key in REGIONS:
            f = _params.section(d, key, where)
            w = f"{where}.{key}"
            fits[key] = WeightFit(tuple(float(x) for x in _params.vector(f, "weights", w, 3)),
                                  _params.number(f, "lam", w),
                                  _params.number(f, "norm", w, nonnegative=True),
                                  _params.number(f, "residual_rms", w, nonnegative=True,
                                                 allow_nan=True),
                                  _params.integer(f, "n_samples", w))
        lo = _params.number(d, "phi_min", where)
        hi = _params.number(d, "phi_max", where)
        centre = _params.number(d, "phi_center", where)
        if not (-2 * math.pi <= lo <= hi <= 2 * math.pi):
            raise ParameterFileError(f"{where}: need -2 pi <= phi_min <= phi_max <= 2 pi, got "
                                     f"{lo}, {hi}")
        return cls(wr, rule, fits["below"], fits["above"], lo, hi, centre)


@dataclass(frozen=True)
class OrientationFitReport:
    """Counts of the delta_phi fit.

    Attributes:
        n_below, n_above: Samples per region (by the sign of phi_measured - phi_ref).
        n_clipped_below, n_clipped_above: Samples whose ratio delta_phi / delta_phi_max fell
            outside the sigmoid's range and were clipped (Eq. 32 undefined there).
        rule_agreement: Fraction of samples whose region the run-time rule predicts right.
    """

    n_below: int
    n_above: int
    n_clipped_below: int
    n_clipped_above: int
    rule_agreement: float


def fit_orientation_offset(theta_wrist: npt.ArrayLike, phi_ref: npt.ArrayLike,
                           phi_measured: npt.ArrayLike, wrist_range: WristRange, *,
                           region_joint: int | None = 0,
                           phi_bounds: tuple[float, float] | None = None,
                           norm_rule: str = "equal",
                           ) -> tuple[OrientationOffset, OrientationFitReport]:
    """Fit the two-region delta_phi map from recorded wrist angles and swivels (Eqs 31-37).

    Args:
        theta_wrist: theta5..theta7 [rad], shape (N, 3).
        phi_ref: Reference swivel of each sample [rad], shape (N,).
        phi_measured: Measured swivel [rad], shape (N,) (same branch as phi_ref: the
            difference is taken wrapped to (-pi, pi]).
        wrist_range: Neutral and half range of joints 5-7.
        region_joint: Wrist joint of the region rule (0: theta5, the paper's Fig. 12;
            1: theta6; 2: theta7); None: the joint whose rule agrees best with the data.
        phi_bounds: (phi_min, phi_max) [rad] on the branch around ``phi_center``; None: the
            extremes of phi_measured on that branch.
        norm_rule: See :func:`fit_weights`.

    Returns:
        (the fitted :class:`OrientationOffset`, :class:`OrientationFitReport`).

    Raises:
        InvalidInputError: Shapes, non-finite values, or fewer than 3 samples in a region.
        SolverError: From :func:`fit_weights`.
    """
    th, _ = _wrist(theta_wrist)
    N = th.shape[0]
    pr = _validate.as_float_array(phi_ref, "phi_ref")
    pm = _validate.as_float_array(phi_measured, "phi_measured")
    if pr.shape != (N,) or pm.shape != (N,):
        raise InvalidInputError(f"phi_ref and phi_measured must have shape ({N},), got "
                                f"{pr.shape} and {pm.shape}", name="phi_ref")
    _validate.check_finite(pr, "phi_ref")
    _validate.check_finite(pm, "phi_measured")
    if region_joint not in (0, 1, 2, None):
        raise InvalidInputError(f"region_joint must be 0, 1, 2 or None, got {region_joint!r}",
                                name="region_joint")
    d = np.angle(np.exp(1j * (pm - pr)))
    centre = float(np.angle(np.mean(np.exp(1j * pm))))
    pm_branch = centre + _wrap(pm - centre)
    pr_branch = centre + _wrap(pr - centre)
    lo_b, hi_b = (float(pm_branch.min()), float(pm_branch.max())) if phi_bounds is None \
        else (float(phi_bounds[0]), float(phi_bounds[1]))
    if not lo_b <= hi_b:
        raise InvalidInputError(f"phi_bounds must be (min, max), got {phi_bounds}",
                                name="phi_bounds")
    is_above = d > 0.0
    # Region rule: the polarity of joint j's deviation that best matches the true region.
    rules = []
    for j in (0, 1, 2) if region_joint is None else (region_joint,):
        dev = _wrap(th[:, j] - wrist_range.neutral[j])
        agree_pos = float(np.mean((dev > 0) == is_above))
        sign = 1 if agree_pos >= 0.5 else -1
        agreement = agree_pos if sign == 1 else float(np.mean((-dev > 0) == is_above))
        rules.append((agreement, -j, sign))
    agreement, neg_j, sign = max(rules)
    region_joint = -neg_j
    E_all = wrist_range.normalized(th)
    lo_max = np.minimum(lo_b - pr_branch, 0.0)
    hi_max = np.maximum(hi_b - pr_branch, 0.0)
    fits = {}
    clipped = {}
    counts = {}
    for key, mask, dmax in (("below", ~is_above, lo_max), ("above", is_above, hi_max)):
        n = int(mask.sum())
        counts[key] = n
        if n < 3:
            raise InvalidInputError(f"region {key!r} has {n} samples; the fit needs >= 3 "
                                    "(phi_measured must fall on both sides of phi_ref)",
                                    name="phi_measured")
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(dmax[mask]) > 1e-12, d[mask] / dmax[mask], 0.0)
        out = (ratio < RATIO_MIN) | (ratio > RATIO_MAX)
        clipped[key] = int(out.sum())
        c_prime = inverse_sigmoid(np.clip(ratio, RATIO_MIN, RATIO_MAX))
        fits[key] = fit_weights(E_all[mask], c_prime, norm_rule=norm_rule)
    model = OrientationOffset(wrist_range, RegionRule(region_joint, sign, agreement),
                              fits["below"], fits["above"], lo_b, hi_b, centre)
    report = OrientationFitReport(counts["below"], counts["above"], clipped["below"],
                                  clipped["above"], agreement)
    return model, report
