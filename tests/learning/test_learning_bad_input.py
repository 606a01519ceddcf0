"""What training, the SVM, the benchmarks' and the reproduction's library calls and the C
export refuse.  Before: ``train(cfg, ".")`` (and ``slampilot train --out .``) was a traceback
from ``Path.with_name``, a callback of 5 failed after the checkpoint was made, 4.9 legs of
deep-RL training ran 4, ``constant(True, 4)`` answered class 1, ``C=True`` trained, step 0 or
T + 1 of PSDP gave start states, negative counts gave negative rates and a source name with
``*/`` ended the C header's comment."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config
from slampilot.cli import main
from slampilot.config import load_config
from slampilot.errors import ArgumentError, InputError, SlampilotError
from slampilot.learning import psdp
from slampilot.learning.svm import OneStepClassifier
from slampilot.learning.training import train

TINY = ["actions.start_tangent=[1.0]", "actions.arrival_tangent=[1.0]",
        "actions.heading_offsets_deg=[0.0]", "psdp.m1=10", "psdp.horizon=2"]


@pytest.mark.parametrize("out, needle", [
    (".", r"out: \. is a folder"), ("/", "out: / is a folder"), ("a/..", r"a/\.\. is a folder"),
    ("", "must be the path of the policy file, got ''"),
    (None, "must be the path of the policy file, got None"),
])
def test_train_refuses_an_out_that_is_no_file_name(out, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ArgumentError, match=needle):
        train(load_config(None, TINY), out, workers=1)
    assert not list(tmp_path.iterdir())


def test_the_command_line_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--out", ".", "--set", "psdp.m1=10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["slampilot: error: --out: . is a folder"]


@pytest.mark.parametrize("kw", [dict(callback=5), dict(on_chunk="x")])
def test_train_refuses_callbacks_that_cannot_be_called_before_the_checkpoint(kw, tmp_path):
    out = tmp_path / "p.policy"
    with pytest.raises(ArgumentError, match="must be callable"):
        train(load_config(None, TINY), out, workers=1, **kw)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("kw, needle", [
    (dict(inputs=["cfg.toml"]), "inputs: must map names to paths, got \\['cfg.toml'\\]"),
    (dict(inputs={"the config": 5}), "the config: must be a path, got 5"),
    (dict(scheduler=8786), r"scheduler: must be the scheduler's address \(tcp://HOST:PORT\)"),
    (dict(scheduler=b"tcp://x:1"), "scheduler: must be the scheduler's address"),
])
def test_train_refuses_inputs_and_schedulers_of_other_types_before_the_checkpoint(kw, needle,
                                                                                tmp_path):
    """Before: ``inputs=[...]`` was an AttributeError of ``.items()`` and a scheduler of 8786
    went on to Dask's TypeError after the checkpoint folder was made."""
    with pytest.raises(ArgumentError, match=needle):
        train(load_config(None, TINY), tmp_path / "p.policy", **kw)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("call, needle", [
    (lambda: OneStepClassifier.constant(True, 4), "label must be a whole number, got True"),
    (lambda: OneStepClassifier.constant(1.5, 4), "label must be a whole number, got 1.5"),
    (lambda: OneStepClassifier.constant(0, True), "n_features must be a whole number >= 1"),
    (lambda: OneStepClassifier.constant(0, -1), "n_features must be a whole number >= 1"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], True, 0.5), "C must be a finite"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], 1.0, True), "gamma must be a finite"),
    (lambda: OneStepClassifier.fit(np.eye(3), [1, 1, 1], -1.0, 0.5), "C must be a finite"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], 1.0, "scale"), "gamma must be a fin"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], 1.0, 0.5,
                                   sample_weight=[1.0, np.nan, 1.0]), "sample_weight must be"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], 1.0, 0.5, sample_weight=2.0),
     r"sample_weight must be \(3,\)"),
    (lambda: OneStepClassifier.fit(np.eye(3), [0, 1, 1], 1.0, 0.5,
                                   sample_weight=[0.0, 0.0, 0.0]), "not all zero"),
])
def test_the_svm_refuses_bools_and_bad_weights_as_input_errors(call, needle):
    with pytest.raises(InputError, match=needle) as err:
        call()
    assert isinstance(err.value, ValueError)  # still one for the callers that catch one


@pytest.mark.parametrize("t", [0, 3, True, 1.0, -5])
def test_psdp_steps_outside_the_horizon_are_refused(t):
    cfg = load_config(None, TINY)
    with pytest.raises(ArgumentError, match="t: must be a PSDP step from 1 to 2"):
        psdp.sample_start_states(cfg, t, 0, 2)
    with pytest.raises(ArgumentError, match="t: must be a PSDP step"):
        psdp.legs_per_step(cfg, t)
    with pytest.raises(ArgumentError, match="t: must be a PSDP step"):
        psdp.rollin_legs(cfg, t)


@pytest.mark.parametrize("kw, needle", [(dict(count=-1), "count: must be a whole number >= 1"),
                                        (dict(count=2.0), "count: must be a whole number"),
                                        (dict(first=-1), "first: must be a whole number >= 0")])
def test_start_state_counts_are_whole_numbers(kw, needle):
    args = dict(first=0, count=2)
    args.update(kw)
    with pytest.raises(ArgumentError, match=needle):
        psdp.sample_start_states(load_config(None, TINY), 1, **args)


def test_deep_rl_budgets_and_settings_are_checked_before_training():
    pytest.importorskip("stable_baselines3")
    from slampilot.learning.deep_rl import DeepRLSettings, train_network

    cfg = load_config(None, TINY)
    for legs in (4.9, True, float("nan"), "abc"):
        with pytest.raises(ArgumentError, match="legs: must be a whole number of legs >= 1"):
            train_network(cfg, "ppo", legs=legs)
    with pytest.raises(ArgumentError, match="envs: 5000 sub-environments: between 1 and 1000"):
        train_network(cfg, "ppo", legs=4, settings=DeepRLSettings(envs=5000))  # not legs' fault
    with pytest.raises(ArgumentError, match="envs: '2' sub-environments"):
        train_network(cfg, "ppo", legs=4, settings=DeepRLSettings(envs="2"))
    with pytest.raises(ArgumentError, match="settings: must be DeepRLSettings, got dict"):
        train_network(cfg, "ppo", legs=4, settings={})
    # Before: torch's RuntimeError, Stable-Baselines3's AssertionError, a NaN learning rate's
    # ValueError, a zero-width network trained.
    for kw, needle in ((dict(torch_threads=0), "torch_threads: must be a whole number >= 1"),
                       (dict(ppo_batch=0), "ppo_batch: must be a whole number >= 1"),
                       (dict(learning_rate=float("nan")), "learning_rate: must be a finite"),
                       (dict(net=(0,)), r"net: must be layer widths >= 1, got \(0,\)"),
                       (dict(net=()), "net: must be layer widths")):
        with pytest.raises(ArgumentError, match=needle):
            train_network(cfg, "ppo", legs=4, settings=DeepRLSettings(envs=2, **kw))


def test_benchmark_and_reproduction_counts_are_checked():
    from slampilot.bench import bench_legs, paper_config, projected_from_rates
    from slampilot.reproduce import decision_time_ms

    for kw, needle in ((dict(n_engine_legs=0), "n_engine_legs: must be a whole number >= 1"),
                       (dict(n_engine_legs=2.5), "n_engine_legs: must be a whole number"),
                       (dict(n_reference_legs=-1), "n_reference_legs: must be a whole number"),
                       (dict(chunk=0), "chunk: must be a whole number >= 1"),
                       (dict(chunk=-1), "chunk: must be a whole number >= 1")):
        with pytest.raises(ArgumentError, match=needle):
            bench_legs(Config(), **kw)
    for m1 in (2.7, True):
        with pytest.raises(SlampilotError, match="psdp.m1 must be an integer"):
            paper_config(Config(), m1=m1)
    cfg4 = paper_config(Config())
    for kw, needle in ((dict(legs_ps=-1.0), "legs_ps: must be a finite rate > 0"),
                       (dict(decisions_ps=0.0), "decisions_ps: must be a finite rate > 0"),
                       (dict(fit_s=np.nan), "fit_s: must be finite seconds >= 0"),
                       (dict(cores=0), "cores: must be a whole number >= 1")):
        args = dict(legs_ps=1e4, decisions_ps=1e5, fit_s=1.0, cores=2)
        args.update(kw)
        with pytest.raises(ArgumentError, match=needle):
            projected_from_rates(cfg4, **args)
    for reps in (0, -10, 2.5):
        with pytest.raises(ArgumentError, match="reps: must be a whole number >= 1"):
            decision_time_ms(None, None, None, reps=reps)
    from slampilot.reproduce import reproduce

    with pytest.raises(ArgumentError, match=r"scale: must be one of quick, paper, got \['quick'\]"):
        reproduce(scale=["quick"])  # before: TypeError, unhashable
    with pytest.raises(ArgumentError, match="config: must be a Config .* got str"):
        reproduce(config="x.toml")  # before: AttributeError


def test_the_c_header_keeps_its_source_name_inside_its_comment():
    from slampilot.learning.export_c import policy_header
    from slampilot.learning.policy import Policy

    cfg = load_config(None, TINY)
    steps = [OneStepClassifier.constant(0, 3 * cfg.lookahead) for _ in range(2)]
    text = policy_header(Policy(cfg, steps), source="x */ #error injected /*\nnext")
    first = text.split("*/", 1)[0]
    assert "#error injected" in first and "\n#error" not in text  # still inside the comment
    for bad in (None, "policy", {}):
        with pytest.raises(SlampilotError, match="expected a Policy|only PSDP"):
            policy_header(bad)


def test_plots_refuse_reports_with_nothing_to_draw(tmp_path):
    """Before: an IndexError, matplotlib's ValueError, a KeyError or an empty figure."""
    from types import SimpleNamespace

    from slampilot.plots import plot_evaluation_metrics, plot_fraction_better, plot_noise_fits

    with pytest.raises(InputError, match="the report has no controllers"):
        plot_evaluation_metrics(SimpleNamespace(controllers={}), tmp_path / "m.png")
    no_metrics = SimpleNamespace(controllers={"hand": SimpleNamespace(metrics={})})
    with pytest.raises(InputError, match="none of the metrics it draws"):
        plot_evaluation_metrics(no_metrics, tmp_path / "m.png")
    with pytest.raises(InputError, match="the report has no landmark counts"):
        plot_fraction_better(SimpleNamespace(by_landmarks={}), tmp_path / "f.png")
    one = SimpleNamespace(by_landmarks={5: SimpleNamespace(fraction_better={"map_sse": None})})
    with pytest.raises(InputError, match=r"metrics must be some of map_sse, got \['bogus'\]"):
        plot_fraction_better(one, tmp_path / "f.png", metrics=("bogus",))
    with pytest.raises(InputError, match="no fits to draw"):
        plot_noise_fits([], tmp_path / "n.png")
    assert not list(tmp_path.iterdir())


def test_run_psdp_refuses_an_executor_that_runs_nothing():
    """Before: AttributeError for None, and for an executor that yields nothing NumPy's "need
    at least one array to concatenate" from the SVM fit."""
    from types import SimpleNamespace

    cfg = load_config(None, TINY)
    with pytest.raises(ArgumentError, match="executor: must have a map"):
        psdp.run_psdp(cfg, None)
    lazy = SimpleNamespace(name="lazy", map=lambda fn, args: iter(()))
    with pytest.raises(SlampilotError, match=r"PSDP step 2: the executor returned no result "
                                             r"for chunk\(s\) \[0\]"):
        psdp.run_psdp(cfg, lazy)


def test_figure_helpers_refuse_other_shapes_and_impossible_sizes(tmp_path):
    """Before: matplotlib's ValueError for a dpi of 0, NumPy's for a 3 x 3 covariance, and a
    negative nsigma drew an ellipse."""
    from slampilot.drawing import covariance_ellipse, save_figure, subplots

    fig, ax = subplots()
    for cov in (np.eye(3), np.ones(2)):
        with pytest.raises(InputError, match=r"expected a mean \(2,\) and a covariance \(2, 2\)"):
            covariance_ellipse(ax, [0.0, 0.0], cov)
    for nsigma in (-1.0, float("nan"), True):
        with pytest.raises(InputError, match="nsigma must be finite and > 0"):
            covariance_ellipse(ax, [0.0, 0.0], np.eye(2), nsigma)
    for dpi in (0, -5, 2.5, float("nan")):
        with pytest.raises(InputError, match="dpi must be a whole number from 10 to 2400"):
            save_figure(fig, tmp_path / "f.png", dpi=dpi)
    assert not list(tmp_path.iterdir())
    assert covariance_ellipse(ax, [0.0, 0.0], np.eye(2)) is not None


def test_the_cost_model_and_its_legs_refuse_impossible_counts():
    """Before: OverflowError for -1 or -2 legs, ZeroDivisionError for 0, a rate of 0.0."""
    from slampilot.bench import random_legs
    from slampilot.costmodel import bench_cost_model, best_rate, machine_rates

    with pytest.raises(ArgumentError, match="n: must be a whole number >= 0, got -1"):
        random_legs(Config(), -1, 0, 160)
    for n in (0, -2):
        with pytest.raises(ArgumentError, match="n_legs: must be a whole number >= 1"):
            bench_cost_model(Config(), n_legs=n)
    with pytest.raises(ArgumentError, match="repeats: must be a whole number >= 1, got 0"):
        best_rate(lambda: None, 1.0, 0)
    with pytest.raises(ArgumentError, match="n_small: must be a whole number >= 1, got 0"):
        machine_rates(n_small=0)
    assert len(random_legs(Config(), 0, 0, 160)[0]) == 0


def test_a_training_record_without_every_steps_figures_is_refused():
    with pytest.raises(ArgumentError, match=r"figures: no figures of step\(s\) \[1, 2\] of 2"):
        psdp.training_record(load_config(None, TINY), {})  # before: KeyError: 1
