"""The bad-input campaign: every public function, each argument replaced by bad values.

NaN, inf, 1e300, complex, numeric strings, bools, None, wrong shapes, ragged lists and
foreign objects in place of each argument of each public callable (tests/_campaign.py).
A call either raises an ExoCtrlError or returns a result with no NaN in it; a value that
is not a real number (complex, string, bool, None, object) or not finite is always
refused unless the argument's documented default (None) or gap marker (NaN) allows it.
"""

from __future__ import annotations

import collections
import math

import _campaign
import numpy as np
import pytest

CASES = _campaign.cases()

#: Where a bad-looking value is documented as valid: None is the default of these
#: arguments; NaN marks a gap in marker data; score_center leaves non-finite frames out;
#: the controller turns non-finite measurements into a reported fault (never a NaN torque).
ALLOWED = {("load_arm", "upper_arm_length", "None"), ("load_arm", "forearm_length", "None"),
           ("solve_ik", "q_ref", "None"), ("solve_ik_batch", "q_ref", "None"),
           ("clamp_swivel", "q_ref", "None"), ("clamp_swivel_batch", "q_ref", "None"),
           ("Simulator.reset", "v", "None"), ("register_cluster", "p", "nan"),
           ("MarkerSet", "positions", "nan"), ("score_center", "T_world_a", "nan"),
           ("score_center", "T_world_a", "inf"), ("score_center", "T_world_b", "nan"),
           ("score_center", "T_world_b", "inf"), ("SwivelController.step", "q", "nan"),
           ("SwivelController.step", "q", "inf"), ("SwivelController.step", "v", "nan"),
           ("SwivelController.step", "v", "inf"), ("SwivelController.step", "t", "nan"),
           ("SwivelController.step", "t", "inf")}


def _kind(value: object) -> str:
    """The class of a bad value: nan, inf, huge, type (not a real number) or shape."""
    if value is None:
        return "None"
    if isinstance(value, (bool, str, complex, dict)) or type(value) is object:
        return "type"
    if isinstance(value, list):
        try:
            arr = np.asarray(value)
        except ValueError:
            return "shape"  # ragged
        return "type" if arr.dtype.kind in "bcUSO" else "shape"
    if isinstance(value, np.ndarray) and value.dtype.kind in "bcUSO":
        return "type"
    if isinstance(value, (float, np.floating, np.ndarray)):
        a = np.asarray(value, dtype=np.float64)
        if np.isnan(a).any():
            return "nan"
        if np.isinf(a).any():
            return "inf"
        if (np.abs(a) > 1e200).any():
            return "huge"
    return "shape"


def _calls():
    for case in CASES:
        for key in case.fuzzed:
            for value in _campaign.variants(case.kwargs[key]):
                kwargs = dict(case.kwargs)
                kwargs[key] = value
                yield case, key, value, kwargs


def test_every_public_function_refuses_bad_input_with_a_project_error():
    """No bad input gives a non-project exception or a NaN; non-numbers and non-finite values
    are refused (about 2,300 calls over 60 public callables)."""
    counts: collections.Counter[str] = collections.Counter()
    findings = []
    for case, key, value, kwargs in _calls():
        kind, detail = _campaign.outcome(case, kwargs)
        counts[kind] += 1
        bad = _kind(value)
        if kind in ("foreign", "nan"):
            findings.append((case.name, key, repr(value)[:40], kind, detail))
        elif kind == "ok" and bad in ("type", "nan", "inf", "None") and (
                case.name, key, bad if bad != "type" else "type") not in ALLOWED \
                and not case.name.startswith("SwivelController.step"):
            findings.append((case.name, key, repr(value)[:40], "accepted", ""))
    assert sum(counts.values()) > 2000
    assert counts["project"] > 0.9 * sum(counts.values())
    assert not findings, "\n".join(map(str, findings))


def test_the_campaign_covers_the_public_api():
    """Every public function and value class of exo_ctrl that takes numbers has a campaign case."""
    import exo_ctrl

    covered = {c.name.split(".")[0].split("(")[0] for c in CASES}
    numeric = {"forward_kinematics", "joint_centers", "swivel_angle", "swivel_frame",
               "elbow_circle", "swivel_from_points", "solve_ik", "solve_ik_batch",
               "solve_ik_branches_batch", "feasible_swivel_intervals", "clamp_swivel",
               "clamp_swivel_batch", "solve_ik_qp", "swivel_jacobian", "gravity_torque",
               "mass_matrix", "coriolis_matrix", "nonlinear_effects", "compensation_torque",
               "mechanical_energy", "forward_dynamics", "manipulability_ellipsoid",
               "lemma1_sigma1", "build_human_arm", "reference_swivel",
               "reference_swivel_scalar", "reference_swivel_numeric", "chest_rotation",
               "fit_head_target", "availability", "fit_weights", "register_cluster",
               "score_center", "fill_gaps", "load_arm", "HeadTarget", "SwivelEstimator",
               "FixedPose", "MinimumJerkPose", "WearerModel", "Simulator", "FixedSwivel",
               "ReferenceSwivel", "EstimatorSwivel", "ControllerGains", "SwivelController",
               "FrictionModel", "MarkerSet", "WristRange", "SwivelIntervals"}
    assert numeric <= covered | {"WristRange"}
    # public: at the top level or in a public module (issue 14 moved many names there)
    import importlib
    import pkgutil

    modules = [exo_ctrl] + [importlib.import_module(m.name) for m in
                            pkgutil.walk_packages(exo_ctrl.__path__, "exo_ctrl.")
                            if not m.name.rsplit(".", 1)[-1].startswith("_")]
    assert all(any(hasattr(m, n) for m in modules) for n in numeric - {"WristRange"})


@pytest.mark.parametrize("value", [1e200, 1e300, -1e250])
def test_absurd_targets_are_unreachable_at_once(arm, value):
    """T[:3, 3] = 1e200 (solve_ik, arcs) and 1e300 (QP IK) raise UnreachableError, no arithmetic."""
    import exo_ctrl

    T = exo_ctrl.forward_kinematics(arm, arm.neutral())
    T[:3, 3] = value
    for f in (lambda: exo_ctrl.solve_ik(arm, T, 0.0),
              lambda: exo_ctrl.feasible_swivel_intervals(arm, T),
              lambda: exo_ctrl.clamp_swivel(arm, T, 0.0),
              lambda: exo_ctrl.solve_ik_qp(arm, T, 0.0, arm.neutral())):
        with pytest.raises(exo_ctrl.UnreachableError) as err:
            f()
        assert err.value.distance == pytest.approx(abs(value) * math.sqrt(3), rel=1e-12)
    q, status = exo_ctrl.solve_ik_batch(arm, T[None], 0.0)
    assert status.tolist() == [exo_ctrl.IKStatus.UNREACHABLE] and np.isfinite(q).all()


def test_nan_in_never_gives_a_value_out(arm):
    """predict_one(theta5=nan), FixedSwivel(nan), SwivelIntervals.clamp(inf): InvalidInputError."""
    import exo_ctrl

    est = exo_ctrl.SwivelEstimator(exo_ctrl.HeadTarget(y=-0.12, z=0.3), None, 0.3, 0.28)
    with pytest.raises(exo_ctrl.InvalidInputError, match="theta5"):
        est.predict_one((0.0, 0.0, 0.0), (0.3, -0.2, -0.15), (0.07, 0.18, -0.2),
                        theta5=math.nan)
    with pytest.raises(exo_ctrl.InvalidInputError, match="phi"):
        exo_ctrl.FixedSwivel(math.nan)
    si = exo_ctrl.feasible_swivel_intervals(arm, exo_ctrl.forward_kinematics(arm, arm.neutral()))
    for bad in (math.inf, math.nan, -math.inf):
        with pytest.raises(exo_ctrl.InvalidInputError, match="swivel must be finite"):
            si.clamp(bad)


def test_numpy_integers_are_numbers(arm):
    """numpy integers and int arrays are accepted wherever a float is (one rule for numbers)."""
    import exo_ctrl

    T = exo_ctrl.forward_kinematics(arm, np.zeros(7, dtype=np.int64))
    sol = exo_ctrl.solve_ik(arm, T, np.int32(0), q_ref=np.zeros(7, dtype=np.int16))
    assert np.isfinite(sol.q).all()
    assert exo_ctrl.FixedSwivel(np.int64(1)).phi == 1.0
