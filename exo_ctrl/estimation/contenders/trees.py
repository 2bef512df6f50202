"""Gradient-boosted regression trees of the swivel on the wrist pose (LightGBM fit, own evaluator).

LightGBM (Ke et al. 2017) fits the trees: it handles 10^5 frames in seconds on one
core and its histogram splits are robust to the features' scales. The fitted
trees are stored as flat arrays (:class:`TreeEnsemble`) in the model's JSON, so
that loading and predicting need neither LightGBM nor pickle; the evaluator is a
numba kernel (:mod:`exo_ctrl._jit`), checked against a numpy evaluator and
LightGBM's own prediction in the tests.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl._jit import jit, jit_parallel, prange
from exo_ctrl.estimation import _params
from exo_ctrl.estimation.dataset import SwivelDataset, SwivelInputs
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.features import N_POSE_FEATURES, pose_features, pose_features_one
from exo_ctrl.estimation.interface import (
    FloatArray,
    SwivelModel,
    circular_mean,
    float_list,
    int_list,
    register,
    wrap_one,
)
from exo_ctrl.exceptions import OptionalDependencyError, ParameterFileError

IntArray = npt.NDArray[np.int64]


@jit
def _eval_one(x: FloatArray, nodes_i: IntArray, nodes_f: FloatArray, roots: IntArray) -> float:
    s = 0.0
    for r in roots:
        k = r
        while nodes_i[k, 0] >= 0:
            k = nodes_i[k, 1] if x[nodes_i[k, 0]] <= nodes_f[k, 0] else nodes_i[k, 2]
        s += nodes_f[k, 1]
    return s


@jit_parallel
def _eval_rows(X: FloatArray, nodes_i: IntArray, nodes_f: FloatArray,
               roots: IntArray) -> FloatArray:
    out = np.zeros(X.shape[0])
    for i in prange(X.shape[0]):
        s = 0.0
        for r in roots:
            k = r
            while nodes_i[k, 0] >= 0:
                k = nodes_i[k, 1] if X[i, nodes_i[k, 0]] <= nodes_f[k, 0] else nodes_i[k, 2]
            s += nodes_f[k, 1]
        out[i] = s
    return out


@dataclass(frozen=True, eq=False)
class TreeEnsemble:
    """Regression trees as flat arrays: the sum of one leaf value per tree.

    Node k is a leaf when ``feature[k] < 0`` (its output ``value[k]``); otherwise the
    sample goes to ``left[k]`` when ``x[feature[k]] <= threshold[k]``, else ``right[k]``.

    Attributes:
        feature, left, right: (n_nodes,) int.  threshold, value: (n_nodes,) float.
        roots: Root node of each tree, (n_trees,).  n_features: Width of x.
    """

    feature: IntArray
    threshold: FloatArray
    left: IntArray
    right: IntArray
    value: FloatArray
    roots: IntArray
    n_features: int

    def __post_init__(self) -> None:
        n = self.feature.shape[0]
        where = "trees"
        for name in ("threshold", "left", "right", "value"):
            if getattr(self, name).shape != (n,):
                raise ParameterFileError(f"{where}.{name}: expected {n} entries")
        internal = self.feature >= 0
        if np.any(self.feature >= self.n_features):
            raise ParameterFileError(f"{where}.feature: index >= {self.n_features}")
        for name in ("left", "right"):
            ch = getattr(self, name)[internal]
            idx = np.flatnonzero(internal)
            if np.any((ch < 0) | (ch >= n)) or np.any(ch <= idx):
                raise ParameterFileError(f"{where}.{name}: children must be later nodes in "
                                         f"0..{n - 1} (no cycle)")
        if self.roots.size == 0 or np.any((self.roots < 0) | (self.roots >= n)):
            raise ParameterFileError(f"{where}.roots: entries must be nodes in 0..{n - 1}")
        for name in ("feature", "threshold", "left", "right", "value", "roots"):
            getattr(self, name).setflags(write=False)
        # packed copies for the compiled kernel (fewer arguments: a cheaper call)
        object.__setattr__(self, "_nodes_i", np.ascontiguousarray(
            np.stack([self.feature, self.left, self.right], axis=1)))
        object.__setattr__(self, "_nodes_f", np.ascontiguousarray(
            np.stack([self.threshold, self.value], axis=1)))
        object.__setattr__(self, "_roots", np.ascontiguousarray(self.roots))

    @classmethod
    def from_lightgbm(cls, booster: Any) -> TreeEnsemble:
        """Flatten a fitted ``lightgbm.Booster`` (numerical ``<=`` splits only)."""
        dump = booster.dump_model()
        feat: list[int] = []
        thr: list[float] = []
        lft: list[int] = []
        rgt: list[int] = []
        val: list[float] = []
        roots: list[int] = []

        def add(node: Mapping[str, Any]) -> int:
            k = len(feat)
            feat.append(-1)
            thr.append(0.0)
            lft.append(-1)
            rgt.append(-1)
            val.append(0.0)
            if "leaf_value" in node:
                val[k] = float(node["leaf_value"])
                return k
            if node.get("decision_type", "<=") != "<=":
                raise ParameterFileError(f"unsupported LightGBM split {node['decision_type']!r}")
            feat[k] = int(node["split_feature"])
            thr[k] = float(node["threshold"])
            lft[k] = add(node["left_child"])
            rgt[k] = add(node["right_child"])
            return k

        for tree in dump["tree_info"]:
            roots.append(add(tree["tree_structure"]))
        return cls(np.array(feat, dtype=np.int64), np.array(thr), np.array(lft, dtype=np.int64),
                   np.array(rgt, dtype=np.int64), np.array(val),
                   np.array(roots, dtype=np.int64), int(dump["max_feature_idx"]) + 1)

    def predict(self, X: FloatArray) -> FloatArray:
        """Sum of the trees' leaf values for each row of X, (N,)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        return _eval_rows(X, self._nodes_i, self._nodes_f, self._roots)  # type: ignore

    def predict_row(self, x: FloatArray) -> float:
        """The sum for one feature vector x, (n_features,) (the control-cycle path)."""
        return float(_eval_one(x, self._nodes_i, self._nodes_f, self._roots))  # type: ignore

    def predict_numpy(self, X: FloatArray) -> FloatArray:
        """The same sum with numpy only (the reference for the compiled kernel)."""
        out = np.zeros(X.shape[0])
        rows = np.arange(X.shape[0])
        for r in self.roots:
            k = np.full(X.shape[0], r)
            while True:
                f = self.feature[k]
                inner = f >= 0
                if not inner.any():
                    break
                go_left = X[rows, np.where(inner, f, 0)] <= self.threshold[k]
                k = np.where(inner, np.where(go_left, self.left[k], self.right[k]), k)
            out += self.value[k]
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON arrays."""
        return {"n_features": self.n_features, "feature": self.feature.tolist(),
                "threshold": self.threshold.tolist(), "left": self.left.tolist(),
                "right": self.right.tolist(), "value": self.value.tolist(),
                "roots": self.roots.tolist()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str) -> TreeEnsemble:
        """From :meth:`to_dict`, validated (shapes, indices, no cycle)."""
        nf = _params.integer(d, "n_features", where)
        feature = int_list(d, "feature", where)
        n = feature.size
        return cls(feature.copy(), float_list(d, "threshold", where, (n,)).copy(),
                   int_list(d, "left", where, n).copy(), int_list(d, "right", where, n).copy(),
                   float_list(d, "value", where, (n,)).copy(), int_list(d, "roots", where).copy(),
                   nf)


#: LightGBM settings of the benchmark (shallow trees, strong leaf minimum: 8 people only).
DEFAULT_BOOSTING = {"n_estimators": 150, "learning_rate": 0.05, "num_leaves": 15,
                    "min_child_samples": 200, "subsample": 0.5, "subsample_freq": 1,
                    "colsample_bytree": 0.8, "reg_lambda": 1.0}


@register
class GradientBoosting(SwivelModel):
    """phi = c + sum of trees(pose features), c the population's circular mean.

    Attributes:
        settings: LightGBM parameters used by :meth:`fit`.
        centre: c [rad].  trees: The fitted :class:`TreeEnsemble` (None before fit).
    """

    kind = "gradient_boosting"

    def __init__(self, settings: Mapping[str, Any] | None = None, seed: int = 0) -> None:
        super().__init__()
        self.settings = dict(DEFAULT_BOOSTING if settings is None else settings)
        self.seed = int(seed)
        self.centre = 0.0
        self.trees: TreeEnsemble | None = None

    @staticmethod
    def _features(inputs: SwivelInputs) -> FloatArray:
        return pose_features(inputs.p_shoulder, inputs.p_wrist, inputs.R_hand,
                             inputs.upper_arm_length, inputs.forearm_length)

    def fit(self, data: SwivelDataset) -> GradientBoosting:
        """Fit the trees with LightGBM on every frame of ``data``.

        Raises:
            OptionalDependencyError: LightGBM is not installed (only fitting needs it).
        """
        try:
            import lightgbm
            import sklearn  # noqa: F401  (LightGBM's LGBMRegressor interface needs it)
        except ImportError as err:
            raise OptionalDependencyError("lightgbm and scikit-learn",
                                          'pip install -e ".[fit]"') from err
        X = self._features(data.inputs())
        self.centre = circular_mean(data.phi)
        y = wrap_angle(data.phi - self.centre)
        reg = lightgbm.LGBMRegressor(**self.settings, random_state=self.seed, n_jobs=1,
                                     verbose=-1)
        reg.fit(X, y)
        self.trees = TreeEnsemble.from_lightgbm(reg.booster_)
        return self

    def _trees(self) -> TreeEnsemble:
        if self.trees is None:
            from exo_ctrl.exceptions import InvalidInputError

            raise InvalidInputError("gradient_boosting: fit() first", name="trees")
        return self.trees

    def predict(self, inputs: SwivelInputs) -> FloatArray:
        """Batched estimate [rad]."""
        return wrap_angle(self.centre + self._trees().predict(self._features(inputs)))

    def predict_one(self, p_shoulder: Sequence[float], p_wrist: Sequence[float],
                    R_hand: Sequence[Sequence[float]], p_chest: Sequence[float] = (0, 0, 0),
                    theta_wrist: Sequence[float] = (0.0, 0.0, 0.0)) -> float:
        """One estimate [rad] for the adapted person."""
        p = self._person()
        f = pose_features_one(p_shoulder, p_wrist, R_hand,
                              p.upper_arm_length + p.forearm_length)
        return wrap_one(self.centre + self._trees().predict_row(np.array(f)))

    def params(self) -> dict[str, Any]:
        """Settings, centre and the flat trees."""
        return {"settings": self.settings, "seed": self.seed, "centre": self.centre,
                "trees": self._trees().to_dict()}

    @classmethod
    def from_params(cls, d: Mapping[str, Any], where: str) -> GradientBoosting:
        """From :meth:`params`."""
        settings = _params.section(d, "settings", where)
        m = cls(dict(settings), _params.integer(d, "seed", where))
        m.centre = _params.number(d, "centre", where)
        m.trees = TreeEnsemble.from_dict(_params.section(d, "trees", where), f"{where}.trees")
        if m.trees.n_features != N_POSE_FEATURES:
            raise ParameterFileError(f"{where}.trees.n_features: expected {N_POSE_FEATURES}, "
                                     f"got {m.trees.n_features}")
        return m
