"""Noise fitted from the MRCLAM logs (``slampilot.realdata.noisefit``): all five robots.

Needs ``../shared/data/mrclam/MRCLAM_Dataset1`` and skips without it.  The five robots are fitted
once per module (several minutes; the fit without a latency is the one each fit tested its
latency against), and judged by the tests below; they have a file of their own so that a
parallel run (``-n auto --dist loadfile``) can fit them beside the synthetic checks of
``test_noisefit.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slampilot.realdata.mrclam import load_robot
from slampilot.realdata.noisefit import fit_noise, heldout_check, innovations, loglik_terms

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
needs_data = pytest.mark.skipif(
    not (DATA / "Barcodes.dat").exists(),
    reason="MRCLAM data not found at ../shared/data/mrclam/MRCLAM_Dataset1 (beside the repo)")


@pytest.fixture(scope="module")
def mrclam_fits():
    return {r: fit_noise(load_robot(DATA, r), bootstrap=0) for r in (1, 2, 3, 4, 5)}


@needs_data
@pytest.mark.slow
@pytest.mark.parametrize("robot", [1, 2, 3, 4, 5])
def test_mrclam_fit_beats_spec_defaults_on_held_out_data(mrclam_fits, robot):
    """On every robot the fit gains likelihood on the fitted part and on the held-out rest, and
    makes the fitted part consistent (mean NIS 2 at the likelihood's optimum).  (Its held-out
    mean NIS is not always nearer 2 than SPEC's: robot 4's is 1.26 against 2.87.)"""
    fit = mrclam_fits[robot]
    ho = fit.heldout
    assert fit.loglik_gain > 0
    assert ho["loglik"] > ho["loglik_spec"]
    rec = innovations(load_robot(DATA, robot), fit.values, fit.step_s, fit.fit_until,
                      latency=fit.latency)
    assert rec[:, 1].mean() == pytest.approx(2.0, abs=0.05)


@needs_data
@pytest.mark.slow
@pytest.mark.parametrize("robot", [1, 2, 3, 4, 5])
def test_mrclam_sightings_lag_the_odometry(mrclam_fits, robot):
    """Every robot's camera stamps its sightings about 0.2 s late: the latency is identified
    (likelihood ratio in the hundreds or more), and the fit with it predicts the held-out
    updates made while the robot moves better than the fit without it.  (Robot 3's held-out
    part as a whole predicts worse with it, from its longest standstill, where four landmarks
    are sighted hundreds of times from one spot: docs/real-robot.md.)  The fit without it is
    the one the latency was tested against (``latency="none"`` gives the same:
    test_noisefit.py)."""
    fit = mrclam_fits[robot]
    none = fit.latency_test["without"]
    assert fit.latency_test["identified"] and fit.latency_test["lr"] > 100
    assert 0.1 < fit.latency < 0.35
    assert fit.loglik > none["loglik"]
    log = load_robot(DATA, robot)

    def held_out_moving(values, latency):
        rec = innovations(log, values, fit.step_s, latency=latency)
        k = np.searchsorted(log.odometry[:, 0], rec[:, 0], side="right") - 1
        moving = (np.abs(log.odometry[k, 1]) >= 0.01) | (np.abs(log.odometry[k, 2]) >= 0.01)
        return loglik_terms(rec[(rec[:, 4] >= fit.fit_until) & moving]).sum()

    assert held_out_moving(fit.values, fit.latency) > held_out_moving(none["values"], 0.0)
    if robot != 3:
        assert fit.heldout["loglik"] > heldout_check(log, none["values"], fit.step_s,
                                                     fit.fit_until)["loglik"]


@needs_data
@pytest.mark.slow
@pytest.mark.parametrize("robot", [1, 2, 3, 4, 5])
def test_mrclam_badly_wrong_noise_is_outside_the_band(mrclam_fits, robot):
    fit = mrclam_fits[robot]
    log = load_robot(DATA, robot)
    for factor in (0.2, 5.0):
        wrong = {k: v * factor for k, v in fit.values.items()}
        ho = heldout_check(log, wrong, fit.step_s, fit.fit_until, latency=fit.latency)
        assert not ho["inside"], (factor, ho)
