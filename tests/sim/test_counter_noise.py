"""Counter-based noise (``noise.streams = "counter"``): the normals themselves, the kernel that
computes them on demand against the same numbers as tables, the backends that read tables,
the filter's consistency on them, and every place that draws or redraws a trial's noise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from slampilot.config import Config
from slampilot.errors import ConfigError, SlampilotError
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegArrays, LegSimulator, Scenarios
from slampilot.sim.counter_noise import (LOOK_STEP, draw_key, normal_pair, splitmix64, tables,
                                         fill_worlds, trial_keys)
from slampilot.sim.reference_backend import ReferenceLegSimulator

COUNTER = Config().with_overrides(["noise.streams=counter"])


def _keys(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.array([draw_key(rng) for _ in range(n)], dtype=np.uint64)


def _splitmix64_python(seed, n):
    """SplitMix64 in Python integers, as Vigna's ``splitmix64.c`` writes it."""
    mask, x, out = (1 << 64) - 1, seed, []
    for _ in range(n):
        x = (x + 0x9E3779B97F4A7C15) & mask
        z = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        out.append(z ^ (z >> 31))
    return out


def test_splitmix64_is_splitmix64():
    # Seeded with 1234567, SplitMix64 starts 6457827717110365317, 3203168211198807973,
    # 9817491932198370423 (the test vector of Rosetta Code's SplitMix64 task).
    assert _splitmix64_python(1234567, 3) == [6457827717110365317, 3203168211198807973,
                                              9817491932198370423]
    for seed in (1234567, 0, (1 << 64) - 1, 0xDEADBEEFCAFEF00D):
        got = [int(splitmix64(np.uint64(seed), np.uint64(i))) for i in range(50)]
        assert got == _splitmix64_python(seed, 50)


def test_normals_have_the_standard_normal_distribution():
    m, z = tables(_keys(40), 2, 300, 10)
    x = np.concatenate([m.ravel(), z.ravel()])  # 528,000 normals
    n = x.size
    assert abs(x.mean()) < 5 / np.sqrt(n)
    assert abs(x.var() - 1) < 5 * np.sqrt(2 / n)
    assert abs(stats.skew(x)) < 5 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(x)) < 5 * np.sqrt(24 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the tails: |z| > 3 as often as a normal's (0.27 %)
    tail = np.mean(np.abs(x) > 3)
    assert abs(tail - 2 * stats.norm.sf(3)) < 5 * np.sqrt(2 * stats.norm.sf(3) / n)


def test_normals_are_independent_across_addresses_and_keys():
    m, z = tables(_keys(20), 3, 200, 6)
    # Neighbours in every direction of the address, and the pair's two members.
    pairs = [(z[..., 0], z[..., 1]),
             (z[:, :, :, :-1, 0], z[:, :, :, 1:, 0]),  # landmark j, j + 1
             (z[:, :, :-2, :, 0], z[:, :, 1:-1, :, 0]),  # step k, k + 1
             (z[:, :-1, :-1, :, 0], z[:, 1:, :-1, :, 0]),  # leg l, l + 1
             (z[:-1, :, :-1, :, 0], z[1:, :, :-1, :, 0]),  # key s, s + 1
             (m[:, :, :-1, 0], z[:, :, :-1, 0, 0])]  # motion, first landmark
    for a, b in pairs:
        r = np.corrcoef(a.ravel(), b.ravel())[0, 1]
        assert abs(r) < 5 / np.sqrt(a.size), r


def test_every_address_has_its_own_numbers():
    key = _keys(1)[0]
    seen = {normal_pair(key, leg, step, slot)
            for leg in range(3) for step in (0, 1, 2, LOOK_STEP) for slot in range(20)}
    assert len(seen) == 3 * 4 * 20


def test_tables_hold_the_look_in_their_last_row():
    key = _keys(1)
    m, z = tables(key, 2, 50, 4)
    assert tuple(z[0, 1, 49, 3]) == normal_pair(key[0], 1, LOOK_STEP, 4)
    assert tuple(z[0, 1, 7, 0]) == normal_pair(key[0], 1, 7, 1)
    assert tuple(m[0, 1, 7]) == normal_pair(key[0], 1, 7, 0)


def test_counter_scenarios_carry_keys_not_tables():
    cnt = Scenarios.sample(COUNTER, 9, 30, 2, extra_waypoints=1)
    tab = Scenarios.sample(Config(), 9, 30, 2, extra_waypoints=1)
    assert tab.noise_keys is None and not tab.counter
    assert cnt.counter and cnt.noise_keys.dtype == np.uint64 and len(set(cnt.noise_keys)) == 30
    assert cnt.eps_meas.shape == (30, 2, 1, 15, 2) and not cnt.eps_meas.any()
    again = Scenarios.sample(COUNTER, 9, 30, 2, extra_waypoints=1)
    for f in ("landmarks", "start", "waypoints", "start_true", "noise_keys"):
        assert np.array_equal(getattr(again, f), getattr(cnt, f)), f
    sub = cnt.subset([4, 4, 0])
    assert np.array_equal(sub.noise_keys, cnt.noise_keys[[4, 4, 0]])
    assert np.array_equal(sub.waypoints, cnt.waypoints[[4, 4, 0]])
    assert tab.as_tables(Config()) is tab


def test_counter_worlds_have_the_tables_distribution():
    """Landmarks and start uniform over the world, headings uniform, waypoints min_leg to
    max_leg apart inside the world, the true start from the prior: the distribution of
    :mod:`slampilot.models.world`, compared with the tables layout's own draws."""
    cfg, n = COUNTER, 3000
    W, m = cfg.world.size, cfg.mdp
    cnt = Scenarios.from_keys(cfg, trial_keys(5, 15, np.arange(n)), 3)
    tab = Scenarios.sample(Config(), 5, n, 3)
    lm = cnt.landmarks.reshape(-1, 2) / W
    for c in range(2):
        assert stats.kstest(lm[:, c], "uniform").pvalue > 1e-3
        assert stats.kstest(cnt.start[:, c] / W, "uniform").pvalue > 1e-3
    assert stats.kstest((cnt.start[:, 2] + np.pi) / (2 * np.pi), "uniform").pvalue > 1e-3
    prev = np.concatenate([cnt.start[:, None, :2], cnt.waypoints[:, :-1]], axis=1)
    d = np.linalg.norm(cnt.waypoints - prev, axis=-1)
    assert d.min() >= m.min_leg - 1e-9 and d.max() <= m.max_leg + 1e-9
    assert cnt.waypoints.min() >= 0 and cnt.waypoints.max() <= W
    # the waypoints' positions (conditioned on staying inside) as the tables layout's
    for c in range(2):
        assert stats.ks_2samp(cnt.waypoints[:, :, c].ravel(),
                              tab.waypoints[:, :, c].ravel()).pvalue > 1e-3
    z = (cnt.start_true - cnt.start) / np.asarray(m.initial_pose_std)
    z[:, 2] = ((cnt.start_true[:, 2] - cnt.start[:, 2] + np.pi) % (2 * np.pi) - np.pi) \
        / m.initial_pose_std[2]
    assert np.allclose((z ** 2).mean(axis=0), 1.0, atol=0.12)
    assert stats.kstest(z.ravel(), "norm").pvalue > 1e-3


def test_trial_keys_are_distinct_and_depend_on_every_argument():
    k = trial_keys(3, 15, np.arange(1000))
    assert len(set(k.tolist())) == 1000
    assert trial_keys(3, 15, 7)[0] == k[7]
    assert trial_keys(4, 15, 7)[0] != k[7] and trial_keys(3, 16, 7)[0] != k[7]
    assert np.array_equal(trial_keys([3, 3], [15, 15], [7, 8]), k[7:9])


def test_a_waypoint_that_cannot_fit_is_reported():
    # No config the validation accepts gets here (mdp.min_leg < world.size / sqrt(2)): the
    # compiled fill says which row failed, and Scenarios turns it into a ConfigError.
    S, N, K = 3, 2, 2
    arrays = (np.zeros((S, N, 2)), np.zeros((S, 3)), np.zeros((S, K, 2)), np.zeros((S, 3)))
    keys = trial_keys(1, N, np.arange(S))
    assert fill_worlds(keys, np.arange(S), 10.0, 2.0, 3.0, (0.1, 0.1, 0.1), *arrays) == -1
    assert fill_worlds(keys[1:], np.array([1, 2]), 10.0, 20.0, 30.0, (0.1, 0.1, 0.1),
                       *arrays) == 1


def _drive(sim, sc, actions, legs):
    state = BatchState.fresh(sim.cfg, sc)
    outs = [sim.run(state, sc, leg, actions) for leg in range(legs)]
    return state, outs


@pytest.mark.parametrize("kind", ["inekf", "ekf"])
def test_kernel_on_keys_is_the_kernel_on_the_same_numbers_as_tables(kind):
    """The kernel computing each normal when it needs it drives exactly the legs it drives on
    tables holding those normals (so counter noise is common random numbers too)."""
    cfg = COUNTER.with_overrides([f"filter.kind={kind}"])
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, 4, 48, 2)
    actions = np.random.default_rng(1).integers(HAND, sim.n_actions, 48)
    a, outs_a = _drive(sim, sc, actions, 2)
    b, outs_b = _drive(sim, sc.as_tables(cfg), actions, 2)
    for f in ("true_pose", "mu", "P", "slot_of", "n_seen"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for oa, ob in zip(outs_a, outs_b):
        assert np.array_equal(oa.steps, ob.steps) and np.array_equal(oa.reward, ob.reward)
    assert a.n_seen.min() > 0  # the legs measured landmarks: their noise was read


def test_reference_backend_drives_counter_scenarios_as_tables():
    cfg = COUNTER
    sc = Scenarios.sample(cfg, 6, 6, 2)
    actions = np.array([HAND, 0, 12, 77, 151, 159])
    a, _ = _drive(LegSimulator(cfg), sc, actions, 2)
    b, _ = _drive(ReferenceLegSimulator(cfg), sc, actions, 2)
    assert np.array_equal(a.n_seen, b.n_seen)
    assert np.allclose(a.mu, b.mu, atol=1e-9, equal_nan=True)
    assert np.allclose(a.P, b.P, atol=1e-9)


def test_a_backend_that_reads_tables_refuses_keys():
    cfg = COUNTER
    sc = Scenarios.sample(cfg, 6, 2, 1)
    state = BatchState.fresh(cfg, sc)
    legs = LegArrays(sc.landmarks, np.arange(2), sc.waypoints[:, 0].copy(),
                     np.zeros(2, dtype=np.int64), sc.eps_motion, sc.eps_meas, np.arange(2),
                     np.zeros(2, dtype=np.int64), sc.noise_keys)
    with pytest.raises(SlampilotError, match="reads noise tables, not counter keys"):
        ReferenceLegSimulator(cfg).advance(state, legs)


@pytest.mark.parametrize("action", [HAND, 12], ids=["hand", "straight spline"])
def test_filter_is_consistent_on_counter_noise(action):
    """Monte-Carlo NEES of the default filter on counter noise: the pose bounds of the tables'
    test (tests/sim/test_consistency.py), and the same distributions of NEES and true error as
    on tables trials.  The mean map NEES is not bounded here: it is heavy-tailed (over five
    seeds of 800 hand legs it ranged 1.4-2.3 on tables and 1.1-2.5 on counter noise)."""
    trials = 800
    sim = LegSimulator(COUNTER)
    sc = Scenarios.sample(COUNTER, 20261217, trials, 1)
    state = BatchState.fresh(COUNTER, sc)
    out = sim.run(state, sc, 0, np.full(trials, action))
    assert not out.failed.any()
    m = state.metrics(sc, COUNTER.world.size)
    assert m["pose_nees"].mean() <= 4.5
    assert 2.0 <= np.median(m["pose_nees"]) <= 2.8
    assert np.nanmedian(m["map_nees"]) <= 1.2
    tab = Scenarios.sample(Config(), 20261217, trials, 1)
    st_t = BatchState.fresh(Config(), tab)
    LegSimulator(Config()).run(st_t, tab, 0, np.full(trials, action))
    m_t = st_t.metrics(tab, Config().world.size)
    for key in ("pose_nees", "map_nees", "pose_error_sq", "map_sse"):
        a, b = m[key], m_t[key]
        assert stats.mannwhitneyu(a[np.isfinite(a)], b[np.isfinite(b)]).pvalue > 1e-3, key


def test_training_with_counter_noise_is_seeded_and_redraws_keys_per_rollout(tmp_path):
    from slampilot.learning.psdp import sample_start_states, train_in_process

    cfg = COUNTER.with_overrides(["psdp.m1=10", "psdp.m2=2", "psdp.chunk=5"])
    sc = sample_start_states(cfg, 1, 0, 5)
    assert sc.counter and len(set(sc.noise_keys)) == 10  # each roll-out its own noise
    a = train_in_process(cfg, threads=1).to_bytes()
    b = train_in_process(cfg, threads=1).to_bytes()
    assert a == b
    tab = train_in_process(cfg.with_overrides(["noise.streams=tables"]), threads=1)
    assert tab.config.noise.streams == "tables"


def test_bad_streams_value_is_a_config_error():
    with pytest.raises(ConfigError, match="noise.streams"):
        Config().with_overrides(["noise.streams=lazy"])


def test_commands_run_on_counter_trials(tmp_path, capsys):
    """``evaluate``-style comparisons, ``drive`` and ``explore`` (with obstacles) on counter
    trials: seeded, finite, and the evaluation's trials are the keyed ones."""
    import json

    from slampilot.cli import main
    from slampilot.controllers import HandController
    from slampilot.evaluation import compare, evaluation_scenarios
    from slampilot.controllers import from_spec
    from slampilot.exploration.explore import explore
    from slampilot.exploration.planners import planner_from_name

    cfg = COUNTER.with_overrides(["psdp.horizon=2"])
    sets = evaluation_scenarios(cfg, 12, 2, (5, 15), 3, cfg.lookahead)
    assert all(s.counter for s in sets)
    assert np.array_equal(sets[1].noise_keys, trial_keys(3, 15, np.arange(6)))
    runs = [compare([HandController()], cfg, 12, 2, (5, 15), 3) for _ in range(2)]
    for res_a, res_b in zip(runs[0].results["hand"], runs[1].results["hand"]):
        assert np.all(np.isfinite(res_a.pose_uncertainty)) and np.all(res_a.pose_nees > 0)
        assert np.array_equal(res_a.pose_error_sq, res_b.pose_error_sq)

    out = tmp_path / "d.json"
    assert main(["drive", "--set", "noise.streams=counter", "--controller", "hand", "--legs", "2",
                 "--seed", "4", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["pose_uncertainty"] > 0 and np.isfinite(d["pose_error_sq"])

    ecfg = COUNTER.with_overrides(["obstacles.count=5"])
    a, b = (explore(ecfg, planner_from_name("frontier", ecfg), from_spec("hand", ecfg), 45.0, 1)
            for _ in range(2))
    assert a.path_length_m > 0 and a.coverage > 0
    assert (a.pose_error_sq, a.map_sse, a.coverage) == (b.pose_error_sq, b.map_sse, b.coverage)
