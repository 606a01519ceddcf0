"""Ceilings of figure 3(b): what any policy over the action set could reach on the same trials.

Every action and the hand controller drive each one-leg trial (``every_action``). From that:

* :func:`grid_ceiling` knows everything, the noise too, in hindsight: the bound no policy can
  pass;
* :func:`knowledge_ceiling` knows part of each trial but never its noise (the whole landmark
  layout, or only what the first look sees), and chooses from simulated draws of the rest;
* :func:`action_means` the mean outcome of each action (figure 1's best spline).

``slampilot reproduce`` puts them in its report; ``benchmarks/fig3b_knowledge_ceiling.py``
reruns the knowledge ceiling with more draws.
"""

from __future__ import annotations

import numpy as np

from ..checks import check_count
from ..config import Config
from ..errors import ArgumentError, SlampilotError
from ..models.sensor import RangeBearingSensor
from ..progress import ProgressCallback, report

__all__ = ["KNOWLEDGE", "KNOWLEDGE_WEIGHTS", "action_means", "best_rule", "check_one_leg_trials",
           "check_scenario_sets", "every_action", "first_look_sees", "grid_ceiling",
           "knowledge_ceiling", "unseen_moved"]


def check_one_leg_trials(trials, what: str = "trials") -> None:
    """Refuse what is not a non-empty set of one-leg trials: the ceilings drive and judge
    leg 0 alone, so the later legs of longer trials would be ignored without a word.

    Raises
    ------
    ArgumentError
        Naming ``what``.
    """
    from ..sim import Scenarios

    if not isinstance(trials, Scenarios):
        raise ArgumentError(what, f"expected Scenarios, got {type(trials).__name__}")
    if len(trials) == 0 or trials.legs != 1:
        raise ArgumentError(what, f"expected one-leg trials, got {len(trials)} trial(s) of "
                                  f"{trials.legs} leg(s)")


def check_scenario_sets(scenario_sets) -> list:
    """``scenario_sets`` as a non-empty list of one-leg trial sets
    (:func:`check_one_leg_trials`)."""
    try:
        sets = list(scenario_sets)
    except TypeError:
        raise ArgumentError("scenario_sets", "expected a list of Scenarios") from None
    if not sets:
        raise ArgumentError("scenario_sets", "expected at least one set of trials")
    for trials in sets:
        check_one_leg_trials(trials, "scenario_sets")
    return sets


def every_action(sim, trials, chunk: int | None = None):
    """Drive the hand controller and every spline action on each one-leg trial, on the same
    noise; yield ``(sub, state, outcome)`` per block of ``chunk`` trials (default: all at
    once), the ``A + 1`` pairs of a trial side by side, hand first.

    Raises
    ------
    ArgumentError
        ``trials`` not a non-empty set of one-leg trials, or ``chunk`` not a whole number
        >= 1 (a chunk of -1 yielded nothing), before any leg is driven.
    """
    from ..sim import BatchState

    check_one_leg_trials(trials)
    if chunk is not None:
        chunk = check_count("chunk", chunk)
    S, A = len(trials), sim.n_actions
    chunk = chunk or S
    for lo in range(0, S, chunk):
        sub = trials if chunk >= S else trials.subset(np.arange(lo, min(S, lo + chunk)))
        n = len(sub)
        state = BatchState.fresh(sim.cfg, sub, np.repeat(np.arange(n), A + 1))
        outcome = sim.run(state, sub, 0, np.tile(np.r_[-1, np.arange(A)], n))
        yield sub, state, outcome


def action_means(sim, trials) -> dict:
    """Mean final pose uncertainty of the hand controller and of every spline action over the
    same one-leg trials: what the learner could at best reach, per regime (figure 1)."""
    ((_, _, out),) = every_action(sim, trials)
    A = sim.n_actions
    u = out.uncertainty_after.reshape(-1, A + 1).mean(axis=0)
    d = out.distance.reshape(-1, A + 1).mean(axis=0)
    best = int(np.argmin(u[1:]))
    return {"hand_mean_pose_uncertainty": float(u[0]),
            "best_spline": best, "best_spline_mean_pose_uncertainty": float(u[1 + best]),
            "best_spline_mean_length_m": float(d[1 + best]), "hand_mean_length_m": float(d[0])}


def grid_ceiling(sim, scenario_sets) -> dict:
    """How often *some* spline of the action set beats the hand controller, trial by trial.

    Every action and the hand controller drive every one-leg trial on the same noise; a trial
    counts for the ceiling when at least one action ends with a lower pose (map, both)
    uncertainty than hand's.  No policy over the action set can beat hand in more trials than
    this, whatever it knows: the bound behind figure 3(b)'s fractions.  Also the best single
    action's fractions (a constant policy).

    Parameters
    ----------
    sim : LegSimulator
    scenario_sets : list of Scenarios
        One-leg trials (those of figure 3: one set per landmark count).
    """
    scenario_sets = check_scenario_sets(scenario_sets)
    A = sim.n_actions
    pose, mapu = [], []
    for trials in scenario_sets:
        # a few trials at a time: a block holds 8 (A + 1) filters with their maps
        for sub, st, _ in every_action(sim, trials, chunk=8):
            m = st.metrics(sub, sim.cfg.world.size)
            pose.append(m["pose_uncertainty"].reshape(len(sub), A + 1))
            mapu.append(m["map_uncertainty"].reshape(len(sub), A + 1))
    pose, mapu = np.concatenate(pose), np.concatenate(mapu)
    better_p = pose[:, 1:] < pose[:, :1]
    better_m = mapu[:, 1:] < mapu[:, :1]
    both = better_p & better_m
    best = int(np.argmax(better_p.mean(axis=0)))  # the spline that beats hand most often
    mean_best = int(np.argmin(pose[:, 1:].mean(axis=0)))  # ... and the best one on average
    return {"trials": int(len(pose)), "actions": A,
            "any_action_better_pose": float(better_p.any(1).mean()),
            "any_action_better_map": float(better_m.any(1).mean()),
            "any_action_better_both": float(both.any(1).mean()),
            "best_constant_action": best,
            "best_constant_better_pose": float(better_p[:, best].mean()),
            "best_constant_better_map": float(better_m[:, best].mean()),
            "best_constant_pose_uncertainty": float(pose[:, 1 + best].mean()),
            "best_mean_action": mean_best,
            "best_mean_pose_uncertainty": float(pose[:, 1 + mean_best].mean()),
            "best_mean_better_pose": float(better_p[:, mean_best].mean()),
            "hindsight_pose_uncertainty": float(pose[:, 1:].min(axis=1).mean())}


KNOWLEDGE_WEIGHTS = (0.0, 0.25, 0.5, 0.75, 1.0)


KNOWLEDGE = ("layout", "first_look")


def knowledge_ceiling(sim, scenario_sets, seed: int, select_draws: int, judge_draws: int,
                      knowledge: str = "layout", block: int = 2,
                      callback: ProgressCallback | None = None) -> dict:
    """How often a policy that knows a given part of a trial could beat hand, at best.

    A learned policy sees SPEC's features of the waypoint, and the filter knows at most the
    landmarks of its first look.  With ``knowledge="layout"`` this policy is told everything
    but the noise: every landmark's position, the start and the waypoint.  With
    ``"first_look"`` it is told the start, the waypoint and the true positions of the
    landmarks that the first look sees from the trial's true start (within range and field of
    view), and nothing of the others, which it must average over: in each of its draws they
    are placed anew, uniform over the world outside what the first look sees.  That is what
    the robot could know at its decision, and a little more (exact positions).

    For each one-leg trial, ``select_draws`` fresh draws of the noise (motion, measurements and
    the true start, from the generator ``trial_seed(seed, N, i)``, with the unseen landmarks
    for ``"first_look"``) are driven by hand and by every spline; the spline chosen is
    the one with the highest ``w p_pose + (1 - w) p_map``, where ``p`` is the share of draws
    on which it beats hand, for each ``w`` of :data:`KNOWLEDGE_WEIGHTS`, and, as a rule of its
    own, the one that beats hand on both most often.  Each choice is then judged on
    ``judge_draws`` further draws of the noise on the trial's true layout, independent of the
    ones that chose it, and on the trial's own noise.  A choice from finitely many draws is a
    little worse than the best choice given what the policy knows, so this estimates the
    ceiling from below; ``select_draws`` and a quarter of
    them are both reported so that the convergence can be read.

    Parameters
    ----------
    sim : LegSimulator
    scenario_sets : list of Scenarios
        One-leg trials (figure 3's: one set per landmark count).
    seed : int
        Seed of the redraws (independent of the trials' own).
    select_draws, judge_draws : int
        Redraws that choose the spline (>= 4), and redraws that judge the choice (>= 1).
    knowledge : {"layout", "first_look"}
    block : int
        Trials driven at a time (each holds ``(select_draws + judge_draws) (A + 1)`` filters).
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` per block of trials.

    Returns
    -------
    dict
        ``rules``: per rule (``"w=0.50"``, ..., ``"both"``) the mean over trials of the share
        of judging draws on which the chosen spline beats hand on pose, on map and on both, and
        the same on the trials' own noise, and on the truth: how often the chosen spline's
        true squared pose error is below hand's (``true_error``, ``own_true_error``) and its
        mean pose NEES on the judging draws (``pose_nees``; hand's: ``hand_pose_nees``);
        ``rules_quarter``: the same, chosen from the first ``select_draws // 4`` draws.
    """
    from ..sim.scenarios import check_seed, sample_true_start, trial_seed

    scenario_sets = check_scenario_sets(scenario_sets)
    check_seed(seed)
    check_count("select_draws", select_draws, 4)
    judge_draws = check_count("judge_draws", judge_draws)
    block = check_count("block", block)
    if not isinstance(knowledge, str) or knowledge not in KNOWLEDGE:
        raise ArgumentError("knowledge", f"must be one of {KNOWLEDGE}, got {knowledge!r}")
    cfg = sim.cfg
    A, K, J = sim.n_actions, int(select_draws), int(judge_draws)
    D = K + J
    own_p, own_m, red_p, red_m, counts = [], [], [], [], []
    own_t, red_t, red_nees = [], [], []  # the truth: true pose error beats hand; pose NEES
    task = f"figure 3(b) ceiling, knowing the {knowledge.replace('_', ' ')}"
    total, done = sum(len(t) for t in scenario_sets), 0
    report(callback, task, 0, total, unit="trial")
    for trials in scenario_sets:
        N = trials.landmarks.shape[1]
        for lo in range(0, len(trials), block):
            idx = np.arange(lo, min(len(trials), lo + block))
            rep = trials.subset(np.concatenate([idx, np.repeat(idx, D)]))
            for j, i in enumerate(idx):  # copies of trial i: rows n + j D .. n + (j + 1) D
                rng = np.random.default_rng(trial_seed(seed, N, int(i)))
                seen = first_look_sees(cfg, trials.start_true[i], trials.landmarks[i])
                for d in range(D):
                    r = len(idx) + j * D + d
                    rep.redraw_noise(r, rng)
                    rep.start_true[r] = sample_true_start(rng, rep.start[r],
                                                          cfg.mdp.initial_pose_std)
                    if knowledge == "first_look" and d < K:
                        rep.landmarks[r] = unseen_moved(cfg, rng, trials.start_true[i],
                                                        trials.landmarks[i], seen)
            p, m, e, nees = [], [], [], []
            for sub, st, _ in every_action(sim, rep, chunk=8):
                met = st.metrics(sub, sim.cfg.world.size)
                for out, key in ((p, "pose_uncertainty"), (m, "map_uncertainty"),
                                 (e, "pose_error_sq"), (nees, "pose_nees")):
                    out.append(met[key].reshape(len(sub), A + 1))
            p, m, e, nees = (np.concatenate(x) for x in (p, m, e, nees))
            n = len(idx)
            bp, bm = p[:, 1:] < p[:, :1], m[:, 1:] < m[:, :1]  # (rows, A): beats hand
            bt = e[:, 1:] < e[:, :1]
            own_p.append(bp[:n]), own_m.append(bm[:n]), own_t.append(bt[:n])
            red_p.append(bp[n:].reshape(n, D, A)), red_m.append(bm[n:].reshape(n, D, A))
            red_t.append(bt[n:].reshape(n, D, A)), red_nees.append(nees[n:].reshape(n, D, A + 1))
            done += n
            report(callback, task, done, total, unit="trial", finished=done == total)
        counts.append(int(len(trials)))
    own_p, own_m = np.concatenate(own_p), np.concatenate(own_m)
    red_p, red_m = np.concatenate(red_p), np.concatenate(red_m)
    own_t, red_t, red_nees = np.concatenate(own_t), np.concatenate(red_t), np.concatenate(red_nees)

    def rules(k):
        sp, sm = red_p[:, :k].mean(1), red_m[:, :k].mean(1)
        sb = (red_p[:, :k] & red_m[:, :k]).mean(1)
        jp, jm = red_p[:, K:], red_m[:, K:]
        rows = np.arange(len(sp))
        out = {}
        scores = {f"w={w:.2f}": w * sp + (1 - w) * sm for w in KNOWLEDGE_WEIGHTS}
        scores["both"] = sb
        for name, score in scores.items():
            a = np.argmax(score, axis=1)  # lowest action index among ties: deterministic
            cp, cm = jp[rows, :, a], jm[rows, :, a]  # (trials, J)
            out[name] = {"pose": float(cp.mean()), "map": float(cm.mean()),
                         "both": float((cp & cm).mean()),
                         "own_pose": float(own_p[rows, a].mean()),
                         "own_map": float(own_m[rows, a].mean()),
                         "own_both": float((own_p[rows, a] & own_m[rows, a]).mean()),
                         # on the truth: the chosen spline's true pose error below hand's, and
                         # its mean pose NEES (consistent: 3), on the judging draws
                         "true_error": float(red_t[rows, K:, a].mean()),
                         "own_true_error": float(own_t[rows, a].mean()),
                         "pose_nees": float(np.nanmean(red_nees[rows, K:, 1 + a]))}
        return out

    return {"knowledge": knowledge, "trials": int(len(own_p)), "select_draws": K,
            "judge_draws": J, "seed": int(seed), "landmark_trials": counts,
            "hand_pose_nees": float(np.nanmean(red_nees[:, K:, 0])),
            "rules": rules(K), "rules_quarter": rules(K // 4)}


def first_look_sees(cfg: Config, pose, landmarks) -> np.ndarray:
    """(N,) bool: the landmarks (N, 2) within the sensor's range and field of view of ``pose``
    (:meth:`~slampilot.models.sensor.RangeBearingSensor.visible`; obstacles aside: the worlds
    of figure 3 have none)."""
    return RangeBearingSensor.from_config(cfg.sensor).visible(
        np.asarray(pose, dtype=np.float64), np.asarray(landmarks, dtype=np.float64))


def unseen_moved(cfg: Config, rng: np.random.Generator, pose, landmarks, seen) -> np.ndarray:
    """``landmarks`` (N, 2) with every one not ``seen`` placed anew, uniform over the world
    outside what the first look from ``pose`` sees (rejection sampling)."""
    out = np.array(landmarks, dtype=np.float64)
    for j in np.flatnonzero(~seen):
        for _ in range(10_000):
            p = rng.uniform(0.0, cfg.world.size, size=2)
            if not first_look_sees(cfg, pose, p[None])[0]:
                out[j] = p
                break
        else:
            raise SlampilotError("knowledge ceiling: the first look sees the whole world; "
                                 "nowhere to place an unseen landmark")
    return out


def best_rule(kc: dict) -> tuple[str, dict]:
    """The rule of a :func:`knowledge_ceiling` result with the highest lower of its pose and
    map fractions (on the judging draws): the one closest to beating hand on both."""
    name = max(kc["rules"], key=lambda r: min(kc["rules"][r]["pose"], kc["rules"][r]["map"]))
    return name, kc["rules"][name]
