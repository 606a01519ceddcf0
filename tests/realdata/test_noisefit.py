"""Noise fitted from a log (``slampilot.realdata.noisefit``): the likelihood, its units, the fit.

Synthetic logs are simulated here with known noise under the model the fit assumes, so the
fit must recover it.  The fits of the five MRCLAM robots are in ``test_noisefit_mrclam.py``
(a file of their own, so that a parallel run can give them a worker of their own).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slampilot.errors import ArgumentError, DataError
from slampilot.realdata.log import RobotLog, with_latency
from slampilot.realdata import simulated
from slampilot.realdata.fragment import config_fragment
from slampilot.learning.executors import InProcess
from slampilot.realdata.noisefit import (SPEC_DEFAULTS, check_log, fit_noise, fit_noise_robots,
                                         heldout_check, innovations, loglik_terms, nis_band,
                                         sensor_geometry)
from slampilot.realdata.replay import NO_INNOVATIONS, innovation_logdet, replay_loop

TRUE = {"trans": 0.3, "rot": 0.3, "trans_from_rot": 0.0, "rot_from_trans": 0.0,
        "range_std": 0.05, "bearing_std": 0.02}
STEP = 0.2


def simulate_log(seconds: float = 900.0, noise: dict = TRUE, seed: int = 0, dt: float = 0.05,
                 every: int = 10, robot: int = 1, latency: float = 0.0) -> RobotLog:
    """:func:`slampilot.realdata.simulated.simulate_log` from ``seed``, per ``STEP`` s."""
    return simulated.simulate_log(np.random.default_rng(seed), seconds=seconds, noise=noise,
                                  step=STEP, dt=dt, every=every, robot=robot, latency=latency)


@pytest.fixture(scope="module")
def synthetic():
    return simulate_log()


# -- the pieces --------------------------------------------------------------------------------

def test_innovation_logdet_is_that_of_h_p_ht_plus_r():
    rng = np.random.default_rng(1)
    D = 3 + 2 * 3
    A = rng.normal(size=(D, D))
    P = A @ A.T * 0.01
    mu = rng.normal(size=D) * 3
    i = 5
    dx, dy = mu[i] - mu[0], mu[i + 1] - mu[1]
    q = dx * dx + dy * dy
    H = np.zeros((2, D))
    H[0, [0, 1, i, i + 1]] = [-dx / math.sqrt(q), -dy / math.sqrt(q), dx / math.sqrt(q),
                              dy / math.sqrt(q)]
    H[1, [0, 1, 2, i, i + 1]] = [dy / q, -dx / q, -1.0, -dy / q, dx / q]
    S = H @ P @ H.T + np.diag([0.01, 0.0004])
    assert innovation_logdet(mu, P, i, 0.01, 0.0004) == pytest.approx(
        math.log(np.linalg.det(S)), rel=1e-12)


def _pose_var_after(dt: float, noise_step: float) -> np.ndarray:
    """Pose variance after 20 s of a constant arc cut into ``dt`` pieces."""
    t = np.arange(0.0, 20.0 + dt / 2, dt)
    N = 1
    mu, P = np.zeros(5), np.zeros((5, 5))
    none_f, none_i = np.zeros(0), np.zeros(0, dtype=np.int64)
    replay_loop(t, np.full(t.size, 0.2), np.full(t.size, 0.1), none_f, none_i, none_f, none_f,
                mu, P, np.full(N, -1, np.int64), np.full(N, -1, np.int64),
                np.zeros(1, np.int64), np.array([0.3, 0.3, 0.0, 0.0, 0.0, 0.0]), 0.01, 0.01,
                np.inf, 0.0, 0.0, np.zeros((t.size, 3)), True, noise_step, NO_INNOVATIONS)
    return np.diag(P)[:3]


def test_noise_per_fixed_step_does_not_depend_on_how_the_log_is_cut():
    """With ``noise_step`` the heading variance after 20 s is the same for 10 ms and 50 ms
    pieces, and equals that of 0.2 s steps (100 steps of std 0.3 * 0.02 rad); without it, the
    finer log accumulates five times less (the replay's per-log-step convention)."""
    fine, coarse = _pose_var_after(0.01, STEP), _pose_var_after(0.05, STEP)
    assert fine[2] == pytest.approx(100 * (0.3 * 0.1 * STEP) ** 2, rel=1e-9)
    assert coarse[2] == pytest.approx(fine[2], rel=1e-9)
    np.testing.assert_allclose(fine[:2], coarse[:2], rtol=0.02)
    raw_fine, raw_coarse = _pose_var_after(0.01, 0.0), _pose_var_after(0.05, 0.0)
    assert raw_coarse[2] == pytest.approx(5 * raw_fine[2], rel=1e-9)


def test_nis_band_is_the_chi_square_quantiles_of_the_mean():
    lo, hi = nis_band(1000)
    assert lo < 2.0 < hi
    assert hi - lo == pytest.approx(2 * 1.96 * math.sqrt(4 / 1000), rel=0.02)
    rng = np.random.default_rng(2)
    means = rng.chisquare(2, size=(4000, 1000)).mean(axis=1)
    assert np.mean((means >= lo) & (means <= hi)) == pytest.approx(0.95, abs=0.015)


def test_innovation_record_matches_the_replays_nis(synthetic):
    rec = innovations(synthetic, TRUE, STEP)
    assert rec.shape[1] == 5 and len(rec) > 1000
    assert np.all(np.diff(rec[:, 0]) >= 0)
    np.testing.assert_array_equal(rec[:, 4], rec[:, 0])  # no latency: recorded = placed
    assert np.isfinite(loglik_terms(rec)).all()
    # The replay's own NIS sum over the same run.
    N = 15
    D = 3 + 2 * N
    mu, P = np.zeros(D), np.zeros((D, D))
    odo = synthetic.odometry
    counts, nis_sum = replay_loop(
        odo[:, 0].copy(), odo[:, 1].copy(), odo[:, 2].copy(), synthetic.meas_time,
        synthetic.meas_landmark, synthetic.meas_range, synthetic.meas_bearing, mu, P,
        np.full(N, -1, np.int64), np.full(N, -1, np.int64), np.zeros(1, np.int64),
        np.array([0.3, 0.3, 0, 0, 0, 0.0]), 0.05**2, 0.02**2, np.inf, 0.0, 0.0,
        np.zeros((len(odo), 3)), True, STEP, NO_INNOVATIONS)
    assert counts[1] == len(rec)
    assert rec[:, 1].sum() == pytest.approx(nis_sum, rel=1e-12)


# -- the fit -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def synthetic_fit(synthetic):
    return fit_noise(synthetic, step=STEP, bootstrap=8, segments=8, cross_terms="auto",
                     rng=np.random.default_rng(5), interval="log-normal")


def test_fit_recovers_the_noise_that_made_the_log(synthetic, synthetic_fit):
    fit = synthetic_fit
    # Measured off by 10% (trans: the weakest in this log, whose likelihood peaks about 10%
    # above the truth) and at most 1.3% (the others); a 20% bias in any of the three fails.
    for name, rel in (("trans", 0.2), ("rot", 0.05), ("range_std", 0.05), ("bearing_std", 0.05)):
        assert fit.values[name] == pytest.approx(TRUE[name], rel=rel), name
        lo, hi = fit.intervals[name]
        assert lo <= fit.values[name] <= hi and hi / lo < 2.0, (name, lo, hi)
    assert not fit.cross_terms["identified"]  # there are none in this log
    assert fit.values["trans_from_rot"] == 0.0 and fit.values["rot_from_trans"] == 0.0
    assert fit.loglik_gain > 0
    # Nor a latency: it was searched, not found, and the fit is the one without it.
    assert fit.latency_test["fitted"] and not fit.latency_test["identified"]
    assert fit.latency == 0.0 and fit.latency_interval is None
    assert fit.values == fit_noise(synthetic, step=STEP, bootstrap=0, segments=8,
                                   latency="none", interval="hessian").values


@pytest.mark.slow
def test_fit_recovers_a_sensor_latency():
    """Sightings stamped 0.2 s after they were taken: the fit finds the delay, with an interval
    that holds it, and the noise that made the log; without the latency the rotation noise is
    inflated to absorb the bearing errors of readings taken while turning."""
    log = simulate_log(seed=6, latency=0.2)
    fit = fit_noise(log, step=STEP, bootstrap=8, rng=np.random.default_rng(2))
    assert fit.interval == "log-normal" and fit.free[-1] == "latency"
    assert fit.latency_test["identified"] and fit.latency_test["lr"] > 100
    assert fit.latency == pytest.approx(0.2, abs=0.02)
    lo, hi = fit.latency_interval
    assert lo <= 0.2 <= hi and lo <= fit.latency <= hi
    for name in ("trans", "rot", "range_std", "bearing_std"):
        assert fit.values[name] == pytest.approx(TRUE[name], rel=0.1), name
    assert fit.replicates.shape == (8, 7)
    none = fit_noise(log, step=STEP, bootstrap=0, latency="none")
    assert none.latency == 0.0 and not none.latency_test["fitted"]
    # The fit the latency was tested against is that one, to the bit.
    without = fit.latency_test["without"]
    assert without["values"] == none.values and without["loglik"] == none.loglik
    assert without["free"] == list(none.free) and "without" not in none.latency_test
    assert none.values["rot"] > 1.2 * fit.values["rot"]
    assert fit.loglik > none.loglik + 100
    # A latency given is held: the fit at the true one is as good as the fitted one.
    held = fit_noise(log, step=STEP, bootstrap=0, latency=0.2)
    assert held.latency == 0.2 and not held.latency_test["fitted"]
    assert held.loglik == pytest.approx(fit.loglik, abs=5.0)


def test_with_latency_moves_every_sighting_back_and_keeps_the_order(synthetic):
    shifted = with_latency(synthetic, 0.25)
    np.testing.assert_array_equal(shifted.meas_time, synthetic.meas_time - 0.25)
    assert np.all(np.diff(shifted.meas_time) >= 0)
    np.testing.assert_array_equal(shifted.meas_bearing, synthetic.meas_bearing)
    assert with_latency(synthetic, 0.0) is synthetic
    for bad in (float("nan"), float("inf"), 5.5, -6.0, "soon", None):
        with pytest.raises(ArgumentError) as exc:
            with_latency(synthetic, bad)
        assert exc.value.param == "latency"


def test_the_innovations_with_a_latency_are_those_of_the_shifted_log(synthetic):
    """... with the sightings that the latency moves before the odometry's first stamp placed
    at it (the first 0.13 s of sightings; chosen by their recorded stamps, they stay)."""
    a = innovations(synthetic, TRUE, STEP, latency=0.13)
    shifted = with_latency(synthetic, 0.13)
    t0 = synthetic.odometry[0, 0]
    assert np.any(shifted.meas_time < t0)
    b = innovations(_with(shifted, meas_time=np.maximum(shifted.meas_time, t0)), TRUE, STEP)
    np.testing.assert_array_equal(a[:, :4], b[:, :4])
    # the last column: each update's recorded stamp (the placed time plus the latency, but
    # for the sightings placed at the first stamp)
    moved = a[:, 0] > t0
    np.testing.assert_allclose(a[moved, 4], a[moved, 0] + 0.13, rtol=0, atol=1e-9)
    assert np.all(a[~moved, 4] <= t0 + 0.13) and np.all(np.isin(a[:, 4], synthetic.meas_time))
    assert len(innovations(shifted, TRUE, STEP)) < len(a)
    assert not np.array_equal(a, innovations(synthetic, TRUE, STEP))


def test_held_out_nis_is_inside_its_band_with_the_fit_and_outside_with_wrong_noise(
        synthetic, synthetic_fit):
    fit = synthetic_fit
    assert fit.heldout["updates"] > 500
    assert fit.heldout["inside"], fit.heldout
    wrong = dict(fit.values, range_std=fit.values["range_std"] / 5,
                 bearing_std=fit.values["bearing_std"] / 5)
    bad = heldout_check(synthetic, wrong, STEP, fit.fit_until)
    assert not bad["inside"] and bad["mean_nis"] > bad["band"][1]
    big = dict(fit.values, trans=fit.values["trans"] * 10, rot=fit.values["rot"] * 10,
               range_std=fit.values["range_std"] * 5, bearing_std=fit.values["bearing_std"] * 5)
    bad = heldout_check(synthetic, big, STEP, fit.fit_until)
    assert not bad["inside"] and bad["mean_nis"] < bad["band"][0]


def test_loglik_is_highest_near_the_truth(synthetic):
    def ll(values):
        return loglik_terms(innovations(synthetic, values, STEP)).sum()

    at_truth = ll(TRUE)
    for name in ("trans", "rot", "range_std", "bearing_std"):
        # 20-25% either way is already worse (by 7.7 to 1,700 in log-likelihood here)
        for factor in (0.3, 0.8, 1.25, 3.0):
            assert ll(dict(TRUE, **{name: TRUE[name] * factor})) < at_truth, (name, factor)


def test_the_fit_is_deterministic(synthetic):
    short = simulate_log(seconds=300.0, seed=3)
    for kind in ("log-normal", "sandwich"):
        a, b = (fit_noise(short, bootstrap=2, segments=20, rng=np.random.default_rng(9),
                          cross_terms="none", interval=kind) for _ in range(2))
        assert a.values == b.values and a.intervals == b.intervals
        np.testing.assert_array_equal(a.replicates, b.replicates)


def test_cross_terms_are_found_when_the_log_has_them():
    noise = dict(TRUE, rot_from_trans=0.5)
    fit = fit_noise(simulate_log(noise=noise, seed=4), bootstrap=0, cross_terms="auto")
    assert fit.cross_terms["identified"], fit.cross_terms
    assert fit.values["rot_from_trans"] == pytest.approx(0.5, rel=0.35)


def test_config_fragment_loads_and_carries_the_fit(synthetic_fit, tmp_path):
    from slampilot.config import load_config

    path = tmp_path / "noise.toml"
    path.write_text(config_fragment(synthetic_fit, "synthetic", "2026-01-01T00:00:00Z"))
    cfg = load_config(path)
    assert cfg.noise.trans == synthetic_fit.values["trans"]
    assert cfg.sensor.bearing_std == synthetic_fit.values["bearing_std"]
    assert cfg.sensor.max_range == synthetic_fit.geometry["max_range"]
    assert cfg.sensor.min_range == synthetic_fit.geometry["min_range"] > 0
    assert cfg.robot.dt == STEP
    # Everything the fragment does not set keeps its default.
    assert cfg.world.size == 35.0 and cfg.psdp.m1 == 1000
    import tomllib
    prov = tomllib.loads(path.read_text())["provenance"]
    assert prov["dataset"] == "synthetic" and prov["robot"] == 1
    assert prov["loglik_gain"] == pytest.approx(synthetic_fit.loglik_gain)


def test_sensor_geometry_is_the_quantile_of_the_sightings(synthetic):
    g = sensor_geometry(synthetic)
    assert g["max_range"] == pytest.approx(np.quantile(synthetic.meas_range, 0.99))
    assert g["min_range"] == pytest.approx(np.quantile(synthetic.meas_range, 0.01))
    assert 0 < g["min_range"] < g["max_range"]
    assert 300 < g["fov_deg"] <= 360  # the simulated sensor sees all round


# -- bad logs ------------------------------------------------------------------------------------

def _with(log: RobotLog, **changes) -> RobotLog:
    import dataclasses
    return dataclasses.replace(log, **changes)


def test_bad_logs_are_refused(synthetic):
    empty = np.zeros(0)
    with pytest.raises(DataError, match="no landmark is seen"):
        check_log(_with(synthetic, meas_time=empty, meas_landmark=np.zeros(0, np.int64),
                        meas_range=empty, meas_bearing=empty))
    const = synthetic.odometry.copy()
    const[:, 1:] = [0.1, 0.0]
    with pytest.raises(DataError, match="odometry is constant"):
        check_log(_with(synthetic, odometry=const))
    short = _with(synthetic, odometry=synthetic.odometry[:300])
    with pytest.raises(DataError, match="too short to fit"):
        fit_noise(short)


def test_bad_arguments_name_the_parameter(synthetic):
    for kw, param in (({"step": 0.0}, "step"), ({"fit_fraction": 0.0}, "fit_fraction"),
                      ({"segments": 1}, "segments"), ({"bootstrap": -1}, "bootstrap"),
                      ({"cross_terms": "x"}, "cross_terms"), ({"latency": "x"}, "latency"),
                      ({"latency": 7.0}, "latency"), ({"latency": True}, "latency"),
                      ({"latency": float("nan")}, "latency")):
        with pytest.raises(ArgumentError) as exc:
            fit_noise(synthetic, **kw)
        assert exc.value.param == param


class _Recording(InProcess):
    """Runs tasks here, noting each map's function and the robot of each task."""

    def __init__(self):
        super().__init__()
        self.maps = []

    def map(self, fn, args_list):
        args_list = list(args_list)
        robot = (lambda a: a[0][1].robot) if fn.__name__ == "_estimate_task" else (
            lambda a: a[1].robot)
        self.maps.append((fn.__name__, [robot(a) for a in args_list]))
        return super().map(fn, args_list)


def _where_it_ran_aside(fit) -> dict:
    """A fit's report without what depends on where its work ran: its time and the count of
    evaluations (refits elsewhere do not share the estimate's cache)."""
    report = fit.summary()
    del report["runtime_s"], report["evaluations"]
    return report


def test_several_robots_fits_shared_among_workers_are_each_robots_own():
    """fit_noise_robots: every robot's estimate, the longest log first, then all robots' refits
    as tasks of one map; each fit that of fit_noise of its log alone, in the order of the
    logs."""
    logs = [simulate_log(seconds=300.0, seed=3, robot=1),
            simulate_log(seconds=400.0, seed=4, robot=2)]
    options = {"bootstrap": 2, "segments": 20, "cross_terms": "none", "latency": "none"}
    alone = [fit_noise(log, rng=np.random.default_rng(7 + i), **options)
             for i, log in enumerate(logs)]
    ex = _Recording()
    shared = fit_noise_robots(logs, [np.random.default_rng(7 + i) for i in range(2)],
                              executor=ex, **options)
    assert [f.robot for f in shared] == [1, 2]
    assert [_where_it_ran_aside(f) for f in shared] == [_where_it_ran_aside(f) for f in alone]
    assert ex.maps == [("_estimate_task", [2, 1]), ("_bootstrap_refit", [2, 2, 1, 1])]
    assert all(f.evaluations > 0 and f.runtime_s > 0 for f in shared)
    # Without an executor: fit_noise's own fit, here.
    (serial,) = fit_noise_robots(logs[:1], [np.random.default_rng(7)], **options)
    assert serial.summary() | {"runtime_s": 0} == alone[0].summary() | {"runtime_s": 0}


def test_several_robots_logs_and_arguments_are_checked_before_any_task(synthetic):
    class Refusing:
        def map(self, fn, args_list):
            raise AssertionError("a task was given out")

    rng = np.random.default_rng(0)
    with pytest.raises(ArgumentError, match="one per log") as exc:
        fit_noise_robots([synthetic], [rng, rng], executor=Refusing())
    assert exc.value.param == "rngs"
    with pytest.raises(ArgumentError) as exc:
        fit_noise_robots([synthetic], executor=Refusing(), bootstraps=3)
    assert exc.value.param == "bootstraps"
    with pytest.raises(ArgumentError) as exc:
        fit_noise_robots([synthetic], executor=Refusing(), segments=1)
    assert exc.value.param == "segments"
    short = _with(synthetic, odometry=synthetic.odometry[:300], robot=2)
    with pytest.raises(DataError, match="robot 2: the log is too short"):
        fit_noise_robots([synthetic, short], executor=Refusing())


def test_spec_defaults_are_the_configs():
    from slampilot.config import Config

    cfg = Config()
    assert SPEC_DEFAULTS == {"trans": cfg.noise.trans, "rot": cfg.noise.rot,
                             "trans_from_rot": cfg.noise.trans_from_rot,
                             "rot_from_trans": cfg.noise.rot_from_trans,
                             "range_std": cfg.sensor.range_std,
                             "bearing_std": cfg.sensor.bearing_std}


def test_a_full_evaluation_cache_is_emptied_not_lost(monkeypatch):
    """The optimiser's cache is emptied when full; the point just computed is still returned."""
    from slampilot.realdata import noisefit

    monkeypatch.setattr(noisefit, "_CACHE_SIZE", 2)
    short = simulate_log(seconds=300.0, seed=3)
    fit = fit_noise(short, bootstrap=2, segments=4, rng=np.random.default_rng(9),
                    cross_terms="none", interval="log-normal")
    assert fit.evaluations > 10 and np.isfinite(fit.loglik)


def test_a_simulated_log_comes_from_its_generator_alone():
    a = simulated.simulate_log(np.random.default_rng(3), seconds=60.0)
    np.random.seed(1)  # the global generator must not matter
    b = simulated.simulate_log(np.random.default_rng(3), seconds=60.0)
    c = simulated.simulate_log(np.random.default_rng(4), seconds=60.0)
    for name in ("odometry", "meas_time", "meas_landmark", "meas_range", "meas_bearing",
                 "landmarks_true"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.landmarks_true, c.landmarks_true)
    assert a.odometry.shape == (1200, 3) and len(a.meas_time) > 100


def test_the_bootstrap_intervals_are_those_of_the_replicates(synthetic_fit):
    from slampilot.realdata.noisefit import PARAMS, bootstrap_interval

    fit = synthetic_fit
    assert fit.interval == "log-normal"
    for i, n in enumerate(PARAMS):
        if fit.intervals[n] is None:
            continue
        reps = fit.replicates[:, i]
        s = np.std(np.log(reps), ddof=1)
        lo, hi = fit.intervals[n]
        assert lo == pytest.approx(fit.values[n] * np.exp(-1.96 * s), rel=1e-4)
        assert hi == pytest.approx(fit.values[n] * np.exp(1.96 * s), rel=1e-4)
        assert 0 < lo < fit.values[n] < hi  # positive, and around the estimate
        assert bootstrap_interval(fit.values[n], reps, "percentile") == tuple(
            np.percentile(reps, [2.5, 97.5]))


def test_a_latency_interval_stays_within_its_bounds():
    from slampilot.realdata.noisefit import LATENCY_BOUNDS, bootstrap_interval

    lo, hi = bootstrap_interval(0.95, np.array([0.5, 0.9, 1.0, 1.0]), log_scale=False,
                                bounds=LATENCY_BOUNDS)
    assert lo < 0.95 and hi == LATENCY_BOUNDS[1]
    assert bootstrap_interval(-0.2, np.array([-0.2, -0.3, -0.1]), log_scale=False) == \
        pytest.approx((-0.2 - 1.959964 * 0.1, -0.2 + 1.959964 * 0.1), abs=1e-7)


def test_an_unknown_interval_kind_names_the_parameter(synthetic):
    with pytest.raises(ArgumentError, match="interval"):
        fit_noise(synthetic, step=STEP, bootstrap=0, interval="bca")


# -- intervals from the curvature ----------------------------------------------------------------

def _gaussian_segments(x):
    """Per-segment log-likelihood of iid N(mu, exp(log_sigma)^2) data ``x`` (S, n) at
    ``theta = (mu, log_sigma)``; its information and scores are known in closed form."""
    def f(theta):
        mu, s = theta[0], math.exp(theta[1])
        return (-0.5 * ((x - mu) / s) ** 2 - math.log(s) - 0.5 * math.log(2 * math.pi)).sum(1)
    return f


def test_curvature_matches_the_analytic_information_and_scores():
    from slampilot.realdata.noisefit import curvature

    x = np.random.default_rng(4).normal(1.5, 0.7, size=(25, 40))
    mu, s = x.mean(), x.std()  # the maximum-likelihood estimate
    info, scores = curvature(_gaussian_segments(x), [mu, math.log(s)], [1e-3, 1e-3])
    n = x.size
    np.testing.assert_allclose(info, [[n / s**2, 0.0], [0.0, 2.0 * n]], rtol=1e-5, atol=1e-3)
    z = (x - mu) / s
    np.testing.assert_allclose(scores[:, 0], z.sum(1) / s, rtol=1e-6, atol=1e-8)
    # Central differences err by h^2 / 6 times the third derivative: about 3e-5 here.
    np.testing.assert_allclose(scores[:, 1], (z**2 - 1).sum(1), rtol=1e-5, atol=1e-4)
    assert np.abs(scores.sum(0)).max() < 1e-3  # the gradient vanishes at the estimate (to h^2)
    assert curvature(lambda t: None, [0.0], [1e-3]) is None


def test_the_sandwich_is_the_information_where_the_scores_agree_with_it():
    from slampilot.realdata.intervals import newey_west_lags
    from slampilot.realdata.noisefit import curvature_covariance

    rng = np.random.default_rng(8)
    info = np.array([[4.0, 1.0], [1.0, 3.0]])
    # Centred scores whose sum of squares times S / (S - 1) is exactly the information.
    g = rng.normal(size=(50, 2))
    g -= g.mean(0)
    w = np.linalg.cholesky(g.T @ g * 50 / 49)
    g = g @ np.linalg.inv(w).T @ np.linalg.cholesky(info).T
    hess = curvature_covariance(info, g, "hessian")
    np.testing.assert_allclose(hess, np.linalg.inv(info), rtol=1e-12)
    np.testing.assert_allclose(curvature_covariance(info, g, "sandwich", lags=0), hess,
                               rtol=1e-10)
    # Newey-West: lag l's products weighted 1 - l / (L + 1), on top of lag 0's.
    one = curvature_covariance(info, g, "sandwich", lags=1)
    c = g[1:].T @ g[:-1]
    meat = (g.T @ g + 0.5 * (c + c.T)) * 50 / 49
    np.testing.assert_allclose(one, np.linalg.inv(info) @ meat @ np.linalg.inv(info),
                               rtol=1e-10)
    assert newey_west_lags(100) == 4 and newey_west_lags(20) == 2
    # Scores that repeat from segment to segment (a drift) widen it; no maximum, no covariance.
    drift = np.repeat(g[:10], 5, axis=0)
    assert curvature_covariance(info, drift, "sandwich")[0, 0] > \
        1.5 * curvature_covariance(info, drift, "sandwich", lags=0)[0, 0]
    assert curvature_covariance(-info, g) is None


def test_curvature_intervals_are_those_of_the_covariance(synthetic):
    """The sandwich interval: the estimate times exp(+-1.96 sd) from the covariance of
    the free parameters' logarithms.  The log follows the model, so the sandwich and the
    information alone agree (to the scatter of 100 segments' scores) and the truth lies within
    a few of their sd; the estimates do not depend on the interval kind."""
    from slampilot.realdata.noisefit import PARAMS, curvature_covariance

    fit = fit_noise(synthetic, step=STEP, interval="sandwich")
    assert fit.interval == "sandwich" and fit.segments == 100 and fit.bootstrap == 0
    assert fit.free == ("trans", "rot", "range_std", "bearing_std")
    cov = fit.covariance
    np.testing.assert_array_equal(cov, cov.T)
    assert np.linalg.eigvalsh(cov).min() > 0
    hess = fit_noise(synthetic, step=STEP, interval="hessian")
    assert hess.values == fit.values
    np.testing.assert_allclose(hess.covariance, np.linalg.inv(fit.information), rtol=1e-10)
    ratio = np.sqrt(np.diag(cov) / np.diag(hess.covariance))
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    for f in (fit, hess):
        sd = np.sqrt(np.diag(f.covariance))
        for i, n in enumerate(f.free):
            lo, hi = f.intervals[n]
            assert lo == pytest.approx(f.values[n] * math.exp(-1.959964 * sd[i]), rel=1e-6)
            assert hi == pytest.approx(f.values[n] * math.exp(1.959964 * sd[i]), rel=1e-6)
            # A 95% interval misses the truth in one log of 20 (this log's translation noise
            # lies 2.1 sd off; benchmarks/noise_fit_coverage.py counts over 40 logs): 3 sd.
            assert abs(math.log(f.values[n] / TRUE[n])) < 3 * sd[i], (f.interval, n)
        assert all(f.intervals[n] is None for n in PARAMS if n not in f.free)
    summary = fit.summary()
    assert summary["free"] == list(fit.free) and len(summary["covariance"]) == 4
    np.testing.assert_allclose(curvature_covariance(fit.information, np.zeros((100, 4)),
                                                    "hessian"), hess.covariance, rtol=1e-10)


def test_the_sandwich_needs_enough_segments(synthetic):
    with pytest.raises(ArgumentError, match="at least 20 segments") as exc:
        fit_noise(synthetic, step=STEP, segments=8, interval="sandwich")
    assert exc.value.param == "segments"
    fit_noise(synthetic, step=STEP, segments=8, interval="hessian", cross_terms="none",
              latency="none")  # the information alone needs no segments


def test_a_parameter_at_its_bound_leaves_the_others_their_curvature_intervals():
    """Fitted with both cross terms (``cross_terms="fit"``) where the log has none, a term
    ends at its lower bound: it gets no interval and is left out of the curvature, the others
    keep theirs."""
    from slampilot.realdata.noisefit import BOUNDS, curvature_interval

    log = simulated.simulate_log(np.random.default_rng(1), seconds=300.0)
    fit = fit_noise(log, cross_terms="fit", latency="none", interval="sandwich")
    at_bound = [n for n in ("trans_from_rot", "rot_from_trans")
                if fit.values[n] <= BOUNDS[n][0] * 1.01]
    assert at_bound, fit.values  # the case this test is about
    for n in at_bound:
        assert n not in fit.free and fit.intervals[n] is None
    assert {"trans", "rot", "range_std", "bearing_std"} <= set(fit.free)
    assert fit.covariance.shape == (len(fit.free), len(fit.free))
    for n in fit.free:
        lo, hi = fit.intervals[n]
        assert lo < fit.values[n] < hi
    # A nearly flat likelihood gives the bounds, not an overflow.
    assert curvature_interval(0.01, 400.0, bounds=BOUNDS["trans"]) == BOUNDS["trans"]


def test_the_latency_sandwich_does_not_depend_on_where_the_segments_end():
    """Segments are cut by the sightings' recorded stamps, and the fitted part ends by them:
    a finite-difference step of the latency then moves no sighting across a segment's edge or
    the part's end, so the latency's sandwich interval is about the same for 97 segments as
    for 100 (cut by the shifted times, 97 gave one 19 times as wide)."""
    log = simulate_log(seconds=300.0, seed=6, latency=0.2)
    sds = []
    for segments in (97, 100):
        fit = fit_noise(log, step=STEP, segments=segments, latency="fit", cross_terms="none",
                        interval="sandwich")
        assert fit.free[-1] == "latency"
        sds.append(math.sqrt(fit.covariance[-1, -1]))
        lo, hi = fit.latency_interval
        assert lo < fit.latency < hi
    assert 0.67 < sds[0] / sds[1] < 1.5, sds


def test_a_jittered_log_has_irregular_stamps_and_the_same_noise_model():
    """``jitter`` spreads the odometry periods over ``dt (1 +- jitter)`` and
    ``between_stamps`` takes the sightings between them; without either the log keeps every
    draw it had (no extra draw), and a jitter outside [0, 1) is refused."""
    plain = simulated.simulate_log(np.random.default_rng(5), seconds=60.0)
    zero = simulated.simulate_log(np.random.default_rng(5), seconds=60.0, jitter=0.0)
    np.testing.assert_array_equal(plain.odometry, zero.odometry)
    np.testing.assert_array_equal(plain.meas_range, zero.meas_range)
    log = simulated.simulate_log(np.random.default_rng(5), seconds=60.0, jitter=0.3,
                                 latency=0.23)
    periods = np.diff(log.odometry[:, 0])
    assert 0.035 <= periods.min() < 0.04 and 0.06 < periods.max() <= 0.065
    assert abs(periods.mean() - 0.05) < 0.002
    # each sighting is stamped the latency after an odometry row's time
    rows = np.searchsorted(log.odometry[:, 0], log.meas_time - 0.23 - 1e-9)
    np.testing.assert_allclose(log.odometry[rows, 0] + 0.23, log.meas_time, atol=1e-9)
    # between the stamps: each batch (after the first) taken strictly inside the period
    # before its row, its ranges those of a pose between the rows'
    off = simulated.simulate_log(np.random.default_rng(5), seconds=60.0, jitter=0.3,
                                 latency=0.23, between_stamps=True)
    np.testing.assert_array_equal(off.odometry, log.odometry)
    taken = np.unique(off.meas_time - 0.23)[1:]
    row = np.searchsorted(off.odometry[:, 0], taken)
    assert np.all((off.odometry[row - 1, 0] < taken) & (taken < off.odometry[row, 0]))
    assert np.all(row % 10 == 0)
    assert np.median(np.abs(np.sort(off.meas_range) - np.sort(log.meas_range))) < 0.05
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="jitter"):
            simulated.simulate_log(np.random.default_rng(5), seconds=60.0, jitter=bad)


@pytest.mark.parametrize("lat", [0.0, 0.23])
def test_the_fitted_and_held_out_parts_share_no_update_and_miss_none(lat):
    """Both parts are cut by the sightings' recorded stamps, and the fitted part replays the
    odometry past its last sighting: the updates of the fitted part (``innovations(...,
    until)``) and of the held-out check add up to the whole log's.  (Cut by the shifted
    times, the sightings recorded within the latency after the split fell in neither; with
    the fitted part's odometry ending at the last stamp before the split, so did those taken
    after that stamp.)"""
    log = simulated.simulate_log(np.random.default_rng(7), seconds=200.0, jitter=0.3,
                                 latency=lat, between_stamps=True)
    mid = float(log.meas_time[len(log.meas_time) // 2])
    if lat:  # a split just after a batch of sightings was taken and before it is recorded
        split = mid - 0.1
        assert np.any((log.meas_time >= split) & (log.meas_time < split + lat))
    else:  # a split just after a batch, which lies between two odometry stamps
        split = mid + 0.001
        assert not np.any((log.odometry[:, 0] > mid) & (log.odometry[:, 0] < split))
    whole = innovations(log, TRUE, STEP, None, latency=lat)
    fitted = innovations(log, TRUE, STEP, split, latency=lat)
    held = heldout_check(log, TRUE, STEP, split, latency=lat)
    assert len(fitted) + held["updates"] == len(whole)
    np.testing.assert_array_equal(fitted, whole[:len(fitted)])


def test_the_fit_objective_is_continuous_in_the_latency():
    """The sightings in the objective are chosen by their recorded stamps, and one the latency
    moves before the odometry's first stamp is placed there: no sighting joins or leaves the
    fitted part as the latency moves.  Here the first sightings are taken at the first
    odometry stamp and recorded 0.23 s later, so a latency past 0.23 moved them before it
    (chosen by the shifted times, 4 updates left the part there and its log-likelihood
    dropped by 15, beside a maximum the fit then stopped at)."""
    lat = 0.23
    log = simulated.simulate_log(np.random.default_rng(11), seconds=200.0, jitter=0.3,
                                 latency=lat)
    until = float(log.odometry[0, 0] + 0.7 * (log.odometry[-1, 0] - log.odometry[0, 0]))
    grid = np.arange(0.20, 0.26, 0.002)
    recs = [innovations(log, TRUE, STEP, until, latency=x) for x in grid]
    assert len({len(r) for r in recs}) == 1
    ll = np.array([loglik_terms(r).sum() for r in recs])
    assert np.max(np.abs(np.diff(ll))) < 3.0, np.diff(ll)
    # and the whole log's (fit on everything) likewise, at both ends
    ends = [innovations(log, TRUE, STEP, None, latency=x) for x in (-0.3, -0.1, 0.1, 0.3)]
    assert len({len(r) for r in ends}) == 1


def test_a_pose_within_a_step_has_the_models_share_of_its_variance():
    """A sighting taken at share f of a step sees the robot off the commanded motion by f of
    the step's variance (the fit's model), not f^2 (on the line between the rows alone)."""
    rng = np.random.default_rng(0)
    n, f, sd = 20000, 0.3, (0.02, 0.01)
    prev = np.array([1.0, 2.0, 0.4])
    step = np.array([0.1, 0.05])  # commanded translation and rotation
    dev = np.empty((n, 2))
    for i in range(n):
        e = rng.normal(0.0, sd)
        pose = prev + np.array([(step[0] + e[0]) * math.cos(prev[2]),
                                (step[0] + e[0]) * math.sin(prev[2]), step[1] + e[1]])
        seen = simulated.pose_within_step(prev, pose, f, sd, rng.normal(0.0, 1.0, 2))
        along = (seen[:2] - prev[:2]) @ [math.cos(prev[2]), math.sin(prev[2])]
        dev[i] = along - f * step[0], seen[2] - prev[2] - f * step[1]
    assert np.all(np.abs(dev.mean(axis=0)) < 4 * np.array(sd) / math.sqrt(n)), dev.mean(axis=0)
    np.testing.assert_allclose(dev.var(axis=0) / (f * np.square(sd)), 1.0, atol=0.05)
