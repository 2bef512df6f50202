"""The UE-ADL database layout: participants, tasks, trials, and one call to load an arm.

A participant folder ``<DIR>/<ID>/`` holds ``<ID>_static.csv`` and one Vicon CSV
per trial named ``<ID><task><side><trial>.csv``: task F forward reach, A reach
across, D drinking, C comb hair; side R or L; trial 1-5. Nothing here depends on
the participant: any folder laid out like this loads.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from exo_ctrl.exceptions import DataFormatError, InvalidInputError
from exo_ctrl.mocap.anatomy import (
    ArmTrajectory,
    SegmentLengths,
    ShoulderCentre,
    StaticCalibration,
    fit_shoulder_centre,
    reconstruct_arm,
    segment_lengths,
    side_prefix,
    static_calibration,
)
from exo_ctrl.mocap.elbow import (
    ElbowAxis,
    HingeCone,
    elbow_flexion,
    fit_flexion_axis,
    fit_hinge_cone,
)
from exo_ctrl.mocap.gaps import DEFAULT_MAX_GAP_FRAMES, GapReport, fill_gaps
from exo_ctrl.mocap.markers import MarkerSet
from exo_ctrl.mocap.readers import read_vicon_csv

#: Task letter -> name, in the order of the evaluation table.
TASKS: dict[str, str] = {"F": "forward reach", "A": "reach across", "D": "drinking",
                         "C": "comb hair"}


@dataclass(frozen=True)
class Trial:
    """One motion recording of the database.

    Attributes:
        path: The CSV file.  participant: e.g. "ADL001".  task: "F", "A", "D" or "C".
        side: "right" or "left".  number: Trial number (1-5).
    """

    path: Path
    participant: str
    task: str
    side: str
    number: int

    @property
    def label(self) -> str:
        """The file stem, e.g. "ADL001FR1"."""
        return self.path.stem


def list_trials(data_dir: str | Path, participant: str, side: str | None = None,
                tasks: Sequence[str] | None = None) -> list[Trial]:
    """The motion trials of a participant, sorted by task (F, A, D, C) then number.

    Args:
        data_dir: Folder laid out like ``shared/data/ue_adl``.
        participant: Participant id (folder name), e.g. "ADL001".
        side: Keep only "right" or "left" trials; None keeps both.
        tasks: Keep only these task letters; None keeps all.

    Raises:
        DataFormatError: The participant folder does not exist or has no trial.
    """
    folder = Path(data_dir) / participant
    if not folder.is_dir():
        raise DataFormatError(f"participant folder not found: {folder}", file=str(folder))
    pattern = re.compile(rf"^{re.escape(participant)}([{''.join(TASKS)}])([RL])(\d+)\.csv$")
    out = []
    for f in folder.iterdir():
        m = pattern.match(f.name)
        if not m:
            continue
        s = "right" if m.group(2) == "R" else "left"
        if side is not None and s != side:
            continue
        if tasks is not None and m.group(1) not in tasks:
            continue
        out.append(Trial(f, participant, m.group(1), s, int(m.group(3))))
    if not out:
        raise DataFormatError(f"no trial files {participant}<task><side><n>.csv in {folder}"
                              + (f" for side {side}" if side else ""), file=str(folder))
    order = list(TASKS)
    return sorted(out, key=lambda t: (order.index(t.task), t.number))


def static_path(data_dir: str | Path, participant: str) -> Path:
    """Path of the participant's static trial, ``<DIR>/<ID>/<ID>_static.csv``."""
    return Path(data_dir) / participant / f"{participant}_static.csv"


@dataclass(frozen=True, eq=False)
class LoadedTrial:
    """A trial read, gap-filled and reconstructed.

    Attributes:
        trial: The file.  markers: The gap-filled markers.  gaps: What gap filling did.
        arm: Joint centres and hand frame.
    """

    trial: Trial
    markers: MarkerSet
    gaps: GapReport
    arm: ArmTrajectory


@dataclass(frozen=True, eq=False)
class ParticipantArm:
    """One arm of one participant: calibration, shoulder centre, lengths and trials.

    Attributes:
        participant: Id.  side: "right" or "left".
        calibration: From the static trial.  shoulder: The glenohumeral centre.
        lengths: U and L with their spread.  trials: The loaded motion trials.
        elbow: The functional flexion axis fitted over the trials (None when the fit is not
            possible; ``elbow_note`` says why; the epicondyle line is used then); every
            trial's ``arm.elbow_axis`` carries it.
        cone: The elbow as a hinge with a carrying angle (:func:`fit_hinge_cone`), for a
            subject-specific arm (``load_arm(carrying_angle=...)`` with
            :func:`with_elbow_axis`); None when the fit is not possible.
    """

    participant: str
    side: str
    calibration: StaticCalibration
    shoulder: ShoulderCentre
    lengths: SegmentLengths
    trials: tuple[LoadedTrial, ...]
    elbow: ElbowAxis | None = None
    elbow_note: str = ""
    cone: HingeCone | None = None

    def static_elbow_flexion(self) -> float:
        """Anatomical elbow flexion in the static trial [rad] (landmarks, shoulder centre, and
        the flexion axis; :func:`~exo_ctrl.mocap.elbow.elbow_flexion`)."""
        c = self.calibration
        S = 0.5 * (self.shoulder.c_sho + self.shoulder.c_uar)
        lm = c.landmarks
        k = np.asarray(self.elbow.axis) if self.elbow is not None else lm["LEP"] - lm["MEP"]
        if self.side == "left":
            k = -k
        return float(elbow_flexion(S[None], c.p_static_elbow[None], c.p_static_wrist[None],
                                   k[None])[0])


def load_participant_arm(data_dir: str | Path, participant: str, side: str = "right",
                         tasks: Sequence[str] | None = None, trials: Sequence[int] | None = None,
                         max_gap_frames: int = DEFAULT_MAX_GAP_FRAMES,
                         progress: bool = False) -> ParticipantArm:
    """Read and reconstruct every trial of one arm of one participant.

    The shoulder centre (SCoRE) and the segment lengths use all loaded trials.

    Args:
        data_dir: Folder laid out like ``shared/data/ue_adl``.
        participant: Participant id.
        side: "right" or "left".
        tasks: Task letters to load (None: all four).
        trials: Trial numbers to load (None: all).
        max_gap_frames: Longest marker gap filled [frames] (see :func:`fill_gaps`).
        progress: Show a tqdm progress bar over the files.

    Raises:
        DataFormatError: Missing folder, static file or trials, or a malformed file.
        MarkerMissing: A needed marker is absent (names the marker and the file).
    """
    side_prefix(side)
    static = read_vicon_csv(static_path(data_dir, participant))
    calib = static_calibration(static, side)
    files = [t for t in list_trials(data_dir, participant, side, tasks)
             if trials is None or t.number in trials]
    if not files:
        raise DataFormatError(f"no {side} trials {list(trials or [])} for {participant}",
                              file=str(data_dir))
    it = files
    if progress:
        from tqdm import tqdm

        it = tqdm(files, desc=f"{participant} {side} files", unit="file")
    loaded = []
    for t in it:
        raw = read_vicon_csv(t.path)
        filled, report = fill_gaps(raw, max_gap_frames)
        loaded.append((t, filled, report))
    shoulder = fit_shoulder_centre(calib, [m for _t, m, _r in loaded])
    out = tuple(LoadedTrial(t, m, r, reconstruct_arm(m, calib, shoulder)) for t, m, r in loaded)
    lengths = segment_lengths([lt.arm for lt in out])
    elbow, note = fit_participant_elbow(calib, [lt.arm for lt in out])
    if elbow is not None:
        out = tuple(replace(lt, arm=with_elbow_axis(lt.arm, elbow.axis)) for lt in out)
    cone = None
    arms = [lt.arm for lt in out if lt.arm.R_lab_upper_arm is not None]
    if arms:
        lm = calib.landmarks
        try:
            cone = fit_hinge_cone(np.concatenate([a.R_lab_upper_arm for a in arms]),
                                  np.concatenate([a.p_elbow for a in arms]),
                                  np.concatenate([a.p_wrist for a in arms]),
                                  lm["LEP"] - lm["MEP"])
        except InvalidInputError:
            cone = None
    return ParticipantArm(participant, side, calib, shoulder, lengths, out, elbow, note, cone)


def with_elbow_axis(arm: ArmTrajectory, axis: Sequence[float]) -> ArmTrajectory:
    """The trajectory with ``elbow_axis`` = ``axis`` (upper-arm cluster's static coordinates,
    pointing laterally) carried into every frame by the upper-arm cluster.

    Raises:
        InvalidInputError: The trajectory has no upper-arm cluster rotations.
    """
    if arm.R_lab_upper_arm is None:
        raise InvalidInputError("the trajectory has no upper-arm cluster rotations to carry "
                                "an elbow axis", name="arm")
    return replace(arm, elbow_axis=np.einsum("nij,j->ni", arm.R_lab_upper_arm,
                                             np.asarray(axis, dtype=np.float64)))


def fit_participant_elbow(calib: StaticCalibration, arms: Sequence[ArmTrajectory],
                          ) -> tuple[ElbowAxis | None, str]:
    """The functional flexion axis of one arm over its trials (:func:`fit_flexion_axis`).

    Returns:
        (axis, "") or (None, why not).
    """
    arms = [a for a in arms if a.R_lab_upper_arm is not None]
    if not arms:
        return None, "no cluster rotations"
    lm = calib.landmarks
    cat = np.concatenate
    try:
        ax = fit_flexion_axis(cat([a.R_lab_upper_arm for a in arms]),
                              cat([a.p_shoulder for a in arms]), cat([a.p_elbow for a in arms]),
                              cat([a.p_wrist for a in arms]), lm["LEP"] - lm["MEP"])
    except InvalidInputError as err:
        return None, f"flexion axis fit failed: {err}"
    return ax, ""
