"""SwivelEstimator: phi_fin = phi_ref + delta_phi (Eq. 24), fitted from recordings, saved as JSON.

phi_ref comes from the wrist position and the head target Pm = Pch + R_chest Po
(Eqs 26-28, 38; :mod:`exo_ctrl.estimation.reference`), delta_phi from the wrist
joints 5-7 (Eqs 29-37; :mod:`exo_ctrl.estimation.orientation`). ``fit`` fits Po
by Eq. 39 on calibration frames and then delta_phi on the residual swivel of the
same frames. Parameters are plain JSON, validated on load (never pickle).

Elbow side of phi_ref (``elbow_side``, passed to
:func:`~exo_ctrl.estimation.reference.reference_swivel` and ``fit_head_target``):
"criterion" takes, of the two elbows whose plane S contains Pm, the one that
maximises Eq. 26 (a jump of pi when the hand passes the head, as in comb hair);
"away" keeps the elbow on the side of f' (Eq. 28 as printed), continuous.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.estimation import _params
from exo_ctrl.estimation.orientation import (
    OrientationFitReport,
    OrientationOffset,
    WristRange,
    fit_orientation_offset,
)
from exo_ctrl.estimation.reference import (
    ELBOW_SIDES,
    HeadTarget,
    HeadTargetFit,
    fit_head_target,
    reference_swivel,
    reference_swivel_scalar,
)
from exo_ctrl.exceptions import InvalidInputError, ParameterFileError
from exo_ctrl.geometry import wrap_angle as wrap_angle  # re-exported (was defined here)
from exo_ctrl.swivel import SwivelFlag, swivel_from_points

FloatArray = npt.NDArray[np.float64]

#: Unfitted head target Po = (y, z) [m] in the chest frame: the middle of the ranges the
#: paper reports (7-16 cm behind and 17-39 cm above the chest marker).
DEFAULT_HEAD_TARGET_Y = -0.115
DEFAULT_HEAD_TARGET_Z = 0.28
FORMAT_TYPE = "SwivelEstimator"
FORMAT_VERSION = 1
_EXCLUDED_FLAGS = (SwivelFlag.ILL_CONDITIONED | SwivelFlag.AXIS_ALONG_DOWN
                   | SwivelFlag.WRIST_AT_SHOULDER | SwivelFlag.ELBOW_ON_AXIS)


#: Largest upper-arm or forearm length accepted from a parameter file [m].
MAX_SEGMENT_LENGTH = 1.0


def default_head_target() -> HeadTarget:
    """The unfitted head target (:data:`DEFAULT_HEAD_TARGET_Y`, ``_Z``), upright chest."""
    return HeadTarget(y=DEFAULT_HEAD_TARGET_Y, z=DEFAULT_HEAD_TARGET_Z)


@dataclass(frozen=True)
class EstimatorFitReport:
    """What :meth:`SwivelEstimator.fit` did.

    Attributes:
        head: The head-target fit (Eq. 39): Po, its error [rad] and frames used.
        orientation: Counts of the delta_phi fit (None when not fitted).
        n_frames: Frames given.  n_used: Frames used for delta_phi (finite, well-conditioned).
        phi_ref_mae: Mean |phi_measured - phi_ref| on the used frames [rad].
        phi_fin_mae: Mean |phi_measured - phi_fin| on the used frames [rad].
    """

    head: HeadTargetFit
    orientation: OrientationFitReport | None
    n_frames: int
    n_used: int
    phi_ref_mae: float
    phi_fin_mae: float


@dataclass(frozen=True, eq=False)
class SwivelEstimator:
    """The swivel estimate phi_fin = phi_ref + delta_phi of Eq. 24.

    Attributes:
        head_target: Pm = Pch + R_chest Po (Eq. 38).
        orientation: The delta_phi map (Eqs 29-37), or None (phi_fin = phi_ref).
        upper_arm_length: U [m].  forearm_length: L [m].
        down: Swivel reference vector a (Eq. 2), world, unit.
        side: "right" or "left".
        elbow_side: "criterion" or "away": which phi_ref (see the module docstring).
    """

    head_target: HeadTarget
    orientation: OrientationOffset | None
    upper_arm_length: float
    forearm_length: float
    down: tuple[float, float, float] = (0.0, 0.0, -1.0)
    side: str = "right"
    elbow_side: str = "criterion"

    def __post_init__(self) -> None:
        _validate.positive_length(self.upper_arm_length, "upper_arm_length")
        _validate.positive_length(self.forearm_length, "forearm_length")
        a = _validate.unit_vector(self.down, "down")
        object.__setattr__(self, "down", tuple(float(x) for x in a))
        if not isinstance(self.side, str) or self.side not in ("right", "left"):
            raise InvalidInputError(f"side must be 'right' or 'left', got {self.side!r}",
                                    name="side", value=self.side)
        if not isinstance(self.elbow_side, str) or self.elbow_side not in ELBOW_SIDES:
            raise InvalidInputError(f"elbow_side must be one of {ELBOW_SIDES}, got "
                                    f"{self.elbow_side!r}", name="elbow_side",
                                    value=self.elbow_side)

    # --- prediction ---------------------------------------------------------

    def phi_ref(self, p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike,
                p_chest: npt.ArrayLike, R_world_chest: npt.ArrayLike | None = None
                ) -> FloatArray:
        """phi_ref [rad] (Eqs 28, 38), shape () or (N,).

        Args:
            p_shoulder, p_wrist: Shoulder and wrist centres [m], world, (3,) or (N, 3).
            p_chest: Chest marker [m], world, (3,) or (N, 3).
            R_world_chest: Chest orientation (3, 3) or (N, 3, 3); None: the head target's
                fixed one.

        Raises:
            InvalidInputError: Shapes or non-finite values.
        """
        Pm = self.head_target.position(p_chest, R_world_chest)
        return reference_swivel(p_shoulder, p_wrist, Pm, self.upper_arm_length,
                                self.forearm_length, self.down, elbow_side=self.elbow_side)

    def predict(self, p_shoulder: npt.ArrayLike, p_wrist: npt.ArrayLike, p_chest: npt.ArrayLike,
                theta_wrist: npt.ArrayLike | None = None,
                R_world_chest: npt.ArrayLike | None = None) -> FloatArray:
        """phi_fin = phi_ref + delta_phi [rad] in (-pi, pi] (Eq. 24), batched.

        Args:
            p_shoulder, p_wrist, p_chest: [m], world, (3,) or (N, 3).
            theta_wrist: Joint angles theta5..7 [rad], (3,) or (N, 3); needed when the
                estimator has an orientation part.
            R_world_chest: Chest orientation(s), or None for the fixed one.

        Raises:
            InvalidInputError: Shapes, non-finite values, or missing ``theta_wrist``.
        """
        phi = self.phi_ref(p_shoulder, p_wrist, p_chest, R_world_chest)
        if self.orientation is None:
            return phi
        if theta_wrist is None:
            raise InvalidInputError("theta_wrist (joints 5-7) is needed: this estimator has a "
                                    "wrist-orientation part", name="theta_wrist")
        return wrap_angle(phi + self.orientation.predict(phi, theta_wrist))

    def predict_one(self, p_shoulder: tuple[float, float, float],
                    p_wrist: tuple[float, float, float], p_chest: tuple[float, float, float],
                    theta5: float = 0.0, theta6: float = 0.0, theta7: float = 0.0) -> float:
        """phi_fin [rad] for one sample, plain floats (the control-cycle path; fixed chest).

        Raises:
            InvalidInputError: Non-finite or non-real values (points [m], angles [rad]).
        """
        R = self.head_target.R_world_chest
        y, z = self.head_target.y, self.head_target.z
        cx, cy, cz = _validate.point(p_chest, "p_chest")
        pm = (cx + y * R[0, 1] + z * R[0, 2], cy + y * R[1, 1] + z * R[1, 2],
              cz + y * R[2, 1] + z * R[2, 2])
        phi, _flags = reference_swivel_scalar(p_shoulder, p_wrist, pm, self.upper_arm_length,
                                              self.forearm_length, self.down,
                                              elbow_side=self.elbow_side)
        t5 = _validate.angle(theta5, "theta5")
        t6 = _validate.angle(theta6, "theta6")
        t7 = _validate.angle(theta7, "theta7")
        if self.orientation is None:
            return phi
        out = phi + self.orientation.predict_one(phi, t5, t6, t7)
        if out > math.pi:
            out -= 2.0 * math.pi
        elif out <= -math.pi:
            out += 2.0 * math.pi
        return out

    # --- fitting ------------------------------------------------------------

    @classmethod
    def fit(cls, p_shoulder: npt.ArrayLike, p_elbow: npt.ArrayLike, p_wrist: npt.ArrayLike,
            p_chest: npt.ArrayLike, theta_wrist: npt.ArrayLike | None, *,
            upper_arm_length: float, forearm_length: float,
            R_world_chest: npt.ArrayLike | None = None,
            down: npt.ArrayLike = (0.0, 0.0, -1.0), side: str = "right",
            wrist_range: WristRange | None = None, region_joint: int | None = 0,
            norm_rule: str = "equal", elbow_side: str = "criterion",
            **head_kwargs: Any) -> tuple[SwivelEstimator, EstimatorFitReport]:
        """Fit Po (Eq. 39) and then delta_phi (Eqs 32-37) on calibration frames.

        Args:
            p_shoulder, p_elbow, p_wrist, p_chest: Calibration frames [m], world, (N, 3);
                NaN rows (marker gaps) are skipped and counted.
            theta_wrist: Human wrist angles theta5..7 [rad], (N, 3); None fits phi_ref only.
            upper_arm_length, forearm_length: U, L [m].
            R_world_chest: Chest orientation: None (upright, facing world +x), (3, 3) or
                (N, 3, 3).
            down: Swivel reference vector a, (3,).
            side: "right" or "left".
            wrist_range: Neutral and range of joints 5-7; None: from ``theta_wrist``.
            region_joint: Wrist joint of the region rule (0: theta5; None: best agreeing).
            norm_rule: See :func:`~exo_ctrl.estimation.orientation.fit_weights`.
            elbow_side: "criterion" or "away" (see the module docstring).
            **head_kwargs: Passed to :func:`~exo_ctrl.estimation.reference.fit_head_target`
                (y_range, z_range, grid_step, refine).

        Returns:
            (estimator, :class:`EstimatorFitReport`).

        Raises:
            InvalidInputError: Shapes, too few usable frames.
            SolverError: The W fit has no solution.
        """
        S = _validate.as_float_array(p_shoulder, "p_shoulder")
        E = _validate.as_float_array(p_elbow, "p_elbow")
        W = _validate.as_float_array(p_wrist, "p_wrist")
        C = _validate.as_float_array(p_chest, "p_chest")
        n = S.shape[0] if S.ndim == 2 else 0
        for arr, name in ((S, "p_shoulder"), (E, "p_elbow"), (W, "p_wrist"), (C, "p_chest")):
            if arr.shape != (n, 3) or n == 0:
                raise InvalidInputError(f"{name} must have shape (N, 3) like p_shoulder, got "
                                        f"{arr.shape}", name=name)
        if not isinstance(elbow_side, str) or elbow_side not in ELBOW_SIDES:
            raise InvalidInputError(f"elbow_side must be one of {ELBOW_SIDES}, got "
                                    f"{elbow_side!r}", name="elbow_side", value=elbow_side)
        a = tuple(float(x) for x in np.asarray(down, dtype=float))
        finite = np.all(np.isfinite(np.concatenate([S, E, W, C], axis=1)), axis=1)
        R_rows = None
        if R_world_chest is not None and np.ndim(R_world_chest) == 3:
            R_arr = np.asarray(R_world_chest, dtype=np.float64)
            finite &= np.all(np.isfinite(R_arr.reshape(n, 9)), axis=1)
            R_rows = R_arr
        th = None
        if theta_wrist is not None:
            th = _validate.as_float_array(theta_wrist, "theta_wrist")
            if th.shape != (n, 3):
                raise InvalidInputError(f"theta_wrist must have shape ({n}, 3), got {th.shape}",
                                        name="theta_wrist")
            finite &= np.all(np.isfinite(th), axis=1)
        idx = np.flatnonzero(finite)
        if idx.size < 10:
            raise InvalidInputError(f"only {idx.size} finite calibration frames; need >= 10",
                                    name="p_shoulder")
        phi_m, flags = swivel_from_points(S[idx], E[idx], W[idx], a, return_flags=True)
        use = (flags & _EXCLUDED_FLAGS) == 0
        idx, phi_m = idx[use], phi_m[use]
        R_use = None if R_rows is None else R_rows[idx]
        head = fit_head_target(S, E, W, C, R_world_chest, upper_arm_length=upper_arm_length,
                               forearm_length=forearm_length, down=down, window=(0, n),
                               elbow_side=elbow_side, **head_kwargs)
        est = cls(head.target, None, upper_arm_length, forearm_length, a, side, elbow_side)
        phi_r = est.phi_ref(S[idx], W[idx], C[idx], R_use)
        ref_mae = float(np.mean(np.abs(wrap_angle(phi_m - phi_r))))
        if th is None:
            rep = EstimatorFitReport(head, None, n, int(idx.size), ref_mae, ref_mae)
            return est, rep
        wr = wrist_range if wrist_range is not None else WristRange.from_data(th[idx])
        orient, orep = fit_orientation_offset(th[idx], phi_r, phi_m, wr,
                                              region_joint=region_joint, norm_rule=norm_rule)
        est = cls(head.target, orient, upper_arm_length, forearm_length, est.down, side,
                  elbow_side)
        phi_f = est.predict(S[idx], W[idx], C[idx], th[idx], R_use)
        fin_mae = float(np.mean(np.abs(wrap_angle(phi_m - phi_f))))
        return est, EstimatorFitReport(head, orep, n, int(idx.size), ref_mae, fin_mae)

    # --- parameters ---------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON parameters (see :meth:`from_dict`)."""
        return {"type": FORMAT_TYPE, "version": FORMAT_VERSION, "side": self.side,
                "upper_arm_length": self.upper_arm_length,
                "forearm_length": self.forearm_length, "down": list(self.down),
                "elbow_side": self.elbow_side,
                "head_target": self.head_target.to_dict(),
                "orientation": None if self.orientation is None else self.orientation.to_dict()}

    @classmethod
    def from_dict(cls, d: Any) -> SwivelEstimator:
        """Rebuild from :meth:`to_dict` output, validating every field.

        Raises:
            ParameterFileError: Not an object, wrong type or version, a missing or bad field
                (the message names it).
        """
        where = "estimator"
        if not isinstance(d, Mapping):
            raise ParameterFileError(f"{where}: expected a JSON object, got {type(d).__name__}")
        if d.get("type") != FORMAT_TYPE or d.get("version") != FORMAT_VERSION:
            raise ParameterFileError(f"{where}: expected type {FORMAT_TYPE!r} version "
                                     f"{FORMAT_VERSION}, got {d.get('type')!r} version "
                                     f"{d.get('version')!r}")
        side = _params.string(d, "side", where, choices=("right", "left"))
        U = _params.number(d, "upper_arm_length", where, positive=True,
                           bound=MAX_SEGMENT_LENGTH)
        L = _params.number(d, "forearm_length", where, positive=True,
                           bound=MAX_SEGMENT_LENGTH)
        down = _params.vector(d, "down", where, 3)
        elbow_side = _params.string(d, "elbow_side", where, choices=ELBOW_SIDES)
        if np.linalg.norm(down) < 1e-12:
            raise ParameterFileError(f"{where}.down: must be non-zero")
        head = HeadTarget.from_dict(dict(_params.section(d, "head_target", where)))
        if "orientation" not in d:
            raise ParameterFileError(f"{where}: missing field 'orientation' (null for none)")
        orient = None
        if d["orientation"] is not None:
            orient = OrientationOffset.from_dict(_params.section(d, "orientation", where),
                                                 f"{where}.orientation")
        return cls(head, orient, U, L, tuple(float(x) for x in down / np.linalg.norm(down)),
                   side, elbow_side)

    def save(self, path: str | Path) -> None:
        """Write the parameters as JSON.

        Raises:
            ParameterFileError: The path cannot be written (a folder, no permission, ...).
        """
        try:
            Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n",
                                  encoding="utf-8")
        except OSError as err:
            raise ParameterFileError(f"cannot write estimator parameters to {path}: {err}",
                                     file=str(path)) from err

    @classmethod
    def load(cls, path: str | Path) -> SwivelEstimator:
        """Read parameters written by :meth:`save` (see :func:`_params.read_json`).

        Raises:
            ParameterFileError: Missing file, not a regular file, over 1 MB, not UTF-8,
                not JSON, nested too deep, or invalid or out-of-range fields.
        """
        p = Path(path)
        d = _params.read_json(p, "estimator parameters")
        try:
            return cls.from_dict(d)
        except ParameterFileError as err:
            raise ParameterFileError(f"{p}: {err}", file=str(p)) from err
