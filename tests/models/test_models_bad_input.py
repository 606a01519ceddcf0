"""What the models' public functions refuse: shapes they broadcast into other inputs, counts
taken from floats or bools, and matrices that are not covariances.  Before, a pose of [5.0]
was the pose (5, 5, 5), True was action 1, -3 unseen landmarks lowered the map uncertainty,
a seen mask of one entry covered every landmark and the log-determinant of -I was 0."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config
from slampilot.errors import InputError, SlampilotError
from slampilot.models.metrics import map_nees, map_sse, map_uncertainty, uncertainty
from slampilot.models.splines import ActionSet, coefficients

POSE, WP, PARAMS = np.array([1.0, 2.0, 0.3]), np.array([8.0, 5.0]), np.array([1.0, 0.2, 1.0])


@pytest.mark.parametrize("args, needle", [
    (([5.0], WP, PARAMS), r"pose must have shape \(..., 3\), got \(1,\)"),
    ((0.0, WP, PARAMS), r"pose must have shape \(..., 3\), got \(\)"),
    ((POSE, [1.0], PARAMS), r"waypoint must have shape \(..., 2\), got \(1,\)"),
    ((POSE, WP, [0.5]), r"params must have shape \(..., 3\), got \(1,\)"),
    ((POSE, WP, [np.nan, 0.0, 1.0]), "params must be finite"),
    (([np.nan, 0.0, 0.0], WP, PARAMS), "pose must be finite"),  # was "zero-length leg"
    ((np.zeros((2, 3)), np.zeros((3, 2)) + 5, PARAMS), "do not broadcast"),
])
def test_coefficients_refuses_what_it_broadcast(args, needle):
    with pytest.raises(SlampilotError, match=needle):
        coefficients(*args)


def test_coefficients_still_broadcasts_its_leading_axes():
    c = coefficients(np.tile(POSE, (4, 1)), WP, PARAMS)
    assert c.shape == (4, 2, 4)
    np.testing.assert_array_equal(c[2], coefficients(POSE, WP, PARAMS))


def test_action_indices_are_whole_numbers():
    actions = ActionSet.from_config(Config().actions)
    for bad in (True, 1.7, "1", -1, len(actions)):
        with pytest.raises(SlampilotError, match="out of range 0..159"):
            actions.check_index(bad)
    with pytest.raises(SlampilotError, match="action index 0.5"):
        actions.describe(0.5)
    assert actions.check_index(np.int64(3)) == 3


def test_map_metrics_refuse_impossible_counts_and_masks():
    P = np.zeros((1, 5, 5))
    for bad in (np.array([-3]), np.array([1.5]), np.array([True])):
        with pytest.raises(InputError, match="n_unseen must be counts >= 0"):
            map_uncertainty(P, bad, 35.0)
    with pytest.raises(InputError, match="world_size must be finite and > 0"):
        map_uncertainty(P, np.array([1]), float("nan"))
    est, truth = np.zeros((1, 4, 2)), np.ones((1, 4, 2))
    with pytest.raises(InputError, match=r"seen \(B, N\), got .* and \(1,\)"):
        map_sse(est, truth, np.array([True]), 35.0)  # before: broadcast over all four
    assert map_sse(est, truth, np.ones((1, 4), dtype=bool), 35.0)[0] == 8.0


def test_uncertainty_of_what_is_not_a_pose_covariance():
    with pytest.raises(InputError, match=r"pose_cov must have shape \(..., 3, 3\), got \(2, 3\)"):
        uncertainty("trace", np.zeros((2, 3)))
    assert np.isnan(uncertainty("logdet", -np.eye(3)))  # before: 0.0
    assert uncertainty("logdet", 2.0 * np.eye(3)) == pytest.approx(3 * np.log(2.0))
    both = uncertainty("logdet", np.stack([np.eye(3), -np.eye(3)]))
    assert both[0] == 0.0 and np.isnan(both[1])


def test_features_refuse_no_waypoints_and_shapes_that_do_not_broadcast():
    from slampilot.errors import ArgumentError
    from slampilot.models.features import features

    with pytest.raises(ArgumentError, match=r"at least one waypoint \(k >= 1\)"):
        features(POSE, np.zeros((0, 2)))  # before: a reshape ValueError
    with pytest.raises(ArgumentError, match="does not broadcast"):
        features(np.zeros((2, 3)), np.zeros((3, 1, 2)))


@pytest.mark.parametrize("kw, needle", [
    (dict(spacing=0.0), "spacing must be finite and > 0, got 0.0"),  # before: OverflowError
    (dict(spacing=float("nan")), "spacing must be finite and > 0, got nan"),
    (dict(spacing=True), "spacing must be finite and > 0, got True"),
    (dict(spacing=1e-300), "more than 1,000,000 points"),  # before: "maximum size exceeded"
    (dict(resolution=0), "resolution must be a whole number >= 2, got 0"),
    (dict(coef=np.zeros((3, 4))), r"coef must be finite \(2, 4\), got \(3, 4\)"),
])
def test_sample_arclength_refuses_what_it_cannot_sample(kw, needle):
    from slampilot.models.splines import sample_arclength

    args = dict(coef=coefficients(POSE, WP, PARAMS), spacing=0.5)
    args.update(kw)
    with pytest.raises(SlampilotError, match=needle):
        sample_arclength(**args)


def test_evaluate_refuses_coefficients_of_other_dimensions():
    from slampilot.models.splines import derivative, evaluate

    with pytest.raises(SlampilotError, match=r"coef must have shape \(..., 2, 4\), got \(3, 4\)"):
        evaluate(np.zeros((3, 4)), np.linspace(0, 1, 5))  # before: three-dimensional points
    with pytest.raises(SlampilotError, match=r"t must have shape \(M,\), got \(2, 2\)"):
        derivative(np.zeros((2, 4)), np.zeros((2, 2)))
    pts = evaluate(coefficients(POSE, WP, PARAMS), np.array([0.0, 1.0]))
    np.testing.assert_allclose(pts, [POSE[:2], WP], atol=1e-12)


def test_pose_nees_of_a_singular_covariance_is_nan_and_shapes_are_checked():
    from slampilot.models.metrics import pose_nees

    P = np.stack([np.eye(3), np.zeros((3, 3))])
    e = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    out = pose_nees(e, np.zeros((2, 3)), P)  # before: LinAlgError for the whole batch
    assert out[0] == 1.0 and np.isnan(out[1])
    with pytest.raises(InputError, match="pose_nees: expected true poses"):
        pose_nees(np.zeros(3), np.zeros(3), np.eye(3))


def test_an_action_set_of_scalars_empty_or_nan_fields_is_refused():
    for kw in (dict(m0=1.0), dict(m0=()), dict(delta=(float("nan"),)), dict(m1=(True,))):
        args = dict(m0=(1.0,), delta=(0.0,), m1=(1.0,))
        args.update(kw)
        with pytest.raises(SlampilotError, match="must be a non-empty sequence of finite"):
            ActionSet(**args)


def test_pose_metrics_and_frames_refuse_shapes_they_indexed_past():
    """Before: an IndexError inside NumPy, or (for points (..., 1)) a broadcast into (x, x)."""
    from slampilot.models.geometry import to_robot_frame
    from slampilot.models.metrics import map_trace, pose_errors, pose_trace

    for f in (pose_trace, map_trace):
        with pytest.raises(InputError, match=r"expected covariances \(B, D, D\) with D >= 3"):
            f(np.eye(3))
    with pytest.raises(InputError, match=r"pose_errors: expected poses \(B, 3\)"):
        pose_errors(np.zeros(3), np.zeros(3))
    with pytest.raises(InputError, match=r"to_robot_frame: expected a pose \(..., 3\)"):
        to_robot_frame(POSE, np.zeros((4, 1)))
    assert pose_trace(np.eye(5)[None] * 2.0)[0] == 6.0
    np.testing.assert_allclose(to_robot_frame(np.zeros(3), [[1.0, 2.0]]), [[1.0, 2.0]])


def _filters(B=2, N=3):
    """B slot-ordered filters of N landmarks, landmark j in slot j, all seen."""
    D = 3 + 2 * N
    mu = np.zeros((B, D))
    P = np.tile(np.eye(D), (B, 1, 1))
    slot_of = np.tile(np.arange(N), (B, 1))
    return mu, P, slot_of, np.ones((B, N, 2))


@pytest.mark.parametrize("change, needle", [
    (lambda a: (a[0], a[1], a[2][:1], a[3]), r"slot_of \(B, N\)"),
    (lambda a: (a[0], a[1], a[2][:, :2], a[3]), r"landmarks \(B, N, 2\)"),
    (lambda a: (a[0][0], a[1], a[2], a[3]), r"means \(B, D\)"),
    (lambda a: (a[0], a[1][:, :5], a[2], a[3]), r"covariances \(B, D, D\)"),
    (lambda a: (a[0], a[1], a[2].astype(float), a[3]), "slot_of must hold whole slots"),
    (lambda a: (a[0], a[1], a[2] + 1, a[3]), r"a slot below 3, got values in \[1, 3\]"),
    (lambda a: (a[0], a[1], a[2] - 2, a[3]), r"-1 \(unseen\) or a slot below 3"),
])
def test_map_nees_refuses_slots_it_indexed_past(change, needle):
    """Before: an IndexError in the fancy indexing, or (a float slot_of) no NEES at all."""
    with pytest.raises(InputError, match=needle):
        map_nees(*change(_filters()))


def test_map_nees_of_a_singular_map_block_is_nan_for_that_filter_alone():
    mu, P, slot_of, lm = _filters()
    P[1, 3:, 3:] = 0.0  # was a LinAlgError for the whole batch
    got = map_nees(mu, P, slot_of, lm)
    assert np.isnan(got[1]) and got[0] == pytest.approx(1.0)
    slot_of[0] = -1  # a filter that has seen nothing still has no NEES
    assert np.isnan(map_nees(mu, P, slot_of, lm)).all()
