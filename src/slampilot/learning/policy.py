"""The non-stationary PSDP policy ``pi_1 .. pi_T`` over spline actions.

PSDP (paper sec. V) learns ``pi_1 .. pi_T``; each ``pi_t`` is a multi-class SVM
(:class:`~slampilot.learning.svm.OneStepClassifier`) from state features
(:func:`slampilot.models.features.features`) to one of the ``A`` spline actions.

Which ``pi_t`` drives which leg: with ``r`` legs remaining (counting the current one), the
leg is driven by ``pi_{T-r+1}`` when ``r <= T`` and by ``pi_1`` otherwise
(:meth:`Policy.step_for_leg`).  Files: :meth:`Policy.save` and :meth:`Policy.load` delegate to
:mod:`slampilot.learning.policy_file` (a zip of JSON and ``.npy`` arrays, no pickle).
"""

from __future__ import annotations

import json
import operator
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import __version__
from ..config import Config
from ..errors import InputError, SlampilotError
from ..models.features import features, features_into
from ..models.splines import ActionSet, coefficients_into
from .svm import OneStepClassifier, frozen


def label_counts(labels) -> dict[str, int]:
    """How often each action is a training label: ``{"<action>": count}`` in action order."""
    vals, counts = np.unique(np.asarray(labels).ravel(), return_counts=True)
    return {str(int(v)): int(c) for v, c in zip(vals, counts)}


def step_figures(labels, seconds: float, **extra) -> dict[str, Any]:
    """Training figures of one step in the form :meth:`Policy.info` reads.

    Parameters
    ----------
    labels : array_like of int, shape (N,)
        The training labels of the step.
    seconds : float
        Wall time spent on the step.
    **extra
        Any further JSON-able figures.

    Returns
    -------
    dict
        ``{"samples": N, "label_counts": {"<action>": count, ...}, "seconds": s, **extra}``;
        put one per step, in step order, under ``training["steps"]``.
    """
    labels = np.asarray(labels).ravel()
    return {"samples": int(labels.size), "label_counts": label_counts(labels),
            "seconds": float(seconds), **extra}


def normalised_json(obj: Any, what: str) -> Any:
    """``obj`` through JSON and back (tuples become lists), so that it compares equal after a
    file round trip; ValueError naming ``what`` when it is not JSON-able."""
    try:
        text = json.dumps(obj, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be JSON-able (finite numbers, str keys): {exc}") from None
    return json.loads(text)


def step_for_remaining(horizon: int, legs_remaining: int) -> int:
    """0-based step of a ``horizon``-step policy for a leg with ``legs_remaining`` legs to go,
    this one included: ``T - r`` when ``r <= T``, else 0 (``pi_1``)."""
    r = operator.index(legs_remaining)
    if r < 1:
        raise InputError(f"legs_remaining must be >= 1, got {r}")
    return horizon - r if r <= horizon else 0


class Policy:
    """A non-stationary policy ``pi_1 .. pi_T`` over spline actions.

    Parameters
    ----------
    config : Config
        The config it was trained with; ``len(steps)`` must equal ``config.psdp.horizon`` and
        every step reads ``3 * config.lookahead`` features.
    steps : sequence of OneStepClassifier
        ``steps[t]`` is ``pi_{t+1}``.
    params : ndarray, shape (A, 3), optional
        The action parameters; default (and required value) ``ActionSet.from_config(
        config.actions).params``.
    training : dict, optional
        JSON-able training figures; by convention ``training["steps"][t]`` is
        :func:`step_figures` of step ``t``.  Stored normalised through JSON (tuples become
        lists), so it compares equal after a save/load round trip.
    written_by : str, optional
        The library version that wrote the file a policy was loaded from.

    Examples
    --------
    >>> import numpy as np
    >>> from slampilot import Config, OneStepClassifier, Policy
    >>> cfg = Config()
    >>> policy = Policy(cfg, [OneStepClassifier.constant(17, n_features=3)])
    >>> action, spline = policy.act(pose=np.array([5.0, 5.0, 0.3]),
    ...                             waypoints=np.array([[14.0, 9.0]]))
    >>> action, spline.shape
    (17, (2, 4))
    >>> Policy.from_bytes(policy.to_bytes()).act_batch(np.zeros((2, 3)),
    ...                                                np.ones((2, 1, 2))).tolist()
    [17, 17]
    """

    def __init__(self, config: Config, steps: Sequence[OneStepClassifier],
                 params: np.ndarray | None = None, training: dict | None = None,
                 written_by: str | None = None) -> None:
        if not isinstance(config, Config):
            raise InputError(f"policy: config must be a Config, got {type(config).__name__}")
        steps = tuple(steps)
        if not steps or not all(isinstance(s, OneStepClassifier) for s in steps):
            raise InputError("policy: steps must be a non-empty sequence of OneStepClassifier")
        if len(steps) != config.psdp.horizon:
            raise InputError(f"policy: {len(steps)} steps but psdp.horizon is "
                             f"{config.psdp.horizon}")
        expected = ActionSet.from_config(config.actions).params
        if params is None:
            params = expected
        params = np.asarray(params, dtype=np.float64)
        A = config.n_actions
        if params.shape != (A, 3):
            raise InputError(f"policy: action params must have shape ({A}, 3), "
                             f"got {params.shape}")
        if not np.allclose(params, expected, rtol=0.0, atol=1e-12):
            raise InputError("policy: action params do not match the config's actions")
        F = 3 * config.lookahead
        for t, s in enumerate(steps):
            if s.n_features != F:
                raise InputError(f"policy: step {t + 1} reads {s.n_features} features, the "
                                 f"config's lookahead {config.lookahead} gives {F}")
            if s.classes[0] < 0 or s.classes[-1] >= A:
                raise InputError(f"policy: step {t + 1} has labels outside 0..{A - 1}")
        training = {} if training is None else training
        if not isinstance(training, dict):
            raise InputError("policy: training figures must be a dict")
        self._config = config
        self._steps = steps
        self._params = frozen(params)
        self._training = normalised_json(training, "policy: training figures")
        self._written_by = written_by if isinstance(written_by, str) else None

    # -- properties -----------------------------------------------------------------------------
    @property
    def config(self) -> Config:
        return self._config

    @property
    def steps(self) -> tuple[OneStepClassifier, ...]:
        """``steps[t]`` is ``pi_{t+1}``."""
        return self._steps

    @property
    def params(self) -> np.ndarray:
        """Action parameters, shape (A, 3), read-only."""
        return self._params

    @property
    def training(self) -> dict[str, Any]:
        """The training figures (a copy)."""
        return json.loads(json.dumps(self._training))

    @property
    def horizon(self) -> int:
        return len(self._steps)

    @property
    def lookahead(self) -> int:
        """Waypoints ``k`` in the decision state."""
        return self._config.lookahead

    @property
    def n_actions(self) -> int:
        return int(self._params.shape[0])

    # -- which step -----------------------------------------------------------------------------
    def step_for_remaining(self, legs_remaining: int) -> int:
        """0-based step for a leg with ``legs_remaining`` legs to go, this one included:
        ``T - r`` (i.e. ``pi_{T-r+1}``) when ``r <= T``, else 0 (``pi_1``)."""
        return step_for_remaining(self.horizon, legs_remaining)

    def step_for_leg(self, leg_index: int, legs_total: int) -> int:
        """0-based step for leg ``leg_index`` (0-based) of a run of ``legs_total`` legs."""
        i, n = operator.index(leg_index), operator.index(legs_total)
        if not 0 <= i < n:
            raise InputError(f"leg_index must be in 0..{n - 1}, got {i}")
        return self.step_for_remaining(n - i)

    def _check_step(self, step: int) -> int:
        try:
            t = operator.index(step)
        except TypeError:
            raise InputError(f"step must be an integer, got {step!r}") from None
        if not 0 <= t < self.horizon:
            raise InputError(f"step must be in 0..{self.horizon - 1}, got {t}")
        return t

    # -- deciding -------------------------------------------------------------------------------
    def act(self, pose, waypoints, step: int = 0) -> tuple[int, np.ndarray]:
        """One decision.

        Parameters
        ----------
        pose : array_like, shape (3,)
            ``(x, y, theta)`` of the robot (the estimate the robot acts on).
        waypoints : array_like, shape (k, 2)
            The next ``k = config.lookahead`` waypoints, the leg's target first.
        step : int
            0-based step ``t`` (``pi_{t+1}``), see :meth:`step_for_leg`.

        Returns
        -------
        action : int
            Index into :attr:`params`.
        coef : ndarray, shape (2, 4)
            ``splines.coefficients(pose, waypoints[0], params[action])``.

        Raises
        ------
        InputError
            Wrong shapes, non-finite input or a step out of range.
        SlampilotError
            If the first waypoint is at the robot's position.
        """
        t = self._check_step(step)
        pose = np.asarray(pose, dtype=np.float64)
        wps = np.asarray(waypoints, dtype=np.float64)
        k = self.lookahead
        if pose.shape != (3,):
            raise InputError(f"act: pose must have shape (3,), got {pose.shape}")
        if wps.shape != (k, 2):
            raise InputError(f"act: waypoints must have shape ({k}, 2), got {wps.shape}")
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(wps))):
            raise InputError("act: pose and waypoints must be finite")
        # The compiled kernels directly: at one state the wrappers' checks and broadcasting
        # would cost more than the decision itself.
        # Contiguous, writable copies: one compiled signature for every caller.
        pose = np.array(pose, dtype=np.float64, order="C")
        wps = np.array(wps, dtype=np.float64, order="C")
        x = np.empty((1, 3 * k))
        features_into(pose[None], wps[None], x)
        clf = self._steps[t]
        idx = np.empty(1, dtype=np.int64)
        clf.predict_index_into(x, idx)
        a = int(clf.classes[idx[0]])
        coef = np.empty((1, 2, 4))
        if not coefficients_into(pose[None], wps[:1], self._params[a:a + 1].copy(), coef):
            raise SlampilotError("zero-length leg: the waypoint is at the robot's position")
        return a, coef[0]

    def act_batch(self, poses, waypoints, step: int = 0) -> np.ndarray:
        """Decisions for ``M`` states with the same step.

        Parameters
        ----------
        poses : array_like, shape (M, 3)
        waypoints : array_like, shape (M, k, 2)
        step : int

        Returns
        -------
        ndarray of int64, shape (M,)
            Action indices; ``act(poses[m], waypoints[m], step)[0] == result[m]`` wherever
            :meth:`act` decides.  At a zero-length leg (the waypoint at the robot's position)
            :meth:`act` raises, since it also builds the spline and there is none to build;
            this returns the index all the same (it builds no spline), which the engine drives
            as a leg already arrived.
        """
        t, X = self._batch_features(poses, waypoints, step, "act_batch")
        if X.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return self._steps[t].predict(X)

    def _batch_features(self, poses, waypoints, step, who: str) -> tuple[int, np.ndarray]:
        """The checked step and the features (M, 3 k) of ``M`` states."""
        t = self._check_step(step)
        poses = np.asarray(poses, dtype=np.float64)
        wps = np.asarray(waypoints, dtype=np.float64)
        k = self.lookahead
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise InputError(f"{who}: poses must have shape (M, 3), got {poses.shape}")
        M = poses.shape[0]
        if wps.shape != (M, k, 2):
            raise InputError(f"{who}: waypoints must have shape ({M}, {k}, 2), "
                             f"got {wps.shape}")
        if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(wps))):
            raise InputError(f"{who}: poses and waypoints must be finite")
        if M == 0:
            return t, np.zeros((0, 3 * k))
        return t, features(poses, wps)

    def votes_batch(self, poses, waypoints, step: int = 0) -> np.ndarray:
        """The one-vs-one votes of ``pi_{step+1}`` for every action at ``M`` states: its
        ranking of the actions, for a caller that must rule some out.

        The arguments are :meth:`act_batch`'s.  Returns (M, A) int64: votes per action, -1
        for the actions the classifier never predicts (not among its classes); the first
        action with the most votes is :meth:`act_batch`'s.
        """
        t, X = self._batch_features(poses, waypoints, step, "votes_batch")
        clf = self._steps[t]
        out = np.full((X.shape[0], self.n_actions), -1, dtype=np.int64)
        if X.shape[0]:
            out[:, clf.classes] = clf.votes(X)
        return out

    # -- description ----------------------------------------------------------------------------
    @property
    def written_by(self) -> str | None:
        """The library version that wrote the file this policy was loaded from (None if it
        was not loaded)."""
        return self._written_by

    def info(self) -> dict[str, Any]:
        """A JSON-able description: config, steps, label histograms, training figures."""
        from .policy_file import FORMAT_NAME, FORMAT_VERSION

        cfg = self._config
        tsteps = self._training.get("steps")
        steps = []
        for t, s in enumerate(self._steps):
            fig = tsteps[t] if isinstance(tsteps, list) and t < len(tsteps) else None
            fig = fig if isinstance(fig, dict) else {}
            steps.append({
                "step": t + 1,
                "kind": "constant" if s.is_constant else "svm",
                "classes": s.n_classes,
                "support_vectors": s.n_support_vectors,
                "gamma": s.gamma,
                "support_per_class": {str(int(c)): int(n)
                                      for c, n in zip(s.classes, s.n_support)},
                "samples": fig.get("samples"),
                "seconds": fig.get("seconds"),
                "label_counts": fig.get("label_counts"),
            })
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "library_version": self._written_by or __version__,
            "horizon": self.horizon,
            "lookahead": self.lookahead,
            "features": 3 * self.lookahead,
            "actions": self.n_actions,
            "svm": {"C": cfg.svm.C, "gamma": cfg.svm.gamma},
            "steps": steps,
            "training": self.training,
            "config": cfg.to_dict(),
        }

    # -- files (the format is in slampilot.learning.policy_file) ----------------------------------
    def to_bytes(self) -> bytes:
        """The file contents; the same policy always gives the same bytes."""
        from .policy_file import policy_to_bytes

        return policy_to_bytes(self)

    def save(self, path: str | Path) -> None:
        """Write the policy file atomically (readers see the old file or the whole new one)."""
        from .policy_file import save_policy

        save_policy(self, path)

    @classmethod
    def load(cls, path: str | Path) -> "Policy":
        """Read and verify a policy file; see
        :func:`~slampilot.learning.policy_file.load_policy`."""
        from .policy_file import load_policy

        return load_policy(path)

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "<bytes>") -> "Policy":
        """Parse the contents of a policy file; see :meth:`load`."""
        from .policy_file import policy_from_bytes

        return policy_from_bytes(data, source)
