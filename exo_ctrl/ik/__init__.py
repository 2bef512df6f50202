"""Inverse kinematics: Paden-Kahan subproblems, the closed-form swivel IK, and a QP check."""
