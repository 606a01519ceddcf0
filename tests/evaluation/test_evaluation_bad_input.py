"""What the evaluation's library calls refuse: counts that are not whole numbers (before, a
float was truncated: 2.5 trials ran 2, a landmark count of 2.7 ran 2, True successes counted
1), confidences and shapes that give wrong intervals, NaN counted as a loss, a matrix that is
not a covariance, and arguments that were tracebacks."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config
from slampilot.controllers import HandController
from slampilot.errors import ArgumentError, InputError, SlampilotError
from slampilot.evaluation import compare, evaluation_scenarios
from slampilot.evaluation.statistics import (bootstrap_gain_interval, fraction_better,
                                             mean_interval, wilson_interval,
                                             win_probability_if_consistent)

CFG = Config()


@pytest.mark.parametrize("kw, needle", [
    (dict(trials=2.5), "trials: must be a whole number >= 1, got 2.5"),
    (dict(trials=True), "trials: must be a whole number >= 1, got True"),
    (dict(trials=None), "trials: must be a whole number >= 1, got None"),
    (dict(trials=0), "trials: must be a whole number >= 1, got 0"),
    (dict(legs=1.5), "legs: must be a whole number >= 1, got 1.5"),
    (dict(legs="2"), "legs: must be a whole number >= 1, got '2'"),
    (dict(landmark_counts=[2.7]), r"landmark_counts: must be a non-empty list .* \[2.7\]"),
    (dict(landmark_counts=[float("nan")]), "landmark_counts: must be a non-empty list"),
    (dict(landmark_counts=5), "landmark_counts: must be a list of whole numbers, got 5"),
    (dict(landmark_counts=[]), r"landmark_counts: must be a non-empty list .* \[\]"),
    (dict(controllers=None), "controllers: must be a list of controllers, got None"),
    (dict(controllers=[]), "controllers: must be a non-empty list of controllers"),
    (dict(controllers=["hand"]), "controllers: must be a non-empty list of controllers"),
    (dict(cfg=None), "cfg: must be a Config, got NoneType"),
])
def test_compare_refuses_sizes_and_arguments_before_any_work(kw, needle):
    args = dict(controllers=[HandController()], cfg=CFG, trials=2, legs=1,
                landmark_counts=[5], seed=0)
    args.update(kw)
    with pytest.raises(ArgumentError, match=needle):
        compare(**args)


def test_evaluation_scenarios_checks_what_it_used_to_truncate():
    with pytest.raises(ArgumentError, match="trials: must be a whole number"):
        evaluation_scenarios(CFG, 2.9, 1, [5], 0)
    with pytest.raises(ArgumentError, match="lookahead: must be a whole number >= 1"):
        evaluation_scenarios(CFG, 2, 1, [5], 0, lookahead=1.5)
    with pytest.raises(SlampilotError, match="landmark counts must be distinct"):
        evaluation_scenarios(CFG, 2, 1, [5, 5], 0)
    sets = evaluation_scenarios(CFG, np.int64(3), np.int64(1), np.array([2, 5]), 0)
    assert [len(s) for s in sets] == [2, 1]


@pytest.mark.parametrize("args, needle", [
    ((2.7, 5), "successes must be a whole number, got 2.7"),
    ((3, 5.9), "n must be a whole number, got 5.9"),
    ((True, True), "successes must be a whole number, got True"),
    ((float("nan"), 5), "successes must be a whole number"),
    ((0, 0), "n must be >= 1, got 0"),
    ((-1, 5), r"successes must be in 0..5, got -1"),
    ((1, 5, float("nan")), "z must be finite and > 0"),
    ((1, 5, "x"), "z must be a number, got 'x'"),
])
def test_wilson_interval_refuses_what_it_truncated(args, needle):
    with pytest.raises(InputError, match=needle):
        wilson_interval(*args)


def test_wilson_interval_still_takes_numpy_counts():
    assert wilson_interval(np.int64(3), np.int32(5)) == wilson_interval(3, 5)


@pytest.mark.parametrize("kw, needle", [
    (dict(confidence=-0.5), r"confidence must be in \(0, 1\), got -0.5"),
    (dict(confidence=2), r"confidence must be in \(0, 1\), got 2"),
    (dict(confidence="high"), "confidence must be a number"),
    (dict(x=[[1.0, 2.0], [3.0, 4.0]]), r"expected values \(n,\), got shape \(2, 2\)"),
])
def test_mean_interval_refuses_a_wrong_confidence_or_shape(kw, needle):
    """Before: a confidence of -0.5 gave an interval with lo > hi, 2 a NaN one, and a 2-D
    input was flattened."""
    args = dict(x=[1.0, 2.0, 3.0])
    args.update(kw)
    with pytest.raises(InputError, match=needle):
        mean_interval(**args)


def test_fraction_better_refuses_unpaired_values_and_nan():
    with pytest.raises(InputError, match=r"paired values \(n,\) and \(n,\), got \(3,\) and "
                                         r"\(1,\)"):
        fraction_better([1.0, 2.0, 3.0], [2.0])  # before: broadcast, n = 3
    with pytest.raises(InputError, match="every value must be finite"):
        fraction_better([np.nan, np.nan], [1.0, 1.0])  # before: two losses
    assert fraction_better([1.0, 3.0], [2.0, 2.0])["wins"] == 1


def test_win_probability_refuses_what_is_not_a_covariance():
    rng = np.random.default_rng(0)
    eye = np.eye(3)[None]
    with pytest.raises(InputError, match="not positive semi-definite"):
        win_probability_if_consistent(-eye, eye, rng, 16)  # before: [1.]
    with pytest.raises(InputError, match="rng must be a numpy.random.Generator, got NoneType"):
        win_probability_if_consistent(eye, eye, None, 16)
    with pytest.raises(InputError, match="draws must be an integer >= 1"):
        win_probability_if_consistent(eye, eye, rng, 0)
    # A PSD covariance with a zero eigenvalue, and rounding a few ulps below zero, are fine.
    flat = np.diag([1.0, 1.0, 0.0])[None] + np.full((1, 3, 3), 1e-18)
    assert 0.0 <= win_probability_if_consistent(flat, eye, rng, 64)[0] <= 1.0


@pytest.mark.parametrize("kw, needle", [
    (dict(n_boot=0), "n_boot must be a whole number >= 1, got 0"),
    (dict(n_boot=-1), "n_boot must be a whole number >= 1, got -1"),
    (dict(confidence=1.5), r"confidence must be in \(0, 1\), got 1.5"),
    (dict(oracle=[0.0, 1.0]), r"expected paired values \(n,\), got \(3,\), \(3,\) and \(2,\)"),
])
def test_bootstrap_gain_interval_refuses_bad_sizes(kw, needle):
    """Before: IndexError, 'negative dimensions', NumPy's quantile message."""
    args = dict(hand=[3.0, 2.0, 4.0], learned=[2.0, 1.5, 3.0], oracle=[1.0, 1.0, 2.0], seed=0)
    args.update(kw)
    with pytest.raises(InputError, match=needle):
        bootstrap_gain_interval(**args)
    with pytest.raises(ArgumentError, match="seed: must be >= 0, got -1"):
        bootstrap_gain_interval([3.0, 2.0], [2.0, 1.0], [1.0, 1.0], seed=-1)


@pytest.fixture(scope="module")
def small():
    from slampilot.config import load_config
    from slampilot.sim import LegSimulator, Scenarios

    cfg = load_config(None, ["actions.start_tangent=[1.0]", "actions.arrival_tangent=[1.0]",
                             "actions.heading_offsets_deg=[0.0]"])
    return LegSimulator(cfg), Scenarios.sample(cfg, 0, 3, 1), Scenarios.sample(cfg, 0, 3, 2)


def test_the_ceilings_refuse_what_they_would_misjudge_or_skip(small):
    """Before: a chunk of -1 yielded nothing, two-leg trials were judged on leg 0 without a
    word, an empty list or a block of 0 was a NumPy or ``range`` traceback."""
    from slampilot.evaluation import ceilings as ceil

    sim, one, two = small
    with pytest.raises(ArgumentError, match="chunk: must be a whole number >= 1, got -1"):
        list(ceil.every_action(sim, one, chunk=-1))
    with pytest.raises(ArgumentError, match=r"expected one-leg trials, got 3 trial\(s\) of 2"):
        ceil.grid_ceiling(sim, [two])
    with pytest.raises(ArgumentError, match="scenario_sets: expected at least one set"):
        ceil.grid_ceiling(sim, [])
    with pytest.raises(ArgumentError, match=r"trials: expected one-leg trials, got 0"):
        ceil.action_means(sim, one.subset([]))
    for kw, needle in ((dict(block=0), "block: must be a whole number >= 1, got 0"),
                       (dict(block=-1), "block: must be a whole number >= 1, got -1"),
                       (dict(select_draws="9"), "select_draws: must be a whole number >= 4"),
                       (dict(judge_draws=float("nan")), "judge_draws: must be a whole number"),
                       (dict(seed=-1), "seed: must be >= 0, got -1")):
        args = dict(seed=0, select_draws=4, judge_draws=1)
        args.update(kw)
        with pytest.raises(ArgumentError, match=needle):
            ceil.knowledge_ceiling(sim, [one], **args)
    assert len(list(ceil.every_action(sim, one, chunk=2))) == 2
