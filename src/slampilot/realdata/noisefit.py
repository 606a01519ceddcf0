"""A robot's noise, learned from its own log: maximum innovation likelihood over the replay.

The log has odometry and range-bearing sightings but no ground-truth path, so the noise is
judged by what the filter predicts: with the right noise the innovations ``nu`` of the
re-sightings are zero-mean Gaussians with the covariance ``S`` the filter states, and their
log-likelihood (the prediction-error decomposition of the log's likelihood)

    log L = sum_k -1/2 (nu_k^T S_k^-1 nu_k + log det S_k + 2 log 2 pi)

is largest there.  Every evaluation is one run of the replay's compiled loop
(:func:`slampilot.realdata.replay.replay_loop`, about 0.01 s for a whole 25-minute log), which
records each accepted update's NIS and ``log det S``; SciPy's L-BFGS-B maximises ``log L``
over the logarithms of the coefficients (so each stays positive) inside :data:`BOUNDS`.

Units
-----
The replay splits the log at every odometry row and every sighting (about 10 ms), and a
motion noise proportional to each piece would depend on how finely the log happens to be cut.
The fit therefore scales each piece of ``dt`` seconds by ``sqrt(step / dt)`` (``noise_step`` of
the replay loop): the coefficients are then per step of ``step`` seconds, the simulator's
``robot.dt`` (0.2 s by default), directly comparable with SPEC's defaults and usable by
``train`` as they are.  The proportional model carries them to the simulator's speed; that
the noise per step grows in proportion to the step's length is the model's own assumption
(SPEC, paper eqs. 5-6), not something this log can check beyond the robot's own speeds.

Uncertainty
-----------
By default a weighted-likelihood bootstrap over log segments (``interval="log-normal"``): the
fitted part of the log is cut into ``segments`` pieces of equal duration (100 by default), each
of ``bootstrap`` replicates draws segment weights from a multinomial (resampling segments with
replacement) and refits, starting from the estimate.  The interval is the estimate times
``exp(+-1.96 s)``, ``s`` the standard deviation of the replicates' logarithms
(:func:`~slampilot.realdata.intervals.bootstrap_interval`; ``interval="percentile"``: their 2.5
and 97.5 percentiles, which need about 100 replicates to be as good).  The filter always runs
over the whole fitted part (its state is carried through), only the weights of the segments'
log-likelihood terms change, so one evaluation still costs one replay.

Without refits, from the log-likelihood's curvature at the estimate (``interval="sandwich"``,
robust to a log that is not the model's): with ``theta`` the free parameters (the
coefficients' logarithms, the latency itself), ``I`` the observed information (minus the
Hessian of ``log L``, central finite differences) and ``g_s`` each segment's score (the
gradient of its log-likelihood terms), the covariance of ``theta`` is ``I^-1 J I^-1``, where
``J`` sums the segments' ``g_s g_s^T`` and, with Bartlett weights, the products of the scores of
segments up to :func:`~slampilot.realdata.intervals.newey_west_lags` apart (Newey & West
1987): the filter carries its state from one segment into the next, and a log whose errors
drift or repeat (a robot standing still) has scores that do.  Where the log follows the model,
``J`` is about ``I`` and the
interval that of the information alone (``interval="hessian"``); where it does not, the
information alone is too sure (on MRCLAM several times too narrow).  The interval is the
estimate times ``exp(+-1.96 sd)`` (the latency: +-1.96 sd within its bounds).  It costs about
``2 k^2`` replays for ``k`` free parameters, against the bootstrap's refits; the curvature's
covariance comes with every fit (:attr:`NoiseFit.covariance`: the sandwich's, or the
information's with ``interval="hessian"``).  On logs simulated with
known noise the bootstrap of 20 replicates over 100 segments held the truth in 153 of 160
cases, the sandwich in 147 and the information alone in 150
(``benchmarks/noise_fit_coverage.py``, ``docs/noise-fit-check.md``).

Latency
-------
A camera that stamps each reading when its processing ends has seen the landmark from where
the robot was a moment before.  The fit can place every sighting ``latency`` seconds before its
recorded time (:func:`~slampilot.realdata.log.with_latency`) and estimate that delay with the
noise: a reading taken while turning at ``w`` rad/s lands ``w * latency`` off in bearing, which
the innovations show and a larger rotation noise would otherwise absorb.  The latency is added
to the form chosen without it (the cross terms below), fitted from the best point of a grid of
:data:`LATENCY_GRID`, and kept when its likelihood-ratio statistic against no latency exceeds the
chi-square(1) 95% point; then the cross terms are chosen again with it (each can stand in for
the other) and it is bootstrapped like the coefficients.  The replay's loop splits the odometry
at each sighting's time, so the likelihood is continuous in the latency, with a kink wherever a
sighting crosses an odometry time stamp (see :func:`_minimise`).

Cross terms
-----------
The four-coefficient odometry form adds translation noise per radian turned and rotation noise
per metre driven.  Both are fitted (from a start beside the two-coefficient fit) and kept only
when identified: the likelihood-ratio statistic against the two-coefficient fit exceeds the
chi-square(2) 95% point (conservative: the null lies on the boundary), and then only those that
do not end at their lower bound (the fit is redone with the other held at 0); a term not
identified is reported so and written as 0.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats
from threadpoolctl import threadpool_limits

from ..config import MAX_DT, MAX_LATENCY_S, MIN_DT
from ..errors import ArgumentError, DataError
from ..progress import ProgressCallback, report
from .log import RobotLog, with_latency
from .intervals import (BOOTSTRAP_INTERVALS, CURVATURE_INTERVALS, DEFAULT_REPLICATES,
                        FD_LATENCY_STEP, FD_LOG_STEP, INTERVALS, MIN_SANDWICH_SEGMENTS,
                        bootstrap_interval, curvature, curvature_covariance, curvature_interval)
from .replay import replay_loop

#: The fitted quantities, in the order of every parameter vector here.
PARAMS = ("trans", "rot", "trans_from_rot", "rot_from_trans", "range_std", "bearing_std")
MOTION = PARAMS[:4]
SENSOR = PARAMS[4:]
CROSS = ("trans_from_rot", "rot_from_trans")

#: SPEC's defaults (config ``[noise]`` and ``[sensor]``), per 0.2 s step.
SPEC_DEFAULTS = {"trans": 0.05, "rot": 0.2, "trans_from_rot": 0.0, "rot_from_trans": 0.0,
                 "range_std": 0.1, "bearing_std": 0.02}

#: Search bounds of each quantity (the optimiser works on their logarithms).  The lower bound
#: of a cross term stands for "none": a fit that ends there has not found one.
BOUNDS = {"trans": (1e-4, 5.0), "rot": (1e-4, 5.0), "trans_from_rot": (1e-5, 1.0),
          "rot_from_trans": (1e-4, 5.0), "range_std": (1e-3, 5.0), "bearing_std": (1e-4, 1.0)}

#: The latency (s) is searched in these bounds (not on a logarithm: it may be 0 or negative),
#: and first over this grid, whose best point starts the optimiser.
LATENCY_BOUNDS = (-1.0, 1.0)
LATENCY_GRID = tuple(round(-0.5 + 0.1 * i, 1) for i in range(11))
assert LATENCY_BOUNDS[1] <= MAX_LATENCY_S

#: Where the optimiser starts: SPEC's defaults, a cross term at a tenth of its direct term.
_START = {"trans": 0.05, "rot": 0.2, "trans_from_rot": 0.005, "rot_from_trans": 0.02,
          "range_std": 0.1, "bearing_std": 0.02}

#: The fewest re-sightings (accepted updates) in the fitted part: below it six coefficients
#: and their bootstrap over segments mean little.
MIN_UPDATES = 200
#: The fewest segments of the bootstrap.
MIN_SEGMENTS = 4
#: The quantile of the measured ranges and |bearings| taken as the sensor's reach.
GEOMETRY_QUANTILE = 0.99
_LOG_2PI = math.log(2.0 * math.pi)
_FAIL = 1e12  # the objective of settings under which the filter fails numerically
_CACHE_SIZE = 4096  # evaluations kept per objective (a few MB)


def check_log(log: RobotLog, until: float | None = None) -> None:
    """Refuse a log the noise cannot be fitted from, with a one-line :class:`DataError`.

    ``until``: the end of the part to fit (default: the whole log).
    """
    if len(log.meas_time) == 0:
        raise DataError(f"robot {log.robot}: no landmark is seen in the measurement log; the "
                        f"noise cannot be fitted without sightings")
    odo = log.odometry
    if np.ptp(odo[:, 1]) == 0.0 and np.ptp(odo[:, 2]) == 0.0:
        raise DataError(f"robot {log.robot}: the odometry is constant (v = {odo[0, 1]:g}, "
                        f"w = {odo[0, 2]:g} throughout); the motion noise is not identifiable")
    end = odo[-1, 0] if until is None else until
    seen = log.meas_landmark[(log.meas_time >= odo[0, 0]) & (log.meas_time < end)]
    # A re-sighting is a sighting of a landmark seen before: sightings minus distinct landmarks.
    resightings = len(seen) - len(np.unique(seen))
    if resightings < MIN_UPDATES:
        raise DataError(f"robot {log.robot}: the log is too short to fit: {resightings} "
                        f"re-sightings of a landmark in the part fitted, need at least "
                        f"{MIN_UPDATES}")


def innovations(log: RobotLog, values: dict, step: float, until: float | None = None,
                kind: str = "inekf", latency: float = 0.0) -> np.ndarray:
    """Run the replay's filter with the noise ``values`` and return its innovation record.

    Parameters
    ----------
    log : RobotLog
    values : dict
        The six :data:`PARAMS` (cross terms may be 0).
    step : float
        Seconds per step the motion coefficients are given for (see the module text).
    until : float, optional
        Keep the sightings recorded before this time (the fitted part; the log's own stamps,
        before the latency moves them); default: the whole log.  Either way only the sightings
        recorded within the odometry's span are kept, and one that the latency moves outside
        it is placed at its first or last stamp.
    kind : {"inekf", "ekf"}
    latency : float
        Seconds by which each sighting's recorded time lags the moment it was taken.

    Returns
    -------
    (R, 5) float64
        Per accepted update: time (the sighting's, on the odometry's clock: its recorded
        stamp less ``latency``, within the odometry's span), NIS, ``log det S``, landmark
        index, and the sighting's recorded stamp (by which the fitted part, its segments and
        the held-out part are cut).

    Raises
    ------
    FloatingPointError
        The filter failed numerically (the caller decides what that means).
    """
    recorded = log.meas_time
    log = with_latency(log, latency)
    log.check()  # its fields may have been edited since it was made
    odo = log.odometry
    t_first, t_last = float(odo[0, 0]), float(odo[-1, 0])
    # The sightings are chosen by their *recorded* stamps, whatever the latency: those recorded
    # within the odometry's span (and before ``until``, the fitted part).  Chosen by the
    # shifted times, a sighting would leave or join the set as the latency moves (at the
    # odometry's first stamp, the part's end, the log's end), and the likelihood would jump
    # there by a whole term: a fit of the latency would stop beside the jump, and a finite
    # difference of the latency would turn it into a spike of its curvature.
    keep = (recorded >= t_first) & (recorded < (t_last if until is None else min(until, t_last)))
    # A chosen sighting that the latency moves outside the odometry's span is placed at its
    # end (the robot where the odometry first or last places it), so that each term is
    # continuous in the latency.
    mt = np.clip(log.meas_time[keep], t_first, np.nextafter(t_last, -np.inf))
    mj, mr, mb = log.meas_landmark[keep], log.meas_range[keep], log.meas_bearing[keep]
    if until is not None:
        # The odometry up to the first stamp after ``end``, which no chosen sighting's shifted
        # time reaches: every one lies inside it (the row before that stamp is in force until
        # it), and little after is replayed.
        end = until - min(latency, 0.0)  # a negative latency moves sightings later
        k = int(np.searchsorted(odo[:, 0], end, side="right"))
        odo = odo[:max(k + 1, 2)]
    N = len(log.landmark_subjects)
    D = 3 + 2 * N
    mu, P = np.zeros(D), np.zeros((D, D))
    slot_of = np.full(N, -1, dtype=np.int64)
    lm_of_slot = np.full(N, -1, dtype=np.int64)
    coef = np.array([values["trans"], values["rot"], values["trans_from_rot"],
                     values["rot_from_trans"], 0.0, 0.0])
    rec = np.empty((len(mt), 5))
    with np.errstate(all="ignore"):
        counts, _ = replay_loop(
            np.ascontiguousarray(odo[:, 0]), np.ascontiguousarray(odo[:, 1]),
            np.ascontiguousarray(odo[:, 2]), np.ascontiguousarray(mt),
            np.ascontiguousarray(mj), np.ascontiguousarray(mr), np.ascontiguousarray(mb),
            mu, P, slot_of, lm_of_slot, np.zeros(1, dtype=np.int64), coef,
            float(values["range_std"]) ** 2, float(values["bearing_std"]) ** 2, np.inf, 0.0, 0.0,
            np.zeros((len(odo), 3)), kind == "inekf", float(step), rec)
    rec = rec[:counts[1]]
    rec[:, 4] = recorded[keep][rec[:, 4].astype(np.int64)]
    if not np.isfinite(rec).all() or not np.isfinite(mu).all():
        raise FloatingPointError("the filter's innovations are not finite")
    return rec


def loglik_terms(rec: np.ndarray) -> np.ndarray:
    """Each update's Gaussian innovation log-likelihood (2 dof), shape (R,)."""
    return -0.5 * (rec[:, 1] + rec[:, 2] + 2.0 * _LOG_2PI)


def nis_band(n: int, dof: int = 2, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean NIS of ``n`` independent ``dof``-dof updates of a
    consistent filter: ``chi2(dof n) / n`` quantiles."""
    a = (1.0 - level) / 2.0
    return (float(stats.chi2.ppf(a, dof * n) / n), float(stats.chi2.ppf(1.0 - a, dof * n) / n))


def sensor_geometry(log: RobotLog, quantile: float = GEOMETRY_QUANTILE) -> dict:
    """The sensor's reach as the log shows it: ``max_range`` (m) and ``fov_deg`` (twice the
    bearing reach), each the ``quantile`` of the measured ranges and |bearings| (a high
    quantile rather than the maximum, so a few misreads do not set them), and ``min_range``
    (m), the ``1 - quantile`` quantile of the ranges: the blind zone nearer than which the
    sensor reports nothing (MRCLAM's cameras: about 1 m)."""
    if len(log.meas_range) == 0:
        raise DataError(f"robot {log.robot}: no landmark is seen in the measurement log")
    r = float(np.quantile(log.meas_range, quantile))
    near = float(np.quantile(log.meas_range, 1.0 - quantile))
    b = float(np.quantile(np.abs(np.angle(np.exp(1j * log.meas_bearing))), quantile))
    return {"max_range": r, "min_range": min(near, 0.5 * r),
            "fov_deg": min(360.0, 2.0 * math.degrees(b)), "quantile": quantile}


# -- the fit -------------------------------------------------------------------------------------

class _Objective:
    """``-log L`` per update over the log of the free coefficients (and the latency itself,
    when ``"latency"`` is among ``free``), with segment weights."""

    def __init__(self, log, step, until, kind, free, fixed, edges, latency=0.0):
        self.log, self.step, self.until, self.kind = log, step, until, kind
        self.free, self.fixed, self.edges = free, fixed, edges
        self.latency = latency  # when not free
        self.weights = np.ones(len(edges) - 1)
        self.evaluations = 0
        self._cache: dict = {}

    def split(self, theta) -> tuple[dict, float]:
        """The six coefficients and the latency at ``theta``."""
        out, latency = dict(self.fixed), self.latency
        for name, t in zip(self.free, theta):
            if name == "latency":
                latency = float(t)
            else:
                out[name] = float(math.exp(t))
        return out, latency

    def values(self, theta) -> dict:
        return self.split(theta)[0]

    def start(self, values: dict, latency: float) -> list[float]:
        """``theta`` of the given coefficients and latency (the optimiser's start)."""
        return [latency if n == "latency" else math.log(values[n]) for n in self.free]

    def segment_logliks(self, theta) -> np.ndarray | None:
        """Per-segment log-likelihood at ``theta`` (None: the filter failed numerically);
        cached, since the optimiser asks again for points it has seen."""
        key = tuple(float(t) for t in theta)
        if key in self._cache:
            return self._cache[key]
        self.evaluations += 1
        values, latency = self.split(theta)
        try:
            rec = innovations(self.log, values, self.step, self.until, self.kind, latency)
        except (FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
            out = None
        else:
            # Segments by the recorded stamps, so that a latency that moves does not carry
            # sightings across the segments' edges.
            seg = np.clip(np.searchsorted(self.edges, rec[:, 4], side="right") - 1,
                          0, len(self.edges) - 2)
            out = np.bincount(seg, weights=loglik_terms(rec), minlength=len(self.edges) - 1)
        if len(self._cache) >= _CACHE_SIZE:
            self._cache.clear()
        self._cache[key] = out
        return out

    def __call__(self, theta) -> float:
        seg = self.segment_logliks(theta)
        if seg is None:
            return _FAIL
        val = -float(self.weights @ seg) / self.scale
        return val if math.isfinite(val) else _FAIL

    scale = 1.0


_LBFGSB = {"eps": 1e-6, "maxiter": 200, "ftol": 1e-12, "gtol": 1e-7}
#: Rounds of the latency's alternation, and how far one round's search of it reaches (s).
_LATENCY_ROUNDS = 4
_LATENCY_REACH = 0.3


def _minimise(obj: _Objective, theta0) -> np.ndarray:
    """The optimum of ``obj`` from ``theta0``: L-BFGS-B over the logarithms of the
    coefficients.  With the latency free, the coefficients (L-BFGS-B, the latency held) and the
    latency (bounded Brent search, the coefficients held) take turns: the likelihood has a kink
    wherever a sighting crosses an odometry time stamp, where a finite-difference gradient in the
    latency misleads the quasi-Newton step."""
    bounds = [LATENCY_BOUNDS if n == "latency" else
              (math.log(BOUNDS[n][0]), math.log(BOUNDS[n][1])) for n in obj.free]
    theta = np.clip(np.asarray(theta0, dtype=float), [b[0] for b in bounds],
                    [b[1] for b in bounds])
    if "latency" not in obj.free:
        res = optimize.minimize(obj, theta, method="L-BFGS-B", bounds=bounds, options=_LBFGSB)
        return np.asarray(res.x, dtype=float)
    i = obj.free.index("latency")
    rest = [k for k in range(len(theta)) if k != i]

    def at(values, k):
        t = theta.copy()
        t[k] = values
        return t

    best = obj(theta)
    for _ in range(_LATENCY_ROUNDS):
        res = optimize.minimize(lambda x: obj(at(x, rest)), theta[rest], method="L-BFGS-B",
                                bounds=[bounds[k] for k in rest], options=_LBFGSB)
        if res.fun <= obj(theta):
            theta[rest] = res.x
        lo = max(LATENCY_BOUNDS[0], theta[i] - _LATENCY_REACH)
        hi = min(LATENCY_BOUNDS[1], theta[i] + _LATENCY_REACH)
        found = optimize.minimize_scalar(lambda x: obj(at(x, i)), bounds=(lo, hi),
                                         method="bounded", options={"xatol": 1e-5})
        if found.fun < obj(theta):
            theta[i] = found.x
        val = obj(theta)
        if best - val <= 1e-12 * max(1.0, abs(best)):
            break
        best = val
    return theta


@dataclass
class NoiseFit:
    """One robot's fitted noise and the evidence for it.

    Attributes
    ----------
    robot : int
    step_s : float
        Seconds per step of the motion coefficients.
    fit_until : float
        Log time (s, the log's clock) where the fitted part ends; the rest is held out.
    fit_fraction : float
    values : dict
        The six :data:`PARAMS`; cross terms 0 when not identified.
    intervals : dict
        name -> (low, high), the 95% interval of kind ``interval`` (None for a cross term not
        identified, and for every name when the kind's estimate of the spread is unavailable:
        no bootstrap replicates, or a curvature that is not an interior maximum's).
    loglik, loglik_spec : float
        Innovation log-likelihood of the fitted part with the fitted values and with
        :data:`SPEC_DEFAULTS` (each in its own replay: the re-sightings are the same).
    updates : int
        Re-sightings in the fitted part.
    cross_terms : dict
        ``identified`` (bool), ``terms`` (those kept), ``lr`` (likelihood-ratio statistic of
        the four-coefficient fit against the two-coefficient one), ``threshold``, ``values``
        (the four-coefficient fit's cross terms).
    heldout : dict
        On the held-out rest: ``updates``, ``mean_nis``, ``band`` (95%), ``inside``,
        ``loglik``, ``loglik_spec``, ``mean_nis_spec``.
    geometry : dict
        :func:`sensor_geometry`.
    bootstrap, segments, evaluations : int
    interval : str
        The kind of the intervals (:data:`INTERVALS`).
    runtime_s : float
    replicates : (B, 7) ndarray
        The bootstrap's estimates: the six :data:`PARAMS`, then the latency.
    latency : float
        The sensor's latency (s) the fit used: fitted, given, or 0.
    latency_interval : (float, float) or None
        Its interval, when it was fitted and kept.
    free : tuple of str
        The fitted parameters of the form chosen that the curvature covers, in the order of
        ``covariance`` (the coefficients' names for their logarithms, ``"latency"`` for the
        latency in seconds); one that ended at its bound is left out (and has no curvature
        interval).
    covariance : (k, k) ndarray or None
        The curvature's covariance of those parameters: of the kind ``interval`` when it is a
        curvature kind, else the sandwich (None with fewer than
        :data:`MIN_SANDWICH_SEGMENTS` segments), and None where the information is not
        positive definite.
    information : (k, k) ndarray or None
        The observed information of those parameters (minus the Hessian of the fitted part's
        ``log L``; None at a bound or where the filter failed): ``inv(information)`` is the
        ``"hessian"`` kind's covariance.
    latency_test : dict
        ``fitted`` (whether it was searched), ``identified``, ``lr`` (likelihood-ratio
        statistic of the form chosen without a latency, refitted with one, against it),
        ``threshold``, ``value`` (the latency of that test's fit), and, when it was searched,
        ``without``: the fit it was tested against, ``{"values", "loglik", "free"}`` (what
        ``latency="none"`` gives, without its intervals).
    """

    robot: int
    step_s: float
    fit_until: float
    fit_fraction: float
    values: dict
    intervals: dict
    loglik: float
    loglik_spec: float
    updates: int
    cross_terms: dict
    heldout: dict
    geometry: dict
    bootstrap: int
    segments: int
    evaluations: int
    runtime_s: float
    kind: str = "inekf"
    replicates: np.ndarray = field(repr=False, default=None)
    latency: float = 0.0
    latency_interval: tuple | None = None
    latency_test: dict = field(default_factory=dict)
    interval: str = "log-normal"
    free: tuple = ()
    covariance: np.ndarray | None = field(repr=False, default=None)
    information: np.ndarray | None = field(repr=False, default=None)

    @property
    def loglik_gain(self) -> float:
        """Log-likelihood gained on the fitted part against SPEC's defaults."""
        return self.loglik - self.loglik_spec

    def summary(self) -> dict:
        """A JSON-ready report."""
        return {"robot": self.robot, "step_s": self.step_s, "fit_until": self.fit_until,
                "fit_fraction": self.fit_fraction, "filter_kind": self.kind,
                "values": dict(self.values),
                "intervals": {k: (None if v is None else [float(v[0]), float(v[1])])
                              for k, v in self.intervals.items()},
                "spec_defaults": dict(SPEC_DEFAULTS),
                "loglik": self.loglik, "loglik_spec": self.loglik_spec,
                "loglik_gain": self.loglik_gain, "updates": self.updates,
                "cross_terms": dict(self.cross_terms), "heldout": dict(self.heldout),
                "geometry": dict(self.geometry), "bootstrap": self.bootstrap,
                "interval": self.interval, "segments": self.segments,
                "evaluations": self.evaluations,
                "runtime_s": self.runtime_s, "latency_s": self.latency,
                "latency_interval": (None if self.latency_interval is None
                                     else [float(x) for x in self.latency_interval]),
                "latency_test": dict(self.latency_test), "free": list(self.free),
                "replicates": {"columns": list(PARAMS) + ["latency"],
                               "rows": [[float(x) for x in row] for row in self.replicates]
                               if self.replicates is not None else []},
                "covariance": (None if self.covariance is None
                               else [[float(x) for x in row] for row in self.covariance]),
                "information": (None if self.information is None
                                else [[float(x) for x in row] for row in self.information])}


def _check_args(step, fit_fraction, segments, bootstrap, interval):
    # The fragment's robot.dt: a step the config refuses would be written and not load.
    if not (isinstance(step, (int, float)) and MIN_DT <= step <= MAX_DT):
        raise ArgumentError("step", f"must be between {MIN_DT:g} and {MAX_DT:g} seconds (the "
                                    f"config's robot.dt), got {step!r}")
    if not 0.1 <= fit_fraction <= 1.0:
        raise ArgumentError("fit_fraction", f"must be between 0.1 and 1, got {fit_fraction!r}")
    if not MIN_SEGMENTS <= segments <= 1000:
        raise ArgumentError("segments", f"must be between {MIN_SEGMENTS} and 1000, got "
                            f"{segments!r}")
    if not 0 <= bootstrap <= 10_000:
        raise ArgumentError("bootstrap", f"must be between 0 and 10000, got {bootstrap!r}")
    if interval not in INTERVALS:
        raise ArgumentError("interval", f"must be {', '.join(INTERVALS)}, got {interval!r}")
    if interval == "sandwich" and segments < MIN_SANDWICH_SEGMENTS:
        raise ArgumentError("segments", f"the sandwich interval needs at least "
                            f"{MIN_SANDWICH_SEGMENTS} segments, got {segments!r}")


def heldout_check(log: RobotLog, values: dict, step: float, split: float,
                  kind: str = "inekf", latency: float = 0.0) -> dict:
    """Run the whole log with ``values`` (and the sensor's ``latency``) and judge the updates
    of the sightings recorded at or after ``split`` (s, the log's own stamps, as
    :func:`innovations` cuts the fitted part: the two parts share no update and miss none):
    ``updates``, ``mean_nis``, 95% ``band``, ``inside``, ``loglik``."""
    rec = innovations(log, values, step, None, kind, latency)
    held = rec[rec[:, 4] >= split]
    n = len(held)
    if n == 0:
        return {"updates": 0, "mean_nis": None, "band": None, "inside": None, "loglik": None}
    lo, hi = nis_band(n)
    m = float(held[:, 1].mean())
    return {"updates": n, "mean_nis": m, "band": [lo, hi], "inside": bool(lo <= m <= hi),
            "loglik": float(loglik_terms(held).sum())}


def replicates_for(bootstrap: int | None, interval: str) -> int:
    """The bootstrap replicates a fit makes: ``bootstrap``, or by default
    :data:`DEFAULT_REPLICATES` for a bootstrap ``interval`` and 0 for a curvature one."""
    if bootstrap is None:
        return DEFAULT_REPLICATES if interval in BOOTSTRAP_INTERVALS else 0
    return bootstrap


def _check_options(log, step, fit_fraction, segments, bootstrap, cross_terms, kind, latency,
                   interval) -> int:
    """:func:`fit_noise`'s arguments and ``log`` checked before any work (raising as it
    does): the bootstrap replicates the fit makes."""
    bootstrap = replicates_for(bootstrap, interval)
    _check_args(step, fit_fraction, segments, bootstrap, interval)
    if cross_terms not in ("auto", "fit", "none"):
        raise ArgumentError("cross_terms", f"must be auto, fit or none, got {cross_terms!r}")
    if kind not in ("inekf", "ekf"):
        raise ArgumentError("kind", f"must be inekf or ekf, got {kind!r}")
    if (latency not in ("auto", "fit", "none") if isinstance(latency, str)
            else isinstance(latency, bool) or not isinstance(latency, (int, float))):
        raise ArgumentError("latency", f"must be auto, fit, none or a number of seconds, got "
                                       f"{latency!r}")
    # Refuses a held latency out of range.
    with_latency(log, 0.0 if isinstance(latency, str) else float(latency))
    check_log(log, _fit_until(log, fit_fraction) if fit_fraction < 1.0 else None)
    return bootstrap


def _fit_until(log, fit_fraction) -> float:
    """The end (s) of the part of ``log`` fitted: its first ``fit_fraction`` of the time."""
    t_start, t_end = float(log.odometry[0, 0]), float(log.odometry[-1, 0])
    return t_start + fit_fraction * (t_end - t_start)


@dataclass
class _Estimate:
    """A robot's fit before its bootstrap: the estimate, what every refit starts from, and what
    the fit's report takes from the work so far.  Plain data, so that it can come back from a
    worker process."""

    options: dict  # step, fit_fraction, segments, bootstrap (the replicates), kind, interval
    until: float
    fit_end: float | None
    edges: np.ndarray
    free: tuple  # the chosen form's free parameters, its fixed ones, latency and scale
    fixed: dict
    latency_held: float
    scale: float
    theta: np.ndarray
    values: dict
    latency: float
    loglik: float
    loglik_spec: float
    cross_terms: dict
    latency_test: dict
    curvature_free: tuple
    covariance: np.ndarray | None
    information: np.ndarray | None
    weights: list  # each replicate's segment weights
    evaluations: int  # of the objectives made so far
    runtime_s: float

    def refit_jobs(self, log, tag=None) -> list[tuple]:
        """The arguments of :func:`_bootstrap_refit` for each replicate of ``log`` (this
        estimate's), ``b`` the replicate's number, or ``(tag, b)``."""
        o = self.options
        return [(b if tag is None else (tag, b), log, o["step"], self.fit_end, o["kind"],
                 self.free, dict(self.fixed), self.edges, self.latency_held, self.scale,
                 self.theta, w) for b, w in enumerate(self.weights)]


def _bootstrap_refit(b, log, step, until, kind, free, fixed, edges, latency, scale, theta,
                     weights, threads=None):
    """Replicate ``b``'s refit from the estimate ``theta`` with its segment ``weights`` (in a
    worker process when :func:`fit_noise` or :func:`fit_noise_robots` has an executor;
    ``threads``, the executor's numba thread count, is not used: the replay runs on one):
    ``(b, its row of the replicates, the evaluations it made, the seconds it took)``."""
    t0 = time.perf_counter()
    obj = _Objective(log, step, until, kind, free, fixed, edges, latency)
    obj.scale, obj.weights = scale, weights
    with threadpool_limits(limits=1, user_api="blas"):  # as fit_noise's own refits
        values, lat = obj.split(_minimise(obj, theta))
    return b, [values[n] for n in PARAMS] + [lat], obj.evaluations, time.perf_counter() - t0


def fit_noise(log: RobotLog, step: float = 0.2, fit_fraction: float = 0.7, segments: int = 100,
              bootstrap: int | None = None, rng: np.random.Generator | None = None,
              cross_terms: str = "auto", kind: str = "inekf",
              latency: str | float = "auto", interval: str = "log-normal",
              callback: ProgressCallback | None = None, executor=None) -> NoiseFit:
    """Fit one robot's motion and sensor noise to its log by maximum innovation likelihood.

    Parameters
    ----------
    log : RobotLog
    step : float
        Seconds per step of the motion coefficients (the simulator's ``robot.dt``).
    fit_fraction : float
        Fit on this first fraction of the log's duration; the rest is held out and judged
        (1: fit on everything, no held-out check).
    segments : int
        Segments of equal duration of the fitted part: the sandwich's blocks of scores, the
        bootstrap's resampling units (at least :data:`MIN_SANDWICH_SEGMENTS` for the sandwich).
    bootstrap : int, optional
        Bootstrap replicates (0: none; the bootstrap intervals then are None).  Default
        :data:`DEFAULT_REPLICATES` for a bootstrap ``interval``, 0 for a curvature one.  Kept
        in ``replicates`` whatever ``interval`` is.
    rng : numpy.random.Generator, optional
        For the bootstrap's segment draws (default: ``default_rng(0)``).
    cross_terms : {"auto", "fit", "none"}
        Fit the four-coefficient form and keep the cross terms only when identified (auto),
        always (fit), or fit the two-coefficient form only (none).
    kind : {"inekf", "ekf"}
    latency : {"auto", "fit", "none"} or float
        The sensor's latency (s; see the module text): fitted and kept only when identified
        (auto), always fitted (fit), 0 (none: the fit of a log whose clocks agree), or held at
        the given number of seconds.
    interval : {"log-normal", "percentile", "sandwich", "hessian"}
        The 95% intervals (see the module text): from the bootstrap's replicates, the
        estimate times ``exp(+-1.96 s)`` with ``s`` their standard deviation in logarithms
        (log-normal), or their 2.5 and 97.5 percentiles; or, without refits, from the
        log-likelihood's curvature, robust to a log that is not the model's (sandwich) or
        assuming it is (hessian).
    callback : ProgressCallback, optional
    executor : optional
        Where the bootstrap's refits run: an executor of :mod:`slampilot.learning.executors`
        (``make_executor(n)``: ``n`` local processes), or None (here, one after another).  The
        fit is the same either way, but for ``evaluations``: refits in workers do not share
        one objective's cache of the points it has seen, so they replay a few more times.
        While it runs, the fit holds this process's BLAS libraries (and each worker's) to one
        thread (``threadpoolctl``), restored after.  Several robots' fits share one executor
        better with :func:`fit_noise_robots`.

    Raises
    ------
    DataError
        A log the noise cannot be fitted from (:func:`check_log`), or a filter that fails with
        every setting tried.
    ArgumentError
        A parameter out of range.
    """
    # One BLAS thread for the whole fit: its linear algebra is on a few short vectors, and
    # OpenBLAS's idle threads spin on the other cores (docs/benchmarks.md: a robot's default fit
    # took 359 CPU-s in 233 s with them, 175 in 185 s without).
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit_noise(log, step, fit_fraction, segments, bootstrap, rng, cross_terms, kind,
                          latency, interval, callback, executor)


def _estimate(log, step, fit_fraction, segments, bootstrap, rng, cross_terms, kind, latency,
              interval, callback) -> tuple[_Estimate, _Objective, list]:
    """A fit up to its bootstrap: ``(the estimate, the objective of the form chosen, every
    objective made)``; the replicates' segment weights are drawn from ``rng``."""
    bootstrap = _check_options(log, step, fit_fraction, segments, bootstrap, cross_terms, kind,
                               latency, interval)
    fit_latency = isinstance(latency, str) and latency != "none"
    held_latency = 0.0 if isinstance(latency, str) else float(latency)
    rng = np.random.default_rng(0) if rng is None else rng
    t_start = float(log.odometry[0, 0])
    until = _fit_until(log, fit_fraction)
    fit_end = until if fit_fraction < 1.0 else None
    t0 = time.perf_counter()
    edges = np.linspace(t_start, until, segments + 1)
    edges[-1] = np.inf

    made: list[_Objective] = []

    def objective(free, at_latency=held_latency):
        fixed = {n: SPEC_DEFAULTS[n] for n in PARAMS if n not in free}
        made.append(_Objective(log, step, fit_end, kind, free, fixed, edges, at_latency))
        return made[-1]

    task = f"fit noise, robot {log.robot}"
    report(callback, task, 0, bootstrap + 2, unit="fit", note="two-coefficient fit")
    # The two-coefficient fit (cross terms exactly 0), then the four-coefficient one from it.
    two = objective(("trans", "rot") + SENSOR)
    two.fixed.update({n: 0.0 for n in CROSS})
    # SPEC's defaults have no latency: they are judged with the log's own times.
    spec_obj = objective(two.free, 0.0)
    spec_obj.fixed.update({n: 0.0 for n in CROSS})
    spec_seg = spec_obj.segment_logliks([math.log(SPEC_DEFAULTS[n]) for n in two.free])
    if spec_seg is None:
        raise DataError(f"robot {log.robot}: numerical failure in the filter with SPEC's "
                        f"default noise")
    two.scale = max(1.0, abs(float(spec_seg.sum())))
    theta2 = _minimise(two, [math.log(_START[n]) for n in two.free])
    seg2 = two.segment_logliks(theta2)
    if seg2 is None:
        raise DataError(f"robot {log.robot}: numerical failure in the filter at every setting "
                        f"tried")
    ll2 = float(seg2.sum())
    cross_threshold = float(stats.chi2.ppf(0.95, 2))

    def choose_cross(two, theta2, ll2, extra):
        """The cross terms chosen on top of the fit ``two`` (of ``extra`` beside the two
        coefficients and the sensor): (objective, theta, log L, the ``cross_terms`` report)."""
        cross = {"identified": False, "lr": None, "threshold": cross_threshold,
                 "values": None, "terms": []}
        if cross_terms == "none":
            return two, theta2, ll2, cross
        report(callback, task, 1, bootstrap + 2, unit="fit", note="four-coefficient fit")
        four = objective(PARAMS + extra)
        four.scale = two.scale
        v2, lat2 = two.split(theta2)
        theta4 = _minimise(four, four.start({**v2, **{n: _START[n] for n in CROSS}}, lat2))
        seg4 = four.segment_logliks(theta4)
        if seg4 is None:
            return two, theta2, ll2, cross
        ll4 = float(seg4.sum())
        v4 = four.values(theta4)
        lr = max(0.0, 2.0 * (ll4 - ll2))
        # A term that ends at its lower bound is not there, whatever the other one does.
        kept = tuple(n for n in CROSS if cross_terms == "fit" or v4[n] > BOUNDS[n][0] * 1.01)
        found = lr > cross["threshold"] and bool(kept)
        cross.update(lr=lr, values={n: v4[n] for n in CROSS}, identified=bool(found),
                     terms=list(kept) if found else [])
        if cross_terms == "fit" or (found and len(kept) == len(CROSS)):
            return four, theta4, ll4, cross
        if not found:
            return two, theta2, ll2, cross
        # Refit with the term that is not there held at exactly 0.
        three = objective(("trans", "rot") + kept + SENSOR + extra)
        three.fixed.update({n: 0.0 for n in CROSS if n not in kept})
        three.scale = two.scale
        theta3 = _minimise(three, three.start(v4, four.split(theta4)[1]))
        seg3 = three.segment_logliks(theta3)
        return three, theta3, (ll4 if seg3 is None else float(seg3.sum())), cross

    chosen, theta, ll_chosen, cross = choose_cross(two, theta2, ll2, ())
    lat_test = {"fitted": bool(fit_latency), "identified": False, "lr": None,
                "threshold": float(stats.chi2.ppf(0.95, 1)), "value": None}
    if fit_latency:
        lat_test["without"] = {"values": chosen.values(theta), "loglik": ll_chosen,
                               "free": list(chosen.free)}
        # The latency added to the form just chosen, from the best point of a grid: kept when
        # its likelihood ratio against none says it is there (or always, with "fit"); then the
        # cross terms are chosen again with it, since each can stand in for the other.
        report(callback, task, 1, bootstrap + 2, unit="fit", note="latency")
        with_lat = objective(chosen.free + ("latency",))
        with_lat.fixed = dict(chosen.fixed)
        with_lat.scale = two.scale
        v0 = chosen.values(theta)
        grid = [with_lat(with_lat.start(v0, lat)) for lat in LATENCY_GRID]
        theta_l = _minimise(with_lat, with_lat.start(v0, LATENCY_GRID[int(np.argmin(grid))]))
        seg_l = with_lat.segment_logliks(theta_l)
        if seg_l is not None:
            lr = max(0.0, 2.0 * (float(seg_l.sum()) - ll_chosen))
            found = lr > lat_test["threshold"]
            lat_found = with_lat.split(theta_l)[1]
            lat_test.update(lr=lr, identified=bool(found), value=lat_found)
            if found or latency == "fit":
                two_l = objective(two.free + ("latency",))
                two_l.fixed = dict(two.fixed)
                two_l.scale = two.scale
                theta2l = _minimise(two_l, two_l.start(two.values(theta2), lat_found))
                seg2l = two_l.segment_logliks(theta2l)
                if seg2l is not None:
                    chosen, theta, ll_chosen, cross = choose_cross(
                        two_l, theta2l, float(seg2l.sum()), ("latency",))
    report(callback, task, 2, bootstrap + 2, unit="fit", note="curvature")
    values, fitted_latency = chosen.split(theta)
    seg_best = chosen.segment_logliks(theta)
    # A parameter at its bound is no interior maximum and its curvature says nothing: the
    # curvature is taken over the others, with it held where it ended (no interval for it).
    def interior(n):
        if n == "latency":
            return (LATENCY_BOUNDS[0] + FD_LATENCY_STEP < fitted_latency
                    < LATENCY_BOUNDS[1] - FD_LATENCY_STEP)
        return (BOUNDS[n][0] * math.exp(FD_LOG_STEP) < values[n]
                < BOUNDS[n][1] * math.exp(-FD_LOG_STEP))

    inside = [i for i, n in enumerate(chosen.free) if interior(n)]
    curv_free = tuple(chosen.free[i] for i in inside)
    full = np.asarray(theta, dtype=float)

    def inner_logliks(sub):
        t = full.copy()
        t[inside] = sub
        return chosen.segment_logliks(t)

    steps = [FD_LATENCY_STEP if n == "latency" else FD_LOG_STEP for n in curv_free]
    curv = curvature(inner_logliks, full[inside], steps) if inside else None
    cov_kind = interval if interval in CURVATURE_INTERVALS else "sandwich"
    covariance = None
    if curv is not None and (cov_kind == "hessian" or segments >= MIN_SANDWICH_SEGMENTS):
        covariance = curvature_covariance(*curv, cov_kind)
    # Every replicate's segment weights first (the same draws as one per refit: nothing else
    # draws from rng), so that the refits may run anywhere and in any order.
    weights = [rng.multinomial(segments, np.full(segments, 1.0 / segments)).astype(float)
               for _ in range(bootstrap)]
    estimate = _Estimate(
        options={"step": step, "fit_fraction": fit_fraction, "segments": segments,
                 "bootstrap": bootstrap, "kind": kind, "interval": interval},
        until=until, fit_end=fit_end, edges=edges, free=chosen.free, fixed=dict(chosen.fixed),
        latency_held=chosen.latency, scale=chosen.scale, theta=full, values=values,
        latency=fitted_latency, loglik=float(seg_best.sum()), loglik_spec=float(spec_seg.sum()),
        cross_terms=cross, latency_test=lat_test, curvature_free=curv_free,
        covariance=covariance, information=None if curv is None else curv[0], weights=weights,
        evaluations=sum(o.evaluations for o in made), runtime_s=time.perf_counter() - t0)
    return estimate, chosen, made


def _fit_noise(log, step, fit_fraction, segments, bootstrap, rng, cross_terms, kind, latency,
               interval, callback, executor) -> NoiseFit:
    """:func:`fit_noise`'s work, with its arguments as given."""
    t0 = time.perf_counter()
    est, chosen, made = _estimate(log, step, fit_fraction, segments, bootstrap, rng,
                                  cross_terms, kind, latency, interval, callback)
    task, n_fits = f"fit noise, robot {log.robot}", est.options["bootstrap"] + 2
    reps = np.empty((len(est.weights), len(PARAMS) + 1))
    refit_evaluations = 0
    if executor is None or len(est.weights) < 2:
        for b, w in enumerate(est.weights):
            chosen.weights = w
            vb, lb = chosen.split(_minimise(chosen, est.theta))
            reps[b] = [vb[n] for n in PARAMS] + [lb]
            report(callback, task, 3 + b, n_fits, unit="fit", note="bootstrap")
        chosen.weights = np.ones(segments)
        # The refits here went through the chosen objective, whose count holds them.
        refit_evaluations = sum(o.evaluations for o in made) - est.evaluations
    else:
        for done, (b, row, n_eval, _) in enumerate(
                executor.map(_bootstrap_refit, est.refit_jobs(log)), 1):
            reps[b] = row
            refit_evaluations += n_eval
            report(callback, task, 2 + done, n_fits, unit="fit", note="bootstrap")
    fit = _finish(log, est, reps, est.evaluations + refit_evaluations,
                  time.perf_counter() - t0)
    report(callback, task, n_fits, n_fits, unit="fit", finished=True)
    return fit


def _finish(log, est: _Estimate, reps: np.ndarray, evaluations: int,
            seconds_before: float) -> NoiseFit:
    """The fit of ``log`` from its estimate and its bootstrap's replicates ``reps``: the
    intervals, the held-out check, the report (its ``runtime_s``: ``seconds_before``, the time
    the estimate and the refits took, and this one's own)."""
    t0 = time.perf_counter()
    o = est.options
    step, kind, interval, fit_fraction = o["step"], o["kind"], o["interval"], o["fit_fraction"]
    values, fitted_latency = est.values, est.latency
    intervals = {n: None for n in PARAMS}
    latency_interval = None
    if interval in CURVATURE_INTERVALS and est.covariance is not None:
        sd = dict(zip(est.curvature_free, np.sqrt(np.diag(est.covariance))))
        for n in PARAMS:
            if n in sd:
                intervals[n] = curvature_interval(values[n], float(sd[n]), bounds=BOUNDS[n])
        if "latency" in sd:
            latency_interval = curvature_interval(fitted_latency, float(sd["latency"]),
                                                  log_scale=False, bounds=LATENCY_BOUNDS)
    elif interval in BOOTSTRAP_INTERVALS and len(reps) > 0:
        for i, n in enumerate(PARAMS):
            if n in est.free:
                intervals[n] = bootstrap_interval(values[n], reps[:, i], interval)
        if "latency" in est.free:
            latency_interval = bootstrap_interval(fitted_latency, reps[:, -1], interval,
                                                  log_scale=False, bounds=LATENCY_BOUNDS)
    heldout: dict = {"updates": 0}
    if fit_fraction < 1.0:
        try:
            heldout = heldout_check(log, values, step, est.until, kind, fitted_latency)
            spec = heldout_check(log, SPEC_DEFAULTS, step, est.until, kind)
            heldout.update(loglik_spec=spec["loglik"], mean_nis_spec=spec["mean_nis"])
        except (FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError):
            raise DataError(f"robot {log.robot}: numerical failure in the filter over the "
                            f"held-out part") from None
    return NoiseFit(robot=log.robot, step_s=float(step), fit_until=est.until,
                    fit_fraction=float(fit_fraction), values=values, intervals=intervals,
                    loglik=est.loglik, loglik_spec=est.loglik_spec,
                    updates=int(len(innovations(log, values, step, est.fit_end, kind,
                                                fitted_latency))),
                    cross_terms=est.cross_terms, heldout=heldout,
                    geometry=sensor_geometry(log), bootstrap=int(o["bootstrap"]),
                    segments=int(o["segments"]), interval=interval,
                    evaluations=int(evaluations),
                    runtime_s=float(seconds_before + time.perf_counter() - t0), kind=kind,
                    replicates=reps, latency=float(fitted_latency),
                    latency_interval=latency_interval, latency_test=est.latency_test,
                    free=est.curvature_free, covariance=est.covariance,
                    information=est.information)


def _estimate_task(placed, rng, options, threads=None):
    """:func:`_estimate` of one robot, ``placed = (its place, its log)``, in a worker process
    (``threads``, the executor's numba thread count, is not used: the replay runs on one):
    ``(its place, the estimate)``."""
    place, log = placed
    with threadpool_limits(limits=1, user_api="blas"):  # as fit_noise's own work
        return place, _estimate(log, rng=rng, callback=None, **options)[0]


def fit_noise_robots(logs: Sequence[RobotLog], rngs: Sequence[np.random.Generator] | None = None,
                     executor=None, callback: ProgressCallback | None = None,
                     **options) -> list[NoiseFit]:
    """Several robots' fits, each that of :func:`fit_noise` with its own ``rng``, with the work
    of all of them shared among an executor's workers.

    Each robot's fit before its bootstrap is one task (the longest logs first); then the
    bootstrap refits of every robot are tasks of one pool, so no worker waits while another
    fits a robot's replicates one after another.

    Parameters
    ----------
    logs : sequence of RobotLog
    rngs : sequence of numpy.random.Generator, optional
        One per log, for its bootstrap's segment draws (default: ``default_rng(0)`` for each,
        as :func:`fit_noise`).
    executor : optional
        An executor of :mod:`slampilot.learning.executors`; None: the robots one after another
        here, with :func:`fit_noise`.
    callback : ProgressCallback, optional
        Told ``"fit noise"``, in fits done of all robots (``bootstrap + 2`` each).
    **options
        :func:`fit_noise`'s other keywords but ``executor``.

    Returns
    -------
    list of NoiseFit
        In the order of ``logs``, each the same as :func:`fit_noise` of its log gives, but for
        ``evaluations`` (refits in workers do not share one objective's cache) and
        ``runtime_s`` (the seconds its parts took, wherever they ran, summed).
    """
    logs = list(logs)
    rngs = [np.random.default_rng(0) for _ in logs] if rngs is None else list(rngs)
    if len(rngs) != len(logs):
        raise ArgumentError("rngs", f"one per log: {len(logs)} logs, got {len(rngs)}")
    options = _with_defaults(options)
    if executor is None:
        return [fit_noise(log, rng=rng, callback=callback, **options)
                for log, rng in zip(logs, rngs)]
    # Every log and option checked here first: a bad one fails before any worker starts on it.
    n_fits = [_check_options(log, **options) + 2 for log in logs]
    total, done = sum(n_fits), 0
    report(callback, "fit noise", 0, total, unit="fit", note="estimates")
    with threadpool_limits(limits=1, user_api="blas"):
        longest_first = sorted(range(len(logs)), key=lambda i: -len(logs[i].odometry))
        estimates = {}
        for place, est in executor.map(_estimate_task, [((i, logs[i]), rngs[i], options)
                                                        for i in longest_first]):
            estimates[place] = est
            done += 2
            report(callback, "fit noise", done, total, unit="fit",
                   note=f"robot {logs[place].robot}: estimate")
        reps = {i: np.empty((len(est.weights), len(PARAMS) + 1)) for i, est in estimates.items()}
        refit = {i: [0, 0.0] for i in estimates}  # evaluations and seconds of each's refits
        jobs = [job for i in longest_first for job in estimates[i].refit_jobs(logs[i], tag=i)]
        for (i, b), row, n_eval, seconds in executor.map(_bootstrap_refit, jobs):
            reps[i][b] = row
            refit[i][0] += n_eval
            refit[i][1] += seconds
            done += 1
            report(callback, "fit noise", done, total, unit="fit", note="bootstrap")
        fits = [_finish(log, estimates[i], reps[i], estimates[i].evaluations + refit[i][0],
                        estimates[i].runtime_s + refit[i][1]) for i, log in enumerate(logs)]
    report(callback, "fit noise", total, total, unit="fit", finished=True)
    return fits


def _with_defaults(options: dict) -> dict:
    """``options`` of :func:`fit_noise` with its defaults for the keys left out."""
    own = ("log", "rng", "callback", "executor")
    known = {n: p.default for n, p in inspect.signature(fit_noise).parameters.items()
             if n not in own}
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ArgumentError(unknown[0], "not an option of fit_noise_robots")
    return {**known, **options}
