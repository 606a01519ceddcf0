"""Judging a controller: the uncertainty and error metrics of the paper (sec. V)."""

from __future__ import annotations

import numpy as np


def pose_uncertainty(cov) -> float:
    """Trace of the pose block of a covariance (D, D) or (3, 3)."""
    return float(np.trace(np.asarray(cov)[:3, :3]))


def map_uncertainty(cov, seen, world_size: float) -> float:
    """Sum over landmarks of the trace of their 2x2 covariance.

    Parameters
    ----------
    cov : (D, D) ndarray in landmark order
    seen : (N,) bool
    world_size : float
        A landmark never seen counts at the uniform prior over the world, W^2/12 per axis.
    """
    cov = np.asarray(cov)
    seen = np.asarray(seen, dtype=bool)
    diag = np.diagonal(cov)[3:].reshape(-1, 2).sum(axis=1)
    prior = 2.0 * world_size**2 / 12.0
    return float(np.where(seen, diag, prior).sum())


def map_sse(landmark_estimates, landmarks_true, seen, world_size: float) -> float:
    """Sum over landmarks of the squared distance between estimate and truth.

    A landmark never seen counts at W^2/6 (the expected squared error of a uniform guess).
    """
    est = np.asarray(landmark_estimates, dtype=float)
    true = np.asarray(landmarks_true, dtype=float)
    seen = np.asarray(seen, dtype=bool)
    d2 = np.where(seen, np.sum((np.nan_to_num(est) - true) ** 2, axis=-1), world_size**2 / 6.0)
    return float(d2.sum())


# ================================================================================================
# Comparing controllers on common trials
# ================================================================================================
#
# Everything below drives controllers through the compiled leg simulator; it is imported here at
# the bottom so that the metric functions above stay importable without it.

import math  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

from .errors import SlampilotError  # noqa: E402
from .rollout import (BatchState, Controller, HandController, LegSimulator,  # noqa: E402
                      Scenarios, TrialResult, drive)

METRICS = ("pose_uncertainty", "map_uncertainty", "map_sse", "path_length_m")
"""The per-trial metrics that are summarised (lower is better for every one)."""

CONTROLLERS = ("learned", "hand", "oracle", "chained")

#: Where the oracle puts the landmarks its filter has not seen yet: far outside any world, so
#: that its noiseless look-ahead never observes them (its model of the world is its own map).
FAR_AWAY = 1.0e9


# -- the planning oracle ----------------------------------------------------------------------

class OracleController(Controller):
    """A one-step planning oracle: at each waypoint it tries every action in its own model.

    For each state of the batch and each candidate action (every spline action, and the hand
    controller unless ``include_hand=False``) it drives the next leg in the filter's model of the
    world, with no noise: the truth is the current estimate (a copy of the filter with
    ``true_pose := estimated pose``), the landmarks are the filter's current estimates (a
    landmark it has not seen is unknown to it and is put :data:`FAR_AWAY`, so it is never
    observed), and every noise stream is zero.  The filter then follows the *expected* path and
    its covariance is the covariance the filter expects to have at the waypoint.  The oracle
    picks the candidate with the least trace of the final pose covariance (a candidate that fails
    to arrive in the model is only picked if all fail); ties go to the lowest action index (the
    hand controller is index -1).

    All ``B x C`` candidate legs of a batch go through the compiled kernel in one call; a batch
    too large for ``max_bytes`` of covariance copies is cut into as few calls as needed.

    Parameters
    ----------
    include_hand : bool
        Also consider the hand controller (default True, so that in its own model the oracle is
        never worse than hand).
    max_bytes : int
        Bound on the memory of the candidates' covariance matrices per kernel call.
    knows_unseen : bool
        A diagnostic variant (default False): put the landmarks the filter has not seen yet at
        their true positions, so the oracle plans with knowledge of where they are.  Seen
        landmarks stay at the filter's estimates either way.
    """

    name = "oracle"

    def __init__(self, include_hand: bool = True, max_bytes: int = 1 << 30,
                 knows_unseen: bool = False):
        self.include_hand = bool(include_hand)
        self.max_bytes = int(max_bytes)
        self.knows_unseen = bool(knows_unseen)
        if self.knows_unseen:
            self.name = "oracle_known_map"

    def candidates(self, sim: LegSimulator) -> np.ndarray:
        """The candidate actions, in increasing index order (-1 is the hand controller)."""
        first = -1 if self.include_hand else 0
        return np.arange(first, sim.n_actions, dtype=np.int64)

    def predict(self, sim: LegSimulator, state: BatchState, waypoints,
                unseen_at=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The oracle's noiseless prediction for every state and candidate action.

        Parameters
        ----------
        sim : LegSimulator
        state : BatchState
            Not modified.
        waypoints : (B, 2)
            The target of each state's next leg.
        unseen_at : (B, N, 2), optional
            Where to put the landmarks the filter has not seen (default: :data:`FAR_AWAY`).

        Returns
        -------
        values : (B, C) float
            Predicted trace of the pose covariance at the waypoint.
        failed : (B, C) bool
            The candidate did not arrive within its step cap in the model.
        candidates : (C,) int
            :meth:`candidates`.
        """
        cand = self.candidates(sim)
        B, C = len(state), len(cand)
        N = state.slot_of.shape[1]
        D = state.P.shape[1]
        values = np.empty((B, C))
        failed = np.zeros((B, C), dtype=np.bool_)
        if B == 0:
            return values, failed, cand
        waypoints = np.asarray(waypoints, dtype=np.float64).reshape(B, 2)
        # The oracle's world: its own map, unseen landmarks out of reach.
        lm_all = state.landmark_estimates()
        lm_all = np.where(np.isnan(lm_all), FAR_AWAY if unseen_at is None else unseen_at,
                          lm_all)
        # Zero noise: streams of length one suffice (the kernel reads them modulo their length).
        eps_motion = np.zeros((1, 1, 1, 2))
        eps_meas = np.zeros((1, 1, 1, N, 2))
        per_call = max(1, self.max_bytes // max(1, C * D * D * 8))
        for lo in range(0, B, per_call):
            hi = min(B, lo + per_call)
            n = hi - lo
            rep = np.repeat(np.arange(lo, hi), C)
            cs = state.take(rep)  # copies
            cs.true_pose = cs.mu[:, :3].copy()  # never a view of mu (N = 0)
            landmarks = np.ascontiguousarray(lm_all[lo:hi])
            lm_index = np.repeat(np.arange(n, dtype=np.int64), C)
            wps = np.ascontiguousarray(np.repeat(waypoints[lo:hi], C, axis=0))
            actions = np.ascontiguousarray(np.tile(cand, n))
            zeros = np.zeros(n * C, dtype=np.int64)
            steps = np.zeros(n * C, dtype=np.int64)
            fail = np.zeros(n * C, dtype=np.bool_)
            dist = np.zeros(n * C)
            rec = np.zeros((1, 1, 3))
            rec_cov = np.zeros((1, 1, 3, 3))
            sim._call(cs, landmarks, lm_index, wps, actions, eps_motion, eps_meas, zeros, zeros,
                      steps, fail, dist, rec, rec.copy(), rec_cov, False)
            values[lo:hi] = np.einsum("bii->b", cs.P[:, :3, :3]).reshape(n, C)
            failed[lo:hi] = fail.reshape(n, C)
        return values, failed, cand

    @staticmethod
    def pick(values: np.ndarray, failed: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The chosen action per row: least predicted value among the candidates that arrive
        (all of them where none does), the first (lowest index) on ties."""
        v = np.where(failed, np.inf, values)
        none_arrive = failed.all(axis=1)
        v[none_arrive] = values[none_arrive]
        return candidates[np.argmin(v, axis=1)]

    def choose(self, sim, state, scenarios, leg, legs_total):
        wps = scenarios.waypoints[state.scenario, leg]
        unseen = scenarios.landmarks[state.scenario] if self.knows_unseen else None
        return self.pick(*self.predict(sim, state, wps, unseen))


# -- statistics -----------------------------------------------------------------------------------

def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval for a binomial proportion (Wilson 1927; Newcombe 1998, method 3).

    Parameters
    ----------
    successes, n : int
        ``0 <= successes <= n``, ``n >= 1``.
    z : float
        Standard-normal quantile (1.96: 95 %).

    Returns
    -------
    (lo, hi) : floats in [0, 1]; ``lo == 0`` exactly when ``successes == 0`` and ``hi == 1``
    exactly when ``successes == n``.
    """
    s, n = int(successes), int(n)
    if n < 1:
        raise ValueError(f"wilson_interval: n must be >= 1, got {n}")
    if not 0 <= s <= n:
        raise ValueError(f"wilson_interval: successes must be in 0..{n}, got {s}")
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"wilson_interval: z must be finite and > 0, got {z}")
    p = s / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    lo = 0.0 if s == 0 else max(0.0, centre - half)
    hi = 1.0 if s == n else min(1.0, centre + half)
    return lo, hi


def mean_interval(x, confidence: float = 0.95) -> tuple[float, tuple[float, float]]:
    """Mean and Student-t confidence interval of the mean (NaN interval for fewer than 2)."""
    from scipy.stats import t as student_t

    x = np.asarray(x, dtype=float)
    m = float(x.mean()) if x.size else float("nan")
    if x.size < 2:
        return m, (float("nan"), float("nan"))
    half = float(student_t.ppf(0.5 + confidence / 2.0, x.size - 1) * x.std(ddof=1)
                 / math.sqrt(x.size))
    return m, (m - half, m + half)


def fraction_better(a, b) -> dict:
    """How often ``a < b`` (strictly; lower is better), with its Wilson 95 % interval."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = int(a.size)
    wins = int(np.sum(a < b))
    lo, hi = wilson_interval(wins, n)
    return {"value": wins / n, "ci95": [lo, hi], "wins": wins, "ties": int(np.sum(a == b)),
            "n": n}


def gain_fraction(hand: float, learned: float, oracle: float) -> float:
    """``(hand - learned) / (hand - oracle)``: the share of the oracle's gain over hand that the
    learned controller gets (NaN when the oracle gains nothing)."""
    gap = hand - oracle
    if not math.isfinite(gap) or abs(gap) <= 1e-12 * max(abs(hand), 1e-300):
        return float("nan")
    return (hand - learned) / gap


def bootstrap_gain_interval(hand, learned, oracle, seed: int, n_boot: int = 2000,
                            confidence: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of :func:`gain_fraction` of the means, resampling trials
    (paired: one trial's three values stay together) with a seeded Generator."""
    h, lrn, o = (np.asarray(v, dtype=float) for v in (hand, learned, oracle))
    n = h.size
    if n < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xB007]))
    idx = rng.integers(0, n, size=(n_boot, n))
    hm, lm, om = h[idx].mean(axis=1), lrn[idx].mean(axis=1), o[idx].mean(axis=1)
    gap = hm - om
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(np.abs(gap) > 0, (hm - lm) / gap, np.nan)
    g = g[np.isfinite(g)]
    if g.size < n_boot // 2:
        return float("nan"), float("nan")
    a = (1.0 - confidence) / 2.0
    return float(np.quantile(g, a)), float(np.quantile(g, 1.0 - a))


# -- the trials --------------------------------------------------------------------------------

def split_trials(trials: int, landmark_counts) -> list[int]:
    """Trials per landmark count: an even split, the remainder to the first counts."""
    counts = list(landmark_counts)
    k = len(counts)
    if k == 0:
        raise SlampilotError("landmark counts: need at least one")
    if trials < k:
        raise SlampilotError(f"trials ({trials}) must be at least the number of landmark "
                             f"counts ({k})")
    return [trials // k + (i < trials % k) for i in range(k)]


def evaluation_scenarios(cfg, trials: int, legs: int, landmark_counts, seed: int,
                         lookahead: int = 1) -> list[Scenarios]:
    """One :class:`Scenarios` set per landmark count, the trials split evenly over them.

    Trial ``i`` of landmark count ``N`` depends only on ``(seed, N, i)``, so more trials add
    trials without changing the first ones.
    """
    counts = [int(c) for c in landmark_counts]
    if len(set(counts)) != len(counts):
        raise SlampilotError(f"landmark counts must be distinct, got {counts}")
    if any(c < 0 for c in counts):
        raise SlampilotError(f"landmark counts must be >= 0, got {counts}")
    if legs < 1:
        raise SlampilotError(f"legs must be >= 1, got {legs}")
    per = split_trials(int(trials), counts)
    return [Scenarios.sample(cfg, np.random.SeedSequence([int(seed), 0xE7A1, n]), s, legs,
                             extra_waypoints=max(int(lookahead) - 1, 0), n_landmarks=n)
            for n, s in zip(counts, per)]


@dataclass
class Comparison:
    """Raw results of :func:`compare`: ``results[name][i]`` drove ``scenarios[i]``."""

    cfg: object
    legs: int
    seed: int
    landmark_counts: list[int]
    scenarios: list[Scenarios]
    results: dict[str, list[TrialResult]] = field(default_factory=dict)
    single_decision_ms: dict[str, float] = field(default_factory=dict)

    def metric(self, name: str, metric: str, i: int | None = None) -> np.ndarray:
        """One controller's metric over all trials (or over landmark set ``i``)."""
        rs = self.results[name] if i is None else [self.results[name][i]]
        return np.concatenate([getattr(r, metric) for r in rs])


def _check_actions(policy, sim: LegSimulator, what: str) -> None:
    if policy.params.shape != sim.actions.params.shape or \
            not np.allclose(policy.params, sim.actions.params, rtol=0.0, atol=1e-12):
        raise SlampilotError(f"{what}: its {policy.n_actions} actions differ from the config's "
                             f"{sim.n_actions} (evaluate with the actions it was trained on)")


def make_controllers(policy, chained_policy=None, oracle: OracleController | None = None
                     ) -> list[Controller]:
    """learned, hand, oracle and (for a multi-step policy, or when ``chained_policy`` is given)
    chained: ``pi_1`` of ``chained_policy`` (a separately trained one-step policy) or, without
    one, of ``policy`` itself, used on every leg."""
    from .psdp import PolicyController

    ctrls: list[Controller] = [PolicyController(policy, name="learned"), HandController(),
                               oracle or OracleController()]
    if chained_policy is not None:
        ctrls.append(PolicyController(chained_policy, name="chained", step=0))
    elif policy.horizon > 1:
        ctrls.append(PolicyController(policy, name="chained", step=0))
    return ctrls


class _Timed(Controller):
    """Times a controller: its batched decisions, and (``single``) at every leg one extra
    decision for a copy of the batch's first state alone, whose answer is thrown away."""

    def __init__(self, inner: Controller, single: bool = True):
        self.inner, self.name, self.single = inner, inner.name, single
        self.batch_s = 0.0
        self.single_s: list[float] = []

    def choose(self, sim, state, scenarios, leg, legs_total):
        if self.single and len(state):
            one = state.take([0])
            t0 = time.perf_counter()
            self.inner.choose(sim, one, scenarios, leg, legs_total)
            self.single_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        a = self.inner.choose(sim, state, scenarios, leg, legs_total)
        self.batch_s += time.perf_counter() - t0
        return a


def compare(controllers, cfg, trials: int, legs: int, landmark_counts, seed: int,
            progress: bool = True, sim: LegSimulator | None = None,
            single: bool = True) -> Comparison:
    """Drive every controller on the same trials (common random numbers).

    One :class:`Scenarios` set per landmark count (:func:`evaluation_scenarios`); every
    controller drives every set in one batch, so all of them see the same landmarks, start
    poses, waypoints and noise streams.  Before timing, each controller drives one trial (to
    load compiled code).  A result's ``decision_s`` is the time of its batched decisions; with
    ``single``, ``single_decision_ms`` is the median time of one decision taken alone (at every
    leg and landmark count, for the first state of the batch; extra work, results unchanged).
    """
    from tqdm import tqdm

    controllers = list(controllers)
    names = [c.name for c in controllers]
    if len(set(names)) != len(names):
        raise SlampilotError(f"controller names must be distinct, got {names}")
    sim = sim or LegSimulator(cfg)
    look = max([getattr(getattr(c, "policy", None), "lookahead", 1) for c in controllers] + [1])
    for c in controllers:
        if getattr(c, "policy", None) is not None:
            _check_actions(c.policy, sim, f"policy of controller {c.name!r}")
    counts = [int(n) for n in landmark_counts]
    scen = evaluation_scenarios(cfg, trials, legs, counts, seed, look)
    comp = Comparison(cfg, int(legs), int(seed), counts, scen, {c.name: [] for c in controllers})
    warm = scen[0].subset([0])
    for c in controllers:  # compile / load caches outside the timings
        drive(sim, c, warm, 1)
    timed = [_Timed(c, single) for c in controllers]
    bar = tqdm(total=len(scen) * len(controllers), desc="evaluate", unit="run",
               disable=not progress, leave=False)
    try:
        for n, sc in zip(counts, scen):
            for c in timed:
                bar.set_postfix_str(f"N={n} {c.name}")
                before = c.batch_s
                res = drive(sim, c, sc, legs)
                res.decision_s = c.batch_s - before
                comp.results[c.name].append(res)
                bar.update(1)
    finally:
        bar.close()
    for c in timed:
        if c.single_s:
            comp.single_decision_ms[c.name] = 1e3 * float(np.median(c.single_s))
    return comp


def _metric_block(comp: Comparison, name: str, i: int | None = None) -> dict:
    out = {}
    for m in METRICS:
        mean, ci = mean_interval(comp.metric(name, m, i))
        out[m] = {"mean": mean, "ci95": [ci[0], ci[1]],
                  "median": float(np.median(comp.metric(name, m, i)))}
    rs = comp.results[name] if i is None else [comp.results[name][i]]
    fails = np.concatenate([r.failures for r in rs])
    out["failures"] = int(fails.sum())
    out["failed_trials"] = int(np.count_nonzero(fails))
    return out


def _finite_or_none(obj):
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def summarize(comp: Comparison, reference: str = "learned", baseline: str = "hand",
              oracle: str = "oracle") -> dict:
    """The JSON report of a :class:`Comparison` (see :func:`evaluate`)."""
    names = list(comp.results)
    total = sum(len(s) for s in comp.scenarios)
    rep: dict = {
        "trials": total,
        "legs": comp.legs,
        "seed": comp.seed,
        "landmark_counts": comp.landmark_counts,
        "intervals": {"mean": "Student t, 95% (two-sided)",
                      "fraction_better": "Wilson score, 95%",
                      "oracle_gain_fraction": "paired percentile bootstrap over trials, "
                                              "2000 resamples, seeded"},
        "controllers": {},
    }
    for name in names:
        block = _metric_block(comp, name)
        rs = comp.results[name]
        secs = sum(r.decision_s for r in rs)
        decisions = sum(r.decisions for r in rs)
        block["decision_ms"] = 1e3 * secs / decisions if decisions else float("nan")
        block["decision_ms_single"] = comp.single_decision_ms.get(name, float("nan"))
        rep["controllers"][name] = block
    have = reference in comp.results and baseline in comp.results
    if have:
        rep["fraction_better"] = {m: fraction_better(comp.metric(reference, m),
                                                     comp.metric(baseline, m)) for m in METRICS}
    if reference in comp.results:
        # The same count against every other controller (hand's is fraction_better).
        rep["learned_beats"] = {
            other: {m: fraction_better(comp.metric(reference, m), comp.metric(other, m))
                    for m in METRICS}
            for other in names if other != reference}
    by = {}
    for i, n in enumerate(comp.landmark_counts):
        d = {"trials": len(comp.scenarios[i]),
             "controllers": {name: _metric_block(comp, name, i) for name in names}}
        if have:
            d["fraction_better"] = {m: fraction_better(comp.metric(reference, m, i),
                                                       comp.metric(baseline, m, i))
                                    for m in METRICS}
        if have and oracle in comp.results:
            d["oracle_gain_fraction"] = gain_fraction(
                *(float(comp.metric(c, "pose_uncertainty", i).mean())
                  for c in (baseline, reference, oracle)))
        by[str(n)] = d
    rep["by_landmarks"] = by
    if have and oracle in comp.results:
        h, lrn, o = (comp.metric(c, "pose_uncertainty") for c in (baseline, reference, oracle))
        rep["oracle_gain_fraction"] = gain_fraction(float(h.mean()), float(lrn.mean()),
                                                    float(o.mean()))
        rep["oracle_gain_fraction_ci95"] = list(bootstrap_gain_interval(h, lrn, o, comp.seed))
        # The same with medians: pose uncertainty is heavy-tailed, and a few trials can
        # dominate the means.
        rep["oracle_gain_fraction_median"] = gain_fraction(float(np.median(h)),
                                                           float(np.median(lrn)),
                                                           float(np.median(o)))
        c = rep["controllers"]
        rep["decision_speedup_vs_oracle"] = c[oracle]["decision_ms"] / c[reference]["decision_ms"] \
            if c[reference]["decision_ms"] > 0 else float("nan")
        rep["decision_speedup_vs_oracle_single"] = (
            c[oracle]["decision_ms_single"] / c[reference]["decision_ms_single"]
            if c[reference]["decision_ms_single"] > 0 else float("nan"))
    return _finite_or_none(rep)


def evaluate(policy, cfg, trials: int, legs: int | None, landmark_counts, seed: int,
             progress: bool = True, chained_policy=None, return_comparison: bool = False):
    """Judge a learned policy against the hand controller and the planning oracle.

    Controllers, all on the same trials (common random numbers): ``learned``
    (:class:`~slampilot.psdp.PolicyController`), ``hand``, ``oracle``
    (:class:`OracleController`) and, for a multi-step policy or when ``chained_policy`` is
    given, ``chained`` (``pi_1`` repeated on every leg; a fair comparison needs a separately
    trained one-step policy as ``chained_policy``, otherwise ``pi_1`` of ``policy`` is used).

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
    progress : bool
        A tqdm bar over landmark counts x controllers (stderr).
    chained_policy : Policy, optional
    return_comparison : bool
        Also return the raw :class:`Comparison`.

    Returns
    -------
    dict
        ``trials``; ``controllers.<name>.<metric>.mean`` / ``.ci95`` ([lo, hi], Student t) for
        the :data:`METRICS`, ``.failures`` (failed legs), ``.failed_trials``, ``.decision_ms``
        (time per decision, amortised over the evaluation's batches) and
        ``.decision_ms_single`` (one decision for a batch of one); ``fraction_better.<metric>``
        ``.value`` / ``.ci95`` (Wilson) / ``.wins`` / ``.ties`` / ``.n`` (learned strictly below
        hand; ties count as not better); ``learned_beats.<other>.<metric>``, the same against
        every other controller; ``by_landmarks.<N>`` with ``trials``, ``controllers``,
        ``fraction_better`` and ``oracle_gain_fraction`` per landmark count;
        ``oracle_gain_fraction`` (mean pose uncertainty, ``(hand - learned) / (hand - oracle)``),
        its paired bootstrap ``oracle_gain_fraction_ci95`` and ``oracle_gain_fraction_median``
        (the same with medians); ``decision_speedup_vs_oracle`` (oracle / learned decision time,
        batched) and ``decision_speedup_vs_oracle_single`` (one state at a time).  Every metric
        block also has a ``median``.  Non-finite numbers are None.

    The oracle plans in its own map, so it is not an upper bound: early in a trial it knows few
    landmarks, and a learned policy that has picked up where landmarks tend to be can beat it.
    """
    legs = int(legs) if legs else policy.horizon
    if int(trials) < 1:
        raise SlampilotError(f"trials must be >= 1, got {trials}")
    comp = compare(make_controllers(policy, chained_policy), cfg, int(trials), legs,
                   landmark_counts, seed, progress=progress)
    rep = summarize(comp)
    return (rep, comp) if return_comparison else rep
