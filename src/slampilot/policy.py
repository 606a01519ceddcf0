"""Learned policies: frozen SVM one-step classifiers and the non-stationary PSDP policy.

PSDP (paper sec. V) learns ``pi_1 .. pi_T``; each ``pi_t`` is a multi-class SVM (RBF kernel,
one-vs-one as libsvm does it) from state features (:func:`slampilot.mdp.features`) to one of
the ``A`` spline actions.  Training uses scikit-learn's ``SVC``; the fitted model is then frozen
into plain arrays (:class:`OneStepClassifier`) whose prediction reproduces ``SVC.predict``
(same pairwise votes, same tie-breaking) with a compiled kernel, so that deciding needs neither
scikit-learn nor pickle.

A :class:`Policy` is saved as one zip file holding ``policy.json`` (format, versions, config,
metadata, training figures and a SHA-256 manifest of every array) and ``.npy`` arrays written
without pickle.  :meth:`Policy.load` trusts nothing in the file: any defect raises
:class:`~slampilot.errors.PolicyFileError` with a one-line message.

Which ``pi_t`` drives which leg: with ``r`` legs remaining (counting the current one), the
leg is driven by ``pi_{T-r+1}`` when ``r <= T`` and by ``pi_1`` otherwise
(:meth:`Policy.step_for_leg`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import operator
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numba import njit

from . import __version__
from .config import Config, config_from_dict
from .errors import PolicyFileError, SlampilotError
from .fileio import atomic_write_bytes
from .mdp import features, features_into
from .splines import ActionSet, coefficients_into

FORMAT_NAME = "slampilot-policy"
FORMAT_VERSION = 1

_HEADER = "policy.json"
_STEP_ARRAYS = ("classes", "n_support", "support_vectors", "dual_coef", "intercept")
_F8 = np.dtype("<f8")
_I8 = np.dtype("<i8")
_ARRAY_DTYPES = {"classes": _I8, "n_support": _I8, "support_vectors": _F8, "dual_coef": _F8,
                 "intercept": _F8, "action_params": _F8}
# Fixed zip metadata so that the same policy always gives the same bytes.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_ZIP_MODE = 0o100644 << 16  # regular file, rw-r--r--
_MAX_HEADER_BYTES = 16 << 20
_NPY_HEADER_SLACK = 65536 + 16  # the largest .npy header numpy writes, plus magic/length


# ================================================================================================
# One-step classifier
# ================================================================================================

def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class OneStepClassifier:
    """A fitted RBF-kernel SVC, one-vs-one, frozen into arrays (libsvm's own layout).

    Support vectors are grouped by class, in the order of ``classes``.  For the class pair
    ``(i, j)``, ``i < j``, taken in the order ``(0,1), (0,2), .., (0,n-1), (1,2), ..`` (index
    ``p``), the decision value is::

        dec_p(x) = sum_{k in class i} dual_coef[j-1, k] K(x, sv_k)
                 + sum_{k in class j} dual_coef[i, k]   K(x, sv_k) + intercept[p]

    with ``K(x, s) = exp(-gamma |x - s|^2)``; ``dec_p > 0`` is a vote for class ``i``, anything
    else a vote for ``j``; the prediction is the class with most votes, the lowest index on
    ties.  This is libsvm's orientation (``intercept = -rho``): for two classes it is the
    negation of scikit-learn's public ``dual_coef_`` and ``intercept_``.

    A classifier trained on a single label is a constant: ``n = 1``, no support vectors.

    Parameters
    ----------
    classes : ndarray of int, shape (n,)
        Strictly increasing labels (action indices).
    n_support : ndarray of int, shape (n,)
        Support vectors per class; sums to ``L``.
    support_vectors : ndarray of float, shape (L, F)
    dual_coef : ndarray of float, shape (n - 1, L)
    intercept : ndarray of float, shape (n (n - 1) / 2,)
    gamma : float
        RBF width, > 0.
    n_features : int
        ``F``; kept separately so that a constant classifier still checks its input.
    """

    classes: np.ndarray
    n_support: np.ndarray
    support_vectors: np.ndarray
    dual_coef: np.ndarray
    intercept: np.ndarray
    gamma: float
    n_features: int

    def __post_init__(self) -> None:
        def setf(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        def as_int(name: str, a: Any) -> np.ndarray:
            a = np.asarray(a)
            if a.dtype.kind not in "iu":
                raise ValueError(f"classifier: {name} must be integers, got dtype {a.dtype}")
            return a.astype(_I8)

        def as_float(name: str, a: Any) -> np.ndarray:
            a = np.asarray(a)
            if a.dtype.kind not in "fiu":
                raise ValueError(f"classifier: {name} must be numbers, got dtype {a.dtype}")
            a = a.astype(_F8)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"classifier: {name} must be finite")
            return a

        classes = as_int("classes", self.classes)
        n_support = as_int("n_support", self.n_support)
        sv = as_float("support_vectors", self.support_vectors)
        coef = as_float("dual_coef", self.dual_coef)
        intercept = as_float("intercept", self.intercept)
        try:
            n_features = operator.index(self.n_features)
        except TypeError:
            raise ValueError("classifier: n_features must be an integer") from None
        gamma = self.gamma
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating, np.integer)):
            raise ValueError(f"classifier: gamma must be a number, got {gamma!r}")
        gamma = float(gamma)
        if not (math.isfinite(gamma) and gamma > 0):
            raise ValueError(f"classifier: gamma must be finite and > 0, got {gamma!r}")
        if n_features < 1:
            raise ValueError(f"classifier: n_features must be >= 1, got {n_features}")

        if classes.ndim != 1 or classes.size < 1:
            raise ValueError(f"classifier: classes must have shape (n,), n >= 1, "
                             f"got {classes.shape}")
        n = classes.size
        if n > 1 and not np.all(np.diff(classes) > 0):
            raise ValueError("classifier: classes must be strictly increasing")
        if n_support.shape != (n,):
            raise ValueError(f"classifier: n_support must have shape ({n},), got {n_support.shape}")
        if np.any(n_support < 0):
            raise ValueError("classifier: n_support must be >= 0")
        L = int(n_support.sum())
        if sv.ndim != 2 or sv.shape != (L, n_features):
            raise ValueError(f"classifier: support_vectors must have shape ({L}, {n_features}) "
                             f"(n_support sums to {L}), got {sv.shape}")
        if coef.shape != (n - 1, L):
            raise ValueError(f"classifier: dual_coef must have shape ({n - 1}, {L}), "
                             f"got {coef.shape}")
        if intercept.shape != (n * (n - 1) // 2,):
            raise ValueError(f"classifier: intercept must have shape ({n * (n - 1) // 2},), "
                             f"got {intercept.shape}")
        if n == 1 and L != 0:
            raise ValueError("classifier: a one-class (constant) classifier has no support vectors")

        setf("classes", _frozen(classes))
        setf("n_support", _frozen(n_support))
        setf("support_vectors", _frozen(sv))
        setf("dual_coef", _frozen(coef))
        setf("intercept", _frozen(intercept))
        setf("gamma", gamma)
        setf("n_features", n_features)
        # Layouts for the compiled kernel: features-major support vectors and SV-major
        # coefficients make its innermost loops contiguous (and so SIMD).
        setf("_svT", np.ascontiguousarray(sv.T))
        setf("_coefT", np.ascontiguousarray(coef.T))
        setf("_starts", np.concatenate([[0], np.cumsum(n_support)]).astype(np.int64))

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def constant(cls, label: int, n_features: int, gamma: float = 1.0) -> "OneStepClassifier":
        """The classifier that always answers ``label`` (training saw only that label)."""
        return cls(classes=np.array([operator.index(label)], dtype=_I8),
                   n_support=np.zeros(1, dtype=_I8),
                   support_vectors=np.zeros((0, n_features)), dual_coef=np.zeros((0, 0)),
                   intercept=np.zeros(0), gamma=gamma, n_features=n_features)

    @classmethod
    def from_svc(cls, svc) -> "OneStepClassifier":
        """Freeze a fitted ``sklearn.svm.SVC`` (or ``NuSVC``) with ``kernel="rbf"``.

        Raises
        ------
        ValueError
            If the model is not fitted, not RBF, was fitted on sparse input, has non-integer
            classes or uses ``break_ties=True`` with more than two classes (its prediction is
            then not the one-vs-one vote).
        """
        if getattr(svc, "kernel", None) != "rbf":
            raise ValueError("from_svc: kernel must be 'rbf', "
                             f"got {getattr(svc, 'kernel', None)!r}")
        if not hasattr(svc, "support_vectors_"):
            raise ValueError("from_svc: the SVC is not fitted")
        if getattr(svc, "_impl", "c_svc") not in ("c_svc", "nu_svc"):
            raise ValueError(f"from_svc: not a classifier ({svc._impl})")
        if getattr(svc, "_sparse", False):
            raise ValueError("from_svc: SVCs fitted on sparse input are not supported")
        classes = np.asarray(svc.classes_)
        if classes.dtype.kind not in "iu":
            if classes.dtype.kind != "f" or not np.all(classes == np.round(classes)):
                raise ValueError(f"from_svc: classes must be integers, got {classes[:5]!r}")
        n = classes.size
        if getattr(svc, "break_ties", False) and n > 2:
            raise ValueError("from_svc: break_ties=True predicts by OvR scores, not OvO votes")
        coef = np.array(svc.dual_coef_, dtype=np.float64)
        intercept = np.array(svc.intercept_, dtype=np.float64)
        if n == 2:
            # scikit-learn flips the public binary coefficients; undo it to libsvm's orientation
            # (the one its predict uses).
            coef, intercept = -coef, -intercept
        sv = np.asarray(svc.support_vectors_, dtype=np.float64)
        gamma = float(getattr(svc, "_gamma", svc.gamma))
        return cls(classes=classes.astype(_I8), n_support=np.asarray(svc.n_support_),
                   support_vectors=sv, dual_coef=coef, intercept=intercept, gamma=gamma,
                   n_features=sv.shape[1] if sv.ndim == 2 else int(svc.n_features_in_))

    @classmethod
    def fit(cls, X, y, C: float, gamma: float, **svc_options) -> "OneStepClassifier":
        """Fit ``SVC(kernel="rbf", C=C, gamma=gamma)`` and freeze it.

        Parameters
        ----------
        X : array_like, shape (N, F)
            Finite features.
        y : array_like of int, shape (N,)
            Labels (action indices).  A single distinct label gives a constant classifier
            (``SVC`` refuses to fit one class).
        C, gamma : float
        **svc_options
            Passed to ``SVC`` (e.g. ``cache_size``, ``tol``).
        """
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
            raise ValueError(f"fit: X must have shape (N, F) with N, F >= 1, got {X.shape}")
        if y.shape != (X.shape[0],):
            raise ValueError(f"fit: y must have shape ({X.shape[0]},), got {y.shape}")
        if y.dtype.kind not in "iu":
            raise ValueError(f"fit: y must be integer labels, got dtype {y.dtype}")
        if not np.all(np.isfinite(X)):
            raise ValueError("fit: X must be finite")
        labels = np.unique(y)
        if labels.size == 1:
            return cls.constant(int(labels[0]), X.shape[1], gamma)
        from sklearn.svm import SVC  # imported here: deciding and loading do not need it

        with warnings.catch_warnings():
            # Many distinct actions among few samples is normal here, not "a regression target".
            warnings.filterwarnings("ignore", message="The number of unique classes",
                                    category=UserWarning)
            svc = SVC(kernel="rbf", C=C, gamma=gamma, **svc_options).fit(X, y.astype(np.int64))
        return cls.from_svc(svc)

    # -- properties -----------------------------------------------------------------------------
    @property
    def n_classes(self) -> int:
        return int(self.classes.size)

    @property
    def n_support_vectors(self) -> int:
        return int(self.support_vectors.shape[0])

    @property
    def is_constant(self) -> bool:
        return self.classes.size == 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The defining arrays by name (see the class parameters)."""
        return {name: getattr(self, name) for name in _STEP_ARRAYS}

    def same_as(self, other: "OneStepClassifier") -> bool:
        """Exact equality of all arrays, ``gamma`` and ``n_features``."""
        return (isinstance(other, OneStepClassifier) and self.gamma == other.gamma
                and self.n_features == other.n_features
                and all(a.shape == b.shape and np.array_equal(a, b)
                        for a, b in zip(self.arrays().values(), other.arrays().values())))

    def __repr__(self) -> str:
        return (f"OneStepClassifier(classes={self.n_classes}, "
                f"support_vectors={self.n_support_vectors}, features={self.n_features}, "
                f"gamma={self.gamma:g})")

    # -- prediction -----------------------------------------------------------------------------
    def _check_X(self, X, who: str) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"{who}: X must have shape (M, {self.n_features}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{who}: X must be finite")
        return np.ascontiguousarray(X)

    def predict_index(self, X) -> np.ndarray:
        """Index into ``classes`` of the prediction for each row, shape (M,), int64."""
        X = self._check_X(X, "predict")
        if self.is_constant:
            return np.zeros(X.shape[0], dtype=np.int64)
        out = np.empty(X.shape[0], dtype=np.int64)
        _ovo_predict(X, self._svT, self._coefT, self.intercept, self._starts, self.gamma, out)
        return out

    def predict(self, X) -> np.ndarray:
        """Predicted labels, exactly as ``SVC.predict`` gives them.

        Parameters
        ----------
        X : array_like, shape (M, F)

        Returns
        -------
        ndarray of int64, shape (M,)

        Notes
        -----
        Votes and tie-breaking are libsvm's.  The floating-point decision values agree with
        libsvm's to rounding (libsvm sums the squared differences with BLAS ``ddot``, whose
        summation order is the BLAS library's), so a pair whose decision value is within about
        1e-12 of zero could in principle vote differently; with continuous features this does
        not happen in practice (none seen in the tests).
        """
        return self.classes[self.predict_index(X)]

    def decision_values(self, X) -> np.ndarray:
        """Pairwise decision values in libsvm's orientation (NumPy reference path).

        Parameters
        ----------
        X : array_like, shape (M, F)

        Returns
        -------
        ndarray, shape (M, n (n - 1) / 2)
            Pair order ``(0,1), (0,2), .., (n-2,n-1)``; > 0 votes for the first class.  For
            ``n > 2`` this is ``SVC(decision_function_shape="ovo").decision_function``; for
            ``n = 2`` its negation.
        """
        X = self._check_X(X, "decision_values")
        n = self.n_classes
        M = X.shape[0]
        if n == 1:
            return np.zeros((M, 0))
        i, j = np.triu_indices(n, 1)
        out = np.empty((M, i.size))
        chunk = max(1, (1 << 22) // (n * n + self.n_support_vectors * self.n_features))
        for m0 in range(0, M, chunk):  # bounded memory: G is (chunk, n, n - 1)
            x = X[m0:m0 + chunk]
            d2 = ((x[:, None, :] - self.support_vectors[None, :, :]) ** 2).sum(axis=-1)
            K = np.exp(-self.gamma * d2)  # (chunk, L)
            G = np.empty((x.shape[0], n, n - 1))
            for c in range(n):  # per-class partial sums, each a small matrix product
                s, e = self._starts[c], self._starts[c + 1]
                G[:, c, :] = K[:, s:e] @ self._coefT[s:e]
            out[m0:m0 + chunk] = G[:, i, j - 1] + G[:, j, i] + self.intercept
        return out


@njit(cache=True)
def _ovo_predict(X, svT, coefT, intercept, starts, gamma, out):
    """libsvm's one-vs-one vote for each row of ``X`` (M, F) into ``out`` (M,) (class index).

    ``svT`` (F, L), ``coefT`` (L, n-1), ``intercept`` (P,), ``starts`` (n+1,).  Per state: the
    RBF kernel row, then per class ``c`` the partial sums ``G[c, r] = sum_{k in c} coefT[k, r]
    K[k]`` (each pair involving ``c`` needs exactly one of them, so no work is wasted: the cost
    is libsvm's, L (n-1) multiply-adds), then the pairwise votes.
    """
    M, F = X.shape
    L = svT.shape[1]
    n = starts.shape[0] - 1
    R = n - 1
    K = np.empty(L)
    G = np.empty((n, R))
    votes = np.empty(n, dtype=np.int64)
    for m in range(M):
        for k in range(L):
            K[k] = 0.0
        # |x - s|^2 from the differences, as libsvm does (no cancellation near s); the loop
        # over support vectors is innermost so that it runs in SIMD lanes.
        for f in range(F):
            xf = X[m, f]
            for k in range(L):
                d = xf - svT[f, k]
                K[k] += d * d
        for k in range(L):
            K[k] = math.exp(-gamma * K[k])
        for c in range(n):
            g = G[c]
            for r in range(R):
                g[r] = 0.0
            k = starts[c]
            e = starts[c + 1]
            # Four support vectors per sweep of g: a quarter of the loads and stores of g;
            # left-to-right addition keeps the summation order of one-at-a-time.
            while k + 4 <= e:
                k1, k2, k3, k4 = K[k], K[k + 1], K[k + 2], K[k + 3]
                c1, c2, c3, c4 = coefT[k], coefT[k + 1], coefT[k + 2], coefT[k + 3]
                for r in range(R):
                    g[r] = g[r] + c1[r] * k1 + c2[r] * k2 + c3[r] * k3 + c4[r] * k4
                k += 4
            while k < e:
                kv = K[k]
                ck = coefT[k]
                for r in range(R):
                    g[r] += ck[r] * kv
                k += 1
        for i in range(n):
            votes[i] = 0
        p = 0
        for i in range(n):
            wins = 0
            for j in range(i + 1, n):
                # Branch-free: the sign is a coin flip across pairs, a branch mispredicts.
                s = 1 if G[i, j - 1] + G[j, i] + intercept[p] > 0.0 else 0
                wins += s
                votes[j] += 1 - s
                p += 1
            votes[i] += wins
        best = 0
        for i in range(1, n):
            if votes[i] > votes[best]:  # strict: ties keep the lowest index, as libsvm
                best = i
        out[m] = best


# ================================================================================================
# Policy
# ================================================================================================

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
    vals, counts = np.unique(labels, return_counts=True)
    return {"samples": int(labels.size),
            "label_counts": {str(int(v)): int(c) for v, c in zip(vals, counts)},
            "seconds": float(seconds), **extra}


def _normalise_json(obj: Any, what: str) -> Any:
    try:
        text = json.dumps(obj, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be JSON-able (finite numbers, str keys): {exc}") from None
    return json.loads(text)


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
    """

    def __init__(self, config: Config, steps: Sequence[OneStepClassifier],
                 params: np.ndarray | None = None, training: dict | None = None) -> None:
        if not isinstance(config, Config):
            raise ValueError(f"policy: config must be a Config, got {type(config).__name__}")
        steps = tuple(steps)
        if not steps or not all(isinstance(s, OneStepClassifier) for s in steps):
            raise ValueError("policy: steps must be a non-empty sequence of OneStepClassifier")
        if len(steps) != config.psdp.horizon:
            raise ValueError(f"policy: {len(steps)} steps but psdp.horizon is "
                             f"{config.psdp.horizon}")
        expected = ActionSet.from_config(config.actions).params
        if params is None:
            params = expected
        params = np.asarray(params, dtype=np.float64)
        A = config.n_actions
        if params.shape != (A, 3):
            raise ValueError(f"policy: action params must have shape ({A}, 3), "
                             f"got {params.shape}")
        if not np.allclose(params, expected, rtol=0.0, atol=1e-12):
            raise ValueError("policy: action params do not match the config's actions")
        F = 3 * config.lookahead
        for t, s in enumerate(steps):
            if s.n_features != F:
                raise ValueError(f"policy: step {t + 1} reads {s.n_features} features, the "
                                 f"config's lookahead {config.lookahead} gives {F}")
            if s.classes[0] < 0 or s.classes[-1] >= A:
                raise ValueError(f"policy: step {t + 1} has labels outside 0..{A - 1}")
        training = {} if training is None else training
        if not isinstance(training, dict):
            raise ValueError("policy: training figures must be a dict")
        self._config = config
        self._steps = steps
        self._params = _frozen(params)
        self._training = _normalise_json(training, "policy: training figures")
        self._written_by: str | None = None  # the library version that wrote a loaded file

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
        r = operator.index(legs_remaining)
        if r < 1:
            raise ValueError(f"legs_remaining must be >= 1, got {r}")
        return self.horizon - r if r <= self.horizon else 0

    def step_for_leg(self, leg_index: int, legs_total: int) -> int:
        """0-based step for leg ``leg_index`` (0-based) of a run of ``legs_total`` legs."""
        i, n = operator.index(leg_index), operator.index(legs_total)
        if not 0 <= i < n:
            raise ValueError(f"leg_index must be in 0..{n - 1}, got {i}")
        return self.step_for_remaining(n - i)

    def _check_step(self, step: int) -> int:
        try:
            t = operator.index(step)
        except TypeError:
            raise ValueError(f"step must be an integer, got {step!r}") from None
        if not 0 <= t < self.horizon:
            raise ValueError(f"step must be in 0..{self.horizon - 1}, got {t}")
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
        ValueError
            Wrong shapes, non-finite input or a step out of range.
        SlampilotError
            If the first waypoint is at the robot's position.
        """
        t = self._check_step(step)
        pose = np.asarray(pose, dtype=np.float64)
        wps = np.asarray(waypoints, dtype=np.float64)
        k = self.lookahead
        if pose.shape != (3,):
            raise ValueError(f"act: pose must have shape (3,), got {pose.shape}")
        if wps.shape != (k, 2):
            raise ValueError(f"act: waypoints must have shape ({k}, 2), got {wps.shape}")
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(wps))):
            raise ValueError("act: pose and waypoints must be finite")
        # The compiled kernels directly: at one state the wrappers' checks and broadcasting
        # would cost more than the decision itself.
        # Contiguous, writable copies: one compiled signature for every caller.
        pose = np.array(pose, dtype=np.float64, order="C")
        wps = np.array(wps, dtype=np.float64, order="C")
        x = np.empty((1, 3 * k))
        features_into(pose[None], wps[None], x)
        clf = self._steps[t]
        if clf.is_constant:
            a = int(clf.classes[0])
        else:
            idx = np.empty(1, dtype=np.int64)
            _ovo_predict(x, clf._svT, clf._coefT, clf.intercept, clf._starts, clf.gamma, idx)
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
            Action indices; ``act(poses[m], waypoints[m], step)[0] == result[m]``.
        """
        t = self._check_step(step)
        poses = np.asarray(poses, dtype=np.float64)
        wps = np.asarray(waypoints, dtype=np.float64)
        k = self.lookahead
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"act_batch: poses must have shape (M, 3), got {poses.shape}")
        M = poses.shape[0]
        if wps.shape != (M, k, 2):
            raise ValueError(f"act_batch: waypoints must have shape ({M}, {k}, 2), "
                             f"got {wps.shape}")
        if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(wps))):
            raise ValueError("act_batch: poses and waypoints must be finite")
        if M == 0:
            return np.zeros(0, dtype=np.int64)
        return self._steps[t].predict(features(poses, wps))

    # -- description ----------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """A JSON-able description: config, steps, label histograms, training figures."""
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

    def format_info(self, config: bool = True, top: int = 5) -> str:
        """:meth:`info` as text; ``top`` most frequent training labels per step."""
        d = self.info()
        lines = [f"{FORMAT_NAME} format {d['format_version']} "
                 f"(written by slampilot {d['library_version']})",
                 f"horizon T = {d['horizon']}, lookahead {d['lookahead']} waypoints "
                 f"({d['features']} features), {d['actions']} actions",
                 f"svm: C = {d['svm']['C']:g}, gamma = {d['svm']['gamma']:g}",
                 "",
                 f"{'step':<6}{'kind':<10}{'classes':>8}{'SVs':>8}{'samples':>9}{'seconds':>10}"
                 f"  top labels (count)"]
        for s in d["steps"]:
            counts = s["label_counts"] or {}
            try:
                ranked = sorted(counts.items(), key=lambda kv: (-int(kv[1]), int(kv[0])))
                top_txt = ", ".join(f"{a} ({n})" for a, n in ranked[:top])
            except (TypeError, ValueError):
                top_txt = "?"
            samples = "-" if s["samples"] is None else str(s["samples"])
            secs = s["seconds"]
            secs = f"{secs:.2f}" if isinstance(secs, (int, float)) else "-"
            lines.append(f"{'pi_' + str(s['step']):<6}{s['kind']:<10}{s['classes']:>8}"
                         f"{s['support_vectors']:>8}{samples:>9}{secs:>10}  {top_txt or '-'}")
        others = {k: v for k, v in d["training"].items() if k != "steps"}
        if others:
            lines.append("")
            lines.append("training: " + json.dumps(others, sort_keys=True))
        if config:
            lines.append("")
            lines.append("config:")
            lines.extend("  " + ln if ln else "" for ln in self._config.to_toml().splitlines())
        return "\n".join(lines) + "\n"

    # -- saving ---------------------------------------------------------------------------------
    def _members(self) -> list[tuple[str, np.ndarray]]:
        out = [("action_params.npy", self._params)]
        for t, s in enumerate(self._steps):
            for name in _STEP_ARRAYS:
                out.append((f"steps/{t}/{name}.npy", getattr(s, name)))
        return out

    def to_bytes(self) -> bytes:
        """The file contents; the same policy always gives the same bytes."""
        blobs: list[tuple[str, bytes]] = []
        manifest: dict[str, Any] = {}
        for name, arr in self._members():
            kind = name.rsplit("/", 1)[-1][:-4]
            arr = np.ascontiguousarray(arr, dtype=_ARRAY_DTYPES[kind])
            buf = io.BytesIO()
            np.save(buf, arr, allow_pickle=False)
            raw = buf.getvalue()
            blobs.append((name, raw))
            manifest[name] = {"sha256": hashlib.sha256(raw).hexdigest(),
                              "dtype": arr.dtype.str, "shape": list(arr.shape)}
        header = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "library_version": __version__,
            "config": self._config.to_dict(),
            "horizon": self.horizon,
            "lookahead": self.lookahead,
            "action_params_shape": list(self._params.shape),
            "steps": [{"step": t + 1, "kind": "constant" if s.is_constant else "svm",
                       "n_classes": s.n_classes, "n_support_vectors": s.n_support_vectors,
                       "n_features": s.n_features, "gamma": s.gamma}
                      for t, s in enumerate(self._steps)],
            "training": self._training,
            "arrays": manifest,
        }
        text = json.dumps(header, sort_keys=True, indent=1, allow_nan=False) + "\n"
        out = io.BytesIO()
        # Stored, not deflated: the bytes then depend on nothing but the content (no zlib
        # version), and reading can bound every member by the archive's own size.
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as zf:
            for name, raw in [(_HEADER, text.encode("utf-8"))] + blobs:
                zi = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
                zi.compress_type = zipfile.ZIP_STORED
                zi.create_system = 3  # the default depends on the platform
                zi.external_attr = _ZIP_MODE
                zf.writestr(zi, raw)
        return out.getvalue()

    def save(self, path: str | Path) -> None:
        """Write the policy file atomically (readers see the old file or the whole new one)."""
        atomic_write_bytes(path, self.to_bytes())

    # -- loading --------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> "Policy":
        """Read and verify a policy file.

        Raises
        ------
        PolicyFileError
            Missing or unreadable file, not a zip, truncated, tampered with (SHA-256 or CRC
            mismatch), foreign, another format version, pickled/object arrays, or arrays and
            metadata that do not fit together.
        """
        p = Path(path)
        try:
            data = p.read_bytes()
        except OSError as exc:
            raise PolicyFileError(f"policy file {p}: cannot read ({exc.strerror or exc})") from None
        return cls.from_bytes(data, source=str(p))

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "<bytes>") -> "Policy":
        """Parse the contents of a policy file; see :meth:`load`."""
        try:
            return _parse(cls, bytes(data))
        except PolicyFileError as exc:
            raise PolicyFileError(_one_line(f"policy file {source}: {exc}")) from None
        except Exception as exc:  # noqa: BLE001 - a bad file must never escape as a traceback
            raise PolicyFileError(_one_line(
                f"policy file {source}: malformed ({type(exc).__name__}: {exc})")) from None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _bad(msg: str) -> PolicyFileError:
    return PolicyFileError(msg)


def _parse(cls, data: bytes) -> Policy:
    if not data.startswith(b"PK\x03\x04"):
        raise _bad("not a slampilot policy file (not a zip archive)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as exc:
        raise _bad(f"not a readable zip archive, truncated or corrupt ({exc})") from None
    with zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        if len(set(names)) != len(names):
            raise _bad("duplicate members in the archive")
        if _HEADER not in names:
            raise _bad(f"not a slampilot policy file (no {_HEADER})")

        def read(name: str, limit: int) -> bytes:
            info = zf.getinfo(name)
            if info.compress_type != zipfile.ZIP_STORED:
                raise _bad(f"member {name}: compressed members are not accepted")
            if info.file_size > limit or info.file_size > len(data):
                raise _bad(f"member {name}: larger than its declared contents")
            try:
                return zf.read(name)
            except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
                raise _bad(f"member {name}: corrupt ({exc})") from None

        try:
            header = json.loads(read(_HEADER, _MAX_HEADER_BYTES).decode("utf-8"),
                                parse_constant=_reject_constant)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise _bad(f"{_HEADER} is not valid JSON ({exc})") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise _bad("not a slampilot policy file (foreign format)")
        version = header.get("format_version")
        if type(version) is not int or version != FORMAT_VERSION:
            raise _bad(f"format version {version!r} is not supported "
                       f"(this slampilot {__version__} reads version {FORMAT_VERSION})")

        cfg_dict = _field(header, "config", dict)
        try:
            cfg = config_from_dict(cfg_dict)
        except SlampilotError as exc:
            raise _bad(f"stored config is invalid: {exc}") from None
        steps_meta = _field(header, "steps", list)
        T = len(steps_meta)
        if T != cfg.psdp.horizon or _field(header, "horizon", int) != T:
            raise _bad(f"{T} steps stored but psdp.horizon is {cfg.psdp.horizon}")
        if _field(header, "lookahead", int) != cfg.lookahead:
            raise _bad("stored lookahead does not match the config")
        training = _field(header, "training", dict)
        manifest = _field(header, "arrays", dict)

        expected = ["action_params.npy"] + [f"steps/{t}/{a}.npy" for t in range(T)
                                            for a in _STEP_ARRAYS]
        if set(manifest) != set(expected):
            raise _bad("the array manifest does not list the expected members")
        extra = sorted(set(names) - set(expected) - {_HEADER})
        missing = sorted(set(expected) - set(names))
        if extra:
            raise _bad(f"unexpected member(s): {', '.join(extra[:3])}")
        if missing:
            raise _bad(f"missing member(s): {', '.join(missing[:3])}")

        arrays = {name: _read_array(name, manifest[name], read) for name in expected}

    params = arrays["action_params.npy"]
    if list(params.shape) != _field(header, "action_params_shape", list):
        raise _bad("action_params shape does not match its metadata")
    steps = []
    for t, meta in enumerate(steps_meta):
        if not isinstance(meta, dict):
            raise _bad(f"step {t + 1}: metadata is not an object")
        kw = {a: arrays[f"steps/{t}/{a}.npy"] for a in _STEP_ARRAYS}
        try:
            clf = OneStepClassifier(**kw, gamma=_field(meta, "gamma", float),
                                    n_features=_field(meta, "n_features", int))
        except ValueError as exc:
            raise _bad(f"step {t + 1}: {exc}") from None
        kind = "constant" if clf.is_constant else "svm"
        if (meta.get("kind") != kind or meta.get("n_classes") != clf.n_classes
                or meta.get("n_support_vectors") != clf.n_support_vectors
                or meta.get("step") != t + 1):
            raise _bad(f"step {t + 1}: metadata does not match its arrays")
        steps.append(clf)
    try:
        policy = cls(cfg, steps, params=params, training=training)
    except ValueError as exc:
        raise _bad(str(exc)) from None
    lib = header.get("library_version")
    policy._written_by = lib if isinstance(lib, str) else None
    return policy


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} in JSON")


def _field(d: dict, key: str, kind: type):
    v = d.get(key)
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool) if kind is float
          else type(v) is int if kind is int else isinstance(v, kind))
    if not ok:
        raise _bad(f"metadata field {key!r} is missing or not a{'n' if kind is int else ''} "
                   f"{kind.__name__}")
    return float(v) if kind is float else v


def _read_array(name: str, entry: Any, read) -> np.ndarray:
    kind = name.rsplit("/", 1)[-1][:-4]
    want = _ARRAY_DTYPES[kind]
    if not isinstance(entry, dict):
        raise _bad(f"member {name}: manifest entry is not an object")
    sha, dtype, shape = entry.get("sha256"), entry.get("dtype"), entry.get("shape")
    if not (isinstance(sha, str) and isinstance(dtype, str) and isinstance(shape, list)
            and all(type(s) is int and s >= 0 for s in shape)):
        raise _bad(f"member {name}: malformed manifest entry")
    if dtype != want.str:
        raise _bad(f"member {name}: dtype {dtype} is not {want.str}")
    nbytes = want.itemsize * math.prod(shape)
    raw = read(name, nbytes + _NPY_HEADER_SLACK)
    if hashlib.sha256(raw).hexdigest() != sha:
        raise _bad(f"member {name}: SHA-256 does not match the manifest (tampered or corrupt)")
    if not raw.startswith(b"\x93NUMPY"):
        raise _bad(f"member {name}: not a .npy array")
    try:
        arr = np.load(io.BytesIO(raw), allow_pickle=False)
    except ValueError as exc:  # object arrays need pickle, which is refused
        raise _bad(f"member {name}: not a plain numeric array ({exc})") from None
    if not isinstance(arr, np.ndarray) or arr.dtype != want or list(arr.shape) != shape:
        raise _bad(f"member {name}: dtype/shape do not match the manifest")
    return np.ascontiguousarray(arr)


__all__ = ["OneStepClassifier", "Policy", "step_figures", "FORMAT_NAME", "FORMAT_VERSION"]
