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
