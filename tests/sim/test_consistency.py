"""Monte-Carlo consistency of the filter on the legs the engine really runs.

Hand-controller legs start with a full-rate point turn; with the textbook EKF (and no first look
before moving) the heading noise of that turn, taken before any landmark is in the map, makes
the filter overconfident: its end-of-leg pose NEES averages well above the 3 of a consistent
filter.  The default filter (the right-invariant update, and a first look from the start pose)
must be consistent on the same trials.  The true start pose is drawn from the prior, so the
prior itself is tested too.  Seeds are fixed: the verdicts are deterministic; the statistics
are chosen so that they hold on other seeds too (medians, tail shares and the trials that keep a
landmark in range: a mean over all trials is carried by a handful of them, and 3 of 12 other
seeds put the one-leg hand mean over 4.5 with the filter as it is).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from slampilot.config import Config
from slampilot.models.follower import HAND
from slampilot.models.sensor import RangeBearingSensor
from slampilot.sim import BatchState, LegSimulator, Scenarios

TRIALS = 800
TEXTBOOK = {"kind": "ekf", "sense_at_start": False}
Q95 = chi2.ppf(0.95, 3)  # a consistent filter's pose NEES exceeds it in 5% of trials
Q99 = chi2.ppf(0.99, 3)  # and this in 1%


def _end_of_leg(cfg, action=HAND, seed=20261216):
    m, _ = _legs(cfg, action, seed, legs=1)[0]
    return m


def _legs(cfg, action, seed, legs, trials=TRIALS):
    """(metrics, steps out of sight so far) after each of ``legs`` legs of the same trials."""
    sim = LegSimulator(cfg)
    sensor = RangeBearingSensor.from_config(cfg.sensor)
    sc = Scenarios.sample(cfg, seed, trials, legs)
    state = BatchState.fresh(cfg, sc)
    dark = np.zeros(trials, dtype=np.int64)
    res = []
    for leg in range(legs):
        out = sim.run(state, sc, leg, np.full(trials, action), record=True)
        assert not out.failed.any()
        dark = dark + out.steps_out_of_sight(sc.landmarks, sensor)
        res.append((state.metrics(sc, cfg.world.size), dark.copy()))
    return res


def test_true_start_is_drawn_from_the_prior():
    cfg = Config()
    sc = Scenarios.sample(cfg, 5, 4000, 1)
    z = (sc.start_true - sc.start) / np.asarray(cfg.mdp.initial_pose_std)
    z[:, 2] = (sc.start_true[:, 2] - sc.start[:, 2] + np.pi) % (2 * np.pi) - np.pi
    z[:, 2] /= cfg.mdp.initial_pose_std[2]
    # Each coordinate's squared z averages 1 (chi-square with 4000 dof: +-0.09 at 4.4 sigma).
    assert np.allclose((z ** 2).mean(axis=0), 1.0, atol=0.09)
    state = BatchState.fresh(cfg, sc)
    assert np.array_equal(state.true_pose, sc.start_true)
    assert np.array_equal(state.estimate, sc.start)


def test_textbook_ekf_is_overconfident_on_point_turns():
    m = _end_of_leg(Config().replace(filter=TEXTBOOK))
    hi = chi2.ppf(0.975, 3 * TRIALS) / TRIALS
    assert m["pose_nees"].mean() > 1.5 * hi  # measured 7.4 at 400 trials
    # and the filter believes itself: its trace is below the true squared error it makes
    assert m["pose_uncertainty"].mean() < m["pose_error_sq"].mean()
    assert np.nanmean(m["map_nees"]) > 4.0  # measured 5.4




def _assert_consistent(m, dark, where):
    """The checks the default filter must pass after every leg: the bulk of the pose NEES is
    chi-square(3) (median 2.37), its tails past the 95% and 99% points near 5% and 1%, and the
    map NEES per degree of freedom has the median of a chi-square over the seen landmarks'
    degrees of freedom (0.93 for five landmarks, 1 for many; a sensor std 30% too small gives
    1.4, 30% too large 0.66).  Measured over 10 seeds, hand and the straight spline, legs 1-4 of
    1,500 trials: medians 2.20-2.67, tails 5.4-8.3% and 1.5-3.1%, map medians 0.93-1.03
    (docs/consistency.md, "Over several legs").  Means are not checked: one trial in a thousand
    with a NEES in the thousands (a heading dead-reckoned out of range of every landmark, or a
    landmark passed within centimetres) moves the mean of all by more than the band."""
    e = m["pose_nees"]
    assert 2.0 <= np.median(e) <= 2.8, (where, np.median(e))
    assert (e > Q95).mean() <= 0.10, (where, (e > Q95).mean())
    assert (e > Q99).mean() <= 0.04, (where, (e > Q99).mean())
    assert 0.85 <= np.nanmedian(m["map_nees"]) <= 1.1, (where, np.nanmedian(m["map_nees"]))
    assert (dark == 0).mean() >= 0.5, where  # most trials keep a landmark in range


def test_default_filter_is_consistent_on_point_turns():
    cfg = Config()
    (m, dark), = _legs(cfg, HAND, 20261216, legs=1)
    _assert_consistent(m, dark, "hand, leg 1")
    # The mean over all trials (measured 4.45) is carried by the few trials with no landmark
    # in range at the start, whose heading after a point turn at full rate is a banana no
    # Gaussian holds; it stays well below the textbook filter's (7.4) on the same trials.
    assert m["pose_nees"].mean() < 0.75 * _end_of_leg(cfg.replace(filter=TEXTBOOK))[
        "pose_nees"].mean()
    assert np.nanmean(m["map_nees"]) <= 2.5  # measured 2.3 (textbook: 5.4)


@pytest.mark.parametrize("action", [12, 151], ids=["straight spline", "wide spline"])
def test_default_filter_is_consistent_on_splines(action):
    (m, dark), = _legs(Config(), action, 20261216, legs=1)
    _assert_consistent(m, dark, f"action {action}, leg 1")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [20261216, 99])
@pytest.mark.parametrize("action", [HAND, 12], ids=["hand", "straight spline"])
def test_default_filter_stays_consistent_over_four_legs(action, seed):
    """Legs 2-4 start from filters with a map.  The trials that drove out of range of every
    landmark for a while carry the heavy tail (a heading dead-reckoned through the dark is a
    banana no Gaussian holds), so the mean over all trials grows leg by leg while the bulk and
    the tail shares hold."""
    res = _legs(Config(), action, seed, legs=4, trials=1500)
    for leg, (m, dark) in enumerate(res, start=1):
        _assert_consistent(m, dark, f"action {action}, seed {seed}, leg {leg}")
    m, dark = res[-1]
    e = m["pose_nees"]
    # Where the tail lives: measured 6.7-23.9% past the 95% point among the trials that were
    # out of range of every landmark for a step or more, 4.0-6.8% among the others.
    assert (e[dark > 0] > Q95).mean() > 1.5 * (e[dark == 0] > Q95).mean()


@pytest.mark.slow
@pytest.mark.parametrize("sensor, needle", [(1 / 1.3, "map"), (1.3, "map")])
def test_the_checks_catch_a_sensor_std_30_percent_off(sensor, needle):
    """The power of the checks above: a filter that assumes the sensor's std 30% too small or
    too large fails them (its map NEES median moves to about 1.4 or 0.66)."""
    cfg = Config()
    sim = LegSimulator(cfg)
    sim.params = sim.params._replace(var_range=sim.params.var_range * sensor ** 2,
                                     var_bearing=sim.params.var_bearing * sensor ** 2)
    sc = Scenarios.sample(cfg, 20261216, TRIALS, 1)
    state = BatchState.fresh(cfg, sc)
    out = sim.run(state, sc, 0, np.full(TRIALS, HAND), record=True)
    m = state.metrics(sc, cfg.world.size)
    with pytest.raises(AssertionError, match="leg 1"):
        _assert_consistent(m, out.steps_out_of_sight(
            sc.landmarks, RangeBearingSensor.from_config(cfg.sensor)), "leg 1")
    assert not 0.85 <= np.nanmedian(m["map_nees"]) <= 1.1
