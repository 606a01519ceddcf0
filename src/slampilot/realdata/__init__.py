"""Real robot data: logs read from their files, the filter replayed over them, noise fitted.

=================  ===========================================================================
``log``            one robot's log in arrays (:class:`RobotLog`), the checks every format shares
``tables``         the numeric text tables the logs come in
``mrclam``         MRCLAM Dataset files: odometry, measurements, barcodes, landmark ground truth
``textlog``        a robot of one's own: odometry, sightings and landmarks in plain text
``datasets``       the formats by their command-line names
``simulated``      a log simulated with known noise, to check a fit against the truth
``replay``         EKF-SLAM over one robot's log, robust rigid alignment, per-landmark errors
``noisefit``       a robot's motion and sensor noise, by maximum innovation likelihood
``fragment``       the config fragment a noise fit writes (TOML, with its provenance)
=================  ===========================================================================
"""

import importlib

# Where each public name lives.  Loaded on first use (PEP 562), so that the command line, which
# reads the formats' names and help (``datasets``) for its parser, does not import SciPy's
# optimiser with the noise fit.
_HOMES = {"RobotLog": "log", "with_latency": "log", "load_robot": "mrclam",
          "load_log": "textlog", "simulate_log": "simulated", "NoiseFit": "noisefit",
          "fit_noise": "noisefit", "fit_noise_robots": "noisefit", "ReplayResult": "replay",
          "replay_log": "replay", "replay_mrclam": "replay"}

__all__ = sorted(_HOMES)


def __getattr__(name):
    if name in _HOMES:
        return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
