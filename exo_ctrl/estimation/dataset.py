"""Recordings -> per-frame features and the measured swivel, for fitting and scoring estimators.

A :class:`SwivelDataset` holds, for every frame of every loaded trial of one arm of
some participants, what a controller can know at run time (the shoulder and wrist
centres and the hand frame in the arm's world frame, the wrist joints 5-7 of the
subject-scaled arm, the chest marker) and the person's constants (U, L from the
markers, height and weight from ``participants.csv``), beside the measured swivel
(the target) and labels used only to split and report (participant, task, trial,
frame index). Models never see the labels: :meth:`SwivelDataset.inputs` is what
an estimator gets.

Frame. The arm's world frame is the participant's body frame of
:func:`~exo_ctrl.mocap.human_arm.to_arm_frame` (sternum and both acromion clusters,
origin at the model's shoulder centre, x forward, y left, z up), levelled per frame
(:meth:`~exo_ctrl.mocap.human_arm.ArmFrameTrajectory.levelling`: turned about the
shoulder so that gravity is (0, 0, -1), which changes no swivel quantity), so every
estimator works with a constant ``down``. Frames whose elbow is within 15 deg of
straight (no elbow plane from the markers, ``ArmFrameTrajectory.straight``) are
dropped like gaps, as in ``scripts/evaluate_swivel.py``.
Loading one participant's arm (human IK of every frame) takes seconds; the arrays
are cached as ``.npz`` under ``/tmp`` (never in the repository), keyed by the
recordings' sizes and times and the source of the code that derives them.
"""

from __future__ import annotations

import csv
import hashlib
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import numpy.typing as npt

from exo_ctrl.exceptions import DataFormatError, InvalidInputError

FloatArray = npt.NDArray[np.float64]

#: Where derived arrays are cached (override with EXO_CTRL_CACHE).
DEFAULT_CACHE_DIR = Path(os.environ.get("EXO_CTRL_CACHE", "/tmp/exo_ctrl_cache"))
#: Bumped when the arrays' meaning changes.
DATASET_VERSION = 2
#: Fraction of each recording that is the "first fifth" calibration (the paper's Eq. 39).
FIRST_FIFTH = 0.2
_CODE_FILES = ("estimation/dataset.py", "mocap/anatomy.py", "mocap/human_arm.py",
               "mocap/body_frame.py", "mocap/elbow.py",
               "mocap/ue_adl.py", "mocap/gaps.py", "mocap/rigid.py", "mocap/score.py",
               "mocap/readers.py", "swivel.py", "ik/_batch.py", "ik/closed_form.py", "arm.py")


@dataclass(frozen=True)
class Person:
    """What an exoskeleton knows about its wearer before any motion.

    Attributes:
        participant: Id (a label, never a model input).
        upper_arm_length: U [m] (the exoskeleton's adjusted link).
        forearm_length: L [m].
        height: Body height [m].  weight: Body mass [kg] (NaN: unknown; no contender
            needs them).
    """

    participant: str
    upper_arm_length: float
    forearm_length: float
    height: float
    weight: float

    def __post_init__(self) -> None:
        for name in ("upper_arm_length", "forearm_length", "height", "weight"):
            v = getattr(self, name)
            if name in ("height", "weight") and isinstance(v, float) and np.isnan(v):
                continue
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise InvalidInputError(f"Person.{name} must be a positive finite number, got "
                                        f"{v!r}", name=name, value=v)


@dataclass(frozen=True, eq=False)
class SwivelInputs:
    """Per-frame inputs of an estimator: only what the robot knows at run time.

    Attributes:
        p_shoulder, p_wrist, p_chest: Centres and chest marker [m], world, (N, 3).
        R_hand: Hand frame axes (columns) in the world frame, (N, 3, 3).
        theta_wrist: Wrist joints 5-7 of the subject-scaled arm [rad], (N, 3).
        R_chest: The chest frame of Eq. 38 (the body frame, upright) in the world frame,
            (N, 3, 3) (only the paper's phi_ref uses it).
        upper_arm_length, forearm_length, height, weight: The person's constants, (N,).
        sequence: Integer id of the continuous recording a frame belongs to, (N,) (frames of
            one sequence are consecutive and in time order; estimators that use the pose
            history look back only within a sequence).
    """

    p_shoulder: FloatArray
    p_wrist: FloatArray
    p_chest: FloatArray
    R_hand: FloatArray
    theta_wrist: FloatArray
    R_chest: FloatArray
    upper_arm_length: FloatArray
    forearm_length: FloatArray
    height: FloatArray
    weight: FloatArray
    sequence: npt.NDArray[np.int64]

    @property
    def n(self) -> int:
        """Number of frames."""
        return int(self.p_wrist.shape[0])


@dataclass(frozen=True, eq=False)
class SwivelDataset:
    """Frames of one arm of some participants: inputs, measured swivel and labels.

    Only ``usable`` frames are kept (markers complete, human IK solved, swivel well
    conditioned); ``dropped`` counts the others per participant.

    Attributes:
        side: "right" or "left".
        participant, task: Labels, (N,) str ("ADL001", "F"/"A"/"D"/"C").
        trial, frame, trial_frames: Trial number, frame index in its recording and that
            recording's length (with dropped frames counted), (N,) int.
        sequence: Integer id of the recording, (N,) int.
        phi: Measured swivel [rad] in (-pi, pi], (N,) (Eq. 6 from the measured elbow).
        p_shoulder, p_elbow, p_wrist, p_chest: [m], world, (N, 3) (the elbow only for
            scoring and criteria fitted on data; not an input).
        R_hand: (N, 3, 3).  theta_wrist: [rad], (N, 3).  R_chest: (N, 3, 3).
        persons: Participant id -> :class:`Person`.
        dropped: Participant id -> frames not kept.
    """

    side: str
    participant: npt.NDArray[np.str_]
    task: npt.NDArray[np.str_]
    trial: npt.NDArray[np.int64]
    frame: npt.NDArray[np.int64]
    trial_frames: npt.NDArray[np.int64]
    sequence: npt.NDArray[np.int64]
    phi: FloatArray
    p_shoulder: FloatArray
    p_elbow: FloatArray
    p_wrist: FloatArray
    p_chest: FloatArray
    R_hand: FloatArray
    theta_wrist: FloatArray
    R_chest: FloatArray
    persons: dict[str, Person]
    dropped: dict[str, int]

    @property
    def n(self) -> int:
        """Number of frames."""
        return int(self.phi.shape[0])

    @property
    def participants(self) -> list[str]:
        """Participant ids in order of first appearance."""
        _, idx = np.unique(self.participant, return_index=True)
        return [str(self.participant[i]) for i in sorted(idx)]

    def subset(self, mask: npt.ArrayLike) -> SwivelDataset:
        """The frames where ``mask`` (bool (N,) or integer indices) holds, in order."""
        m = np.asarray(mask)
        if m.dtype == bool and m.shape != (self.n,):
            raise InvalidInputError(f"mask must have shape ({self.n},), got {m.shape}",
                                    name="mask")
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v[m] if isinstance(v, np.ndarray) else v
        keep = set(np.unique(kw["participant"]).tolist())
        kw["persons"] = {k: p for k, p in self.persons.items() if k in keep}
        kw["dropped"] = {k: d for k, d in self.dropped.items() if k in keep}
        return SwivelDataset(**kw)

    def of(self, participants: Iterable[str]) -> SwivelDataset:
        """The frames of these participants."""
        return self.subset(np.isin(self.participant, list(participants)))

    def without(self, participant: str) -> SwivelDataset:
        """Every frame except this participant's (the leave-one-out fitting set)."""
        return self.subset(self.participant != participant)

    def inputs(self) -> SwivelInputs:
        """What an estimator may use (no labels, no elbow, no swivel)."""
        pers = [self.persons[str(p)] for p in self.participant]

        def col(name: str) -> FloatArray:
            return np.array([getattr(p, name) for p in pers], dtype=np.float64)

        return SwivelInputs(self.p_shoulder, self.p_wrist, self.p_chest, self.R_hand,
                            self.theta_wrist, self.R_chest, col("upper_arm_length"),
                            col("forearm_length"), col("height"), col("weight"), self.sequence)

    @staticmethod
    def concatenate(parts: Sequence[SwivelDataset]) -> SwivelDataset:
        """Join datasets of the same side (sequence ids renumbered to stay distinct)."""
        if not parts:
            raise InvalidInputError("nothing to concatenate", name="parts")
        sides = {p.side for p in parts}
        if len(sides) != 1:
            raise InvalidInputError(f"datasets of different sides {sorted(sides)}", name="parts")
        kw: dict[str, object] = {"side": parts[0].side}
        offset = 0
        seqs = []
        for p in parts:
            seqs.append(p.sequence + offset)
            offset += int(p.sequence.max()) + 1 if p.n else 0
        for f in fields(SwivelDataset):
            if f.name in ("side", "persons", "dropped", "sequence"):
                continue
            kw[f.name] = np.concatenate([getattr(p, f.name) for p in parts])
        kw["sequence"] = np.concatenate(seqs)
        kw["persons"] = {k: v for p in parts for k, v in p.persons.items()}
        kw["dropped"] = {k: v for p in parts for k, v in p.dropped.items()}
        return SwivelDataset(**kw)  # type: ignore[arg-type]

    # --- calibration / scoring splits --------------------------------------------

    def calibration_mask(self, protocol: str) -> npt.NDArray[np.bool_]:
        """Frames a protocol lets an estimator adapt on (the rest are scored).

        ``first-fifth``: the first fifth of every recording; ``trial1`` and ``zero-shot``:
        trial 1 of every task (``zero-shot`` scores the same frames as ``trial1`` but gives
        the estimator nothing).

        Raises:
            InvalidInputError: Unknown protocol.
        """
        if protocol == "first-fifth":
            return self.frame < np.round(FIRST_FIFTH * self.trial_frames)
        if protocol in ("trial1", "zero-shot"):
            return self.trial == 1
        raise InvalidInputError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}",
                                name="protocol", value=protocol)


#: The benchmark's protocols.
PROTOCOLS = ("zero-shot", "trial1", "first-fifth")


def read_participants_csv(path: str | Path) -> dict[str, tuple[float, float]]:
    """Participant id -> (height [m], weight [kg]) from a UE-ADL ``participants.csv``.

    Raises:
        DataFormatError: Missing file, columns or non-numeric values.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as err:
        raise DataFormatError(f"cannot read participant sheet {p}: {err}", file=str(p)) from err
    rows = list(csv.DictReader(text.splitlines()))
    need = ("participant", "height_m", "weight_kg")
    if not rows or any(k not in rows[0] for k in need):
        raise DataFormatError(f"{p}: expected columns {list(need)}", file=str(p))
    out = {}
    for r in rows:
        try:
            out[r["participant"]] = (float(r["height_m"]), float(r["weight_kg"]))
        except ValueError as err:
            raise DataFormatError(f"{p}: bad height or weight for {r['participant']}: {err}",
                                  file=str(p)) from err
    return out


def _code_digest() -> str:
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(str(DATASET_VERSION).encode())
    for rel in _CODE_FILES:
        f = root / rel
        if f.exists():
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _files_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(folder.glob("*.csv")):
        st = f.stat()
        h.update(f"{f.name}:{st.st_size}:{int(st.st_mtime)}".encode())
    return h.hexdigest()[:16]


_ARRAYS = ("task", "trial", "frame", "trial_frames", "sequence", "phi", "p_shoulder",
           "p_elbow", "p_wrist", "p_chest", "R_hand", "theta_wrist", "R_chest")


def _load_one(data_dir: Path, participant: str, side: str, person_info: tuple[float, float]
              ) -> SwivelDataset:
    from exo_ctrl.arm import load_arm
    from exo_ctrl.estimation.reference import R_WORLD_CHEST_UPRIGHT
    from exo_ctrl.mocap.human_arm import human_joint_angles, to_arm_frame
    from exo_ctrl.mocap.ue_adl import load_participant_arm

    pa = load_participant_arm(data_dir, participant, side)
    U, L = pa.lengths.upper_arm_length, pa.lengths.forearm_length
    arm = load_arm(side=side, upper_arm_length=U, forearm_length=L)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in _ARRAYS}
    dropped = 0
    for k, lt in enumerate(pa.trials):
        fr = to_arm_frame(lt.arm, arm)
        h = human_joint_angles(arm, fr, respect_limits=False)
        T = fr.valid.shape[0]
        G = fr.levelling()
        S0 = np.asarray(arm.p_world_shoulder)

        def level(p: FloatArray, G: FloatArray = G, S0: FloatArray = S0) -> FloatArray:
            return np.einsum("nij,nj->ni", G, p - S0) + S0

        R_body = (np.repeat(np.eye(3)[None], T, 0) if fr.R_world_body is None
                  else fr.R_world_body)
        R_chest = np.einsum("nij,njk,kl->nil", G, R_body, R_WORLD_CHEST_UPRIGHT)
        use = (fr.valid & h.solved & ~fr.ill_conditioned
               & np.all(np.isfinite(R_chest), axis=(1, 2)))
        if fr.straight is not None:
            use &= ~fr.straight
        dropped += int(T - use.sum())
        idx = np.flatnonzero(use)
        cols["task"].append(np.full(idx.size, lt.trial.task))
        cols["trial"].append(np.full(idx.size, lt.trial.number, dtype=np.int64))
        cols["frame"].append(idx.astype(np.int64))
        cols["trial_frames"].append(np.full(idx.size, T, dtype=np.int64))
        cols["sequence"].append(np.full(idx.size, k, dtype=np.int64))
        cols["phi"].append(fr.swivel[idx])
        cols["p_shoulder"].append(level(fr.p_world_shoulder)[idx])
        cols["p_elbow"].append(level(fr.p_world_elbow)[idx])
        cols["p_wrist"].append(level(fr.p_world_wrist)[idx])
        cols["p_chest"].append(level(fr.p_world_chest)[idx])
        cols["R_hand"].append(np.einsum("nij,njk->nik", G, fr.R_world_hand)[idx])
        cols["theta_wrist"].append(h.q[idx, 4:7])
        cols["R_chest"].append(R_chest[idx])
    arr = {k: np.concatenate(v) for k, v in cols.items()}
    n = arr["phi"].shape[0]
    person = Person(participant, float(U), float(L), *person_info)
    return SwivelDataset(side=side, participant=np.full(n, participant), persons={
        participant: person}, dropped={participant: dropped}, **arr)


def _save_cache(path: Path, ds: SwivelDataset) -> None:
    p = ds.persons[ds.participants[0]]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **{k: getattr(ds, k) for k in _ARRAYS},
             person=np.array([p.upper_arm_length, p.forearm_length, p.height, p.weight]),
             dropped=np.array(ds.dropped[p.participant]))
    os.replace(tmp, path)


def _read_cache(path: Path, participant: str, side: str) -> SwivelDataset | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            arr = {k: z[k] for k in _ARRAYS}
            U, L, H, M = (float(x) for x in z["person"])
            dropped = int(z["dropped"])
    except (OSError, KeyError, ValueError):
        return None
    n = arr["phi"].shape[0]
    return SwivelDataset(side=side, participant=np.full(n, participant),
                         persons={participant: Person(participant, U, L, H, M)},
                         dropped={participant: dropped}, **arr)


def load_swivel_dataset(data_dir: str | Path, participants: Sequence[str], side: str = "right",
                        *, cache_dir: str | Path | None = DEFAULT_CACHE_DIR,
                        progress: bool = False) -> SwivelDataset:
    """Load participants of a UE-ADL-like folder into one :class:`SwivelDataset`.

    Args:
        data_dir: Folder laid out like ``shared/data/ue_adl``; its ``participants.csv`` gives
            height and weight (unknown, NaN, for a participant without a row or sheet).
        participants: Ids, e.g. ["ADL001", "ADL002"].
        side: "right" or "left".
        cache_dir: Folder for cached arrays (None: no cache).
        progress: tqdm progress bar over participants.

    Raises:
        DataFormatError: Missing participant folder, malformed sheet or recordings.
        InvalidInputError: No participant given.
    """
    if not participants:
        raise InvalidInputError("no participant given", name="participants")
    data_dir = Path(data_dir)
    sheet_path = data_dir / "participants.csv"
    sheet = read_participants_csv(sheet_path) if sheet_path.exists() else {}
    code = _code_digest()
    parts = []
    it: Iterable[str] = participants
    if progress:
        from tqdm import tqdm

        it = tqdm(participants, desc="load participants", unit="person")
    for pid in it:
        info = sheet.get(pid, (math.nan, math.nan))  # height, weight unknown without a row
        folder = data_dir / pid
        if not folder.is_dir():
            raise DataFormatError(f"participant folder not found: {folder}", file=str(folder))
        ds = None
        cache = None
        if cache_dir is not None:
            key = f"{pid}_{side}_{code}_{_files_digest(folder)}"
            cache = Path(cache_dir) / "swivel_dataset" / f"{key}.npz"
            if cache.exists():
                ds = _read_cache(cache, pid, side)
        if ds is None:
            ds = _load_one(data_dir, pid, side, info)
            if cache is not None:
                _save_cache(cache, ds)
        else:
            h, w = info
            p = ds.persons[pid]
            ds = SwivelDataset(**{**{f.name: getattr(ds, f.name) for f in fields(ds)},
                                  "persons": {pid: Person(pid, p.upper_arm_length,
                                                          p.forearm_length, h, w)}})
        parts.append(ds)
    return SwivelDataset.concatenate(parts)
