"""Real robot data: the UTIAS MRCLAM loader and the filter replayed over a robot's log.

=================  ===========================================================================
``mrclam``         MRCLAM Dataset files: odometry, measurements, barcodes, landmark ground truth
``replay``         EKF-SLAM over one robot's log, robust rigid alignment, per-landmark errors
``noisefit``       a robot's motion and sensor noise by maximum innovation likelihood over the replay
``fragment``       the config fragment a noise fit writes (TOML, with its provenance)
=================  ===========================================================================
"""

from .mrclam import MrclamLog, load_robot
from .noisefit import NoiseFit, fit_noise
from .replay import ReplayResult, replay_log, replay_mrclam

__all__ = ["MrclamLog", "NoiseFit", "ReplayResult", "fit_noise", "load_robot", "replay_log",
           "replay_mrclam"]
