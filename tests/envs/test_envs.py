"""The Gymnasium environments: the checker, the vector API, seeding, and evaluate's trials."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the Gymnasium environments need the optional "
                                              "extra rl (pip install 'slampilot[rl]')")

from gymnasium.utils.env_checker import check_env, data_equivalence  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402
from gymnasium.vector.utils import batch_space  # noqa: E402

import slampilot.envs as envs  # noqa: E402
from slampilot import Config  # noqa: E402
from slampilot import OneStepClassifier, Policy, PolicyController  # noqa: E402
from slampilot.errors import SlampilotError  # noqa: E402
from slampilot.evaluation.comparison import compare, evaluation_scenarios  # noqa: E402
from slampilot.models.splines import ActionSet  # noqa: E402

T2 = Config().with_overrides(["psdp.horizon=2"])
T2_COUNTER = T2.with_overrides(["noise.streams=counter"])  # noise computed from one key a trial
FIELDS = ("landmarks", "start", "waypoints", "eps_motion", "eps_meas", "start_true", "obstacles")
T2_OBSTACLES = T2.with_overrides(["obstacles.count=8", "obstacles.max_radius=3"])


def same_scenarios(a, b) -> None:
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert (a.noise_keys is None) == (b.noise_keys is None)
    if a.noise_keys is not None:
        assert np.array_equal(a.noise_keys, b.noise_keys)


def run_episode(env, seed, actions):
    out = [env.reset(seed=seed)]
    for a in actions:
        out.append(env.step(a))
    return out


@pytest.mark.parametrize("cls", [envs.LegEnv, envs.LegContinuousEnv])
@pytest.mark.parametrize("cfg", [Config(), T2, T2_COUNTER], ids=["T1", "T2", "T2-counter"])
def test_check_env_passes(cls, cfg):
    with warnings.catch_warnings():
        # The range feature has no upper bound, and the continuous box is in the splines' own
        # units (not [-1, 1]): the checker's advice, not a failure.
        warnings.simplefilter("ignore")
        check_env(cls(cfg))


def test_registered_ids_make_the_environments():
    assert isinstance(gym.make("slampilot/Leg-v0").unwrapped, envs.LegEnv)
    assert isinstance(gym.make("slampilot/LegContinuous-v0").unwrapped, envs.LegContinuousEnv)
    vec = gym.make_vec("slampilot/Leg-v0", 3, vectorization_mode="vector_entry_point")
    assert isinstance(vec, envs.LegVectorEnv) and vec.num_envs == 3 and not vec.continuous
    vec = gym.make_vec("slampilot/LegContinuous-v0", 2, vectorization_mode="vector_entry_point")
    assert vec.continuous


def test_spaces_and_an_episode():
    env = envs.LegEnv(T2)
    assert env.action_space.n == 160
    assert env.observation_space.shape == (3 * 2 + 1,)  # k = T = 2 waypoints, legs remaining
    obs, info = env.reset(seed=5)
    assert obs in env.observation_space and obs[-1] == 1.0
    obs, r, term, trunc, info = env.step(3)
    assert not term and not trunc and obs[-1] == 0.5 and np.isfinite(r)
    obs, r, term, trunc, info = env.step(3)
    assert term and info["leg"] == 2
    for key in envs.episodes.METRICS + envs.episodes.LEG_FIELDS:
        assert key in info
    assert info["pose_uncertainty"] > 0 and info["pose_error_sq"] >= 0
    with pytest.raises(SlampilotError, match="after the episode"):
        env.step(3)


def test_reset_with_a_seed_reproduces_an_episode_bit_for_bit():
    env = envs.LegEnv(T2)
    a = run_episode(env, 11, [4, 90])
    env.reset()  # another episode in between
    env.step(7)
    b = run_episode(env, 11, [4, 90])
    assert data_equivalence(a, b, exact=True)
    c = run_episode(env, 12, [4, 90])
    assert not np.array_equal(a[0][0], c[0][0])


def test_later_resets_run_the_next_episodes_of_the_seed():
    env = envs.LegEnv(Config(), landmarks=(5, 10))
    env.reset(seed=3)
    first = env.batch.scenarios.landmarks.copy()
    _, info = env.reset()
    assert info == {"episode_index": 1, "landmarks": 10}
    _, info = env.reset(seed=3)
    assert info["episode_index"] == 0 and np.array_equal(env.batch.scenarios.landmarks, first)


@pytest.mark.parametrize("cfg", [T2, T2_COUNTER, T2_OBSTACLES,
                                 T2_OBSTACLES.with_overrides(["noise.streams=counter"])],
                         ids=["tables", "counter", "obstacles", "obstacles-counter"])
def test_episodes_are_evaluate_trials(cfg):
    """Episode j over counts (5, 10) is evaluate's trial j // 2 of count (5, 10)[j % 2] (for a
    policy of the config's lookahead), and an episode driven with the policy's action ends where
    evaluate's drive of it does, with either noise layout, with obstacles too."""
    seed, counts = 21, (5, 10)
    env = envs.LegEnv(cfg, landmarks=counts)
    sets = evaluation_scenarios(cfg, 4, 2, counts, seed, cfg.lookahead)
    policy = Policy(cfg, [OneStepClassifier.constant(42, n_features=6)] * 2)
    comp = compare([PolicyController(policy, name="constant")], cfg, 4, 2, counts, seed,
                   single=False)
    for j in range(4):
        env.reset(seed=seed) if j == 0 else env.reset()
        ref = sets[j % 2].subset([j // 2])
        same_scenarios(env.batch.scenarios, ref)
        env.step(42)
        *_, info = env.step(42)
        res = comp.results["constant"][j % 2]
        for m in ("pose_uncertainty", "map_uncertainty", "pose_error_sq", "map_sse"):
            assert info[m] == getattr(res, m)[j // 2], m
    if cfg.obstacles.count:
        assert env.batch.scenarios.obstacles.shape == (1, 8, 3)


def test_continuous_env_on_the_grid_is_the_discrete_env():
    params = ActionSet.from_config(Config().actions).params
    d = run_episode(envs.LegEnv(T2), 8, [17, 130])
    c = run_episode(envs.LegContinuousEnv(T2), 8, [params[17], params[130]])
    assert data_equivalence(d, c, exact=True)


def test_continuous_actions_are_clipped_to_the_box():
    env = envs.LegContinuousEnv(Config())
    lo, hi = env.action_space.low, env.action_space.high
    assert lo[1] == np.float32(-np.pi) and hi[1] == np.float32(np.pi)
    a = run_episode(env, 2, [np.array([9.0, 0.3, -4.0])])
    b = run_episode(env, 2, [np.array([hi[0], 0.3, lo[2]])])
    assert data_equivalence(a, b, exact=True)
    env.reset(seed=2)
    with pytest.raises(SlampilotError, match="finite"):
        env.step(np.array([np.nan, 0.0, 1.0]))


def test_bad_actions_and_arguments_are_one_line_errors():
    env = envs.LegEnv(Config())
    env.reset(seed=0)
    for bad in (160, -1):
        with pytest.raises(SlampilotError, match="not in"):
            env.step(bad)
    with pytest.raises(SlampilotError, match="landmarks"):
        envs.LegEnv(Config(), landmarks=(5, 5))
    with pytest.raises(SlampilotError, match="one landmark count"):
        envs.LegVectorEnv(2, landmarks=(5, 10))
    with pytest.raises(SlampilotError, match="num_envs"):
        envs.LegVectorEnv(0)
    vec = envs.LegVectorEnv(2)
    with pytest.raises(SlampilotError, match="before reset"):
        vec.step(np.array([0, 1]))
    vec.reset(seed=0)
    with pytest.raises(SlampilotError, match="action indices"):
        vec.step(np.array([0, 160]))
    cont = envs.LegContinuousEnv(Config())
    cont.reset(seed=0)
    for bad in (np.zeros(6), np.zeros(2), np.zeros((1, 3))):  # never reshaped into other legs
        with pytest.raises(SlampilotError, match=r"shape \(3,\)"):
            cont.step(bad)
    for legs in (2.7, 0, True):
        with pytest.raises(SlampilotError, match="whole number of legs"):
            envs.LegEnv(Config(), legs=legs)
        with pytest.raises(SlampilotError, match="whole number of legs"):
            envs.LegVectorEnv(2, legs=legs)
    # the config's seed range, which the counter-noise keys hold, for every sub-environment
    top = 2**63 - 1
    counter = Config().with_overrides(["noise.streams=counter"])
    envs.LegEnv(counter).reset(seed=top)
    for bad in (top + 1, 2**64, -1):
        with pytest.raises(SlampilotError, match="seed"):
            envs.LegEnv(counter).reset(seed=bad)
    with pytest.raises(SlampilotError, match="seed"):
        envs.LegVectorEnv(2, config=counter).reset(seed=top)
    envs.LegVectorEnv(2, config=counter).reset(seed=top - 1)


def test_actions_and_flags_are_not_coerced():
    """Before: True drove spline 1, a bool or float array drove splines 1 and 0 or 3 and 4,
    a complex action lost its imaginary part with a warning, "no" switched a flag on, and a
    landmark count of 2.5, "ab" or NaN was a traceback (2.7 in a list ran as 2)."""
    env = envs.LegEnv(Config())
    env.reset(seed=0)
    for bad in (True, np.bool_(False)):
        with pytest.raises(SlampilotError, match="not in Discrete"):
            env.step(bad)
    vec = envs.LegVectorEnv(2)
    vec.reset(seed=0)
    for bad in (np.array([True, False]), np.array([3.0, 4.0]), ["3", "4"], [None, None]):
        with pytest.raises(SlampilotError, match="expected 2 action indices"):
            vec.step(bad)
    vec.step(np.array([3, 4], dtype=np.int32))  # any integer dtype is an index
    cont = envs.LegContinuousEnv(Config())
    cont.reset(seed=0)
    for bad in (np.array([1 + 2j, 0, 1]), np.array(["a", "b", "c"])):
        with pytest.raises(SlampilotError, match="must be real numbers"):
            cont.step(bad)
    cvec = envs.LegVectorEnv(2, continuous=True)
    cvec.reset(seed=0)
    with pytest.raises(SlampilotError, match="must be real numbers"):
        cvec.step(np.full((2, 3), 1 + 1j))
    for kw in (dict(remaining_in_obs="no"), dict(remaining_in_obs=1)):
        with pytest.raises(SlampilotError, match="remaining_in_obs: expected True or False"):
            envs.LegEnv(Config(), **kw)
        with pytest.raises(SlampilotError, match="remaining_in_obs: expected True or False"):
            envs.LegVectorEnv(2, **kw)
    with pytest.raises(SlampilotError, match="continuous: expected True or False, got 'no'"):
        envs.LegVectorEnv(2, continuous="no")
    for bad in (2.5, "ab", True, [float("nan")], [2.7], []):
        with pytest.raises(SlampilotError, match="landmarks: expected a whole number"):
            envs.LegEnv(Config(), landmarks=bad)
    with pytest.raises(SlampilotError, match="landmarks: expected a whole number"):
        envs.LegVectorEnv(2, landmarks=2.5)
    assert envs.LegEnv(Config(), landmarks=np.int64(4)).reset(seed=0)[1]["landmarks"] == 4


@pytest.mark.parametrize("vector", [True, False], ids=["vector", "single"])
def test_gymnasium_episode_statistics_wrappers_run(vector):
    # the wrappers write info["episode"] at an episode's end and refuse a key already there
    from gymnasium.wrappers import RecordEpisodeStatistics
    from gymnasium.wrappers.vector import RecordEpisodeStatistics as VectorStatistics
    if vector:
        env = VectorStatistics(envs.LegVectorEnv(3, config=T2))
        env.reset(seed=1)
        returns = []
        for _ in range(4):
            _, reward, term, _, info = env.step(np.array([17, 80, 130]))
            if "episode" in info:
                returns.append(info["episode"]["r"][info["_episode"]])
        assert len(returns) == 2 and all(len(r) == 3 for r in returns)
    else:
        env = RecordEpisodeStatistics(envs.LegEnv(T2))
        env.reset(seed=1)
        total = 0.0
        for _ in range(2):
            _, reward, term, _, info = env.step(17)
            total += reward
        assert term and info["episode"]["l"] == 2
        assert info["episode"]["r"] == pytest.approx(total)


@pytest.mark.parametrize("cfg", [T2, T2_COUNTER], ids=["tables", "counter"])
@pytest.mark.parametrize("continuous", [False, True], ids=["discrete", "continuous"])
def test_vector_env_is_sync_vector_env_over_the_single_envs(continuous, cfg):
    """Gymnasium's own vector environment over the single ones, in the same autoreset mode,
    gives exactly what the batched one gives, across an autoreset."""
    cls = envs.LegContinuousEnv if continuous else envs.LegEnv
    n = 4
    vec = envs.LegVectorEnv(n, continuous=continuous, config=cfg)
    ref = SyncVectorEnv([lambda: cls(cfg) for _ in range(n)],
                        autoreset_mode=AutoresetMode.SAME_STEP)
    assert vec.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"]
    assert vec.single_observation_space == ref.single_observation_space
    assert vec.single_action_space == ref.single_action_space
    assert vec.observation_space == batch_space(vec.single_observation_space, n)
    assert vec.action_space == batch_space(vec.single_action_space, n)
    assert data_equivalence(vec.reset(seed=7), ref.reset(seed=7), exact=True)
    vec.action_space.seed(1)
    ends = 0
    for _ in range(5):
        act = vec.action_space.sample()
        a, b = vec.step(act), ref.step(act)
        assert a[0] in vec.observation_space
        assert data_equivalence(a, b, exact=True)
        ends += int(a[2].all())
    assert ends == 2  # two episodes of two legs ended, each followed by its autoreset


def test_vector_env_seeds_by_list_and_continues_without_one():
    vec = envs.LegVectorEnv(2, config=T2)
    a = vec.reset(seed=[30, 31])
    b = vec.reset(seed=30)
    assert data_equivalence(a, b, exact=True)
    _, info = vec.reset()
    assert info["episode_index"].tolist() == [1, 1]


def test_docstring_examples():
    import doctest

    import slampilot.envs.single as single

    result = doctest.testmod(single, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("cfg", [Config(), Config().with_overrides(["noise.streams=counter"])],
                         ids=["tables", "counter"])
def test_episodes_drawn_on_threads_are_the_serial_draws(cfg):
    """The episodes a batch draws (on threads with tables) are the trials drawn one by one."""
    from slampilot.sim.counter_noise import trial_keys
    from slampilot.sim.scenarios import Scenarios, trial_seed

    batch = envs.EpisodeBatch(cfg, 1, (15,), False, threads=2)
    seeds, episodes = list(range(100, 140)), [3] * 40  # 40 >= 2 x 16: two drawing threads
    batch.begin(seeds, episodes)
    if cfg.noise.streams == "counter":  # one compiled fill of every episode from its key
        ref = Scenarios.from_keys(cfg, trial_keys(seeds, 15, 3), 1, n_landmarks=15)
    else:
        ref = Scenarios.from_generators(cfg, [np.random.default_rng(trial_seed(s, 15, 3))
                                              for s in seeds], 1, n_landmarks=15)
    same_scenarios(batch.scenarios, ref)
    batch.begin(seeds[::-1], episodes)  # the kept arrays are refilled
    assert np.array_equal(batch.scenarios.eps_meas[0], ref.eps_meas[-1])
    if ref.counter:
        assert batch.scenarios.noise_keys[0] == ref.noise_keys[-1]
    batch.close()
