"""The one-step policy's classifier as a scikit-learn estimator, for tuning and validation.

:class:`FrozenSVC` fits what PSDP fits at each step (an RBF ``SVC``, frozen into a
:class:`~slampilot.learning.svm.OneStepClassifier` whose compiled vote gives ``SVC.predict``'s
answers) behind scikit-learn's estimator interface, so that its hyperparameters can be chosen
with scikit-learn's own tools (``GridSearchCV``, ``cross_val_score``, pipelines) on the
features and labels of a PSDP step, and the chosen values written to the config as
``svm.C`` and ``svm.gamma``.

Labels may be any values scikit-learn accepts (``classes_`` holds them in sorted order);
the frozen classifier votes over their indices.  It passes scikit-learn's estimator checks
(``tests/learning/test_estimator.py``).

Examples
--------
>>> import numpy as np
>>> from sklearn.model_selection import cross_val_score
>>> rng = np.random.default_rng(0)
>>> X = rng.normal(size=(60, 2))
>>> y = (X[:, 0] > 0).astype(int)
>>> scores = cross_val_score(FrozenSVC(C=10.0), X, y, cv=3)
>>> bool(scores.mean() > 0.8)
True
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from .svm import OneStepClassifier

try:  # scikit-learn >= 1.6
    from sklearn.utils.validation import validate_data as _validate_data
except ImportError:  # pragma: no cover - older scikit-learn
    def _validate_data(est, X, y="no_validation", reset=True, **kw):
        return est._validate_data(X, y, reset=reset, **kw)

__all__ = ["FrozenSVC"]


class FrozenSVC(ClassifierMixin, BaseEstimator):
    """An RBF-kernel SVC fitted by scikit-learn and frozen for compiled, pickle-free voting.

    Parameters
    ----------
    C : float, default 1.0
        Regularisation (``svm.C`` of the config), > 0.
    gamma : float or "scale", default "scale"
        RBF width (``svm.gamma``), > 0; ``"scale"`` is scikit-learn's
        ``1 / (n_features * X.var())``.

    Attributes
    ----------
    classes_ : ndarray, shape (n_classes,)
        The labels seen in ``fit``, sorted.
    classifier_ : OneStepClassifier
        The frozen classifier; its classes are indices into ``classes_``.
    gamma_ : float
        The RBF width used.
    n_features_in_ : int
    """

    def __init__(self, C: float = 1.0, gamma="scale"):
        self.C = C
        self.gamma = gamma

    def fit(self, X, y, sample_weight=None):
        """Fit on ``X`` (N, F) and labels ``y`` (N,); ``sample_weight`` (N,) scales ``C`` per
        sample (PSDP's regret weights)."""
        X, y = _validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        if not (isinstance(self.C, (int, float, np.number)) and np.isfinite(self.C)
                and self.C > 0):
            raise ValueError(f"C must be a positive finite number, got {self.C!r}")
        if isinstance(self.gamma, str):
            if self.gamma != "scale":
                raise ValueError(f"gamma must be 'scale' or a positive number, got "
                                 f"{self.gamma!r}")
            var = float(X.var())
            gamma = 1.0 / (X.shape[1] * var) if var > 0 else 1.0
        else:
            gamma = float(self.gamma)
            if not (np.isfinite(gamma) and gamma > 0):
                raise ValueError(f"gamma must be 'scale' or a positive number, got "
                                 f"{self.gamma!r}")
        if sample_weight is not None:
            sample_weight = np.asarray(sample_weight, dtype=np.float64)
            if sample_weight.shape != (X.shape[0],):
                raise ValueError(f"sample_weight must have shape ({X.shape[0]},), got "
                                 f"{sample_weight.shape}")
        self.classes_, index = np.unique(y, return_inverse=True)
        self.gamma_ = gamma
        self.classifier_ = OneStepClassifier.fit(X, index.astype(np.int64), C=float(self.C),
                                                 gamma=gamma, sample_weight=sample_weight)
        return self

    def predict(self, X) -> np.ndarray:
        """The label of each row of ``X`` (M, F): ``SVC.predict``'s, from the compiled vote."""
        check_is_fitted(self, "classifier_")
        X = _validate_data(self, X, reset=False, dtype=np.float64)
        return self.classes_[self.classifier_.predict(X)]
