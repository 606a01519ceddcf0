"""A robot of one's own: its log in plain text, for ``replay log`` and ``fit-noise log``.

One folder holds one or more robots' logs:

``robotN_odometry.txt``
    ``time v w``: the forward (m/s) and turn (rad/s) rates commanded or measured by the wheel
    encoders, each valid from its time (s) until the next line's.
``robotN_measurements.txt``
    ``time id range bearing``: one sighting of landmark ``id`` (an integer of the user's
    choosing) at ``range`` (m) and ``bearing`` (rad, counter-clockwise from the robot's
    heading), taken at ``time`` (s, the odometry's clock; a constant delay of the sensor's stamps
    is ``fit-noise``'s ``--latency``).  Any order; sorted by time on loading.
``landmarks.txt`` (optional)
    ``id x y``: the landmarks' true positions (m) in any fixed frame.  ``replay`` aligns its
    map to them and reports the errors, so it needs at least three; ``fit-noise`` needs none
    (it fits from the log alone).  When present, sightings of an id it does not list are
    dropped and counted as unknown (a misread); without it, every id sighted is a landmark.

``N`` is the robot's number (``--robot``), any integer from 1.  Every file is whitespace
separated with ``#`` comments, the layout of the MRCLAM data set's files (which
:mod:`slampilot.realdata.mrclam` reads), without its barcodes.  Any problem raises
:class:`~slampilot.errors.DataError` with a one-line message that names the file and line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from .log import (RobotLog, check_coordinates, check_first_time, check_folder, check_odometry,
                  check_sightings, time_order)
from .tables import integer_column, read_table

LANDMARKS_FILE = "landmarks.txt"

#: The most landmarks one log may have: the filter's covariance grows as their square (500
#: landmarks: 8 MB per filter), and every update's cost with it.
MAX_LANDMARKS = 500


def odometry_file(folder: Path, robot: int) -> Path:
    return Path(folder) / f"robot{robot}_odometry.txt"


def measurement_file(folder: Path, robot: int) -> Path:
    return Path(folder) / f"robot{robot}_measurements.txt"


def input_files(folder: str | Path, robot: int) -> dict[str, Path]:
    """The files a replay of robot ``robot`` reads (description -> path), whether or not they
    exist: what no output may overwrite."""
    folder = Path(folder)
    return {"the landmark file": folder / LANDMARKS_FILE,
            "the odometry log": odometry_file(folder, robot),
            "the measurement log": measurement_file(folder, robot)}


def load_landmarks(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``landmarks.txt``: the ids (sorted) and their positions, (N,) and (N, 2)."""
    data, lines = read_table(path, 3, return_lines=True)
    if len(data) == 0:
        raise DataError(f"{path}: no data lines")
    ids = integer_column(data, lines, 0, path)
    first_line: dict[int, int] = {}
    for row, i in enumerate(ids.tolist()):
        check_first_time(first_line, i, int(lines[row]), path, "landmark")
        check_coordinates(data[row, 1:3], int(lines[row]), path)
    if len(ids) > MAX_LANDMARKS:
        raise DataError(f"{path}: {len(ids)} landmarks; at most {MAX_LANDMARKS} are supported")
    order = np.argsort(ids, kind="stable")
    return ids[order], data[order, 1:3].copy()


def load_log(folder: str | Path, robot: int) -> RobotLog:
    """Load robot ``robot``'s log from a folder in the format of this module's text.

    Raises
    ------
    DataError
        Missing or empty folder, a robot number below 1, a missing log file, a malformed line,
        fewer than two odometry lines, time going backwards, a rate, range or bearing beyond
        the plausible, a repeated landmark id, or more than :data:`MAX_LANDMARKS` landmarks.
    """
    folder = check_folder(folder)
    if robot < 1:
        raise DataError(f"unknown robot {robot}: robot numbers start at 1")
    odo_path = odometry_file(folder, robot)
    meas_path = measurement_file(folder, robot)
    for p in (odo_path, meas_path):
        if not p.exists():
            raise DataError(f"unknown robot {robot}: {p} not found")
    odo, odo_lines = read_table(odo_path, 3, return_lines=True)
    check_odometry(odo, odo_lines, odo_path)
    meas, meas_lines = read_table(meas_path, 4, return_lines=True)
    sighted = integer_column(meas, meas_lines, 1, meas_path)

    gt_path = folder / LANDMARKS_FILE
    if gt_path.exists():
        ids, xy = load_landmarks(gt_path)
    else:
        ids, xy = np.unique(sighted), None
        if len(ids) > MAX_LANDMARKS:
            raise DataError(f"{meas_path}: {len(ids)} landmarks sighted; at most "
                            f"{MAX_LANDMARKS} are supported")
    at = np.clip(np.searchsorted(ids, sighted), 0, max(len(ids) - 1, 0))
    known = (ids[at] == sighted) if len(ids) else np.zeros(len(sighted), dtype=bool)
    check_sightings(meas, meas_lines, meas_path, known)
    order = time_order(meas[known, 0])
    m = meas[known][order]
    return RobotLog(robot=robot, odometry=odo, meas_time=m[:, 0].copy(),
                    meas_landmark=at[known][order].astype(np.int64),
                    meas_range=m[:, 2].copy(), meas_bearing=m[:, 3].copy(),
                    landmark_subjects=ids.astype(np.int64),
                    landmarks_true=(np.full((len(ids), 2), np.nan) if xy is None else xy),
                    skipped_unknown=int((~known).sum()))


def write_log(folder: str | Path, log: RobotLog, landmarks: bool = True) -> dict[str, Path]:
    """Write ``log`` in this module's format (each file whole or not at all); the inverse of
    :func:`load_log`, which reads back the same numbers bit for bit (they are written with
    ``repr``).

    The landmarks' ids are ``log.landmark_subjects``; ``landmarks=False`` leaves out
    ``landmarks.txt`` (the ground truth), as for a robot whose landmarks were never surveyed.
    Rows of ``landmarks_true`` that are NaN are left out of ``landmarks.txt``, so
    :func:`load_log` then drops those landmarks' sightings as unknown.  Returns the files
    written (description -> path).
    """
    from ..fileio import atomic_write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ids = np.asarray(log.landmark_subjects, dtype=np.int64)
    files = input_files(folder, log.robot)
    atomic_write_text(files["the odometry log"], "# time v w\n" + "".join(
        f"{float(t)!r} {float(v)!r} {float(w)!r}\n" for t, v, w in log.odometry))
    rows = zip(log.meas_time, ids[log.meas_landmark], log.meas_range, log.meas_bearing)
    atomic_write_text(files["the measurement log"], "# time id range bearing\n" + "".join(
        f"{float(t)!r} {int(i)} {float(r)!r} {float(b)!r}\n" for t, i, r, b in rows))
    if not landmarks:
        del files["the landmark file"]
        return files
    known = np.isfinite(log.landmarks_true).all(axis=1)
    atomic_write_text(files["the landmark file"], "# id x y\n" + "".join(
        f"{int(i)} {float(x)!r} {float(y)!r}\n"
        for i, (x, y) in zip(ids[known], log.landmarks_true[known])))
    return files
