#!/usr/bin/env python
"""Mutation testing of slampilot's wiring and models: plant known bugs, one at a time, and see
whether the tests that should notice them do.

Usage::

    python tools/mutation.py [--json OUT] [--only ID,ID,...] [--list] [--keep]
                             [--timeout SECONDS]

Each mutant is one textual change to one source file (a sign, an off-by-one, two arguments
swapped, a wrong prior, the later policies of PSDP in the wrong order, a wrong statistic), with
the test files or node ids that ought to catch it.  The tool

1. copies the repository (``src``, ``tests``, ``benchmarks``, ``configs``, ``pyproject.toml``)
   to a temporary folder, so the working tree is never touched;
2. runs every selected test once on the unmutated copy (the baseline must pass; this also fills
   a shared numba cache);
3. for each mutant: applies it to the copy, runs its tests with ``pytest -x`` (the copy's
   ``src`` first on ``PYTHONPATH``, no bytecode written), then restores the file and its
   modification time.  A failing or erroring test run, or one past ``--timeout``, kills the
   mutant; a passing run lets it survive.

Numba caches compiled kernels keyed by the defining file's time stamp, and the leg kernel
inlines functions of other modules. A mutant of a file that numba compiles (or inlines into a
kernel) therefore runs with a fresh, empty ``NUMBA_CACHE_DIR`` and pays for a full compile (the
leg kernel's first legs take about 30 s from an empty cache); every other mutant reuses the
baseline's cache, whose entries stay valid because the compiled files are untouched.

The report lists every mutant as killed or survived; ``--json OUT`` writes ``total``,
``killed``, ``survived`` (the mutants that survived, with what they change) and ``mutants`` (every
mutant with its status, the test that killed it and the seconds it took).  The exit status is 0
when the score ``killed / total`` is at least 0.9 and every mutant marked ``issue`` (the bugs of
the issue that asked for this tool) is killed, 1 otherwise, 2 for a broken setup.

It runs on demand, not in CI: 24.5 minutes for 101 mutants on 2 cores in its latest full run
(``docs/testing.md``; the budget is 30). The table's texts are checked against the sources by
``tests/test_mutation_table.py``. See ``docs/testing.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = Path("src") / "slampilot"
COPY = ("src", "tests", "benchmarks", "configs", "pyproject.toml")
MIN_SCORE = 0.9

# Files whose functions numba compiles, or that hold functions the kernels inline: a mutant of one
# of them gets a fresh numba cache (see the module's text).
COMPILED = {"models/geometry.py", "models/motion.py", "models/follower.py", "models/ekf.py",
            "models/splines.py", "models/features.py", "sim/kernel.py", "learning/svm.py",
            "realdata/replay.py", "models/obstacles.py", "costmodel.py", "sim/counter_noise.py",
            "exploration/grid.py"}


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str  #: relative to src/slampilot
    old: str  #: must occur exactly once in the file
    new: str
    what: str
    tests: tuple[str, ...]  #: pytest arguments: test files, node ids, maybe -m/-k
    issue: bool = False  #: one of the surviving bugs of the issue that asked for this tool

    @property
    def compiled(self) -> bool:
        return self.file in COMPILED


T_METRICS = "tests/sim/test_metrics_and_rewards.py"
T_MODELS = "tests/models/test_models.py"
T_PSDP = "tests/learning/test_psdp.py"
T_SUMMARY = "tests/evaluation/test_summary.py"
T_EVAL = "tests/evaluation/test_evaluation.py"
T_REPRO = "tests/test_reproduce.py"
T_DRIVE = "tests/controllers/test_drive_command.py"
T_REPLAY = "tests/realdata/test_replay.py"
T_FIGURES = "tests/exploration/test_exploration_figures.py"
T_COSTMODEL = tuple("tests/test_bench.py::" + t for t in (
    "test_flop_formulas", "test_leg_flops_by_hand",
    "test_the_flop_formulas_count_what_the_kernels_do"))
T_REFERENCE = ("tests/sim/test_simulator.py", "tests/models/test_ekf.py")
T_TABLES = ("tests/realdata/test_replay.py", "tests/realdata/test_textlog.py")
T_SENSOR = (T_MODELS, "tests/models/test_ekf.py")
T_TORCH = ("tests/sim/test_torch_backend.py", "tests/sim/test_backend_contract.py")
_WORKERS = "tests/learning/test_workers.py::"
T_EXECUTORS = tuple(_WORKERS + t for t in (
    "test_a_lost_worker_is_a_slampilot_error_and_the_next_map_has_a_fresh_pool",
    "test_workers_die_with_their_parent_and_ignore_ctrl_c",
    "test_started_workers_are_stopped_by_close_before_any_map",
    "test_a_worker_whose_parent_is_already_gone_ends_at_once",
    "test_one_worker_runs_the_chunks_in_this_process",
    "test_a_dask_map_left_early_cancels_its_tasks"))
_FIT_CLI = "tests/realdata/test_fit_noise_cli.py::"
T_FIT_NOISE_ROBOTS = _FIT_CLI + "test_a_robots_fit_does_not_depend_on_the_robots_beside_it"
T_FIT_NOISE_WORKERS = _FIT_CLI + "test_fits_in_worker_processes_are_those_made_here"
T_KERNEL_ARGS = "tests/test_kernel_arguments.py::"
FAST = ("-m", "not slow")


def M(id, file, old, new, what, *tests, issue=False):  # noqa: N802 - a table row
    return Mutant(id, file, old, new, what, tuple(tests), issue)


MUTANTS: list[Mutant] = [
    # -- the leg's reward ---------------------------------------------------------------------
    M("reward-penalty-sign", "sim/simulator.py",
      "return before - after - failure_penalty * failed",
      "return before - after + failure_penalty * failed",
      "a failed leg's penalty added to its reward", T_METRICS, issue=True),
    M("reward-before-after-swapped", "sim/simulator.py",
      "reward = leg_reward(before, after, res.failed",
      "reward = leg_reward(after, before, res.failed",
      "the reward is the increase of the uncertainty", T_METRICS),
    M("logdet-sign", "models/metrics.py",
      "return np.where(sign > 0, logdet, np.nan)[()]",
      "return np.where(sign > 0, -logdet, np.nan)[()]",
      "the logdet measure with the wrong sign", T_METRICS, T_PSDP, issue=True),
    M("map-trace-reward-sign", "models/metrics.py",
      "return np.trace(pose_cov, axis1=-2, axis2=-1) + map_trace_",
      "return np.trace(pose_cov, axis1=-2, axis2=-1) - map_trace_",
      "the map_trace measure subtracts the map", T_METRICS, T_PSDP),
    M("true-error-position-only", "sim/state.py",
      "return pos + head\n",
      "return pos\n",
      "the true_error measure forgets the heading error", T_METRICS, T_PSDP),
    # -- the judging metrics ------------------------------------------------------------------
    M("map-uncertainty-unseen-prior", "models/metrics.py",
      "return map_trace(P) + n_unseen * 2.0 * world_size**2 / 12.0",
      "return map_trace(P) + n_unseen * world_size**2 / 12.0",
      "an unseen landmark counts one axis of its prior in the map uncertainty",
      T_METRICS, T_MODELS, issue=True),
    M("map-sse-unseen-prior", "models/metrics.py",
      "return world_size**2 / 6.0",
      "return world_size**2 / 12.0",
      "an unseen landmark's expected squared error W^2/12 instead of W^2/6",
      T_METRICS, T_MODELS, issue=True),
    M("unseen-count", "sim/state.py",
      "metrics.map_uncertainty(self.P, seen.shape[1] - seen.sum(axis=1), world_size)",
      "metrics.map_uncertainty(self.P, seen.sum(axis=1), world_size)",
      "BatchState.map_uncertainty counts the seen landmarks as the unseen ones", T_METRICS,
      issue=True),
    M("pose-error-unwrapped", "models/metrics.py",
      "h = wrap_angle(true_pose[:, 2] - estimate[:, 2])",
      "h = true_pose[:, 2] - estimate[:, 2]",
      "the heading error is not wrapped", T_METRICS),
    M("pose-nees-unwrapped", "models/metrics.py",
      "e[:, 2] = wrap_angle(e[:, 2])",
      "e[:, 2] = e[:, 2]",
      "the pose NEES uses an unwrapped heading error", T_METRICS),
    M("map-nees-per-landmark", "models/metrics.py",
      "out[b] = float(d[i] @ x[i]) / (2 * n)",
      "out[b] = float(d[i] @ x[i]) / n",
      "map NEES per landmark instead of per degree of freedom", T_METRICS),
    M("map-trace-pose-block", "models/metrics.py",
      'np.einsum("bii->b", P[:, :3, :3])\n\n\ndef map_uncertainty',
      'np.einsum("bii->b", P[:, :2, :2])\n\n\ndef map_uncertainty',
      "the map trace keeps the heading variance", T_METRICS),
    M("landmark-estimate-y", "sim/state.py",
      "out[bb, jj, 1] = self.mu[bb, 4 + 2 * s]",
      "out[bb, jj, 1] = self.mu[bb, 3 + 2 * s]",
      "a landmark's y estimate read from its x slot", T_METRICS),
    M("drive-metrics-world-size", "controllers/trials.py",
      "m = state.metrics(scenarios, sim.cfg.world.size)",
      "m = state.metrics(scenarios, sim.cfg.sensor.max_range)",
      "drive judges the unseen landmarks with the sensor range for the world size", T_METRICS),
    M("drive-reward-last-leg", "controllers/trials.py",
      "reward += out.reward",
      "reward = out.reward",
      "a trial's reward is its last leg's", T_METRICS),
    # -- PSDP -----------------------------------------------------------------------------------
    M("psdp-later-order-step-chunk", "learning/psdp.py",
      "a = later[j - 1].predict(f)",
      "a = later[-j].predict(f)",
      "roll-outs follow the later policies in reverse order", T_PSDP, issue=True),
    M("psdp-later-order-run-psdp", "learning/psdp.py",
      "later = list(steps[t:])  # pi_{t+1} .. pi_T",
      "later = list(steps[t:])[::-1]  # pi_{t+1} .. pi_T",
      "run_psdp hands the later policies over in reverse order", T_PSDP, issue=True),
    M("psdp-m2-max", "learning/psdp.py",
      "values = total.reshape(n, m2, A).mean(axis=1)",
      "values = total.reshape(n, m2, A).max(axis=1)",
      "an action's value is its best roll-out, not the mean", T_PSDP),
    M("psdp-features-previous-waypoint", "learning/psdp.py",
      "f = features(state.estimate, sc.waypoints[state.scenario, r0 + j:r0 + j + k])",
      "f = features(state.estimate, sc.waypoints[state.scenario, r0 + j - 1:r0 + j - 1 + k])",
      "later policies see the previous waypoint", T_PSDP),
    M("psdp-labels-argmin", "learning/psdp.py",
      "labels = np.argmax(values, axis=1)",
      "labels = np.argmin(values, axis=1)",
      "the label is the worst action", T_PSDP),
    M("psdp-legs-per-step", "learning/psdp.py",
      "* (cfg.psdp.horizon - t + 1)",
      "* (cfg.psdp.horizon - t)",
      "the legs of a step miscounted", T_PSDP),
    # -- evaluation -----------------------------------------------------------------------------
    M("gain-fraction-swapped-overall", "evaluation/report.py",
      "fraction=gain_fraction(float(h.mean()), float(lrn.mean()), float(o.mean())),",
      "fraction=gain_fraction(float(h.mean()), float(o.mean()), float(lrn.mean())),",
      "summarize passes learned and oracle the wrong way round", T_SUMMARY, T_EVAL, issue=True),
    M("gain-fraction-swapped-by-landmarks", "evaluation/report.py",
      "for c in (baseline, reference, oracle)))",
      "for c in (baseline, oracle, reference)))",
      "the per-landmark gain share with learned and oracle swapped", T_SUMMARY, T_EVAL,
      issue=True),
    M("gain-fraction-swapped-definition", "evaluation/statistics.py",
      "def gain_fraction(hand: float, learned: float, oracle: float) -> float:",
      "def gain_fraction(hand: float, oracle: float, learned: float) -> float:",
      "gain_fraction takes learned and oracle the wrong way round", T_SUMMARY, T_EVAL,
      issue=True),
    M("fraction-better-ties-win", "evaluation/statistics.py",
      "wins = int(np.sum(a < b))",
      "wins = int(np.sum(a <= b))",
      "a tie counts as a win", T_SUMMARY),
    M("fraction-better-arguments-swapped", "evaluation/report.py",
      "fb = ({m: FractionBetter.of(comp.metric(reference, m), comp.metric(baseline, m))",
      "fb = ({m: FractionBetter.of(comp.metric(baseline, m), comp.metric(reference, m))",
      "the fraction of trials in which hand beats learned", T_SUMMARY),
    M("by-landmarks-all-trials", "evaluation/report.py",
      "{name: _controller_summary(comp, name, i) for name in names},",
      "{name: _controller_summary(comp, name) for name in names},",
      "per-landmark summaries over all trials", T_SUMMARY),
    M("speedup-inverted", "evaluation/report.py",
      "decision_speedup=(orc.decision_ms / ref.decision_ms",
      "decision_speedup=(ref.decision_ms / orc.decision_ms",
      "the decision speed-up inverted", T_SUMMARY),
    M("failed-trials-are-failures", "evaluation/report.py",
      "int(np.count_nonzero(fails))",
      "int(fails.sum())",
      "failed trials counted as failed legs", T_SUMMARY),
    M("metric-summary-keeps-nan", "evaluation/report.py",
      "        x = x[np.isfinite(x)]\n        mean, ci = mean_interval(x)",
      "        mean, ci = mean_interval(x)",
      "undefined values (map NEES without landmarks) enter the means", T_SUMMARY),
    M("bootstrap-unpaired", "evaluation/statistics.py",
      "lrn[idx].mean(axis=1)",
      "lrn[idx[::-1]].mean(axis=1)",
      "the bootstrap resamples learned apart from hand and oracle", T_SUMMARY),
    M("mean-interval-ddof", "evaluation/statistics.py",
      "x.std(ddof=1)",
      "x.std(ddof=0)",
      "the Student-t interval with the biased standard deviation", T_SUMMARY, T_EVAL),
    M("consistent-win-direction", "evaluation/statistics.py",
      "out[i] = (sq_norms(cov_a[i], z[0]) < sq_norms(cov_b[i], z[1])).mean(axis=1)",
      "out[i] = (sq_norms(cov_a[i], z[0]) > sq_norms(cov_b[i], z[1])).mean(axis=1)",
      "the consistent-filter prediction counts b's wins", T_SUMMARY),
    M("consistent-win-covariance-root", "evaluation/statistics.py",
      "* np.sqrt(np.clip(w, 0.0, None))[:, None, :]",
      "* np.clip(w, 0.0, None)[:, None, :]",
      "errors drawn with the covariance's eigenvalues for standard deviations", T_SUMMARY),
    M("compare-one-leg", "evaluation/comparison.py",
      "res = drive(sim, c, sc, legs)",
      "res = drive(sim, c, sc, 1)",
      "compare drives one leg whatever it is asked", T_EVAL, T_SUMMARY),
    M("comparison-metric-first-set", "evaluation/comparison.py",
      "rs = self.results[name] if i is None else [self.results[name][i]]",
      "rs = self.results[name] if i is None else [self.results[name][0]]",
      "every landmark count reads the first count's trials", T_SUMMARY),
    # -- reproduce's claims ---------------------------------------------------------------------
    M("claims-fig1-direction", "reproduce.py",
      'ok = (tn["length_ratio"] > tr["length_ratio"]',
      'ok = (tn["length_ratio"] < tr["length_ratio"]',
      "Fig. 1 holds when the turn-noisy path is the shorter", T_REPRO, *FAST),
    M("claims-fig1-either-setting", "reproduce.py",
      "ok_lm or ok_0)",
      "ok_lm and ok_0)",
      "Fig. 1 asks for the effect with and without landmarks at once", T_REPRO, *FAST),
    M("claims-fig3b-or", "reproduce.py",
      "fp >= 0.95 and fm >= 0.95)",
      "fp >= 0.95 or fm >= 0.95)",
      "Fig. 3(b) holds on pose or map alone", T_REPRO, *FAST),
    M("claims-sse-falling", "reproduce.py",
      "[sse[n] for n in ns])[0, 1] > 0",
      "[sse[n] for n in ns])[0, 1] < 0",
      "Fig. 3(b) SSE holds when it falls with N", T_REPRO, *FAST),
    M("knowledge-ceiling-judged-on-its-choice", "evaluation/ceilings.py",
      "jp, jm = red_p[:, K:], red_m[:, K:]",
      "jp, jm = red_p[:, :K], red_m[:, :K]",
      "the knowledge ceiling judges a choice on the draws that chose it", T_REPRO, *FAST),
    M("knowledge-ceiling-moves-seen-landmarks", "evaluation/ceilings.py",
      "    for j in np.flatnonzero(~seen):",
      "    for j in range(len(seen)):",
      "the first-look ceiling moves the landmarks its first look saw", T_REPRO, *FAST),
    M("claims-fig5a-strict", "reproduce.py",
      "p5 >= 0.7 and m5 >= 0.9",
      "p5 > 0.7 and m5 >= 0.9",
      "Fig. 5(a) fails at exactly its threshold", T_REPRO, *FAST),
    M("claims-speedup-ignored", "reproduce.py",
      "g >= 0.8 and sp >= 1000)",
      "g >= 0.8)",
      "the oracle claim ignores the speed-up", T_REPRO, *FAST),
    M("action-means-best-off-by-one", "evaluation/ceilings.py",
      '"best_spline_mean_pose_uncertainty": float(u[1 + best]),',
      '"best_spline_mean_pose_uncertainty": float(u[best]),',
      "figure 1's best spline figure read one column off", T_REPRO, *FAST),
    # -- controllers and commands ---------------------------------------------------------------
    M("policy-step-for-leg", "learning/policy.py",
      "return self.step_for_remaining(n - i)",
      "return self.step_for_remaining(n - i + 1)",
      "a multi-step policy takes the step of one leg fewer remaining", T_DRIVE,
      "tests/learning/test_policy.py"),
    M("policy-controller-next-waypoint", "controllers/policy.py",
      "wps = lookahead_waypoints(scenarios, state.scenario, leg, self.policy.lookahead)",
      "wps = lookahead_waypoints(scenarios, state.scenario, min(leg + 1, scenarios.legs - 1), "
      "self.policy.lookahead)",
      "the learned controller decides on the next leg's waypoint", T_DRIVE),
    M("cli-drive-ignores-policy-config", "cli/drive.py",
      "cfg = policy_config(args, load_policy(policy_path))",
      "pass",
      "drive policy:FILE runs in the default world, not the policy's", T_DRIVE),
    M("cli-bench-ignores-policy", "cli/bench.py",
      "res = run_bench(policy=policy, legs=args.legs",
      "res = run_bench(policy=None, legs=args.legs",
      "bench --policy times a representative policy instead",
      "tests/test_bench.py::test_bench_times_the_given_policy_file"),
    M("cli-replay-robot-one", "cli/replay.py",
      "fmt.load(args.dir, args.robot)",
      "fmt.load(args.dir, 1)",
      "replay ignores --robot and replays robot 1", T_REPLAY),
    M("cli-replay-cross-terms-swapped", "cli/replay.py",
      'vals["trans_from_rot"],\n                           vals["rot_from_trans"])',
      'vals["rot_from_trans"],\n                           vals["trans_from_rot"])',
      "replay --trans-from-rot and --rot-from-trans swapped", T_REPLAY),
    M("cli-replay-floor-rot", "cli/replay.py",
      "floor_rot=args.floor_rot",
      "floor_rot=args.floor_xy",
      "replay --floor-rot takes --floor-xy's value", T_REPLAY),
    M("cli-replay-bearing-std", "cli/replay.py",
      '"bearing_std": vals["bearing_std"]',
      '"bearing_std": vals["range_std"]',
      "replay --bearing-std takes --range-std's value", T_REPLAY),
    M("oracle-unseen-at-origin", "controllers/oracle.py",
      "fill = FAR_AWAY if unseen_at is None else",
      "fill = 0.0 if unseen_at is None else",
      "the oracle plans with phantom landmarks at the origin for those it has not seen", T_EVAL),
    M("oracle-pick-ignores-failures", "controllers/oracle.py",
      "v = np.where(failed, np.inf, values)",
      "v = values",
      "the oracle may pick an action that fails its leg", T_EVAL),
    # -- scenarios, parameters, files, configuration ---------------------------------------------
    M("true-start-is-the-estimate", "sim/scenarios.py",
      "self.start_true[i] = sample_true_start(rng, self.start[i], cfg.mdp.initial_pose_std)",
      "self.start_true[i] = self.start[i]",
      "the true start pose is the filter's estimate (no draw from the prior)",
      "tests/sim/test_consistency.py::test_true_start_is_drawn_from_the_prior"),
    M("psdp-rollouts-share-true-start", "learning/psdp.py",
      "sc.start_true[i * m2 + r] = sample_true_start(rng, sc.start[i * m2 + r],\n"
      "                                                          cfg.mdp.initial_pose_std)",
      "pass",
      "the m2 roll-outs of a start state share one true start pose", T_PSDP),
    M("params-half-fov", "sim/params.py",
      "half_fov=float(np.deg2rad(s.fov_deg) / 2.0)",
      "half_fov=float(np.deg2rad(s.fov_deg))",
      "the kernel's half field of view is the whole one",
      "tests/sim/test_simulator.py::test_engine_matches_reference"),
    M("params-range-variance", "sim/params.py",
      "var_range=float(s.range_std**2)",
      "var_range=float(s.range_std)",
      "the filter's range variance is the std",
      "tests/sim/test_simulator.py::test_engine_matches_reference"),
    M("checkpoint-config-unchecked", "learning/checkpoint.py",
      "if saved != cfg:",
      "if False:",
      "a checkpoint of another config is resumed", "tests/learning/test_training.py", *FAST),
    M("policy-file-sha-unchecked", "learning/policy_file.py",
      "if hashlib.sha256(raw).hexdigest() != sha:",
      "if False:",
      "a tampered policy member loads", "tests/learning/test_policy.py"),
    M("config-penalty-unchecked", "config.py",
      '_in_range("mdp.failure_penalty", m.failure_penalty, 0, 1e6)',
      '_in_range("mdp.failure_penalty", m.failure_penalty, -1e6, 1e6)',
      "a negative failure penalty (a reward for failing) is accepted", "tests/test_config.py"),
    M("bench-projection-cores", "bench.py",
      'c["decisions"] / (decisions_ps * cores)',
      'c["decisions"] / decisions_ps',
      "the projected decision time ignores the cores", "tests/test_bench.py", *FAST),
    # -- the SVM as an estimator, the policy as C ------------------------------------------------
    M("estimator-predicts-indices", "learning/estimator.py",
      "return self.classes_[self.classifier_.predict(X)]",
      "return self.classifier_.predict(X)",
      "FrozenSVC predicts the indices of its classes, not their labels",
      "tests/learning/test_estimator.py"),
    M("c-features-bearing-sign", "learning/export_c.py",
      "double lx = c * dx + s * dy, ly = -s * dx + c * dy;",
      "double lx = c * dx + s * dy, ly = s * dx + c * dy;",
      "the C header's features take the waypoint's bearing with the wrong sign",
      "tests/learning/test_export_c.py"),
    M("c-vote-ties-to-last", "learning/export_c.py",
      "if (votes[i] > votes[best]) best = i;",
      "if (votes[i] >= votes[best]) best = i;",
      "the C header's vote breaks ties toward the last class, not libsvm's first",
      "tests/learning/test_export_c.py"),
    M("c-follower-no-derivative", "learning/export_c.py",
      "double u = sp_kp * e + sp_kd * (e - e_prev);",
      "double u = sp_kp * e;",
      "the C header's leg controller drops the P-D loop's derivative term",
      "tests/learning/test_export_c.py"),
    M("c-ekf-anchor-sign", "learning/export_c.py",
      "SP_W(f, 5, a) = -(ny - oy);",
      "SP_W(f, 5, a) = (ny - oy);",
      "the C header's right-invariant update re-anchors the covariance with the wrong sign",
      "tests/learning/test_export_c.py"),
    # -- reports for people: text and figures -------------------------------------------------
    M("render-fraction-better-text", "cli/render.py",
      "return f\"    {f['value']:6.3f} [",
      "return f\"    {1 - f['value']:6.3f} [",
      "evaluate prints the fraction of trials in which learned loses", T_EVAL, T_SUMMARY),
    M("plot-fraction-better-interval", "plots.py",
      "lo = np.array([by[c].fraction_better[m].ci95[0] for c in counts], dtype=float)",
      "lo = np.array([by[c].fraction_better[m].ci95[1] for c in counts], dtype=float)",
      "the fig. 3(b) plot draws the interval's upper end as its lower", T_EVAL, T_REPRO, *FAST),
    M("single-decision-mean", "evaluation/comparison.py",
      "1e3 * float(np.median(c.single_s))",
      "1e3 * float(np.mean(c.single_s))",
      "one-state decision time the mean, not the median", T_EVAL, T_SUMMARY),
    # -- wall-clock figures: the arithmetic around the clock (a fake clock; the log's seconds) --
    M("reproduce-decision-time-reps", "reproduce.py",
      "return (time.perf_counter() - t0) / reps * 1e3",
      "return (time.perf_counter() - t0) / (reps - 1) * 1e3",
      "reproduce's time per decision divided by one repetition too few", T_REPRO, *FAST),
    M("training-log-rate-includes-fit", "learning/psdp.py",
      '"legs_per_second": legs_run / max(wall - fit_s, 1e-9)}',
      '"legs_per_second": legs_run / max(wall, 1e-9)}',
      "the training log's legs per second counts the SVM fit's time", T_PSDP,
      "tests/learning/test_training.py", *FAST),
    M("sandwich-one-sided-lags", "realdata/intervals.py",
      "meat += (1.0 - lag / (lags + 1.0)) * (cross + cross.T)",
      "meat += (1.0 - lag / (lags + 1.0)) * cross",
      "the sandwich's Newey-West term counts each lag's products in one direction only",
      "tests/realdata/test_noisefit.py", "-k", "sandwich", *FAST),
    M("segments-by-shifted-stamps", "realdata/noisefit.py",
      "np.searchsorted(self.edges, rec[:, 4], side=\"right\")",
      "np.searchsorted(self.edges, rec[:, 0], side=\"right\")",
      "the fit's segments cut by the latency-shifted times (a sighting near an edge changes "
      "segment as the latency's finite difference moves it)",
      "tests/realdata/test_noisefit.py", "-k", "segments_end", *FAST),
    M("heldout-by-shifted-stamps", "realdata/noisefit.py",
      "held = rec[rec[:, 4] >= split]",
      "held = rec[rec[:, 0] >= split]",
      "the held-out check cut by the latency-shifted times, the fitted part by the recorded "
      "stamps (the sightings recorded just after the split fall in neither)",
      "tests/realdata/test_noisefit.py", "-k", "share_no_update", *FAST),
    M("fitted-part-odometry-cut-short", "realdata/noisefit.py",
      "odo = odo[:max(k + 1, 2)]",
      "odo = odo[:max(k, 2)]",
      "the fitted part's odometry ends at the last stamp before its end (the sightings after "
      "that stamp are in neither part)",
      "tests/realdata/test_noisefit.py", "-k", "share_no_update", *FAST),
    M("robots-fits-draw-from-swapped-seeds", "realdata/noisefit.py",
      "[((i, logs[i]), rngs[i], options)",
      "[((i, logs[i]), rngs[-1 - i], options)",
      "several robots' fits in workers: each robot's bootstrap draws from another robot's seed",
      "tests/realdata/test_noisefit.py", "-k", "several_robots", *FAST),
    M("robots-refits-filed-by-replicate-alone", "realdata/noisefit.py",
      "            reps[i][b] = row\n",
      "            reps[longest_first[0]][b] = row\n",
      "several robots' fits in workers: every refit's row filed under the longest log's robot",
      "tests/realdata/test_noisefit.py", "-k", "several_robots", *FAST),
    M("curvature-forward-score", "realdata/intervals.py",
      "scores[:, i] = (up - down) / (2.0 * steps[i])",
      "scores[:, i] = (up - centre) / steps[i]",
      "the segments' scores from forward differences (an O(h) error the sandwich inherits)",
      "tests/realdata/test_noisefit.py", "-k", "curvature_matches", *FAST),
    # -- compiled models and kernels (a fresh numba cache each) --------------------------------
    M("latency-sign", "realdata/log.py",
      "return replace(log, meas_time=log.meas_time - value)",
      "return replace(log, meas_time=log.meas_time + value)",
      "a sensor latency moves the sightings later instead of earlier",
      "tests/realdata/test_noisefit.py", "-k", "latency", *FAST),
    M("latency-not-replayed", "realdata/replay.py",
      "    log = with_latency(log, latency)\n",
      "    log = with_latency(log, 0.0)\n",
      "the replay ignores the latency it is given (a fragment's sensor.latency)",
      "tests/realdata/test_fit_noise_cli.py", "-k", "latency"),
    M("replay-floor-axis", "realdata/replay.py",
      "P[1, 1] += floor_var_xy * dt",
      "P[1, 1] += floor_var_th * dt",
      "the random-walk floor puts the heading variance on y", T_REPLAY),
    M("replay-covariance-not-mirrored", "realdata/replay.py",
      "    mirror_upper(P, 3 + 2 * n_seen[0])\n    return counts, nis_sum",
      "    return counts, nis_sum",
      "the replay's covariance returned with its lower triangle as the upper-triangle loop "
      "left it", "tests/realdata/test_replay.py", "-k", "bit_for_bit", *FAST),
    M("replay-logdet-reads-lower-triangle", "realdata/replay.py",
      "p = P[idx[a], idx[b]] if a <= b else P[idx[b], idx[a]]",
      "p = P[idx[a], idx[b]]",
      "the innovation's log det S reads the lower triangle, which the replay's loop does not "
      "keep", "tests/realdata/test_replay.py", "-k", "bit_for_bit", *FAST),
    M("ekf-predict-jacobian-sign", "models/ekf.py",
      "g02 = -mt * s",
      "g02 = mt * s",
      "the motion Jacobian's d x / d theta with the wrong sign", "tests/models/test_ekf.py",
      *FAST),
    M("motion-cross-terms-swapped", "models/motion.py",
      "coef[0] * at + coef[2] * ar, coef[1] * ar + coef[3] * at)",
      "coef[0] * at + coef[3] * ar, coef[1] * ar + coef[2] * at)",
      "the compiled motion model swaps its cross terms",
      "tests/sim/test_simulator.py::test_engine_matches_reference"),
    M("kernel-field-of-view", "sim/kernel.py",
      "if abs(brg) > prm.half_fov:",
      "if abs(brg) > 2.0 * prm.half_fov:",
      "the kernel senses over twice its field of view",
      "tests/sim/test_simulator.py::test_engine_matches_reference",
      "tests/sim/test_backend_contract.py"),
    M("ekf-two-rows-second-row-gain", "models/ekf.py",
      "P[k + 1, m] = P[k + 1, m] - (b0 * w0 + b1 * w1)",
      "P[k + 1, m] = P[k + 1, m] - (b0 * w0 + a1 * w1)",
      "the second row of a two-row sweep of the textbook pass takes the first row's gain",
      "tests/sim/test_simulator.py::test_engine_matches_reference",
      "tests/models/test_ekf.py"),
    M("ekf-invariant-odd-row-tail", "models/ekf.py",
      "work[6, k] * work[5, k] + (p22 * ac) * work[5, k]",
      "work[6, k] * work[5, k]",
      "the last row of an odd-sized invariant pass misses its p22 c c term",
      "tests/sim/test_simulator.py::test_engine_matches_reference",
      "tests/models/test_ekf.py"),
    M("kernel-first-look-noise-row", "sim/kernel.py",
      "landmarks, ez, LOOK_STEP if counter else M - 1, mu, P,",
      "landmarks, ez, LOOK_STEP if counter else 0, mu, P,",
      "the first look reuses the first step's measurement noise",
      "tests/sim/test_simulator.py::test_engine_matches_reference",
      "tests/sim/test_backend_contract.py"),
    M("counter-noise-landmark-slot", "sim/kernel.py",
      "e_r, e_b = normal_pair(key, leg, k, j + 1)",
      "e_r, e_b = normal_pair(key, leg, k, j)",
      "under counter noise, landmark 0's measurement reuses the step's motion noise",
      "tests/sim/test_counter_noise.py"),
    M("counter-noise-look-step", "sim/kernel.py",
      "landmarks, ez, LOOK_STEP if counter else M - 1, mu, P,",
      "landmarks, ez, 0 if counter else M - 1, mu, P,",
      "under counter noise, the first look reuses the first step's measurement noise",
      "tests/sim/test_counter_noise.py"),
    M("splitmix-shift", "sim/counter_noise.py",
      "z = (z ^ (z >> np.uint64(27))) * _MIX2",
      "z = (z ^ (z >> np.uint64(26))) * _MIX2",
      "a wrong shift in the SplitMix64 mix",
      "tests/sim/test_counter_noise.py"),
    M("kernel-min-range-ignored", "sim/kernel.py",
      "if rng > max_range or rng < prm.min_range:",
      "if rng > max_range:",
      "the kernel measures landmarks inside the sensor's blind zone",
      "tests/sim/test_landmark_layout.py"),
    M("layout-lost-under-counter-noise", "sim/scenarios.py",
      "        if cfg.world.landmark_file:  # the key's landmarks replaced, its other draws kept",
      "        if False:  # the key's landmarks replaced, its other draws kept",
      "under counter noise, worlds keep the key's random landmarks instead of the file's",
      "tests/sim/test_landmark_layout.py"),
    M("frontier-of-seen-cells", "exploration/grid.py",
      "return self.cleared & ~self.occupied & nb",
      "return self.seen & ~self.occupied & nb",
      "frontiers are seen cells only: a camera that has seen nothing has none",
      "tests/exploration/test_field_of_view.py"),
    M("sight-counted-once-per-pose", "exploration/grid.py",
      "new_seen = not seen[i, j] and stamp[i, j] != tag",
      "new_seen = not seen[i, j]",
      "a corridor's gain counts a cell again for every pose along it that sees it",
      "tests/exploration/test_grid_sight.py"),
    M("sight-occluder-hides-its-own-cells", "exploration/grid.py",
      "                            and not inside_any_nb(discs, cx, cy)):",
      "                            and True):",
      "a cell inside a found obstacle is never seen: the ray to its centre passes through it",
      "tests/exploration/test_grid_sight.py"),
    M("sight-near-discs-too-few", "exploration/grid.py",
      "reach_k = max_range + known[k, 2] + 1.0",
      "reach_k = max_range - known[k, 2]",
      "a ray is tested only against the obstacles well inside the sensor's range",
      "tests/exploration/test_grid_sight.py"),
    M("corridor-through-seen-cells", "exploration/planners.py",
      "sub = (view.grid.is_cleared(pts) | near_end).all(axis=1)",
      "sub = (view.grid.is_seen(pts) | near_end).all(axis=1)",
      "corridors must run through the camera's seen cells, not the cleared ones",
      "tests/exploration/test_field_of_view.py"),
    M("wall-discs-too-sparse", "models/obstacles.py",
      "return int(np.ceil(length / r)) + 1 if length > 0.0 else 1",
      "return int(np.ceil(length / (2.0 * r))) + 1 if length > 0.0 else 1",
      "a wall's discs a whole thickness apart: the band has gaps a step can pass",
      "tests/exploration/test_walls.py"),
    M("step-limit-ignored", "sim/kernel.py",
      "    if 0 <= stop_after < cap:  # a leg cut short (stop_after < 0: none)",
      "    if False:  # a leg cut short (stop_after < 0: none)",
      "a leg given a step limit drives on to its waypoint",
      "tests/sim/test_step_limit.py"),
    M("line-of-sight-shortcut-inverted", "models/obstacles.py",
      "        if q >= rr * (1.0 + _SQ_MARGIN):",
      "        if q >= rr * (1.0 - _SQ_MARGIN):",
      "the squared-distance shortcut skips discs within a hair inside their edge",
      "tests/exploration/test_obstacles.py"),
    M("line-of-sight-by-squared-distance", "models/obstacles.py",
      "        if q <= rr * (1.0 - _SQ_MARGIN) or np.hypot(dx, dy) - r < 0.0:",
      "        if q < rr:",
      "the line of sight decided by the squared distance, not the gap: a grazing disc hides",
      "tests/exploration/test_obstacles.py"),
    M("latest-view-keeps-first-sighting", "exploration/explore.py",
      "            new_at, again_at = at[new], at[again]",
      "            new_at, again_at = at[new], at[again][:0]\n            again = again[:0]",
      "with the latest view the obstacles passed again are not redrawn",
      "tests/exploration/test_explore.py"),
    M("screen-drives-nothing", "exploration/screening.py",
      "        hand_gap, gap = polylines_clearance(obstacles, paths, n)",
      "        hand_gap, gap = polylines_clearance(obstacles, paths[:, :1], np.ones_like(n))",
      "the driven screen checks only each path's first point",
      "tests/exploration/test_screening.py"),
    M("leg-kept-from-probe-skipped", "exploration/explore.py",
      "        state.put(np.zeros(1, dtype=np.int64), probe)",
      "        pass",
      "a leg that is not cut is not written back from its probe",
      "tests/sim/test_step_limit.py"),
    M("polyline-skips-last-segment", "models/obstacles.py",
      "        for i in range(max(m - 1, 1)):",
      "        for i in range(max(m - 2, 1)):",
      "a polyline's last segment is not measured",
      "tests/exploration/test_obstacles.py"),
    M("follower-step-cap-margin", "models/follower.py",
      "return int(step_factor * length / dtrans) + int(step_margin)",
      "return int(step_factor * length / dtrans) - int(step_margin)",
      "the step cap subtracts its margin", "tests/sim/test_simulator.py", *FAST),
    M("svm-ties-highest-class", "learning/svm.py",
      "if votes[i] > votes[best]:",
      "if votes[i] >= votes[best]:",
      "SVM vote ties go to the highest class, not libsvm's lowest",
      "tests/learning/test_policy.py"),
    M("svm-lane-mixup", "learning/svm.py",
      "d0, d1, d2, d3 = x0 - s, x1 - s, x2 - s, x3 - s",
      "d0, d1, d2, d3 = x0 - s, x0 - s, x2 - s, x3 - s",
      "the second of four states decided together gets the first one's kernel row",
      "tests/learning/test_policy.py"),
    M("svm-leftover-row", "learning/svm.py",
      "for m in range(full, M):",
      "for m in range(full, M - 1):",
      "the last state left over after the groups of four is not decided",
      "tests/learning/test_policy.py"),
    M("features-lateral-sign", "models/features.py",
      "ly = -s * dx + c * dy",
      "ly = s * dx + c * dy",
      "the learner's features rotate the wrong way", "tests/models/test_splines.py"),
    # -- bad input that gave wrong results without a word ---------------------------------------
    M("discs-shape-unchecked", "models/obstacles.py",
      "    if d.ndim != 2 or d.shape[1] != 3:\n        raise InputError(f\"{what}: expected an array",
      "    if False:\n        raise InputError(f\"{what}: expected an array",
      "an array of points is taken for discs", "tests/exploration/test_exploration_bad_input.py"),
    M("scenarios-world-values-unchecked", "sim/scenarios.py",
      "            if not np.isfinite(getattr(self, name)).all():",
      "            if False:",
      "a NaN landmark, start, waypoint or disc is driven",
      "tests/exploration/test_exploration_bad_input.py"),
    M("npy-claim-unchecked", "fileio.py",
      "    if len(raw) - buf.tell() != dtype.itemsize * math.prod(shape):",
      "    if False:",
      "a .npy member's header is believed before its bytes are counted",
      "tests/learning/test_policy.py::test_a_member_claiming_a_huge_array_is_refused_before_"
      "allocating_it"),
    M("barcode-subject-unchecked", "realdata/mrclam.py",
      "        check_first_time(first_line, s, int(lines[row]), path, \"subject\")\n"
      "    return dict(",
      "        pass\n    return dict(",
      "two barcodes of one subject merge two landmarks' sightings", T_REPLAY),
    M("fraction-better-nan-a-loss", "evaluation/statistics.py",
      "    if not (np.isfinite(a).all() and np.isfinite(b).all()):",
      "    if False:",
      "fraction_better counts a NaN as a loss", "tests/evaluation/test_evaluation_bad_input.py"),
    M("evaluation-trials-truncated", "evaluation/comparison.py",
      '    check_count("trials", trials)',
      '    check_count("trials", int(trials))',
      "2.5 trials run as 2", "tests/evaluation/test_evaluation_bad_input.py"),
    M("frontier-last-valid-of-block", "exploration/planners.py",
      "                return cells[i + int(np.argmax(ok))].copy()",
      "                return cells[i + len(ok) - 1 - int(np.argmax(ok[::-1]))].copy()",
      "nearest frontier takes the farthest valid frontier of the nearest block",
      "tests/exploration/test_explore.py"),
    M("infogain-ignores-landmarks", "exploration/planners.py",
      "(area + s.landmark_weight * lm_gain) / (length + s.travel_offset)",
      "(area + 0.0 * lm_gain) / (length + s.travel_offset)",
      "the information-gain score leaves out the mapped landmarks' uncertainty",
      "tests/exploration/test_explore.py"),
    M("infogain-ignores-travel", "exploration/planners.py",
      "(area + s.landmark_weight * lm_gain) / (length + s.travel_offset)",
      "(area + s.landmark_weight * lm_gain) / (1.0 + s.travel_offset)",
      "the information-gain score does not pay for the corridor's length",
      "tests/exploration/test_explore.py"),
    M("route-toward-ignores-the-hop", "exploration/planners.py",
      "        cost = np.hypot(*(cells[ok] - view.pose[:2]).T) + left[ok]",
      "        cost = left[ok]",
      "the step toward an out-of-sight frontier does not count its own length",
      "tests/exploration/test_explore.py"),
    M("compare-higher-is-better-ignored", "exploration/compare.py",
      "            if m in HIGHER_IS_BETTER:",
      "            if False:",
      "explore --compare ranks coverage as if lower were better",
      "tests/exploration/test_explore.py"),
    M("compare-exit-fraction-per-world", "exploration/compare.py",
      '"corridor_exit_fraction": {"value": exits / legs[key] if legs[key] else None,',
      '"corridor_exit_fraction": {"value": exits / worlds if legs[key] else None,',
      "explore --compare's corridor exits per world instead of per leg",
      "tests/exploration/test_explore.py"),
    M("drive-versus-star-on-highest", "cli/render.py",
      "        best = min(vals) if key in lowest else None",
      "        best = max(vals) if key in lowest else None",
      "drive --versus marks the highest uncertainty and error as the best",
      "tests/controllers/test_drive_command.py"),
    M("comparison-ticks-ended-trial-restarts", "drawing.py",
      "    return [tuple(t[min(g, len(t) - 1)] for t in timelines) for g in times]",
      "    return [tuple(t[g % len(t)] for t in timelines) for g in times]",
      "a trial that has ended starts again in the side-by-side animation instead of holding",
      "tests/controllers/test_drive_command.py"),
    M("fragment-range-std-from-bearing", "realdata/fragment.py",
      "f\"range_std = {toml_value(v['range_std'])}\",",
      "f\"range_std = {toml_value(v['bearing_std'])}\",",
      "the fitted fragment writes the bearing std as the range std",
      "tests/realdata/test_fit_noise_cli.py"),
    M("fragment-latency-dropped", "realdata/fragment.py",
      '              f"latency = {toml_value(float(fit.latency))}", "", "[provenance]"]',
      '              "latency = 0.0", "", "[provenance]"]',
      "the fitted fragment forgets the sensor's latency",
      "tests/realdata/test_fit_noise_cli.py"),
    M("textlog-sightings-unsorted", "realdata/textlog.py",
      "    m = meas[known][order]",
      "    m = meas[known]",
      "a text log's sightings keep the file's order while their landmarks are sorted by time",
      "tests/realdata/test_textlog.py"),
    M("textlog-unknown-count", "realdata/textlog.py",
      "                    skipped_unknown=int((~known).sum()))",
      "                    skipped_unknown=int(known.sum()))",
      "a text log counts its known sightings as the skipped unknown ones",
      "tests/realdata/test_textlog.py"),
    M("env-remaining-fraction-done", "envs/episodes.py",
      "            left = np.full((len(st), 1), (self.legs - self.leg) / self.legs)",
      "            left = np.full((len(st), 1), self.leg / self.legs)",
      "the environment's legs-remaining feature counts the legs done",
      "tests/envs/test_envs.py"),
    M("env-ends-a-leg-early", "envs/episodes.py",
      "        return StepResult(out.reward, self.leg >= self.legs, info)",
      "        return StepResult(out.reward, self.leg >= self.legs - 1, info)",
      "an episode ends one leg before its T legs",
      "tests/envs/test_envs.py"),
    M("memory-recording-one-double-per-step", "sim/memory.py",
      "    return 8 * int(legs) * (int(steps) + 1) * 15",
      "    return 8 * int(legs) * (int(steps) + 1)",
      "the memory check counts one double per recorded step instead of fifteen",
      "tests/sim/test_simulator.py::test_memory_estimate_matches_the_arrays"),
    M("memory-filter-without-covariance", "sim/memory.py",
      "    return 8 * int(pairs) * (D * D + D + 2 * int(landmarks) + 8)",
      "    return 8 * int(pairs) * (D + D + 2 * int(landmarks) + 8)",
      "the memory check leaves the filters' covariances out",
      "tests/sim/test_simulator.py::test_memory_estimate_matches_the_arrays"),
    M("network-tanh-box-doubled", "learning/network_policy.py",
      "            return self._low + 0.5 * (np.tanh(y) + 1.0) * (self._high - self._low)",
      "            return self._low + (np.tanh(y) + 1.0) * (self._high - self._low)",
      "a continuous network policy's tanh head maps onto twice its box",
      "tests/learning/test_network_policy.py"),
    M("simulated-bridge-on-the-line", "realdata/simulated.py",
      "    bt, br = np.asarray(z, dtype=float) * math.sqrt(share * (1.0 - share)) * np.asarray(sd)",
      "    bt, br = np.asarray(z, dtype=float) * 0.0 * np.asarray(sd)",
      "a simulated sighting between stamps lies on the line between the true poses (f^2 of "
      "the step's variance instead of f)",
      "tests/realdata/test_noisefit.py"),
    M("compare-figures-draw-world-1", "cli/explore.py",
      "            keep = (lambda i, key, run: first_world.setdefault(key, run) if i == 0 else None)",
      "            keep = (lambda i, key, run: first_world.setdefault(key, run) if i == 1 else None)",
      "explore --compare draws world 1 of every pair instead of world 0",
      "tests/exploration/test_explore.py::test_cli_compare_draws_world_0_of_every_pair"),
    M("fixed-action-off-by-one", "controllers/registry.py",
      "    return FixedAction(k)",
      "    return FixedAction(k - 1 if k else k)",
      "action:K drives spline K - 1",
      "tests/controllers/test_drive_command.py"),
    M("export-relu-as-tanh", "learning/deep_rl.py",
      '            acts[-1] = "tanh" if isinstance(m, torch.nn.Tanh) else "relu"',
      '            acts[-1] = "tanh"',
      "a trained network's ReLU layers exported as tanh",
      "tests/learning/test_deep_rl.py"),
    M("sb3-terminal-observation-is-the-next", "learning/deep_rl.py",
      '                    infos[b]["terminal_observation"] = info["final_obs"][b]',
      '                    infos[b]["terminal_observation"] = obs[b]',
      "Stable-Baselines3 is told the next episode's first observation as the terminal one",
      "tests/learning/test_deep_rl.py"),
    M("screen-gap-ignores-uncertainty", "exploration/screening.py",
      "    return min(s.clearance + s.sigmas * sigma, float(hand_gap))",
      "    return min(s.clearance, float(hand_gap))",
      "the screen's required gap does not grow with the start estimate's uncertainty",
      "tests/exploration/test_screening.py"),
    M("psdp-legs-without-roll-in", "learning/deep_rl.py",
      "    return int(sum(legs_per_step(cfg, t) for t in range(1, cfg.psdp.horizon + 1)))",
      "    return int(sum(legs_per_step(cfg, t) for t in range(1, cfg.psdp.horizon)))",
      "a deep-RL baseline's default leg budget leaves out PSDP's last step",
      "tests/learning/test_deep_rl.py"),
    M("spline-end-tangent-sign", "models/splines.py",
      "        out[m, 0, 1] = 3.0 * (wx - x) - 2.0 * t0x - t1x",
      "        out[m, 0, 1] = 3.0 * (wx - x) - 2.0 * t0x + t1x",
      "the spline's x coefficient b adds the end tangent instead of subtracting it",
      "tests/models/test_splines.py"),
    M("spline-curvature-squared-speed", "models/splines.py",
      "    return cross / np.maximum(speed, 1e-12) ** 3",
      "    return cross / np.maximum(speed, 1e-12) ** 2",
      "curvature divided by the squared speed instead of the cube",
      "tests/models/test_splines.py"),
    M("spline-length-one-node", "models/splines.py",
      "    return np.hypot(d1[..., 0], d1[..., 1]) @ _GL_W",
      "    return np.hypot(d1[..., 0], d1[..., 1])[..., :1] @ _GL_W[:1]",
      "a spline's length from the first quadrature node alone",
      "tests/models/test_splines.py"),
    M("vector-env-returns-the-final-observation", "envs/vector.py",
      "            info = {**final, **self._begin()}\n            obs = self.batch.observation()",
      "            info = {**final, **self._begin()}",
      "the vector environment returns a finished episode's last observation, not the next "
      "episode's first",
      "tests/envs/test_envs.py"),
    M("oracle-map-trace-objective-ignored", "controllers/oracle.py",
      '            if self.objective == "map_trace":',
      '            if False:',
      "oracle:map_trace minimises the pose trace alone",
      "tests/evaluation/test_evaluation.py::test_oracle_map_trace_objective_is_the_whole_"
      "covariance_trace"),
    M("training-failure-removes-resumable-work", "learning/training.py",
      "            if ckpt.created and not ckpt.holds_work():",
      "            if ckpt.created:",
      "a run interrupted after finishing chunks removes its checkpoint, so --resume starts over",
      "tests/learning/test_workers.py", "tests/learning/test_training.py"),
    M("training-keeps-its-checkpoint", "learning/training.py",
      "        atomic_write_json(log_path(out), log.to_dict())\n        ckpt.remove()",
      "        atomic_write_json(log_path(out), log.to_dict())",
      "a finished run leaves its checkpoint folder behind",
      "tests/learning/test_training.py"),
    # -- the exploration figures, the exploration timings ---------------------------------------
    M("figures-draw-the-last-legs-map", "exploration/figures.py",
      "    frame = run.frames[n - 1]",
      "    frame = run.frames[-1]",
      "draw_exploration(legs=n) draws the run's final map under leg n's label",
      T_FIGURES),
    M("figures-coverage-seen-as-grey", "exploration/figures.py",
      "    ax.imshow(~frame.seen, origin",
      "    ax.imshow(frame.seen, origin",
      "the final map shades the seen cells grey instead of the unseen ones", T_FIGURES),
    M("figures-corridor-full-width", "exploration/figures.py",
      "    half = cfg.obstacles.corridor_width / 2.0",
      "    half = cfg.obstacles.corridor_width",
      "the final map draws corridors twice their width", T_FIGURES),
    M("figures-collisions-of-the-whole-run", "exploration/figures.py",
      '    collisions = sum(t["collided"] for t in run.timeline[:n])',
      '    collisions = sum(t["collided"] for t in run.timeline)',
      "a map drawn up to leg n counts the collisions of legs after it", T_FIGURES),
    M("animation-frame-shows-the-legs-end-map", "exploration/figures.py",
      '    _landmarks_and_frame(ax, W, run, prev, "0.4")',
      '    _landmarks_and_frame(ax, W, run, f, "0.4")',
      "an animation frame shows the map the leg ends with, before the robot has seen it",
      T_FIGURES),
    M("animation-robot-at-the-legs-end", "exploration/figures.py",
      "    tp, ep = f.true_path[s], f.est_path[s]",
      "    tp, ep = f.true_path[-1], f.est_path[-1]",
      "an animation frame draws the robot where the leg ends", T_FIGURES),
    M("bench-world-without-obstacles", "exploration/timing.py",
      "    cfg = base.replace(obstacles={**base.obstacles.__dict__, **BENCH_OBSTACLES})",
      "    cfg = base",
      "bench times exploration in the config's world, not configs/explore.toml's obstacles",
      "tests/exploration/test_timing.py"),
    M("bench-leg-ms-a-total", "exploration/timing.py",
      '"leg_ms": 1e3 * wall / max(run.legs, 1),',
      '"leg_ms": 1e3 * wall,',
      "bench reports the whole exploration's wall time as one leg's",
      "tests/exploration/test_timing.py"),
    M("bench-engine-ms-a-total", "exploration/timing.py",
      '"engine_ms": 1e3 * run.leg_s / max(run.legs, 1),',
      '"engine_ms": 1e3 * run.leg_s,',
      "bench reports the engine's time over all legs as one leg's",
      "tests/exploration/test_timing.py"),
    # -- the executors --------------------------------------------------------------------------
    M("executor-map-left-keeps-its-workers", "learning/executors.py",
      "                if not finished:",
      "                if False:",
      "a map left before its last result lets the workers finish chunks nobody takes",
      *T_EXECUTORS),
    M("executor-close-waits-for-warming-workers", "learning/executors.py",
      "        if self._mapping or self._warming:",
      "        if self._mapping:",
      "close after start and before any map waits for the workers' start-up",
      *T_EXECUTORS),
    M("workers-take-ctrl-c", "learning/executors.py",
      "    signal.signal(signal.SIGINT, signal.SIG_IGN)",
      "    pass  # SIGINT left to the default handler",
      "a worker raises KeyboardInterrupt on Ctrl-C instead of leaving it to the parent",
      *T_EXECUTORS),
    M("worker-outlives-a-parent-gone-before-arming", "learning/executors.py",
      "    if os.getppid() != parent_pid:  # the parent died before the signal was armed",
      "    if False:",
      "a worker whose parent died before the death signal was armed goes on",
      *T_EXECUTORS),
    M("one-worker-spawns-a-pool", "learning/executors.py",
      "    return InProcess() if n == 1 else LocalProcesses(n)",
      "    return LocalProcesses(n)",
      "--workers 1 spawns a worker process instead of running here",
      *T_EXECUTORS),
    M("dask-map-leaves-its-tasks", "learning/executors.py",
      "            self.client.cancel(futures)",
      "            pass",
      "a Dask map left early (an interrupt, an error) leaves its tasks running on the cluster",
      *T_EXECUTORS),
    # -- the sensor model (the reference's and the plots'), the torch backend --------------------
    M("sensor-noise-as-std", "models/sensor.py",
      "        return np.diag([self.range_std**2, self.bearing_std**2])",
      "        return np.diag([self.range_std, self.bearing_std])",
      "the measurement covariance R holds the std, not the variance", *T_SENSOR),
    M("sensor-bearing-jacobian-heading-sign", "models/sensor.py",
      "    Hp = np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])",
      "    Hp = np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, 1.0]])",
      "the bearing's derivative in the heading has the wrong sign", *T_SENSOR),
    M("sensor-inverse-jacobian-without-range", "models/sensor.py",
      "    Gz = np.array([[c, -z[0] * s], [s, z[0] * c]])",
      "    Gz = np.array([[c, -s], [s, c]])",
      "a new landmark's covariance from the bearing's error forgets the range", *T_SENSOR),
    M("sensor-bearing-unwrapped", "models/sensor.py",
      "        z[:, 1] = wrap_angle(z[:, 1])",
      "        pass  # bearing left unwrapped",
      "a noisy bearing near +-pi is not wrapped", *T_SENSOR),
    M("sensor-any-visible-all-around", "models/sensor.py",
      "        if self.fov_deg < 360.0:",
      "        if False:",
      "any_visible ignores a limited field of view", *T_SENSOR),
    M("sensor-visible-ignores-min-range", "models/sensor.py",
      "& (z[:, 0] >= self.min_range)",
      "& (z[:, 0] >= 0.0)",
      "landmarks nearer than min_range count as visible", *T_SENSOR),
    M("sensor-half-fov-full", "models/sensor.py",
      "        return np.deg2rad(self.fov_deg) / 2.0",
      "        return np.deg2rad(self.fov_deg)",
      "the field of view is twice as wide as configured", *T_SENSOR),
    M("torch-pd-damping-sign", "sim/torch_backend.py",
      "    u_pd = (c.kp * e + c.kd * (e - e_prev)).clamp(-c.max_turn, c.max_turn)",
      "    u_pd = (c.kp * e - c.kd * (e - e_prev)).clamp(-c.max_turn, c.max_turn)",
      "the torch backend's P-D controller damps with the wrong sign", *T_TORCH),
    M("torch-hand-drives-while-turning", "sim/torch_backend.py",
      "    u_trans = torch.where(in_place, torch.zeros_like(e), torch.full_like(e, c.dtrans))",
      "    u_trans = torch.full_like(e, c.dtrans)",
      "the torch backend's hand controller drives on while it turns in place", *T_TORCH),
    M("torch-turn-before-move", "sim/torch_backend.py",
      "    tx = tx + a_t * torch.cos(tth)\n    ty = ty + a_t * torch.sin(tth)\n"
      "    tth = wrap(torch, tth + a_r)",
      "    tth = wrap(torch, tth + a_r)\n    tx = tx + a_t * torch.cos(tth)\n"
      "    ty = ty + a_t * torch.sin(tth)",
      "the torch backend's world turns before it moves (SPEC: move, then turn)", *T_TORCH),
    M("torch-predict-jacobian-sign", "sim/torch_filter.py",
      "    g02 = (-mt * sn)[:, None]",
      "    g02 = (mt * sn)[:, None]",
      "the torch filter's motion Jacobian has the wrong sign in d x / d theta", *T_TORCH),
    M("torch-predict-noise-asymmetric", "sim/torch_filter.py",
      "    P[:, 0, 1] += torch.where(active, cth * sn * vt, zero)",
      "    P[:, 0, 1] += torch.where(active, zero, zero)",
      "the torch filter adds the translation noise's x-y term below the diagonal only",
      *T_TORCH),
    M("torch-first-sighting-slot-shifted", "sim/torch_filter.py",
      "    ns_r = nseen[:, None] + init_i.cumsum(1) - init_i",
      "    ns_r = nseen[:, None] + init_i.cumsum(1)",
      "the torch filter puts a step's first sightings one slot too far", *T_TORCH),
    # -- landmark files, the logs' number tables, the Gymnasium environment ----------------------
    M("landmark-file-y-unchecked", "models/world.py",
      "        if not (0.0 <= x <= size and 0.0 <= y <= size):",
      "        if not (0.0 <= x <= size):",
      "a landmark file's landmark above or below the world is accepted",
      "tests/sim/test_landmark_layout.py", "tests/test_config.py"),
    M("landmark-layout-count-unchecked", "models/world.py",
      "    if len(layout) != n:",
      "    if False:",
      "a landmark file with another count than world.landmarks is taken",
      "tests/sim/test_landmark_layout.py", "tests/test_config.py"),
    M("tables-unicode-digits-accepted", "realdata/tables.py",
      '            ok = joined.isascii() and "_" not in joined',
      "            ok = True",
      'a log\'s "1_0" or full-width digits read as numbers', *T_TABLES),
    M("tables-cr-line-breaks-uncounted", "realdata/tables.py",
      '        n += block.count(b"\\n") + block.count(b"\\r")',
      '        n += block.count(b"\\n")',
      "a log with old-Mac line ends (CR only) overflows the rows it reserved", *T_TABLES),
    M("tables-integer-column-fractions", "realdata/tables.py",
      "    bad = np.nonzero((np.abs(vals) > 2.0**53) | (vals != np.round(vals)))[0]",
      "    bad = np.nonzero(np.abs(vals) > 2.0**53)[0]",
      "a fractional barcode or subject is truncated to an integer", *T_TABLES),
    M("env-reset-repeats-the-episode", "envs/single.py",
      "        self._episode += 1",
      "        pass  # the same episode again",
      "every reset() without a seed starts the same episode", "tests/envs/test_envs.py"),
    M("env-continuous-action-unclipped", "envs/single.py",
      "    return np.clip(a, space.low.astype(np.float64), space.high.astype(np.float64))",
      "    return a",
      "a continuous action outside the box is driven as given", "tests/envs/test_envs.py"),
    M("env-seed-keeps-the-episode-count", "envs/single.py",
      "            self._seed, self._episode = seed, 0",
      "            self._seed = seed",
      "reset(seed=s) after other episodes does not start episode 0 of s",
      "tests/envs/test_envs.py"),
    M("env-flag-taken-as-action", "envs/single.py",
      "            if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):",
      "            if not self.action_space.contains(action):",
      "step(True) drives action 1", "tests/envs/test_envs.py"),
    # -- the cost model of `slampilot bench` ---------------------------------------------------
    M("costmodel-first-look-predicted", "costmodel.py",
      "        predicted[0] = False",
      "        pass  # the first look counted with a prediction",
      "the cost model counts a prediction before the first look", *T_COSTMODEL),
    M("costmodel-step-inits-off-by-one", "costmodel.py",
      "    n_at = n_step[:, None] + 2 * (np.cumsum(new, axis=1) - new)",
      "    n_at = n_step[:, None] + 2 * np.cumsum(new, axis=1)",
      "a landmark first seen counts its own initialisation in the dimension it is fused at",
      *T_COSTMODEL),
    M("costmodel-first-sighting-an-update", "costmodel.py",
      "(first[None, :] < steps_idx)",
      "(first[None, :] <= steps_idx)",
      "the cost model counts a landmark's first sighting as an update", *T_COSTMODEL),
    M("costmodel-invariant-not-halved", "costmodel.py",
      "    return base + (a * n * n + b * n) // 2 + c",
      "    return base + a * n * n + b * n + c",
      "the invariant re-anchoring counted over the whole square, not the triangle",
      *T_COSTMODEL),
    M("costmodel-min-range-ignored", "costmodel.py",
      "    inrange = ~(rng > max_range) & ~(rng < min_range)",
      "    inrange = ~(rng > max_range)",
      "the cost model counts updates of landmarks nearer than min_range", *T_COSTMODEL),
    # -- the NumPy reference the engine is held to ------------------------------------------------
    M("reference-new-landmark-column-missing", "models/reference.py",
      "            self.P[:, i:i + 2] = cross.T",
      "            pass  # the new landmark's column left zero",
      "the reference fills a new landmark's row of P but not its column", *T_REFERENCE),
    M("reference-without-invariant-correction", "models/reference.py",
      '        if self.kind == "inekf":',
      "        if False:",
      "the reference's default filter makes the textbook update", *T_REFERENCE),
    M("reference-fov-twice-as-wide", "models/reference.py",
      "                or abs(brg[j]) > np.deg2rad(s.fov_deg) / 2.0):",
      "                or abs(brg[j]) > np.deg2rad(s.fov_deg)):",
      "the reference measures landmarks out to the whole field of view on each side",
      *T_REFERENCE),
    M("reference-filter-scale-ignored", "models/reference.py",
      "        st, sr = self.motion.std(u) * self.noise_scale",
      "        st, sr = self.motion.std(u)",
      "the reference's filter ignores noise.filter_scale", *T_REFERENCE),
    M("reference-innovation-bearing-unwrapped", "models/reference.py",
      "        nu[1] = wrap_angle(nu[1])",
      "        pass  # innovation's bearing left unwrapped",
      "the reference's bearing innovation is not wrapped", *T_REFERENCE),
    # -- the arrays legs are simulated on, `train` and `policy` on the command line ----------------
    M("arrays-fractional-index-truncated", "sim/arrays.py",
      "np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)))",
      "np.all(np.isfinite(arr)))",
      "a leg index of 1.5 is truncated to 1", "tests/sim/test_bad_input.py"),
    M("arrays-negative-row-counts-from-the-end", "sim/arrays.py",
      "or idx.min() < 0",
      "or idx.min() < -n",
      "take([-1]) gives the last row", "tests/sim/test_bad_input.py"),
    M("train-interrupt-exits-zero", "cli/train.py",
      "        return 130",
      "        return 0",
      "an interrupted train exits 0, as if it had finished",
      "tests/learning/test_workers.py::"
      "test_ctrl_c_with_two_workers_is_one_line_and_resumes_to_the_same_bytes"),
    M("export-any-suffix", "cli/train.py",
      '    if Path(args.out).suffix.lower() != ".h":',
      "    if False:",
      "policy export writes C to a file of any name", "tests/learning/test_export_c.py"),
    M("policy-info-reads-a-networks-log", "cli/train.py",
      '    if os.path.lexists(log) and getattr(policy, "kind", "psdp") != "network":',
      "    if os.path.lexists(log):",
      "policy info reads a network policy's training log as PSDP's",
      "tests/learning/test_deep_rl.py::"
      "test_train_then_evaluate_and_drive_through_the_command_line"),
    # -- fit-noise's command line ---------------------------------------------------------------
    M("fit-noise-writes-the-first-robots-fit", "cli/fit_noise.py",
      "    main_fit = fits[robots.index(args.robot)]",
      "    main_fit = fits[0]",
      "--out gets the first of --robots' fits, not --robot's",
      T_FIT_NOISE_ROBOTS),
    M("fit-noise-robots-share-a-seed", "cli/fit_noise.py",
      "spawn_key=(r - 1,)",
      "spawn_key=(0,)",
      "every robot's bootstrap draws the same resamples",
      T_FIT_NOISE_WORKERS),
    M("fit-noise-band-verdict-inverted", "cli/fit_noise.py",
      '        ("in" if f.heldout["inside"] else "OUT"))',
      '        ("OUT" if f.heldout["inside"] else "in"))',
      "the table says OUT for a held-out NIS inside its band",
      "tests/realdata/test_fit_noise_cli.py::test_the_table_says_what_the_json_says"),
    M("fit-noise-table-nis-with-spec", "cli/fit_noise.py",
      """        f"{f.heldout['mean_nis']:.3f} ({f.heldout['updates']} upd.)")""",
      """        f"{f.heldout['mean_nis_spec']:.3f} ({f.heldout['updates']} upd.)")""",
      "the table's held-out NIS is the one with SPEC's noise",
      "tests/realdata/test_fit_noise_cli.py::test_the_table_says_what_the_json_says"),
    # -- one compiled signature per kernel, and slampilot compile ------------------------------
    M("segments-blocked-passes-read-only", "models/obstacles.py",
      '_segments_blocked_nb(d, np.require(a, np.float64, "CW"), np.require(b, np.float64, "CW"),',
      "_segments_blocked_nb(d, np.ascontiguousarray(a), np.ascontiguousarray(b),",
      "the line-of-sight test hands its kernel a caller's read-only segments (a compile each)",
      T_KERNEL_ARGS + "test_obstacle_tests"),
    M("leg-events-obstacles-read-only", "sim/arrays.py",
      """np.require(
            obstacles, np.float64, "CW")""",
      """np.ascontiguousarray(
            obstacles, dtype=np.float64)""",
      "a world's frozen obstacles handed to the leg kernel read-only (a second compile)",
      "tests/sim/test_kernel_types.py::test_every_way_of_calling_run_gives_the_kernel_one_type"),
    M("classifier-x-read-only", "learning/svm.py",
      '        return np.require(X, np.float64, "CW")',
      "        return np.ascontiguousarray(X)",
      "the SVM vote handed a caller's read-only X (a second compile)",
      T_KERNEL_ARGS + "test_classifier_prediction"),
    M("classifier-unpickled-writable", "learning/svm.py",
      "frozen(value) if isinstance(value, np.ndarray) else value)",
      "value)",
      "an unpickled classifier keeps writable arrays (the vote compiled once more)",
      T_KERNEL_ARGS + "test_classifier_prediction"),
    M("grid-poses-read-only", "exploration/grid.py",
      '        return np.require(poses, np.float64, "CW")',
      "        return np.ascontiguousarray(poses)",
      "the coverage grid hands its kernel a caller's read-only poses",
      T_KERNEL_ARGS + "test_coverage_grid"),
    M("compile-skips-real-data", "precompile.py",
      '    ("real data", _real_data),\n',
      "",
      "slampilot compile leaves the replay loop to the first replay",
      "tests/test_precompile.py"),
    M("compile-groups-share-the-leg-kernel", "precompile.py",
      '    ("legs and policy", "exploration", "counter noise"),\n    ("filter", "real data"),\n',
      '    ("legs and policy", "exploration"),\n    ("filter", "real data", "counter noise"),\n',
      "compile --workers 2 drives legs in both processes (the leg kernel compiled twice at once)",
      "tests/test_precompile.py"),    # -- modules that had no mutant: angles and frames, the command line's shared parts and the
    #    evaluate command, the deep-RL train flags, the cache folder, the backend contract, the
    #    NumPy reference backend, the package's public names -------------------------------------
    M("geometry-wrap-angle-unfolded", "models/geometry.py",
      "    return w - TWO_PI * (w >= np.pi)",
      "    return w",
      "wrap_angle returns +pi for an angle just below -pi (mod 2 pi), outside [-pi, pi)",
      T_MODELS),
    M("geometry-wrap-fast-path-closed", "models/geometry.py",
      "    if 0.0 <= y < TWO_PI:",
      "    if 0.0 <= y <= TWO_PI:",
      "the compiled wrap returns +pi for pi (its fast path takes y = 2 pi)",
      T_MODELS),
    M("geometry-robot-frame-rotated-back", "models/geometry.py",
      "-s * d[..., 0] + c * d[..., 1]",
      "s * d[..., 0] + c * d[..., 1]",
      "to_robot_frame's lateral coordinate rotated the wrong way",
      T_MODELS),
    M("cli-config-given-twice-taken", "cli/common.py",
      "        if args.config is not None:\n            raise ArgumentError(",
      "        if False:\n            raise ArgumentError(",
      "a config given as a positional and as --config: the flag silently wins",
      "tests/test_config.py"),
    M("cli-policy-config-drops-set", "cli/common.py",
      "policy.config.with_overrides(\n        args.overrides)",
      "policy.config.with_overrides(\n        [])",
      "a policy command's --set is ignored when it runs in the policy's own config",
      T_EVAL, T_DRIVE),
    M("evaluate-legs-one-for-a-four-step-policy", "cli/evaluate.py",
      "legs = (cfg.eval.legs or policy.horizon)",
      "legs = (cfg.eval.legs or 1)",
      "evaluate drives a T-step policy for one leg by default instead of T",
      T_EVAL, T_SUMMARY),
    M("evaluate-landmark-file-counts-ignored", "cli/evaluate.py",
      "        counts = [cfg.world.landmarks]",
      "        counts = list(cfg.eval.landmarks)",
      "evaluate in a world read from a landmark file sweeps eval.landmarks' counts anyway",
      T_EVAL, "tests/evaluation/test_evaluation_bad_input.py", "tests/sim/test_landmark_layout.py"),
    M("evaluate-fewer-trials-than-counts", "cli/evaluate.py",
      "    if trials < len(counts):",
      "    if False:",
      "evaluate runs fewer trials than landmark counts (a count with no trial)",
      T_EVAL, "tests/evaluation/test_evaluation_bad_input.py"),
    M("cli-library-error-without-its-flag", "cli/__init__.py",
      "        flag = FLAGS.get(exc.param, exc.param)",
      "        flag = exc.param",
      "a library error names its parameter (workers) instead of the flag that set it (--workers)",
      "tests/test_precompile.py", "tests/learning/test_learning_bad_input.py"),
    M("cli-os-error-without-its-path", "cli/__init__.py",
      '        where = f"{exc.filename}: " if exc.filename else ""',
      '        where = ""',
      "an OS failure no check foresaw is reported without the file it concerns",
      "tests/test_reliability.py"),
    M("train-network-envs-ignored", "cli/train_network.py",
      "        settings = dataclasses.replace(settings, envs=args.envs)",
      "        pass",
      "train --algo ppo --envs N steps the default 64 sub-environments",
      "tests/learning/test_deep_rl.py"),
    M("train-network-legs-unchecked", "cli/train_network.py",
      "    if args.legs is not None and args.legs < 1:",
      "    if False:",
      "train --algo ppo --legs 0 is not refused in one line",
      "tests/learning/test_deep_rl.py"),
    M("jitcache-hash-top-level-only", "_jitcache.py",
      'return sorted(p for p in root.rglob("*.py")',
      'return sorted(p for p in root.glob("*.py")',
      "the cache key ignores the subpackages: a kernel inlining a changed model runs stale code",
      "tests/test_jitcache.py"),
    M("jitcache-hash-contents-only", "_jitcache.py",
      "        h.update(p.relative_to(root).as_posix().encode())",
      '        h.update(b"")',
      "the cache key ignores the files' paths (a module moved keeps the old key)",
      "tests/test_jitcache.py"),
    M("jitcache-prunes-recent-folders", "_jitcache.py",
      "            if now - d.stat().st_mtime <= max_age_days * 86400:",
      "            if now - d.stat().st_mtime <= 0:",
      "a process removes another version's cache folder that was used minutes ago",
      "tests/test_jitcache.py"),
    M("contract-psd-unchecked", "sim/contract.py",
      "            if low < -PSD_RTOL * scale:",
      "            if False:",
      "the backend contract accepts a symmetric covariance with a negative eigenvalue",
      "tests/sim/test_backend_contract.py"),
    M("contract-failed-flag-unchecked", "sim/contract.py",
      "    if not np.array_equal(np.asarray(res.failed), outside):",
      "    if False:",
      "the backend contract accepts a leg reported failed that arrived (or the reverse)",
      "tests/sim/test_backend_contract.py"),
    M("contract-slots-unchecked", "sim/contract.py",
      "        if not ok:\n            failures.add(name, f\"slot bookkeeping",
      "        if False:\n            failures.add(name, f\"slot bookkeeping",
      "the backend contract accepts slot_of, lm_of_slot and n_seen that disagree",
      "tests/sim/test_backend_contract.py"),
    M("contract-input-legs-may-change", "sim/contract.py",
      "        if not np.array_equal(a, c):\n            failures.add(name, check, f\"the input",
      "        if False:\n            failures.add(name, check, f\"the input",
      "the backend contract accepts a backend that writes into its input legs",
      "tests/sim/test_backend_contract.py"),
    M("reference-backend-params-unchecked", "sim/reference_backend.py",
      "        if self.params != kernel_params(self.cfg) or not np.array_equal(",
      "        if False and not np.array_equal(",
      "the NumPy reference backend ignores params it cannot honour instead of refusing them",
      "tests/sim/test_backend_contract.py"),
    M("reference-backend-first-look-again", "sim/reference_backend.py",
      "    ekf.sensed = bool(state.sensed[b])",
      "    ekf.sensed = False",
      "the NumPy reference backend takes a used filter's first look again on every leg",
      "tests/sim/test_backend_contract.py", "tests/sim/test_simulator.py"),
    M("reference-backend-slots-in-landmark-order", "sim/reference_backend.py",
      "            order = list(np.nonzero(state.slot_of[b] >= 0)[0][np.argsort(\n"
      "                state.slot_of[b][state.slot_of[b] >= 0])])  # landmarks by slot",
      "            order = list(np.nonzero(state.slot_of[b] >= 0)[0])",
      "the NumPy reference backend writes a carried map back in landmark order, not slot order",
      "tests/sim/test_backend_contract.py", "tests/sim/test_simulator.py"),
    M("package-alias-not-followed", "__init__.py",
      "_importlib.import_module(f\".{module}\", __name__), _ALIASES.get(name, name))",
      "_importlib.import_module(f\".{module}\", __name__), name)",
      "slampilot.controller_from_spec raises AttributeError (the alias of from_spec)",
      "tests/test_architecture.py", T_DRIVE),
    M("policy-spec-skips-the-action-check", "learning/__init__.py",
      '    check_actions(policy, cfg, f"policy {arg}")\n',
      "",
      "policy:FILE accepts a policy trained on other splines than the config's",
      T_DRIVE, "tests/exploration/test_explore.py"),
]


# -- running --------------------------------------------------------------------------------------

def copy_tree(dest: Path) -> Path:
    """The parts of the repository the tests need, copied into ``dest / "tree"``."""
    tree = dest / "tree"
    tree.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", ".hypothesis",
                                    "*.egg-info", "*.nbi", "*.nbc")
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, tree / name, ignore=ignore)
        elif src.is_file():
            shutil.copy2(src, tree / name)
    return tree


def check_mutants(mutants, tree: Path) -> None:
    ids = [m.id for m in mutants]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise SystemExit(f"mutation: duplicate mutant ids {sorted(dup)}")
    for m in mutants:
        text = (tree / PACKAGE / m.file).read_text()
        n = text.count(m.old)
        if n != 1:
            raise SystemExit(f"mutation: {m.id}: the text to mutate occurs {n} times in "
                             f"{m.file} (must be once): {m.old!r}")
        for t in selections(m.tests):
            if not (tree / t.split("::")[0]).is_file():
                raise SystemExit(f"mutation: {m.id}: no test file {t}")


def selections(tests) -> list[str]:
    """The test files and node ids among pytest arguments (options and their values left out)."""
    out, skip = [], False
    for t in tests:
        if skip:
            skip = False
        elif t in ("-m", "-k"):
            skip = True
        elif not t.startswith("-"):
            out.append(t)
    return out


def pytest_args(tests) -> list[str]:
    # Slow tests run when a mutant names them (the default deselects them); a mutant's own -m
    # comes later and wins.
    return [sys.executable, "-m", "pytest", "-x", "-q", "-rfE", "-p", "no:cacheprovider",
            "-m", "slow or not slow", *tests]


def environment(tree: Path, numba_cache: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree / "src")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["NUMBA_CACHE_DIR"] = str(numba_cache)
    env.pop("HYPOTHESIS_PROFILE", None)
    return env


def run(cmd, cwd: Path, env: dict, timeout: float) -> tuple[int | None, str, float]:
    """Run ``cmd`` in a session of its own; on timeout kill the whole session.  Returns (exit
    status or None on timeout, output, seconds)."""
    t0 = time.monotonic()
    with tempfile.TemporaryFile() as out:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            rc = None
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # whatever the tests left running
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
        out.seek(0)
        text = out.read().decode(errors="replace")
    return rc, text, time.monotonic() - t0


def first_failure(output: str) -> str | None:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" - ")[0]
    return None


def mutate(path: Path, old: str, new: str) -> tuple[str, tuple[int, int]]:
    text = path.read_text()
    st = path.stat()
    path.write_text(text.replace(old, new, 1))
    return text, (st.st_atime_ns, st.st_mtime_ns)


def restore(path: Path, text: str, times: tuple[int, int]) -> None:
    path.write_text(text)
    os.utime(path, ns=times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="OUT", help="write the results as JSON")
    ap.add_argument("--only", metavar="ID,...", help="run only these mutants")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copy")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="seconds a mutant's test run may take before it counts as killed "
                         "(default 600)")
    args = ap.parse_args(argv)

    mutants = MUTANTS
    if args.only:
        want = args.only.split(",")
        unknown = set(want) - {m.id for m in MUTANTS}
        if unknown:
            ap.error(f"unknown mutant ids: {', '.join(sorted(unknown))}")
        mutants = [m for m in MUTANTS if m.id in want]
    if args.list:
        for m in mutants:
            flags = ("issue " if m.issue else "") + ("compiled" if m.compiled else "")
            print(f"{m.id:40s} {m.file:26s} {flags:15s} {m.what}")
        print(f"{len(mutants)} mutants")
        return 0

    work = Path(tempfile.mkdtemp(prefix="slampilot-mutation-"))
    t_start = time.monotonic()
    try:
        tree = copy_tree(work)
        check_mutants(mutants, tree)
        shared_cache = work / "numba-shared"
        env = environment(tree, shared_cache)
        probe = subprocess.run([sys.executable, "-c",
                                "import slampilot; print(slampilot.__file__)"],
                               cwd=tree, env=env, capture_output=True, text=True)
        if probe.returncode != 0 or not probe.stdout.strip().startswith(str(tree)):
            print(f"mutation: the copy's package is not the one imported: {probe.stdout}"
                  f"{probe.stderr}", file=sys.stderr)
            return 2
        # The baseline: every selected test passes on the unmutated copy.
        files = {t for m in mutants for t in selections(m.tests) if "::" not in t}
        tests = []
        for m in mutants:
            for t in selections(m.tests):
                if t not in tests and t.split("::")[0] not in files - {t}:
                    tests.append(t)
        print(f"baseline: {len(tests)} test selections on the unmutated copy ...", flush=True)
        rc, out, secs = run(pytest_args(tests), tree, env, timeout=1800)
        if rc != 0:
            print(out[-6000:])
            print(f"mutation: the baseline does not pass (exit {rc}); nothing to measure",
                  file=sys.stderr)
            return 2
        print(f"baseline passed in {secs:.0f} s", flush=True)

        results = []
        for k, m in enumerate(mutants, 1):
            path = tree / PACKAGE / m.file
            text, times = mutate(path, m.old, m.new)
            cache = work / f"numba-{m.id}" if m.compiled else shared_cache
            try:
                rc, out, secs = run(pytest_args(m.tests), tree, environment(tree, cache),
                                    args.timeout)
            finally:
                restore(path, text, times)
                if m.compiled:
                    shutil.rmtree(cache, ignore_errors=True)
            if rc is None:
                status, by = "killed", f"timeout after {args.timeout:.0f} s"
            elif rc in (1, 2, 3):  # failures, interrupted (import errors), internal error
                status, by = "killed", first_failure(out) or f"pytest exit {rc}"
            elif rc == 0:
                status, by = "survived", None
            else:  # 4: usage error, 5: no tests collected: the table is wrong, not the code
                print(out[-3000:])
                print(f"mutation: {m.id}: pytest exit {rc}; fix the mutant's tests",
                      file=sys.stderr)
                return 2
            results.append({**asdict(m), "compiled": m.compiled, "status": status,
                            "killed_by": by, "seconds": round(secs, 1)})
            print(f"[{k:2d}/{len(mutants)}] {status:8s} {m.id:40s} {secs:6.1f} s  "
                  f"{by or m.what}", flush=True)
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)

    killed = [r for r in results if r["status"] == "killed"]
    survived = [r for r in results if r["status"] == "survived"]
    issue_survived = [r["id"] for r in survived if r["issue"]]
    score = len(killed) / len(results) if results else float("nan")
    wall = time.monotonic() - t_start
    print(f"\nkilled {len(killed)}/{len(results)} mutants ({score:.0%}) in {wall / 60:.1f} min")
    for r in survived:
        print(f"  survived: {r['id']} ({r['file']}): {r['what']}")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "total": len(results), "killed": len(killed),
            "survived": [{"id": r["id"], "file": r["file"], "what": r["what"]}
                         for r in survived],
            "score": score, "wall_s": round(wall, 1), "mutants": results}, indent=2) + "\n")
    ok = score >= MIN_SCORE and not issue_survived
    if issue_survived:
        print(f"mutants of the issue that survived: {', '.join(issue_survived)}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
