"""The figures of trials, evaluations, replays and noise fits that the command line writes
(matplotlib), drawn with the helpers of :mod:`slampilot.drawing`.

Every figure is written atomically (:func:`slampilot.drawing.save_figure`), so a reader never
sees a half-written image; none of them uses pyplot.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from .drawing import (MAX_ANIMATION_FRAMES, animation_ticks, check_animation_args,
                      comparison_ticks, covariance_ellipse, draw_discs, new_figure,
                      save_animation, save_figure, side_by_side, subplots)
from .errors import InputError, SlampilotError


# -- replays of real data --------------------------------------------------------------------------

def plot_replay(result, path: str | Path, nsigma: float = 2.0) -> None:
    """Map figure of a real-data replay (:class:`slampilot.realdata.replay.ReplayResult`).

    Shows, in the ground-truth frame after the rigid alignment: the estimated path, the estimated
    landmarks with their ``nsigma`` ellipses, the ground-truth landmarks, a line from each
    estimate to its ground truth, subject labels, and the flagged outliers circled.
    """
    fig, ax = new_figure()
    p = result.path_aligned
    ax.plot(p[:, 0], p[:, 1], "-", color="0.6", lw=0.6, label="estimated path")
    ax.plot(p[0, 0], p[0, 1], "k^", ms=7, label="start")
    true = result.landmarks_true
    est = result.landmarks_aligned
    ok = np.isfinite(true).all(axis=1)
    ax.plot(true[ok, 0], true[ok, 1], "s", mfc="none", mec="tab:green", ms=8,
            label="ground truth")
    seen = result.seen
    ax.plot(est[seen, 0], est[seen, 1], "o", color="tab:blue", ms=4, label="estimate")
    outliers = set(result.outliers)
    first_out = True
    for j, subj in enumerate(result.subjects):
        if seen[j]:
            covariance_ellipse(ax, est[j], result.landmark_covs_aligned[j], nsigma,
                               color="tab:blue", lw=0.8)
            if ok[j]:
                ax.plot([est[j, 0], true[j, 0]], [est[j, 1], true[j, 1]], "-",
                        color="tab:red" if subj in outliers else "tab:blue", lw=0.6)
        anchor = est[j] if seen[j] else true[j]
        if np.isfinite(anchor).all():
            ax.annotate(str(int(subj)), anchor, xytext=(4, 4), textcoords="offset points",
                        fontsize=8)
        if subj in outliers and seen[j]:
            ax.plot(est[j, 0], est[j, 1], "o", mfc="none", mec="tab:red", ms=14, mew=1.5,
                    label="outlier" if first_out else None)
            first_out = False
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Robot {result.robot}: median error {result.median_error_m:.3f} m, "
                 f"RMSE {result.rmse_m:.3f} m ({nsigma:g}-sigma ellipses)")
    ax.legend(loc="best", fontsize=8)
    save_figure(fig, path)


# -- simulated trials ------------------------------------------------------------------------------

def draw_trial(ax, cfg, scenarios, result, i: int = 0, color: str = "tab:blue", label=None,
               pose_ellipse_every: int = 10, nsigma: float = 2.0, show_world: bool = True):
    """Draw trial ``i`` of a recorded :class:`~slampilot.controllers.trials.TrialResult` on ``ax``:
    true landmarks, estimated landmarks with ellipses, waypoints, the true and the estimated
    path, and pose ellipses along the way."""
    lm = scenarios.landmarks[i]
    legs = len(result.legs)
    if show_world:
        W = cfg.world.size
        ax.plot([0, W, W, 0, 0], [0, 0, W, W, 0], color="0.8", lw=0.8)
        ax.scatter(lm[:, 0], lm[:, 1], marker="*", s=70, color="k", label="landmarks (true)",
                   zorder=3)
        wps = scenarios.waypoints[i, :legs]
        s = scenarios.start[i]
        ax.plot(*s[:2], marker="o", color="k", ms=7, ls="none", label="start")
        ax.scatter(wps[:, 0], wps[:, 1], marker="X", s=80, color="tab:red", zorder=4,
                   label="waypoints")
        for k, w in enumerate(wps):
            ax.annotate(str(k + 1), w, textcoords="offset points", xytext=(6, 6), color="tab:red")
    true_path = np.concatenate([leg.path(i, "true")[:, :2] for leg in result.legs])
    est = [leg.path(i, "est") for leg in result.legs]
    est_path = np.concatenate([e[:, :2] for e in est])
    name = label or result.controller
    ax.plot(true_path[:, 0], true_path[:, 1], color=color, lw=1.8, label=f"{name}: true path")
    ax.plot(est_path[:, 0], est_path[:, 1], color=color, lw=1.0, ls="--",
            label=f"{name}: estimated path")
    for leg in result.legs:
        n = int(leg.steps[i])
        for k in range(0, n + 1, max(pose_ellipse_every, 1)):
            covariance_ellipse(ax, leg.est_path[i, k, :2], leg.pose_covs[i, k, :2, :2], nsigma,
                               color=color, lw=0.6, alpha=0.7)
    st = result.state
    est_lm = st.landmark_estimates()[i]
    seen = st.slot_of[i] >= 0
    for j in np.nonzero(seen)[0]:
        s_ = st.slot_of[i, j]
        idx = [3 + 2 * s_, 4 + 2 * s_]
        covariance_ellipse(ax, est_lm[j], st.P[i][np.ix_(idx, idx)], nsigma, color=color, lw=1.0)
    ax.scatter(est_lm[seen, 0], est_lm[seen, 1], marker="+", s=60, color=color,
               label=f"{name}: landmarks (est., {nsigma:g}-sigma)")


def plot_trial(cfg, scenarios, result, path, i: int = 0, title: str | None = None) -> None:
    """One trial's trajectory plot (see :func:`draw_trial`), written to ``path``."""
    fig, ax = new_figure((8.0, 8.0))
    draw_trial(ax, cfg, scenarios, result, i)
    m = result.summary(i)
    ax.set_title(title or f"{result.controller}: pose unc. {m['pose_uncertainty']:.4f}, "
                 f"map unc. {m['map_uncertainty']:.3f}, map SSE {m['map_sse']:.3f}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    save_figure(fig, path)


def trial_measured(cfg, scenarios, poses, i: int = 0) -> np.ndarray:
    """Which landmarks trial ``i``'s sensor measures from each of the true ``poses`` (S, 3):
    inside range and field of view, and (with ``obstacles.occlusion``) in line of sight past
    the trial's obstacles: the kernel's tests recomputed here, up to ties at the edges of
    range and field of view (the line of sight is the kernel's own test); (S, N) bool."""
    from .models.obstacles import segments_blocked
    from .models.sensor import RangeBearingSensor

    sensor = RangeBearingSensor.from_config(cfg.sensor)
    lm = scenarios.landmarks[i]
    seen = np.array([sensor.visible(p, lm) for p in poses]).reshape(len(poses), len(lm))
    discs = scenarios.obstacles[i]
    if cfg.obstacles.occlusion and len(discs):
        for s, p in enumerate(poses):
            js = np.nonzero(seen[s])[0]
            seen[s, js] &= ~segments_blocked(discs, np.broadcast_to(p[:2], (len(js), 2)), lm[js])
    return seen


def _require_recorded(results) -> None:
    if any(leg.true_path is None for res in results for leg in res.legs):
        raise SlampilotError("animating a trial needs it driven with record=True")


class _TrialFrames:
    """What the frames of one recorded trial draw, computed once before drawing: per leg the
    true and estimated poses, the pose covariances and their traces, the landmarks measured at
    each step and those seen so far (the earlier legs' included), and the map it ends with."""

    def __init__(self, cfg, scenarios, result, i: int):
        self.name = result.controller
        self.true = [leg.path(i, "true") for leg in result.legs]
        self.est = [leg.path(i, "est") for leg in result.legs]
        self.covs = [leg.pose_covs[i, :len(p)] for leg, p in zip(result.legs, self.est)]
        self.trace = [np.trace(c, axis1=1, axis2=2) for c in self.covs]
        self.measured = [trial_measured(cfg, scenarios, p, i) for p in self.true]
        # seen_upto[k][s]: the landmarks measured up to step s of leg k, earlier legs' included.
        self.seen_upto, before = [], np.zeros(scenarios.landmarks.shape[1], dtype=bool)
        for m in self.measured:
            self.seen_upto.append(np.logical_or.accumulate(m, axis=0) | before)
            before = self.seen_upto[-1][-1]
        st = result.state  # the map the trial ends with: each seen landmark's mean, covariance
        est_lm, self.final_map = st.landmark_estimates()[i], []
        for j in np.nonzero(st.slot_of[i] >= 0)[0]:
            idx = [3 + 2 * st.slot_of[i, j], 4 + 2 * st.slot_of[i, j]]
            self.final_map.append((est_lm[j], st.P[i][np.ix_(idx, idx)]))

    @property
    def lengths(self) -> list:
        """Recorded rows of each leg (its steps + 1)."""
        return [len(p) for p in self.true]


def _animation_legend() -> list:
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="k", lw=1.0, label="true path"),
            Line2D([], [], color="tab:blue", ls="--", lw=0.8,
                   label="estimate (2-sigma; the map at the end)"),
            Line2D([], [], color="tab:orange", marker="*", lw=0.6, label="measured now"),
            Line2D([], [], color="k", marker="*", ls="none", label="landmark, seen"),
            Line2D([], [], color="0.6", marker="*", ls="none", label="landmark, not yet"),
            Line2D([], [], color="tab:red", marker="X", ls="none", label="waypoints")]


def _draw_trial_frame(ax, cfg, scenarios, i: int, fr: _TrialFrames, k: int, s: int,
                      final: bool, legend) -> None:
    """One frame of trial ``i`` on ``ax``: the robot at step ``s`` of leg ``k`` with the paths
    so far, the landmarks measured now and seen so far; with ``final``, the map it ends with."""
    W = cfg.world.size
    lm = scenarios.landmarks[i]
    wps = scenarios.waypoints[i, :len(fr.true)]
    ax.clear()
    ax.set_aspect("equal")
    ax.plot([0, W, W, 0, 0], [0, 0, W, W, 0], color="0.8", lw=0.8)
    draw_discs(ax, scenarios.obstacles[i], fill=False, hatch="///", color="0.6", lw=0.6)
    seen = fr.seen_upto[k][s]
    now = fr.measured[k][s]
    ax.scatter(lm[~seen, 0], lm[~seen, 1], marker="*", s=60, color="0.6", zorder=3)
    ax.scatter(lm[seen, 0], lm[seen, 1], marker="*", s=60, color="k", zorder=3)
    tp, ep = fr.true[k][s], fr.est[k][s]
    for j in np.nonzero(now)[0]:
        ax.plot([tp[0], lm[j, 0]], [tp[1], lm[j, 1]], "-", color="tab:orange", lw=0.6)
    ax.scatter(lm[now, 0], lm[now, 1], marker="*", s=90, color="tab:orange", zorder=4)
    ax.scatter(wps[:, 0], wps[:, 1], marker="X", s=70, color="tab:red", zorder=4)
    for g in range(k + 1):
        n = len(fr.true[g]) if g < k else s + 1
        ax.plot(fr.true[g][:n, 0], fr.true[g][:n, 1], "k-", lw=1.0)
        ax.plot(fr.est[g][:n, 0], fr.est[g][:n, 1], "--", color="tab:blue", lw=0.8)
    ax.plot(*tp[:2], "ko", ms=5)
    ax.plot([tp[0], tp[0] + 0.8 * np.cos(tp[2])], [tp[1], tp[1] + 0.8 * np.sin(tp[2])],
            "k-", lw=1.5)
    ax.plot(*ep[:2], "o", color="tab:blue", ms=5)
    covariance_ellipse(ax, ep[:2], fr.covs[k][s, :2, :2], color="tab:blue", lw=1.0)
    if final:
        for mean, cov in fr.final_map:
            ax.plot(*mean, "+", color="tab:blue", ms=8)
            covariance_ellipse(ax, mean, cov, color="tab:blue", lw=0.8)
    ax.set_xlim(-1, W + 1)
    ax.set_ylim(-1, W + 1)
    if legend:
        ax.legend(handles=legend, loc="upper left", fontsize=6, framealpha=0.8)
    ax.set_title(f"{fr.name}: leg {k + 1} of {len(fr.true)}, step {s}, pose trace "
                 f"{fr.trace[k][s]:.3f}", fontsize=9)


def animate_trial(cfg, scenarios, result, path, i: int = 0, every: int = 2, fps: int = 12,
                  max_frames: int = MAX_ANIMATION_FRAMES) -> int:
    """Write an animated GIF of trial ``i`` of a recorded
    :class:`~slampilot.controllers.trials.TrialResult` to ``path``: the true robot (black) and
    its estimate (blue, with the 2-sigma ellipse of its position), the landmarks measured at
    each step (orange, with the sensor's rays) and those seen so far, the waypoints, one frame
    every ``every`` time steps (at most ``max_frames``, see :func:`animation_ticks`); the last
    frame adds the final map's estimates with their 2-sigma ellipses and holds for a second
    (``fps`` more frames).  Returns the number of frames.

    Raises
    ------
    SlampilotError
        ``path`` does not end in ``.gif`` or the trial was not recorded; ``every``, ``fps`` or
        ``max_frames`` not a whole number >= 1 (:class:`~slampilot.errors.InputError`).
    """
    check_animation_args(path, every, fps, max_frames)
    _require_recorded([result])
    fr = _TrialFrames(cfg, scenarios, result, i)
    # Each leg's frames from its first recorded step (the pose it starts from) to its last.
    # A later leg's step 0 is the last step of the leg before; its rays are drawn again there.
    ticks = animation_ticks(fr.lengths, every, max_frames)
    fig, ax = subplots(figsize=(6, 6.2))
    legend = _animation_legend()

    def draw(t):
        k, s = ticks[t]
        _draw_trial_frame(ax, cfg, scenarios, i, fr, k, s, t == len(ticks) - 1, legend)

    return save_animation(fig, draw, len(ticks), path, fps, hold=fps)


def animate_comparison(cfg, scenarios, results, path, i: int = 0, every: int = 2,
                       fps: int = 12, max_frames: int | None = None) -> int:
    """Write an animated GIF of several controllers driving trial ``i`` of the same
    ``scenarios`` (the same world, waypoints and noise), one panel each, side by side and in
    lockstep by time step (see :func:`comparison_ticks`): each panel draws what
    :func:`animate_trial` draws, and the map its trial ends with once it has ended; the last
    frame holds for a second (``fps`` more frames).  ``max_frames`` defaults to
    :data:`MAX_ANIMATION_FRAMES` shared among the panels (the GIF writer holds every frame,
    and a frame of ``n`` panels is ``n`` times the pixels).  Returns the number of frames.

    Raises
    ------
    SlampilotError
        No results or more than ``MAX_PANELS``, results of a different number of legs,
        ``path`` not a ``.gif`` or a trial not recorded; ``every``, ``fps`` or ``max_frames``
        not a whole number >= 1 (:class:`~slampilot.errors.InputError`).
    """
    results, max_frames, fig, axes = side_by_side("animate_comparison", "results", results,
                                                max_frames, bottom=0.1)
    if len({len(r.legs) for r in results}) > 1:
        raise InputError("animate_comparison: the results drive different numbers of legs")
    check_animation_args(path, every, fps, max_frames)
    _require_recorded(results)
    frames = [_TrialFrames(cfg, scenarios, r, i) for r in results]
    ticks = comparison_ticks([f.lengths for f in frames], every, max_frames)
    ends = [(len(f.true) - 1, f.lengths[-1] - 1) for f in frames]
    # One legend for the panels, below them: inside a panel it would hide part of its map.
    fig.legend(handles=_animation_legend(), loc="lower center", ncol=6, fontsize=7,
               frameon=False)

    def draw(t):
        for c, (ax, fr, (k, s)) in enumerate(zip(axes, frames, ticks[t])):
            _draw_trial_frame(ax, cfg, scenarios, i, fr, k, s, (k, s) == ends[c], None)

    return save_animation(fig, draw, len(ticks), path, fps, hold=fps)


def plot_trial_comparison(cfg, scenarios, results, path, i: int = 0, title: str | None = None,
                          zoom: bool = True) -> None:
    """Several controllers on the same trial, one colour each, written to ``path``."""
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple"]
    fig, ax = new_figure((8.0, 8.0))
    for k, res in enumerate(results):
        draw_trial(ax, cfg, scenarios, res, i, color=colors[k % len(colors)], show_world=k == 0)
    if zoom:
        pts = np.concatenate([np.concatenate([leg.path(i, "true")[:, :2] for leg in r.legs])
                              for r in results])
        lo, hi = pts.min(axis=0) - 4.0, pts.max(axis=0) + 4.0
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_title(title or " vs ".join(r.controller for r in results))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=7, framealpha=0.8)
    # A zoom on an equal-aspect axis makes matplotlib log, when it draws, that it adjusts the
    # limits; that is intended here, so keep it off the user's terminal.
    mpl_log = logging.getLogger("matplotlib.axes._base")
    level = mpl_log.level
    mpl_log.setLevel(logging.ERROR)
    try:
        save_figure(fig, path)
    finally:
        mpl_log.setLevel(level)


# -- evaluation reports ----------------------------------------------------------------------------

_EVAL_LABELS = {"pose_uncertainty": "pose uncertainty (trace)",
                "map_uncertainty": "map uncertainty (sum of traces)",
                "map_sse": "map SSE (m^2)", "path_length_m": "path length (m)"}


def _interval_errors(mean, ci):
    """Error-bar half-lengths (2,) from a mean and a [lo, hi] interval (zeros where missing)."""
    if mean is None or ci is None or ci[0] is None or ci[1] is None:
        return [0.0, 0.0]
    return [max(mean - ci[0], 0.0), max(ci[1] - mean, 0.0)]


def plot_evaluation_metrics(report, path: str | Path, title: str | None = None) -> None:
    """Bar chart of an :class:`~slampilot.evaluation.EvaluationReport`: the mean of every
    metric per controller, with its 95 % interval."""
    names = list(report.controllers)
    if not names:
        raise InputError("plot_evaluation_metrics: the report has no controllers")
    metrics = [m for m in _EVAL_LABELS if m in report.controllers[names[0]].metrics]
    if not metrics:
        raise InputError("plot_evaluation_metrics: the report has none of the metrics it "
                         "draws")
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red", "tab:brown"]
    fig, axes = subplots(1, len(metrics), figsize=(3.4 * len(metrics), 3.8))
    axes = np.atleast_1d(axes)
    for ax, m in zip(axes, metrics):
        means, errs = [], []
        for n in names:
            d = report.controllers[n][m]
            mean = d.mean if np.isfinite(d.mean) else None
            means.append(np.nan if mean is None else mean)
            ci = d.ci95 if np.all(np.isfinite(d.ci95)) else None
            errs.append(_interval_errors(mean, ci))
        x = np.arange(len(names))
        ax.bar(x, means, yerr=np.array(errs).T, capsize=4,
               color=[colors[i % len(colors)] for i in range(len(names))])
        ax.set_xticks(x, names, rotation=30)
        ax.set_title(_EVAL_LABELS[m], fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    sub = f"{report.trials} trials, {report.legs} legs each (mean, 95% interval)"
    fig.suptitle(f"{title}\n{sub}" if title else sub, fontsize=10)
    save_figure(fig, path)


def plot_fraction_better(report, path: str | Path,
                         metrics=("pose_uncertainty", "map_uncertainty", "map_sse"),
                         title: str | None = None) -> None:
    """Fraction of trials in which the learned controller beats hand, against the number of
    landmarks, with Wilson 95 % intervals (the paper's fig. 3(b))."""
    by = report.by_landmarks
    counts = sorted(by)
    if not counts:
        raise InputError("plot_fraction_better: the report has no landmark counts")
    metrics = tuple(metrics)
    unknown = [m for m in metrics if m not in by[counts[0]].fraction_better]
    if not metrics or unknown:
        raise InputError(f"plot_fraction_better: metrics must be some of "
                         f"{', '.join(by[counts[0]].fraction_better)}, got {list(metrics)}")
    x = np.array(counts, dtype=float)
    fig, ax = subplots(figsize=(6.5, 4.5))
    for k, m in enumerate(metrics):
        vals = np.array([by[c].fraction_better[m].value for c in counts], dtype=float)
        lo = np.array([by[c].fraction_better[m].ci95[0] for c in counts], dtype=float)
        hi = np.array([by[c].fraction_better[m].ci95[1] for c in counts], dtype=float)
        shift = (k - (len(metrics) - 1) / 2) * 0.25  # keep the error bars apart
        ax.errorbar(x + shift, vals, yerr=[vals - lo, hi - vals], marker="o", capsize=4,
                    label=_EVAL_LABELS.get(m, m))
    ax.axhline(0.5, color="0.6", lw=0.8, ls="--")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xticks(x)
    ax.set_xlabel("landmarks")
    ax.set_ylabel("fraction of trials learned < hand")
    sub = f"learned vs hand, {report.trials} trials (Wilson 95% intervals)"
    ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, path)


EVALUATION_PLOTS = ("metrics.png", "fraction_better.png", "trajectory.png")
"""The files :func:`write_evaluation_plots` may write into its folder."""


def evaluation_plot_paths(directory) -> list[Path]:
    """Every file :func:`write_evaluation_plots` may write into ``directory``."""
    return [Path(directory) / name for name in EVALUATION_PLOTS]


def write_evaluation_plots(report, comparison, cfg, policy, directory) -> list[str]:
    """The figures of ``slampilot evaluate --plots DIR``: ``metrics.png``,
    ``fraction_better.png`` (when there is a hand baseline) and ``trajectory.png`` (trial 0 of
    the landmark count nearest the config's, learned against hand).  Returns the paths."""
    from .controllers import HandController, PolicyController, drive
    from .sim import LegSimulator

    d = Path(directory)
    written = [d / "metrics.png"]
    plot_evaluation_metrics(report, written[-1])
    if report.fraction_better is not None:
        written.append(d / "fraction_better.png")
        plot_fraction_better(report, written[-1])
    counts = np.array(comparison.landmark_counts)
    i = int(np.argmin(np.abs(counts - cfg.world.landmarks)))
    sc = comparison.scenarios[i].subset([0])
    sim = LegSimulator(cfg)
    res = [drive(sim, c, sc, comparison.legs, record=True)
           for c in (PolicyController(policy, name="learned"), HandController())]
    written.append(d / "trajectory.png")
    plot_trial_comparison(cfg, sc, res, written[-1],
                          title=f"learned vs hand: {counts[i]} landmarks, trial 0 "
                                f"(pose unc. {res[0].pose_uncertainty[0]:.4f} vs "
                                f"{res[1].pose_uncertainty[0]:.4f})")
    return [str(p) for p in written]


def plot_noise_fits(fits, path: str | Path) -> None:
    """The noise fits of several robots side by side (:class:`slampilot.realdata.noisefit.
    NoiseFit`): one panel per coefficient (estimate, 95% interval, SPEC's default as a
    dashed line), one of the sensor's latency when it was searched, and one of the held-out mean
    NIS against its 95% band."""
    from .realdata.noisefit import PARAMS, SPEC_DEFAULTS

    fits = list(fits)
    if not fits:
        raise InputError("plot_noise_fits: no fits to draw")
    names = list(PARAMS) + (["latency"] if any(f.latency_test.get("fitted") for f in fits)
                            else [])
    fig, axes = subplots(1, len(names) + 1, figsize=(2.3 * (len(names) + 1), 3.4))
    robots = [f.robot for f in fits]
    x = np.arange(len(fits))
    for ax, n in zip(axes, names):
        if n == "latency":
            vals = np.array([f.latency for f in fits])
            ivs = [f.latency_interval for f in fits]
        else:
            vals = np.array([f.values[n] for f in fits])
            ivs = [f.intervals.get(n) for f in fits]
        lo = np.array([iv[0] if iv else v for iv, v in zip(ivs, vals)])
        hi = np.array([iv[1] if iv else v for iv, v in zip(ivs, vals)])
        # A percentile interval need not contain the estimate: lines, not error bars.
        ax.vlines(x, lo, hi, color="tab:blue", lw=2, alpha=0.5)
        ax.plot(x, vals, "o", color="tab:blue")
        ax.axhline(SPEC_DEFAULTS.get(n, 0.0), ls="--", color="0.4", lw=1,
                   label="SPEC default")
        ax.set_title("latency (s)" if n == "latency" else n, fontsize=9)
        ax.set_xticks(x, [str(r) for r in robots])
        ax.set_xlabel("robot")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    ax = axes[-1]
    for i, f in enumerate(fits):
        if not f.heldout.get("updates"):
            continue
        lo, hi = f.heldout["band"]
        ax.fill_between([i - 0.3, i + 0.3], lo, hi, color="tab:green", alpha=0.3, lw=0)
        ax.plot(i, f.heldout["mean_nis"], "o", color="tab:blue")
        ax.plot(i, f.heldout["mean_nis_spec"], "x", color="tab:red",
                label="SPEC defaults" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(x, [str(r) for r in robots])
    ax.set_xlabel("robot")
    ax.set_title("held-out mean NIS", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    save_figure(fig, path)
