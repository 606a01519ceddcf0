"""Every wrapper hands its compiled kernel arguments of one numba type, whatever the caller
passes: numba compiles a specialisation per argument type (a read-only array, what
``np.broadcast_to`` returns or a frozen array, is a type of its own; so is an argument left to
its default), each one more compile on a fresh machine (17 s for the replay loop, a minute for
the leg kernel).  ``slampilot compile`` builds one signature per kernel and relies on this.

Each test records the types of the kernel's arguments (the kernel still runs) over calls that
differ only in the flags of their inputs, and asks for one type.
"""

from __future__ import annotations

import copy
import importlib
import pickle

import numba
import numpy as np
import pytest

from slampilot import Config
from slampilot.exploration import grid as grid_module
from slampilot.exploration.grid import CoverageGrid
from slampilot.learning import svm
from slampilot.realdata import noisefit, replay
from slampilot.realdata.noisefit import SPEC_DEFAULTS, heldout_check, innovations
from slampilot.realdata.replay import replay_log
from slampilot.realdata.simulated import simulate_log

# The modules themselves (the package re-exports functions of the same names).
features = importlib.import_module("slampilot.models.features")
obstacles = importlib.import_module("slampilot.models.obstacles")
splines = importlib.import_module("slampilot.models.splines")


def frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def broadcast(a) -> np.ndarray:
    """A read-only, contiguous view of ``a`` (a broadcast to its own shape)."""
    a = np.asarray(a, dtype=float)
    return np.broadcast_to(a, a.shape)


@pytest.fixture
def record(monkeypatch):
    """``record(module, name)``: the numba types of every call of ``module.name`` from now."""
    def start(*modules_and_name):
        *modules, name = modules_and_name
        calls = []
        real = getattr(modules[0], name)

        def recording(*args):
            calls.append(tuple(numba.typeof(a) for a in args))
            return real(*args)

        for module in modules:
            monkeypatch.setattr(module, name, recording)
        return calls
    return start


def one_type(calls, n):
    assert len(calls) == n, calls
    assert len(set(calls)) == 1, "a specialisation per type: " + "; ".join(
        str(c) for c in dict.fromkeys(calls))


DISCS = [[1.0, 1.0, 0.5], [3.0, 0.0, 0.4]]


def test_obstacle_tests(record):
    calls = record(obstacles, "_inside_any_points_nb")
    pts = [[1.0, 1.2], [0.0, 0.0]]
    for d, p in ((DISCS, pts), (frozen(DISCS), frozen(pts)), (broadcast(DISCS), broadcast(pts))):
        np.testing.assert_array_equal(obstacles.inside_any(d, p), [True, False])
    one_type(calls, 3)

    calls = record(obstacles, "_segments_blocked_nb")
    a, b = [[0.0, 0.0], [0.0, 0.0]], [[2.0, 2.0], [0.0, 2.0]]
    for d, p, q in ((DISCS, a, b), (frozen(DISCS), frozen(a), frozen(b)),
                    (broadcast(DISCS), broadcast(a), broadcast(b))):
        np.testing.assert_array_equal(obstacles.segments_blocked(d, p, q), [True, False])
    one_type(calls, 3)

    calls = record(obstacles, "_polylines_clearance_nb")
    paths = [[[0.0, 0.0], [2.0, 2.0]]]
    got = [obstacles.polylines_clearance(d, p, n) for d, p, n in (
        (DISCS, paths, [2]), (frozen(DISCS), frozen(paths), np.broadcast_to(np.int64(2), (1,))),
        (broadcast(DISCS), broadcast(paths), frozen([2]).astype(np.int64)))]
    assert got[0][0] < 0 and all(np.array_equal(g, got[0]) for g in got)
    one_type(calls, 3)


def test_splines_and_features_from_the_wrappers_and_from_a_policy(record):
    """The wrappers, and a policy's one-state decision (which calls the kernels directly)."""
    from slampilot.learning import OneStepClassifier, Policy

    policy_module = importlib.import_module("slampilot.learning.policy")
    coef_calls = record(splines, policy_module, "coefficients_into")
    feat_calls = record(features, policy_module, "features_into")
    pose, wp, params = [0.0, 0.0, 0.3], [4.0, 1.0], [1.0, 0.0, 1.0]
    got = [splines.coefficients(*args) for args in (
        (pose, wp, params), (frozen(pose), frozen(wp), frozen(params)),
        (broadcast([pose]), broadcast([wp]), broadcast([params])))]
    assert all(np.array_equal(g.reshape(2, 4), got[0]) for g in got)
    wps = [[4.0, 1.0], [6.0, 3.0]]
    got = [features.features(p, w) for p, w in ((pose, wps), (frozen(pose), frozen(wps)),
                                               (broadcast([pose]), broadcast([wps])))]
    assert all(np.array_equal(g.reshape(-1), got[0]) for g in got)
    cfg = Config().replace(psdp={"horizon": 2})
    policy = Policy(cfg, [OneStepClassifier.constant(0, 6)] * 2)
    for p, w in ((pose, wps), (frozen(pose), frozen(wps))):
        a, coef = policy.act(p, w)
        assert a == 0
        np.testing.assert_array_equal(coef, splines.coefficients(pose, wp, policy.params[0]))
    one_type(coef_calls, 3 + 2 + 2)
    one_type(feat_calls, 3 + 2)


def test_classifier_prediction(record):
    from sklearn.svm import SVC

    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 3))
    y = (X[:, 0] > 0).astype(int) + (X[:, 1] > 0.5)
    clf = svm.OneStepClassifier.from_svc(SVC(C=5.0, gamma=0.5).fit(X, y))
    calls = record(svm, "ovo_predict")
    got = [clf.predict_index(x) for x in (X, frozen(X), broadcast(X))]
    # a copy and an unpickled one (scikit-learn's estimator checks pickle the estimator)
    for c in (copy.deepcopy(clf), pickle.loads(pickle.dumps(clf))):
        got.append(c.predict_index(X))
        assert c.same_as(clf) and all(not a.flags.writeable for a in c.arrays().values())
    assert all(np.array_equal(g, got[0]) for g in got)
    one_type(calls, 5)


def test_coverage_grid(record):
    cfg = Config().replace(obstacles={"occlusion": True})
    calls = record(grid_module, "_sight_nb")
    poses = [[5.0, 5.0, 0.0], [6.0, 5.0, 1.0]]
    got = []
    for p, k in ((poses, DISCS), (frozen(poses), frozen(DISCS)),
                 (broadcast(poses), broadcast(DISCS))):
        grid = CoverageGrid.for_world(cfg, np.zeros((0, 3)))
        got.append((grid.count_new(p, [0, 1, 2], k).tolist(), grid.mark_seen(p, k)))
    assert got[0][1] > 0 and got.count(got[0]) == 3
    one_type(calls, 6)


def test_the_replay_loop_is_called_with_every_argument(record):
    """The replay, the noise fit's innovations and its held-out check: one type, every
    argument passed (an argument left to its default is a type of its own)."""
    calls = record(replay, noisefit, "replay_loop")
    log = simulate_log(np.random.default_rng(0), seconds=60.0, n_landmarks=6)
    replay_log(log)
    innovations(log, SPEC_DEFAULTS, 0.2)
    innovations(log, SPEC_DEFAULTS, 0.2, latency=0.1)
    heldout_check(log, SPEC_DEFAULTS, 0.2, 30.0)
    # replay_log warms the loop up on a tiny log first, with arguments of the same types
    one_type(calls, 5)
