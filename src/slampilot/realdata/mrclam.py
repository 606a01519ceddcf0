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

import io
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..config import MAX_LATENCY_S
from ..errors import ArgumentError, DataError
from ..fileio import NotRegularFileError, describe_os_error, open_regular

#: Subjects 1-5 are the robots, 6-20 the landmarks (landmark index = subject - 6).
ROBOT_SUBJECTS = range(1, 6)
FIRST_LANDMARK_SUBJECT = 6
N_LANDMARKS = 15

# Plausibility limits of the data: far beyond any real log, small enough that nothing the filter
# computes from them overflows.
MAX_COORDINATE_M = 1e6  #: ground-truth coordinates and std, m
MAX_RANGE_M = 1e4  #: measured range, m
MAX_BEARING_RAD = 1e3  #: measured bearing (wrapped by the filter), rad
MAX_SPEED = 1e3  #: odometry |v| (m/s) and |w| (rad/s)


@dataclass
class MrclamLog:
    """One robot's log, in the arrays the replay loop reads.

    Attributes
    ----------
    robot : int
    odometry : (K, 3) float64
        ``time, v, w`` rows, time non-decreasing.
    meas_time : (M,) float64
    meas_landmark : (M,) int64
        Landmark index 0..14 (subject - 6); robot sightings and unknown barcodes are dropped.
    meas_range, meas_bearing : (M,) float64
    landmark_subjects : (15,) int64
        Subject number of each landmark index.
    landmarks_true : (15, 2) float64
        Ground-truth positions (NaN for a landmark missing from the ground-truth file).
    landmarks_true_std : (15, 2) float64
    skipped_robot : int
        Measurements of other robots, dropped.
    skipped_unknown : int
        Measurements whose barcode is not in ``Barcodes.dat`` (real logs contain a few misreads).
    """

    robot: int
    odometry: np.ndarray
    meas_time: np.ndarray
    meas_landmark: np.ndarray
    meas_range: np.ndarray
    meas_bearing: np.ndarray
    landmark_subjects: np.ndarray = field(
        default_factory=lambda: np.arange(FIRST_LANDMARK_SUBJECT,
                                          FIRST_LANDMARK_SUBJECT + N_LANDMARKS))
    landmarks_true: np.ndarray = field(default_factory=lambda: np.full((N_LANDMARKS, 2), np.nan))
    landmarks_true_std: np.ndarray = field(
        default_factory=lambda: np.full((N_LANDMARKS, 2), np.nan))
    skipped_robot: int = 0
    skipped_unknown: int = 0


_BATCH_LINES = 1 << 14


def _count_line_breaks(f) -> int:
    """An upper bound of the lines of the binary file ``f`` (every ``\\n`` and ``\\r``, plus
    one), read in blocks; ``f`` is rewound."""
    n = 1
    while True:
        block = f.read(1 << 20)
        if not block:
            break
        n += block.count(b"\n") + block.count(b"\r")
    f.seek(0)
    return n


def read_table(path: str | Path, ncols: int, return_lines: bool = False):
    """Read a whitespace-separated numeric table with ``#`` comments.

    The file is read line by line in batches straight into the output array, so the memory a
    read takes is close to the size of the numbers it returns (not a multiple of the file's).

    Parameters
    ----------
    path : path-like
    ncols : int
        Number of columns every data line must have.

    return_lines : bool, optional
        Also return the 1-based line number of each row (for later error messages).

    Returns
    -------
    data : (rows, ncols) float64 ndarray
    lines : (rows,) int64 ndarray
        Only with ``return_lines``.

    Raises
    ------
    DataError
        If the file is missing, unreadable or not a regular file, a line has the wrong number of
        fields or a field that is not a finite number (the message names the file and the
        1-based line), or the data do not fit in memory.
    """
    path = Path(path)
    try:
        return _read_table(path, ncols, return_lines)
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a directory, not a data file") from None
    except NotRegularFileError as exc:
        raise DataError(f"{path}: {exc.strerror}") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({describe_os_error(exc)})") from None
    except MemoryError:
        raise DataError(f"{path}: out of memory reading the file") from None


def _read_table(path: Path, ncols: int, return_lines: bool):
    with open_regular(path, "rb") as raw:
        cap = _count_line_breaks(raw)
        data = np.empty((cap, ncols))
        line_no = np.empty(cap, dtype=np.int64)
        rows = 0
        tokens: list[str] = []
        nos: list[int] = []

        def flush() -> None:
            nonlocal rows
            if not nos:
                return
            k = len(nos)
            try:
                block = np.array(tokens, dtype=np.float64).reshape(k, ncols)
                ok = bool(np.isfinite(block).all())
            except ValueError:
                ok = False
            if not ok:
                _first_bad_field(path, tokens, nos, ncols)
            data[rows:rows + k] = block
            line_no[rows:rows + k] = nos
            rows += k
            tokens.clear()
            nos.clear()

        text = io.TextIOWrapper(raw, encoding="utf-8", errors="replace", newline=None)
        # A Python split per line is ~10x faster than np.loadtxt here and keeps the line
        # numbers that an error message needs.
        for no, line in enumerate(text, start=1):
            hash_at = line.find("#")
            if hash_at >= 0:
                line = line[:hash_at]
            parts = line.split()
            if not parts:
                continue
            if len(parts) != ncols:
                raise DataError(f"{path}: line {no}: expected {ncols} fields, found {len(parts)}")
            tokens.extend(parts)
            nos.append(no)
            if len(nos) >= _BATCH_LINES:
                flush()
        flush()
    # Shrink in place: no second copy of the data.
    data.resize((rows, ncols), refcheck=False)
    line_no.resize(rows, refcheck=False)
    return (data, line_no) if return_lines else data


def _first_bad_field(path: Path, tokens: list[str], nos: list[int], ncols: int) -> None:
    """Raise the DataError for the first field of a batch that is not a finite number."""
    for row, no in enumerate(nos):
        for col in range(ncols):
            tok = tokens[row * ncols + col]
            try:
                val = float(tok)
            except ValueError:
                val = np.nan
            if not np.isfinite(val):
                raise DataError(f"{path}: line {no}: field {col + 1} is not a finite "
                                f"number: {tok[:40]!r}")
    raise DataError(f"{path}: malformed numbers")  # pragma: no cover - unreachable


def _integer_column(data: np.ndarray, lines: np.ndarray, col: int, path: Path) -> np.ndarray:
    vals = data[:, col]
    # No cast of a value an int64 cannot hold (that would warn, then fail the comparison).
    bad = np.nonzero((np.abs(vals) > 2.0**53) | (vals != np.round(vals)))[0]
    if len(bad):
        raise DataError(f"{path}: line {lines[bad[0]]}: field {col + 1} must be an integer, "
                        f"found {float(vals[bad[0]])!r}")
    return vals.astype(np.int64)


def check_folder(folder: str | Path) -> Path:
    """The data set folder as a :class:`Path`, after checking it exists and is not empty."""
    folder = Path(folder)
    if not folder.exists():
        raise DataError(f"{folder}: data folder not found")
    if not folder.is_dir():
        raise DataError(f"{folder}: not a folder")
    if not any(folder.iterdir()):
        raise DataError(f"{folder}: data folder is empty")
    return folder


def load_barcodes(folder: str | Path) -> dict[int, int]:
    """Map barcode -> subject from ``Barcodes.dat``."""
    path = Path(folder) / "Barcodes.dat"
    data, lines = read_table(path, 2, return_lines=True)
    if len(data) == 0:
        raise DataError(f"{path}: no data lines")
    subj = _integer_column(data, lines, 0, path)
    code = _integer_column(data, lines, 1, path)
    if len(set(code.tolist())) != len(code):
        raise DataError(f"{path}: a barcode appears more than once")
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
    subj = _integer_column(data, lines, 0, path)
    xy = np.full((N_LANDMARKS, 2), np.nan)
    std = np.full((N_LANDMARKS, 2), np.nan)
    first_line: dict[int, int] = {}
    for row, s in enumerate(subj.tolist()):
        j = s - FIRST_LANDMARK_SUBJECT
        if not 0 <= j < N_LANDMARKS:
            raise DataError(f"{path}: line {lines[row]}: subject {s} is not a landmark "
                            f"(expected {FIRST_LANDMARK_SUBJECT}..."
                            f"{FIRST_LANDMARK_SUBJECT + N_LANDMARKS - 1})")
        if s in first_line:
            raise DataError(f"{path}: line {lines[row]}: subject {s} appears again (first on "
                            f"line {first_line[s]})")
        first_line[s] = int(lines[row])
        if np.any(np.abs(data[row, 1:5]) > MAX_COORDINATE_M):
            raise DataError(f"{path}: line {lines[row]}: a coordinate or std beyond "
                            f"{MAX_COORDINATE_M:g} m")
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


def load_robot(folder: str | Path, robot: int) -> MrclamLog:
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
    if len(odo) < 2:
        raise DataError(f"{odo_path}: needs at least two odometry lines, found {len(odo)}")
    back = np.nonzero(np.diff(odo[:, 0]) < 0)[0]
    if len(back):
        raise DataError(f"{odo_path}: line {odo_lines[back[0] + 1]}: time goes backwards")
    fast = np.nonzero(np.any(np.abs(odo[:, 1:3]) > MAX_SPEED, axis=1))[0]
    if len(fast):
        raise DataError(f"{odo_path}: line {odo_lines[fast[0]]}: a speed beyond {MAX_SPEED:g} "
                        f"(m/s or rad/s)")

    meas, meas_lines = read_table(meas_path, 4, return_lines=True)
    codes = _integer_column(meas, meas_lines, 1, meas_path)
    known = np.array(sorted(barcodes), dtype=np.int64)
    at = np.clip(np.searchsorted(known, codes), 0, max(len(known) - 1, 0))
    subj = np.where(known[at] == codes,
                    np.array([barcodes[int(c)] for c in known], dtype=np.int64)[at], -1)
    is_robot = (subj >= ROBOT_SUBJECTS.start) & (subj < ROBOT_SUBJECTS.stop)
    lm = subj - FIRST_LANDMARK_SUBJECT
    is_lm = (lm >= 0) & (lm < N_LANDMARKS)
    bad = np.nonzero(is_lm & (meas[:, 2] <= 0))[0]
    if len(bad):
        raise DataError(f"{meas_path}: line {meas_lines[bad[0]]}: range must be positive")
    bad = np.nonzero(is_lm & ((meas[:, 2] > MAX_RANGE_M)
                              | (np.abs(meas[:, 3]) > MAX_BEARING_RAD)))[0]
    if len(bad):
        raise DataError(f"{meas_path}: line {meas_lines[bad[0]]}: range beyond {MAX_RANGE_M:g} m "
                        f"or bearing beyond {MAX_BEARING_RAD:g} rad")
    m = meas[is_lm]
    # The replay merges by time, so it needs the measurements in time order; a stable sort keeps
    # the order of simultaneous sightings as logged.
    order = np.argsort(m[:, 0], kind="stable")
    m = m[order]
    return MrclamLog(robot=robot, odometry=odo, meas_time=m[:, 0].copy(),
                     meas_landmark=lm[is_lm][order].astype(np.int64),
                     meas_range=m[:, 2].copy(), meas_bearing=m[:, 3].copy(),
                     landmarks_true=xy_true, landmarks_true_std=std_true,
                     skipped_robot=int(is_robot.sum()),
                     skipped_unknown=int((~is_robot & ~is_lm).sum()))


def with_latency(log: MrclamLog, latency: float) -> MrclamLog:
    """The log with each sighting taken ``latency`` seconds before its recorded time.

    A camera that stamps a reading when its processing ends has seen the world where the robot
    was that long before; the replay places each reading at ``meas_time - latency`` on the
    odometry's clock (a negative latency: the sensor's clock runs behind).  The sightings keep
    their order, so the log stays time-ordered.  ``latency = 0`` returns ``log`` itself.

    Raises
    ------
    ArgumentError
        ``latency`` not a finite number of at most :data:`MAX_LATENCY_S` seconds either way.
    """
    try:
        value = float(latency)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and abs(value) <= MAX_LATENCY_S):
        raise ArgumentError("latency", f"must be a finite number of seconds in "
                                       f"[-{MAX_LATENCY_S:g}, {MAX_LATENCY_S:g}], got {latency!r}")
    if value == 0.0:
        return log
    return replace(log, meas_time=log.meas_time - value)
