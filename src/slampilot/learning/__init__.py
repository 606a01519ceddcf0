"""Learning: one-step SVM classifiers, the PSDP policy and its file, PSDP, the training job.

=================  ===========================================================================
``svm``            ``OneStepClassifier``: a fitted SVC frozen into arrays, compiled prediction
``estimator``      ``FrozenSVC``: that classifier as a scikit-learn estimator, for tuning C and
                   gamma with scikit-learn's model selection (imported on its own: it loads
                   scikit-learn)
``policy``         ``Policy``: the non-stationary policy pi_1 .. pi_T, deciding
``network_policy`` ``NetworkPolicy``: a deep-RL baseline's network, run in NumPy
``policy_file``    the policy file format (zip of JSON and ``.npy``; no pickle)
``export_c``       a PSDP policy as one C header: decisions, the leg's controller, the filter
``psdp``           PSDP: start states, roll-outs, labels, SVM fits, the backward loop
``executors``      where chunks run: in process, local worker processes, a Dask cluster
``checkpoint``     the checkpoint folder of a run
``training``       the ``train`` job: checkpoints, resume, executors, log
``deep_rl``        ``train --algo ppo|dqn|sac``: Stable-Baselines3 on the vector environment
=================  ===========================================================================

Importing this package registers the ``policy:FILE`` controller spec
(:func:`slampilot.controllers.from_spec`).
"""

from ..controllers.policy import PolicyController
from ..controllers.registry import register
from ..errors import SlampilotError
from .network_policy import NetworkPolicy
from .policy import Policy
from .policy_file import load_policy
from .psdp import run_psdp, train_in_process
from .svm import OneStepClassifier
from .training import train


def _policy_controller(arg: str, cfg) -> PolicyController:
    policy = load_policy(arg)
    check_actions(policy, cfg, f"policy {arg}")
    return PolicyController(policy)


def check_actions(policy: Policy, cfg, what: str) -> None:
    """Refuse a policy whose action set is not the config's (its labels would name other
    splines); a continuous policy names no spline of the set."""
    import numpy as np

    if getattr(policy, "continuous", False):
        return
    from ..models.splines import ActionSet

    params = ActionSet.from_config(cfg.actions).params
    if policy.params.shape != params.shape or \
            not np.allclose(policy.params, params, rtol=0.0, atol=1e-12):
        detail = (f"its {policy.n_actions} actions are other splines than the config's"
                  if policy.params.shape == params.shape else
                  f"its {policy.n_actions} actions differ from the config's {len(params)}")
        raise SlampilotError(f"{what}: {detail} (use the actions it was trained on)")


register("policy", _policy_controller, needs_argument=True, argument="FILE")

__all__ = ["NetworkPolicy", "OneStepClassifier", "Policy", "PolicyController", "check_actions",
           "load_policy", "run_psdp", "train", "train_in_process"]
