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

    The arcs (:func:`exo_ctrl.ik.feasible.feasible_swivel_intervals`, about 0.3 ms) and
    the branch of the measured q (the branch whose solution at the measured swivel is
    nearest to q) are recomputed every ``period`` calls; in between, the call only
    clamps to the cached arcs (a few us). At 1 kHz and ``period`` = 20 the arcs are at
    most 20 ms old: the hand moves little in that time, and the soft stops take what
    the stale arcs miss.

    The arcs are shrunk by ``margin`` at both ends: an arc ends where a joint reaches a
    limit or where two IK branches merge, and a branch merge is a singularity of the
    self-motion (joint rates per unit swivel rate grow without bound there). The swivel
    therefore stays on the arm's current branch: a target beyond a merge is held
    ``margin`` short of it (CLAMPED in the status) rather than driven through the
    singular configuration.

    Args:
        period: Calls between refreshes, >= 1.
        margin: Inward margin at each arc end [rad], >= 0.

    Raises:
        ModelError: exo_ctrl.ik.feasible is not installed.
        InvalidInputError: ``period`` < 1 or a negative margin.
    """

    def __init__(self, period: int = 20, margin: float = 0.05) -> None:
        intervals = _find("exo_ctrl.ik.feasible:feasible_swivel_intervals")
        branches = _find("exo_ctrl.ik.feasible:branch_configurations")
        to_arcs = _find("exo_ctrl.ik.feasible:clamp_to_arcs")
        if intervals is None or branches is None or to_arcs is None:
            raise ModelError("FeasibleSwivelClamp needs exo_ctrl.ik.feasible "
                             "(feasible_swivel_intervals, branch_configurations, clamp_to_arcs)")
        if not (isinstance(period, int) and period >= 1):
            raise InvalidInputError(f"period must be an int >= 1, got {period!r}",
                                    name="period", value=period)
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInputError(f"margin must be a finite angle >= 0 rad, got {margin!r}",
                                    name="margin", value=margin)
        self.period = period
        self.margin = float(margin)
        self._intervals = intervals
        self._branches = branches
        self._to_arcs = to_arcs
        self.reset()

    def reset(self) -> None:
        """Drop the cached arcs: the next call recomputes them."""
        self._arcs: tuple[tuple[float, float], ...] | None = None
        self._count = 0
        self.branch: str | None = None

    def refresh(self, arm: Arm, T_world_tool: FloatArray, q: FloatArray) -> None:
        """Recompute the arcs of the pose and the branch of ``q``.

        Raises:
            UnreachableError: The wrist is out of reach.
        """
        from exo_ctrl.ik.closed_form import BRANCHES
        from exo_ctrl.swivel import swivel_angle

        self._arcs = None
        result = self._intervals(arm, T_world_tool)
        qs, exists = self._branches(arm, T_world_tool, float(swivel_angle(arm, q)))
        x = qs[0] - q
        x = x - _TWO_PI * np.ceil((x - math.pi) / _TWO_PI)
        d = np.where(exists[0], np.einsum("bi,bi->b", x, x), np.inf)
        label = BRANCHES[int(np.argmin(d))]
        self.branch = label
        m = self.margin
        arcs = []
        for a, b in result.intervals[label]:
            if b - a >= _TWO_PI - 1e-12:  # the whole circle
                arcs.append((a, b))
            elif b - a > 2.0 * m:
                arcs.append((a + m, b - m))
            else:
                arcs.append((0.5 * (a + b), 0.5 * (a + b)))
        self._arcs = tuple(arcs)

    def __call__(self, arm: Arm, T_world_tool: FloatArray, phi: float, q: FloatArray) -> float:
        """The feasible swivel nearest to ``phi`` on the cached arcs [rad].

        Raises:
            UnreachableError: The wrist is out of reach (at a refresh).
            NoFeasibleSolution: The branch has no feasible swivel at this pose.
        """
        if self._arcs is None or self._count % self.period == 0:
            self._count = 0
            self.refresh(arm, T_world_tool, q)
        self._count += 1
        out = self._to_arcs(self._arcs, phi)
        if out is None:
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

