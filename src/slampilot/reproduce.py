"""``slampilot reproduce``: rerun every experiment of the paper and write a report.

Trains the one-step and four-step policies (and the two one-step policies of figure 1), evaluates
them against the hand controller and the planning oracle on shared trials, and writes
``DIR/report.md`` with the figures as PNG, a claims table "paper reported / we measured / holds",
and ``DIR/results.json``.  Policies are trained with checkpoints into ``DIR/policies/``; a rerun
with the same scale reuses finished policies and resumes interrupted ones.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .checks import check_count
from .config import Config
from .errors import ArgumentError, ConfigError, SlampilotError
from .fileio import ExclusiveLock, atomic_write_json, atomic_write_text, check_parent
from .evaluation.ceilings import KNOWLEDGE, action_means, best_rule, grid_ceiling, knowledge_ceiling
from .models.geometry import wrap_angle
from .progress import ProgressCallback


@dataclass(frozen=True)
class Scale:
    name: str
    m1_one: int  # start states of the one-step policies
    m1_four: int  # start states of the four-step policy
    trials: int  # evaluation trials (split over the landmark counts)
    fig1_trials: int
    # Figure 3(b)'s knowledge ceilings (evaluation.ceilings.knowledge_ceiling): noise draws per
    # trial that choose the spline, and draws that judge the choice.
    ceiling_select: int = 32
    ceiling_judge: int = 16


SCALES = {
    "quick": Scale("quick", m1_one=400, m1_four=250, trials=180, fig1_trials=100,
                   ceiling_select=8, ceiling_judge=4),
    "paper": Scale("paper", m1_one=1000, m1_four=1000, trials=300, fig1_trials=300,
                   ceiling_select=32, ceiling_judge=16),
}

# Figure 1: the same one-step learner under two motion-noise regimes.
TURN_NOISY = {"rot": 0.4, "trans": 0.01}
TRANS_NOISY = {"rot": 0.02, "trans": 0.5}


def _train(cfg: Config, path: Path, label: str, workers, log: dict,
           callback: ProgressCallback | None):
    """Train (or reuse, or resume) one policy; records wall time in ``log``."""
    from .learning.checkpoint import checkpoint_dir
    from .learning.policy import Policy
    from .learning.training import train

    if path.exists():
        try:
            pol = Policy.load(path)
            if pol.config == cfg:
                log.setdefault("reused", []).append(label)
                logged = _logged_seconds(path)
                if logged is not None:
                    log.setdefault("logged", {})[label] = logged
                return pol
        except SlampilotError:
            pass
    t0 = time.perf_counter()
    pol = train(cfg, path, workers=workers, resume=checkpoint_dir(path).exists(),
                callback=callback)
    log[label] = time.perf_counter() - t0
    return pol


def _logged_seconds(policy_path: Path) -> float | None:
    """The PSDP steps' seconds in a policy's training log (None without a readable one): what
    a reused policy's training took when it was made."""
    from .learning.training import log_path, read_training_log

    log, _ = read_training_log(log_path(policy_path))
    if log is None:
        return None
    try:
        return float(sum(float(v["seconds"]) for v in log["steps"].values()))
    except (ValueError, KeyError, TypeError):  # steps shaped otherwise
        return None


def reproduce(scale: str = "quick", out: str | Path = "reproduce-out", workers=None,
              callback: ProgressCallback | None = None, config: Config | None = None,
              config_name: str | None = None) -> dict:
    """Run every experiment; return the results dict (also written to ``out/results.json``).

    Parameters
    ----------
    scale : {"quick", "paper"}
        See :data:`SCALES`.
    config : Config, optional
        The setting every experiment starts from (default: the built-in defaults, which are
        ``configs/paper.toml``); ``configs/kollar-roy-2006.toml`` is the paper's own protocol.
        The scale sets ``psdp.m1`` and the experiments set the horizon, noise and landmarks
        they are about.
    config_name : str, optional
        How the report names ``config`` (its file).
    out : path
        Folder for the report, figures, results and policies.
    workers : int, optional
        Local worker processes for training (default: all cores).
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` from every training and evaluation.
    """
    if not isinstance(scale, str) or scale not in SCALES:
        raise ArgumentError("scale", f"must be one of {', '.join(SCALES)}, got {scale!r}")
    if config is not None and not isinstance(config, Config):
        raise ArgumentError("config", f"must be a Config (load_config reads a file), got "
                                      f"{type(config).__name__}")
    if config is not None and config.world.landmark_file:
        raise ConfigError("reproduce: the paper's experiments draw worlds of 5 to 30 landmarks; "
                          "world.landmark_file fixes them (use evaluate, drive or explore)")
    sc = SCALES[scale]
    if workers is not None:
        from .learning.executors import check_workers

        check_workers(workers)  # before the output folder is made, not after
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ArgumentError("out", f"{out} exists and is not a folder")
    check_parent(out / "report.md", "out", shown=out)
    (out / "policies").mkdir(parents=True, exist_ok=True)
    # One run per folder: a second one is refused while this one runs.
    with ExclusiveLock(out / LOCK_NAME, f"the output folder {out}"):
        return _reproduce(sc, scale, out, workers, callback, config or Config(),
                          config_name or "the built-in defaults (configs/paper.toml)")


LOCK_NAME = ".slampilot-reproduce.lock"
"""The lock file a reproduction holds in its output folder while it runs."""


def _reproduce(sc: Scale, scale: str, out: Path, workers, callback, base: Config,
               config_name: str) -> dict:
    from .controllers import HandController, PolicyController, drive
    from .evaluation import evaluate
    from .plots import plot_evaluation_metrics, plot_fraction_better, plot_trial_comparison
    from .sim import LegSimulator, Scenarios

    t_start = time.perf_counter()
    timing: dict = {}

    # -- training --------------------------------------------------------------------------------
    cfg1 = base.replace(psdp={"m1": sc.m1_one})
    cfg4 = base.replace(psdp={"m1": sc.m1_four, "horizon": 4})
    cfg_turn = base.replace(psdp={"m1": sc.m1_one}, noise=TURN_NOISY)
    cfg_trans = base.replace(psdp={"m1": sc.m1_one}, noise=TRANS_NOISY)
    # Figure 1 without landmarks: what the noise alone asks of the path.
    cfg_turn0 = cfg_turn.replace(world={"landmarks": 0})
    cfg_trans0 = cfg_trans.replace(world={"landmarks": 0})
    policies = out / "policies"
    pol1 = _train(cfg1, policies / "one_step.policy", "one_step", workers, timing, callback)
    pol4 = _train(cfg4, policies / "four_step.policy", "four_step", workers, timing, callback)
    pol_turn = _train(cfg_turn, policies / "turn_noisy.policy", "turn_noisy", workers, timing,
                      callback)
    pol_trans = _train(cfg_trans, policies / "trans_noisy.policy", "trans_noisy", workers,
                       timing, callback)
    pol_turn0 = _train(cfg_turn0, policies / "turn_noisy_no_landmarks.policy",
                       "turn_noisy_no_landmarks", workers, timing, callback)
    pol_trans0 = _train(cfg_trans0, policies / "trans_noisy_no_landmarks.policy",
                        "trans_noisy_no_landmarks", workers, timing, callback)
    svm_s = _svm_seconds(out / "policies")

    counts = list(base.eval.landmarks)
    seed = 20060515  # evaluation trials: disjoint from every training seed stream

    # -- figure 3: one-step vs hand over landmark counts ------------------------------------------
    ev1, comp1 = evaluate(pol1, cfg1, trials=sc.trials, legs=1, landmark_counts=counts,
                          seed=seed, callback=callback, return_comparison=True)
    # What any policy over the action set could reach on the same trials (the evaluation's own,
    # not drawn again), in hindsight, and which actions the learned policy takes there.
    sets1 = comp1.scenarios
    sim1 = LegSimulator(cfg1)
    ceiling = grid_ceiling(sim1, sets1)
    taken = np.concatenate([drive(sim1, PolicyController(pol1), s).actions[:, 0] for s in sets1])
    top = np.bincount(taken[taken >= 0], minlength=sim1.n_actions)
    ceiling["learned_top_action"] = int(np.argmax(top))
    ceiling["learned_top_action_share"] = float(top.max() / len(taken))
    # ... and what a policy could reach that knows the layout, or only the first look, but
    # not the noise (redraws from their own seeds: the trials' own draws stay untouched).
    ceiling["knowledge"] = {
        kind: knowledge_ceiling(sim1, sets1, seed + 7 + j, sc.ceiling_select, sc.ceiling_judge,
                                knowledge=kind, callback=callback)
        for j, kind in enumerate(KNOWLEDGE)}
    # -- figure 5(a): one-step chained over 6 destinations ---------------------------------------
    ev5a = evaluate(pol1, cfg1, trials=sc.trials, legs=6, landmark_counts=counts, seed=seed + 1,
                    callback=callback)
    # -- figure 5(b): true four-step vs hand and vs the chained one-step policy ------------------
    ev5b = evaluate(pol4, cfg4, trials=sc.trials, legs=4, landmark_counts=counts, seed=seed + 2,
                    callback=callback, chained_policy=pol1)

    # -- figure 1: paths under two noise regimes, with and without landmarks --------------------
    curv = {}
    fig1_paths = {}
    for name, pol, cfg in (("turn_noisy", pol_turn, cfg_turn), ("trans_noisy", pol_trans,
                                                                  cfg_trans),
                           ("turn_noisy_no_landmarks", pol_turn0, cfg_turn0),
                           ("trans_noisy_no_landmarks", pol_trans0, cfg_trans0)):
        sim = LegSimulator(cfg)
        trials = Scenarios.sample(cfg, seed + 3, sc.fig1_trials, legs=1)
        learned = drive(sim, PolicyController(pol), trials, record=True)
        hand = drive(sim, HandController(), trials, record=True)
        curv[name] = {**path_shape(learned, hand),
                      "fraction_better_pose": float(np.mean(learned.pose_uncertainty
                                                            < hand.pose_uncertainty)),
                      "fraction_better_pose_error": float(np.mean(learned.pose_error_sq
                                                                  < hand.pose_error_sq)),
                      **action_means(sim, trials)}
        one = trials.subset([0])
        rec = [drive(sim, PolicyController(pol), one, record=True),
               drive(sim, HandController(), one, record=True)]
        p = f"fig1_{name}.png"
        title = ("turning noisy (noise.rot=0.4, noise.trans=0.01)" if name.startswith("turn")
                 else "translation noisy (noise.rot=0.02, noise.trans=0.5)")
        title += ", no landmarks" if name.endswith("no_landmarks") else ", 15 landmarks"
        plot_trial_comparison(cfg, one, rec, out / p, title=f"Fig. 1, {title}")
        fig1_paths[name] = p

    # -- figure 4: four waypoints, learned four-step vs hand --------------------------------------
    sim4 = LegSimulator(cfg4)
    t4 = Scenarios.sample(cfg4, seed + 4, 1, legs=4, extra_waypoints=3)
    rec4 = [drive(sim4, PolicyController(pol4), t4, record=True),
            drive(sim4, HandController(), t4, record=True)]
    plot_trial_comparison(cfg4, t4, rec4, out / "fig4_four_waypoints.png",
                          title="Fig. 4, four waypoints: learned four-step policy vs hand",
                          zoom=False)
    fig4 = {r.controller: r.summary(0) for r in rec4}

    # -- figures 3 and 5 as pictures ---------------------------------------------------------------
    plot_evaluation_metrics(ev1, out / "fig3a_uncertainty.png",
                     title="Fig. 3(a), one-step policy vs hand (destinations >= 7 m)")
    plot_fraction_better(ev1, out / "fig3b_fraction_better.png",
                         title="Fig. 3(b), one-step policy better than hand")
    plot_fraction_better(ev5a, out / "fig5a_chained_6.png",
                         title="Fig. 5(a), one-step policy chained over 6 destinations")
    plot_fraction_better(ev5b, out / "fig5b_four_step.png",
                         title="Fig. 5(b), true four-step policy vs hand")

    # -- timing -----------------------------------------------------------------------------------
    decision_ms = decision_time_ms(pol4, *_decision_probe(cfg4))

    claims = _claims(ev1, ev5a, ev5b, curv, fig4, timing, svm_s, decision_ms, scale, ceiling)
    results = {
        "slampilot_version": __version__,
        "scale": scale,
        "config": config_name,
        "base_config": base.to_dict(),
        "settings": sc.__dict__,
        "wall_s": time.perf_counter() - t_start,
        "training_s": timing,
        "svm_fit_s": svm_s,
        "decision_ms_four_step": decision_ms,
        "fig1": curv,
        "fig3": ev1.to_dict(),
        "fig3_grid_ceiling": ceiling,
        "fig4": fig4,
        "fig5a": ev5a.to_dict(),
        "fig5b": ev5b.to_dict(),
        "claims": claims,
    }
    atomic_write_json(out / "results.json", results)
    atomic_write_text(out / "report.md", _report(results, fig1_paths))
    return results


def path_shape(learned, hand) -> dict:
    """Figure 1's measures of two controllers' one-leg paths on the same trials: the ratio of
    their mean path lengths and of their mean total turning (sum of |heading change| along the
    true path), learned over hand, and the learned excess length per trial."""
    def turning(res):
        leg = res.legs[0]
        out = np.empty(len(res.steps))
        for b in range(len(out)):
            th = leg.path(b)[:, 2]
            out[b] = np.abs(wrap_angle(np.diff(th))).sum()
        return out

    lt, ht = turning(learned), turning(hand)
    return {"length_ratio": float(learned.path_length_m.mean() / hand.path_length_m.mean()),
            "turning_ratio": float(lt.mean() / ht.mean()),
            "learned_turning_rad": float(lt.mean()), "hand_turning_rad": float(ht.mean()),
            "learned_length_m": float(learned.path_length_m.mean()),
            "hand_length_m": float(hand.path_length_m.mean()),
            "learned_excess_length": float(np.mean(learned.path_length_m
                                                   / hand.path_length_m - 1.0))}


def _knowledge_text(ceiling: dict) -> str:
    kn = ceiling.get("knowledge")
    if not kn:
        return ""
    parts = []
    for kind, words in (("first_look", "only what its first look sees"),
                        ("layout", "every landmark")):
        name, r = best_rule(kn[kind])
        parts.append(f"told {words} (but not the noise) and choosing by "
                     f"{kn[kind]['select_draws']} simulated draws per trial, a policy beats hand "
                     f"on pose in {100 * r['pose']:.1f}% and on map in {100 * r['map']:.1f}% "
                     f"(rule {name}; on the trials' own noise {100 * r['own_pose']:.1f}% and "
                     f"{100 * r['own_map']:.1f}%)")
    return ". Knowledge ceilings: " + "; ".join(parts)


def _knowledge_table(ceiling: dict, fig3: dict) -> list[str]:
    """The report's table of figure 3(b)'s ceilings: what the learned policy reaches against
    what a policy could that knows the first look, or the whole layout, or (in hindsight) the
    noise too."""
    kn = ceiling.get("knowledge")
    if not kn:
        return []
    fb = {m: fig3["fraction_better"][m]["value"] for m in ("pose_uncertainty", "map_uncertainty")}

    def pct(x):
        return "-" if x is None else f"{100 * x:.1f}%"

    def nees(x):
        return "-" if x is None else f"{x:.2f}"

    learned_true = (fig3["fraction_better"].get("pose_error_sq") or {}).get("value")
    learned_nees = ((fig3.get("controllers") or {}).get("learned") or {}).get(
        "pose_nees", {}).get("mean")
    out = ["### What a policy would have to know", "",
           "How often a policy beats hand on the same trials, by what it knows at its decision "
           "(`slampilot.evaluation.ceilings.knowledge_ceiling`). The ceilings choose, per "
           "trial, the "
           "spline that beats hand most often over simulated draws of what the policy does not "
           "know (the rule: weight w on pose, 1 - w on map, or beating on both), and are judged "
           "on further draws of the noise on the trial's true layout. Choosing from finitely "
           "many draws falls a little short of the best choice, so they are estimates from "
           "below; the column from a quarter of the draws shows how far they still move. On "
           "the truth: how often the chosen spline's true squared pose error is below hand's, "
           "and its mean pose NEES (a consistent filter: 3).", "",
           "| the policy knows | rule | better on pose | better on map | better on both | "
           "on the trials' own noise: pose / map | from a quarter of the draws: pose / map | "
           "better on true pose error | pose NEES (hand's) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
           f"| SPEC's features of the waypoint (the learned policy) | - | "
           f"{100 * fb['pose_uncertainty']:.1f}% | {100 * fb['map_uncertainty']:.1f}% | - | - | - "
           f"| {pct(learned_true)} (the trials' own noise) | {nees(learned_nees)} |"]
    for kind, words in (("first_look", "the start, the waypoint and the landmarks of its first "
                                       "look"),
                        ("layout", "the start, the waypoint and every landmark")):
        k = kn[kind]
        for name in list(k["rules"]):
            r, q = k["rules"][name], k["rules_quarter"][name]
            out.append(f"| {words} ({k['select_draws']} draws) | {name} | "
                       f"{100 * r['pose']:.1f}% | {100 * r['map']:.1f}% | "
                       f"{100 * r['both']:.1f}% | {100 * r['own_pose']:.1f}% / "
                       f"{100 * r['own_map']:.1f}% | {100 * q['pose']:.1f}% / "
                       f"{100 * q['map']:.1f}% | {pct(r.get('true_error'))} | "
                       f"{nees(r.get('pose_nees'))} ({nees(k.get('hand_pose_nees'))}) |")
    out.append(f"| everything, the noise too (hindsight) | any spline | "
               f"{100 * ceiling['any_action_better_pose']:.1f}% | "
               f"{100 * ceiling['any_action_better_map']:.1f}% | "
               f"{100 * ceiling['any_action_better_both']:.1f}% | - | - | - | - |")
    return out + [""]


def _svm_seconds(folder: Path) -> float:
    """Longest SVM fit of any step, from the training logs."""
    from .learning.training import read_training_log

    best = 0.0
    for path in folder.glob("*.log.json"):
        log, _ = read_training_log(path)
        if log is None:
            continue
        try:
            best = max([best] + [float(s["svm_seconds"]) for s in log["steps"].values()])
        except (ValueError, KeyError, TypeError):  # steps shaped otherwise
            continue
    return best


def decision_time_ms(policy, pose, waypoints, reps: int = 200) -> float:
    """Milliseconds per decision of ``policy.act(pose, waypoints)``: the mean of ``reps`` timed
    calls after one untimed call, which compiles (or loads) the kernels."""
    check_count("reps", reps)
    policy.act(pose, waypoints)
    t0 = time.perf_counter()
    for _ in range(reps):
        policy.act(pose, waypoints)
    return (time.perf_counter() - t0) / reps * 1e3


def _decision_probe(cfg: Config):
    from .sim import Scenarios

    s = Scenarios.sample(cfg, 7, 1, legs=1, extra_waypoints=cfg.lookahead - 1)
    return s.start[0], s.waypoints[0, : cfg.lookahead]


def _fb(ev, metric):
    return ev.fraction_better[metric].value


def _fb_by(ev, metric):
    return {int(n): v.fraction_better[metric].value for n, v in ev.by_landmarks.items()}


def _mean(ev, name, metric):
    return ev.mean(name, metric)


def _claims(ev1, ev5a, ev5b, curv, fig4, timing, svm_s, decision_ms, scale, ceiling):
    c = []

    def add(figure, paper, measured, holds):
        c.append({"figure": figure, "paper": paper, "measured": measured, "holds": bool(holds)})

    def fig1(suffix):
        tn, tr = curv["turn_noisy" + suffix], curv["trans_noisy" + suffix]
        ok = (tn["length_ratio"] > tr["length_ratio"] and tn["turning_ratio"] > tr["turning_ratio"]
              and tr["length_ratio"] <= 1.15)
        text = (f"learned/hand path length {tn['length_ratio']:.3f} turning noisy vs "
                f"{tr['length_ratio']:.3f} translation noisy; total turning "
                f"{tn['turning_ratio']:.2f} vs {tr['turning_ratio']:.2f}")
        return ok, text

    ok_lm, text_lm = fig1("")
    ok_0, text_0 = fig1("_no_landmarks")
    tr = curv["trans_noisy"]
    why = ("" if ok_lm else
           f". With landmarks the translation-noisy learner curves: no spline matches the hand "
           f"controller there (mean pose uncertainty: hand {tr['hand_mean_pose_uncertainty']:.4f}, "
           f"best spline {tr['best_spline']} {tr['best_spline_mean_pose_uncertainty']:.4f} at "
           f"{tr['best_spline_mean_length_m']:.1f} m vs {tr['hand_mean_length_m']:.1f} m)")
    add("Fig. 1", "high turn noise: curved paths; low turn noise: close to distance-optimal",
        f"15 landmarks: {text_lm}; no landmarks: {text_0} (holds when the turning-noisy ratios "
        f"are the higher and the translation-noisy length ratio is <= 1.15, in either setting)"
        + why, ok_lm or ok_0)
    pu = (_mean(ev1, "learned", "pose_uncertainty"), _mean(ev1, "hand", "pose_uncertainty"))
    mu = (_mean(ev1, "learned", "map_uncertainty"), _mean(ev1, "hand", "map_uncertainty"))
    pe = (_mean(ev1, "learned", "pose_error_sq"), _mean(ev1, "hand", "pose_error_sq"))
    add("Fig. 3(a)", "one-step policy: lower pose and map uncertainty than hand",
        f"pose {pu[0]:.4f} vs {pu[1]:.4f}; map {mu[0]:.3f} vs {mu[1]:.3f} (learned vs hand); "
        f"on the truth, squared pose error {pe[0]:.4f} vs {pe[1]:.4f}",
        pu[0] < pu[1] and mu[0] < mu[1])
    fp, fm = _fb(ev1, "pose_uncertainty"), _fb(ev1, "map_uncertainty")
    cp, cm, cb = (ceiling[k] for k in ("any_action_better_pose", "any_action_better_map",
                                          "any_action_better_both"))
    add("Fig. 3(b)", "pose and map uncertainty better nearly 98% of the time",
        f"pose better in {100 * fp:.1f}%, map in {100 * fm:.1f}% of trials. The bound on the "
        f"same trials: the best of the {ceiling['actions']} splines in hindsight (chosen "
        f"per trial, "
        f"knowing its noise) beats hand on pose in {100 * cp:.1f}%, on map in {100 * cm:.1f}%, "
        f"on both in {100 * cb:.1f}%; the best single spline "
        f"({ceiling['best_constant_action']}) on pose in "
        f"{100 * ceiling['best_constant_better_pose']:.1f}%" + _knowledge_text(ceiling),
        fp >= 0.95 and fm >= 0.95)
    sse = _fb_by(ev1, "map_sse")
    ns = sorted(sse)
    rising = np.corrcoef(ns, [sse[n] for n in ns])[0, 1] > 0 if len(ns) > 1 else False
    add("Fig. 3(b)", "map SSE better up to 80% of the time, rising with N",
        "SSE better: " + ", ".join(f"N={n}: {100 * sse[n]:.0f}%" for n in ns),
        max(sse.values()) >= 0.6 and rising)
    add("Fig. 4", "four waypoints: the learned map compares favourably with hand's",
        f"map uncertainty {fig4['learned']['map_uncertainty']:.3f} vs "
        f"{fig4['hand']['map_uncertainty']:.3f}, SSE {fig4['learned']['map_sse']:.3f} vs "
        f"{fig4['hand']['map_sse']:.3f} (learned vs hand, trial 0)",
        fig4["learned"]["map_uncertainty"] < fig4["hand"]["map_uncertainty"])
    p5, m5, s5 = (_fb(ev5a, "pose_uncertainty"), _fb(ev5a, "map_uncertainty"),
                  _fb(ev5a, "map_sse"))
    add("Fig. 5(a)", "one-step chained over 6 destinations: pose ~80%, map almost always, "
        "SSE some of the time",
        f"pose {100 * p5:.1f}%, map {100 * m5:.1f}%, SSE {100 * s5:.1f}%",
        p5 >= 0.7 and m5 >= 0.9 and s5 > 0.0)
    m5b, s5b = _fb(ev5b, "map_uncertainty"), max(_fb_by(ev5b, "map_sse").values())
    add("Fig. 5(b)", "true four-step vs hand: map uncertainty better nearly always, SSE up to 80%",
        f"map {100 * m5b:.1f}%, best SSE over N {100 * s5b:.1f}%", m5b >= 0.9 and s5b >= 0.6)
    fb = (ev5b.learned_beats or {}).get("chained", {})
    for metric, label in (("pose_uncertainty", "pose"), ("map_uncertainty", "map")):
        lv, cv = _mean(ev5b, "learned", metric), _mean(ev5b, "chained", metric)
        frac = fb[metric].value if metric in fb else None
        add("Fig. 5(b)", f"the four-step policy is clearly better than the chained one-step "
            f"policy ({label} uncertainty)",
            f"mean {lv:.4f} vs {cv:.4f} (four-step vs chained)"
            + (f"; four-step better in {100 * frac:.1f}% of trials" if frac is not None else ""),
            lv < cv)
    g = ev1.oracle.fraction
    sp = ev1.oracle.decision_speedup
    sp6 = ev5a.oracle.decision_speedup
    ms = ev1.controllers["learned"].decision_ms, ev1.controllers["oracle"].decision_ms
    hand_pu, oracle_pu = _mean(ev1, "hand", "pose_uncertainty"), _mean(ev1, "oracle",
                                                                          "pose_uncertainty")

    def gain(v):  # the oracle's gain fraction of a mean pose uncertainty
        return (hand_pu - v) / (hand_pu - oracle_pu) if hand_pu != oracle_pu else float("nan")

    add("beyond the paper", "(not in the paper) learned one-step captures >= 80% of the planning "
        "oracle's gain over hand and decides >= 1000x faster",
        f"gain fraction {g:.2f} (mean pose uncertainty); one-leg trials: {ms[0]:.3f} vs "
        f"{ms[1]:.2f} ms per decision, {sp:.0f}x faster (the oracle is cheap while its map is "
        f"empty); 6-leg trials: {sp6:.0f}x faster. The learned policy takes spline "
        f"{ceiling['learned_top_action']} in {100 * ceiling['learned_top_action_share']:.0f}% "
        f"of these trials; the spline that beats hand most often "
        f"({ceiling['best_constant_action']}) has gain fraction "
        f"{gain(ceiling['best_constant_pose_uncertainty']):.2f}, the best spline on average "
        f"({ceiling['best_mean_action']}) {gain(ceiling['best_mean_pose_uncertainty']):.2f} "
        f"but beats hand in only {100 * ceiling['best_mean_better_pose']:.0f}% of trials",
        g >= 0.8 and sp >= 1000)
    logged = timing.get("logged", {})

    def trained(label):
        """The measured text and seconds of one policy's training (a reused policy's from its
        training log)."""
        if label in timing:
            return f"{timing[label]:.0f} s at {scale} scale", timing[label]
        if label in logged:
            return (f"{logged[label]:.0f} s at {scale} scale (the PSDP steps in the training "
                    f"log of the reused policy)", logged[label])
        return "reused from an earlier run", None

    (one_text, one), (four_text, four) = trained("one_step"), trained("four_step")
    add("timing", "one-step training 30-60 min (m1 = 1000, 2006 hardware)", one_text,
        one is None or one < 1800)
    add("timing", "four-step training about 5 h", four_text, four is None or four < 5 * 3600)
    add("timing", "one SVM < 1 min", f"longest SVM fit {svm_s:.2f} s", svm_s < 60)
    add("timing", "one decision: milliseconds", f"{decision_ms:.3f} ms (four-step policy)",
        decision_ms < 10)
    return c


def _report(res: dict, fig1_paths: dict) -> str:
    lines = [f"# slampilot reproduction of Kollar & Roy (ICRA 2006), `{res['scale']}` scale", "",
             f"Made by `slampilot reproduce --scale {res['scale']}` (slampilot "
             f"{res['slampilot_version']}) in {res['wall_s']:.0f} s of wall time, from "
             f"{res['config']}. Settings: {json.dumps(res['settings'])}.", "",
             "## Claims", "", "| figure | paper reported | we measured | holds |",
             "| --- | --- | --- | --- |"]
    for c in res["claims"]:
        lines.append(f"| {c['figure']} | {c['paper']} | {c['measured']} | "
                     f"{'yes' if c['holds'] else 'NO'} |")
    lines += ["", "Where a claim does not hold, the measured column says by how much; "
              "see the discussion in `docs/reproduction.md`.", "",
              "## Figure 1: learned paths under two noise regimes", "",
              f"![turning noisy]({fig1_paths['turn_noisy']})",
              f"![translation noisy]({fig1_paths['trans_noisy']})",
              f"![turning noisy, no landmarks]({fig1_paths['turn_noisy_no_landmarks']})",
              f"![translation noisy, no landmarks]({fig1_paths['trans_noisy_no_landmarks']})",
              "",
              "## Figure 3(a): one-step policy vs hand", "", "![fig3a](fig3a_uncertainty.png)", "",
              "## Figure 3(b): fraction of trials better than hand, by landmark count", "",
              "![fig3b](fig3b_fraction_better.png)", ""]
    lines += _knowledge_table(res.get("fig3_grid_ceiling", {}), res["fig3"])
    lines += ["## Figure 4: four waypoints", "", "![fig4](fig4_four_waypoints.png)", "",
              "## Figure 5(a): one-step policy chained over 6 destinations", "",
              "![fig5a](fig5a_chained_6.png)", "",
              "## Figure 5(b): true four-step policy", "", "![fig5b](fig5b_four_step.png)", "",
              "## Controllers, judged on belief and on truth", "",
              "Means over the trials of each experiment. The trace metrics are what the filter "
              "believes; the true squared pose error, the map SSE and the NEES (pose: 3 dof, "
              "consistent 3; map: per dof, consistent 1) judge it against the truth.", ""]
    for key, label in (("fig3", "Figure 3: one leg"), ("fig5a", "Figure 5(a): 6 legs"),
                       ("fig5b", "Figure 5(b): 4 legs")):
        lines += [f"### {label}", "",
                  "| controller | pose uncertainty | true pose error^2 | pose NEES | "
                  "map uncertainty | map SSE | map NEES | path m | failures | ms/decision |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for name, c in res[key]["controllers"].items():
            def f(m, fmt):
                v = c[m]["mean"]
                return "-" if v is None else format(v, fmt)
            ms = c.get("decision_ms")
            lines.append(f"| {name} | {f('pose_uncertainty', '.4f')} | "
                         f"{f('pose_error_sq', '.4f')} | {f('pose_nees', '.2f')} | "
                         f"{f('map_uncertainty', '.3f')} | {f('map_sse', '.3f')} | "
                         f"{f('map_nees', '.2f')} | {f('path_length_m', '.2f')} | "
                         f"{c['failures']} | {'-' if ms is None else format(ms, '.3f')} |")
        lines.append("")
        fb = (res[key].get("fraction_better") or {}).get("pose_error_sq")
        pred = (res[key].get("fraction_better_if_consistent") or {}).get("pose_error_sq")
        if fb and pred is not None:
            lines += [f"Learned beats hand on true pose error in {100 * fb['value']:.1f}% of "
                      f"the trials; consistent filters with the final pose covariances would "
                      f"in {100 * pred:.1f}% (one trial's error is one draw around its "
                      f"covariance).", ""]
    lines += ["", "## Training time", ""]
    for k, v in res["training_s"].items():
        if isinstance(v, float):
            lines.append(f"- {k}: {v:.1f} s")
    lines.append(f"- longest SVM fit: {res['svm_fit_s']:.2f} s")
    lines.append(f"- one decision of the four-step policy: {res['decision_ms_four_step']:.3f} ms")
    return "\n".join(lines) + "\n"
