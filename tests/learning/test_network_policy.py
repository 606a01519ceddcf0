"""The network policy (the deep-RL baselines' result): its NumPy forward pass, its file, and a
file that tries to run code or lies about its contents.  Needs neither torch nor Gymnasium."""

from __future__ import annotations

import io
import pickle

import numpy as np
import pytest

from _policy_zip import members_of, rezip
from slampilot import Config, load_policy
from slampilot.controllers import drive, from_spec, make_trial
from slampilot.controllers.trials import CONTINUOUS
from slampilot.errors import PolicyFileError
from slampilot.evaluation import evaluate
from slampilot.learning.network_policy import NetworkPolicy
from slampilot.learning.policy_file import policy_from_bytes
from slampilot.models.features import features
from slampilot.sim import LegSimulator

LOW = np.array([0.25, -np.pi, 0.25])
HIGH = np.array([2.0, np.pi, 2.0])


def network(cfg, head="argmax", hidden=(8, 8), remaining=None, seed=0, act="tanh"):
    rng = np.random.default_rng(seed)
    remaining = cfg.psdp.horizon > 1 if remaining is None else remaining
    sizes = [3 * cfg.lookahead + int(remaining), *hidden,
             cfg.n_actions if head == "argmax" else 3]
    ws = [rng.standard_normal((o, i)).astype(np.float32) / np.sqrt(i)
          for i, o in zip(sizes[:-1], sizes[1:])]
    bs = [rng.standard_normal(o).astype(np.float32) * 0.1 for o in sizes[1:]]
    acts = [act] * len(hidden) + ["identity"]
    box = {} if head == "argmax" else {"low": LOW, "high": HIGH}
    return NetworkPolicy(cfg, ws, bs, acts, head, cfg.psdp.horizon, remaining, algo="test",
                         training={"legs": 5}, **box)


@pytest.fixture(scope="module")
def cfg4():
    return Config().with_overrides(["psdp.horizon=4"])


def states(cfg, n, seed=1):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(0, 40, (n, 2)), rng.uniform(-3, 3, n)])
    return poses, rng.uniform(0, 40, (n, cfg.lookahead, 2))


def test_forward_pass_is_the_network_in_float64_to_float32_accuracy(cfg4):
    pol = network(cfg4, act="relu")
    poses, wps = states(cfg4, 50)
    obs = pol.observations(poses, wps, step=1)
    f = features(poses, wps)
    assert np.array_equal(obs[:, :-1], f.astype(np.float32))
    assert np.all(obs[:, -1] == np.float32(3 / 4))  # step 1 of 4: three legs remaining
    x = obs.astype(np.float64)
    for w, b, a in zip(pol.weights, pol.biases, pol.activations):
        x = x @ w.T.astype(np.float64) + b
        x = np.maximum(x, 0) if a == "relu" else x
    np.testing.assert_allclose(pol.forward(obs), x, rtol=1e-5, atol=1e-5)
    assert np.array_equal(pol.act_batch(poses, wps, 1), np.argmax(pol.forward(obs), axis=1))
    assert pol.act(poses[3], wps[3], 1) == pol.act_batch(poses, wps, 1)[3]


def test_box_heads_stay_in_the_box(cfg4):
    poses, wps = states(cfg4, 200)
    for head in ("tanh_box", "clip_box"):
        pol = network(cfg4, head, seed=2)
        p = pol.act_batch(poses, wps, 0)
        assert p.shape == (200, 3) and pol.continuous
        assert np.all(p >= LOW) and np.all(p <= HIGH)
        y = pol.forward(pol.observations(poses, wps, 0)).astype(np.float64)
        expect = LOW + 0.5 * (np.tanh(y) + 1) * (HIGH - LOW) if head == "tanh_box" else \
            np.clip(y, LOW, HIGH)
        np.testing.assert_allclose(p, expect, rtol=0, atol=1e-12)


def test_step_for_leg_as_psdp(cfg4):
    pol = network(cfg4)
    assert [pol.step_for_leg(i, 4) for i in range(4)] == [0, 1, 2, 3]
    assert [pol.step_for_leg(i, 6) for i in range(6)] == [0, 0, 0, 1, 2, 3]


def test_constructor_checks(cfg4):
    good = network(cfg4)
    w, b, a = list(good.weights), list(good.biases), list(good.activations)
    bad_cases = [
        dict(weights=w[:-1]),
        dict(activations=["tanh", "gelu", "identity"]),
        dict(head="softmax"),
        dict(weights=[w[0][:, :-1]] + w[1:]),  # reads too few inputs
        dict(weights=w[:-1] + [w[-1][:-1]], biases=b[:-1] + [b[-1][:-1]]),  # 159 outputs
        dict(biases=b[:-1] + [np.full_like(b[-1], np.nan)]),
        dict(horizon=0),
    ]
    for case in bad_cases:
        kw = dict(weights=w, biases=b, activations=a, head="argmax", horizon=4)
        kw.update(case)
        with pytest.raises(ValueError):
            NetworkPolicy(cfg4, kw["weights"], kw["biases"], kw["activations"], kw["head"],
                          kw["horizon"], True)
    boxed = network(cfg4, "tanh_box")
    for low, high in [(HIGH, LOW), (np.array([0.0, -1, 1]), HIGH), (LOW[:2], HIGH)]:
        with pytest.raises(ValueError):
            NetworkPolicy(cfg4, boxed.weights, boxed.biases, boxed.activations, "tanh_box", 4,
                          True, low=low, high=high)


@pytest.mark.parametrize("head", ["argmax", "tanh_box", "clip_box"])
def test_round_trip_and_deterministic_bytes(cfg4, head, tmp_path):
    pol = network(cfg4, head)
    data = pol.to_bytes()
    assert data == network(cfg4, head).to_bytes()
    pol.save(tmp_path / "p.policy")
    back = load_policy(tmp_path / "p.policy")
    assert isinstance(back, NetworkPolicy) and back.to_bytes() == data
    poses, wps = states(cfg4, 30)
    assert np.array_equal(back.act_batch(poses, wps, 2), pol.act_batch(poses, wps, 2))
    assert back.info()["policy_kind"] == "network" and back.training == {"legs": 5}
    assert back.bounds is None if head == "argmax" else np.array_equal(back.bounds[0], LOW)


def test_the_controllers_evaluate_and_drive_take_it(tmp_path):
    cfg = Config()
    for head in ("argmax", "tanh_box"):
        path = tmp_path / f"{head}.policy"
        network(cfg, head).save(path)
        ctrl = from_spec(f"policy:{path}", cfg)
        res = drive(LegSimulator(cfg), ctrl, make_trial(cfg, 3, 2), 2)
        assert (res.actions == CONTINUOUS).all() == (head == "tanh_box")
        assert np.all(np.isfinite(res.pose_uncertainty))
    rep = evaluate(load_policy(tmp_path / "tanh_box.policy"), cfg, 4, 1, [5, 10], 0)
    assert set(rep.to_dict()["controllers"]) >= {"learned", "hand", "oracle"}


# -- hostile files ----------------------------------------------------------------------------

def npy(arr, allow_pickle=False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=allow_pickle)
    return buf.getvalue()


def refused(data: bytes) -> str:
    with pytest.raises(PolicyFileError) as info:
        policy_from_bytes(data)
    assert "\n" not in str(info.value)
    return str(info.value)


class CodeOnLoad:
    """Unpickling this creates ``path``: proof that code ran."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickles_in_a_network_file_are_never_run(cfg4, tmp_path):
    m = members_of(network(cfg4, "tanh_box").to_bytes())
    marker = tmp_path / "ran"
    payload = pickle.dumps(CodeOnLoad(marker))
    obj = npy(np.array([CodeOnLoad(marker), 1], dtype=object), allow_pickle=True)
    for name in ("layers/0/weight.npy", "action_low.npy"):
        for raw in (payload, obj):
            refused(rezip({**m, name: raw}, rehash=[name]))
            refused(rezip({**m, name: raw}, rehash=[name],
                          header=lambda h, n=name: h["arrays"][n].update(dtype="|O")))
    refused(rezip({**m, "layers/9/weight.npy": obj}))
    refused(payload)  # the whole file is a pickle
    assert not marker.exists()


def test_network_files_that_lie_are_refused(cfg4):
    data = network(cfg4, "tanh_box").to_bytes()
    m = members_of(data)
    w0 = np.load(io.BytesIO(m["layers/0/weight.npy"]))
    assert "SHA-256" in refused(rezip({**m, "layers/0/weight.npy": npy(w0 * 2)}))
    cases = [
        ({"layers/0/weight.npy": npy(w0[:, :-1].copy())}, None),  # reads 12 features
        ({"layers/0/weight.npy": npy(w0.astype("<f8"))}, None),
        ({"action_low.npy": npy(HIGH)}, None),  # low >= high
        ({"layers/1/bias.npy": npy(np.full(8, np.inf, dtype="<f4"))}, None),
    ]
    for replace, _ in cases:
        refused(rezip({**m, **replace}, rehash=list(replace)))
    for change in [lambda h: h["network"].update(head="softmax"),
                   lambda h: h["network"].update(head="argmax"),  # no box members expected
                   lambda h: h["network"].update(layers=2),
                   lambda h: h["network"].update(layers=10 ** 6),
                   lambda h: h["network"].update(activations=["tanh", "x", "identity"]),
                   lambda h: h["network"].update(remaining_in_obs="yes"),
                   lambda h: h["network"].update(remaining_in_obs=False),  # 12 inputs then
                   lambda h: h.update(policy_kind="transformer"),
                   lambda h: h.update(horizon=0),
                   lambda h: h.update(lookahead=2),
                   lambda h: h.pop("network")]:
        refused(rezip(m, header=change))
    dropped = {k: v for k, v in m.items() if k != "action_high.npy"}
    refused(rezip(dropped))


@pytest.mark.parametrize("head", ["argmax", "clip_box"])
def test_a_network_whose_output_overflows_is_a_numerical_failure(cfg4, head):
    # finite weights whose sums overflow float32: inf - inf is NaN, and argmax(NaN) is action 0
    from slampilot.errors import SlampilotError

    base = network(cfg4, head=head, hidden=(2,), act="identity")
    w0 = np.zeros_like(base.weights[0])
    w0[0, 0], w0[1, 0] = 3e38, -3e38
    w1 = np.ones_like(base.weights[1])
    box = {} if head == "argmax" else {"low": LOW, "high": HIGH}
    pol = NetworkPolicy(cfg4, [w0, w1], base.biases, base.activations, head, 4, True, **box)
    poses, wps = states(cfg4, 8)
    with np.errstate(over="ignore", invalid="ignore"), \
            pytest.raises(SlampilotError, match="numerical failure: the network policy's output"):
        pol.act_batch(poses, wps)
