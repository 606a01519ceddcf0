"""Statistics of a comparison: intervals of means and of win fractions, the oracle-gain share."""

from __future__ import annotations

import math

import numpy as np

from ..checks import is_integer
from ..errors import InputError
from ..sim.scenarios import check_seed


def _real(value, what: str) -> float:
    """``value`` as a float, or an :class:`InputError` naming ``what``."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{what} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a number, got {value!r}") from None


def _confidence(confidence) -> float:
    c = _real(confidence, "confidence")
    if not 0.0 < c < 1.0:
        raise InputError(f"confidence must be in (0, 1), got {confidence!r}")
    return c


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

    Raises
    ------
    InputError
        Counts that are not whole numbers (a bool included) or out of range, a bad ``z``.
    """
    for name, v in (("successes", successes), ("n", n)):
        if not is_integer(v):
            # int() would truncate 2.7 successes to 2 and read True as 1.
            raise InputError(f"wilson_interval: {name} must be a whole number, got {v!r}")
    s, n = int(successes), int(n)
    if n < 1:
        raise InputError(f"wilson_interval: n must be >= 1, got {n}")
    if not 0 <= s <= n:
        raise InputError(f"wilson_interval: successes must be in 0..{n}, got {s}")
    z = _real(z, "wilson_interval: z")
    if not (math.isfinite(z) and z > 0):
        raise InputError(f"wilson_interval: z must be finite and > 0, got {z}")
    p = s / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    lo = 0.0 if s == 0 else max(0.0, centre - half)
    hi = 1.0 if s == n else min(1.0, centre + half)
    return lo, hi


def mean_interval(x, confidence: float = 0.95) -> tuple[float, tuple[float, float]]:
    """Mean and Student-t confidence interval of the mean (NaN interval for fewer than 2) of
    the values ``x`` (n,); ``confidence`` in (0, 1)."""
    from scipy.stats import t as student_t

    confidence = _confidence(confidence)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise InputError(f"mean_interval: expected values (n,), got shape {x.shape}")
    m = float(x.mean()) if x.size else float("nan")
    if x.size < 2:
        return m, (float("nan"), float("nan"))
    half = float(student_t.ppf(0.5 + confidence / 2.0, x.size - 1) * x.std(ddof=1)
                 / math.sqrt(x.size))
    return m, (m - half, m + half)


def fraction_better(a, b) -> dict:
    """How often ``a < b`` (strictly; lower is better), with its Wilson 95 % interval, over
    paired values ``a``, ``b`` (n,), every one finite (a NaN would count as a loss;
    :meth:`~slampilot.evaluation.report.FractionBetter.of` keeps the pairs where both are)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 1 or a.shape != b.shape:
        raise InputError(f"fraction_better: expected paired values (n,) and (n,), got "
                         f"{a.shape} and {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InputError("fraction_better: every value must be finite")
    n = int(a.size)
    wins = int(np.sum(a < b))
    lo, hi = wilson_interval(wins, n)
    return {"value": wins / n, "ci95": [lo, hi], "wins": wins, "ties": int(np.sum(a == b)),
            "n": n}


#: Elements of one block of :func:`win_probability_if_consistent`'s (trials, draws, d) arrays.
_MC_BLOCK_ELEMENTS = 1 << 20


def win_probability_if_consistent(cov_a, cov_b, rng: np.random.Generator,
                                  draws: int = 4096) -> np.ndarray:
    """Per trial, how likely ``a``'s squared error is below ``b``'s if both filters were
    consistent: ``P(e_a' e_a < e_b' e_b)`` for independent ``e_a ~ N(0, cov_a)``, ``e_b ~
    N(0, cov_b)``, by Monte Carlo over ``draws`` pairs (the same standard normals for every
    trial).

    The true error of one trial is one draw around what the filter believes, so even a
    controller whose covariance is far smaller loses some trials on the truth; this is the
    share a consistent filter predicts, to set beside the share measured.  The two errors are
    taken as independent (two controllers on the same noise streams drive different paths, so
    their errors are correlated only in part).

    Parameters
    ----------
    cov_a, cov_b : ndarray, shape (B, d, d)
        Symmetric positive semi-definite covariances (e.g. the final pose covariances).
    rng : numpy.random.Generator
    draws : int

    Returns
    -------
    ndarray, shape (B,)
        Probabilities in [0, 1]; NaN for a trial whose covariances are not finite.
    """
    cov_a, cov_b = np.asarray(cov_a, dtype=float), np.asarray(cov_b, dtype=float)
    if not is_integer(draws) or draws < 1:
        raise InputError(f"draws must be an integer >= 1, got {draws!r}")
    if cov_a.shape != cov_b.shape or cov_a.ndim != 3 or cov_a.shape[1] != cov_a.shape[2]:
        raise InputError(f"covariances must both be (B, d, d), got {cov_a.shape} and "
                         f"{cov_b.shape}")
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    B, d = cov_a.shape[0], cov_a.shape[1]
    out = np.full(B, np.nan)
    ok = np.isfinite(cov_a).all(axis=(1, 2)) & np.isfinite(cov_b).all(axis=(1, 2))
    if not ok.any():
        return out
    z = rng.standard_normal((2, int(draws), d))

    def sq_norms(cov, zz):
        # |L z|^2 for L = V sqrt(W) V' (cov = V W V'; a PSD covariance with a zero eigenvalue
        # has no Cholesky factor) is |sqrt(W) V' z|^2.
        w, v = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, 1, 2)))
        # A covariance with a clearly negative eigenvalue is not one (clipping it would judge
        # another matrix); rounding's few ulps below zero are clipped.
        tol = 1e-9 * np.maximum(np.abs(w).max(axis=1), 1e-300)
        if (w < -tol[:, None]).any():
            raise InputError("win_probability_if_consistent: a covariance is not positive "
                             "semi-definite")
        y = np.einsum("bji,sj->bsi", v, zz) * np.sqrt(np.clip(w, 0.0, None))[:, None, :]
        return np.sum(y * y, axis=2)

    # Blocks of trials, so that the (trials, draws, d) intermediates stay a few MB whatever
    # the number of trials.
    idx = np.flatnonzero(ok)
    block = max(1, _MC_BLOCK_ELEMENTS // (int(draws) * d))
    for lo in range(0, idx.size, block):
        i = idx[lo:lo + block]
        out[i] = (sq_norms(cov_a[i], z[0]) < sq_norms(cov_b[i], z[1])).mean(axis=1)
    return out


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
    (paired: one trial's three values stay together) with a seeded Generator.

    Like any percentile bootstrap of a ratio it covers less than asked in small samples: on
    paired log-normal trials with a known share, 95% intervals held it in about 90% of data
    sets of 10 trials, 94% of 30 and 94-95% of 100 or more (the evaluations use 300;
    ``tests/evaluation/test_summary.py::test_the_gain_interval_covers_the_share``)."""
    h, lrn, o = (np.asarray(v, dtype=float) for v in (hand, learned, oracle))
    if h.ndim != 1 or h.shape != lrn.shape or h.shape != o.shape:
        raise InputError(f"bootstrap_gain_interval: expected paired values (n,), got "
                         f"{h.shape}, {lrn.shape} and {o.shape}")
    if not is_integer(n_boot) or n_boot < 1:
        raise InputError(f"bootstrap_gain_interval: n_boot must be a whole number >= 1, got "
                         f"{n_boot!r}")
    confidence = _confidence(confidence)
    check_seed(seed)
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
