"""Legs driven along arbitrary spline parameters (the continuous action of the environments)."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import BatchState, Config, LegSimulator, Scenarios
from slampilot.errors import SlampilotError


def run(sim, sc, **kw):
    state = BatchState.fresh(sim.cfg, sc)
    out = sim.run(state, sc, 0, **kw)
    return out, state


def test_grid_parameters_drive_exactly_the_grid_actions():
    cfg = Config()
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=4, count=5, legs=1)
    idx = np.array([0, 17, 64, 101, 159])
    a, sa = run(sim, sc, actions=idx)
    b, sb = run(sim, sc, actions=None, spline_params=sim.action_params[idx])
    for f in ("steps", "failed", "distance", "reward"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert np.array_equal(sa.P, sb.P) and np.array_equal(sa.mu, sb.mu)


def test_off_grid_parameters_drive_another_path():
    cfg = Config()
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=4, count=1, legs=1)
    grid = sim.action_params[17]
    a, _ = run(sim, sc, actions=None, spline_params=grid[None])
    b, _ = run(sim, sc, actions=None, spline_params=(grid + [0.1, 0.2, 0.1])[None])
    assert a.reward[0] != b.reward[0]


@pytest.mark.parametrize("params, match", [
    (np.zeros((2, 3)), "shape"), (np.array([[1.0, np.nan, 1.0]]), "finite"),
    (np.array([[0.0, 0.0, 1.0]]), "> 0")])
def test_bad_spline_parameters_are_refused(params, match):
    cfg = Config()
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=4, count=1, legs=1)
    with pytest.raises(SlampilotError, match=match):
        run(sim, sc, actions=None, spline_params=params)
    with pytest.raises(SlampilotError, match="not both"):
        run(sim, sc, actions=np.array([0]), spline_params=np.ones((1, 3)))


def test_other_backends_refuse_spline_parameters():
    from slampilot.sim.reference_backend import ReferenceLegSimulator

    cfg = Config()
    sim = ReferenceLegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=4, count=1, legs=1)
    with pytest.raises(SlampilotError, match="compiled engine"):
        run(sim, sc, actions=None, spline_params=np.ones((1, 3)))
