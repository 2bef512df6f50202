"""Feasible swivel intervals: the swivel angles for which an IK branch respects the joint limits.

For a fixed tool pose the elbow angle theta4 depends only on the shoulder-wrist
distance (Eq. 20), and the shoulder rotation is the zero-swivel one turned about
the shoulder-wrist axis n by the swivel angle phi (Eqs 6-8):

    M(phi) = exp([w1] q1) exp([w2] q2) exp([w3] q3) = C0 + cos(phi) C1 + sin(phi) C2,

and the wrist rotation N(phi) = exp(-[w4] q4) M(phi)^T R_tool R_tool0^T =
exp([w5] q5) exp([w6] q6) exp([w7] q7) is again affine in (cos phi, sin phi).
Each of the six joint angles of a branch therefore reaches a value lambda exactly
where a scalar equation  l^T X(phi) y = k  holds (Shimizu et al. 2008, IKAN), that is
alpha cos(phi) + beta sin(phi) = gamma, solved in closed form:

- middle joint (q2, q6):  a^T X c = a^T exp([b] lambda) c;
- first joint (q1, q5):   (exp([a] lambda) b)^T X c = b . c;
- last joint (q3, q7):    a^T X (exp(-[c] lambda) b) = a . b;

with (a, b, c) the three axes of the group. The same form gives the swivel angles
where the two shoulder (wrist) solutions merge and stop existing (a^T X c = (a.b)(b.c)
+- rho). Between two consecutive roots no branch changes feasibility: a branch of
:data:`~exo_ctrl.ik.closed_form.BRANCHES` (signs of gamma in Eq. 14) is continuous in
phi away from merges, and the singular sets (elbow on axis 1, axis 7 on axis 5) lie
on merges. So one evaluation at each cell's midpoint classifies it, and the interval
ends are the analytic roots, exact to rounding (about 1e-15 rad; up to ~1e-8 rad only
where a joint touches a limit tangentially, where the crossing itself is
ill-conditioned). No grid is involved, so no narrow stretch can be missed.

Conventions:
- Swivel angles as in :mod:`exo_ctrl.swivel` (Eq. 6; phi = 0 lowest elbow). Branch
  labels, the natural branch and the stretched-arm convention are those of
  :mod:`exo_ctrl.ik.closed_form` (the straight arm's swivel turns it about the
  shoulder-wrist line, the frame being completed with the elbow axis).
- A feasible set of one branch is a tuple of closed arcs ``(start, end)`` with
  ``start`` in [-pi, pi] and ``start <= end <= start + 2 pi``: the arc runs from
  ``start`` up to ``end``. An arc through +-pi is reported once, with ``end > pi``
  (e.g. ``(3.0, 3.5)`` holds 3.1 and -3.0); ``phi`` is in it iff
  ``(phi - start) mod 2 pi <= end - start``. The whole circle is ``(-pi, pi)``.
  Arcs are sorted by ``start`` and disjoint.
- Joint angles are points on the circle: a joint is within limits when some
  2 pi representative lies in [lower, upper] (to LIMIT_TOLERANCE = 1e-12 rad, as
  the IK); passing +-pi is not a crossing.
- A pose whose wrist centre is out of reach raises UnreachableError (as solve_ik);
  a branch that exists for no swivel angle (non-orthogonal axes) just has no arcs.

Implementation: one compiled kernel per pose (numba, :mod:`exo_ctrl.ik._arcs`): the
roots above, then each cell between consecutive roots classified at its midpoint by
the closed-form IK kernel itself (:mod:`exo_ctrl.ik._kernel`, the code
:func:`~exo_ctrl.ik.closed_form.solve_ik` runs) and its limit check, so the arcs and
the IK cannot disagree about which branch is where. Cost: scripts/bench.py
``--only feasible`` (as multiples of one Pinocchio forwardKinematics call).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from exo_ctrl import _validate
from exo_ctrl.arm import Arm
from exo_ctrl.exceptions import InvalidInputError, NoFeasibleSolution, UnreachableError
from exo_ctrl.geometry import TWO_PI, wrap_angle
from exo_ctrl.ik import _arcs, _kernel
from exo_ctrl.ik.closed_form import (
    BRANCHES,
    LIMIT_TOLERANCE,
    REACH_TOLERANCE,
    ik_constants,
    natural_branch,
)

FloatArray = npt.NDArray[np.float64]

#: Distance tolerance [m] beyond the reach interval still treated as the boundary (as the IK).
REACH_TOL = REACH_TOLERANCE


# --- per-arm constants --------------------------------------------------------


def _rodrigues(w: FloatArray, theta: float) -> FloatArray:
    """exp([w] theta) for a unit axis w (3,), (3, 3)."""
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)


@dataclass(frozen=True, eq=False)
class _ArmConstants:
    """What the interval computation needs from an Arm, precomputed once per arm.

    ``ik`` is the closed-form IK's record (the cells are classified by the IK kernel),
    ``arcs`` the crossing equations of the two joint groups (g = 0 shoulder: axes a, b,
    c = w1, w2, w3; g = 1 wrist: w5, w6, w7) as a record of :data:`_arcs.ARCS_DTYPE`.
    """

    ik: np.ndarray
    arcs: np.ndarray
    lower: FloatArray
    upper: FloatArray
    reach: tuple[float, float]
    S: FloatArray
    p_tool_wrist: FloatArray


_CONSTANTS: weakref.WeakKeyDictionary[Arm, _ArmConstants] = weakref.WeakKeyDictionary()


def _constants(arm: Arm) -> _ArmConstants:
    """The interval constants of ``arm`` (computed on first use, cached per arm object)."""
    const = _CONSTANTS.get(arm)
    if const is not None:
        return const
    c = ik_constants(arm)
    w = np.array(arm.axes, dtype=np.float64)
    lower, upper = c.lower, c.upper
    limited = (upper - lower) < TWO_PI - 1e-12
    rec = np.zeros(1, dtype=_arcs.ARCS_DTYPE)
    r = rec[0]
    for g, (ja, jb, jc) in enumerate(((0, 1, 2), (4, 5, 6))):
        a, b, cc = w[ja], w[jb], w[jc]
        ab, bc = float(a @ b), float(b @ cc)
        P = float(a @ cc) - ab * bc
        Q = float(a @ np.cross(b, cc))
        rho = math.hypot(P, Q)
        rows = []
        for lam in (lower[jb], upper[jb]):  # middle joint: a^T X c = a^T exp([b] lam) c
            rows.append((a, cc, float(a @ _rodrigues(b, lam) @ cc), limited[jb]))
        for lam in (lower[ja], upper[ja]):  # first joint: (exp([a] lam) b)^T X c = b . c
            rows.append((_rodrigues(a, lam) @ b, cc, bc, limited[ja]))
        for lam in (lower[jc], upper[jc]):  # last joint: a^T X exp(-[c] lam) b = a . b
            rows.append((a, _rodrigues(cc, -lam) @ b, ab, limited[jc]))
        for sign in (1.0, -1.0):  # the two middle-joint solutions merge
            rows.append((a, cc, ab * bc + sign * rho, rho > 1e-12))
        for i, (lv, yv, kk, use) in enumerate(rows):
            r["eq_l"][g, i], r["eq_y"][g, i], r["eq_k"][g, i], r["eq_use"][g, i] = lv, yv, kk, use
    r["R_tool0"] = np.array(arm.T_world_tool0)[:3, :3]
    # branch_of: gamma of Eq. 14 ~ (exp([b] t) p) . (a x b) = cos t (p.k) + sin t ((b x p).k)
    #   + (1 - cos t)(b.p)(b.k), k = a x b, p = sigma c (towards the elbow) for the shoulder
    for g, (a_, b_, p_) in enumerate(((w[0], w[1], c.p_sh), (w[4], w[5], w[6]))):
        k_ = np.cross(a_, b_)
        r["label"][g] = (p_ @ k_, np.cross(b_, p_) @ k_, (b_ @ p_) * (b_ @ k_))
    rec.setflags(write=False)
    const = _ArmConstants(ik=c.record, arcs=rec, lower=lower, upper=upper, reach=c.reach,
                          S=c.S, p_tool_wrist=c.p_tool_wrist)
    _CONSTANTS[arm] = const
    return const


def _intervals(arm: Arm, const: _ArmConstants, T: FloatArray) -> SwivelIntervals:
    """The :class:`SwivelIntervals` of a validated contiguous pose T (4, 4)."""
    arcs = np.empty((8, _arcs.MAX_ARCS, 2))
    counts = np.empty(8, dtype=np.int64)
    info = np.empty(4)
    if _arcs.feasible_arcs(const.ik, const.arcs, T, arcs, counts, info) != _arcs.OK:
        raise UnreachableError(float(info[2]), const.reach)
    intervals = dict.fromkeys(BRANCHES, ())
    for i, n in enumerate(counts.tolist()):
        if n:
            intervals[BRANCHES[i]] = tuple(map(tuple, arcs[i, :n].tolist()))
    q4a, q4b, D, radius = info.tolist()
    return SwivelIntervals._trusted(intervals, natural_branch(arm), (q4a, q4b), D, radius)


def _reach_ok(const: _ArmConstants, T: FloatArray) -> bool:
    W = T[:3, :3] @ const.p_tool_wrist + T[:3, 3]
    D = float(np.linalg.norm(W - const.S))
    lo, hi = const.reach
    if abs(D - 0.5 * (lo + hi)) > 0.5 * (hi - lo) + REACH_TOL:
        raise UnreachableError(D, const.reach)
    return True


def _branch_at(const: _ArmConstants, T: FloatArray, phi: float,
               branch: int) -> tuple[list[float], bool] | None:
    """Joint angles of one branch at one swivel angle, and whether within limits.

    Returns None if the branch does not exist there; the pose must be in reach.
    """
    q = np.empty(7)
    r = _arcs.branch_at(const.ik, T, phi, branch, q)
    return None if r < 0 else (q.tolist(), r == 1)


def _branch_joints(const: _ArmConstants, T: FloatArray,
                   phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Every branch (the IK kernel) at swivel angles phi (K,): q (K, 8, 7), exists (K, 8)."""
    K = phi.shape[0]
    q = np.empty((K, 8, 7))
    valid = np.empty((K, 8), dtype=bool)
    _kernel.branches_batch(const.ik, np.ascontiguousarray(np.broadcast_to(T, (K, 4, 4))),
                           np.ascontiguousarray(phi), np.zeros((K, 7)), q, valid)
    return q, valid


# --- the result -----------------------------------------------------------------


#: A closed arc of swivel angles (start, end) [rad]: start in [-pi, pi], start <= end <=
#: start + 2 pi; it holds phi iff (phi - start) mod 2 pi <= end - start.
Arc = tuple[float, float]
FULL_CIRCLE: Arc = (-math.pi, math.pi)


def _wrap(phi: float) -> float:
    """phi wrapped into (-pi, pi]."""
    return wrap_angle(float(phi))


def arcs_contain(arcs: tuple[Arc, ...], swivel: float) -> bool:
    """Whether the swivel angle ``swivel`` [rad] lies in one of the closed ``arcs``."""
    return any((swivel - a) % TWO_PI <= b - a for a, b in arcs)


def clamp_to_arcs(arcs: tuple[Arc, ...], swivel: float) -> float | None:
    """The point of ``arcs`` nearest to ``swivel`` (angle-wrapped distance) [rad].

    The per-cycle fast path once the arcs of a pose are known (the compiled
    :func:`exo_ctrl.ik._arcs.clamp_to_arcs` the controller's clamp runs). Returns
    ``swivel`` unchanged when it is inside an arc, else the nearer end of the nearest
    arc, wrapped into (-pi, pi]; None when ``arcs`` is empty.
    """
    if not arcs:
        return None
    a = np.array(arcs, dtype=np.float64).reshape(-1, 2)
    return float(_arcs.clamp_to_arcs(a, a.shape[0], float(swivel)))


def _check_branch(branch: str) -> str:
    if not isinstance(branch, str) or branch not in BRANCHES:
        raise InvalidInputError(f"unknown IK branch {branch!r}; the branches are "
                                f"{', '.join(repr(b) for b in BRANCHES)}", name="branch",
                                value=branch)
    return branch


@dataclass(frozen=True)
class SwivelIntervals:
    """The feasible swivel arcs of every IK branch for one tool pose.

    Attributes:
        intervals: Per branch label (all eight of :data:`~exo_ctrl.ik.closed_form.BRANCHES`,
            in that order), the sorted disjoint closed :data:`Arc` s of swivel angles [rad]
            (Eq. 6) where the branch exists and all seven joints are within their limits;
            ``()`` when there are none, ``((-pi, pi),)`` for the whole circle. An arc
            through +-pi is one arc with ``end > pi``.
        natural: The arm's natural branch (:func:`~exo_ctrl.ik.closed_form.natural_branch`).
        q4: Elbow angle of the elbow+ and elbow- branches [rad] (Eq. 20), (2,).
        distance: Shoulder-wrist distance of the pose [m].
        radius: Elbow circle radius of the pose [m] (Eq. 5); ~0 when fully stretched, where
            the swivel angle turns the straight arm about the shoulder-wrist line (the
            IK's convention) without moving the elbow.
    """

    intervals: Mapping[str, tuple[Arc, ...]]
    natural: str
    q4: tuple[float, float]
    distance: float
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", MappingProxyType(dict(self.intervals)))

    @classmethod
    def _trusted(cls, intervals: dict, natural: str, q4: tuple[float, float], distance: float,
                 radius: float) -> SwivelIntervals:
        """Build from the kernel's checked output without the dataclass machinery."""
        self = object.__new__(cls)
        self.__dict__.update(intervals=MappingProxyType(intervals), natural=natural, q4=q4,
                             distance=distance, radius=radius)
        return self

    @property
    def feasible_branches(self) -> tuple[str, ...]:
        """Labels of the branches with at least one feasible swivel angle."""
        return tuple(k for k, v in self.intervals.items() if v)

    def contains(self, swivel: float, branch: str) -> bool:
        """Whether ``swivel`` [rad] is feasible on ``branch``.

        Raises:
            InvalidInputError: Unknown branch label.
        """
        return arcs_contain(self.intervals[_check_branch(branch)],
                            _validate.angle(swivel, "swivel"))

    def measure(self, branch: str) -> float:
        """Total length [rad] of the feasible arcs of ``branch``.

        Raises:
            InvalidInputError: Unknown branch label.
        """
        return float(sum(e - s for s, e in self.intervals[_check_branch(branch)]))

    def default_branch(self, swivel: float) -> str | None:
        """The branch :meth:`clamp` uses when none is given (None if no branch is feasible).

        The natural branch if it has a feasible swivel angle, else the feasible branch
        whose nearest feasible swivel is closest to ``swivel`` (first in ``BRANCHES`` order
        on ties), as :func:`~exo_ctrl.ik.closed_form.solve_ik` falls back from the
        natural branch to the available one nearest to it.

        Raises:
            InvalidInputError: ``swivel`` is not a finite real angle [rad].
        """
        swivel = _validate.angle(swivel, "swivel")
        if self.intervals[self.natural]:
            return self.natural
        best, best_d = None, math.inf
        for label, arcs in self.intervals.items():
            x = clamp_to_arcs(arcs, swivel)
            if x is not None and abs(math.remainder(x - swivel, TWO_PI)) < best_d:
                best, best_d = label, abs(math.remainder(x - swivel, TWO_PI))
        return best

    def clamp(self, swivel: float, branch: str | None = None) -> float:
        """The feasible swivel angle of ``branch`` nearest to ``swivel`` (angle-wrapped) [rad].

        The per-cycle fast path once the intervals of a pose are known: pure Python,
        about 1 us.

        Args:
            swivel: Desired swivel angle [rad].
            branch: Branch label; None: :meth:`default_branch`.

        Returns:
            ``swivel`` itself when it is feasible, else the nearest arc end in (-pi, pi].

        Raises:
            InvalidInputError: Unknown branch label.
            NoFeasibleSolution: No swivel angle is feasible on ``branch`` (on any branch
                when ``branch`` is None); ``violations`` maps the branch(es) to [].
        """
        phi = _validate.angle(swivel, "swivel")
        label = self.default_branch(phi) if branch is None else _check_branch(branch)
        out = None if label is None else clamp_to_arcs(self.intervals[label], phi)
        if out is None:
            raise NoFeasibleSolution(
                {b: [] for b in ((label,) if label else BRANCHES)},
                _no_swivel_message(label, self.feasible_branches))
        return out


def _no_swivel_message(branch: str | None, feasible: tuple[str, ...]) -> str:
    which = f"IK branch {branch!r} has" if branch else "no IK branch has"
    return (f"{which} no swivel angle within the joint limits for this pose (branches with "
            f"feasible swivel angles: {', '.join(feasible) or 'none'})")


_MAX_LENGTH = _validate.MAX_LENGTH


def _pose(T_world_tool: npt.ArrayLike, reach: tuple[float, float]) -> FloatArray:
    """The validated pose as a contiguous float (4, 4) array (the IK's compiled check first);
    a position beyond ``_validate.MAX_LENGTH`` is UnreachableError (see ``_validate.pose``)."""
    T = T_world_tool
    if (type(T) is np.ndarray and T.shape == (4, 4) and T.dtype.char == "d"
            and T.flags.c_contiguous and _kernel.pose_ok(T)
            and -_MAX_LENGTH <= T[0, 3] <= _MAX_LENGTH and -_MAX_LENGTH <= T[1, 3] <= _MAX_LENGTH
            and -_MAX_LENGTH <= T[2, 3] <= _MAX_LENGTH):
        return T
    return np.array(_validate.pose(T_world_tool, "T_world_tool", reach=reach))


def _arcs_from_cells(cuts: list[float], feasible: list[bool]) -> tuple[Arc, ...]:
    """Merge the feasible cells of a circle cut at sorted ``cuts`` into arcs (compiled).

    Cell i runs from cuts[i] to cuts[i + 1] (the last one to cuts[0] + 2 pi); with no cuts
    the single cell is the whole circle.
    """
    arcs = _arcs.merge_cells(np.array(cuts, dtype=np.float64).reshape(-1),
                             np.array(feasible, dtype=bool).reshape(-1))
    return tuple((float(a), float(b)) for a, b in arcs)


def feasible_swivel_intervals(arm: Arm, T_world_tool: npt.ArrayLike) -> SwivelIntervals:
    """The swivel angles of each IK branch that keep every joint within its limits.

    Analytic (Shimizu et al. 2008 style, on the decomposition of Eqs 7-23): the ends are
    closed-form roots of alpha cos(phi) + beta sin(phi) = gamma for each joint limit and
    each merge of two solutions (see the module docstring), so they are exact to
    rounding. One compiled kernel call (scripts/benchmarks/bench_feasible.py).

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).

    Returns:
        :class:`SwivelIntervals`: for each of the eight branches, the closed feasible arcs
        (empty where the branch never exists or never fits the limits).

    Raises:
        InvalidInputError: ``T_world_tool`` is not a finite (4, 4) rigid transform.
        UnreachableError: The wrist centre is out of the arm's reach (carries the distance
            and the reach interval), as for :func:`~exo_ctrl.ik.closed_form.solve_ik`.
    """
    const = _constants(arm)
    return _intervals(arm, const, _pose(T_world_tool, arm.reach))


def _violations(arm: Arm, const: _ArmConstants, q: FloatArray,
                ok: bool) -> list[tuple[str, float, float, float, float]]:
    """(joint, value, lower, upper, excess) of one branch's q (7,); [] if it does not exist."""
    if not ok:
        return []
    out = []
    for j in range(7):
        x, lo, hi = float(q[j]), float(const.lower[j]), float(const.upper[j])
        if x < lo or x > hi:
            out.append((arm.joint_names[j], x, lo, hi, lo - x if x < lo else x - hi))
    return out


def branch_of(arm: Arm, q: npt.ArrayLike) -> str:
    """The IK branch label (:data:`~exo_ctrl.ik.closed_form.BRANCHES`) of a configuration.

    Computed from q alone, by the IK's definitions: shoulder sign = sign of gamma in Eq. 14
    for subproblem 2 of joints 1-2 on Pe0, i.e. of (exp([w2] q2) p_sh) . (w1 x w2) with p_sh
    the unit vector along w3 towards the elbow; elbow+ when sin(alpha) <= 0 for the wrist
    angle alpha = q4 + alpha0 about the elbow axis; wrist sign = sign of
    (exp([w6] q6) w7) . (w5 x w6). A zero gamma (two solutions merged) counts as +.

    Args:
        arm: The arm.
        q: Joint positions [rad], shape (7,).

    Raises:
        InvalidInputError: ``q`` is not a finite vector of shape (7,).
    """
    qa = _validate.as_float_array(q, "q")
    if qa.shape != (7,):
        raise InvalidInputError(f"q must have shape (7,), got {qa.shape}", name="q", value=q)
    _validate.check_finite(qa, "q", _validate.MAX_ANGLE, "rad")
    return BRANCHES[_branch_index(_constants(arm), qa)]


def _branch_index(const: _ArmConstants, q: FloatArray) -> int:
    return int(_arcs.branch_index(const.ik, const.arcs, np.ascontiguousarray(q, dtype=float)))


def clamp_swivel(arm: Arm, T_world_tool: npt.ArrayLike, swivel: float, *,
                 branch: str | None = None, q_ref: npt.ArrayLike | None = None) -> float:
    """The feasible swivel angle nearest to ``swivel`` (angle-wrapped) on one IK branch.

    Which branch: ``branch`` if given; else with ``q_ref`` the branch ``q_ref`` is on
    (:func:`branch_of`: a tracking controller passes its last command and stays on its
    branch); else :meth:`SwivelIntervals.default_branch` (the natural branch, or the
    feasible branch that needs the smallest swivel change).

    Cost: one compiled IK evaluation when ``swivel`` is feasible, else the full
    :func:`feasible_swivel_intervals`. For several swivels of one pose, compute the
    intervals once and call :meth:`SwivelIntervals.clamp`.

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Desired swivel angle [rad] (Eq. 6).
        branch: Branch label (:data:`~exo_ctrl.ik.closed_form.BRANCHES`), or None.
        q_ref: Configuration [rad], shape (7,), whose branch is used when branch is None.

    Returns:
        ``swivel`` itself when it is feasible, else the nearest end of a feasible arc,
        in (-pi, pi] [rad].

    Raises:
        InvalidInputError: Bad pose, swivel, q_ref or branch label.
        UnreachableError: The wrist centre is out of reach.
        NoFeasibleSolution: No swivel angle puts the branch within the joint limits;
            ``violations`` lists, per branch, the joints violating a limit at ``swivel``
            and by how much ([] where the branch does not exist at ``swivel``).
    """
    phi = _validate.angle(swivel, "swivel")
    const = _constants(arm)
    if branch is not None:
        index = BRANCHES.index(_check_branch(branch))
    elif q_ref is not None:
        qr = _validate.as_float_array(q_ref, "q_ref")
        if qr.shape != (7,):
            raise InvalidInputError(f"q_ref must have shape (7,), got {qr.shape}",
                                    name="q_ref", value=q_ref)
        _validate.check_finite(qr, "q_ref", _validate.MAX_ANGLE, "rad")
        index = _branch_index(const, qr)
    else:
        index = -1  # the natural branch when it is feasible here, else default_branch
    T = _pose(T_world_tool, arm.reach)
    _reach_ok(const, T)
    # fast path: the requested swivel is feasible on the branch (one IK evaluation)
    first = BRANCHES.index(natural_branch(arm)) if index < 0 else index
    now = _branch_at(const, T, phi, first)
    if now is not None and now[1]:
        return phi
    result = _intervals(arm, const, T)
    label = result.default_branch(phi) if index < 0 else BRANCHES[index]
    out = None if label is None else clamp_to_arcs(result.intervals[label], phi)
    if out is None:
        labels = (label,) if label is not None else BRANCHES
        q, ok = _branch_joints(const, T, np.array([phi]))
        raise NoFeasibleSolution(
            {b: _violations(arm, const, q[0, BRANCHES.index(b)], bool(ok[0, BRANCHES.index(b)]))
             for b in labels}, _no_swivel_message(label, result.feasible_branches))
    return out


def _branch_index_batch(const: _ArmConstants, q: FloatArray) -> npt.NDArray[np.int64]:
    """:func:`branch_of` as label indices for configurations q (N, 7)."""
    out = np.empty(q.shape[0], dtype=np.int64)
    _arcs.branch_indices(const.ik, const.arcs, np.ascontiguousarray(q, dtype=float), out)
    return out


def clamp_swivel_batch(arm: Arm, T_world_tool: npt.ArrayLike, swivel: npt.ArrayLike, *,
                       branch: str | None = None, q_ref: npt.ArrayLike | None = None
                       ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """:func:`clamp_swivel` for many poses, e.g. along a recorded trajectory.

    Rows whose requested swivel is already feasible are settled by one parallel IK
    call (:func:`~exo_ctrl.ik.closed_form.solve_ik_branches_batch`); only the others
    compute their intervals.

    Args:
        arm: The arm.
        T_world_tool: Tool poses in the world frame, shape (N, 4, 4).
        swivel: Desired swivel angles [rad], scalar or shape (N,).
        branch: One branch label for every row, or None.
        q_ref: Configurations [rad], shape (7,) or (N, 7), whose branches are used when
            branch is None (:func:`branch_of`); None: the natural branch, else as
            :meth:`SwivelIntervals.default_branch`.

    Returns:
        (swivel_out, status): the clamped swivel angles [rad], shape (N,), and an
        :class:`~exo_ctrl.ik.closed_form.IKStatus` per row, shape (N,): OK; UNREACHABLE
        (wrist centre out of reach); LIMITS (no feasible swivel on the row's branch).
        Failed rows keep the requested swivel.

    Raises:
        InvalidInputError: Bad shapes, non-finite values, non-rigid poses, unknown branch.
    """
    from exo_ctrl.ik.closed_form import IKStatus, solve_ik_branches_batch

    T, _batched = _validate.ik_poses(T_world_tool, "T_world_tool")
    n = T.shape[0]
    phi = _validate.as_float_array(swivel, "swivel")
    if phi.ndim == 0:
        phi = np.full(n, float(phi))
    if phi.shape != (n,):
        raise InvalidInputError(f"swivel must be a scalar or have shape ({n},), got "
                                f"{phi.shape}", name="swivel", value=swivel)
    _validate.check_finite(phi, "swivel", _validate.MAX_ANGLE, "rad")
    const = _constants(arm)
    natural = BRANCHES.index(natural_branch(arm))
    if branch is not None:
        idx = np.full(n, BRANCHES.index(_check_branch(branch)), dtype=np.int64)
    elif q_ref is not None:
        qr, _b = _validate.joint_vectors(q_ref, 7, "q_ref")
        if qr.shape[0] not in (1, n):
            raise InvalidInputError(f"q_ref must have shape (7,) or ({n}, 7), got {qr.shape}",
                                    name="q_ref", value=q_ref)
        idx = _branch_index_batch(const, np.broadcast_to(qr, (n, 7)))
    else:
        idx = np.full(n, natural, dtype=np.int64)
    W = np.einsum("nij,j->ni", T[:, :3, :3], const.p_tool_wrist) + T[:, :3, 3]
    D = np.linalg.norm(W - np.asarray(const.S), axis=1)
    lo, hi = const.reach
    reach_ok = np.abs(D - 0.5 * (lo + hi)) <= 0.5 * (hi - lo) + REACH_TOL
    q, valid = solve_ik_branches_batch(arm, T, phi)
    rows = np.arange(n)
    qb = q[rows, idx]
    inside = valid[rows, idx] & np.all((qb >= const.lower - LIMIT_TOLERANCE)
                                       & (qb <= const.upper + LIMIT_TOLERANCE), axis=1)
    out = phi.copy()
    status = np.where(reach_ok, int(IKStatus.OK), int(IKStatus.UNREACHABLE)).astype(np.int64)
    for i in np.flatnonzero(reach_ok & ~inside):
        result = _intervals(arm, const, np.ascontiguousarray(T[i]))
        if branch is None and q_ref is None:
            label = result.default_branch(float(phi[i]))
        else:
            label = BRANCHES[int(idx[i])]
        x = None if label is None else clamp_to_arcs(result.intervals[label], float(phi[i]))
        if x is None:
            status[i] = IKStatus.LIMITS
        else:
            out[i] = x
    return out, status


def branch_configurations(arm: Arm, T_world_tool: npt.ArrayLike,
                          swivel: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Every IK branch at many swivel angles of one tool pose, ignoring the joint limits.

    The evaluator behind the intervals: the closed-form IK kernel at each swivel angle
    (the solutions of :func:`~exo_ctrl.ik.closed_form.solve_ik_branches_batch`, with 0 for
    joints a singular pose leaves undetermined).

    Args:
        arm: The arm.
        T_world_tool: Tool pose in the world frame, shape (4, 4).
        swivel: Swivel angles [rad] (Eq. 6), shape (K,) or ().

    Returns:
        (q, exists): joint angles [rad], shape (K, 8, 7), in the order of ``BRANCHES`` and
        wrapped into (mid - pi, mid + pi] per joint; whether each branch exists, (K, 8).

    Raises:
        InvalidInputError: Bad pose or swivel values.
        UnreachableError: The wrist centre is out of reach.
    """
    T = _pose(T_world_tool, arm.reach)
    phi = _validate.as_float_array(swivel, "swivel").reshape(-1)
    _validate.check_finite(phi, "swivel", _validate.MAX_ANGLE, "rad")
    const = _constants(arm)
    _reach_ok(const, T)
    return _branch_joints(const, T, phi)
