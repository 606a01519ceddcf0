"""PSDP's options beyond the paper: start states after a hand roll-in, cost-sensitive labels,
roll-outs that resample the landmarks.  Each is checked against an independent computation
(the values under each start distribution against a brute force in ``test_psdp.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot.config import load_config
from slampilot.errors import ConfigError
from slampilot.learning import psdp
from slampilot.models.features import features
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegSimulator

SMALL = ["world.landmarks=5", "actions.start_tangent=[0.5, 1.0]",
         "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]", "actions.arrival_tangent=[0.5, 1.0]",
         "psdp.m1=12", "psdp.chunk=6", "psdp.horizon=2"]


def _cfg(*extra):
    return load_config(None, SMALL + list(extra))


def test_hand_rollin_starts_where_the_hand_controller_arrives():
    cfg = _cfg("psdp.start_states=hand_rollin")
    n, k = 6, cfg.lookahead
    res = psdp.step_chunk(cfg, 1 + 1, 0, [])  # step t = 2 of T = 2
    # Independently: a fresh filter per state, leg 1 driven with the hand controller.
    sc = psdp.sample_start_states(cfg, 2, 0, n)
    st = BatchState.fresh(cfg, sc)
    LegSimulator(cfg).run(st, sc, 0, HAND)
    assert st.n_seen.sum() > 0 and st.sensed.all()  # a partly built map, not a fresh filter
    want = features(st.estimate, sc.waypoints[:, 1:1 + k])
    np.testing.assert_array_equal(res.features, want)
    # The roll-in legs are counted: m1 A (T - t + 1) + m1 (t - 1) per step.
    assert res.legs == n * cfg.n_actions + n
    assert psdp.legs_per_step(cfg, 2) == 12 * cfg.n_actions + 12
    assert psdp.legs_per_step(cfg, 1) == 12 * cfg.n_actions * 2
    # Step 1 still starts fresh; the fresh option gives other start states for step 2.
    fresh = psdp.step_chunk(_cfg("psdp.start_states=fresh"), 2, 0, [])
    assert not np.array_equal(fresh.features, res.features)


def test_smoothed_labels_are_the_argmax_of_neighbour_means():
    cfg = _cfg("psdp.labels=smoothed", "psdp.smooth_k=5")
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    V = rng.normal(size=(40, 7))
    y, w = psdp.labels_and_weights(cfg, X, V)
    assert w is None
    d2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
    for i in range(40):
        near = np.argsort(d2[i], kind="stable")[:5]
        assert y[i] == int(np.argmax(V[near].mean(axis=0)))
    # k = 1 is the paper's argmax
    y1, _ = psdp.labels_and_weights(_cfg("psdp.labels=smoothed", "psdp.smooth_k=1"), X, V)
    np.testing.assert_array_equal(y1, np.argmax(V, axis=1))


def test_regret_weights():
    cfg = _cfg("psdp.labels=regret_weighted")
    V = np.array([[1.0, 1.0, 1.0], [3.0, 0.0, 0.0], [2.0, 1.0, 0.0]])
    y, w = psdp.labels_and_weights(cfg, np.zeros((3, 2)), V)
    np.testing.assert_array_equal(y, [0, 0, 0])
    regret = np.array([0.0, 2.0, 1.0])  # best minus mean
    np.testing.assert_allclose(w, np.maximum(regret / regret.mean(), 1e-3))
    assert w[0] == 1e-3 and w[1] == pytest.approx(2.0)


def test_resampled_landmarks_only_change_the_later_rollouts():
    cfg = _cfg("psdp.m2=3", "psdp.resample_landmarks=true", "psdp.start_states=fresh")
    same = psdp.sample_start_states(_cfg("psdp.m2=3", "psdp.start_states=fresh"), 1, 0, 4)
    sc = psdp.sample_start_states(cfg, 1, 0, 4)
    first = np.arange(0, 12, 3)
    np.testing.assert_array_equal(sc.landmarks[first], same.landmarks[first])
    np.testing.assert_array_equal(sc.start, same.start)
    np.testing.assert_array_equal(sc.waypoints, same.waypoints)
    for r in (1, 2):
        assert not np.array_equal(sc.landmarks[first + r], sc.landmarks[first])
        np.testing.assert_array_equal(same.landmarks[first + r], same.landmarks[first])


@pytest.mark.parametrize("over", ["psdp.start_states=fresh", "psdp.labels=smoothed",
                                  "psdp.labels=regret_weighted"])
def test_options_train_deterministically(over):
    cfg = _cfg(over, "psdp.smooth_k=4")
    a, b = psdp.train_in_process(cfg), psdp.train_in_process(cfg)
    assert a.to_bytes() == b.to_bytes()
    assert a.horizon == 2


@pytest.mark.parametrize("over, key", [("psdp.start_states=uniform", "psdp.start_states"),
                                       ("psdp.labels=soft", "psdp.labels"),
                                       ("psdp.smooth_k=0", "psdp.smooth_k"),
                                       # a hand roll-in's map holds the first roll-out's
                                       # landmarks (SMALL has T = 2)
                                       ("psdp.resample_landmarks=true",
                                        "psdp.resample_landmarks")])
def test_bad_option_is_a_config_error(over, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        _cfg(over)
