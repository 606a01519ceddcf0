"""Cubic-spline actions (paper eqs. 2-4) and the decision-state features."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slampilot.config import ActionsConfig
from slampilot.errors import SlampilotError
from slampilot.models import splines
from slampilot.models.features import features
from slampilot.models.geometry import wrap_angle

PI = np.pi
ACTIONS = splines.ActionSet.from_config(ActionsConfig())
PARAMS = ACTIONS.params


@st.composite
def legs(draw, actions="any"):
    """(pose, waypoint, params): a pose, a waypoint 0.5..30 m away in any direction and one of
    the default actions (``actions="default"``), continuous parameters, or either ("any")."""
    x = draw(st.floats(-20, 20))
    y = draw(st.floats(-20, 20))
    th = draw(st.floats(-PI, PI))
    L = draw(st.floats(0.5, 30))
    a = draw(st.floats(-PI, PI))
    if actions == "default" or actions == "any" and draw(st.booleans()):
        params = PARAMS[draw(st.integers(0, len(PARAMS) - 1))]
    else:
        params = np.array([draw(st.floats(0.1, 3.0)), draw(st.floats(-PI, PI)),
                           draw(st.floats(0.1, 3.0))])
    pose = np.array([x, y, th])
    wp = pose[:2] + L * np.array([np.cos(a), np.sin(a)])
    return pose, wp, params


@settings(max_examples=300, deadline=None)
@given(legs())
def test_spline_end_points_and_end_tangents(leg):
    pose, wp, params = leg
    coef = splines.coefficients(pose, wp, params)
    assert coef.shape == (2, 4)
    L = np.hypot(*(wp - pose[:2]))
    ends = splines.evaluate(coef, [0.0, 1.0])
    np.testing.assert_allclose(ends[0], pose[:2], atol=1e-9)
    np.testing.assert_allclose(ends[1], wp, atol=1e-9)
    d = splines.derivative(coef, [0.0, 1.0])
    # leaves along the heading (eq. 4): parallel, same direction, magnitude m0 L
    h = np.array([np.cos(pose[2]), np.sin(pose[2])])
    assert abs(d[0, 0] * h[1] - d[0, 1] * h[0]) <= 1e-9 * L
    assert d[0] @ h > 0
    assert np.hypot(*d[0]) == pytest.approx(params[0] * L, rel=1e-9)
    # arrives with heading bearing + delta, magnitude m1 L
    bearing = np.arctan2(wp[1] - pose[1], wp[0] - pose[0])
    assert abs(wrap_angle(np.arctan2(d[1, 1], d[1, 0]) - (bearing + params[1]))) <= 1e-9
    assert np.hypot(*d[1]) == pytest.approx(params[2] * L, rel=1e-9)


def _polyline_length(coef, m=20001):
    pts = splines.evaluate(coef, np.linspace(0.0, 1.0, m))
    return np.hypot(*np.diff(pts, axis=-2).T).sum()


@settings(max_examples=150, deadline=None)
@given(legs(actions="default"))
def test_length_agrees_with_fine_polyline(leg):
    pose, wp, params = leg
    coef = splines.coefficients(pose, wp, params)
    # 32-point Gauss-Legendre on |r'(t)|; its worst case over the default actions (speed dipping
    # towards a cusp) is ~2e-3 relative
    assert splines.length(coef) == pytest.approx(_polyline_length(coef), rel=5e-3)
    assert splines.length(coef) >= np.hypot(*(wp - pose[:2])) * (1 - 1e-9)


@pytest.mark.parametrize("m0, delta, m1, rel_heading", [(1.0, 0.0, 1.0, 0.0),
                                                        (0.5, 0.5, 1.5, -0.8),
                                                        (1.5, -PI / 2, 0.5, 1.2),
                                                        (2.0, PI / 4, 1.0, PI / 2)])
def test_length_of_smooth_splines_is_accurate(m0, delta, m1, rel_heading):
    pose = np.array([2.0, -1.0, 0.3 + rel_heading])
    wp = pose[:2] + 9.0 * np.array([np.cos(0.3), np.sin(0.3)])
    coef = splines.coefficients(pose, wp, [m0, delta, m1])
    assert splines.length(coef) == pytest.approx(_polyline_length(coef, 200001), rel=1e-7)


def test_batched_coefficients_and_length_match_one_at_a_time():
    pose = np.array([1.0, 2.0, -0.4])
    wp = np.array([9.0, 5.0])
    C = splines.coefficients(pose, wp, PARAMS)
    assert C.shape == (len(PARAMS), 2, 4)
    lengths = splines.length(C)
    for k in [0, 17, 80, 159]:
        np.testing.assert_allclose(C[k], splines.coefficients(pose, wp, PARAMS[k]), atol=1e-12)
        assert lengths[k] == pytest.approx(splines.length(C[k]))


@pytest.mark.parametrize("m0, m1", [(0.25, 0.25), (1.0, 1.0), (2.0, 0.5)])
def test_straight_spline_has_zero_curvature(m0, m1):
    pose = np.array([1.0, 1.0, np.arctan2(4.0, 3.0)])  # heading straight at the waypoint
    wp = np.array([4.0, 5.0])
    coef = splines.coefficients(pose, wp, [m0, 0.0, m1])
    t = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(splines.curvature(coef, t), 0.0, atol=1e-9)
    # every point is on the segment
    pts = splines.evaluate(coef, t)
    cross = (pts[:, 0] - 1.0) * 4.0 - (pts[:, 1] - 1.0) * 3.0
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    assert splines.length(coef) == pytest.approx(5.0, rel=1e-9)


def test_curvature_matches_finite_differences_of_the_curve():
    pose = np.array([0.0, 0.0, 0.0])
    coef = splines.coefficients(pose, [6.0, 4.0], [1.0, PI / 3, 1.0])
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-4
    p = [splines.evaluate(coef, t + k * h) for k in (-1, 0, 1)]
    d1 = (p[2] - p[0]) / (2 * h)
    d2 = (p[2] - 2 * p[1] + p[0]) / h**2
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3
    np.testing.assert_allclose(splines.curvature(coef, t), kappa, rtol=1e-4, atol=1e-6)
    assert splines.curvature(coef, [0.0])[0] > 0  # a left turn towards (6, 4)


@settings(max_examples=100, deadline=None)
@given(legs(), st.integers(2, 200))
def test_compiled_polyline_matches_evaluate(leg, M):
    pose, wp, params = leg
    out = np.empty((M, 2))
    total = splines.spline_polyline(pose[0], pose[1], pose[2], wp[0], wp[1], params[0],
                                    params[1], params[2], out)
    coef = splines.coefficients(pose, wp, params)
    want = splines.evaluate(coef, np.linspace(0.0, 1.0, M))
    np.testing.assert_allclose(out, want, rtol=0, atol=1e-9 * (1 + np.abs(want).max()))
    assert total == pytest.approx(np.hypot(*np.diff(want, axis=0).T).sum(), rel=1e-9, abs=1e-9)


def test_zero_length_leg_raises():
    pose = np.array([3.0, 4.0, 0.5])
    with pytest.raises(SlampilotError):
        splines.coefficients(pose, pose[:2], PARAMS[0])
    with pytest.raises(SlampilotError):  # one bad leg in a batch is enough
        splines.coefficients(np.stack([pose, pose]), np.array([[5.0, 5.0], [3.0, 4.0]]),
                             PARAMS[:2])


def test_sample_arclength_is_evenly_spaced_and_closed():
    coef = splines.coefficients([0.0, 0.0, 0.0], [8.0, 3.0], [1.0, PI / 2, 1.0])
    pts, s = splines.sample_arclength(coef, 0.25)
    np.testing.assert_allclose(pts[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pts[-1], [8.0, 3.0], atol=1e-9)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert gaps.max() <= 0.25 * 1.01 and gaps.min() >= 0.2
    assert s[-1] == pytest.approx(splines.length(coef), rel=1e-4)


def test_default_action_set():
    assert len(ACTIONS) == 160 == len(PARAMS)
    assert PARAMS.shape == (160, 3)
    # m1 fastest, then delta, then m0
    np.testing.assert_allclose(PARAMS[0], [0.25, np.deg2rad(-135.0), 0.25])
    np.testing.assert_allclose(PARAMS[1], [0.25, np.deg2rad(-135.0), 0.5])
    np.testing.assert_allclose(PARAMS[4], [0.25, np.deg2rad(-90.0), 0.25])
    np.testing.assert_allclose(PARAMS[32], [0.5, np.deg2rad(-135.0), 0.25])
    np.testing.assert_allclose(PARAMS[159], [2.0, np.pi, 2.0])
    assert len({tuple(p) for p in PARAMS}) == 160
    assert ACTIONS.check_index(0) == 0 and ACTIONS.check_index(159) == 159
    for bad in (-1, 160, 1000):
        with pytest.raises(SlampilotError):
            ACTIONS.check_index(bad)
    assert "m0=0.25L" in ACTIONS.describe(0)


def test_features_are_range_cos_sin_in_robot_frame():
    pose = np.array([1.0, 1.0, PI / 2])
    wps = np.array([[1.0, 4.0], [-1.0, 1.0]])
    np.testing.assert_allclose(features(pose, wps), [3.0, 1.0, 0.0, 2.0, 0.0, 1.0], atol=1e-12)
    batch = features(np.stack([pose, pose]), np.stack([wps, wps]))
    assert batch.shape == (2, 6)
