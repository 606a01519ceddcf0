"""The evaluation report: typed summaries of a :class:`~slampilot.evaluation.comparison.Comparison`.

:func:`evaluate` drives a learned policy, the hand controller, the planning oracle (and the
chained one-step policy) on shared trials and returns an :class:`EvaluationReport`;
``report.to_dict()`` is the JSON that ``slampilot evaluate --json`` writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..checks import is_integer
from ..progress import ProgressCallback
from .comparison import Comparison, check_evaluation_sizes, compare, make_controllers
from .statistics import (bootstrap_gain_interval, fraction_better, gain_fraction, mean_interval,
                         win_probability_if_consistent)

METRICS = ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq", "pose_nees",
           "map_nees", "path_length_m")
"""The per-trial metrics that are summarised: the filter's belief (the trace metrics), the
truth beside it (map SSE, squared pose error, NEES), and the path length.  Lower counts as
better for every one in ``fraction_better``; for the NEES, a consistent filter averages 3 (pose)
and 1 (map, per degree of freedom)."""

CONTROLLERS = ("learned", "hand", "oracle", "chained")

INTERVALS = {"mean": "Student t, 95% (two-sided)",
             "fraction_better": "Wilson score, 95%",
             "oracle_gain_fraction": "paired percentile bootstrap over trials, "
                                     "2000 resamples, seeded"}
"""How each kind of interval in a report is computed."""


def finite_or_none(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN), numpy scalars
    made plain."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


@dataclass(frozen=True)
class MetricSummary:
    """Mean with its Student-t 95% interval, and the median, of one metric over trials."""

    mean: float
    ci95: tuple[float, float]
    median: float

    n: int = 0  #: trials with a finite value (map NEES is undefined where nothing was seen)

    @classmethod
    def of(cls, x: np.ndarray) -> "MetricSummary":
        x = np.asarray(x, dtype=float)
        x = x[np.isfinite(x)]
        mean, ci = mean_interval(x)
        return cls(mean, (ci[0], ci[1]), float(np.median(x)) if x.size else float("nan"),
                   int(x.size))

    def to_dict(self) -> dict:
        return {"mean": self.mean, "ci95": [self.ci95[0], self.ci95[1]], "median": self.median,
                "n": self.n}


@dataclass(frozen=True)
class FractionBetter:
    """How often one controller is strictly below another on a metric, Wilson 95% interval."""

    value: float
    ci95: tuple[float, float]
    wins: int
    ties: int
    n: int

    @classmethod
    def of(cls, a, b) -> "FractionBetter":
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        ok = np.isfinite(a) & np.isfinite(b)  # trials where both are defined
        if not ok.any():
            return cls(float("nan"), (float("nan"), float("nan")), 0, 0, 0)
        d = fraction_better(a[ok], b[ok])
        return cls(d["value"], tuple(d["ci95"]), d["wins"], d["ties"], d["n"])

    def to_dict(self) -> dict:
        return {"value": self.value, "ci95": list(self.ci95), "wins": self.wins,
                "ties": self.ties, "n": self.n}


@dataclass(frozen=True)
class ControllerSummary:
    """One controller's metrics over a set of trials."""

    metrics: Mapping[str, MetricSummary]
    failures: int  #: failed legs
    failed_trials: int  #: trials with at least one failed leg
    decision_ms: float | None = None  #: per decision, amortised over batches
    decision_ms_single: float | None = None  #: one decision for a batch of one

    def __getitem__(self, metric: str) -> MetricSummary:
        return self.metrics[metric]

    def to_dict(self) -> dict:
        out: dict = {m: s.to_dict() for m, s in self.metrics.items()}
        out["failures"] = self.failures
        out["failed_trials"] = self.failed_trials
        if self.decision_ms is not None or self.decision_ms_single is not None:
            out["decision_ms"] = self.decision_ms
            out["decision_ms_single"] = self.decision_ms_single
        return out


@dataclass(frozen=True)
class LandmarkBreakdown:
    """The summaries of the trials of one landmark count."""

    trials: int
    controllers: Mapping[str, ControllerSummary]
    fraction_better: Mapping[str, FractionBetter] | None = None
    oracle_gain_fraction: float | None = None

    def to_dict(self) -> dict:
        out: dict = {"trials": self.trials,
                     "controllers": {k: v.to_dict() for k, v in self.controllers.items()}}
        if self.fraction_better is not None:
            out["fraction_better"] = {m: f.to_dict() for m, f in self.fraction_better.items()}
        if self.oracle_gain_fraction is not None:
            out["oracle_gain_fraction"] = self.oracle_gain_fraction
        return out


@dataclass(frozen=True)
class OracleGain:
    """How much of the planning oracle's gain over hand the learned controller gets, and how
    much faster it decides."""

    fraction: float  #: (hand - learned) / (hand - oracle), mean pose uncertainty
    ci95: tuple[float, float]  #: paired bootstrap
    fraction_median: float  #: the same with medians
    decision_speedup: float  #: oracle / learned decision time, batched
    decision_speedup_single: float  #: the same, one state at a time


@dataclass(frozen=True)
class EvaluationReport:
    """Everything :func:`evaluate` measured; :meth:`to_dict` is its JSON.

    ``controllers[name][metric].mean`` and friends; ``fraction_better[metric]`` (learned
    strictly below hand, ties count as not better); ``learned_beats[other][metric]`` the same
    against every other controller; ``by_landmarks[N]`` per landmark count; ``oracle`` the
    oracle-gain figures; ``if_consistent["pose_error_sq"]`` the share of trials in which
    learned's true pose error would be below hand's if both filters were consistent, predicted
    from their final pose covariances (:func:`~slampilot.evaluation.statistics.
    win_probability_if_consistent`), to read beside ``fraction_better["pose_error_sq"]``.
    """

    trials: int
    legs: int
    seed: int
    landmark_counts: tuple[int, ...]
    controllers: Mapping[str, ControllerSummary]
    by_landmarks: Mapping[int, LandmarkBreakdown]
    fraction_better: Mapping[str, FractionBetter] | None = None
    learned_beats: Mapping[str, Mapping[str, FractionBetter]] | None = None
    oracle: OracleGain | None = None
    if_consistent: Mapping[str, float] | None = None
    policy: str | None = None
    plots: tuple[str, ...] | None = None
    extra: Mapping[str, object] = field(default_factory=dict)

    def mean(self, controller: str, metric: str) -> float:
        return self.controllers[controller][metric].mean

    def to_dict(self) -> dict:
        rep: dict = {"trials": self.trials, "legs": self.legs, "seed": self.seed,
                     "landmark_counts": list(self.landmark_counts), "intervals": dict(INTERVALS),
                     "controllers": {k: v.to_dict() for k, v in self.controllers.items()}}
        if self.fraction_better is not None:
            rep["fraction_better"] = {m: f.to_dict() for m, f in self.fraction_better.items()}
        if self.learned_beats is not None:
            rep["learned_beats"] = {o: {m: f.to_dict() for m, f in d.items()}
                                    for o, d in self.learned_beats.items()}
        rep["by_landmarks"] = {str(n): b.to_dict() for n, b in self.by_landmarks.items()}
        if self.if_consistent is not None:
            rep["fraction_better_if_consistent"] = dict(self.if_consistent)
        if self.oracle is not None:
            o = self.oracle
            rep["oracle_gain_fraction"] = o.fraction
            rep["oracle_gain_fraction_ci95"] = list(o.ci95)
            rep["oracle_gain_fraction_median"] = o.fraction_median
            rep["decision_speedup_vs_oracle"] = o.decision_speedup
            rep["decision_speedup_vs_oracle_single"] = o.decision_speedup_single
        if self.policy is not None:
            rep["policy"] = self.policy
        if self.plots is not None:
            rep["plots"] = list(self.plots)
        rep.update(self.extra)
        return finite_or_none(rep)


def _controller_summary(comp: Comparison, name: str, i: int | None = None,
                        timing: bool = False) -> ControllerSummary:
    metrics = {m: MetricSummary.of(comp.metric(name, m, i)) for m in METRICS}
    rs = comp.results[name] if i is None else [comp.results[name][i]]
    fails = np.concatenate([r.failures for r in rs])
    ms = ms1 = None
    if timing:
        secs = sum(r.decision_s for r in rs)
        decisions = sum(r.decisions for r in rs)
        ms = 1e3 * secs / decisions if decisions else float("nan")
        ms1 = comp.single_decision_ms.get(name, float("nan"))
    return ControllerSummary(metrics, int(fails.sum()), int(np.count_nonzero(fails)), ms, ms1)


def summarize(comp: Comparison, reference: str = "learned", baseline: str = "hand",
              oracle: str = "oracle") -> EvaluationReport:
    """The report of a :class:`~slampilot.evaluation.comparison.Comparison`."""
    names = list(comp.results)
    controllers = {n: _controller_summary(comp, n, timing=True) for n in names}
    have = reference in comp.results and baseline in comp.results
    fb = ({m: FractionBetter.of(comp.metric(reference, m), comp.metric(baseline, m))
           for m in METRICS} if have else None)
    beats = None
    if reference in comp.results:
        # The same count against every other controller (hand's is fraction_better).
        beats = {other: {m: FractionBetter.of(comp.metric(reference, m), comp.metric(other, m))
                         for m in METRICS}
                 for other in names if other != reference}
    by = {}
    for i, n in enumerate(comp.landmark_counts):
        fbi = ({m: FractionBetter.of(comp.metric(reference, m, i), comp.metric(baseline, m, i))
                for m in METRICS} if have else None)
        gain = None
        if have and oracle in comp.results:
            gain = gain_fraction(*(float(comp.metric(c, "pose_uncertainty", i).mean())
                                   for c in (baseline, reference, oracle)))
        by[n] = LandmarkBreakdown(len(comp.scenarios[i]),
                                  {name: _controller_summary(comp, name, i) for name in names},
                                  fbi, gain)
    og = None
    if have and oracle in comp.results:
        h, lrn, o = (comp.metric(c, "pose_uncertainty") for c in (baseline, reference, oracle))
        ref, orc = controllers[reference], controllers[oracle]
        og = OracleGain(
            fraction=gain_fraction(float(h.mean()), float(lrn.mean()), float(o.mean())),
            ci95=tuple(bootstrap_gain_interval(h, lrn, o, comp.seed)),
            # The same with medians: pose uncertainty is heavy-tailed, and a few trials can
            # dominate the means.
            fraction_median=gain_fraction(float(np.median(h)), float(np.median(lrn)),
                                          float(np.median(o))),
            decision_speedup=(orc.decision_ms / ref.decision_ms if ref.decision_ms > 0
                              else float("nan")),
            decision_speedup_single=(orc.decision_ms_single / ref.decision_ms_single
                                     if ref.decision_ms_single > 0 else float("nan")))
    consistent = None
    if have:
        def pose_covs(name):
            return np.concatenate([r.state.P[:, :3, :3] for r in comp.results[name]])

        # Its own stream (not the trials'): the prediction leaves every measured number as is.
        rng = np.random.default_rng(np.random.SeedSequence([comp.seed, 0x1F_C0_45]))
        p = win_probability_if_consistent(pose_covs(reference), pose_covs(baseline), rng)
        consistent = {"pose_error_sq": float(np.nanmean(p)) if np.isfinite(p).any()
                      else float("nan")}
    total = sum(len(s) for s in comp.scenarios)
    return EvaluationReport(total, comp.legs, comp.seed, tuple(comp.landmark_counts), controllers,
                            by, fb, beats, og, if_consistent=consistent)


def evaluate(policy, cfg, trials: int, legs: int | None, landmark_counts, seed: int,
             callback: ProgressCallback | None = None, chained_policy=None,
             return_comparison: bool = False):
    """Judge a learned policy against the hand controller and the planning oracle.

    Controllers, all on the same trials (common random numbers): ``learned``
    (:class:`~slampilot.controllers.PolicyController`), ``hand``, ``oracle``
    (:class:`~slampilot.controllers.OracleController`) and, for a multi-step policy or when
    ``chained_policy`` is given, ``chained`` (``pi_1`` repeated on every leg; a fair comparison
    needs a separately trained one-step policy as ``chained_policy``, otherwise ``pi_1`` of
    ``policy`` is used).

    Parameters
    ----------
    policy : Policy
    cfg : Config
        The world to evaluate in (its actions must be the policy's).
    trials : int
        Split evenly over ``landmark_counts`` (at least one each).
    legs : int or None
        Legs per trial (None or 0: the policy's horizon).
    landmark_counts : sequence of int
    seed : int
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` per controller and landmark count.
    chained_policy : Policy, optional
    return_comparison : bool
        Also return the raw :class:`~slampilot.evaluation.comparison.Comparison`.

    Returns
    -------
    EvaluationReport
        (and the comparison with ``return_comparison``).  Non-finite numbers become None in
        its ``to_dict()``.

    The oracle plans in its own map, so it is not an upper bound: early in a trial it knows few
    landmarks, and a learned policy that has picked up where landmarks tend to be can beat it.
    """
    from ..sim.scenarios import check_seed

    check_seed(seed)
    legs = policy.horizon if legs is None or (is_integer(legs) and legs == 0) else legs
    check_evaluation_sizes(trials, legs, landmark_counts)
    comp = compare(make_controllers(policy, chained_policy), cfg, trials, legs,
                   landmark_counts, seed, callback=callback)
    rep = summarize(comp)
    return (rep, comp) if return_comparison else rep
