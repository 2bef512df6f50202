"""Inverse kinematics: Paden-Kahan subproblems, the closed-form swivel IK, and a QP check."""

from __future__ import annotations

from exo_ctrl.ik.closed_form import (
    BRANCH_SIGNS,
    BRANCHES,
    IKFlag,
    IKSolution,
    IKStatus,
    natural_branch,
    solve_ik,
    solve_ik_batch,
    solve_ik_branches_batch,
)
from exo_ctrl.ik.subproblems import subproblem1, subproblem2, subproblem3

__all__ = [
    "BRANCHES",
    "BRANCH_SIGNS",
    "IKFlag",
    "IKSolution",
    "IKStatus",
    "natural_branch",
    "solve_ik",
    "solve_ik_batch",
    "solve_ik_branches_batch",
    "subproblem1",
    "subproblem2",
    "subproblem3",
]

# --- feasible swivel intervals and clamping ---
from exo_ctrl.ik.feasible import (  # noqa: E402
    FULL_CIRCLE,
    SwivelIntervals,
    arcs_contain,
    branch_configurations,
    branch_of,
    clamp_swivel,
    clamp_to_arcs,
    feasible_swivel_intervals,
)

__all__ += [
    "FULL_CIRCLE",
    "SwivelIntervals",
    "arcs_contain",
    "branch_configurations",
    "branch_of",
    "clamp_swivel",
    "clamp_to_arcs",
    "feasible_swivel_intervals",
]
