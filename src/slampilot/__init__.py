"""slampilot: learned exploration trajectories that keep an EKF-SLAM map accurate.

The method of Kollar & Roy (ICRA 2006): EKF-SLAM with range-bearing landmarks, cubic-spline
actions followed by a P-D controller, and Policy Search by Dynamic Programming with SVM
one-step policies.

The package reads as the method, each layer using only the ones before it::

    config, errors, drawing the TOML config, the one-line errors, the matplotlib helpers
    models/                 geometry, motion, sensor, world, splines, features, EKF-SLAM, metrics
    sim/                    scenarios, batch state, the compiled leg kernel, the simulator
    controllers/            hand, fixed action, learned policy, planning oracle; drive a trial
    envs/                   the problem as Gymnasium environments (the extra rl)
    learning/               SVM classifiers, the policy and its file, PSDP, the training job
    evaluation/             controllers on common trials, statistics, the report, ceilings
    exploration/            worlds with obstacles, frontier and information-gain planners,
                            the explore loop
    realdata/               MRCLAM logs, the filter replayed over them, noise fitted to them
    reproduce, plots, cli   the paper's experiments, the figures, the command line

Everything a user needs is importable from here (loaded on first use, so that
``import slampilot`` stays cheap):

>>> import slampilot
>>> cfg = slampilot.Config().replace(noise={"rot": 0.4})
>>> trials = slampilot.Scenarios.sample(cfg, seed=0, count=3, legs=1)
>>> res = slampilot.drive(slampilot.LegSimulator(cfg), slampilot.HandController(), trials)
>>> res.pose_uncertainty.shape
(3,)
"""

__version__ = "0.2.0"

import importlib as _importlib

from ._jitcache import configure as _configure_jit_cache

_configure_jit_cache()  # before any module with compiled kernels is imported

# Public name -> the module that defines it.
_PUBLIC = {
    "Config": "config", "load_config": "config",
    "SlampilotError": "errors", "ConfigError": "errors", "DataError": "errors",
    "PolicyFileError": "errors",
    "Progress": "progress",
    "ActionSet": "models.splines", "EKFSLAM": "models.ekf", "filter_from_config": "models.ekf",
    "OdometryModel": "models.motion", "RangeBearingSensor": "models.sensor",
    "features": "models.features",
    "BatchState": "sim.state", "LegSimulator": "sim.simulator", "Scenarios": "sim.scenarios",
    "Controller": "controllers.base", "HandController": "controllers.hand",
    "FixedAction": "controllers.hand", "OracleController": "controllers.oracle",
    "PolicyController": "controllers.policy", "controller_from_spec": "controllers.registry",
    "TrialResult": "controllers.trials", "drive": "controllers.trials",
    "make_trial": "controllers.trials",
    "OneStepClassifier": "learning.svm", "Policy": "learning.policy",
    "load_policy": "learning.policy_file", "train": "learning.training",
    "train_in_process": "learning.psdp",
    "EvaluationReport": "evaluation.report", "evaluate": "evaluation.report",
    "compare": "evaluation.comparison",
    "replay_mrclam": "realdata.replay",
    "reproduce": "reproduce",
}
_ALIASES = {"controller_from_spec": "from_spec"}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'slampilot' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), _ALIASES.get(name, name))
    globals()[name] = value
    return value


def __dir__():
    return __all__
