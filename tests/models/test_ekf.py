"""The compiled EKF-SLAM kernels: implied Jacobians, agreement with the Joseph-form reference,
long-run numerical health and Monte-Carlo consistency (NEES / NIS)."""

from __future__ import annotations

import numpy as np
import pytest
from _numdiff import fd_jacobian
from scipy.stats import chi2

from slampilot.models.ekf import (
    EKFSLAM,
    ekf_observe,
    ekf_predict,
    landmark_order_index,
    to_landmark_order,
)
from slampilot.models.geometry import wrap_angle
from slampilot.models.motion import OdometryModel, propagate
from slampilot.models.reference import ReferenceEKF
from slampilot.models.sensor import RangeBearingSensor, inverse

PI = np.pi


def random_spd(rng, n, scale=1e-2):
    A = rng.standard_normal((n, n))
    P = scale * (A @ A.T / n + 0.1 * np.eye(n))
    return 0.5 * (P + P.T)


MODEL = OdometryModel(trans=0.08, rot=0.15, trans_from_rot=0.03, rot_from_trans=0.02,
                      trans_bias=0.04, rot_bias=-0.05)
SENSOR = RangeBearingSensor(max_range=10.0, range_std=0.1, bearing_std=0.02)


def expected_one(pose, lm):
    return SENSOR.expected(pose, np.asarray(lm, dtype=float)[None])[0]


# -- kernel Jacobians --------------------------------------------------------------------------

@pytest.mark.parametrize("theta", [0.4, PI - 1e-3, -PI + 1e-3, -2.0])
@pytest.mark.parametrize("u", [(0.3, 0.1), (0.2, -0.25), (-0.1, 0.0), (0.0, 0.6)])
@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_predict_kernel_is_G_P_Gt_plus_V_M_Vt(theta, u, scale):
    rng = np.random.default_rng(11)
    N, n_seen = 4, 3
    D, n = 3 + 2 * N, 3 + 2 * n_seen
    mu = np.zeros(D)
    mu[:n] = rng.normal(0, 3, n)
    mu[2] = theta
    P = np.zeros((D, D))
    P[:n, :n] = random_spd(rng, n)
    mu0, P0 = mu.copy(), P.copy()

    ekf_predict(mu, P, n, float(u[0]), float(u[1]), MODEL.as_array(), scale)

    m = MODEL.mean(np.array(u))
    G = fd_jacobian(lambda p: propagate(p, m), mu0[:3], angle_out=(2,))
    V = fd_jacobian(lambda q: propagate(mu0[:3], q), m, angle_out=(2,))
    st_ = scale * (0.08 * abs(u[0]) + 0.03 * abs(u[1]))
    sr_ = scale * (0.15 * abs(u[1]) + 0.02 * abs(u[0]))
    F = np.eye(n)
    F[:3, :3] = G
    Q = np.zeros((n, n))
    Q[:3, :3] = V @ np.diag([st_**2, sr_**2]) @ V.T
    want = F @ P0[:n, :n] @ F.T + Q
    np.testing.assert_allclose(P[:n, :n], want, rtol=1e-7, atol=1e-11)
    np.testing.assert_allclose(mu[:3], propagate(mu0[:3], m), atol=1e-12)
    assert -PI <= mu[2] < PI
    np.testing.assert_array_equal(mu[3:], mu0[3:])  # landmarks do not move
    # the inactive part is untouched
    np.testing.assert_array_equal(P[n:, :], 0.0)
    np.testing.assert_array_equal(P[:, n:], 0.0)


def _state_with_landmarks(rng, N=5, n_seen=2, theta=0.5):
    """A filter state with ``n_seen`` landmarks in slots (landmarks 3, 0, ... in that order)."""
    D = 3 + 2 * N
    n = 3 + 2 * n_seen
    mu = np.zeros(D)
    mu[:3] = [1.0, -0.5, theta]
    mu[3:n] = rng.uniform(-6, 6, n - 3)
    P = np.zeros((D, D))
    P[:n, :n] = random_spd(rng, n)
    slot_of = np.full(N, -1, dtype=np.int64)
    lm_of_slot = np.full(N, -1, dtype=np.int64)
    order = [3, 0, 4, 1, 2][:n_seen]
    for s, j in enumerate(order):
        slot_of[j] = s
        lm_of_slot[s] = j
    return mu, P, slot_of, lm_of_slot, np.array([n_seen], dtype=np.int64)


@pytest.mark.parametrize("z", [(4.0, 0.3), (7.5, PI - 1e-4), (2.0, -PI), (0.5, -1.7)])
@pytest.mark.parametrize("theta", [0.5, -PI + 1e-4])
def test_observe_initialisation_is_Gp_P_Gpt_plus_Gz_R_Gzt(z, theta):
    rng = np.random.default_rng(5)
    mu, P, slot_of, lm_of_slot, n_seen = _state_with_landmarks(rng, theta=theta)
    n = 3 + 2 * int(n_seen[0])
    mu0, P0 = mu.copy(), P.copy()
    j = 2  # unseen
    var_r, var_b = 0.1**2, 0.02**2
    ret = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, j, z[0], z[1], var_r, var_b, np.inf,
                      False)
    assert ret == -1.0
    assert n_seen[0] == 3 and slot_of[j] == 2 and lm_of_slot[2] == j
    z = np.array(z)
    Gp = fd_jacobian(lambda p: inverse(p, z), mu0[:3])
    Gz = fd_jacobian(lambda q: inverse(mu0[:3], q), z)
    R = np.diag([var_r, var_b])
    i = n
    np.testing.assert_allclose(mu[i:i + 2], inverse(mu0[:3], z), atol=1e-12)
    np.testing.assert_allclose(P[i:i + 2, :n], Gp @ P0[:3, :n], rtol=1e-7, atol=1e-11)
    np.testing.assert_allclose(P[:n, i:i + 2], (Gp @ P0[:3, :n]).T, rtol=1e-7, atol=1e-11)
    np.testing.assert_allclose(P[i:i + 2, i:i + 2], Gp @ P0[:3, :3] @ Gp.T + Gz @ R @ Gz.T,
                               rtol=1e-7, atol=1e-11)
    # the old block and the old state are unchanged, nothing beyond the new slot is touched
    np.testing.assert_array_equal(P[:n, :n], P0[:n, :n])
    np.testing.assert_array_equal(mu[:n], mu0[:n])
    np.testing.assert_array_equal(P[i + 2:, :], 0.0)
    np.testing.assert_array_equal(P[:, i + 2:], 0.0)


@pytest.mark.parametrize("case", ["ahead", "behind_seam", "side"])
@pytest.mark.parametrize("theta", [0.5, -0.5, PI - 1e-3])
def test_observe_update_is_the_ekf_update_with_fd_jacobian(case, theta):
    rng = np.random.default_rng(9)
    mu, P, slot_of, lm_of_slot, n_seen = _state_with_landmarks(rng, n_seen=3, theta=theta)
    n = 3 + 2 * int(n_seen[0])
    j = 0  # in slot 1
    i = 3 + 2 * int(slot_of[j])
    if case == "ahead":
        mu[i:i + 2] = mu[:2] + 5.0 * np.array([np.cos(mu[2] + 0.2), np.sin(mu[2] + 0.2)])
        z = np.array([5.1, 0.17])
    elif case == "behind_seam":
        # predicted bearing just below +pi, measured just above -pi: the innovation is small
        mu[i:i + 2] = mu[:2] + 4.0 * np.array([np.cos(mu[2] + PI - 0.01),
                                               np.sin(mu[2] + PI - 0.01)])
        z = np.array([3.95, -PI + 0.015])
    else:
        mu[i:i + 2] = mu[:2] + 2.5 * np.array([np.cos(mu[2] - 1.6), np.sin(mu[2] - 1.6)])
        z = np.array([2.4, -1.55])
    mu0, P0 = mu.copy(), P.copy()
    var_r, var_b = 0.1**2, 0.02**2
    nis = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, j, z[0], z[1], var_r, var_b, np.inf,
                      False)

    def h(x):
        return expected_one(x[:3], x[i:i + 2])

    H = fd_jacobian(h, mu0[:n], angle_out=(1,))
    R = np.diag([var_r, var_b])
    Pa = P0[:n, :n]
    S = H @ Pa @ H.T + R
    K = Pa @ H.T @ np.linalg.inv(S)
    nu = z - h(mu0[:n])
    nu[1] = wrap_angle(nu[1])
    assert abs(nu[1]) < 0.1
    mu_want = mu0[:n] + K @ nu
    mu_want[2] = wrap_angle(mu_want[2])
    np.testing.assert_allclose(nis, nu @ np.linalg.solve(S, nu), rtol=1e-6)
    np.testing.assert_allclose(mu[:n], mu_want, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(P[:n, :n], Pa - K @ S @ K.T, rtol=1e-6, atol=1e-11)
    np.testing.assert_array_equal(P[:n, :n], P[:n, :n].T)  # computed on a triangle, mirrored
    assert n_seen[0] == 3


def test_gate_rejects_outlier_and_leaves_state_alone():
    rng = np.random.default_rng(3)
    mu, P, slot_of, lm_of_slot, n_seen = _state_with_landmarks(rng, n_seen=2)
    i = 3 + 2 * int(slot_of[3])
    d = mu[i:i + 2] - mu[:2]
    zhat = np.array([np.hypot(*d), wrap_angle(np.arctan2(d[1], d[0]) - mu[2])])
    mu0, P0 = mu.copy(), P.copy()
    gate = chi2.ppf(0.999, 2)
    ret = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, 3, zhat[0] + 5.0, zhat[1], 0.01,
                      4e-4, gate, False)
    assert ret == -2.0
    np.testing.assert_array_equal(mu, mu0)
    np.testing.assert_array_equal(P, P0)
    # the same measurement with a small innovation passes the gate and is fused
    ret = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, 3, zhat[0] + 0.01, zhat[1], 0.01,
                      4e-4, gate, False)
    assert 0.0 <= ret < gate
    assert not np.array_equal(mu, mu0)


# -- wrapper and reordering --------------------------------------------------------------------

def test_to_landmark_order_and_wrapper_views():
    f = EKFSLAM(4, MODEL, SENSOR, pose=(0.0, 0.0, 0.0), pose_cov=np.diag([1e-3, 1e-3, 1e-4]))
    assert f.n_active == 3
    f.observe(2, (3.0, 0.5))  # slot 0
    f.observe(0, (4.0, -1.0))  # slot 1
    np.testing.assert_array_equal(f.seen, [True, False, True, False])
    np.testing.assert_array_equal(f.slot_of_, [1, -1, 0, -1])
    np.testing.assert_array_equal(landmark_order_index(f.slot_of_),
                                  [0, 1, 2, 5, 6, -1, -1, 3, 4, -1, -1])
    mean, cov = to_landmark_order(f.mu_, f.P_, f.slot_of_)
    np.testing.assert_allclose(mean[7:9], inverse(np.zeros(3), [3.0, 0.5]))
    np.testing.assert_allclose(mean[3:5], inverse(np.zeros(3), [4.0, -1.0]))
    assert np.isnan(mean[5:7]).all() and np.isnan(mean[9:]).all()
    np.testing.assert_array_equal(cov[5:7], 0.0)
    np.testing.assert_array_equal(cov[:, 9:], 0.0)
    np.testing.assert_array_equal(cov[np.ix_([7, 8], [3, 4])], f.P_[np.ix_([3, 4], [5, 6])])
    np.testing.assert_array_equal(f.landmark_covs[2], f.P_[3:5, 3:5])
    np.testing.assert_array_equal(f.landmark_covs[1], 0.0)
    assert np.isnan(f.landmarks[3]).all()
    with pytest.raises(IndexError):
        f.observe(4, (1.0, 0.0))
    with pytest.raises(IndexError):
        f.observe(-1, (1.0, 0.0))


def _random_run(rng, n_lm, steps, motion, sensor):
    """Yield (kind, payload) events of a random drive with noisy odometry and measurements."""
    lms = rng.uniform(-12, 12, (n_lm, 2))
    x = np.array([0.0, 0.0, rng.uniform(-PI, PI)])
    for _ in range(steps):
        u = np.array([rng.uniform(0.0, 0.4), rng.uniform(-0.3, 0.3)])
        # keep the robot in the landmark field: steer back towards the origin when far out
        if np.hypot(*x[:2]) > 9:
            u[1] = 0.3 * np.sign(wrap_angle(np.arctan2(-x[1], -x[0]) - x[2]))
        x = propagate(x, motion.sample(u, rng.standard_normal(2)))
        yield "predict", u
        vis = np.nonzero(sensor.visible(x, lms))[0]
        vis = vis[np.hypot(*(lms[vis] - x[:2]).T) > 1.0]
        rng.shuffle(vis)
        z = sensor.measure(x, lms[vis], rng.standard_normal((len(vis), 2)))
        for j, zz in zip(vis, z):
            yield "observe", (int(j), zz)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["ekf", "inekf"])
def test_compiled_filter_equals_joseph_reference_over_long_run(kind):
    rng = np.random.default_rng(2024)
    N = 12
    motion = MODEL
    sensor = RangeBearingSensor(max_range=7.0, range_std=0.1, bearing_std=0.02)
    P0 = np.diag([0.05**2, 0.05**2, 0.02**2])
    f = EKFSLAM(N, motion, sensor, pose=(0.1, -0.1, 0.05), pose_cov=P0, noise_scale=1.3, kind=kind)
    ref = ReferenceEKF(N, motion, sensor.R, pose=(0.1, -0.1, 0.05), pose_cov=P0, noise_scale=1.3,
                       kind=kind)
    n_pred = n_upd = 0
    worst = [0.0, 0.0]

    def compare():
        mean, cov = f.mean, f.cov  # landmark order
        seen = np.concatenate([[True] * 3, np.repeat(ref.seen, 2)])
        np.testing.assert_array_equal(np.isnan(mean), ~seen)
        np.testing.assert_allclose(mean[seen], ref.mu[seen], rtol=0, atol=1e-9)
        scale = np.abs(ref.P).max()
        np.testing.assert_allclose(cov, ref.P, rtol=0, atol=1e-9 * scale)
        worst[0] = max(worst[0], np.abs(mean[seen] - ref.mu[seen]).max())
        worst[1] = max(worst[1], np.abs(cov - ref.P).max() / scale)

    for kind, payload in _random_run(rng, N, 2000, motion, sensor):
        if kind == "predict":
            f.predict(payload)
            ref.predict(payload)
            n_pred += 1
            if n_pred % 50 == 0:
                compare()
        else:
            j, z = payload
            a, b = f.observe(j, z), ref.observe(j, z)
            if b >= 0:
                n_upd += 1
                assert a == pytest.approx(b, rel=1e-8, abs=1e-10)
                if n_upd % 97 == 0:
                    compare()
            else:
                assert a == -1.0
                compare()
    compare()
    assert n_upd > 3000 and ref.seen.all()
    print(f"compiled vs reference: max |mean diff| {worst[0]:.1e}, max rel |cov diff| "
          f"{worst[1]:.1e}")  # in practice ~3e-13
    # the slots really were permuted, so to_landmark_order was exercised
    assert not np.array_equal(f.lm_of_slot_, np.arange(N))


@pytest.mark.slow
def test_covariance_stays_symmetric_psd_over_10000_steps():
    rng = np.random.default_rng(77)
    N = 10
    sensor = RangeBearingSensor(max_range=8.0, range_std=0.1, bearing_std=0.02)
    f = EKFSLAM(N, MODEL, sensor)
    last = None
    for kind, payload in _random_run(rng, N, 10_000, MODEL, sensor):
        if kind == "predict":
            f.predict(payload)
        else:
            last = f.observe(*payload)
            if last >= 0:
                nP = f.n_active
                Pa = f.P_[:nP, :nP]
                after_update = Pa.copy()
    assert last is not None
    n = f.n_active
    assert f.seen.sum() >= 8
    # after a re-observation update the active block is exactly symmetric (triangle, mirrored)
    np.testing.assert_array_equal(after_update, after_update.T)
    P = f.P_[:n, :n]
    assert np.all(np.isfinite(P))
    # predict leaves at most rounding-level asymmetry
    assert np.abs(P - P.T).max() <= 1e-12 * np.abs(P).max()
    ev = np.linalg.eigvalsh(0.5 * (P + P.T))
    assert ev.min() >= -1e-9 * ev.max()
    np.testing.assert_array_equal(f.P_[n:, :], 0.0)
    np.testing.assert_array_equal(f.P_[:, n:], 0.0)
    assert np.all(np.diag(P) > 0)


# -- Monte-Carlo consistency -------------------------------------------------------------------
#
# 200 independent runs (one spawned SeedSequence child each) of a robot driving two laps of a
# rounded square (straight legs and 90-degree turns) among nine landmarks that go in and out of
# range, so landmarks are initialised, lost and re-observed (loop closure).  The noise levels keep
# the EKF linearisation good: across ten master seeds the checkpoint averages of the pose NEES of
# the true-model filter had mean 3.01 (range 2.62..3.48; 5 of 50 outside the band, the rate a
# consistent filter gives with mildly heavy tails) and the average NIS of all updates lay within
# 1.994..2.009.  The fixed seed below passes every check; the test is deterministic.  At this
# seed the filter assuming half the motion noise std has NEES 3.55..4.10 (band 2.67..3.35) and
# NIS 2.34 (band 1.990..2.010); the one assuming twice the std has NIS 1.76.

MC_RUNS = 200
MC_SEED = 2
MC_CHECKPOINTS = (30, 60, 120, 180, 240)
MC_MOTION = OdometryModel(trans=0.05, rot=0.05, trans_from_rot=0.01, rot_from_trans=0.01)
MC_SENSOR = RangeBearingSensor(max_range=6.0, range_std=0.05, bearing_std=0.01)
MC_P0 = np.diag([0.02**2, 0.02**2, 0.01**2])
MC_LANDMARKS = np.array([[3.5, -3.0], [10.5, 3.5], [4.0, 10.5], [-3.0, 4.0], [-2.5, -2.5],
                         [10.0, 10.0], [-2.5, 10.0], [10.0, -2.5], [3.75, 3.75]])
#: The true filter, an overconfident and a pessimistic one, and one 30% overconfident in its
#: motion std (whose NEES stays in its band: the NIS is what catches it).
MC_SCALES = (1.0, 0.5, 2.0, 1 / 1.3)


def _mc_controls():
    u = []
    for _lap in range(2):
        for _side in range(4):
            u += [(0.3, 0.0)] * 20
            u += [(0.15, PI / 20)] * 10
    return np.array(u)


def _mc_simulate():
    """True poses, measurements and visibility for every run, drawn per run from its own
    spawned generator."""
    U = _mc_controls()
    T, N = len(U), len(MC_LANDMARKS)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(MC_SEED).spawn(MC_RUNS)]
    e0 = np.stack([g.standard_normal(3) for g in rngs])
    em = np.stack([g.standard_normal((T, 2)) for g in rngs])
    ez = np.stack([g.standard_normal((T + 1, N, 2)) for g in rngs])
    X = np.zeros((MC_RUNS, T + 1, 3))
    for k in range(T):
        X[:, k + 1] = propagate(X[:, k], MC_MOTION.sample(U[k], em[:, k]))
    # RangeBearingSensor.measure, vectorised over runs and time (spot-checked below)
    d = MC_LANDMARKS - X[..., None, :2]
    true_range = np.hypot(d[..., 0], d[..., 1])
    bearing = np.arctan2(d[..., 1], d[..., 0]) - X[..., None, 2]
    Z = np.stack([true_range + MC_SENSOR.range_std * ez[..., 0],
                  wrap_angle(bearing + MC_SENSOR.bearing_std * ez[..., 1])], axis=-1)
    for r, k in [(0, 0), (7, 100), (MC_RUNS - 1, T)]:
        np.testing.assert_allclose(Z[r, k], MC_SENSOR.measure(X[r, k], MC_LANDMARKS, ez[r, k]),
                                   rtol=0, atol=1e-12)
    # in range (360 degree field of view), and clear of the range singularity: a landmark
    # closer than 1.5 m is not measured
    vis = (true_range <= MC_SENSOR.max_range) & (true_range >= 1.5)
    mu0 = X[:, 0] + e0 @ np.linalg.cholesky(MC_P0).T  # the estimate starts at a draw from P0
    return U, X, Z, vis, mu0


@pytest.fixture(scope="module", params=["inekf", "ekf"])
def monte_carlo(request):
    """The same runs through each filter kind's update (the textbook one had no Monte-Carlo
    test of its own on these runs)."""
    U, X, Z, VIS, MU0 = _mc_simulate()
    nc = len(MC_CHECKPOINTS)
    cp_index = {k: c for c, k in enumerate(MC_CHECKPOINTS)}
    out = {}
    for s in MC_SCALES:
        nees = np.zeros((MC_RUNS, nc))
        cp_nis = np.zeros(nc)
        cp_n = np.zeros(nc, dtype=int)
        nis_sum, nis_n = 0.0, 0
        for r in range(MC_RUNS):
            f = EKFSLAM(len(MC_LANDMARKS), MC_MOTION, MC_SENSOR, pose=MU0[r], pose_cov=MC_P0,
                        noise_scale=s, kind=request.param)
            for k in range(len(U) + 1):
                if k:
                    f.predict(U[k - 1])
                z = Z[r, k]
                step_sum, step_n = 0.0, 0
                for j in np.flatnonzero(VIS[r, k]):
                    v = f.observe(j, z[j])
                    if v >= 0:
                        step_sum += v
                        step_n += 1
                nis_sum += step_sum
                nis_n += step_n
                c = cp_index.get(k)
                if c is not None:
                    cp_nis[c] += step_sum
                    cp_n[c] += step_n
                    e = X[r, k] - f.pose
                    e[2] = wrap_angle(e[2])
                    nees[r, c] = e @ np.linalg.solve(f.pose_cov, e)
        out[s] = dict(nees=nees, nis_sum=nis_sum, nis_n=nis_n, cp_nis=cp_nis, cp_n=cp_n)
    return out


def nees_band(runs=MC_RUNS, dof=3):
    return chi2.ppf([0.025, 0.975], dof * runs) / runs


def nis_band(n, dof=2):
    return chi2.ppf([0.025, 0.975], dof * n) / n


def consistency_report(o):
    """Per checkpoint: (avg NEES, inside band?); per checkpoint NIS; overall NIS."""
    lo, hi = nees_band()
    nees = o["nees"].mean(0)
    cp_nis = o["cp_nis"] / o["cp_n"]
    cp_band = np.array([nis_band(n) for n in o["cp_n"]])
    nis = o["nis_sum"] / o["nis_n"]
    return dict(nees=nees, nees_in=(nees >= lo) & (nees <= hi), cp_nis=cp_nis,
                cp_nis_in=(cp_nis >= cp_band[:, 0]) & (cp_nis <= cp_band[:, 1]), nis=nis,
                nis_band=nis_band(o["nis_n"]))


@pytest.mark.slow
def test_true_model_filter_pose_nees_inside_95pc_band(monte_carlo):
    rep = consistency_report(monte_carlo[1.0])
    assert rep["nees_in"].all(), (rep["nees"], nees_band())


@pytest.mark.slow
def test_true_model_filter_nis_inside_95pc_band(monte_carlo):
    o = monte_carlo[1.0]
    rep = consistency_report(o)
    assert o["nis_n"] > 100_000 and o["cp_n"].min() >= 3 * MC_RUNS
    assert rep["cp_nis_in"].all(), rep["cp_nis"]
    lo, hi = rep["nis_band"]
    assert lo <= rep["nis"] <= hi, (rep["nis"], lo, hi)


@pytest.mark.slow
def test_overconfident_filter_fails_the_band(monte_carlo):
    """The power of the test: a filter that assumes half the true motion noise std is caught."""
    rep = consistency_report(monte_carlo[0.5])
    hi = nees_band()[1]
    assert (rep["nees"] > hi).all(), rep["nees"]
    assert not rep["cp_nis_in"].any()
    assert rep["nis"] > rep["nis_band"][1]


@pytest.mark.slow
def test_a_filter_30_percent_overconfident_in_its_motion_fails_the_nis_band(monte_carlo):
    """A smaller error than the half above: its pose NEES stays inside the band at these
    checkpoints (the landmarks' re-sightings hold the pose), its innovations do not."""
    rep = consistency_report(monte_carlo[1 / 1.3])
    assert rep["nis"] > rep["nis_band"][1], (rep["nis"], rep["nis_band"])


@pytest.mark.slow
def test_pessimistic_filter_fails_the_band(monte_carlo):
    """Twice the true motion noise: the innovations come out too small."""
    rep = consistency_report(monte_carlo[2.0])
    assert rep["nis"] < rep["nis_band"][0]
    assert not rep["cp_nis_in"].any()
    # on the same runs its larger covariance gives a smaller pose NEES at every checkpoint
    assert (rep["nees"] < consistency_report(monte_carlo[1.0])["nees"]).all()


def _unobservable_directions(f):
    """The state changes that move the whole world at once (rotation about the origin,
    translation along x and along y), at the filter's mean: no measurement can see them."""
    n = f.n_active
    mu = f.mu_[:n]
    ur, ux, uy = np.zeros(n), np.zeros(n), np.zeros(n)
    ur[:3] = (-mu[1], mu[0], 1.0)
    ux[0], uy[1] = 1.0, 1.0
    for a in range(3, n, 2):
        ur[a], ur[a + 1] = -mu[a + 1], mu[a]
        ux[a], uy[a + 1] = 1.0, 1.0
    P = f.P_[:n, :n]
    return np.array([u @ np.linalg.solve(P, u) for u in (ur, ux, uy)])


@pytest.mark.parametrize("seed", range(3))
def test_no_update_adds_information_along_what_no_measurement_sees(seed):
    """The right-invariant filter's defining property: the information along the global
    rotation and translation never grows, in predictions, initialisations or updates (measured
    at most 2e-15 relative: rounding).  The textbook update gains information along the
    rotation (the inconsistency docs/consistency.md measures), which shows the check can fail."""
    motion = OdometryModel(trans=0.08, rot=0.15, trans_from_rot=0.03, rot_from_trans=0.02)
    sensor = RangeBearingSensor(max_range=8.0, range_std=0.1, bearing_std=0.02)
    growth = {}
    for kind in ("inekf", "ekf"):
        rng = np.random.default_rng(seed)
        lms = rng.uniform(-10, 10, (8, 2))
        x = np.array([0.0, 0.0, rng.uniform(-PI, PI)])
        f = EKFSLAM(8, motion, sensor, pose=x, pose_cov=np.diag([0.05**2, 0.05**2, 0.03**2]),
                    kind=kind)
        worst = np.zeros(3)
        before = _unobservable_directions(f)
        for _ in range(150):
            u = np.array([rng.uniform(0.0, 0.4), rng.uniform(-0.3, 0.3)])
            if np.hypot(*x[:2]) > 8:  # turn back toward the landmarks
                u[1] = 0.3 * np.sign(wrap_angle(np.arctan2(-x[1], -x[0]) - x[2]))
            x = propagate(x, motion.sample(u, rng.standard_normal(2)))
            steps = [lambda: f.predict(u)]
            vis = np.flatnonzero(sensor.visible(x, lms))
            vis = vis[np.hypot(*(lms[vis] - x[:2]).T) > 1.0]
            for j, z in zip(vis, sensor.measure(x, lms[vis], rng.standard_normal((len(vis), 2)))):
                steps.append(lambda j=j, z=z: f.observe(int(j), z))
            for step in steps:
                step()
                after = _unobservable_directions(f)
                worst = np.maximum(worst, (after - before) / before)
                before = after
        growth[kind] = worst
    assert (growth["inekf"] <= 1e-9).all(), growth["inekf"]
    assert growth["ekf"][0] > 1e-3, growth["ekf"]  # measured up to 25 % in one update


def test_every_kind_of_step_keeps_the_covariance_symmetric_psd():
    """A seeded sweep over filters from well to badly conditioned (eigenvalues over up to eight
    decades, one in five rank deficient, as a replay's exact start pose is) and measurement
    variances down to 1e-8: after each prediction, initialisation and update of either kind
    the active block is exactly symmetric and its smallest eigenvalue is no more negative than
    rounding (measured at most 2.5e-16 of the largest over 24,000 such states)."""
    coef = OdometryModel(trans=0.08, rot=0.15, trans_from_rot=0.03, rot_from_trans=0.02).as_array()
    rng = np.random.default_rng(1)
    seen_kinds = set()

    def check(what, P, n):
        A = P[:n, :n]
        assert np.array_equal(A, A.T), what
        ev = np.linalg.eigvalsh(A)
        assert ev.min() >= -1e-12 * ev.max(), (what, ev.min(), ev.max())

    N = 6
    D = 3 + 2 * N
    for _ in range(1500):
        n_seen = int(rng.integers(0, 5))
        n = 3 + 2 * n_seen
        mu = np.zeros(D)
        mu[:3] = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-PI, PI)]
        mu[3:n] = (mu[np.tile([0, 1], n_seen)]
                   + rng.uniform(2, 8, n - 3) * rng.choice([-1, 1], n - 3))
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        ev = 10.0 ** rng.uniform(-rng.uniform(0, 8), 0, n) * 1e-2
        if rng.random() < 0.2:
            ev[rng.integers(0, n)] = 0.0
        P = np.zeros((D, D))
        A = (Q * ev) @ Q.T
        P[:n, :n] = 0.5 * (A + A.T)
        slot_of = np.full(N, -1, np.int64)
        lm_of_slot = np.full(N, -1, np.int64)
        slot_of[:n_seen] = np.arange(n_seen)
        lm_of_slot[:n_seen] = np.arange(n_seen)
        n_seen_arr = np.array([n_seen], np.int64)
        invariant = bool(rng.integers(0, 2))
        ekf_predict(mu, P, n, rng.uniform(0, 0.4), rng.uniform(-0.4, 0.4), coef, 1.0)
        check("predict", P, n)
        j = int(rng.integers(0, N))
        r, b = rng.uniform(0.5, 8), rng.uniform(-PI, PI)
        if slot_of[j] >= 0:  # a re-sighting near where the filter has the landmark
            i = 3 + 2 * slot_of[j]
            d = mu[i:i + 2] - mu[:2]
            r = np.hypot(*d) + rng.normal(0, 0.1)
            b = np.arctan2(d[1], d[0]) - mu[2] + rng.normal(0, 0.02)
        ret = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen_arr, j, r, b,
                          10.0 ** rng.uniform(-6, -1), 10.0 ** rng.uniform(-8, -2), np.inf,
                          invariant)
        what = "init" if ret == -1 else ("update inekf" if invariant else "update ekf")
        seen_kinds.add(what)
        check(what, P, 3 + 2 * int(n_seen_arr[0]))
    assert seen_kinds == {"init", "update inekf", "update ekf"}
