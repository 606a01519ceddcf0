"""The log formats that ``replay`` and ``fit-noise`` read, by the name the command line gives.

Each is a loader (folder, robot number) -> :class:`~slampilot.realdata.log.RobotLog` and the
list of files it reads, which no output of a command may overwrite.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import mrclam, textlog
from .log import RobotLog


@dataclass(frozen=True)
class LogFormat:
    """One log format: how to load a robot's log, which files that reads, and its help."""

    name: str
    load: Callable[[str | Path, int], RobotLog]
    input_files: Callable[[str | Path, int], dict[str, Path]]
    help: str  #: one line, for the command's list of data sets
    dir_help: str
    robot_help: str


FORMATS = {
    "mrclam": LogFormat(
        "mrclam", mrclam.load_robot, mrclam.input_files,
        "the UTIAS MRCLAM data set",
        "data set folder, e.g. ../shared/data/mrclam/MRCLAM_Dataset1", "robot number, 1..5"),
    "log": LogFormat(
        "log", textlog.load_log, textlog.input_files,
        "a robot's own text logs (robotN_odometry.txt, robotN_measurements.txt, landmarks.txt; "
        "docs/real-robot.md)",
        "folder of the text logs", "robot number N of the robotN_*.txt files, from 1"),
}


def load(fmt: str, folder: str | Path, robot: int) -> RobotLog:
    """Robot ``robot``'s log from ``folder`` in format ``fmt`` (a key of :data:`FORMATS`)."""
    return FORMATS[fmt].load(folder, robot)
