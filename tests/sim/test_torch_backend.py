"""The PyTorch backend (:mod:`slampilot.sim.torch_backend`) against the Numba engine, on the CPU build of torch.

Both engines drive the same random legs (spline actions and the hand controller, fresh filters
and filters that have already driven a leg, several configs including a limited field of view
and tight step caps); step counts, failures and the landmark bookkeeping must be equal and the
poses, filters and distances agree to 1e-8 (the two differ only in the last bits of sin, cos
and atan2).  Every random number comes from a fixed seed.
"""

from __future__ import annotations

import functools
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="GPU backend needs the optional extra slampilot[gpu] "
                                            "(PyTorch)")

from slampilot.config import load_config  # noqa: E402
from slampilot.controllers import FixedAction, HandController, drive  # noqa: E402
from slampilot.errors import SlampilotError  # noqa: E402
from slampilot.models.follower import HAND  # noqa: E402
from slampilot.sim import BatchState, LegSimulator, Scenarios  # noqa: E402
from slampilot.sim.torch_backend import TorchLegSimulator, default_device, device_name  # noqa: E402

TOL = 1e-8  # the engines differ only in the last bits of sin, cos and atan2
PENALTY = load_config().mdp.failure_penalty  # no case below changes it; the reward is the trace


_SMALL = {"world.size": 12, "world.landmarks": 4, "mdp.min_leg": 2, "mdp.max_leg": 4,
          "sensor.max_range": 5}
CASES = [
    # name, overrides, scenarios (each drives 2 legs: a fresh filter, then a used one), seed
    ("default", {}, 100, 21),
    ("fov-mismatch-bias",
     {"sensor.fov_deg": 120, "noise.filter_scale": 1.5, "noise.trans_from_rot": 0.02,
      "noise.rot_from_trans": 0.03, "noise.trans_bias": 0.05, "noise.rot_bias": -0.05,
      "controller.turn_tolerance_deg": 5}, 80, 22),
    # step_factor 1 and no margin: many legs hit their step cap
    ("small-tight-cap", {**_SMALL, "controller.step_factor": 1, "controller.step_margin": 0,
                         "noise.rot": 0.5}, 100, 23),
    ("more-landmarks-narrow", {"world.landmarks": 30, "sensor.fov_deg": 90,
                               "controller.kd": 0, "controller.lookahead": 0.5}, 40, 24),
]


# Both filter kinds: the textbook EKF without the first look, and the default (the
# right-invariant update, sensing before the first move).
TEXTBOOK = {"filter.kind": '"ekf"', "filter.sense_at_start": "false"}
FILTERS = {"textbook": TEXTBOOK, "default": {}}


def _cfg(overrides):
    return load_config(None, [f"{k}={v}" for k, v in {**TEXTBOOK, **overrides}.items()])


@functools.lru_cache(maxsize=None)
def _sims(overrides_items):
    cfg = _cfg(dict(overrides_items))
    return cfg, LegSimulator(cfg), TorchLegSimulator(cfg, device="cpu", threads=1)


def _assert_same(a: BatchState, b: BatchState, oa, ob, where: str) -> None:
    np.testing.assert_array_equal(oa.steps, ob.steps, err_msg=f"{where}: steps")
    np.testing.assert_array_equal(oa.failed, ob.failed, err_msg=f"{where}: failed")
    for name in ("slot_of", "lm_of_slot", "n_seen", "scenario"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name),
                                      err_msg=f"{where}: {name}")
    for name in ("true_pose", "mu", "P"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=TOL,
                                   err_msg=f"{where}: {name}")
    np.testing.assert_allclose(ob.distance, oa.distance, rtol=0, atol=TOL,
                               err_msg=f"{where}: distance")
    # The uncertainties and rewards come from LegSimulator.run, which both backends share:
    # comparing one backend's with the other's would check that code against itself.  They are
    # checked against the torch backend's own covariances instead, worked out here.
    assert PENALTY > 0
    after = np.einsum("bii->b", b.P[:, :3, :3])
    np.testing.assert_allclose(ob.uncertainty_after, after, rtol=1e-12, atol=0,
                               err_msg=f"{where}: uncertainty_after")
    np.testing.assert_allclose(ob.reward, ob.uncertainty_before - after - PENALTY * ob.failed,
                               rtol=0, atol=1e-12, err_msg=f"{where}: reward")


@pytest.mark.parametrize("filt", list(FILTERS))
@pytest.mark.parametrize("name, overrides, n_scen, seed", CASES, ids=[c[0] for c in CASES])
def test_torch_matches_numba(name, overrides, n_scen, seed, filt):
    # the default filter's keys override the textbook ones that _cfg starts from
    default = {"filter.kind": '"inekf"', "filter.sense_at_start": "true"}
    cfg, sim, tsim = _sims(tuple(sorted({**overrides,
                                         **(default if filt == "default" else {})}.items())))
    assert (cfg.filter.kind == "inekf") == (filt == "default")
    sc = Scenarios.sample(cfg, seed, n_scen, 2)
    rng = np.random.default_rng([seed, 7])
    a = BatchState.fresh(cfg, sc)
    b = BatchState.fresh(cfg, sc)
    failed = []
    for leg in range(2):
        actions = rng.integers(HAND, sim.n_actions, n_scen)
        actions[rng.random(n_scen) < 0.3] = HAND
        before = np.einsum("bii->b", b.P[:, :3, :3])
        oa = sim.run(a, sc, leg, actions)
        ob = tsim.run(b, sc, leg, actions)
        np.testing.assert_allclose(ob.uncertainty_before, before, rtol=1e-12, atol=0)
        _assert_same(a, b, oa, ob, f"{name}, leg {leg}")
        failed.append(oa.failed)
    assert np.any(a.n_seen > 0)
    if name == "small-tight-cap":  # both outcomes were compared
        assert 0 < np.mean(failed) < 1


def test_torch_matches_numba_on_repeated_states_record_and_waypoints():
    """One used state driven with many actions (``take`` with repeats), with recordings and
    overridden waypoints, and legs that start inside the arrival radius."""
    cfg, sim, tsim = _sims(())
    sc = Scenarios.sample(cfg, 31, 6, 2)
    base = BatchState.fresh(cfg, sc)
    sim.run(base, sc, 0, np.full(6, HAND))
    idx = np.repeat(np.arange(6), 8)
    actions = np.tile(np.r_[HAND, np.random.default_rng(3).integers(0, sim.n_actions, 7)], 6)
    wps = sc.waypoints[base.scenario[idx], 1].copy()
    wps[::5] = base.mu[idx[::5], :2] + 0.1  # already there: zero steps
    a, b = base.take(idx), base.take(idx)
    oa = sim.run(a, sc, 1, actions, record=True, waypoints=wps)
    ob = tsim.run(b, sc, 1, actions, record=True, waypoints=wps)
    _assert_same(a, b, oa, ob, "repeated")
    assert np.any(oa.steps == 0)
    for name in ("true_path", "est_path", "pose_covs"):
        np.testing.assert_allclose(getattr(ob, name), getattr(oa, name), rtol=0, atol=TOL,
                                   err_msg=name)
    assert len(ob.path(1)) == oa.steps[1] + 1


def test_innovation_gate_matches():
    """The kernel's chi-square gate (``np.inf`` in every config) on both engines."""

    cfg = _cfg({"noise.filter_scale": 0.3})  # an overconfident filter: some updates gated
    sim, tsim = LegSimulator(cfg), TorchLegSimulator(cfg, device="cpu", threads=1)
    sim.params = tsim.params = sim.params._replace(gate=3.0)
    sc = Scenarios.sample(cfg, 61, 30, 1)
    actions = np.random.default_rng(1).integers(HAND, sim.n_actions, 30)
    a, b = BatchState.fresh(cfg, sc), BatchState.fresh(cfg, sc)
    _assert_same(a, b, sim.run(a, sc, 0, actions), tsim.run(b, sc, 0, actions), "gate")


def test_no_landmarks_and_empty_batch():
    cfg, sim, tsim = _sims((("world.landmarks", 0),))
    sc = Scenarios.sample(cfg, 5, 20, 1)
    actions = np.r_[np.full(10, HAND), np.arange(10)]
    a, b = BatchState.fresh(cfg, sc), BatchState.fresh(cfg, sc)
    _assert_same(a, b, sim.run(a, sc, 0, actions), tsim.run(b, sc, 0, actions), "no landmarks")
    e = BatchState.fresh(cfg, sc, np.zeros(0, dtype=np.int64))
    assert len(tsim.run(e, sc, 0, np.zeros(0, dtype=np.int64)).steps) == 0


def test_drive_with_the_torch_backend():
    cfg, sim, tsim = _sims(())
    sc = Scenarios.sample(cfg, 41, 8, 2)
    for controller in (HandController(), FixedAction(5)):
        ra, rb = drive(sim, controller, sc), drive(tsim, controller, sc)
        np.testing.assert_array_equal(ra.steps, rb.steps)
        np.testing.assert_array_equal(ra.failures, rb.failures)
        # The final filters agree ...
        np.testing.assert_array_equal(ra.state.slot_of, rb.state.slot_of)
        np.testing.assert_allclose(rb.state.P, ra.state.P, rtol=0, atol=TOL)
        np.testing.assert_allclose(rb.state.mu, ra.state.mu, rtol=0, atol=TOL)
        # ... and the metrics reported for the torch backend are those of its own filters,
        # worked out here (both backends share BatchState.metrics, so comparing the two
        # results' metrics would check that code against itself).
        np.testing.assert_allclose(rb.pose_uncertainty, np.einsum("bii->b", rb.state.P[:, :3, :3]),
                                   rtol=1e-12, atol=0)
        W = cfg.world.size
        for i in range(len(sc)):
            sse = 0.0
            for j, s in enumerate(rb.state.slot_of[i]):
                if s < 0:
                    sse += W * W / 6
                else:
                    sse += float(np.sum((rb.state.mu[i, 3 + 2 * s:5 + 2 * s]
                                         - sc.landmarks[i, j]) ** 2))
            assert rb.map_sse[i] == pytest.approx(sse, rel=1e-12)


def test_float32_runs_and_is_close():
    cfg, sim, _ = _sims(())
    tsim = TorchLegSimulator(cfg, device="cpu", dtype=torch.float32, threads=1)
    sc = Scenarios.sample(cfg, 51, 20, 1)
    actions = np.random.default_rng(0).integers(HAND, sim.n_actions, 20)
    a, b = BatchState.fresh(cfg, sc), BatchState.fresh(cfg, sc)
    oa, ob = sim.run(a, sc, 0, actions), tsim.run(b, sc, 0, actions)
    assert b.mu.dtype == np.float64 and np.all(np.isfinite(b.P))
    # float32 may take a step more or less; the results stay close
    assert np.mean(np.abs(oa.steps - ob.steps) <= 2) > 0.9
    # and where the legs took the same steps, so do the filters (measured: poses within 2.4e-4,
    # pose traces within 1.4e-4 relative, every P entry within 8.2e-5 of the float64 engine's)
    same = oa.steps == ob.steps
    assert same.sum() >= 15
    np.testing.assert_allclose(b.true_pose[same], a.true_pose[same], rtol=0, atol=2e-3)
    np.testing.assert_allclose(b.mu[same], a.mu[same], rtol=0, atol=2e-3)
    np.testing.assert_allclose(b.P[same], a.P[same], rtol=0, atol=1e-3)
    np.testing.assert_array_equal(b.slot_of, a.slot_of)


def test_errors_and_device():
    cfg, sim, tsim = _sims(())
    sc = Scenarios.sample(cfg, 0, 2, 1)
    with pytest.raises(SlampilotError, match="out of range"):
        tsim.run(BatchState.fresh(cfg, sc), sc, 0, [0, sim.n_actions])
    with pytest.raises(SlampilotError, match="leg index"):
        tsim.run(BatchState.fresh(cfg, sc), sc, 1, [0, 0])
    with pytest.raises(SlampilotError, match="floating"):
        TorchLegSimulator(cfg, device="cpu", dtype=torch.int32)
    assert default_device() in ("cpu", "cuda")
    assert device_name("cpu") == "cpu"
    assert str(TorchLegSimulator(cfg).device).startswith(default_device())


def test_clear_error_without_torch(monkeypatch):
    from slampilot.sim import torch_backend as gpu

    monkeypatch.setitem(sys.modules, "torch", None)  # makes `import torch` fail
    with pytest.raises(SlampilotError, match=r"pip install 'slampilot\[gpu\]'"):
        gpu.TorchLegSimulator(load_config(), device="cpu")
    assert not gpu.torch_available()


def test_wrap_is_the_kernels_bit_for_bit():
    from slampilot.models.geometry import wrap
    from slampilot.sim.torch_filter import wrap as torch_wrap

    rng = np.random.default_rng(0)
    a = np.concatenate([rng.uniform(-50, 50, 20000), rng.normal(0, 1e-12, 100) - np.pi,
                        np.pi + rng.normal(0, 1e-12, 100), [-np.pi, np.pi, 0.0, -0.0,
                                                            3 * np.pi, -3 * np.pi,
                                                            np.nextafter(-np.pi, -4)]])
    got = torch_wrap(torch, torch.tensor(a, dtype=torch.float64)).numpy()
    np.testing.assert_array_equal(got, np.array([wrap(x) for x in a]))


def test_default_filter_first_look_matches_on_used_and_fresh_filters():
    """The default config (right-invariant update, first look) on a batch that mixes filters
    that have sensed and fresh ones: only the fresh ones look, on both engines."""
    cfg = load_config()
    assert cfg.filter.kind == "inekf" and cfg.filter.sense_at_start
    sim, tsim = LegSimulator(cfg), TorchLegSimulator(cfg, device="cpu", threads=1)
    sc = Scenarios.sample(cfg, 41, 40, 2)
    a, b = BatchState.fresh(cfg, sc), BatchState.fresh(cfg, sc)
    half = np.arange(40) % 2 == 0
    acts = np.random.default_rng(5).integers(HAND, sim.n_actions, 40)
    a.sensed[half] = True  # as if these had looked already: no first look this leg
    b.sensed[half] = True
    oa = sim.run(a, sc, 0, acts, record=True)
    ob = tsim.run(b, sc, 0, acts, record=True)
    _assert_same(a, b, oa, ob, "mixed first look")
    assert a.sensed.all() and b.sensed.all()
    for name in ("true_path", "est_path", "pose_covs"):
        np.testing.assert_allclose(getattr(ob, name), getattr(oa, name), rtol=0, atol=TOL,
                                   err_msg=name)
