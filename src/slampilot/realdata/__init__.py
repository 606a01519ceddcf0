"""Real robot data: the UTIAS MRCLAM loader and the filter replayed over a robot's log.

=================  ===========================================================================
``mrclam``         MRCLAM Dataset files: odometry, measurements, barcodes, landmark ground truth
``replay``         EKF-SLAM over one robot's log, robust rigid alignment, per-landmark errors
=================  ===========================================================================
"""

from .mrclam import MrclamLog, load_robot
from .replay import ReplayResult, replay_log, replay_mrclam

__all__ = ["MrclamLog", "ReplayResult", "load_robot", "replay_log", "replay_mrclam"]
