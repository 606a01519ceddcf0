"""The frozen SVM classifier (equal to sklearn's predict) and the policy file format."""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import struct
import warnings
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.svm import SVC

from _fifo import release_blocked_readers
from slampilot.cli.render import policy_info
from slampilot.config import config_from_dict
from slampilot.errors import PolicyFileError
from slampilot.learning.policy import Policy, step_figures
from slampilot.learning.policy_file import FORMAT_VERSION
from slampilot.learning.svm import OneStepClassifier
from slampilot.models.features import features
from slampilot.models.splines import ActionSet, coefficients


def _svc(X, y, C=1.0, gamma=0.5, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "many classes for few samples"
        return SVC(kernel="rbf", C=C, gamma=gamma, **kw).fit(X, y)


def _problem(rng, n_classes, n_samples, n_features, structured=True):
    """Random features; labels partly a function of the features, partly noise; labels drawn
    from 0..159 (not contiguous), every one present."""
    X = rng.normal(size=(n_samples, n_features)) * rng.uniform(0.3, 3.0)
    labels = np.sort(rng.choice(160, size=n_classes, replace=False))
    if structured:
        idx = np.floor((np.tanh(X[:, 0]) + 1) * 0.5 * n_classes).astype(int) % n_classes
        idx = np.where(rng.random(n_samples) < 0.6, idx, rng.integers(0, n_classes, n_samples))
    else:
        idx = rng.integers(0, n_classes, n_samples)
    idx[:n_classes] = np.arange(n_classes)
    return X, labels[idx]


def _vote_ties(dec, n):
    """Number of rows whose top vote count is shared (from sklearn's OvO decision values)."""
    i, j = np.triu_indices(n, 1)
    winners = np.where(dec > 0, i, j)
    votes = np.zeros((dec.shape[0], n), dtype=int)
    np.add.at(votes, (np.arange(dec.shape[0])[:, None], winners), 1)
    return int(((votes == votes.max(axis=1, keepdims=True)).sum(axis=1) > 1).sum())


# ================================================================================================
# OneStepClassifier
# ================================================================================================

def test_predict_equals_sklearn_on_random_problems():
    rng = np.random.default_rng(1)
    ties = 0
    cases = [(2, 40, 3), (3, 60, 2), (7, 120, 5), (25, 200, 4), (60, 400, 12), (150, 450, 6)]
    cases += [(int(rng.integers(2, 30)), int(rng.integers(60, 200)), int(rng.integers(1, 8)))
              for _ in range(14)]
    for n, N, F in cases:
        X, y = _problem(rng, n, N, F, structured=bool(rng.integers(2)))
        C, gamma = float(rng.uniform(0.2, 20)), float(rng.uniform(0.05, 2))
        # decision_function_shape does not change predict; "ovo" exposes libsvm's pairs.
        svc = _svc(X, y, C, gamma, decision_function_shape="ovo")
        clf = OneStepClassifier.from_svc(svc)
        Xt = np.vstack([X, rng.normal(size=(300, F)) * X.std(axis=0)])
        np.testing.assert_array_equal(clf.predict(Xt), svc.predict(Xt))
        assert clf.predict(Xt).dtype == np.int64
        Xd = Xt[::3]
        if n > 2:
            ovo = svc.decision_function(Xt)
            np.testing.assert_allclose(clf.decision_values(Xd), ovo[::3], rtol=1e-10, atol=1e-10)
            ties += _vote_ties(ovo, n)
        else:
            np.testing.assert_allclose(clf.decision_values(Xd)[:, 0], -svc.decision_function(Xd),
                                       rtol=1e-10, atol=1e-10)
    assert ties > 100  # the comparison did exercise libsvm's tie-breaking


def test_prediction_of_a_row_does_not_depend_on_its_batch():
    # The compiled predictor decides rows four at a time and the rest one at a time: every
    # split of the same rows must give the same classes (so results do not depend on how work
    # is chunked over workers), and the same as scikit-learn.
    rng = np.random.default_rng(11)
    for n, N, F in [(2, 40, 3), (9, 150, 4), (60, 400, 12)]:
        X, y = _problem(rng, n, N, F, structured=True)
        svc = _svc(X, y, 5.0, 0.3)
        clf = OneStepClassifier.from_svc(svc)
        Xt = np.vstack([X, rng.normal(size=(37, F)) * X.std(axis=0)])
        whole = clf.predict(Xt)
        np.testing.assert_array_equal(whole, svc.predict(Xt))
        for size in (1, 2, 3, 4, 5, 7):
            parts = [clf.predict(Xt[m:m + size]) for m in range(0, len(Xt), size)]
            np.testing.assert_array_equal(np.concatenate(parts), whole)
        np.testing.assert_array_equal(clf.predict(Xt[::-1]), whole[::-1])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12), F=st.integers(1, 6),
       extra=st.integers(0, 80), structured=st.booleans())
def test_predict_equals_sklearn_hypothesis(seed, n, F, extra, structured):
    rng = np.random.default_rng(seed)
    X, y = _problem(rng, n, n + extra + 1, F, structured)
    C, gamma = float(rng.uniform(0.1, 10)), float(rng.uniform(0.01, 3))
    clf = OneStepClassifier.fit(X, y, C, gamma)
    Xt = np.vstack([X, rng.normal(size=(50, F)) * 2])
    if n == 1:
        assert clf.is_constant and clf.n_support_vectors == 0
        np.testing.assert_array_equal(clf.predict(Xt), np.full(len(Xt), y[0]))
    else:
        np.testing.assert_array_equal(clf.predict(Xt), _svc(X, y, C, gamma).predict(Xt))


@pytest.mark.parametrize("intercept", [[1.0, -1.0, 1.0], [-1.0, 1.0, -1.0], [0.0, 0.0, 0.0],
                                       [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [0.0, 1.0, -1.0]])
def test_tie_breaking_and_zero_decisions_as_libsvm(intercept):
    # With all dual coefficients zero the decision values are the intercepts: cycles give a
    # three-way tie (libsvm: lowest index); a zero decision votes for the second class.
    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 2))
    svc = _svc(X, np.repeat([2, 5, 9], 20))
    svc._dual_coef_ = np.zeros_like(svc._dual_coef_)
    svc.dual_coef_ = svc._dual_coef_
    svc._intercept_ = np.array(intercept)
    svc.intercept_ = svc._intercept_.copy()
    np.testing.assert_array_equal(OneStepClassifier.from_svc(svc).predict(X[:5]),
                                  svc.predict(X[:5]))


@pytest.mark.parametrize("b", [0.0, 0.5, -0.5])
def test_binary_orientation_as_libsvm(b):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 2))
    svc = _svc(X, np.repeat([3, 7], 20))
    clf = OneStepClassifier.from_svc(svc)
    np.testing.assert_array_equal(clf.predict(X), svc.predict(X))
    svc._dual_coef_ = np.zeros_like(svc._dual_coef_)  # libsvm orientation
    svc.dual_coef_ = -svc._dual_coef_  # sklearn's public binary orientation is flipped
    svc._intercept_ = np.array([b])
    svc.intercept_ = -svc._intercept_
    np.testing.assert_array_equal(OneStepClassifier.from_svc(svc).predict(X[:3]),
                                  svc.predict(X[:3]))


def test_constant_classifier_and_input_checks():
    clf = OneStepClassifier.fit(np.ones((5, 3)), np.full(5, 42), C=1.0, gamma=0.2)
    assert clf.is_constant and clf.n_classes == 1
    np.testing.assert_array_equal(clf.predict(np.zeros((4, 3))), [42] * 4)
    assert clf.predict(np.zeros((0, 3))).shape == (0,)
    assert clf.decision_values(np.zeros((2, 3))).shape == (2, 0)
    for bad in (np.zeros((4, 2)), np.zeros(3), np.full((1, 3), np.nan)):
        with pytest.raises(ValueError):
            clf.predict(bad)
    with pytest.raises(ValueError):
        OneStepClassifier.fit(np.zeros((3, 2)), np.array([0.5, 1.0, 2.0]), 1.0, 1.0)
    with pytest.raises(ValueError):
        OneStepClassifier.fit(np.zeros((3, 2)), np.array([0, 1]), 1.0, 1.0)


def test_from_svc_refuses_what_it_cannot_reproduce():
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(30, 2)), np.repeat([0, 1, 2], 10)
    with pytest.raises(ValueError):
        OneStepClassifier.from_svc(SVC(kernel="linear").fit(X, y))
    with pytest.raises(ValueError):
        OneStepClassifier.from_svc(SVC(kernel="rbf", break_ties=True).fit(X, y))
    with pytest.raises(ValueError):
        OneStepClassifier.from_svc(SVC(kernel="rbf"))  # not fitted


def test_classifier_validates_its_arrays():
    good = dict(classes=np.array([0, 3]), n_support=np.array([1, 1]),
                support_vectors=np.zeros((2, 2)), dual_coef=np.zeros((1, 2)),
                intercept=np.zeros(1), gamma=1.0, n_features=2)
    OneStepClassifier(**good)
    for key, value in [("classes", np.array([3, 0])), ("n_support", np.array([2, 1])),
                       ("support_vectors", np.zeros((2, 3))), ("dual_coef", np.zeros((2, 2))),
                       ("intercept", np.zeros(2)), ("gamma", 0.0), ("gamma", float("nan")),
                       ("dual_coef", np.full((1, 2), np.inf)), ("classes", np.array([0.0, 3.0]))]:
        with pytest.raises(ValueError):
            OneStepClassifier(**{**good, key: value})
    clf = OneStepClassifier(**good)
    with pytest.raises(ValueError):
        clf.support_vectors[0, 0] = 1.0  # frozen


# ================================================================================================
# Policy
# ================================================================================================

def _states(rng, cfg, M):
    poses = np.column_stack([rng.uniform(0, 35, M), rng.uniform(0, 35, M),
                             rng.uniform(-np.pi, np.pi, M)])
    wps = poses[:, None, :2] + rng.uniform(-12, 12, size=(M, cfg.lookahead, 2))
    return poses, wps


def _make_policy(seed=0):
    cfg = config_from_dict({"psdp": {"horizon": 3}, "svm": {"C": 5.0, "gamma": 0.3}})
    rng = np.random.default_rng(seed)
    poses, wps = _states(rng, cfg, 150)
    X = features(poses, wps)
    # Labels: the bearing sector of the first waypoint, i.e. a learnable rule over 12 actions.
    sector = np.floor((np.arctan2(X[:, 2], X[:, 1]) + np.pi) / (2 * np.pi) * 12).astype(int)
    labels = (sector % 12) * 11 + 3
    steps, figures = [], []
    for t, y in enumerate([labels, np.where(rng.random(150) < 0.7, labels, 77), np.full(150, 5)]):
        steps.append(OneStepClassifier.fit(X, y, cfg.svm.C, cfg.svm.gamma))
        figures.append(step_figures(y, 0.25 * (t + 1)))
    return Policy(cfg, steps, training={"steps": figures, "seed": seed, "m1": 150})


@pytest.fixture(scope="module")
def policy():
    return _make_policy()


@pytest.fixture(scope="module")
def policy_bytes(policy):
    return policy.to_bytes()


def test_act_and_act_batch_agree(policy):
    cfg = policy.config
    rng = np.random.default_rng(5)
    poses, wps = _states(rng, cfg, 40)
    params = ActionSet.from_config(cfg.actions).params
    for step in range(policy.horizon):
        batch = policy.act_batch(poses, wps, step)
        assert batch.shape == (40,) and batch.dtype == np.int64
        np.testing.assert_array_equal(batch, policy.steps[step].predict(features(poses, wps)))
        for m in range(0, 40, 7):
            a, coef = policy.act(poses[m], wps[m], step)
            assert isinstance(a, int) and a == batch[m]
            np.testing.assert_array_equal(coef, coefficients(poses[m], wps[m, 0], params[a]))
            assert coef.shape == (2, 4)
    assert set(policy.act_batch(poses, wps, 2)) == {5}  # the constant step
    assert policy.act(poses[0], wps[0])[0] == policy.act_batch(poses[:1], wps[:1], 0)[0]
    assert policy.act_batch(poses[:0], wps[:0]).shape == (0,)


def test_a_zero_length_leg_act_refuses_act_batch_decides_and_the_engine_ends_at_once(policy):
    """``act`` builds the spline and there is none to build; ``act_batch`` returns the index
    (as documented), and the engine drives that leg as already arrived: no step, no failure."""
    from slampilot.errors import SlampilotError
    from slampilot.sim import BatchState, LegSimulator, Scenarios

    cfg = policy.config
    sc = Scenarios.sample(cfg, seed=0, count=2, legs=1, extra_waypoints=cfg.lookahead - 1)
    sc.waypoints[:, 0] = sc.start[:, :2]
    wps = sc.waypoints[:, :cfg.lookahead]
    with pytest.raises(SlampilotError, match="zero-length leg"):
        policy.act(sc.start[0], wps[0])
    a = policy.act_batch(sc.start, wps)
    assert a.shape == (2,) and np.all((a >= 0) & (a < len(policy.params)))
    out = LegSimulator(cfg, threads=1).run(BatchState.fresh(cfg, sc), sc, 0, a)
    np.testing.assert_array_equal(out.steps, 0)
    assert not out.failed.any() and np.all(out.distance == 0.0)


def test_votes_rank_the_predicted_class_first():
    # The votes are libsvm's: each pair gives one, the first class with the most is the
    # prediction (ties to the lowest index), for two classes and many, with ties exercised.
    rng = np.random.default_rng(3)
    for n, N, F in [(2, 40, 3), (3, 60, 2), (9, 150, 4), (30, 300, 3)]:
        X, y = _problem(rng, n, N, F, structured=True)
        clf = OneStepClassifier.fit(X, y, 5.0, 0.5)
        Xt = np.vstack([X, rng.normal(size=(100, F)) * X.std(axis=0)])
        v = clf.votes(Xt)
        assert v.shape == (len(Xt), n) and v.dtype == np.int64
        np.testing.assert_array_equal(v.sum(axis=1), n * (n - 1) // 2)
        np.testing.assert_array_equal(np.argmax(v, axis=1), clf.predict_index(Xt))
    np.testing.assert_array_equal(OneStepClassifier.constant(4, 3).votes(np.zeros((2, 3))),
                                  [[1], [1]])


def test_votes_batch_spans_the_actions(policy):
    rng = np.random.default_rng(6)
    poses, wps = _states(rng, policy.config, 30)
    for step in range(policy.horizon):
        v = policy.votes_batch(poses, wps, step)
        assert v.shape == (30, policy.n_actions)
        classes = policy.steps[step].classes
        others = np.setdiff1d(np.arange(policy.n_actions), classes)
        assert (v[:, others] == -1).all() and (v[:, classes] >= 0).all()
        np.testing.assert_array_equal(np.argmax(v, axis=1), policy.act_batch(poses, wps, step))
    with pytest.raises(ValueError, match="votes_batch"):
        policy.votes_batch(poses, wps[:, :0], 0)


def test_act_validates_shapes(policy):
    k = policy.lookahead
    pose, wps = np.array([1.0, 2.0, 0.3]), np.full((k, 2), 9.0)
    for args in [(pose[:2], wps), (pose, wps[:1]), (pose, wps.ravel()),
                 (np.array([np.nan, 0, 0]), wps)]:
        with pytest.raises(ValueError):
            policy.act(*args)
    for step in (-1, policy.horizon, 1.5):
        with pytest.raises(ValueError):
            policy.act(pose, wps, step)
    with pytest.raises(ValueError):
        policy.act_batch(pose[None], wps)  # waypoints not batched
    with pytest.raises(ValueError):
        policy.act_batch(np.zeros((2, 3)), np.ones((3, k, 2)))


def test_step_for_leg_rule(policy):
    T = policy.horizon
    # r legs remaining (this one included): pi_{T-r+1} when r <= T, else pi_1.
    assert [policy.step_for_leg(i, T) for i in range(T)] == list(range(T))
    assert [policy.step_for_leg(i, T + 3) for i in range(T + 3)] == [0, 0, 0, 0, 1, 2]
    assert [policy.step_for_leg(i, 2) for i in range(2)] == [T - 2, T - 1]
    assert policy.step_for_remaining(1) == T - 1 and policy.step_for_remaining(50) == 0
    with pytest.raises(ValueError):
        policy.step_for_leg(3, 3)
    with pytest.raises(ValueError):
        policy.step_for_remaining(0)


def test_policy_constructor_checks(policy):
    cfg, steps = policy.config, list(policy.steps)
    with pytest.raises(ValueError):
        Policy(cfg, steps[:2])  # horizon is 3
    with pytest.raises(ValueError):
        Policy(cfg, steps[:2] + [OneStepClassifier.constant(160, steps[0].n_features)])
    with pytest.raises(ValueError):
        Policy(cfg, steps[:2] + [OneStepClassifier.constant(1, steps[0].n_features + 1)])
    with pytest.raises(ValueError):
        Policy(cfg, steps, params=policy.params[:-1])
    with pytest.raises(ValueError):
        Policy(cfg, steps, training={"bad": float("nan")})
    with pytest.raises(ValueError):
        Policy(cfg, steps, training={"bad": object()})


def test_info(policy):
    info = policy.info()
    json.dumps(info, allow_nan=False)
    assert info["horizon"] == 3 and info["features"] == 9 and info["actions"] == 160
    assert [s["kind"] for s in info["steps"]] == ["svm", "svm", "constant"]
    assert info["steps"][2]["label_counts"] == {"5": 150}
    assert sum(info["steps"][0]["label_counts"].values()) == 150
    assert info["config"] == policy.config.to_dict()
    text = policy_info(policy)
    assert "pi_1" in text and "pi_3" in text and "5 (150)" in text and "[psdp]" in text


# -- save / load ---------------------------------------------------------------------------------

def _assert_same(a: Policy, b: Policy):
    assert a.config == b.config
    np.testing.assert_array_equal(a.params, b.params)
    assert a.training == b.training
    assert len(a.steps) == len(b.steps)
    for s, t in zip(a.steps, b.steps):
        assert s.same_as(t)
        for x, y in zip(s.arrays().values(), t.arrays().values()):
            assert x.dtype == y.dtype and x.shape == y.shape


def test_round_trip_and_deterministic_bytes(policy, policy_bytes, tmp_path):
    path = tmp_path / "p.policy"
    policy.save(path)
    assert path.read_bytes() == policy_bytes
    loaded = Policy.load(path)
    _assert_same(policy, loaded)
    loaded.save(tmp_path / "again.policy")
    assert (tmp_path / "again.policy").read_bytes() == policy_bytes  # byte-identical re-save
    assert _make_policy().to_bytes() == policy_bytes  # an independently built equal policy
    rng = np.random.default_rng(9)
    poses, wps = _states(rng, policy.config, 30)
    for t in range(policy.horizon):
        np.testing.assert_array_equal(loaded.act_batch(poses, wps, t),
                                      policy.act_batch(poses, wps, t))
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        assert infos[0].filename == "policy.json"
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in infos)
        assert all(i.compress_type == zipfile.ZIP_STORED for i in infos)
        header = json.loads(zf.read("policy.json"))
    assert header["format"] == "slampilot-policy" and header["format_version"] == FORMAT_VERSION
    assert set(header["arrays"]) == {i.filename for i in infos[1:]}


# -- hostile files -------------------------------------------------------------------------------

def _members(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {i.filename: zf.read(i.filename) for i in zf.infolist()}


def _zip(members: dict[str, bytes]) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    return out.getvalue()


def _rebuild(data: bytes, replace=None, drop=(), header=None, fix_manifest=True,
             manifest_dtype=None) -> bytes:
    """Re-zip ``data`` with members replaced/dropped; by default the manifest is updated so
    that the checks after the SHA-256 one are what rejects the file."""
    members = _members(data)
    head = json.loads(members["policy.json"])
    for name, raw in (replace or {}).items():
        members[name] = raw
        if fix_manifest and name in head["arrays"]:
            head["arrays"][name]["sha256"] = hashlib.sha256(raw).hexdigest()
            if manifest_dtype is not None:
                head["arrays"][name]["dtype"] = manifest_dtype
    for name in drop:
        del members[name]
    if header is not None:
        header(head)
    if "policy.json" in members and "policy.json" not in (replace or {}):
        members["policy.json"] = json.dumps(head).encode()
    return _zip(members)


def _npy(arr, allow_pickle=False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=allow_pickle)
    return buf.getvalue()


def _rejects(data: bytes):
    with pytest.raises(PolicyFileError) as info:
        Policy.from_bytes(data)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_random_bytes_empty_and_missing_files(tmp_path):
    rng = np.random.default_rng(0)
    _rejects(b"")
    _rejects(rng.bytes(1000))
    _rejects(b"PK\x03\x04" + rng.bytes(1000))
    with pytest.raises(PolicyFileError):
        Policy.load(tmp_path / "nope.policy")
    with pytest.raises(PolicyFileError):
        Policy.load(tmp_path)  # a directory


def test_truncated_files(policy_bytes):
    n = len(policy_bytes)
    for cut in [1, 4, 30, 100, n // 4, n // 2, n - 200, n - 22, n - 1]:
        _rejects(policy_bytes[:cut])


def test_flipped_byte_in_every_member(policy_bytes):
    with zipfile.ZipFile(io.BytesIO(policy_bytes)) as zf:
        infos = zf.infolist()
    for info in infos:
        # Local header: 30 bytes, then the name and the extra field, then the data.
        name_len, extra_len = struct.unpack("<HH", policy_bytes[info.header_offset + 26:
                                                             info.header_offset + 30])
        start = info.header_offset + 30 + name_len + extra_len
        for pos in {start, start + info.file_size // 2, start + info.file_size - 1}:
            bad = bytearray(policy_bytes)
            bad[pos] ^= 0x5A
            _rejects(bytes(bad))


def test_tampered_member_with_valid_crc_fails_sha(policy_bytes):
    members = _members(policy_bytes)
    raw = bytearray(members["steps/0/dual_coef.npy"])
    raw[-3] ^= 0x01
    msg = _rejects(_rebuild(policy_bytes, {"steps/0/dual_coef.npy": bytes(raw)},
                            fix_manifest=False))
    assert "SHA-256" in msg


def _claiming_shape(raw: bytes, shape: tuple) -> bytes:
    """A .npy member whose header claims ``shape`` and whose data stay what they were."""
    buf = io.BytesIO(raw)
    version = np.lib.format.read_magic(buf)
    _, fortran, dtype = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                         else np.lib.format.read_array_header_2_0)(buf)
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": fortran,
               "shape": shape})
    return head.getvalue() + raw[buf.tell():]


@pytest.mark.parametrize("claim", ["both", "npy"])
def test_a_member_claiming_a_huge_array_is_refused_before_allocating_it(policy_bytes, claim):
    """Before: np.load believed the member's own header and tried to allocate terabytes (a
    MemoryError, reported as 'malformed'); with the manifest claiming the same, the member's
    size was checked against nothing.  Now the header is read first and compared with the
    manifest and with the bytes that follow it."""
    name = "steps/0/support_vectors.npy"
    raw = _members(policy_bytes)[name]
    F = np.load(io.BytesIO(raw)).shape[1]
    huge = _claiming_shape(raw, (10**11, F))
    fix = (lambda h: h["arrays"][name].update(shape=[10**11, F])) if claim == "both" else None
    msg = _rejects(_rebuild(policy_bytes, {name: huge}, header=fix))
    assert f"member {name}: not a plain numeric array (its data are not the size its " \
           f"header claims" in msg


def test_random_byte_flips_never_escape(policy, policy_bytes):
    # Some header bytes (times, version fields) are not checked: then the file must load to the
    # same policy; any other outcome must be a PolicyFileError.
    rng = np.random.default_rng(3)
    for pos in rng.integers(0, len(policy_bytes), 150):
        bad = bytearray(policy_bytes)
        bad[pos] ^= 1 << int(rng.integers(8))
        try:
            loaded = Policy.from_bytes(bytes(bad))
        except PolicyFileError:
            continue
        _assert_same(policy, loaded)


def test_added_and_missing_members(policy_bytes):
    members = _members(policy_bytes)
    assert "unexpected" in _rejects(_zip({**members, "extra.npy": _npy(np.zeros(3))}))
    _rejects(_rebuild(policy_bytes, drop=["steps/1/intercept.npy"]))
    _rejects(_rebuild(policy_bytes, drop=["policy.json"]))
    # A member listed twice.
    out = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with zipfile.ZipFile(out, "w") as zf:
            for name, raw in list(members.items()) + [("action_params.npy",
                                                       members["action_params.npy"])]:
                zf.writestr(name, raw)
    assert "duplicate members" in _rejects(out.getvalue())
    # A compressed member is refused before any is read, even one the reader would not read.
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
        zf.writestr("extra.bin", b"\0" * 100_000, compress_type=zipfile.ZIP_DEFLATED)
    assert "extra.bin: compressed members are not accepted" in _rejects(out.getvalue())


def test_foreign_zips_and_wrong_versions(policy_bytes):
    assert "no policy.json" in _rejects(_zip({"hello.txt": b"hi"}))
    buf = io.BytesIO()
    np.savez(buf, a=np.zeros(3))
    _rejects(buf.getvalue())
    _rejects(_zip({"policy.json": b'{"format": "something-else", "format_version": 1}'}))
    _rejects(_zip({"policy.json": b"[1, 2, 3]"}))
    _rejects(_zip({"policy.json": b"\xff\xfe not json"}))
    for v in (2, 0, "1", 1.0, True, None):
        msg = _rejects(_rebuild(policy_bytes, header=lambda h, v=v: h.update(format_version=v)))
        assert "version" in msg
    _rejects(_rebuild(policy_bytes, header=lambda h: h.update(format="slampilot-checkpoint")))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["training"].update(x=float("nan"))))


def test_inconsistent_contents_with_valid_hashes(policy, policy_bytes):
    m = _members(policy_bytes)
    n0 = policy.steps[0].n_classes
    cases = [
        {"steps/0/classes.npy": _npy(np.arange(n0, dtype="<i8") + 200)},  # labels > A
        {"steps/0/classes.npy": _npy(np.arange(n0, dtype="<i8")[::-1].copy())},  # unsorted
        {"steps/0/n_support.npy": _npy(np.ones(n0, dtype="<i8"))},  # sums differ
        {"steps/0/intercept.npy": _npy(np.zeros(3))},
        {"steps/0/dual_coef.npy": _npy(np.full(policy.steps[0].dual_coef.shape, np.nan))},
        {"steps/0/support_vectors.npy": _npy(policy.steps[0].support_vectors.astype("<f4"))},
        {"steps/0/support_vectors.npy": _npy(policy.steps[0].support_vectors.astype(">f8"))},
        {"action_params.npy": _npy(policy.params * 2)},
        {"action_params.npy": m["steps/0/dual_coef.npy"]},
    ]
    for replace in cases:
        _rejects(_rebuild(policy_bytes, replace))
    # Manifest lies about the shape/dtype of a correct member.
    _rejects(_rebuild(policy_bytes, header=lambda h: h["arrays"]["steps/0/intercept.npy"]
                      .update(shape=[1])))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["arrays"]["steps/0/intercept.npy"]
                      .update(dtype="<i8")))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["arrays"].pop("steps/2/classes.npy")))
    # Config and metadata.
    _rejects(_rebuild(policy_bytes, header=lambda h: h["config"]["svm"].update(C=-1.0)))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["config"]["psdp"].update(horizon=2)))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["config"].update(bogus=1)))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["steps"][0].update(gamma="x")))
    _rejects(_rebuild(policy_bytes, header=lambda h: h["steps"][1].update(kind="constant")))
    _rejects(_rebuild(policy_bytes, header=lambda h: h.update(steps="nope")))
    # Compressed members are refused (the writer stores them).
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, raw in m.items():
            zf.writestr(name, raw)
    _rejects(out.getvalue())


class _Evil:
    """Unpickling this opens (creates) ``path`` for writing: proof that code ran."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickles_are_never_run(policy_bytes, tmp_path):
    marker = tmp_path / "pwned"
    payload = pickle.dumps(_Evil(marker))
    probe = tmp_path / "probe"
    pickle.loads(pickle.dumps(_Evil(probe))).close()
    assert probe.exists()  # the payload is live: loading it as pickle would create the marker

    obj_npy = _npy(np.array([_Evil(marker), 1], dtype=object), allow_pickle=True)
    attempts = [
        payload,  # the whole file is a pickle
        _rebuild(policy_bytes, {"steps/0/intercept.npy": payload}),
        _rebuild(policy_bytes, {"steps/0/intercept.npy": obj_npy}),  # manifest says |O
        _rebuild(policy_bytes, {"steps/0/intercept.npy": obj_npy}, manifest_dtype="|O"),
        _rebuild(policy_bytes, {"steps/0/intercept.npy": obj_npy}, manifest_dtype="<f8"),
        _rebuild(policy_bytes, {"policy.json": payload}),
        _zip({**_members(policy_bytes), "evil.pkl": payload}),
        _zip({**_members(policy_bytes), "steps/0/extra.npy": obj_npy}),
    ]
    for data in attempts:
        _rejects(data)
        assert not marker.exists()


def test_policy_file_of_version_0_1_0_loads():
    """A file written by slampilot 0.1.0 (config keys ``actions.m0``/``actions.m1``, renamed
    since) loads, and decides as it did."""
    from pathlib import Path

    p = Policy.load(Path(__file__).resolve().parents[1] / "data" / "v0.1.0-one-step.policy")
    assert p.written_by == "0.1.0"
    assert p.config.actions.start_tangent == (0.25, 0.5, 1.0, 1.5, 2.0)
    assert p.n_actions == 160 and p.horizon == 1
    # Reading and writing again keeps every array, byte for byte.
    again = Policy.from_bytes(p.to_bytes())
    assert all(a.same_as(b) for a, b in zip(p.steps, again.steps))


def _address_space_limit(extra: int):
    """A context manager: the address space of this process capped at its size now plus
    ``extra`` bytes (so that code which reads without bound fails fast instead of taking the
    machine's memory)."""
    import contextlib
    import resource

    @contextlib.contextmanager
    def cap():
        with open("/proc/self/status") as f:
            size = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("VmSize:"))
        old = resource.getrlimit(resource.RLIMIT_AS)
        resource.setrlimit(resource.RLIMIT_AS, (size + extra, old[1]))
        try:
            yield
        finally:
            resource.setrlimit(resource.RLIMIT_AS, old)

    return cap()


# -- what is read as a policy file (reliability issue, case 13) ------------------------------------

def test_devices_fifos_and_huge_files_are_refused(tmp_path, policy_bytes, monkeypatch):
    import os

    from slampilot.learning import policy_file

    fifo = tmp_path / "fifo.policy"
    os.mkfifo(fifo)
    release_blocked_readers(fifo)
    with pytest.raises(PolicyFileError, match="FIFO, not a regular file"):
        Policy.load(fifo)  # refused at once, not waited on
    if os.path.exists("/dev/zero") and os.path.exists("/proc/self/status"):
        with _address_space_limit(1 << 30):
            with pytest.raises(PolicyFileError, match="device, not a regular file"):
                Policy.load("/dev/zero")  # refused, not read until memory runs out
    with pytest.raises(PolicyFileError, match="folder"):
        Policy.load(tmp_path)
    p = tmp_path / "p.policy"
    p.write_bytes(policy_bytes)
    monkeypatch.setattr(policy_file, "MAX_POLICY_BYTES", len(policy_bytes) - 1)
    with pytest.raises(PolicyFileError, match="larger than"):
        Policy.load(p)
    monkeypatch.setattr(policy_file, "MAX_POLICY_BYTES", len(policy_bytes))
    assert Policy.load(p).to_bytes() == policy_bytes


def test_bad_decisions_are_slampilot_errors_and_still_value_errors(policy_bytes):
    """The command line reports a SlampilotError on one line; callers that caught the
    ValueError these calls raised before still catch it."""
    from slampilot.errors import InputError, SlampilotError

    policy = Policy.from_bytes(policy_bytes)
    k = policy.lookahead
    for call in (lambda: policy.act(np.zeros(2), np.ones((k, 2))),
                 lambda: policy.act_batch(np.zeros((2, 3)), np.full((2, k, 2), np.nan)),
                 lambda: policy.votes_batch(np.zeros((2, 3)), np.ones((2, k, 2)), step=99)):
        with pytest.raises(InputError) as info:
            call()
        assert isinstance(info.value, SlampilotError) and isinstance(info.value, ValueError)
