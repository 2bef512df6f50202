"""The bad-input campaign: every public function with each argument replaced by bad values.

A table of public callables, each with valid arguments; :func:`variants` gives the bad
replacements of one argument (NaN, inf, 1e300, complex, strings, bools, None, wrong
shapes, foreign objects) and :func:`outcome` classifies one call: ``"ok"`` (returned,
no NaN anywhere in the result), ``"project"`` (raised an ExoCtrlError), ``"nan"`` (a
NaN came out) or ``"foreign"`` (any other exception). Used by tests/test_bad_input.py
(every variant once) and tests/test_fuzz.py (hypothesis draws).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

import exo_ctrl
from exo_ctrl.estimation.orientation import WristRange
from exo_ctrl.exceptions import ExoCtrlError


@dataclasses.dataclass(frozen=True)
class Case:
    """One public callable with valid keyword arguments.

    Attributes:
        name: Shown in test ids.
        call: ``call(**kwargs)``.
        kwargs: Valid arguments; each one is replaced in turn.
        fuzz: The argument names to replace (default: all).
        nan_ok: Result fields that may hold NaN by contract (gaps in marker data).
    """

    name: str
    call: Callable[..., Any]
    kwargs: dict[str, Any]
    fuzz: tuple[str, ...] | None = None
    nan_ok: bool = False

    @property
    def fuzzed(self) -> tuple[str, ...]:
        return tuple(self.kwargs) if self.fuzz is None else self.fuzz


def _bad_scalars() -> list[Any]:
    return [math.nan, math.inf, -math.inf, 1e300, -1e300, 1j, "0.1", True, None, [0.1, 0.2],
            np.array([math.nan]), np.float64(math.nan), object()]


def variants(value: Any) -> list[Any]:
    """Bad replacements for one valid argument ``value``."""
    if isinstance(value, (bool, str)) or value is None:
        return [1.5, object(), ["x"], math.nan]
    if isinstance(value, (int, float, np.floating, np.integer)):
        return _bad_scalars()
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu" or arr.size == 0:
        return [None, 1.5, "x", object()]
    out: list[Any] = []
    for bad in (math.nan, math.inf, -math.inf, 1e300):
        a = np.array(arr, dtype=np.float64)
        a.flat[0] = bad
        out.append(a)
    out += [arr.astype(complex) + 1j, arr.astype(str), np.ones(arr.shape, dtype=bool),
            [str(x) for x in arr.ravel()], None, "abc", arr.ravel()[:-1],
            np.zeros(arr.shape + (2,)), [], {"a": 1}, object(), [[1.0], [1.0, 2.0]]]
    return out


def has_nan(x: Any, depth: int = 0) -> bool:
    """Whether a NaN is anywhere in ``x`` (arrays, floats, tuples, dataclasses, dicts)."""
    if depth > 6:
        return False
    if isinstance(x, float):
        return math.isnan(x)
    if isinstance(x, np.ndarray):
        return x.dtype.kind in "fc" and bool(np.isnan(x).any())
    if isinstance(x, (np.floating,)):
        return bool(np.isnan(x))
    if isinstance(x, (tuple, list)):
        return any(has_nan(y, depth + 1) for y in x)
    if isinstance(x, dict):
        return any(has_nan(y, depth + 1) for y in x.values())
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return any(has_nan(getattr(x, f.name), depth + 1) for f in dataclasses.fields(x)
                   if not f.name.startswith("_"))
    return False


def outcome(case: Case, kwargs: dict[str, Any]) -> tuple[str, str]:
    """(kind, detail) of ``case.call(**kwargs)``: ok, project, nan or foreign."""
    try:
        with np.errstate(all="ignore"):
            result = case.call(**kwargs)
    except ExoCtrlError as err:
        return "project", f"{type(err).__name__}: {err}"[:160]
    except Exception as err:  # noqa: BLE001 - the point: anything else is a finding
        return "foreign", f"{type(err).__name__}: {err}"[:160]
    if not case.nan_ok and has_nan(result):
        return "nan", repr(result)[:160]
    return "ok", ""


def cases() -> list[Case]:
    """The table: every public function and class of exo_ctrl with valid arguments."""
    arm = exo_ctrl.load_arm()
    q = np.radians([20.0, 30.0, 10.0, 70.0, 100.0, 10.0, 0.0])
    v = np.full(7, 0.1)
    T = exo_ctrl.forward_kinematics(arm, q)
    phi = float(exo_ctrl.swivel_angle(arm, q))
    c = exo_ctrl.joint_centers(arm, q)
    S, E, W = c.shoulder.copy(), c.elbow.copy(), c.wrist.copy()
    P = np.array([0.05, 0.15, 0.25])
    intervals = exo_ctrl.feasible_swivel_intervals(arm, T)
    branch = exo_ctrl.natural_branch(arm)
    head = exo_ctrl.HeadTarget(y=-0.12, z=0.30)
    est = exo_ctrl.SwivelEstimator(head, None, 0.30, 0.28)
    wr = WristRange((0.0, 0.0, 0.0), (1.0, 0.5, 0.3))
    rng = np.random.default_rng(0)
    n = 40
    SS = np.zeros((n, 3)) + rng.normal(0, 1e-3, (n, 3))
    WW = np.array([0.25, -0.2, -0.2]) + rng.normal(0, 0.05, (n, 3))
    ctl = exo_ctrl.SwivelController(arm, exo_ctrl.FixedSwivel(phi))
    sim = exo_ctrl.Simulator(arm)
    friction = exo_ctrl.dynamics.FrictionModel.from_model(arm)
    p_ref = np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
    markers = exo_ctrl.mocap.markers.MarkerSet(("A", "B"), np.arange(5) / 100.0,
                                 rng.normal(0, 0.1, (5, 2, 3)), 100.0)
    Ts = exo_ctrl.forward_kinematics(arm, arm.random_configurations(30, rng))

    def controller_step(q: Any, v: Any, t: Any) -> Any:
        return ctl.step(q, v, t)[0]

    def sim_step(tau: Any) -> Any:
        sim.reset(arm.neutral())
        sim.step(tau)
        return sim.q

    return [
        Case("load_arm", exo_ctrl.load_arm,
             {"upper_arm_length": 0.3, "forearm_length": 0.28, "down": (0.0, 0.0, -1.0),
              "side": "right", "srs_tolerance": 1e-6}),
        Case("forward_kinematics", exo_ctrl.forward_kinematics, {"arm": arm, "q": q},
             ("q",)),
        Case("joint_centers", exo_ctrl.joint_centers, {"arm": arm, "q": q}, ("q",)),
        Case("swivel_angle", exo_ctrl.swivel_angle, {"arm": arm, "q": q}, ("q",)),
        Case("swivel_frame", exo_ctrl.swivel.swivel_frame,
             {"p_shoulder": S, "p_wrist": W, "down": (0.0, 0.0, -1.0)}),
        Case("elbow_circle", exo_ctrl.swivel.elbow_circle,
             {"p_shoulder": S, "p_wrist": W, "upper_arm_length": 0.3, "forearm_length": 0.28,
              "down": (0.0, 0.0, -1.0)}),
        Case("swivel_from_points", exo_ctrl.swivel_from_points,
             {"p_shoulder": S, "p_elbow": E, "p_wrist": W, "down": (0.0, 0.0, -1.0)}),
        Case("solve_ik", exo_ctrl.solve_ik,
             {"arm": arm, "T_world_tool": T, "swivel": phi, "q_ref": q},
             ("T_world_tool", "swivel", "q_ref")),
        Case("solve_ik_batch", exo_ctrl.solve_ik_batch,
             {"arm": arm, "T_world_tool": T[None], "swivel": np.array([phi]), "q_ref": q},
             ("T_world_tool", "swivel", "q_ref")),
        Case("solve_ik_branches_batch", exo_ctrl.solve_ik_branches_batch,
             {"arm": arm, "T_world_tool": T[None], "swivel": np.array([phi])},
             ("T_world_tool", "swivel")),
        Case("feasible_swivel_intervals", exo_ctrl.feasible_swivel_intervals,
             {"arm": arm, "T_world_tool": T}, ("T_world_tool",)),
        Case("clamp_swivel", exo_ctrl.clamp_swivel,
             {"arm": arm, "T_world_tool": T, "swivel": phi - 1.0, "q_ref": q},
             ("T_world_tool", "swivel", "q_ref")),
        Case("clamp_swivel(branch)", exo_ctrl.clamp_swivel,
             {"arm": arm, "T_world_tool": T, "swivel": phi, "branch": branch}, ("branch",)),
        Case("clamp_swivel_batch", exo_ctrl.ik.feasible.clamp_swivel_batch,
             {"arm": arm, "T_world_tool": T[None], "swivel": np.array([phi]), "q_ref": q},
             ("T_world_tool", "swivel", "q_ref")),
        Case("SwivelIntervals.clamp", intervals.clamp, {"swivel": phi, "branch": branch}),
        Case("SwivelIntervals.contains", intervals.contains, {"swivel": phi, "branch": branch}),
        Case("SwivelIntervals.default_branch", intervals.default_branch, {"swivel": phi}),
        Case("solve_ik_qp", exo_ctrl.solve_ik_qp,
             {"arm": arm, "T_world_tool": T, "swivel": phi, "q0": q, "max_iterations": 5,
              "tolerance": 1e-10, "max_step": 0.5, "damping": 1e-12},
             ("T_world_tool", "swivel", "q0", "max_iterations", "tolerance", "max_step",
              "damping")),
        Case("swivel_jacobian", exo_ctrl.ik.qp.swivel_jacobian, {"arm": arm, "q": q}, ("q",)),
        Case("gravity_torque", exo_ctrl.gravity_torque, {"model": arm, "q": q}, ("q",)),
        Case("mass_matrix", exo_ctrl.dynamics.mass_matrix, {"model": arm, "q": q}, ("q",)),
        Case("coriolis_matrix", exo_ctrl.dynamics.coriolis_matrix, {"model": arm, "q": q, "v": v},
             ("q", "v")),
        Case("nonlinear_effects", exo_ctrl.dynamics.nonlinear_effects,
             {"model": arm, "q": q, "v": v}, ("q", "v")),
        Case("compensation_torque", exo_ctrl.compensation_torque,
             {"model": arm, "q": q, "v": v, "friction": friction, "friction_gain": 1.0},
             ("q", "v", "friction_gain")),
        Case("mechanical_energy", exo_ctrl.dynamics.mechanical_energy,
             {"model": arm, "q": q, "v": v}, ("q", "v")),
        Case("forward_dynamics", exo_ctrl.dynamics.forward_dynamics,
             {"model": arm, "q": q, "v": v, "tau": np.zeros(7)}, ("q", "v", "tau")),
        Case("FrictionModel.torque", friction.torque, {"v": v}),
        Case("FrictionModel", exo_ctrl.dynamics.FrictionModel,
             {"damping": np.full(7, 0.1), "coulomb": np.full(7, 0.1),
              "smoothing_velocity": 0.02}),
        Case("manipulability_ellipsoid", exo_ctrl.manipulability.manipulability_ellipsoid,
             {"robot": arm, "q": q}, ("q",)),
        Case("lemma1_sigma1", exo_ctrl.manipulability.lemma1_sigma1,
             {"wrist_shoulder_distance": 0.4, "wrist_elbow_distance": 0.28,
              "wrist_angle": 0.5}),
        Case("build_human_arm", exo_ctrl.manipulability.build_human_arm,
             {"upper_arm_length": 0.3, "forearm_length": 0.28, "upper_arm_mass": 1.8}),
        Case("reference_swivel", exo_ctrl.reference_swivel,
             {"p_shoulder": S, "p_wrist": W, "p_target": P, "upper_arm_length": 0.3,
              "forearm_length": 0.28, "down": (0.0, 0.0, -1.0)}),
        Case("reference_swivel_scalar", exo_ctrl.estimation.reference.reference_swivel_scalar,
             {"p_shoulder": tuple(S.tolist()), "p_wrist": tuple(W.tolist()),
              "p_target": tuple(P.tolist()), "upper_arm_length": 0.3,
              "forearm_length": 0.28, "down": (0.0, 0.0, -1.0)}),
        Case("reference_swivel_numeric", exo_ctrl.estimation.reference.reference_swivel_numeric,
             {"p_shoulder": S, "p_wrist": W, "p_target": P, "upper_arm_length": 0.3,
              "forearm_length": 0.28, "grid": 12}),
        Case("chest_rotation", exo_ctrl.estimation.reference.chest_rotation,
             {"forward": (1.0, 0.0, 0.0), "up": (0.0, 0.0, 1.0)}),
        Case("HeadTarget", exo_ctrl.HeadTarget, {"y": -0.12, "z": 0.3,
                                                 "R_world_chest": np.eye(3)}),
        Case("HeadTarget.position", head.position, {"p_chest": P}),
        Case("fit_head_target", exo_ctrl.estimation.reference.fit_head_target,
             {"p_shoulder": SS, "p_elbow": SS + np.array([0.0, 0.0, -0.3]), "p_wrist": WW,
              "p_chest": SS + np.array([0.07, 0.18, 0.0]), "upper_arm_length": 0.3,
              "forearm_length": 0.28, "grid_step": 0.1, "refine": False},
             ("p_shoulder", "p_wrist", "upper_arm_length", "grid_step"), nan_ok=True),
        Case("availability", exo_ctrl.estimation.orientation.availability,
             {"theta_wrist": np.array([0.1, 0.2, 0.1]), "weights": np.array([1.0, 0.5, 0.2]),
              "wrist_range": wr}, ("theta_wrist", "weights")),
        Case("fit_weights", exo_ctrl.estimation.orientation.fit_weights,
             {"E": rng.uniform(0, 1, (20, 3)), "c_prime": rng.uniform(0, 1, 20),
              "target_norm": 1.0}),
        Case("WristRange", WristRange, {"neutral": (0.0, 0.0, 0.0),
                                        "half_range": (1.0, 0.5, 0.3)}),
        Case("SwivelEstimator", exo_ctrl.SwivelEstimator,
             {"head_target": head, "orientation": None, "upper_arm_length": 0.3,
              "forearm_length": 0.28, "down": (0.0, 0.0, -1.0)},
             ("upper_arm_length", "forearm_length", "down")),
        Case("SwivelEstimator.predict", est.predict,
             {"p_shoulder": S, "p_wrist": W, "p_chest": P}),
        Case("SwivelEstimator.predict_one", est.predict_one,
             {"p_shoulder": tuple(S.tolist()), "p_wrist": tuple(W.tolist()),
              "p_chest": tuple(P.tolist()), "theta5": 0.1, "theta6": 0.0, "theta7": 0.0}),
        # RigidFit holds NaN exactly in the frames it flags valid=False (documented)
        Case("register_cluster", exo_ctrl.mocap.rigid.register_cluster, {"p_ref": p_ref,
                                                            "p": p_ref + 0.01}, nan_ok=True),
        Case("score_center", exo_ctrl.mocap.score.score_center,
             {"T_world_a": np.stack([np.eye(4)] * 5), "T_world_b": Ts[:5]}),
        Case("MarkerSet", exo_ctrl.mocap.markers.MarkerSet,
             {"names": ("A", "B"), "time": np.arange(5) / 100.0,
              "positions": np.zeros((5, 2, 3)), "rate": 100.0}, nan_ok=True),
        Case("fill_gaps", exo_ctrl.mocap.gaps.fill_gaps, {"markers": markers, "max_gap_frames": 3},
             ("max_gap_frames",)),
        Case("FixedPose", exo_ctrl.FixedPose, {"T_world_target": T}),
        Case("MinimumJerkPose", exo_ctrl.MinimumJerkPose,
             {"T_start": T, "T_end": Ts[0], "t_start": 0.0, "duration": 1.0}),
        Case("WearerModel", exo_ctrl.WearerModel,
             {"target": exo_ctrl.FixedPose(T), "stiffness": 400.0, "damping": 40.0},
             ("stiffness", "damping")),
        Case("Simulator", exo_ctrl.Simulator, {"arm": arm, "dt": 1e-3, "substeps": 1},
             ("dt", "substeps")),
        Case("Simulator.reset", sim.reset, {"q": q, "v": v, "t": 0.0}),
        Case("Simulator.step", sim_step, {"tau": np.zeros(7)}),
        Case("FixedSwivel", exo_ctrl.FixedSwivel, {"phi": 0.1}),
        Case("ReferenceSwivel", exo_ctrl.ReferenceSwivel,
             {"p_world_target": (0.05, 0.15, 0.25), "upper_arm_length": 0.3,
              "forearm_length": 0.28, "down": (0.0, 0.0, -1.0)}),
        Case("EstimatorSwivel", exo_ctrl.EstimatorSwivel,
             {"estimator": est, "p_world_chest": (0.07, 0.18, -0.2)}, ("p_world_chest",)),
        Case("ControllerGains", exo_ctrl.ControllerGains,
             {"swivel_stiffness": 400.0, "swivel_rate_limit": 2.0, "friction_gain": 1.0}),
        Case("SwivelController", exo_ctrl.SwivelController,
             {"arm": arm, "source": exo_ctrl.FixedSwivel(0.1), "dt": 1e-3,
              "jump_margin": 1.5, "fade_time": 0.05}, ("dt", "jump_margin", "fade_time")),
        Case("SwivelController.step", controller_step, {"q": q, "v": v, "t": 0.0}),
    ]
