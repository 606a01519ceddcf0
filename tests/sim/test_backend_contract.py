"""The backend contract (:mod:`slampilot.sim.contract`): every leg-simulator backend passes it,
and it catches backends that break it.

The backends: the compiled engine, the torch backend on the CPU (skipped without PyTorch) and
the NumPy reference (slow: few legs).  Every random number comes from a fixed seed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slampilot.config import load_config
from slampilot.errors import SlampilotError
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegSimulator, Scenarios
from slampilot.sim.contract import DEFAULT_CASES, check_leg_simulator
from slampilot.sim.reference_backend import ReferenceLegSimulator
from slampilot.sim.torch_backend import TorchLegSimulator, torch_available

NO_TORCH = "the torch backend needs the optional extra slampilot[gpu] (PyTorch)"


def _torch_cpu(cfg):
    return TorchLegSimulator(cfg, device="cpu", threads=1)


# The filter the torch backend implements.
TEXTBOOK = {"filter.kind": '"ekf"', "filter.sense_at_start": "false"}

# backend factory, agreement tolerance with the compiled engine, legs per batch, overrides
BACKENDS = [
    pytest.param(LegSimulator, 0.0, 8, None, id="compiled"),
    pytest.param(LegSimulator, 0.0, 8, TEXTBOOK, id="compiled-textbook"),
    pytest.param(_torch_cpu, 1e-8, 8, TEXTBOOK, id="torch-cpu", marks=pytest.mark.skipif(
        not torch_available(), reason=NO_TORCH)),
    pytest.param(ReferenceLegSimulator, 1e-9, 4, None, id="reference"),
    pytest.param(ReferenceLegSimulator, 1e-9, 4, TEXTBOOK, id="reference-textbook"),
]


@pytest.mark.parametrize("make_sim, tol, n_legs, overrides", BACKENDS)
def test_backend_honours_the_contract(make_sim, tol, n_legs, overrides):
    assert check_leg_simulator(make_sim, tol=tol, n_legs=n_legs, overrides=overrides) == []


@pytest.mark.parametrize("make_sim", [pytest.param(p.values[0], id=p.id, marks=p.marks)
                                      for p in BACKENDS if p.id in ("torch-cpu", "reference")])
def test_backend_predicts_with_the_filters_motion_model(make_sim):
    """``coef_filter`` (here unlike the world's ``coef_true``) drives the filter's prediction,
    in every backend as in the compiled kernel."""
    cfg = load_config(None, [f"{k}={v}" for k, v in TEXTBOOK.items()] + [
                             "world.size=12", "world.landmarks=3", "mdp.min_leg=2",
                             "mdp.max_leg=4", "sensor.max_range=5"])
    sims = [LegSimulator(cfg), make_sim(cfg)]
    for sim in sims:
        sim.coef_filter = sim.coef_true * np.array([1.7, 0.6, 1.0, 1.0, 1.0, 1.0]) + \
            np.array([0.0, 0.0, 0.01, 0.02, 0.03, -0.02])
    sc = Scenarios.sample(cfg, 7, 4, 1)
    states = [BatchState.fresh(cfg, sc) for _ in sims]
    outs = [sim.run(s, sc, 0, [HAND, 3, 60, 120]) for sim, s in zip(sims, states)]
    np.testing.assert_array_equal(outs[0].steps, outs[1].steps)
    np.testing.assert_allclose(states[1].P, states[0].P, rtol=1e-8, atol=1e-8)
    fresh = BatchState.fresh(cfg, sc)
    LegSimulator(cfg).run(fresh, sc, 0, [HAND, 3, 60, 120])
    assert not np.allclose(fresh.P, states[0].P, rtol=1e-3, atol=0)  # the model mattered


def test_reference_backend_refuses_parameters_it_cannot_honour():
    cfg = load_config()
    sc = Scenarios.sample(cfg, 0, 1, 1)
    sim = ReferenceLegSimulator(cfg)
    sim.params = sim.params._replace(gate=3.0)
    with pytest.raises(SlampilotError, match="reads its parameters from the config"):
        sim.run(BatchState.fresh(cfg, sc), sc, 0, [HAND])


# -- the check catches broken backends -------------------------------------------------------

SMALL = [c for c in DEFAULT_CASES if c.name == "few-landmarks"]


class _Replaces(LegSimulator):
    """Drives a copy and rebinds the state's arrays instead of updating them."""

    def advance(self, state, legs, record=False):
        copy = state.take(np.arange(len(state)))
        out = super().advance(copy, legs, record)
        for f in ("true_pose", "mu", "P", "slot_of", "lm_of_slot", "n_seen"):
            setattr(state, f, getattr(copy, f))
        return out


class _Asymmetric(LegSimulator):
    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        state.P[:, 0, 1] += 1e-9
        return out


class _BatchDependent(LegSimulator):
    def advance(self, state, legs, record=False):
        res, rec = super().advance(state, legs, record)
        res.distance[:] += 1e-9 * len(state)
        return res, rec


class _Nondeterministic(LegSimulator):
    calls = 0

    def advance(self, state, legs, record=False):
        res, rec = super().advance(state, legs, record)
        type(self).calls += 1
        res.distance[:] *= 1.0 + 1e-15 * type(self).calls
        return res, rec


class _UnseenLeak(LegSimulator):
    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        state.mu[state.n_seen < state.slot_of.shape[1], -1] = 1e-3
        return out


class _Int32Steps(LegSimulator):
    def advance(self, state, legs, record=False):
        res, rec = super().advance(state, legs, record)
        return res._replace(steps=res.steps.astype(np.int32)), rec


class _NoRecording(LegSimulator):
    def advance(self, state, legs, record=False):
        return super().advance(state, legs, False)


class _Unchecked(LegSimulator):
    """Wraps bad action indices instead of rejecting them."""

    def run(self, state, scenarios, leg, actions, record=False, waypoints=None):
        actions = np.asarray(actions) % self.n_actions
        leg = np.clip(leg, 0, scenarios.legs - 1)
        return super().run(state, scenarios, leg, actions, record, waypoints)


class _LastBitAsymmetric(LegSimulator):
    """P[0, 1] off by one unit in the last place (after the recording took it): symmetric to
    rounding, not exactly."""

    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        state.P[:, 0, 1] = np.nextafter(state.P[:, 0, 1], np.inf)
        return out


class _Biased(LegSimulator):
    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        state.true_pose[:, 0] += 1e-6
        return out


class _Crashes(LegSimulator):
    def advance(self, state, legs, record=False):
        raise RuntimeError("boom")


class _Indefinite(LegSimulator):
    """Symmetric covariances with a negative eigenvalue: the pose's x variance below zero."""

    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        state.P[:, 0, 0] = -np.abs(state.P).max(axis=(1, 2))
        return out


class _ArrivedFailed(LegSimulator):
    """Reports every leg's arrival the other way round."""

    def advance(self, state, legs, record=False):
        res, rec = super().advance(state, legs, record)
        return res._replace(failed=~res.failed), rec


class _SlotLeak(LegSimulator):
    """Leaves a landmark in the last slot of a map that does not fill its slots."""

    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        short = state.n_seen < state.lm_of_slot.shape[1]
        state.lm_of_slot[short, -1] = 0
        return out


class _WritesItsInput(LegSimulator):
    """Moves the waypoints it was handed (after driving to them)."""

    def advance(self, state, legs, record=False):
        out = super().advance(state, legs, record)
        legs.waypoints[:, 0] += 1.0
        return out


@pytest.mark.parametrize("backend, check", [
    (_Replaces, "advance interface"), (_Asymmetric, "symmetry"),
    (_BatchDependent, "batch independence"), (_Nondeterministic, "determinism"),
    (_UnseenLeak, "unseen slots"), (_Int32Steps, "dtype int32"), (_NoRecording, "recording"),
    (_Unchecked, "validation"), (_Biased, "agreement"), (_Crashes, "RuntimeError: boom"),
    (_Indefinite, "positive semi-definite"), (_ArrivedFailed, "failed must be"),
    (_SlotLeak, "slot bookkeeping"), (_WritesItsInput, "the input legs.waypoints"),
], ids=lambda v: v.__name__.strip("_") if isinstance(v, type) else None)
def test_check_catches_a_broken_backend(backend, check):
    failures = check_leg_simulator(backend, tol=1e-8, cases=SMALL, n_legs=4,
                                   raise_on_failure=False)
    assert any(check in f for f in failures), failures
    assert all(f.startswith("[few-landmarks] ") for f in failures)


def test_check_raises_with_every_failure_listed():
    with pytest.raises(AssertionError, match=r"failed \d+ contract check\(s\):\n  \[few-landm"):
        check_leg_simulator(_Asymmetric, cases=SMALL, n_legs=4)
    with pytest.raises(ValueError, match="n_legs"):
        check_leg_simulator(LegSimulator, n_legs=2)


def test_exact_is_the_compiled_engines_standard_by_default():
    """A subclass that keeps the compiled ``advance`` is held to the exact standards; another
    backend to rounding, unless it asks for ``exact=True``."""

    @dataclasses.dataclass
    class Subclass(LegSimulator):
        pass

    assert check_leg_simulator(Subclass, cases=SMALL, n_legs=4) == []
    for exact in (False, True):
        failures = check_leg_simulator(_LastBitAsymmetric, exact=exact, cases=SMALL, n_legs=4,
                                       raise_on_failure=False)
        assert any("symmetry" in f for f in failures) == exact, failures
