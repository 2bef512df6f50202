"""Leave-one-participant-out scoring of swivel estimators, in three calibration protocols.

For each participant P of a :class:`~exo_ctrl.estimation.dataset.SwivelDataset`:
fit a fresh model on every frame of the other participants (never one of P's,
checked), then for each protocol adapt it to P and score |wrap(phi - estimate)|
on P's scored frames:

- ``zero-shot``: adapt with P's constants only; scored on trials 2-5 (the frames
  ``trial1`` scores, so the two compare directly);
- ``trial1``: adapt on trial 1 of every task of P; scored on trials 2-5;
- ``first-fifth``: adapt on the first fifth of every recording; scored on the rest
  (the paper's protocol).

Summaries give, per protocol, the mean and the spread (sd) over participants of
each participant's mean error, overall and per task.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from exo_ctrl.estimation.dataset import PROTOCOLS, SwivelDataset
from exo_ctrl.estimation.estimator import wrap_angle
from exo_ctrl.estimation.interface import SwivelModel
from exo_ctrl.exceptions import InvalidInputError, LeakError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Fold:
    """One leave-one-out split.

    Attributes:
        participant: The one left out.  train: Every other participant's frames.
        test: The participant's frames.
    """

    participant: str
    train: SwivelDataset
    test: SwivelDataset


def leave_one_out(data: SwivelDataset) -> Iterator[Fold]:
    """The folds, one per participant, in order.

    Raises:
        InvalidInputError: Fewer than two participants.
        LeakError: A fold's training set holds a frame of its own participant (a bug).
    """
    people = data.participants
    if len(people) < 2:
        raise InvalidInputError(f"leave-one-out needs >= 2 participants, got {people}",
                                name="participants")
    for p in people:
        train = data.without(p)
        test = data.of([p])
        if np.any(train.participant == p) or p in train.persons:
            raise LeakError(f"fold {p}: its frames are in the fitting set", name="train")
        if test.n + train.n != data.n:
            raise LeakError(f"fold {p}: {test.n} + {train.n} frames != {data.n}", name="train")
        yield Fold(p, train, test)


@dataclass(frozen=True, eq=False)
class FoldScore:
    """Errors of one model on one left-out participant in one protocol.

    Attributes:
        participant, protocol: Labels.  task: Task letter of each scored frame, (M,).
        error: |wrap(phi - estimate)| [rad], (M,).
    """

    participant: str
    protocol: str
    task: npt.NDArray[np.str_]
    error: FloatArray

    def mae_deg(self, task: str | None = None) -> float:
        """Mean error [deg] over the scored frames (of one task); NaN when none."""
        e = self.error if task is None else self.error[self.task == task]
        return math.degrees(float(e.mean())) if e.size else math.nan


def score_fold(model: SwivelModel, fold: Fold, protocols: Sequence[str] = PROTOCOLS
               ) -> list[FoldScore]:
    """Adapt a model fitted on ``fold.train`` to the left-out person and score each protocol."""
    out = []
    test = fold.test
    person = test.persons[fold.participant]
    for proto in protocols:
        calib = test.calibration_mask(proto)
        scored = ~calib
        adapted = model.adapt(person, None if proto == "zero-shot" else test.subset(calib))
        sub = test.subset(scored)
        est = adapted.predict(sub.inputs())
        if est.shape != (sub.n,) or not np.all(np.isfinite(est)):
            raise InvalidInputError(f"{model.kind}: predict returned {est.shape} values "
                                    f"(finite: {bool(np.all(np.isfinite(est)))}) for {sub.n} "
                                    "frames", name="estimate")
        out.append(FoldScore(fold.participant, proto, sub.task,
                             np.abs(wrap_angle(sub.phi - est))))
    return out


def run_loo(data: SwivelDataset, make: Callable[[], SwivelModel],
            protocols: Sequence[str] = PROTOCOLS, progress: Any = None) -> list[FoldScore]:
    """Leave-one-out of one contender: a fresh ``make()`` fitted per fold.

    Args:
        data: All participants.  make: Factory of the unfitted model.
        protocols: Subset of :data:`~exo_ctrl.estimation.dataset.PROTOCOLS`.
        progress: Optional tqdm bar, advanced once per fold.
    """
    for p in protocols:
        if p not in PROTOCOLS:
            raise InvalidInputError(f"protocol must be one of {PROTOCOLS}, got {p!r}",
                                    name="protocol", value=p)
    scores = []
    for fold in leave_one_out(data):
        model = make().fit(fold.train)
        scores += score_fold(model, fold, protocols)
        if progress is not None:
            progress.update(1)
    return scores


def summarise(scores: Sequence[FoldScore], tasks: Sequence[str]) -> dict[str, Any]:
    """Per protocol: mean and sd over participants of the overall and per-task MAE [deg].

    Returns:
        {protocol: {"overall_mae_deg", "overall_sd_deg", "per_task": {task: {"mae_deg",
        "sd_deg"}}, "per_participant": {id: {"overall_mae_deg", "per_task": {task: deg}}}}}
    """
    out: dict[str, Any] = {}
    for proto in dict.fromkeys(s.protocol for s in scores):
        rows = [s for s in scores if s.protocol == proto]
        per_p = {s.participant: {"overall_mae_deg": s.mae_deg(),
                                 "frames": int(s.error.size),
                                 "per_task": {t: s.mae_deg(t) for t in tasks}} for s in rows}
        overall = np.array([v["overall_mae_deg"] for v in per_p.values()])
        per_task = {}
        for t in tasks:
            v = np.array([r["per_task"][t] for r in per_p.values()])
            v = v[np.isfinite(v)]
            per_task[t] = {"mae_deg": float(v.mean()) if v.size else math.nan,
                           "sd_deg": float(v.std()) if v.size else math.nan}
        out[proto] = {"overall_mae_deg": float(overall.mean()),
                      "overall_sd_deg": float(overall.std()),
                      "per_task": per_task, "per_participant": per_p}
    return out
