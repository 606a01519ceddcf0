"""One-step classifiers: an RBF-kernel SVC (libsvm one-vs-one) frozen into plain arrays.

Training uses scikit-learn's ``SVC``; the fitted model is then frozen into arrays
(:class:`OneStepClassifier`) whose prediction reproduces ``SVC.predict`` (same pairwise votes,
same tie-breaking) with a compiled kernel, so that deciding needs neither scikit-learn nor
pickle.  The arrays are the classifier's one serialised form: policy files
(:mod:`slampilot.learning.policy_file`) and training checkpoints
(:mod:`slampilot.learning.checkpoint`) both store :meth:`OneStepClassifier.to_arrays`.
"""

from __future__ import annotations

import math
import operator
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jitcache import njit
from ..checks import is_integer
from ..errors import InputError

ARRAY_NAMES = ("classes", "n_support", "support_vectors", "dual_coef", "intercept")
"""The defining arrays of a classifier, in the order files store them."""
F8 = np.dtype("<f8")
I8 = np.dtype("<i8")
ARRAY_DTYPES = {"classes": I8, "n_support": I8, "support_vectors": F8, "dual_coef": F8,
                "intercept": F8}
"""The stored dtype of each array (little-endian, whatever the machine)."""


def frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def kernel_layouts(support_vectors, dual_coef, n_support):
    """The arrays :func:`ovo_predict` reads, from a classifier's public ones: features-major
    support vectors and SV-major coefficients (its innermost loops then run along contiguous
    memory, and so in SIMD) and each class's first support vector.

    All three read-only: a two-class classifier's transposed coefficients are a view of its
    frozen ``dual_coef`` (a (L, 1) array is already contiguous) and a larger one's a new array,
    and numba compiles :func:`ovo_predict` once for each pattern of writable flags (a second
    compile on a fresh kernel cache).

    Returns
    -------
    svT : (F, L), coefT : (L, C - 1), starts : (C + 1,) int64
    """
    return (frozen(np.asarray(support_vectors).T), frozen(np.asarray(dual_coef).T),
            frozen(np.concatenate([[0], np.cumsum(n_support)]).astype(np.int64)))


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
                raise InputError(f"classifier: {name} must be integers, got dtype {a.dtype}")
            return a.astype(I8)

        def as_float(name: str, a: Any) -> np.ndarray:
            a = np.asarray(a)
            if a.dtype.kind not in "fiu":
                raise InputError(f"classifier: {name} must be numbers, got dtype {a.dtype}")
            a = a.astype(F8)
            if not np.all(np.isfinite(a)):
                raise InputError(f"classifier: {name} must be finite")
            return a

        classes = as_int("classes", self.classes)
        n_support = as_int("n_support", self.n_support)
        sv = as_float("support_vectors", self.support_vectors)
        coef = as_float("dual_coef", self.dual_coef)
        intercept = as_float("intercept", self.intercept)
        if not is_integer(self.n_features):
            raise InputError("classifier: n_features must be an integer")
        n_features = operator.index(self.n_features)
        gamma = self.gamma
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating, np.integer)):
            raise InputError(f"classifier: gamma must be a number, got {gamma!r}")
        gamma = float(gamma)
        if not (math.isfinite(gamma) and gamma > 0):
            raise InputError(f"classifier: gamma must be finite and > 0, got {gamma!r}")
        if n_features < 1:
            raise InputError(f"classifier: n_features must be >= 1, got {n_features}")

        if classes.ndim != 1 or classes.size < 1:
            raise InputError(f"classifier: classes must have shape (n,), n >= 1, "
                             f"got {classes.shape}")
        n = classes.size
        if n > 1 and not np.all(np.diff(classes) > 0):
            raise InputError("classifier: classes must be strictly increasing")
        if n_support.shape != (n,):
            raise InputError(f"classifier: n_support must have shape ({n},), got {n_support.shape}")
        if np.any(n_support < 0):
            raise InputError("classifier: n_support must be >= 0")
        L = int(n_support.sum())
        if sv.ndim != 2 or sv.shape != (L, n_features):
            raise InputError(f"classifier: support_vectors must have shape ({L}, {n_features}) "
                             f"(n_support sums to {L}), got {sv.shape}")
        if coef.shape != (n - 1, L):
            raise InputError(f"classifier: dual_coef must have shape ({n - 1}, {L}), "
                             f"got {coef.shape}")
        if intercept.shape != (n * (n - 1) // 2,):
            raise InputError(f"classifier: intercept must have shape ({n * (n - 1) // 2},), "
                             f"got {intercept.shape}")
        if n == 1 and L != 0:
            raise InputError("classifier: a one-class (constant) classifier has no support vectors")

        setf("classes", frozen(classes))
        setf("n_support", frozen(n_support))
        setf("support_vectors", frozen(sv))
        setf("dual_coef", frozen(coef))
        setf("intercept", frozen(intercept))
        setf("gamma", gamma)
        setf("n_features", n_features)
        svT, coefT, starts = kernel_layouts(sv, coef, n_support)
        setf("_svT", svT)
        setf("_coefT", coefT)
        setf("_starts", starts)

    def __setstate__(self, state: dict) -> None:
        # An unpickled or deep-copied classifier (scikit-learn's estimator checks pickle one)
        # gets writable arrays back: frozen again, as __post_init__ leaves them, or the vote
        # would be compiled once more for their type.
        for name, value in state.items():
            object.__setattr__(self, name,
                               frozen(value) if isinstance(value, np.ndarray) else value)

    # -- construction ---------------------------------------------------------------------------
    @classmethod
    def constant(cls, label: int, n_features: int, gamma: float = 1.0) -> "OneStepClassifier":
        """The classifier that always answers ``label`` (training saw only that label)."""
        if not is_integer(label):
            raise InputError(f"constant: label must be a whole number, got {label!r}")
        if not is_integer(n_features) or n_features < 1:
            raise InputError(f"constant: n_features must be a whole number >= 1, got "
                             f"{n_features!r}")
        return cls(classes=np.array([operator.index(label)], dtype=I8),
                   n_support=np.zeros(1, dtype=I8),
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
            raise InputError("from_svc: kernel must be 'rbf', "
                             f"got {getattr(svc, 'kernel', None)!r}")
        if not hasattr(svc, "support_vectors_"):
            raise InputError("from_svc: the SVC is not fitted")
        if getattr(svc, "_impl", "c_svc") not in ("c_svc", "nu_svc"):
            raise InputError(f"from_svc: not a classifier ({svc._impl})")
        if getattr(svc, "_sparse", False):
            raise InputError("from_svc: SVCs fitted on sparse input are not supported")
        classes = np.asarray(svc.classes_)
        if classes.dtype.kind not in "iu":
            if classes.dtype.kind != "f" or not np.all(classes == np.round(classes)):
                raise InputError(f"from_svc: classes must be integers, got {classes[:5]!r}")
        n = classes.size
        if getattr(svc, "break_ties", False) and n > 2:
            raise InputError("from_svc: break_ties=True predicts by OvR scores, not OvO votes")
        coef = np.array(svc.dual_coef_, dtype=np.float64)
        intercept = np.array(svc.intercept_, dtype=np.float64)
        if n == 2:
            # scikit-learn flips the public binary coefficients; undo it to libsvm's orientation
            # (the one its predict uses).
            coef, intercept = -coef, -intercept
        sv = np.asarray(svc.support_vectors_, dtype=np.float64)
        gamma = float(getattr(svc, "_gamma", svc.gamma))
        return cls(classes=classes.astype(I8), n_support=np.asarray(svc.n_support_),
                   support_vectors=sv, dual_coef=coef, intercept=intercept, gamma=gamma,
                   n_features=sv.shape[1] if sv.ndim == 2 else int(svc.n_features_in_))

    @classmethod
    def fit(cls, X, y, C: float, gamma: float, sample_weight=None,
            **svc_options) -> "OneStepClassifier":
        """Fit ``SVC(kernel="rbf", C=C, gamma=gamma)`` and freeze it.

        Parameters
        ----------
        X : array_like, shape (N, F)
            Finite features.
        y : array_like of int, shape (N,)
            Labels (action indices).  A single distinct label gives a constant classifier
            (``SVC`` refuses to fit one class).
        C, gamma : float
        sample_weight : array_like, shape (N,), optional
            Per-sample weights (``C`` is scaled by them), e.g. a state's regret.
        **svc_options
            Passed to ``SVC`` (e.g. ``cache_size``, ``tol``).
        """
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
            raise InputError(f"fit: X must have shape (N, F) with N, F >= 1, got {X.shape}")
        if y.shape != (X.shape[0],):
            raise InputError(f"fit: y must have shape ({X.shape[0]},), got {y.shape}")
        if y.dtype.kind not in "iu":
            raise InputError(f"fit: y must be integer labels, got dtype {y.dtype}")
        if not np.all(np.isfinite(X)):
            raise InputError("fit: X must be finite")
        for name, v in (("C", C), ("gamma", gamma)):
            # Checked here, also for one label (which SVC never sees): True is not a C.
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                     np.floating)) \
                    or not (math.isfinite(v) and v > 0):
                raise InputError(f"fit: {name} must be a finite number > 0, got {v!r}")
        if sample_weight is not None:
            w = np.asarray(sample_weight, dtype=np.float64)
            if w.shape != (X.shape[0],) or not np.all(np.isfinite(w)) or np.any(w < 0) \
                    or not np.any(w > 0):
                raise InputError(f"fit: sample_weight must be ({X.shape[0]},) finite weights "
                                 f">= 0, not all zero")
            sample_weight = w
        labels = np.unique(y)
        if labels.size == 1:
            return cls.constant(int(labels[0]), X.shape[1], gamma)
        from sklearn.svm import SVC  # imported here: deciding and loading do not need it

        with warnings.catch_warnings():
            # Many distinct actions among few samples is normal here, not "a regression target".
            warnings.filterwarnings("ignore", message="The number of unique classes",
                                    category=UserWarning)
            svc = SVC(kernel="rbf", C=C, gamma=gamma, **svc_options).fit(
                X, y.astype(np.int64), sample_weight=sample_weight)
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
        return {name: getattr(self, name) for name in ARRAY_NAMES}

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything that defines the classifier as arrays: :meth:`arrays` plus 0-d
        ``gamma`` and ``n_features``; :meth:`from_arrays` inverts it."""
        out = dict(self.arrays())
        out["gamma"] = np.array(self.gamma)
        out["n_features"] = np.array(self.n_features)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> "OneStepClassifier":
        """The classifier of :meth:`to_arrays` (validated; extra keys are ignored).

        Raises
        ------
        ValueError
            A missing key or arrays that do not fit together.
        """
        missing = [k for k in ARRAY_NAMES + ("gamma", "n_features") if k not in arrays]
        if missing:
            raise InputError(f"classifier: missing array(s) {', '.join(missing)}")
        gamma, n_features = np.asarray(arrays["gamma"]), np.asarray(arrays["n_features"])
        if gamma.shape != () or n_features.shape != () or n_features.dtype.kind not in "iu":
            raise InputError("classifier: gamma and n_features must be scalars")
        return cls(**{k: arrays[k] for k in ARRAY_NAMES}, gamma=float(gamma),
                   n_features=int(n_features))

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
            raise InputError(f"{who}: X must have shape (M, {self.n_features}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise InputError(f"{who}: X must be finite")
        # Writable, as every caller's: numba types a read-only X apart (a second compile).
        return np.require(X, np.float64, "CW")

    def predict_index(self, X) -> np.ndarray:
        """Index into ``classes`` of the prediction for each row, shape (M,), int64."""
        X = self._check_X(X, "predict")
        if self.is_constant:
            return np.zeros(X.shape[0], dtype=np.int64)
        out = np.empty(X.shape[0], dtype=np.int64)
        self.predict_index_into(X, out)
        return out

    def predict_index_into(self, X: np.ndarray, out: np.ndarray) -> None:
        """:meth:`predict_index` into ``out`` (M,) int64 without checking ``X``, which must be a
        C-contiguous float64 (M, n_features) array of finite numbers (the one-state path of
        :meth:`~slampilot.learning.policy.Policy.act`, where checks would cost more than the
        decision)."""
        if self.is_constant:
            out[:] = 0
        else:
            ovo_predict(X, self._svT, self._coefT, self.intercept, self._starts, self.gamma, out)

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

    def votes(self, X) -> np.ndarray:
        """libsvm's one-vs-one votes of every class for each row (NumPy reference path).

        Parameters
        ----------
        X : array_like, shape (M, F)

        Returns
        -------
        ndarray of int64, shape (M, n_classes)
            The first class with the most votes is :meth:`predict_index`'s (libsvm breaks ties
            by the lowest index); the others rank the policy's alternatives.
        """
        X = self._check_X(X, "votes")
        n = self.n_classes
        out = np.zeros((X.shape[0], n), dtype=np.int64)
        if n == 1:
            out[:, 0] = 1
            return out
        i, j = np.triu_indices(n, 1)
        first = self.decision_values(X) > 0.0  # libsvm's orientation: a vote for class i
        np.add.at(out, (slice(None), i), first.astype(np.int64))
        np.add.at(out, (slice(None), j), (~first).astype(np.int64))
        return out


LANES = 4
"""States decided together by :func:`ovo_predict`: the dual coefficients (``L x (n - 1)``, 1.2 MB
for a 1000-support-vector, 153-class step, far larger than L1) are streamed once per four
states instead of once per state."""


@njit(cache=True)
def ovo_predict(X, svT, coefT, intercept, starts, gamma, out):
    """libsvm's one-vs-one vote for each row of ``X`` (M, F) into ``out`` (M,) (class index).

    ``svT`` (F, L), ``coefT`` (L, n-1), ``intercept`` (P,), ``starts`` (n+1,).  Per state: the
    RBF kernel row, then per class ``c`` the partial sums ``G[c, r] = sum_{k in c} coefT[k, r]
    K[k]`` (each pair involving ``c`` needs exactly one of them, so no work is wasted: the cost
    is libsvm's, L (n-1) multiply-adds), then the pairwise votes.

    Rows are decided :data:`LANES` at a time, each coefficient row loaded once for the four;
    the rows left over (all of them for a single decision) go one at a time.  Every state's
    numbers go through the same operations in the same order either way, so a row's vote does
    not depend on the rows decided with it (tested).  Loop indices are
    unsigned: with signed ones numba computes a negative-index wrap-around at every access,
    and the vote loop, with its strided ``G[j, i]`` loads, is not vectorised
    (``docs/benchmarks.md``, "Decisions four states at a time").
    """
    M, F = X.shape
    uL = np.uint64(svT.shape[1])
    n = starts.shape[0] - 1
    un = np.uint64(n)
    uR = np.uint64(n - 1)
    one, two, three, four = np.uint64(1), np.uint64(2), np.uint64(3), np.uint64(4)
    K = np.empty((LANES, svT.shape[1]))
    G = np.empty((LANES, n, n - 1))
    votes = np.empty(n, dtype=np.int64)
    K0, K1, K2, K3 = K[0], K[1], K[2], K[3]
    full = M - M % LANES
    for m0 in range(0, full, LANES):
        r1, r2, r3 = m0 + 1, m0 + 2, m0 + 3
        for k in range(uL):
            K0[k] = 0.0
            K1[k] = 0.0
            K2[k] = 0.0
            K3[k] = 0.0
        # |x - s|^2 from the differences, as libsvm does (no cancellation near s); the loop
        # over support vectors is innermost so that it runs in SIMD lanes.
        for f in range(F):
            x0, x1, x2, x3 = X[m0, f], X[r1, f], X[r2, f], X[r3, f]
            for k in range(uL):
                s = svT[f, k]
                d0, d1, d2, d3 = x0 - s, x1 - s, x2 - s, x3 - s
                K0[k] += d0 * d0
                K1[k] += d1 * d1
                K2[k] += d2 * d2
                K3[k] += d3 * d3
        for k in range(uL):
            K0[k] = math.exp(-gamma * K0[k])
            K1[k] = math.exp(-gamma * K1[k])
            K2[k] = math.exp(-gamma * K2[k])
            K3[k] = math.exp(-gamma * K3[k])
        for c in range(un):
            g0, g1, g2, g3 = G[0, c], G[1, c], G[2, c], G[3, c]
            for r in range(uR):
                g0[r] = 0.0
                g1[r] = 0.0
                g2[r] = 0.0
                g3[r] = 0.0
            k = np.uint64(starts[c])
            e = np.uint64(starts[c + one])
            # Four support vectors per sweep of g: a quarter of the loads and stores of g;
            # left-to-right addition keeps the summation order of one-at-a-time.
            while k + four <= e:
                c1, c2, c3, c4 = coefT[k], coefT[k + one], coefT[k + two], coefT[k + three]
                a1, a2, a3, a4 = K0[k], K0[k + one], K0[k + two], K0[k + three]
                b1, b2, b3, b4 = K1[k], K1[k + one], K1[k + two], K1[k + three]
                e1, e2, e3, e4 = K2[k], K2[k + one], K2[k + two], K2[k + three]
                f1, f2, f3, f4 = K3[k], K3[k + one], K3[k + two], K3[k + three]
                for r in range(uR):
                    q1, q2, q3, q4 = c1[r], c2[r], c3[r], c4[r]
                    g0[r] = g0[r] + q1 * a1 + q2 * a2 + q3 * a3 + q4 * a4
                    g1[r] = g1[r] + q1 * b1 + q2 * b2 + q3 * b3 + q4 * b4
                    g2[r] = g2[r] + q1 * e1 + q2 * e2 + q3 * e3 + q4 * e4
                    g3[r] = g3[r] + q1 * f1 + q2 * f2 + q3 * f3 + q4 * f4
                k += four
            while k < e:
                ck = coefT[k]
                a, b, d, h = K0[k], K1[k], K2[k], K3[k]
                for r in range(uR):
                    q = ck[r]
                    g0[r] += q * a
                    g1[r] += q * b
                    g2[r] += q * d
                    g3[r] += q * h
                k += one
        for lane in range(LANES):
            out[m0 + lane] = ovo_vote(G[lane], intercept, un, votes)
    for m in range(full, M):  # one lane: the same operations as each lane above
        for k in range(uL):
            K0[k] = 0.0
        for f in range(F):
            x0 = X[m, f]
            for k in range(uL):
                d0 = x0 - svT[f, k]
                K0[k] += d0 * d0
        for k in range(uL):
            K0[k] = math.exp(-gamma * K0[k])
        for c in range(un):
            g0 = G[0, c]
            for r in range(uR):
                g0[r] = 0.0
            k = np.uint64(starts[c])
            e = np.uint64(starts[c + one])
            while k + four <= e:
                c1, c2, c3, c4 = coefT[k], coefT[k + one], coefT[k + two], coefT[k + three]
                a1, a2, a3, a4 = K0[k], K0[k + one], K0[k + two], K0[k + three]
                for r in range(uR):
                    g0[r] = g0[r] + c1[r] * a1 + c2[r] * a2 + c3[r] * a3 + c4[r] * a4
                k += four
            while k < e:
                ck = coefT[k]
                a = K0[k]
                for r in range(uR):
                    g0[r] += ck[r] * a
                k += one
        out[m] = ovo_vote(G[0], intercept, un, votes)


@njit(cache=True, inline="always")
def ovo_vote(G, intercept, un, votes):
    """The class index that wins libsvm's one-vs-one vote on one state's partial sums ``G``
    (n, n-1); ``un`` is ``n`` (unsigned) and ``votes`` (n,) scratch."""
    one = np.uint64(1)
    for i in range(un):
        votes[i] = 0
    p = np.uint64(0)
    for i in range(un):
        wins = 0
        for j in range(i + one, un):
            # Branch-free: the sign is a coin flip across pairs, a branch mispredicts.
            s = 1 if G[i, j - one] + G[j, i] + intercept[p + j - i - one] > 0.0 else 0
            wins += s
            votes[j] += 1 - s
        p += un - i - one
        votes[i] += wins
    best = 0
    for i in range(1, votes.shape[0]):
        if votes[i] > votes[best]:  # strict: ties keep the lowest index, as libsvm
            best = i
    return best
