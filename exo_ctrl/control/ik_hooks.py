"""The IK and the feasible-swivel clamp the controller calls at the commanded swivel.

Both are hooks (plain callables) so that a controller can run without exo_ctrl.ik, with
the closed form, or with any other IK; the defaults find exo_ctrl.ik lazily.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, ModelError, NoFeasibleSolution

FloatArray = npt.NDArray[np.float64]

_TWO_PI = 2.0 * math.pi

#: ``ik(arm, T_world_tool, phi, q_ref) -> q`` (7,); raises UnreachableError/NoFeasibleSolution.
IKFunction = Callable[[Arm, FloatArray, float, FloatArray], FloatArray]
#: ``clamp(arm, T_world_tool, phi, q) -> phi'``: the nearest feasible swivel for the hand pose
#: and the branch of the measured q; raises UnreachableError/NoFeasibleSolution.
ClampFunction = Callable[[Arm, FloatArray, float, FloatArray], float]


def _find(*names: str) -> Any:
    """The first attribute ``module:attr`` of exo_ctrl that exists, or None."""
    import importlib

    for spec in names:
        mod_name, attr = spec.split(":")
        try:
            mod = importlib.import_module(mod_name)
        except ImportError:
            continue
        fn = getattr(mod, attr, None)
        if fn is not None:
            return fn
    return None


def default_ik() -> IKFunction | None:
    """The closed-form IK of :mod:`exo_ctrl.ik` as an :data:`IKFunction`, None if absent."""
    solve = _find("exo_ctrl.ik:solve_ik", "exo_ctrl.ik.closed_form:solve_ik")
    if solve is None:
        return None

    def ik(arm: Arm, T: FloatArray, phi: float, q_ref: FloatArray) -> FloatArray:
        return solve(arm, T, phi, q_ref=q_ref, respect_limits=True).q

    return ik



class FeasibleSwivelClamp:
    """Clamp into the feasible swivel arcs of the IK branch the arm is on (a :data:`ClampFunction`).

    Each call runs one compiled kernel (:func:`exo_ctrl.ik._arcs.clamp_step`): the exact
    feasible arcs of the measured hand pose (those of
    :func:`exo_ctrl.ik.feasible.feasible_swivel_intervals`), the branch the measured q is
    on (:func:`exo_ctrl.ik.feasible.branch_of`) and the nearest feasible swivel on it.
    That costs the same every cycle (no refresh spikes), so by default (``period`` = 1)
    the arcs are never stale; ``period`` > 1 reuses the arcs of the last refresh in
    between (then only the clamp to the cached arcs runs).

    The arcs are shrunk by ``margin`` at both ends: an arc ends where a joint reaches a
    limit or where two IK branches merge, and a branch merge is a singularity of the
    self-motion (joint rates per unit swivel rate grow without bound there). The swivel
    therefore stays on the arm's current branch: a target beyond a merge is held
    ``margin`` short of it (CLAMPED in the status) rather than driven through the
    singular configuration.

    Args:
        period: Calls between refreshes of the arcs, >= 1.
        margin: Inward margin at each arc end [rad], >= 0.

    Raises:
        ModelError: exo_ctrl.ik.feasible is not installed.
        InvalidInputError: ``period`` < 1 or a negative margin.
    """

    def __init__(self, period: int = 1, margin: float = 0.05) -> None:
        try:
            from exo_ctrl.ik import _arcs, closed_form, feasible
        except ImportError as err:
            raise ModelError("FeasibleSwivelClamp needs exo_ctrl.ik.feasible") from err
        if not (isinstance(period, int) and period >= 1):
            raise InvalidInputError(f"period must be an int >= 1, got {period!r}",
                                    name="period", value=period)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInputError(f"margin must be a finite angle >= 0 rad, got {margin!r}",
                                    name="margin", value=margin)
        self.period = period
        self.margin = float(margin)
        self._step = _arcs.clamp_step
        self._to_arcs = _arcs.clamp_to_arcs
        self._constants = feasible._constants
        self._labels = closed_form.BRANCHES
        self._work = (np.empty((8, _arcs.MAX_ARCS, 2)), np.empty(8, dtype=np.int64),
                      np.empty(4))
        self._branch_arcs = np.empty((_arcs.MAX_ARCS, 2))
        self.reset()

    def reset(self) -> None:
        """Drop the cached arcs: the next call recomputes them."""
        self._n: int | None = None
        self._count = 0
        self.branch: str | None = None

    @property
    def arcs(self) -> tuple[tuple[float, float], ...] | None:
        """The branch's arcs after the margin, as of the last refresh (None before one)."""
        if self._n is None:
            return None
        return tuple((a, b) for a, b in self._branch_arcs[:self._n].tolist())

    def _run(self, arm: Arm, T_world_tool: FloatArray, phi: float, q: FloatArray) -> float:
        c = self._constants(arm)
        T = T_world_tool if T_world_tool.flags.c_contiguous else \
            np.ascontiguousarray(T_world_tool)
        qc = q if q.flags.c_contiguous else np.ascontiguousarray(q)
        arcs, counts, info = self._work
        status, b, n, out = self._step(c.ik, c.arcs, T, qc, float(phi), self.margin, arcs,
                                       counts, info, self._branch_arcs)
        if status == 1:
            self._n = None
            self.branch = None
            from exo_ctrl.exceptions import UnreachableError

            raise UnreachableError(float(info[2]), c.reach)
        self.branch = self._labels[b]
        self._n = n
        return out

    def refresh(self, arm: Arm, T_world_tool: FloatArray, q: FloatArray) -> None:
        """Recompute the arcs of the pose and the branch of ``q``.

        Raises:
            UnreachableError: The wrist is out of reach.
        """
        self._run(arm, T_world_tool, 0.0, q)
        self._count = 1

    def __call__(self, arm: Arm, T_world_tool: FloatArray, phi: float, q: FloatArray) -> float:
        """The feasible swivel nearest to ``phi`` on the (cached) arcs [rad].

        Raises:
            UnreachableError: The wrist is out of reach (at a refresh).
            NoFeasibleSolution: The branch has no feasible swivel at this pose.
        """
        if self._n is None or self._count % self.period == 0:
            self._count = 1
            out = self._run(arm, T_world_tool, phi, q)
        else:
            self._count += 1
            out = self._to_arcs(self._branch_arcs, self._n, float(phi))
        if self._n == 0:
            raise NoFeasibleSolution({self.branch or "?": []},
                                     f"IK branch {self.branch!r} has no feasible swivel angle "
                                     "at this hand pose")
        return float(out)


def default_clamp() -> ClampFunction | None:
    """A :class:`FeasibleSwivelClamp` when exo_ctrl.ik.feasible is installed, else None."""
    try:
        return FeasibleSwivelClamp()
    except ModelError:
        return None

