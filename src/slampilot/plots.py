"""Plotting helpers (matplotlib, Agg backend), and the figures the command line writes.

Every figure is written with :func:`slampilot.fileio.atomic_save_figure`, so a reader never sees a
half-written image.  The backend is switched to Agg before pyplot is first imported, because the
command line runs headless; importing this module therefore never needs a display.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from .fileio import atomic_save_figure  # noqa: E402


# -- reusable helpers ------------------------------------------------------------------------------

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


def new_figure(figsize=(8.0, 6.0)):
    """A figure and one equal-aspect axes, the layout of every map plot here."""
    fig, ax = plt.subplots(figsize=figsize)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    return fig, ax


def save_figure(fig, path: str | Path, dpi: int = 120) -> None:
    """Save ``fig`` atomically to ``path`` (format from its suffix) and close it."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    try:
        atomic_save_figure(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt,
                                                         bbox_inches="tight"))
    finally:
        plt.close(fig)


# -- figures ---------------------------------------------------------------------------------------

def plot_replay(result, path: str | Path, nsigma: float = 2.0) -> None:
    """Map figure of a real-data replay (:class:`slampilot.replay.ReplayResult`).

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
