"""Deep-RL baselines through Stable-Baselines3: tiny trainings, the exported NumPy network
against the trained one, and the train command's deep-RL flags."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason="the deep-RL baselines need the optional extra rl "
                                        "(pip install 'slampilot[rl]')")
pytest.importorskip("stable_baselines3", reason="the deep-RL baselines need the optional extra "
                                                "rl (pip install 'slampilot[rl]')")

from slampilot import Config  # noqa: E402
from slampilot.cli import main  # noqa: E402
from slampilot.envs import LegVectorEnv  # noqa: E402
from slampilot.errors import ArgumentError, SlampilotError  # noqa: E402
from slampilot.learning import deep_rl  # noqa: E402
from slampilot.learning.deep_rl import DeepRLSettings, psdp_legs, train_network  # noqa: E402
from slampilot.learning.policy_file import policy_from_bytes  # noqa: E402

TINY = DeepRLSettings(envs=16, net=(16, 16), ppo_steps=8, ppo_batch=64, ppo_epochs=2,
                      dqn_starts=64, dqn_batch=32, sac_starts=64, sac_batch=32,
                      gradient_steps=1)


@pytest.mark.parametrize("algo, continuous", [("ppo", False), ("dqn", False), ("sac", True),
                                              ("ppo", True)])
def test_exported_network_decides_as_the_trained_one(algo, continuous):
    cfg = Config().with_overrides(["psdp.horizon=2"])
    res = train_network(cfg, algo, continuous, legs=384, settings=TINY, snapshot_legs=[128])
    assert res.legs >= 384 and [n for n, _ in res.snapshots] == [128]
    pol = res.policy
    assert pol.continuous == continuous and pol.horizon == 2 and pol.remaining_in_obs
    obs = LegVectorEnv(256, continuous=continuous, config=cfg).reset(seed=5)[0]
    sb3, _ = res.model.predict(obs, deterministic=True)
    mine = pol.decide(obs)
    if continuous:
        np.testing.assert_allclose(mine, sb3, rtol=0, atol=1e-5)
    else:
        # float32 in both; an argmax may only flip where two outputs tie to rounding
        q = pol.forward(obs)
        top2 = np.sort(q, axis=1)[:, -2:]
        close = top2[:, 1] - top2[:, 0] < 1e-5
        assert np.array_equal(mine[~close], sb3[~close]) and close.mean() < 0.05
    assert policy_from_bytes(pol.to_bytes()).to_bytes() == pol.to_bytes()


def test_algorithms_must_fit_the_action_space():
    for algo, cont in [("dqn", True), ("sac", False), ("psdp", True), ("a2c", False)]:
        with pytest.raises(ArgumentError):
            deep_rl.check_algo(algo, cont)
    with pytest.raises(ArgumentError, match="budget"):
        train_network(Config(), "ppo", legs=8, settings=TINY)


def test_default_budget_is_psdps():
    assert psdp_legs(Config()) == 160_000
    assert psdp_legs(Config().with_overrides(["psdp.horizon=4", "psdp.start_states=fresh"])) \
        == 1_600_000
    # the default hand roll-in adds m1 (t - 1) legs before step t
    assert psdp_legs(Config().with_overrides(["psdp.horizon=4"])) == 1_606_000


def test_missing_extra_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(SlampilotError, match=r"extra rl"):
        deep_rl.require_rl()


def test_train_command_flag_errors(tmp_path, capsys):
    out = str(tmp_path / "p.policy")
    assert main(["train", "--algo", "dqn", "--continuous", "--out", out]) == 2
    assert "--algo: dqn needs discrete" in capsys.readouterr().err
    assert main(["train", "--algo", "sac", "--out", out]) == 2
    capsys.readouterr()
    assert main(["train", "--algo", "ppo", "--workers", "2", "--out", out]) != 0
    assert "PSDP's" in capsys.readouterr().err
    for flag in ("--legs", "--envs"):
        assert main(["train", "--algo", "ppo", flag, "0", "--out", out]) == 2
        err = capsys.readouterr().err
        assert f"{flag} must be >= 1, got 0" in err and err.count("\n") == 1, err
    assert not (tmp_path / "p.policy").exists()


@pytest.mark.slow
def test_train_then_evaluate_and_drive_through_the_command_line(tmp_path):
    out = tmp_path / "sac.policy"
    cmd = [sys.executable, "-m", "slampilot"]
    r = subprocess.run(cmd + ["train", "--algo", "sac", "--continuous", "--legs", "512",
                              "--envs", "32", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "sac (continuous) network policy" in r.stdout
    assert (tmp_path / "sac.policy.log.json").exists()
    # --envs reached the learner: the policy records the sub-environments it was trained with
    from slampilot.learning import load_policy
    assert load_policy(out).training["envs"] == 32
    r = subprocess.run(cmd + ["evaluate", str(out), "--trials", "4", "--landmarks", "5,10",
                              "--quiet"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(cmd + ["drive", "--controller", f"policy:{out}", "--legs", "2"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "actions" in r.stdout, r.stderr
    # its log is the network's own (shown in its training figures), not read as PSDP's
    r = subprocess.run(cmd + ["policy", "info", str(out)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0 and "network" in r.stdout and not r.stderr, r.stderr


@pytest.mark.parametrize("algo, continuous", [("ppo", False), ("dqn", False), ("sac", True)])
def test_training_episodes_are_not_the_evaluation_trials(algo, continuous, monkeypatch):
    # the sub-environments must start from TRAIN_SEED_BASE + 1000 s + j, whatever the
    # learner's constructor does with its seed; evaluate draws its trials from seed s itself
    seen = []
    reset = LegVectorEnv.reset

    def spy(self, *, seed=None, options=None):
        seen.append(seed)
        return reset(self, seed=seed, options=options)

    monkeypatch.setattr(LegVectorEnv, "reset", spy)
    cfg = Config().with_overrides(["seed=3"])
    train_network(cfg, algo, continuous, legs=64, settings=TINY)
    seeded = [s for s in seen if s is not None]
    assert seeded, "the training never seeded its sub-environments"
    base = deep_rl.TRAIN_SEED_BASE + 1000 * 3
    assert [int(x) for x in seeded[0]] == list(range(base, base + TINY.envs))


@pytest.mark.parametrize("algo, continuous", [("ppo", False), ("sac", True)])
def test_training_leaves_no_logger_folder_in_the_temporary_directory(algo, continuous, tmp_path,
                                                             monkeypatch):
    # Stable-Baselines3's default logger makes an empty SB3-<date> folder there on every run
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    train_network(Config(), algo, continuous, legs=64, settings=TINY)
    # (torch may keep its own compile cache there, one folder reused by every run)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("SB3-")] == []


def test_training_leaves_the_callers_global_random_states_alone():
    # Stable-Baselines3 seeds random, numpy.random and torch from the model's seed and draws
    # from them while it learns; the caller's own streams must come back as they were
    import random

    import torch

    def draws():
        return random.random(), float(np.random.random()), float(torch.rand(1))

    def seeded():
        random.seed(12345)
        np.random.seed(12345)
        torch.manual_seed(12345)

    seeded()
    expected = draws()
    seeded()
    threads = torch.get_num_threads()
    torch.set_num_threads(2 if TINY.torch_threads == 1 else 1)
    try:
        during = []
        train_network(Config().with_overrides(["seed=5"]), "dqn", False, legs=64, settings=TINY,
                      callback=lambda p: during.append(torch.get_num_threads()))
        assert draws() == expected
        # the settings' thread count for the training, the caller's after it
        assert set(during) == {TINY.torch_threads}
        assert torch.get_num_threads() == (2 if TINY.torch_threads == 1 else 1)
    finally:
        torch.set_num_threads(threads)


def test_the_sb3_adapter_hands_on_each_finished_episodes_last_observation():
    """Stable-Baselines3's VecEnv contract: a step that ends the episodes returns the next
    episodes' first observations, and each finished episode's last one in its info as
    ``terminal_observation`` (what DQN's and SAC's replay buffers store as the next state),
    with ``TimeLimit.truncated`` False: an episode ends after its T legs, not at a limit."""
    vec, twin = LegVectorEnv(3, legs=2), LegVectorEnv(3, legs=2)
    env = deep_rl.sb3_vec_env(vec)
    env.seed(7)
    first = env.reset()
    twin_first, _ = twin.reset(seed=[7, 8, 9])
    np.testing.assert_array_equal(first, twin_first)
    actions = np.array([3, 40, 151])
    for leg in (1, 2):
        env.step_async(actions)
        obs, reward, done, infos = env.step_wait()
        twin_obs, twin_reward, term, _, twin_info = twin.step(actions)
        np.testing.assert_array_equal(obs, twin_obs)
        np.testing.assert_array_equal(reward, twin_reward.astype(np.float32))
        assert done.tolist() == [leg == 2] * 3
    for b, info in enumerate(infos):
        last = twin_info["final_obs"][b]
        np.testing.assert_array_equal(info["terminal_observation"], last)
        assert not np.array_equal(last, obs[b])  # the new episode's first is another
        assert info["TimeLimit.truncated"] is False
        assert info["pose_error_sq"] == twin_info["final_info"]["pose_error_sq"][b]


def test_more_sub_environments_than_a_runs_seed_block_are_refused():
    # run s's sub-environment seeds must end below run s + 1's
    wide = DeepRLSettings(envs=deep_rl.SEEDS_PER_RUN + 1)
    with pytest.raises(ArgumentError, match="sub-environments: between 1 and 1000"):
        train_network(Config(), "ppo", legs=10_000, settings=wide)


@pytest.mark.parametrize("algo, continuous", [("ppo", False), ("dqn", False), ("sac", True)])
def test_the_same_seed_trains_the_same_network(algo, continuous):
    cfg = Config().with_overrides(["seed=4"])
    a, b = (train_network(cfg, algo, continuous, legs=128, settings=TINY).policy
            for _ in range(2))
    assert a.to_bytes() == b.to_bytes()


@pytest.mark.parametrize("algo, continuous", [("ppo", False), ("dqn", False), ("sac", True)])
def test_the_network_does_not_depend_on_torch_threads(algo, continuous):
    # until torch_threads was honoured, PPO trained on numba's thread count (2 here) whatever
    # the settings said: the saved baselines' networks are the ones one thread gives
    from dataclasses import replace

    cfg = Config().with_overrides(["seed=4"])
    a, b = (train_network(cfg, algo, continuous, legs=256,
                          settings=replace(TINY, torch_threads=t)).policy for t in (1, 2))
    assert a.to_bytes() == b.to_bytes()
