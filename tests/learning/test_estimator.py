"""FrozenSVC: scikit-learn's estimator checks, and the same answers as the SVC it freezes."""

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV
from sklearn.svm import SVC
from sklearn.utils.estimator_checks import parametrize_with_checks

from slampilot.learning.estimator import FrozenSVC

@parametrize_with_checks([FrozenSVC(), FrozenSVC(C=10.0, gamma=0.5)])
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def _data(seed=0, n=300, classes=5, features=3):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, features))
    y = np.digitize(X[:, 0] + 0.5 * X[:, 1] + 0.3 * rng.normal(size=n),
                    np.linspace(-1.5, 1.5, classes - 1)) * 7  # labels 0, 7, 14, ...
    return X, y


@pytest.mark.parametrize("gamma", ["scale", 0.3])
def test_predictions_are_those_of_the_svc_it_freezes(gamma):
    X, y = _data()
    Xt, _ = _data(seed=1, n=500)
    w = np.random.default_rng(2).uniform(0.2, 3.0, size=y.size)
    est = FrozenSVC(C=5.0, gamma=gamma).fit(X, y, sample_weight=w)
    svc = SVC(kernel="rbf", C=5.0, gamma=gamma).fit(X, y, sample_weight=w)
    assert est.gamma_ == pytest.approx(svc._gamma, rel=1e-15)
    np.testing.assert_array_equal(est.classes_, svc.classes_)
    np.testing.assert_array_equal(est.predict(Xt), svc.predict(Xt))
    assert est.classifier_.n_support_vectors == svc.support_vectors_.shape[0]


def test_string_labels_and_one_label():
    X, y = _data(classes=3)
    names = np.array(["left", "straight", "right"])[y // 7]
    est = FrozenSVC().fit(X, names)
    assert set(est.predict(X)) <= set(names)
    assert est.score(X, names) > 0.8
    const = FrozenSVC().fit(X, np.full(y.size, "only"))
    assert (const.predict(X[:5]) == "only").all()


@pytest.mark.parametrize("params, match", [({"C": 0.0}, "C must be"),
                                           ({"C": float("nan")}, "C must be"),
                                           ({"gamma": "auto"}, "gamma must be"),
                                           ({"gamma": -1.0}, "gamma must be")])
def test_bad_hyperparameters_are_named(params, match):
    X, y = _data()
    with pytest.raises(ValueError, match=match):
        FrozenSVC(**params).fit(X, y)


def test_grid_search_tunes_it():
    X, y = _data(n=240)
    search = GridSearchCV(FrozenSVC(), {"C": [0.1, 10.0], "gamma": [0.01, 1.0]}, cv=3).fit(X, y)
    assert search.best_params_["C"] == 10.0  # a weak C underfits five classes
    assert search.best_score_ > 0.7
