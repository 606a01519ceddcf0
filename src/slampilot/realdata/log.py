"""One robot's log, in the arrays the replay and the noise fit read, whatever format it came in.

The loaders (:mod:`slampilot.realdata.mrclam` for the MRCLAM data set,
:mod:`slampilot.realdata.textlog` for a robot of one's own) build a :class:`RobotLog` and check
its numbers with the functions here, so that every format refuses the same things with the same
one-line messages.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..config import MAX_LATENCY_S
from ..errors import ArgumentError, DataError

# Plausibility limits of the data: far beyond any real log, small enough that nothing the filter
# computes from them overflows.
MAX_COORDINATE_M = 1e6  #: ground-truth coordinates and std, m
MAX_RANGE_M = 1e4  #: measured range, m
MAX_BEARING_RAD = 1e3  #: measured bearing (wrapped by the filter), rad
MAX_SPEED = 1e3  #: odometry |v| (m/s) and |w| (rad/s)


@dataclass
class RobotLog:
    """One robot's log.

    Attributes
    ----------
    robot : int
        The robot's number (in messages and reports).
    odometry : (K, 3) float64
        ``time, v, w`` rows, time non-decreasing: forward (m/s) and turn (rad/s) rates, each
        valid until the next row's time.
    meas_time : (M,) float64
    meas_landmark : (M,) int64
        Landmark index, ``0 .. N - 1``.
    meas_range, meas_bearing : (M,) float64
        m; rad, counter-clockwise from the robot's heading.
    landmark_subjects : (N,) int64, optional
        The data's own number of each landmark index (MRCLAM's subject, a text log's id);
        default ``0 .. N - 1``, with N the rows of ``landmarks_true`` or, without it, one more
        than the largest landmark index sighted.
    landmarks_true : (N, 2) float64, optional
        Ground-truth positions, NaN for a landmark without one (default: all NaN).
    landmarks_true_std : (N, 2) float64, optional
    skipped_robot : int
        Sightings of other robots, dropped.
    skipped_unknown : int
        Sightings of something that is not a known landmark (real logs contain a few misreads).
    """

    robot: int
    odometry: np.ndarray
    meas_time: np.ndarray
    meas_landmark: np.ndarray
    meas_range: np.ndarray
    meas_bearing: np.ndarray
    landmark_subjects: np.ndarray | None = None
    landmarks_true: np.ndarray | None = None
    landmarks_true_std: np.ndarray | None = None
    skipped_robot: int = 0
    skipped_unknown: int = 0

    def __post_init__(self):
        if self.landmark_subjects is None:
            if self.landmarks_true is not None:
                n = len(self.landmarks_true)
            else:
                n = int(np.max(self.meas_landmark)) + 1 if len(self.meas_landmark) else 0
            self.landmark_subjects = np.arange(n, dtype=np.int64)
        n = len(self.landmark_subjects)
        if self.landmarks_true is None:
            self.landmarks_true = np.full((n, 2), np.nan)
        if self.landmarks_true_std is None:
            self.landmarks_true_std = np.full((n, 2), np.nan)
        self.check()

    def check(self) -> None:
        """Refuse arrays that do not fit together (a log built or edited by hand): the replay's
        compiled loop indexes them without bounds checks.

        Raises
        ------
        DataError
            Naming the array and what it should be.
        """
        n = len(self.landmark_subjects)

        def bad(what: str) -> DataError:
            return DataError(f"robot {self.robot}'s log: {what}")

        odo = np.asarray(self.odometry)
        if odo.ndim != 2 or odo.shape[1] != 3 or len(odo) < 2:
            raise bad(f"odometry must be (K, 3) rows time, v, w with K >= 2, got shape "
                      f"{odo.shape}")
        if np.any(np.diff(odo[:, 0]) < 0):
            raise bad("odometry time goes backwards")
        lm = np.asarray(self.meas_landmark)
        if lm.size and not np.issubdtype(lm.dtype, np.integer):
            raise bad(f"meas_landmark must hold integer landmark indices, got {lm.dtype}")
        m = [np.asarray(getattr(self, k)) for k in ("meas_time", "meas_landmark", "meas_range",
                                                     "meas_bearing")]
        if any(a.ndim != 1 for a in m) or len({len(a) for a in m}) != 1:
            raise bad(f"meas_time, meas_landmark, meas_range and meas_bearing must be 1-D of "
                      f"one length, got shapes {[a.shape for a in m]}")
        if np.any(np.diff(m[0]) < 0):
            raise bad("meas_time goes backwards (sightings must be in time order)")
        if lm.size and (lm.min() < 0 or lm.max() >= n):
            raise bad(f"meas_landmark must be in 0..{n - 1} (the log's {n} landmarks), got "
                      f"{int(lm.min())}..{int(lm.max())}")
        for name in ("landmarks_true", "landmarks_true_std"):
            if np.shape(getattr(self, name)) != (n, 2):
                raise bad(f"{name} must be ({n}, 2), got {np.shape(getattr(self, name))}")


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


def check_odometry(odo: np.ndarray, lines: np.ndarray, path: Path) -> None:
    """Refuse an odometry table ``time v w`` (from :func:`~slampilot.realdata.tables.read_table`
    with its line numbers) with fewer than two rows, time going backwards or a rate beyond
    :data:`MAX_SPEED`."""
    if len(odo) < 2:
        raise DataError(f"{path}: needs at least two odometry lines, found {len(odo)}")
    back = np.nonzero(np.diff(odo[:, 0]) < 0)[0]
    if len(back):
        raise DataError(f"{path}: line {lines[back[0] + 1]}: time goes backwards")
    fast = np.nonzero(np.any(np.abs(odo[:, 1:3]) > MAX_SPEED, axis=1))[0]
    if len(fast):
        raise DataError(f"{path}: line {lines[fast[0]]}: a speed beyond {MAX_SPEED:g} "
                        f"(m/s or rad/s)")


def check_sightings(meas: np.ndarray, lines: np.ndarray, path: Path, landmark: np.ndarray) -> None:
    """Refuse a non-positive range, or a range or bearing beyond the limits, among the rows of
    the sighting table ``time what range bearing`` that ``landmark`` (boolean) marks as
    landmark sightings."""
    bad = np.nonzero(landmark & (meas[:, 2] <= 0))[0]
    if len(bad):
        raise DataError(f"{path}: line {lines[bad[0]]}: range must be positive")
    bad = np.nonzero(landmark & ((meas[:, 2] > MAX_RANGE_M)
                                 | (np.abs(meas[:, 3]) > MAX_BEARING_RAD)))[0]
    if len(bad):
        raise DataError(f"{path}: line {lines[bad[0]]}: range beyond {MAX_RANGE_M:g} m "
                        f"or bearing beyond {MAX_BEARING_RAD:g} rad")


def check_coordinates(row: np.ndarray, line: int, path: Path) -> None:
    """Refuse a ground-truth row whose coordinates (or std) go beyond
    :data:`MAX_COORDINATE_M`."""
    if np.any(np.abs(row) > MAX_COORDINATE_M):
        raise DataError(f"{path}: line {line}: a coordinate or std beyond "
                        f"{MAX_COORDINATE_M:g} m")


def check_first_time(first_line: dict, key: int, line: int, path: Path, noun: str) -> None:
    """Refuse a ground-truth row for a landmark already given (``noun`` names it in the
    message: ``"subject"``, ``"landmark"``); else remember ``line`` as its row in
    ``first_line`` (key -> line), which the caller keeps over the file's rows."""
    if key in first_line:
        raise DataError(f"{path}: line {line}: {noun} {key} appears again (first on line "
                        f"{first_line[key]})")
    first_line[key] = int(line)


def time_order(times: np.ndarray) -> np.ndarray:
    """The order that sorts sightings by time; stable, so simultaneous sightings keep the order
    they were logged in (the replay merges them with the odometry by time)."""
    return np.argsort(times, kind="stable")


def with_latency(log: RobotLog, latency: float) -> RobotLog:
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
