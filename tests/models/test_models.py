"""Motion and sensor models, angle helpers and the evaluation metrics.

Jacobians are checked against central finite differences in which the difference of an angle
component is wrapped, so a check near the +-pi seam compares the right thing.
"""

from __future__ import annotations

import numpy as np
import pytest
from _numdiff import fd_jacobian
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from slampilot.errors import SlampilotError
from slampilot.models import metrics, motion
from slampilot.models.geometry import to_robot_frame, wrap, wrap_angle
from slampilot.models.motion import OdometryModel, propagate
from slampilot.models.sensor import (
    RangeBearingSensor,
    inverse,
    inverse_jacobians,
    measurement_jacobian,
)

PI = np.pi


# -- helpers ------------------------------------------------------------------------------------


def expected_one(pose, lm):
    return RangeBearingSensor().expected(pose, np.asarray(lm, dtype=float)[None])[0]


# Poses that put the heading on or next to the +-pi seam, where an unwrapped difference is 2 pi.
SEAM_POSES = [np.array([0.3, -1.2, PI - 1e-7]), np.array([2.0, 1.0, -PI + 1e-7]),
              np.array([-4.0, 3.0, PI]), np.array([1.0, 1.0, 0.7]), np.array([0.0, 0.0, -2.5])]


# -- angles ---------------------------------------------------------------------------------------

finite_angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=400, deadline=None)
@given(finite_angles)
@example(np.nextafter(-PI, -np.inf))  # (a + pi) % 2pi rounds up to 2pi here
@example(-PI)
@example(PI)
@example(3 * PI)
@example(-1e-300)
def test_wrap_angle_range_idempotent_and_congruent(a):
    w = float(wrap_angle(a))
    assert -PI <= w < PI
    assert float(wrap_angle(w)) == w  # idempotent
    # same angle modulo 2 pi (tolerance scales with |a|: a + pi loses ulps for large a)
    k = np.round((a - w) / (2 * PI))
    assert abs(a - w - 2 * PI * k) <= 1e-9 + 4e-16 * abs(a)
    # the compiled scalar form agrees bit for bit
    assert wrap(a) == w


def test_wrap_angle_vectorised_keeps_shape():
    a = np.array([[0.0, PI, -PI], [4 * PI + 0.5, -7.0, 1e3]])
    w = wrap_angle(a)
    assert w.shape == a.shape
    np.testing.assert_allclose(w, [[0.0, -PI, -PI], [0.5, -7.0 + 2 * PI, 1e3 - 159 * 2 * PI]],
                               atol=1e-12)


coords = st.floats(min_value=-50, max_value=50, allow_nan=False)
headings = st.floats(min_value=-4 * PI, max_value=4 * PI, allow_nan=False)
ranges = st.floats(min_value=1e-3, max_value=100.0, allow_nan=False)
bearings = st.floats(min_value=-PI, max_value=PI, allow_nan=False, exclude_max=True)


@settings(max_examples=300, deadline=None)
@given(coords, coords, headings, st.lists(st.tuples(coords, coords), min_size=1, max_size=5))
def test_to_robot_frame_round_trip(x, y, th, pts):
    pose = np.array([x, y, th])
    pts = np.array(pts, dtype=float)
    local = to_robot_frame(pose, pts)
    assert local.shape == pts.shape
    c, s = np.cos(th), np.sin(th)
    back = pose[:2] + local @ np.array([[c, s], [-s, c]])  # R(th) @ local
    np.testing.assert_allclose(back, pts, atol=1e-9)
    # distances are preserved and the bearing of a local point is the sensor's bearing
    np.testing.assert_allclose(np.hypot(*local.T), np.hypot(*(pts - pose[:2]).T), atol=1e-9)
    far = np.hypot(*local.T) > 1e-3
    z = RangeBearingSensor().expected(pose, pts)
    d = wrap_angle(np.arctan2(local[far, 1], local[far, 0]) - z[far, 1])
    np.testing.assert_allclose(d, 0.0, atol=1e-7)


def test_to_robot_frame_known_values_and_batch():
    # robot at (1, 2) facing +y: a point 3 m further along +y is straight ahead
    np.testing.assert_allclose(to_robot_frame([1.0, 2.0, PI / 2], [[1.0, 5.0], [0.0, 2.0]]),
                               [[3.0, 0.0], [0.0, 1.0]], atol=1e-12)
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, PI / 2]])
    pts = np.array([[[1.0, 0.0]], [[1.0, 5.0]]])
    np.testing.assert_allclose(to_robot_frame(poses, pts), [[[1.0, 0.0]], [[3.0, 0.0]]],
                               atol=1e-12)


# -- sensor -----------------------------------------------------------------------------------

@settings(max_examples=300, deadline=None)
@given(coords, coords, headings, ranges, bearings)
def test_inverse_sensor_round_trips(x, y, th, r, b):
    pose = np.array([x, y, th])
    sen = RangeBearingSensor()
    # expected(inverse(z)) == z, bearing compared modulo 2 pi
    lm = inverse(pose, np.array([r, b]))
    z = sen.expected(pose, lm[None])[0]
    assert abs(z[0] - r) <= 1e-9 * (1 + r)
    assert abs(wrap_angle(z[1] - b)) <= 1e-8
    assert -PI <= z[1] < PI
    # inverse(expected(lm)) == lm for a landmark at range > 1e-3
    lm2 = pose[:2] + r * np.array([np.cos(b + 0.3), np.sin(b + 0.3)])
    assume(np.hypot(*(lm2 - pose[:2])) > 1e-3)
    z2 = sen.expected(pose, lm2[None])[0]
    np.testing.assert_allclose(inverse(pose, z2), lm2, atol=1e-9)


def test_expected_known_values():
    sen = RangeBearingSensor()
    z = sen.expected([1.0, 1.0, PI / 2], [[1.0, 4.0], [-1.0, 1.0], [1.0, -1.0]])
    np.testing.assert_allclose(z, [[3.0, 0.0], [2.0, PI / 2], [2.0, -PI]], atol=1e-12)


def test_visible_respects_range_and_fov():
    sen = RangeBearingSensor(max_range=5.0, fov_deg=90.0)
    lms = np.array([[4.0, 0.0], [6.0, 0.0], [3.0, 2.9], [3.0, 3.1], [-1.0, 0.0]])
    np.testing.assert_array_equal(sen.visible([0.0, 0.0, 0.0], lms),
                                  [True, False, True, False, False])
    # nearer than min_range is not measured (a camera's blind zone); min_range itself is
    near = RangeBearingSensor(max_range=5.0, min_range=1.0)
    lms = np.array([[0.5, 0.0], [0.0, -1.0], [2.0, 0.0]])
    np.testing.assert_array_equal(near.visible([0.0, 0.0, 0.0], lms), [False, True, True])
    assert not near.any_visible(np.zeros(3), lms[:1])


@pytest.mark.parametrize("fov", [90.0, 360.0])
def test_any_visible_is_visible_batched(fov):
    """Over random poses and worlds, each pose's answer is ``visible(...).any()``."""
    sen = RangeBearingSensor(max_range=5.0, fov_deg=fov, min_range=0.5)
    rng = np.random.default_rng(3)
    poses = np.concatenate([rng.uniform(-6, 6, (4, 7, 2)), rng.uniform(-PI, PI, (4, 7, 1))], -1)
    lms = rng.uniform(-8, 8, (4, 6, 2))
    got = sen.any_visible(poses, lms[:, None])
    assert got.shape == (4, 7) and 0 < got.sum() < got.size
    for b in range(4):
        for k in range(7):
            assert got[b, k] == sen.visible(poses[b, k], lms[b]).any()
    with pytest.raises(SlampilotError, match="expected poses"):
        sen.any_visible(poses[..., :2], lms)


def test_measure_adds_scaled_noise_and_wraps():
    sen = RangeBearingSensor(range_std=0.1, bearing_std=0.02)
    lm = np.array([[-5.0, 1e-3]])  # bearing just below pi
    z = sen.measure([0.0, 0.0, 0.0], lm, np.array([[2.0, 1.0]]))
    assert z[0, 0] == pytest.approx(np.hypot(5.0, 1e-3) + 0.2)
    assert -PI <= z[0, 1] < 0  # pushed across the seam, wrapped
    assert z[0, 1] == pytest.approx(wrap_angle(np.arctan2(1e-3, -5.0) + 0.02))


@pytest.mark.parametrize("pose", SEAM_POSES)
@pytest.mark.parametrize("lm", [(5.0, 1.0), (-3.0, 1e-4), (-3.0, -1e-4), (0.5, -7.0)])
def test_measurement_jacobian_matches_finite_differences(pose, lm):
    lm = np.array(lm)
    Hp, Hl = measurement_jacobian(pose, lm)
    assert Hp.shape == (2, 3) and Hl.shape == (2, 2)
    Hp_fd = fd_jacobian(lambda p: expected_one(p, lm), pose, angle_out=(1,))
    Hl_fd = fd_jacobian(lambda m: expected_one(pose, m), lm, angle_out=(1,))
    np.testing.assert_allclose(Hp, Hp_fd, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(Hl, Hl_fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("pose", SEAM_POSES)
@pytest.mark.parametrize("z", [(3.0, 0.2), (0.7, PI - 1e-7), (12.0, -PI), (5.0, -1.9)])
def test_inverse_jacobians_match_finite_differences(pose, z):
    z = np.array(z)
    Gp, Gz = inverse_jacobians(pose, z)
    assert Gp.shape == (2, 3) and Gz.shape == (2, 2)
    np.testing.assert_allclose(Gp, fd_jacobian(lambda p: inverse(p, z), pose), rtol=1e-6,
                               atol=1e-7)
    np.testing.assert_allclose(Gz, fd_jacobian(lambda q: inverse(pose, q), z), rtol=1e-6,
                               atol=1e-7)


# -- motion -------------------------------------------------------------------------------------

@pytest.mark.parametrize("pose", SEAM_POSES)
@pytest.mark.parametrize("u", [(0.2, 0.0), (0.35, -0.4), (-0.1, 0.05), (0.0, 1.3)])
def test_motion_jacobians_match_finite_differences(pose, u):
    u = np.array(u)
    G, V = motion.jacobians(pose, u)
    assert G.shape == (3, 3) and V.shape == (3, 2)
    G_fd = fd_jacobian(lambda p: propagate(p, u), pose, angle_out=(2,))
    V_fd = fd_jacobian(lambda q: propagate(pose, q), u, angle_out=(2,))
    np.testing.assert_allclose(G, G_fd, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(V, V_fd, rtol=1e-6, atol=1e-7)


def test_propagate_known_values_and_wrap():
    np.testing.assert_allclose(propagate([1.0, 2.0, PI / 2], [3.0, 0.5]),
                               [1.0, 5.0, PI / 2 + 0.5], atol=1e-12)
    # move first, then turn: the heading used for the translation is the old one
    np.testing.assert_allclose(propagate([0.0, 0.0, 0.0], [1.0, PI / 2]), [1.0, 0.0, PI / 2],
                               atol=1e-12)
    out = propagate([0.0, 0.0, PI - 0.1], [0.0, 0.3])
    assert out[2] == pytest.approx(-PI + 0.2)
    batch = propagate(np.zeros((4, 3)), np.tile([1.0, 0.1], (4, 1)))
    assert batch.shape == (4, 3)


MODEL = OdometryModel(trans=0.08, rot=0.15, trans_from_rot=0.03, rot_from_trans=0.02,
                      trans_bias=0.04, rot_bias=-0.05)


def test_model_mean_and_std_formulas():
    u = np.array([[0.3, -0.2], [-0.4, 0.1], [0.0, 0.0]])
    np.testing.assert_allclose(MODEL.mean(u), u * [1.04, 0.95])
    st_ = 0.08 * np.abs(u[:, 0]) + 0.03 * np.abs(u[:, 1])
    sr_ = 0.15 * np.abs(u[:, 1]) + 0.02 * np.abs(u[:, 0])
    np.testing.assert_allclose(MODEL.std(u), np.stack([st_, sr_], -1))
    np.testing.assert_array_equal(MODEL.as_array(), [0.08, 0.15, 0.03, 0.02, 0.04, -0.05])
    np.testing.assert_allclose(motion.motion_mean_std(0.3, -0.2, MODEL.as_array()),
                               [0.3 * 1.04, -0.2 * 0.95, st_[0], sr_[0]])


def test_model_from_config_scales_noise_not_bias():
    from slampilot.config import NoiseConfig
    noise = NoiseConfig(trans=0.1, rot=0.2, trans_from_rot=0.3, rot_from_trans=0.4,
                        trans_bias=0.05, rot_bias=-0.1)
    m = OdometryModel.from_config(noise, scale=2.0)
    assert (m.trans, m.rot, m.trans_from_rot, m.rot_from_trans) == pytest.approx((0.2, 0.4, 0.6,
                                                                                 0.8))
    assert (m.trans_bias, m.rot_bias) == (0.05, -0.1)


@pytest.mark.parametrize("u", [(0.2, 0.1), (0.25, -0.3), (-0.15, 0.02)])
def test_sampled_increments_match_mean_and_std(u):
    """Empirical mean / std of ``sample`` over many draws equal the four-coefficient model with
    bias, computed here by hand (not through ``std``)."""
    u = np.array(u)
    n = 200_000
    eps = np.random.default_rng(20240601).standard_normal((n, 2))
    x = MODEL.sample(u, eps)
    mean = u * [1.04, 0.95]
    std = np.array([0.08 * abs(u[0]) + 0.03 * abs(u[1]), 0.15 * abs(u[1]) + 0.02 * abs(u[0])])
    se_mean = std / np.sqrt(n)
    np.testing.assert_array_less(np.abs(x.mean(0) - mean), 5 * se_mean)
    emp = np.cov(x.T)
    np.testing.assert_array_less(np.abs(np.sqrt(np.diag(emp)) / std - 1), 5 / np.sqrt(2 * n))
    assert abs(emp[0, 1]) / (std[0] * std[1]) < 5 / np.sqrt(n)  # independent components


@pytest.mark.parametrize("pose", [np.array([1.0, -2.0, 0.4]), np.array([0.0, 0.0, PI - 0.01])])
@pytest.mark.parametrize("u", [(0.2, 0.1), (0.1, -0.05)])
def test_propagated_pose_covariance_matches_first_order(pose, u):
    """Monte-Carlo pose distribution after one noisy step versus V diag(std^2) V^T around the
    mean propagation (the covariance the filter adds in ``predict``)."""
    u = np.array(u)
    n = 200_000
    eps = np.random.default_rng(7).standard_normal((n, 2))
    poses = propagate(np.broadcast_to(pose, (n, 3)), MODEL.sample(u, eps))
    m = MODEL.mean(u)
    centre = propagate(pose, m)
    d = poses - centre
    d[:, 2] = wrap_angle(d[:, 2])
    _, V = motion.jacobians(pose, m)
    std = MODEL.std(u)
    Q = V @ np.diag(std**2) @ V.T
    assert np.all(np.abs(d.mean(0)) <= 5 * np.sqrt(np.diag(Q) / n) + 1e-12)
    C = np.cov(d.T)
    # Q has rank 2: compare in (along-track, cross-track, heading) coordinates
    c, s = np.cos(pose[2]), np.sin(pose[2])
    T = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    Ct, Qt = T @ C @ T.T, T @ Q @ T.T
    np.testing.assert_allclose(Qt[1], 0.0, atol=1e-15)
    sideways = -s * d[:, 0] + c * d[:, 1]
    assert np.abs(sideways).max() <= 1e-12  # no sideways noise in a move-then-turn step
    k = [0, 2]
    rel = np.abs(np.diag(Ct)[k] / np.diag(Qt)[k] - 1)
    assert np.all(rel < 5 * np.sqrt(2 / n))
    assert abs(Ct[0, 2]) / np.sqrt(Qt[0, 0] * Qt[2, 2]) < 5 / np.sqrt(n)


# -- evaluation metrics ------------------------------------------------------------------------

def _landmark_cov(n, rng):
    D = 3 + 2 * n
    A = rng.standard_normal((D, D))
    return A @ A.T / D


def test_pose_trace_is_trace_of_pose_block():
    rng = np.random.default_rng(1)
    C = _landmark_cov(4, rng)
    assert metrics.pose_trace(C[None])[0] == pytest.approx(C[0, 0] + C[1, 1] + C[2, 2])
    assert metrics.pose_trace(np.diag([1.0, 2.0, 3.0, 100.0, 100.0])[None])[0] == 6.0


def _slot_ordered(C, n_seen):
    """``C`` as the engine holds it after ``n_seen`` landmarks: unused slots exactly zero."""
    P = C.copy()
    k = 3 + 2 * n_seen
    P[k:, :] = 0.0
    P[:, k:] = 0.0
    return P


def test_map_uncertainty_counts_unseen_at_uniform_prior():
    rng = np.random.default_rng(2)
    n, W = 5, 35.0
    n_seen = 3
    P = _slot_ordered(_landmark_cov(n, rng), n_seen)
    want = sum(P[3 + 2 * s, 3 + 2 * s] + P[4 + 2 * s, 4 + 2 * s] for s in range(n_seen))
    want += (n - n_seen) * (2 * W**2 / 12)
    assert metrics.map_uncertainty(P[None], np.array([n - n_seen]), W)[0] == pytest.approx(want)
    assert metrics.unseen_landmark_trace(W) == pytest.approx(2 * W**2 / 12)
    # pose block and off-diagonal entries do not count
    P2 = P.copy()
    P2[:3, :3] += 50.0
    P2[3, 4] += 7.0
    assert metrics.map_uncertainty(P2[None], np.array([n - n_seen]), W)[0] == pytest.approx(want)
    # nothing seen: every landmark at 2 W^2 / 12
    assert metrics.map_uncertainty(np.zeros((1, 3 + 2 * n, 3 + 2 * n)), np.array([n]), 12.0)[0] \
        == pytest.approx(n * 2 * 144 / 12)


def test_map_sse_counts_unseen_at_w2_over_6():
    W = 20.0
    true = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    est = np.array([[1.5, 2.0], [np.nan, np.nan], [5.0, 3.0]])
    seen = np.array([True, False, True])
    assert metrics.map_sse(est[None], true[None], seen[None], W)[0] == \
        pytest.approx(0.25 + W**2 / 6 + 9.0)
    assert metrics.map_sse(true[None], true[None], np.ones((1, 3), bool), W)[0] == 0.0


# -- waypoint sampling is bounded (reliability issue, case 2) --------------------------------------

def test_sample_waypoints_gives_up_with_a_config_error(monkeypatch):
    from slampilot.errors import ConfigError
    from slampilot.models import world

    monkeypatch.setattr(world, "MAX_TRIES", 2000)
    rng = np.random.default_rng(0)
    # From the centre of a 10 m world nothing 9 to 9.5 m away lies inside it.
    with pytest.raises(ConfigError, match=r"mdp\.min_leg.*world\.size"):
        world.sample_waypoints(rng, (5.0, 5.0, 0.0), 1, 9.0, 9.5, 10.0)
    # A spacing that fits is placed, with the same draws as the unbounded loop.
    wps = world.sample_waypoints(np.random.default_rng(1), (5.0, 5.0, 0.0), 3, 6.0, 7.0, 10.0)
    rng, prev, expected = np.random.default_rng(1), np.array([5.0, 5.0]), []
    for _ in range(3):
        while True:
            d, a = rng.uniform(6.0, 7.0), rng.uniform(-np.pi, np.pi)
            p = prev + d * np.array([np.cos(a), np.sin(a)])
            if 0.0 <= p[0] <= 10.0 and 0.0 <= p[1] <= 10.0:
                break
        expected.append(p)
        prev = p
    np.testing.assert_array_equal(wps, np.array(expected))
