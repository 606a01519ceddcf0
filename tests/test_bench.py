"""``slampilot bench`` (:mod:`slampilot.bench`, the short probe) and the full harness
``benchmarks/engine.py``: a smoke run of each, and the flop count of the cost model on legs small
enough to count by hand.

No timing is asserted: the figures depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from slampilot.cli import main

KEYS = ("legs_per_second", "reference_legs_per_second", "speedup_vs_reference", "decision_ms",
        "batched_decisions_per_second", "projected_paper_T4_s")
ENGINE = Path(__file__).resolve().parents[1] / "benchmarks" / "engine.py"


@pytest.fixture(scope="module")
def engine():
    """``benchmarks/engine.py`` as a module (it is a script of the repository, not the package)."""
    if not ENGINE.is_file():
        pytest.skip("benchmarks/engine.py is not beside the tests (not a repository checkout)")
    spec = importlib.util.spec_from_file_location("slampilot_bench_engine", ENGINE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_bench_probe_cli(tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = main(["bench", "--quick", "--legs", "300", "--reference-legs", "5", "--json", str(out),
               "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0
    r = json.loads(out.read_text())
    for k in KEYS:
        assert isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0, k
    assert r["legs"]["agree"]
    assert r["legs"]["engine_legs"] == 300 and r["legs"]["reference_legs"] == 5
    p = r["protocol"]
    # 1.6 million legs of roll-outs and 6,000 of the hand roll-in (m1 (t - 1) for step t)
    assert p["counts"]["legs"] == 1_606_000 and p["counts"]["decisions"] == 960_000
    assert sum(p["parts_s"].values()) == pytest.approx(r["projected_paper_T4_s"])
    t = r["filters"]["textbook"]
    assert t["agree"] and t["speedup_vs_reference"] > 0
    for kind in ("default", "textbook"):
        c = r["cost_model"][kind]
        assert c["seen_check"]["mismatched"] == 0
        assert 0 < c["fraction_of_peak"] <= 1 and c["achieved_gflops"] > 0
    cost = r["cost_model"]
    assert cost["default"]["flops_per_leg"] > cost["textbook"]["flops_per_leg"]
    assert "GFLOP/s" in text and "peak" in text
    assert "projected" in text and "legs/s" in text


def test_engine_harness_quick(engine, tmp_path, capsys):
    out = tmp_path / "bench.json"
    rc = engine.main(["--quick", "--legs", "300", "--reference-legs", "5", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    r = json.loads(out.read_text())
    for k in KEYS:
        assert isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0, k
    assert r["legs"]["agree"]
    assert r["legs"]["engine_legs"] == 300 and r["legs"]["reference_legs"] == 5
    cost = r["cost_model"]
    assert cost["flops_per_leg"] > 0 and cost["achieved_gflops"] > 0
    assert cost["seen_check"]["mismatched"] == 0
    assert all(v > 0 for v in cost["fraction_of"].values())
    assert all(v > 0 for v in cost["machine"].values() if isinstance(v, float))
    p = r["protocol"]
    # 1.6 million legs of roll-outs and 6,000 of the hand roll-in (m1 (t - 1) for step t)
    assert p["counts"]["legs"] == 1_606_000 and p["counts"]["decisions"] == 960_000
    assert sorted(p["chunk_times"]) == ["1", "2", "3", "4"]
    assert r["projected_paper_T4_from_rates_s"] > 0
    assert "projected" in text and "legs/s" in text and "GFLOP/s" in text


def test_flop_formulas():
    from slampilot.costmodel import flops_init, flops_predict, flops_update

    assert flops_predict(3) == 4 * 3 + 37 == 49
    assert flops_init(3) == 4 * 3 + 33 == 45
    assert flops_update(5) == 2 * 25 + 21 * 5 + 50 == 205
    assert np.array_equal(flops_update(np.array([3, 33])), [2 * 9 + 63 + 50, 2 * 1089 + 693 + 50])


def test_leg_flops_by_hand():
    from slampilot.costmodel import flops_init, flops_predict, flops_update, leg_flops

    path = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.4, 0.0, 0.0]])
    # Landmark 0 in range at both steps, landmark 1 out of range throughout.
    lm = np.array([[5.0, 0.0], [30.0, 30.0]])
    r = leg_flops(path, lm, np.zeros(2, bool), max_range=10.0, half_fov=np.pi)
    # step 1: predict at n = 3, initialise at n = 3; step 2: predict at 5, update at 5.
    assert (r["predict"], r["init"], r["update"]) == (49 + 57, 45, 205)
    assert r["flops"] == 49 + 45 + 57 + 205 == 356
    assert (r["steps"], r["inits"], r["updates"]) == (2, 1, 1)
    assert r["sense"] == 6 * 2 * 2 + 9 * 2 and r["motion"] == 22 * 2
    assert r["seen"].tolist() == [True, False]

    # Two landmarks seen at the same step: the second's initialisation (or update) comes after
    # the first's, at the active dimension the first one left.
    one = path[:2]
    lm2 = np.array([[5.0, 0.0], [6.0, 0.0]])
    r = leg_flops(one, lm2, np.zeros(2, bool), 10.0, np.pi)
    assert r["flops"] == flops_predict(3) + flops_init(3) + flops_init(5) == 49 + 45 + 53
    r = leg_flops(one, lm2, np.array([True, False]), 10.0, np.pi)
    assert r["flops"] == flops_predict(5) + flops_update(5) + flops_init(5) == 57 + 205 + 53
    r = leg_flops(one, lm2, np.array([False, True]), 10.0, np.pi)
    assert r["flops"] == flops_predict(5) + flops_init(5) + flops_update(7) == 57 + 53 + 295
    assert r["sum_n_update"] == 7

    # Field of view: a landmark behind the robot is not measured with a 90-degree sensor.
    behind = np.array([[-5.0, 0.0]])
    r = leg_flops(one, behind, np.zeros(1, bool), 10.0, np.deg2rad(90.0) / 2)
    assert r["flops"] == flops_predict(3) and r["inits"] == 0
    assert not r["seen"].any()

    # The first look senses from the start before any command: no prediction before it.
    r = leg_flops(one, lm[:1], np.zeros(1, bool), 10.0, np.pi, first_look=True)
    assert (r["predict"], r["init"], r["update"]) == (flops_predict(5), flops_init(3),
                                                      flops_update(5)) == (57, 45, 205)
    assert r["steps"] == 1 and (r["inits"], r["updates"]) == (1, 1)

    # The right-invariant update adds its re-anchoring over the covariance's triangle.
    r = leg_flops(path, lm, np.zeros(2, bool), 10.0, np.pi, invariant=True)
    assert r["update"] == flops_update(5, invariant=True) == 205 + (6 * 25 + 37 * 5) // 2 + 8

    # Nearer than min_range: not measured.
    near = np.array([[0.5, 0.0]])
    r = leg_flops(one, near, np.zeros(1, bool), 10.0, np.pi, min_range=1.0)
    assert r["flops"] == flops_predict(3) and r["inits"] == 0


def test_bench_times_the_given_policy_file(tmp_path, capsys):
    """``--policy FILE``: the decisions timed are that file's (its SVM's support vectors,
    classes and features are reported) and no representative policy is trained."""
    from slampilot.learning import load_policy

    policy_file = Path(__file__).resolve().parent / "data" / "v0.1.0-one-step.policy"
    step = load_policy(policy_file).steps[0]
    out = tmp_path / "bench.json"
    rc = main(["bench", "--policy", str(policy_file), "--quick", "--legs", "60",
               "--reference-legs", "2", "--json", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    r = json.loads(out.read_text())
    assert r["policy"] == {"source": "file", "horizon": 1, "file": str(policy_file)}
    assert r["policy_horizon"] == 1
    d = r["decisions"]
    assert (d["support_vectors"], d["classes"], d["features"]) == \
        (step.n_support_vectors, step.n_classes, step.n_features)
    assert d["decision_ms"] > 0 and d["batched_decisions_per_second"] > 0
    assert "training the representative" not in captured.err
    assert "bench: decisions" in captured.err


def test_projection_from_rates_by_hand():
    """The paper's T = 4 protocol (m1 = 1000, 160 actions, m2 = 1; the paper's fresh start
    states): 1.6 million legs at 10,000 legs/s, 960,000 batched decisions at 20,000 per second on
    each of 2 cores, 4 fits of 3 s."""
    from slampilot.bench import paper_config, projected_from_rates

    cfg = paper_config().replace(psdp={"start_states": "fresh"})
    p = projected_from_rates(cfg, 10_000.0, 20_000.0, 3.0, 2)
    assert p["counts"]["legs"] == 1000 * 160 * (4 + 3 + 2 + 1) == 1_600_000
    assert p["counts"]["decisions"] == 1000 * 160 * (3 + 2 + 1 + 0) == 960_000
    assert p["parts_s"] == pytest.approx({"legs": 160.0, "decisions": 24.0, "fits": 12.0})
    assert p["seconds"] == pytest.approx(196.0)


@pytest.mark.parametrize("invariant", [False, True])
def test_engine_update_loop_is_the_engines_update(invariant):
    """The cost model's loop runs the engine's own pass: one rep against the formula in NumPy
    (upper triangle; the invariant pass adds c p2^T + p2 c^T + p22 c c^T)."""
    from slampilot.costmodel import engine_update_loop, update_flops

    rng = np.random.default_rng(4)
    n = 11
    A = rng.standard_normal((n, n))
    P = A @ A.T
    mu = rng.standard_normal(n)
    work = rng.standard_normal((7, n))
    i00, i01, i11, nu0, nu1 = 0.9, 0.1, 0.7, 0.3, -0.2
    K = np.stack([work[0] * i00 + work[1] * i01, work[0] * i01 + work[1] * i11])
    want = P - K.T @ work[:2]
    if invariant:
        c, p2 = work[5], work[6]
        want = want + np.outer(c, p2) + np.outer(p2, c) + 1e-3 * np.outer(c, c)
    got_P, got_mu, w = P.copy(), mu.copy(), work.copy()
    engine_update_loop(got_P, got_mu, w, i00, i01, i11, nu0, nu1, 1, invariant)
    iu = np.triu_indices(n)
    np.testing.assert_allclose(got_P[iu], want[iu], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got_mu, mu + K.T @ [nu0, nu1], rtol=1e-12, atol=1e-12)
    assert update_flops(n, invariant) == (5 * n * n + 16 * n if invariant else 2 * n * n + 12 * n)


def test_the_flop_counts_refuse_what_they_cannot_count():
    """Before: ``flops_predict('a')`` was NumPy's TypeError, 3.5 a fractional count, and a
    1-D path an IndexError inside ``leg_flops``."""
    from slampilot.costmodel import flops_init, flops_predict, flops_update, leg_flops
    from slampilot.errors import InputError

    for f in (flops_predict, flops_init, flops_update):
        for n in ("a", 3.5, 2, np.array([3, 1]), True):
            with pytest.raises(InputError, match="active dimension must be whole and >= 3"):
                f(n)
    lm, seen = np.zeros((2, 2)), np.zeros(2, bool)
    for path, landmarks, seen0 in ((np.zeros(3), lm, seen), (np.zeros((4, 2)), lm, seen),
                                   (np.zeros((4, 3)), lm, np.zeros(1, bool)),
                                   (np.zeros((4, 3)), lm, np.zeros(2)),
                                   (np.zeros((4, 3)), lm[0], seen)):
        with pytest.raises(InputError, match="leg_flops: expected a path"):
            leg_flops(path, landmarks, seen0, 10.0, np.pi)


def test_the_flop_formulas_count_what_the_kernels_do():
    """The cost model's formulas against the filter kernels run as Python on a counting number
    (``tests/_flop_counter.py``): predictions and initialisations exactly; the textbook update
    plus the 2 n differences of the ``P H^T`` rows that the source writes once per column and
    the model counts once (the compiler shares them); the invariant update within 2 % (its
    formula is the halved approximation written beside ``INVARIANT_FLOPS``)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from slampilot.costmodel import flops_init, flops_predict, flops_update

    script = Path(__file__).with_name("_flop_counter.py")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert [r["n"] for r in rows] == [5, 9, 15]
    for r in rows:
        n = np.int64(r["n"])
        assert r["predict"] == flops_predict(n), r
        assert r["init"] == flops_init(n), r
        assert r["update"] == flops_update(n) + 2 * n, r
        assert abs(r["update_invariant"] / flops_update(n, invariant=True) - 1) < 0.02, r
