"""The exo_ctrl exception hierarchy: every error the library raises is an ExoCtrlError.

Each exception carries the data a caller needs to react (the offending value,
the valid range, the names that would have been accepted) as attributes, and a
message that says what was wrong and what would be right. Failures inside
Pinocchio, proxsuite or file parsers are re-raised as one of these with
``raise ... from err``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


class ExoCtrlError(Exception):
    """Base class of every exception raised by exo_ctrl."""


# --- input validation -------------------------------------------------------


class InvalidInputError(ExoCtrlError, ValueError):
    """An argument has the wrong shape, type or value (NaN, inf, non-orthonormal, ...)."""

    def __init__(self, message: str, *, name: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class LeakError(InvalidInputError):
    """A leave-one-out fold's fitting set holds frames of the participant it scores."""


# --- models -----------------------------------------------------------------


class ModelError(ExoCtrlError):
    """A robot description cannot be turned into an S-R-S arm."""


class URDFError(ModelError):
    """A URDF file is missing, unreadable or malformed."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


class NameNotFound(ModelError, KeyError):
    """A joint, frame or marker name is not in the model; ``available`` lists the valid ones."""

    kind = "name"

    def __init__(self, name: str, available: Sequence[str]) -> None:
        self.name = name
        self.available = tuple(available)
        shown = ", ".join(self.available[:40]) + (" ..." if len(self.available) > 40 else "")
        super().__init__(f"{self.kind} {name!r} not found; available: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return str(self.args[0])


class JointNotFound(NameNotFound):
    """A joint name is not in the model."""

    kind = "joint"


class FrameNotFound(NameNotFound):
    """A frame name is not in the model."""

    kind = "frame"


class EstimatorNotFound(NameNotFound):
    """A swivel-estimator name that is neither shipped, nor a benchmark contender, nor a file."""

    kind = "estimator"


class NotSRSError(ModelError):
    """The chain is not shoulder-revolute-spherical: axes that should intersect do not.

    Attributes:
        group: "shoulder" or "wrist".
        axes: The joint names of the axes that should meet in one point.
        miss_distance: Largest distance [m] of an axis from their best common point.
        tolerance: The tolerance [m] that was exceeded.
    """

    def __init__(self, message: str, *, group: str = "", axes: Sequence[str] = (),
                 miss_distance: float = float("nan"), tolerance: float = float("nan")) -> None:
        super().__init__(message)
        self.group = group
        self.axes = tuple(axes)
        self.miss_distance = miss_distance
        self.tolerance = tolerance


# --- kinematics -------------------------------------------------------------


class UnreachableError(ExoCtrlError):
    """The wrist centre is outside the shell the arm can reach.

    Attributes:
        distance: Shoulder-to-wrist distance asked for [m].
        reach: (min, max) reachable shoulder-to-wrist distance [m], |U - L| and U + L.
    """

    def __init__(self, distance: float, reach: tuple[float, float]) -> None:
        self.distance = float(distance)
        self.reach = (float(reach[0]), float(reach[1]))
        super().__init__(
            f"wrist centre at {self.distance:.6g} m from the shoulder is unreachable; "
            f"the arm reaches distances in [{self.reach[0]:.6g}, {self.reach[1]:.6g}] m"
        )


class OrientationUnreachableError(UnreachableError):
    """The wrist centre is in reach, but no branch reproduces the tool orientation.

    Arms whose shoulder or wrist axes are not mutually orthogonal cannot reach every
    orientation of their spherical joints. ``distance`` and ``reach`` are as for
    :class:`UnreachableError` (the distance is then inside the reach).
    """

    def __init__(self, distance: float, reach: tuple[float, float], detail: str) -> None:
        super().__init__(distance, reach)
        self.args = (f"{detail} (wrist centre at {self.distance:.6g} m, reach "
                     f"[{self.reach[0]:.6g}, {self.reach[1]:.6g}] m)",)


class JointLimitError(ExoCtrlError):
    """A joint value is outside its position limits."""

    def __init__(self, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        super().__init__(
            f"joint {joint!r} = {self.value:.6g} rad is outside its limits "
            f"[{self.lower:.6g}, {self.upper:.6g}] rad"
        )


class NoFeasibleSolution(ExoCtrlError):
    """No IK branch respects the joint limits.

    Attributes:
        violations: Per branch label, a list of (joint, value, lower, upper, excess) tuples.
    """

    def __init__(self, violations: dict[str, list[tuple[str, float, float, float, float]]],
                 message: str | None = None) -> None:
        self.violations = violations
        if message is None:
            parts = []
            for branch, items in violations.items():
                worst = ", ".join(f"{j} by {e:.3g} rad" for j, _v, _lo, _hi, e in items) or "none"
                parts.append(f"{branch}: {worst}")
            message = "no IK branch within the joint limits (" + "; ".join(parts) + ")"
        super().__init__(message)


class SolverError(ExoCtrlError):
    """A numerical solver (proxsuite QP, root finder, ...) failed; ``status`` is its report."""

    def __init__(self, message: str, *, status: Any = None) -> None:
        super().__init__(message)
        self.status = status


# --- data files -------------------------------------------------------------


class DataFormatError(ExoCtrlError):
    """A recording or parameter file is malformed (wrong header, truncated, bad field)."""

    def __init__(self, message: str, *, file: str | None = None) -> None:
        super().__init__(message)
        self.file = file


class MarkerMissing(DataFormatError):
    """Markers needed by a computation are absent from a recording."""

    def __init__(self, names: Sequence[str], file: str | None = None,
                 available: Sequence[str] = ()) -> None:
        self.names = tuple(names)
        self.available = tuple(available)
        where = f" in {file}" if file else ""
        avail = f"; available: {', '.join(self.available)}" if self.available else ""
        super().__init__(f"marker(s) {', '.join(self.names)} missing{where}{avail}", file=file)


class BodyFrameMissing(MarkerMissing):
    """The body frame cannot be built: its markers are absent, or missing for too long.

    Attributes (besides :class:`MarkerMissing`'s ``names``, ``file``, ``available``):
        fraction: Fraction of the recording's frames without a body frame (1.0 when a
            marker is absent from the file).
        allowed: The largest fraction allowed.
    """

    def __init__(self, names: Sequence[str], file: str | None = None, fraction: float = 1.0,
                 allowed: float = 0.0, available: Sequence[str] = ()) -> None:
        super().__init__(names, file, available)
        self.fraction = float(fraction)
        self.allowed = float(allowed)
        where = f" in {file}" if file else ""
        self.args = (f"body frame (sternum STRN and acromion clusters RSHO1-4, LSHO1-4) "
                     f"undefined in {100 * self.fraction:.1f} % of the frames{where} (at most "
                     f"{100 * self.allowed:.0f} % allowed): marker(s) {', '.join(self.names)} "
                     "missing there",)


class ParameterFileError(DataFormatError):
    """A saved parameter file (fitted estimator, calibration) is invalid."""


# --- optional tools (viewer, browser) -----------------------------------------


class OptionalDependencyError(ExoCtrlError, ImportError):
    """An optional package or program (meshcat, Chromium) is needed but not available.

    Attributes:
        package: What is missing (a Python package or a program name).
        hint: How to install it.
    """

    def __init__(self, package: str, hint: str, *, feature: str = "") -> None:
        self.package = package
        self.hint = hint
        what = f" for {feature}" if feature else ""
        super().__init__(f"{package} is needed{what} but is not available; install it with: {hint}")


class ViewerError(ExoCtrlError):
    """The meshcat viewer or the browser rendering its page failed (server, export, capture)."""
