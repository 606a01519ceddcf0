"""Drawing helpers shared by every figure and animation the project writes (matplotlib).

Figures are matplotlib ``Figure`` objects drawn by Agg, made without pyplot (:func:`subplots`):
the command line runs headless, and a caller's session keeps its own backend and its own list of
open figures (none of ours is ever in it). Every file is written through
:func:`slampilot.fileio.atomic_save_figure`, so a reader never sees a half-written image. The
animations keep to a frame budget (:data:`MAX_ANIMATION_FRAMES`): the GIF writer holds every
frame in memory.

This module knows nothing of trials, filters or explorations: it sits beside ``fileio`` at the
bottom of the package, so that both the trial and evaluation figures (:mod:`slampilot.plots`)
and the exploration figures (:mod:`slampilot.exploration.figures`) draw with it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from .checks import is_integer
from .config import MAX_PANELS
from .errors import InputError, SlampilotError
from .fileio import atomic_save_figure

__all__ = ["MAX_ANIMATION_FRAMES", "animation_ticks", "check_animation_args",
           "check_animation_path", "comparison_ticks", "covariance_ellipse", "draw_discs",
           "figure_format", "new_figure", "save_animation", "save_figure", "side_by_side",
           "subplots"]


# -- figures ---------------------------------------------------------------------------------------

def covariance_ellipse(ax, mean, cov, nsigma: float = 2.0, **kw):
    """Draw the ``nsigma`` ellipse of a 2-D Gaussian on ``ax``.

    Parameters
    ----------
    ax : matplotlib Axes
    mean : (2,) array_like
    cov : (2, 2) array_like
        Symmetric positive semi-definite; a degenerate or non-finite one draws nothing.
    nsigma : float
        Scale of the semi-axes in standard deviations.
    **kw
        Passed to :class:`matplotlib.patches.Ellipse` (default: unfilled).

    Returns
    -------
    Ellipse or None
    """
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    if mean.shape != (2,) or cov.shape != (2, 2):
        raise InputError(f"covariance_ellipse: expected a mean (2,) and a covariance (2, 2), "
                         f"got {mean.shape} and {cov.shape}")
    if isinstance(nsigma, (bool, np.bool_)) or not np.isfinite(nsigma) or not nsigma > 0:
        raise InputError(f"covariance_ellipse: nsigma must be finite and > 0, got {nsigma!r}")
    if not (np.isfinite(mean).all() and np.isfinite(cov).all()):
        return None
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    vals = np.clip(vals, 0.0, None)
    if vals[-1] <= 0.0:
        return None
    angle = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
    width, height = 2.0 * nsigma * np.sqrt(vals[::-1])
    kw.setdefault("fill", False)
    e = Ellipse(xy=mean, width=width, height=height, angle=angle, **kw)
    ax.add_patch(e)
    return e


def subplots(*args, figsize=(8.0, 6.0), **kwargs):
    """A figure drawn by Agg and its axes (``Figure.subplots``'s arguments): made without
    pyplot, so it never switches a caller's backend nor joins pyplot's open figures, and is
    freed as soon as it is no longer referenced, whether or not it was saved."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*args, **kwargs)


def draw_discs(ax, discs, **kw) -> list:
    """Disc obstacles ``discs`` (K, 3) of ``(x, y, r)`` on ``ax`` as circles
    (:class:`matplotlib.patches.Circle`'s keywords ``kw``); the patches."""
    from matplotlib.patches import Circle

    return [ax.add_patch(Circle((x, y), r, **kw)) for x, y, r in np.asarray(discs).reshape(-1, 3)]


def new_figure(figsize=(8.0, 6.0)):
    """A figure and one equal-aspect axes, the layout of every map plot here."""
    fig, ax = subplots(figsize=figsize)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return fig, ax


def figure_format(path: str | Path) -> str:
    """The image format of ``path`` from its suffix (none: png).

    Raises
    ------
    SlampilotError
        For a suffix matplotlib cannot write; callers check before doing the work to plot.
    """
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    # pgf needs a TeX installation, found only when the figure is saved: after the work.
    supported = {k: v for k, v in FigureCanvasBase.get_supported_filetypes().items()
                 if k != "pgf"}
    if fmt not in supported:
        raise SlampilotError(f"{path}: unsupported image format {fmt!r} "
                             f"(use one of {', '.join(sorted(supported))})")
    return fmt


def save_figure(fig, path: str | Path, dpi: int = 120) -> None:
    """Save ``fig`` atomically to ``path`` (format from its suffix).

    Raises
    ------
    SlampilotError
        The suffix names no format matplotlib writes.
    OSError
        ``path`` is a folder, lies under a file or cannot be written, with ``path`` in its
        ``filename`` (the commands refuse such outputs before any work); an earlier file at
        ``path`` is then untouched.
    """
    if not is_integer(dpi) or not 10 <= dpi <= 2400:
        raise InputError(f"save_figure: dpi must be a whole number from 10 to 2400, got "
                         f"{dpi!r}")
    fmt = figure_format(path)
    atomic_save_figure(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt,
                                                     bbox_inches="tight"))


# -- animations ------------------------------------------------------------------------------------

#: Frames of an animation at most: the GIF writer holds every frame in memory until it
#: writes the file (about 1.5 MB each at the animations' 600 x 620 pixels), so a long trial or
#: exploration is drawn at a coarser stride rather than in unbounded memory.
MAX_ANIMATION_FRAMES = 240


def animation_ticks(lengths, every: int, max_frames: int = MAX_ANIMATION_FRAMES) -> list:
    """``(leg, step)`` of each frame of an animation of legs recorded with ``lengths`` rows
    each (steps + 1): every ``every``-th step of each leg and its last; when that makes more
    than ``max_frames``, that many of them spread evenly, the first and the last kept."""
    return _thinned([(k, s) for k, n in enumerate(lengths)
                     for s in sorted(set(range(0, n, every)) | {n - 1})], max_frames)


def _thinned(frames: list, max_frames: int) -> list:
    """``frames``, or ``max_frames`` of them spread evenly (the first and the last kept)."""
    if len(frames) <= max_frames:
        return frames
    keep = np.unique(np.linspace(0, len(frames) - 1, max_frames).round().astype(int))
    return [frames[j] for j in keep]


def check_animation_path(path) -> None:
    """Refuse an animation path that is not a ``.gif`` (the one format written), before the
    work that would draw it.

    Raises
    ------
    SlampilotError
    """
    if Path(path).suffix.lower() != ".gif":
        raise SlampilotError(f"--animate: {path}: expected a .gif file")


def check_animation_args(path, every, fps, max_frames=1) -> None:
    """The checks every animation makes of its arguments before it draws: a ``.gif`` path
    (:func:`check_animation_path`), and ``every``, ``fps`` and ``max_frames`` whole numbers
    >= 1.

    Raises
    ------
    SlampilotError
        The path; :class:`~slampilot.errors.InputError` for the numbers.
    """
    check_animation_path(path)
    for name, value in (("every", every), ("fps", fps), ("max_frames", max_frames)):
        if not is_integer(value) or value < 1:
            raise InputError(f"{name}: must be a whole number >= 1, got {value!r}")


def side_by_side(caller: str, what: str, items, max_frames: int | None, bottom: float = 0.11):
    """``items`` as a list of 1 to :data:`~slampilot.config.MAX_PANELS` panels' contents, the
    frame budget of their animation (:data:`MAX_ANIMATION_FRAMES` shared among the panels when
    ``max_frames`` is None: the writer holds every frame, and a frame of ``n`` panels is ``n``
    times the pixels), and a figure with one square map per panel in a row, its axes (n,).

    Raises
    ------
    InputError
        No items or more than ``MAX_PANELS`` (``caller`` and ``what`` name them).
    """
    items = list(items)
    if not 1 <= len(items) <= MAX_PANELS:
        raise InputError(f"{caller}: expected 1 to {MAX_PANELS} {what}, got {len(items)}")
    if max_frames is None:
        max_frames = max(MAX_ANIMATION_FRAMES // len(items), 1)
    fig, axes = subplots(1, len(items), figsize=(5.5 * len(items), 6.2), squeeze=False)
    fig.subplots_adjust(left=0.05, right=0.98, bottom=bottom, wspace=0.15)  # square maps
    return items, max_frames, fig, axes[0]


def save_animation(fig, draw, count: int, path, fps: int, hold: int = 0) -> int:
    """Write ``count`` frames drawn on ``fig`` by ``draw(t)`` as a GIF at ``fps`` frames per
    second to ``path`` (atomically), the last shown ``hold`` frames longer; returns
    ``count + hold``, the frames a player shows.

    The frames are what matplotlib's ``PillowWriter`` grabs (the figure rendered at its dpi,
    RGB where it is opaque), and the file what it writes with ``hold`` copies of the last
    frame (Pillow stores a run of equal frames as one, its durations summed), so the same
    bytes; the held frames are not rendered again.

    Raises
    ------
    InputError
        ``count`` or ``fps`` not a whole number >= 1, ``hold`` not one >= 0.
    """
    from io import BytesIO

    from PIL import Image

    for name, value, low in (("count", count, 1), ("fps", fps, 1), ("hold", hold, 0)):
        if not is_integer(value) or value < low:
            raise InputError(f"{name}: must be a whole number >= {low}, got {value!r}")

    w, h = fig.get_size_inches()
    size = (int(w * fig.dpi), int(h * fig.dpi))
    frames = []
    for t in range(count):
        draw(t)
        buf = BytesIO()
        fig.savefig(buf, format="rgba", dpi=fig.dpi)
        im = Image.frombuffer("RGBA", size, buf.getbuffer(), "raw", "RGBA", 0, 1)
        frames.append(im if im.getextrema()[3][0] < 255 else im.convert("RGB"))
    durations = [int(1000 / fps)] * count
    durations[-1] *= int(hold) + 1

    def write(tmp):
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=durations, loop=0)

    atomic_save_figure(path, write)
    return count + int(hold)


def comparison_ticks(lengths, every: int, max_frames: int) -> list:
    """The frames of trials driven side by side, in lockstep by time step: for each frame,
    each trial's ``(leg, step)``, from their legs' recorded rows ``lengths[c]`` (steps + 1;
    a leg's step 0 is the last step of the leg before, so it is skipped after the first leg).
    Every ``every``-th time step and the last of the longest trial; a trial that has ended
    holds its last step.  More than ``max_frames``: that many spread evenly, the first and the
    last kept (see :func:`animation_ticks`)."""
    timelines = [[(k, s) for k, n in enumerate(ls) for s in range(1 if k else 0, n)]
                 for ls in lengths]
    total = max(len(t) for t in timelines)
    times = _thinned(sorted(set(range(0, total, every)) | {total - 1}), max_frames)
    return [tuple(t[min(g, len(t) - 1)] for t in timelines) for g in times]
