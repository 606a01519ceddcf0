"""Progress of long library calls, reported to a callback (the command line draws the bars).

Library functions that take a while (training, evaluation, the reproduction) accept
``callback=None``; when given, it is called with a :class:`Progress` whenever a task starts,
advances or finishes.  The library never draws anything itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Progress:
    """Where one task stands.

    Attributes
    ----------
    task : str
        What is being done, e.g. ``"PSDP step 2/4 (pi_2)"``; the same text for every report of
        the same task.
    done, total : int
        Units finished and in all.
    unit : str
        What is counted (``"leg"``, ``"run"``).
    note : str
        What is happening now, e.g. ``"fitting SVM"``.
    finished : bool
        The last report of this task.
    """

    task: str
    done: int
    total: int
    unit: str = "leg"
    note: str = ""
    finished: bool = False


ProgressCallback = Callable[[Progress], None]


def report(callback: ProgressCallback | None, *args, **kwargs) -> None:
    """Call ``callback(Progress(*args, **kwargs))`` when there is a callback."""
    if callback is not None:
        callback(Progress(*args, **kwargs))
