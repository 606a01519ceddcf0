"""Loader for the UTIAS Multi-Robot Cooperative Localization and Mapping (MRCLAM) data set.

One data set folder (e.g. ``../shared/data/mrclam/MRCLAM_Dataset1``) holds

``Barcodes.dat``
    ``subject barcode``; subjects 1-5 are robots, 6-20 landmarks.
``Landmark_Groundtruth.dat``
    ``subject x y x_std y_std`` in the motion-capture frame.
``RobotN_Odometry.dat``
    ``time v w``: forward and angular velocity commands, each valid until the next timestamp.
``RobotN_Measurement.dat``
    ``time barcode range bearing``.  The second column is a *barcode*, mapped to a subject through
    ``Barcodes.dat``.

All files are whitespace separated with ``#`` comments.  Any problem with them raises
:class:`~slampilot.errors.DataError` with a one-line message that names the file (and the line,
for a malformed line).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from .log import (RobotLog, check_coordinates, check_first_time, check_folder, check_odometry,
                  check_sightings, time_order)
from .tables import integer_column, read_table

#: Subjects 1-5 are the robots, 6-20 the landmarks (landmark index = subject - 6).
ROBOT_SUBJECTS = range(1, 6)
FIRST_LANDMARK_SUBJECT = 6
N_LANDMARKS = 15


def load_barcodes(folder: str | Path) -> dict[int, int]:
    """Map barcode -> subject from ``Barcodes.dat``."""
    path = Path(folder) / "Barcodes.dat"
    data, lines = read_table(path, 2, return_lines=True)
    if len(data) == 0:
        raise DataError(f"{path}: no data lines")
    subj = integer_column(data, lines, 0, path)
    code = integer_column(data, lines, 1, path)
    if len(set(code.tolist())) != len(code):
        raise DataError(f"{path}: a barcode appears more than once")
    # Two barcodes of one subject would merge two landmarks' sightings into one, silently.
    first_line: dict[int, int] = {}
    for row, s in enumerate(subj.tolist()):
        check_first_time(first_line, s, int(lines[row]), path, "subject")
    return dict(zip(code.tolist(), subj.tolist()))


def load_ground_truth(folder: str | Path):
    """Landmark ground truth from ``Landmark_Groundtruth.dat``.

    Returns
    -------
    xy, std : (15, 2) float64
        Indexed by landmark index (subject - 6); NaN rows for landmarks the file lacks.
    """
    path = Path(folder) / "Landmark_Groundtruth.dat"
    data, lines = read_table(path, 5, return_lines=True)
    if len(data) == 0:
        raise DataError(f"{path}: no data lines")
    subj = integer_column(data, lines, 0, path)
    xy = np.full((N_LANDMARKS, 2), np.nan)
    std = np.full((N_LANDMARKS, 2), np.nan)
    first_line: dict[int, int] = {}
    for row, s in enumerate(subj.tolist()):
        j = s - FIRST_LANDMARK_SUBJECT
        if not 0 <= j < N_LANDMARKS:
            raise DataError(f"{path}: line {lines[row]}: subject {s} is not a landmark "
                            f"(expected {FIRST_LANDMARK_SUBJECT}..."
                            f"{FIRST_LANDMARK_SUBJECT + N_LANDMARKS - 1})")
        check_first_time(first_line, s, int(lines[row]), path, "subject")
        check_coordinates(data[row, 1:5], int(lines[row]), path)
        xy[j] = data[row, 1:3]
        std[j] = data[row, 3:5]
    return xy, std


def input_files(folder: str | Path, robot: int) -> dict[str, Path]:
    """The files a replay of robot ``robot`` reads (description -> path), whether or not they
    exist: what no output of the replay may overwrite."""
    folder = Path(folder)
    return {"the barcode file": folder / "Barcodes.dat",
            "the ground truth": folder / "Landmark_Groundtruth.dat",
            "the odometry log": folder / f"Robot{robot}_Odometry.dat",
            "the measurement log": folder / f"Robot{robot}_Measurement.dat"}


def load_robot(folder: str | Path, robot: int) -> RobotLog:
    """Load everything one robot's replay needs.

    Parameters
    ----------
    folder : path-like
        Data set folder, e.g. ``../shared/data/mrclam/MRCLAM_Dataset1``.
    robot : int
        1..5.

    Raises
    ------
    DataError
        Missing or empty folder, unknown robot, missing file, malformed line, no odometry, or
        timestamps going backwards.
    """
    folder = check_folder(folder)
    if robot not in ROBOT_SUBJECTS:
        raise DataError(f"unknown robot {robot}: expected 1..5")
    odo_path = folder / f"Robot{robot}_Odometry.dat"
    meas_path = folder / f"Robot{robot}_Measurement.dat"
    for p in (odo_path, meas_path):
        if not p.exists():
            raise DataError(f"unknown robot {robot}: {p} not found")

    barcodes = load_barcodes(folder)
    xy_true, std_true = load_ground_truth(folder)

    odo, odo_lines = read_table(odo_path, 3, return_lines=True)
    check_odometry(odo, odo_lines, odo_path)

    meas, meas_lines = read_table(meas_path, 4, return_lines=True)
    codes = integer_column(meas, meas_lines, 1, meas_path)
    known = np.array(sorted(barcodes), dtype=np.int64)
    at = np.clip(np.searchsorted(known, codes), 0, max(len(known) - 1, 0))
    subj = np.where(known[at] == codes,
                    np.array([barcodes[int(c)] for c in known], dtype=np.int64)[at], -1)
    is_robot = (subj >= ROBOT_SUBJECTS.start) & (subj < ROBOT_SUBJECTS.stop)
    lm = subj - FIRST_LANDMARK_SUBJECT
    is_lm = (lm >= 0) & (lm < N_LANDMARKS)
    check_sightings(meas, meas_lines, meas_path, is_lm)
    m = meas[is_lm]
    order = time_order(m[:, 0])
    m = m[order]
    return RobotLog(robot=robot, odometry=odo, meas_time=m[:, 0].copy(),
                    meas_landmark=lm[is_lm][order].astype(np.int64),
                    meas_range=m[:, 2].copy(), meas_bearing=m[:, 3].copy(),
                    landmark_subjects=np.arange(FIRST_LANDMARK_SUBJECT,
                                                FIRST_LANDMARK_SUBJECT + N_LANDMARKS),
                    landmarks_true=xy_true, landmarks_true_std=std_true,
                    skipped_robot=int(is_robot.sum()),
                    skipped_unknown=int((~is_robot & ~is_lm).sum()))
