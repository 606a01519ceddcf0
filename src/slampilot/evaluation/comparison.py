"""Controllers driven on common trials: the raw material of every evaluation."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..checks import check_count, is_integer
from ..config import Config
from ..controllers.base import Controller
from ..controllers.hand import HandController
from ..controllers.oracle import OracleController
from ..controllers.policy import PolicyController, decision_lookahead
from ..controllers.trials import TrialResult, drive
from ..errors import ArgumentError, SlampilotError
from ..learning import check_actions
from ..progress import ProgressCallback, report
from ..sim import memory
from ..sim.counter_noise import trial_keys
from ..sim.params import max_steps, stream_steps
from ..sim.scenarios import Scenarios, check_seed, trial_seed
from ..sim.simulator import LegSimulator

def check_evaluation_sizes(trials, legs, landmark_counts) -> list[int]:
    """Refuse an evaluation's sizes that are not whole numbers in range (a float was truncated:
    2.5 trials ran 2, a landmark count of 2.7 ran 2); returns the landmark counts as ints.

    Raises
    ------
    ArgumentError
        Naming ``trials``, ``legs`` or ``landmark_counts``.
    """
    check_count("trials", trials)
    check_count("legs", legs)
    try:
        counts = list(landmark_counts)
    except TypeError:
        raise ArgumentError("landmark_counts", f"must be a list of whole numbers, got "
                                               f"{landmark_counts!r}") from None
    if not counts or not all(is_integer(c) and c >= 0 for c in counts):
        raise ArgumentError("landmark_counts", f"must be a non-empty list of whole numbers "
                                               f">= 0, got {counts!r}")
    return [int(c) for c in counts]


def split_trials(trials: int, landmark_counts) -> list[int]:
    """Trials per landmark count: an even split, the remainder to the first counts."""
    counts = list(landmark_counts)
    k = len(counts)
    if k == 0:
        raise SlampilotError("landmark counts: need at least one")
    if not is_integer(trials):
        raise SlampilotError(f"trials must be an integer, got {trials!r}")
    if trials < k:
        raise SlampilotError(f"trials ({trials}) must be at least the number of landmark "
                             f"counts ({k})")
    return [trials // k + (i < trials % k) for i in range(k)]


def evaluation_scenarios(cfg, trials: int, legs: int, landmark_counts, seed: int,
                         lookahead: int = 1) -> list[Scenarios]:
    """One :class:`Scenarios` set per landmark count, the trials split evenly over them.

    Trial ``i`` of landmark count ``N`` depends on ``(seed, N, i)`` and on no other trial, so
    more trials add trials without changing the first ones.  With noise tables
    (``noise.streams = "tables"``, the default) it also depends on ``legs`` and ``lookahead``:
    its generator draws the waypoints (``legs + lookahead - 1`` of them) before the noise
    tables and the true start, so comparing a policy with a longer lookahead beside the others,
    or driving more legs, gives every controller other trials.  Counter noise draws each part
    from the trial's key at its own place, and leg 0 is then the same whatever ``legs`` and
    ``lookahead`` are.
    """
    counts = check_evaluation_sizes(trials, legs, landmark_counts)
    if len(set(counts)) != len(counts):
        raise SlampilotError(f"landmark counts must be distinct, got {counts}")
    check_seed(seed)
    check_count("lookahead", lookahead)
    per = split_trials(int(trials), counts)
    # Every set is made before any is driven: refuse the whole before allocating a part.
    M = max_steps(cfg)
    rows = stream_steps(cfg)
    memory.check(sum(memory.noise_bytes(s + 1, legs, rows, n) for n, s in zip(counts, per))
                 + max(memory.filter_bytes(s, n) for n, s in zip(counts, per)),
                 f"the noise streams of {int(trials)} trial(s) x {legs} leg(s) x {M} steps over "
                 f"landmark counts {counts}",
                 f"fewer trials, legs or landmark counts, or {memory.STEP_KEYS}")
    extra = max(int(lookahead) - 1, 0)
    if cfg.noise.streams == "counter":
        return [Scenarios.from_keys(cfg, trial_keys(int(seed), n, np.arange(s)), legs, extra, n)
                for n, s in zip(counts, per)]
    return [Scenarios.from_generators(
                cfg, [np.random.default_rng(trial_seed(seed, n, i)) for i in range(s)], legs,
                extra_waypoints=extra, n_landmarks=n)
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


def make_controllers(policy, chained_policy=None, oracle: OracleController | None = None
                     ) -> list[Controller]:
    """learned, hand, oracle and (for a multi-step policy, or when ``chained_policy`` is given)
    chained: ``pi_1`` of ``chained_policy`` (a separately trained one-step policy) or, without
    one, of ``policy`` itself, used on every leg."""
    ctrls: list[Controller] = [PolicyController(policy, name="learned"), HandController(),
                               oracle or OracleController()]
    if chained_policy is not None:
        ctrls.append(PolicyController(chained_policy, name="chained", step=0))
    elif policy.horizon > 1:
        ctrls.append(PolicyController(policy, name="chained", step=0))
    return ctrls


class Timed(Controller):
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
            callback: ProgressCallback | None = None, sim: LegSimulator | None = None,
            single: bool = True) -> Comparison:
    """Drive every controller on the same trials (common random numbers).

    One :class:`Scenarios` set per landmark count (:func:`evaluation_scenarios`); every
    controller drives every set in one batch, so all of them see the same landmarks, start
    poses, waypoints and noise streams.  Before timing, each controller drives one trial (to
    load compiled code).  A result's ``decision_s`` is the time of its batched decisions; with
    ``single``, ``single_decision_ms`` is the median time of one decision taken alone (at every
    leg and landmark count, for the first state of the batch; extra work, results unchanged).
    """
    try:
        controllers = list(controllers)
    except TypeError:
        raise ArgumentError("controllers", f"must be a list of controllers, got "
                                           f"{controllers!r}") from None
    if not controllers or not all(isinstance(c, Controller) for c in controllers):
        raise ArgumentError("controllers", "must be a non-empty list of controllers")
    if not isinstance(cfg, Config):
        raise ArgumentError("cfg", f"must be a Config, got {type(cfg).__name__}")
    names = [c.name for c in controllers]
    if len(set(names)) != len(names):
        raise SlampilotError(f"controller names must be distinct, got {names}")
    check_evaluation_sizes(trials, legs, landmark_counts)
    sim = sim or LegSimulator(cfg)
    look = max([decision_lookahead(c) for c in controllers] + [1])
    for c in controllers:
        if getattr(c, "policy", None) is not None:
            check_actions(c.policy, cfg, f"policy of controller {c.name!r}")
    counts = [int(n) for n in landmark_counts]
    scen = evaluation_scenarios(cfg, trials, legs, counts, seed, look)
    comp = Comparison(cfg, int(legs), int(seed), counts, scen, {c.name: [] for c in controllers})
    warm = scen[0].subset([0])
    for c in controllers:  # compile / load caches outside the timings
        drive(sim, c, warm, 1)
    timed = [Timed(c, single) for c in controllers]
    total = len(scen) * len(controllers)
    done = 0
    for n, sc in zip(counts, scen):
        for c in timed:
            report(callback, "evaluate", done, total, unit="run", note=f"N={n} {c.name}")
            before = c.batch_s
            res = drive(sim, c, sc, legs)
            res.decision_s = c.batch_s - before
            comp.results[c.name].append(res)
            done += 1
    report(callback, "evaluate", done, total, unit="run", finished=True)
    for c in timed:
        if c.single_s:
            comp.single_decision_ms[c.name] = 1e3 * float(np.median(c.single_s))
    return comp
