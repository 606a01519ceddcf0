"""Figures of explorations: the map at the end (one panel per run) and animations of one run or
of several side by side (matplotlib, written by Pillow; no other dependency).

Both need runs made with ``record=True`` (their :class:`~slampilot.exploration.LegFrame` s).
"""

from __future__ import annotations

import numpy as np

from ..checks import is_integer
from ..drawing import (animation_ticks, check_animation_args, comparison_ticks, covariance_ellipse,
                       draw_discs, save_animation, save_figure, side_by_side, subplots)
from ..errors import InputError, SlampilotError
from .explore import Exploration


def _corridor(ax, a, b, half_width: float, **kw):
    """The corridor of a leg: a rectangle of width ``2 half_width`` around ``a -> b``."""
    from matplotlib.patches import Polygon

    a, b = np.asarray(a, dtype=float)[:2], np.asarray(b, dtype=float)[:2]
    d = b - a
    n = float(np.hypot(*d))
    if n == 0.0:
        return None
    perp = np.array([-d[1], d[0]]) / n * half_width
    poly = Polygon([a + perp, b + perp, b - perp, a - perp], closed=True, **kw)
    ax.add_patch(poly)
    return poly


def _landmarks_and_frame(ax, W: float, run: Exploration, frame, true_colour: str) -> None:
    """The true landmarks (x), the estimates of ``frame`` (a LegFrame, or None before the
    first leg) with 2-sigma ellipses, and the axes of a map of the ``W`` m world."""
    lm = run.scenarios.landmarks[0]
    ax.plot(lm[:, 0], lm[:, 1], "x", color=true_colour, ms=5)
    if frame is not None:
        for mean, cov in zip(frame.landmarks, frame.landmark_covs):
            if np.isfinite(mean).all():
                ax.plot(*mean, ".", color="tab:red", ms=4)
                covariance_ellipse(ax, mean, cov, color="tab:red", lw=0.8)
    ax.set_xlim(0, W)
    ax.set_ylim(0, W)
    ax.set_aspect("equal")


def _require_frames(run: Exploration) -> None:
    if not run.frames:
        raise SlampilotError("exploration figures need a run made with record=True")


def draw_exploration(ax, cfg, run: Exploration, legs: int | None = None,
                     title: str | None = None) -> None:
    """Draw ``run`` up to the end of leg ``legs`` (default: all) on ``ax``: coverage (grey is
    unseen), true obstacles (hatched) and found ones (dark), true landmarks (x) and their
    estimates with 2-sigma ellipses, the true path (black) and the estimate (blue), each leg's
    corridor and the waypoints planned at its start."""
    _require_frames(run)
    n = len(run.frames) if legs is None else legs
    if not is_integer(n) or not 1 <= n <= len(run.frames):
        raise InputError(f"legs: must be a whole number from 1 to the run's "
                         f"{len(run.frames)} legs, got {legs!r}")
    W = cfg.world.size
    frame = run.frames[n - 1]
    ax.imshow(~frame.seen, origin="lower", extent=(0, W, 0, W), cmap="Greys", vmin=0, vmax=4,
              alpha=0.8)
    draw_discs(ax, run.scenarios.obstacles[0], fill=False, hatch="///", color="0.5", lw=0.8)
    draw_discs(ax, frame.known_obstacles, color="0.25", alpha=0.9)
    half = cfg.obstacles.corridor_width / 2.0
    for f in run.frames[:n]:
        _corridor(ax, f.start_estimate, f.plan[0], half, color="tab:green", alpha=0.15, lw=0)
        ax.plot(f.true_path[:, 0], f.true_path[:, 1], "k-", lw=1.0)
        ax.plot(f.est_path[:, 0], f.est_path[:, 1], "-", color="tab:blue", lw=0.8)
    ax.plot(*frame.plan.T, "o--", color="tab:green", ms=4, lw=0.8, mfc="none")
    _landmarks_and_frame(ax, W, run, frame, "k")
    tl = run.timeline[n - 1]
    ax.set_title(title or f"{run.planner} + {run.controller}", fontsize=9)
    collisions = sum(t["collided"] for t in run.timeline[:n])
    ax.set_xlabel(f"{tl['path_length_m']:.0f} m, coverage {tl['coverage']:.0%}, "
                  f"map SSE {tl['map_sse']:.2f}, collisions {collisions}", fontsize=8)


def plot_explorations(cfg, runs: list[Exploration], path, titles=None) -> None:
    """One panel per run (the same world, typically), written to ``path``."""
    runs = list(runs)
    if not runs:
        raise InputError("runs: no exploration to plot")
    if titles is not None and len(titles) != len(runs):
        raise InputError(f"titles: {len(titles)} titles for {len(runs)} runs")
    for run in runs:
        _require_frames(run)
    cols = min(len(runs), 2) if len(runs) != 3 else 3
    rows = int(np.ceil(len(runs) / cols))
    fig, axes = subplots(rows, cols, figsize=(4.6 * cols, 4.8 * rows), squeeze=False)
    for i, run in enumerate(runs):
        draw_exploration(axes.flat[i], cfg, run, title=None if titles is None else titles[i])
    for ax in axes.flat[len(runs):]:
        ax.axis("off")
    fig.tight_layout()
    save_figure(fig, path)


def _draw_exploration_frame(ax, cfg, run: Exploration, i: int, s: int,
                            title: str | None = None) -> None:
    """Step ``s`` of leg ``i`` of ``run`` on ``ax``: the coverage, found obstacles and map as
    the leg began, its corridor and plan, the paths so far, the robot and its estimate."""
    W = cfg.world.size
    f = run.frames[i]
    prev = run.frames[i - 1] if i else None
    ax.clear()
    seen = prev.seen if prev is not None else np.zeros_like(f.seen)
    ax.imshow(~seen, origin="lower", extent=(0, W, 0, W), cmap="Greys", vmin=0, vmax=4,
              alpha=0.8)
    draw_discs(ax, run.scenarios.obstacles[0], fill=False, hatch="///", color="0.6", lw=0.6)
    known = prev.known_obstacles if prev is not None else np.zeros((0, 3))
    draw_discs(ax, known, color="0.25", alpha=0.9)
    _corridor(ax, f.start_estimate, f.plan[0], cfg.obstacles.corridor_width / 2.0,
              color="tab:green", alpha=0.2, lw=0)
    ax.plot(*np.vstack([f.start_estimate[:2], f.plan]).T, "o--", color="tab:green", ms=4,
            lw=0.8, mfc="none")
    for g in run.frames[:i]:
        ax.plot(g.true_path[:, 0], g.true_path[:, 1], "k-", lw=0.6, alpha=0.5)
    ax.plot(f.true_path[:s + 1, 0], f.true_path[:s + 1, 1], "k-", lw=1.0)
    ax.plot(f.est_path[:s + 1, 0], f.est_path[:s + 1, 1], "-", color="tab:blue", lw=0.8)
    tp, ep = f.true_path[s], f.est_path[s]
    ax.plot(*tp[:2], "ko", ms=5)
    ax.plot(*ep[:2], "o", color="tab:blue", ms=5)
    covariance_ellipse(ax, ep[:2], f.pose_covs[s, :2, :2], color="tab:blue", lw=1.0)
    _landmarks_and_frame(ax, W, run, prev, "0.4")
    name = title or f"{run.planner} + {run.controller}"
    ax.set_title(f"{name}: leg {i + 1}, {run.timeline[i]['path_length_m']:.0f} m",
                 fontsize=9)


def animate_exploration(cfg, run: Exploration, path, every: int = 4, fps: int = 12) -> int:
    """Write an animated GIF of ``run`` to ``path``: the true robot (black) and its estimate
    (blue, with the 2-sigma ellipse of its position), obstacles as found, landmarks as they are
    mapped (with ellipses), the planned waypoints and the current corridor, one frame every
    ``every`` time steps (at most :data:`~slampilot.drawing.MAX_ANIMATION_FRAMES`, see
    :func:`~slampilot.drawing.animation_ticks`).  Returns the number of frames.

    Raises
    ------
    SlampilotError
        ``path`` does not end in ``.gif`` or the run was not recorded; ``every`` or ``fps``
        not a whole number >= 1 (:class:`~slampilot.errors.InputError`).
    """
    _require_frames(run)
    check_animation_args(path, every, fps)
    ticks = animation_ticks([len(f.true_path) for f in run.frames], every)
    fig, ax = subplots(figsize=(6, 6.2))

    def draw(t):
        _draw_exploration_frame(ax, cfg, run, *ticks[t])

    return save_animation(fig, draw, len(ticks), path, fps)


def animate_explorations(cfg, runs, path, titles=None, every: int = 4, fps: int = 12,
                         max_frames: int | None = None) -> int:
    """Write an animated GIF of several explorations (of the same world, typically), one
    panel each, side by side and in lockstep by time step
    (:func:`~slampilot.drawing.comparison_ticks`: a run that has ended holds its last step),
    each panel what :func:`animate_exploration` draws; ``max_frames`` defaults to
    :data:`~slampilot.drawing.MAX_ANIMATION_FRAMES` shared among the panels.  Returns the number
    of frames.

    Raises
    ------
    SlampilotError
        No runs or more than :data:`~slampilot.config.MAX_PANELS`, ``titles`` not one per
        run, a run not recorded, ``path`` not a ``.gif``; ``every``, ``fps`` or ``max_frames``
        not a whole number >= 1 (:class:`~slampilot.errors.InputError`).
    """
    runs, max_frames, fig, axes = side_by_side("animate_explorations", "runs", runs,
                                             max_frames)
    if titles is not None and len(titles) != len(runs):
        raise InputError(f"titles: {len(titles)} titles for {len(runs)} runs")
    for run in runs:
        _require_frames(run)
    check_animation_args(path, every, fps, max_frames)
    ticks = comparison_ticks([[len(f.true_path) for f in r.frames] for r in runs], every,
                             max_frames)

    def draw(t):
        for c, (ax, run, (i, s)) in enumerate(zip(axes, runs, ticks[t])):
            _draw_exploration_frame(ax, cfg, run, i, s, None if titles is None else titles[c])

    return save_animation(fig, draw, len(ticks), path, fps)
