"""Intervals of the noise fit's estimates (:mod:`slampilot.realdata.noisefit`): from bootstrap
replicates (log-normal, percentile) or from the log-likelihood's curvature at the estimate
(sandwich, hessian), with the finite differences that measure it.  The methods, and how each
was checked on logs with known noise, are in ``noisefit``'s module text and
``docs/noise-fit-check.md``."""

from __future__ import annotations

import math

import numpy as np

#: The fewest segments of the sandwich interval: its ``J`` is a sum over them and needs many
#: more than the (at most seven) free parameters.
MIN_SANDWICH_SEGMENTS = 20
#: The finite differences of the curvature: a step of the coefficients' logarithms (0.1%) and
#: of the latency (s; the likelihood has a kink wherever a sighting crosses an odometry stamp,
#: tens of milliseconds apart, which a step of this size averages over).
FD_LOG_STEP = 1e-3
FD_LATENCY_STEP = 0.01

INTERVALS = ("log-normal", "percentile", "sandwich", "hessian")
"""The kinds of 95% interval :func:`~slampilot.realdata.noisefit.fit_noise` reports (its
``interval``)."""
BOOTSTRAP_INTERVALS = INTERVALS[:2]
CURVATURE_INTERVALS = INTERVALS[2:]
#: Bootstrap replicates when a bootstrap interval is asked for without saying how many.
DEFAULT_REPLICATES = 30
_Z95 = 1.959963984540054


def newey_west_lags(segments: int) -> int:
    """The Bartlett kernel's bandwidth for ``segments`` blocks of scores: Newey and West's
    (1994) rule ``floor(4 (n / 100)^(2/9))``, 4 for the default 100 segments."""
    return int(math.floor(4.0 * (segments / 100.0) ** (2.0 / 9.0)))


def curvature(segment_logliks, theta, steps) -> tuple[np.ndarray, np.ndarray] | None:
    """The observed information and the segments' scores of a log-likelihood at ``theta``.

    Central finite differences: ``2 k^2 + 1`` evaluations for ``k`` parameters.

    Parameters
    ----------
    segment_logliks : callable
        ``theta`` (k,) -> each segment's log-likelihood (S,), or None where it cannot be
        evaluated (the filter fails numerically).
    theta : (k,) array_like
        The estimate.
    steps : (k,) array_like
        The finite differences' step per parameter (the fit's: :data:`FD_LOG_STEP` for a
        coefficient's logarithm, :data:`FD_LATENCY_STEP` for the latency).

    Returns
    -------
    information : (k, k) ndarray
        Minus the Hessian of the total log-likelihood.
    scores : (S, k) ndarray
        Each segment's gradient; they sum to the total's gradient, about 0 at the estimate.
    None when an evaluation of the stencil fails.
    """
    theta = np.asarray(theta, dtype=float)
    steps = np.asarray(steps, dtype=float)
    k = len(theta)

    def seg(*moves):
        t = theta.copy()
        for i, sign in moves:
            t[i] += sign * steps[i]
        return segment_logliks(t)

    centre = seg()
    if centre is None:
        return None
    info = np.empty((k, k))
    scores = np.empty((len(centre), k))
    for i in range(k):
        up, down = seg((i, 1)), seg((i, -1))
        if up is None or down is None:
            return None
        scores[:, i] = (up - down) / (2.0 * steps[i])
        info[i, i] = -(up.sum() - 2.0 * centre.sum() + down.sum()) / steps[i] ** 2
        for j in range(i):
            corners = [seg((i, a), (j, b)) for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
            if any(c is None for c in corners):
                return None
            pp, pm, mp, mm = (float(c.sum()) for c in corners)
            info[i, j] = info[j, i] = -(pp - pm - mp + mm) / (4.0 * steps[i] * steps[j])
    return info, scores


def curvature_covariance(information: np.ndarray, scores: np.ndarray, kind: str = "sandwich",
                         lags: int | None = None) -> np.ndarray | None:
    """The covariance of the estimate from :func:`curvature`'s output.

    ``"hessian"``: ``I^-1``.  ``"sandwich"``: ``I^-1 J I^-1`` with ``J`` the Newey-West sum of
    the centred segment scores' products, Bartlett weights ``1 - l / (lags + 1)`` for segments
    ``l <= lags`` apart (default :func:`newey_west_lags`), times ``S / (S - 1)``.  None when
    ``I`` is not positive definite (the estimate is not at an interior maximum).
    """
    info = 0.5 * (information + information.T)
    try:
        np.linalg.cholesky(info)
    except np.linalg.LinAlgError:
        return None
    inv = np.linalg.inv(info)
    if kind == "hessian":
        return 0.5 * (inv + inv.T)
    n = len(scores)
    lags = newey_west_lags(n) if lags is None else int(lags)
    g = scores - scores.mean(axis=0)
    meat = g.T @ g
    for lag in range(1, min(lags, n - 1) + 1):
        cross = g[lag:].T @ g[:-lag]
        meat += (1.0 - lag / (lags + 1.0)) * (cross + cross.T)
    cov = inv @ (meat * n / max(n - 1, 1)) @ inv
    return 0.5 * (cov + cov.T)


def curvature_interval(estimate: float, sd: float, log_scale: bool = True,
                       bounds: tuple[float, float] | None = None) -> tuple[float, float]:
    """The 95% interval from a standard deviation of ``theta``: ``estimate * exp(+-1.96 sd)``
    for a coefficient (``sd`` of its logarithm), ``estimate +- 1.96 sd`` otherwise (the
    latency); within ``bounds`` either way (a nearly flat likelihood gives the bounds, not an
    overflow)."""
    if log_scale:
        lo, hi = math.log(estimate) - _Z95 * sd, math.log(estimate) + _Z95 * sd
        b0, b1 = (0.0, math.inf) if bounds is None else bounds
        return (float(b0) if lo <= math.log(b0 or 1e-300) else math.exp(lo),
                float(b1) if hi >= math.log(min(b1, 1e300)) else math.exp(hi))
    lo, hi = estimate - _Z95 * sd, estimate + _Z95 * sd
    if bounds is not None:
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    return float(lo), float(hi)


def bootstrap_interval(estimate: float, replicates: np.ndarray, kind: str = "log-normal",
                       log_scale: bool = True, bounds: tuple[float, float] | None = None):
    """The 95% interval of one parameter from its bootstrap replicates (B,).

    ``"log-normal"``: ``estimate * exp(+-1.96 s)`` with ``s`` the standard deviation of the
    replicates' logarithms (``log_scale``; a noise coefficient or std, positive), or
    ``estimate +- 1.96`` standard deviations of the replicates (not ``log_scale``, e.g. the
    latency), clipped to ``bounds``.  ``"percentile"``: the replicates' 2.5 and 97.5
    percentiles.  With the few replicates a fit can afford (20 to 30), a percentile's
    endpoints rest on the one or two most extreme replicates and fall inside the true ones,
    while a standard deviation uses them all; on logs simulated with known noise the
    log-normal interval of 20 replicates held the truth as often as the percentile interval
    of 100 (``benchmarks/noise_fit_coverage.py``, ``docs/noise-fit-check.md``).
    """
    reps = np.asarray(replicates, dtype=float)
    if kind == "percentile":
        lo, hi = np.percentile(reps, [2.5, 97.5])
        return float(lo), float(hi)
    z = _Z95
    if log_scale and estimate > 0 and np.all(reps > 0):
        s = float(np.std(np.log(reps), ddof=1)) if len(reps) > 1 else 0.0
        return float(estimate * math.exp(-z * s)), float(estimate * math.exp(z * s))
    s = float(np.std(reps, ddof=1)) if len(reps) > 1 else 0.0
    lo, hi = estimate - z * s, estimate + z * s
    if bounds is not None:
        lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    return float(lo), float(hi)
