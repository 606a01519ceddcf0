"""Obstacle geometry, the obstacle file format, and obstacles in the compiled leg kernel:
collisions end a leg with the robot outside every disc, occlusion hides landmarks, the corridor
is measured as the distance of the true path from the leg's line, and with the penalty off (or
no obstacles) every result is the same bit for bit as without the check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, strategies as st

from slampilot import BatchState, Config, LegSimulator, Scenarios
from slampilot.config import load_config
from slampilot.errors import ConfigError, DataError
from slampilot.models.obstacles import (inside_any, inside_any_nb, polylines_clearance,
                                        read_obstacle_file, sample_discs, gap_blocked_nb,
                                        segment_distance, segment_distance_nb, segments_blocked,
                                        segments_clearance, write_obstacle_file)

coord = st.floats(-5.0, 40.0, allow_nan=False)
radius = st.floats(0.05, 5.0, allow_nan=False)


@given(ax=coord, ay=coord, bx=coord, by=coord, cx=coord, cy=coord, r=radius)
def test_segment_blocked_agrees_with_dense_sampling(ax, ay, bx, by, cx, cy, r):
    disc = np.array([[cx, cy, r]])
    a, b = np.array([ax, ay]), np.array([bx, by])
    gap = float(segments_clearance(disc, a[None], b[None])[0])
    # The compiled and the array forms agree, and both agree with the gap.
    assert gap_blocked_nb(disc, ax, ay, bx, by) == bool(segments_blocked(disc, a[None],
                                                                             b[None])[0])
    assert gap_blocked_nb(disc, ax, ay, bx, by) == (gap < 0.0)
    # The gap is the nearest sampled point's distance to the edge, to within the sampling step.
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    pts = a + t * (b - a)
    sampled = float(np.min(np.hypot(*(pts - [cx, cy]).T)) - r)
    step = float(np.hypot(*(b - a))) / 4000
    assert sampled - step - 1e-9 <= gap <= sampled + 1e-9


@given(px=coord, py=coord, ax=coord, ay=coord, bx=coord, by=coord)
def test_segment_distance_compiled_equals_array(px, py, ax, ay, bx, by):
    d_nb = segment_distance_nb(px, py, ax, ay, bx, by)
    d_np = float(segment_distance(np.array([px, py]), [ax, ay], [bx, by]))
    assert d_nb == pytest.approx(d_np, rel=1e-12, abs=1e-12)
    # Never farther than either end, never negative.
    assert 0.0 <= d_nb <= min(np.hypot(px - ax, py - ay), np.hypot(px - bx, py - by)) + 1e-12


@given(x=coord, y=coord, cx=coord, cy=coord, r=radius)
def test_inside_any_compiled_equals_array(x, y, cx, cy, r):
    d = np.array([[cx, cy, r], [cx + 10.0, cy, r]])
    assert inside_any_nb(d, x, y) == bool(inside_any(d, np.array([x, y])))
    assert inside_any_nb(d, x, y) == (np.hypot(x - cx, y - cy) < r
                                      or np.hypot(x - cx - 10.0, y - cy) < r)


def _gaps_numpy(d, a, b):
    """The array formula of the gaps, written out here as the reference."""
    u = b - a
    uu = np.einsum("si,si->s", u, u)
    rel = d[None, :, :2] - a[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(uu[:, None] > 0, np.einsum("ski,si->sk", rel, u) / uu[:, None], 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(rel[..., 0] - t * u[:, None, 0], rel[..., 1] - t * u[:, None, 1]) - d[:, 2]


def test_compiled_line_of_sight_and_inside_equal_the_array_formulas_bit_for_bit():
    """The compiled forms that the coverage grid calls decide exactly as the array formulas,
    including discs whose edge is within a few ulps of the segment (where a squared-distance
    shortcut alone could go the other way)."""
    rng = np.random.default_rng(7)
    S, K = 3000, 40
    a = rng.uniform(0, 35, (S, 2))
    b = a + rng.uniform(-6, 6, (S, 2))
    b[:50] = a[:50]  # zero-length segments
    d = np.column_stack([rng.uniform(0, 35, (K, 2)), rng.uniform(0.05, 3, K)])
    want = (_gaps_numpy(d, a, b) < 0.0).any(axis=1)
    np.testing.assert_array_equal(segments_blocked(d, a, b), want)
    assert want.any() and not want.all()
    np.testing.assert_array_equal(segments_blocked(d, a, b), segments_clearance(d, a, b) < 0.0)
    # A disc put on the edge of segment s: its radius the distance to the closest point,
    # nudged by -2..2 ulps; the compiled test decides each as the formula does.
    gaps = _gaps_numpy(d, a, b)
    decided = set()
    for s_ in range(200):
        k = s_ % K
        r = gaps[s_, k] + d[k, 2]
        radii = [r]
        for step in (np.inf, 0.0):
            x = r
            for _ in range(2):
                x = np.nextafter(x, step)
                radii.append(x)
        for radius in radii:
            one = np.array([[d[k, 0], d[k, 1], radius]])
            ref = _gaps_numpy(one, a[s_:s_ + 1], b[s_:s_ + 1])[0, 0] < 0.0
            assert segments_blocked(one, a[s_:s_ + 1], b[s_:s_ + 1])[0] == ref
            decided.add(bool(ref))
    assert decided == {True, False}
    pts = rng.uniform(0, 35, (50, 60, 2))
    q = (pts[..., None, 0] - d[:, 0]) ** 2 + (pts[..., None, 1] - d[:, 1]) ** 2
    np.testing.assert_array_equal(inside_any(d, pts), np.any(q < d[:, 2] ** 2, axis=-1))
    assert inside_any(d, pts).shape == (50, 60)
    assert inside_any(np.zeros((0, 3)), pts).shape == (50, 60)


def test_polylines_clearance_is_the_least_segment_gap():
    rng = np.random.default_rng(8)
    discs = np.column_stack([rng.uniform(0, 20, (12, 2)), rng.uniform(0.2, 2.0, 12)])
    paths = np.cumsum(rng.normal(0.0, 0.4, (30, 25, 2)), axis=1) + 10.0
    lengths = rng.integers(1, 26, 30)
    got = polylines_clearance(discs, paths, lengths)
    for c in range(30):
        p = paths[c, :lengths[c]]
        if len(p) == 1:  # a single point: its own gap
            want = float(np.min(np.hypot(*(discs[:, :2] - p[0]).T) - discs[:, 2]))
        else:
            want = float(segments_clearance(discs, p[:-1], p[1:]).min())
        assert got[c] == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert polylines_clearance(np.zeros((0, 3)), paths, lengths).tolist() == [np.inf] * 30
    with pytest.raises(ValueError, match="lengths must be 1 to 25"):
        polylines_clearance(discs, paths, np.zeros(30, dtype=int))
    with pytest.raises(ValueError, match="expected"):
        polylines_clearance(discs, paths[:, :, :1], lengths)


def test_no_discs_block_nothing():
    empty = np.zeros((0, 3))
    assert not gap_blocked_nb(empty, 0.0, 0.0, 1.0, 1.0)
    assert not inside_any_nb(empty, 0.0, 0.0)
    assert np.isinf(segments_clearance(empty, [[0.0, 0.0]], [[1.0, 1.0]])).all()


def test_sampled_discs_keep_clear_and_do_not_overlap():
    rng = np.random.default_rng(5)
    keep = rng.uniform(0, 35, (15, 2))
    d = sample_discs(rng, 10, 35.0, 0.5, 2.0, keep, 1.0)
    assert d.shape == (10, 3)
    assert np.all((d[:, 2] >= 0.5) & (d[:, 2] <= 2.0))
    gaps = np.hypot(keep[:, None, 0] - d[:, 0], keep[:, None, 1] - d[:, 1]) - d[:, 2]
    assert gaps.min() >= 1.0
    centre = np.hypot(d[:, None, 0] - d[:, 0], d[:, None, 1] - d[:, 1])
    np.fill_diagonal(centre, np.inf)
    assert np.all(centre >= d[:, 2][:, None])  # no centre inside another disc
    with pytest.raises(ConfigError, match="obstacles.count"):
        sample_discs(np.random.default_rng(0), 50, 5.0, 2.0, 2.0, keep[:1] % 5, 1.0)


def test_obstacle_file_round_trip(tmp_path):
    p = tmp_path / "world.obstacles"
    p.write_text("# pillars\n10 10 1.5\n\n20.5, 8, 0.8  # a comment\n")
    d = read_obstacle_file(p, 35.0)
    np.testing.assert_array_equal(d, [[10, 10, 1.5], [20.5, 8, 0.8]])
    q = tmp_path / "copy.obstacles"
    write_obstacle_file(q, d)
    np.testing.assert_array_equal(read_obstacle_file(q, 35.0), d)


@pytest.mark.parametrize("text, message", [
    ("10 10\n", r"line 1: expected three numbers x y r, got 2 fields"),
    ("1 2 3\n10 x 1\n", r"line 2: not a number"),
    ("10 10 0\n", r"line 1: the radius must be from 1e-06 to the world's size 35 m, got 0"),
    # r * r is inf (every point inside) or zero (no point inside): no disc a file means.
    ("10 10 1e308\n", r"line 1: the radius must be from 1e-06 .* got 1e\+308"),
    ("10 10 1e-320\n", r"line 1: the radius must be from 1e-06 .* got 9.99989e-321"),
    ("wall 0 1 2 3 1e300\n", r"line 1: the wall's thickness must be from 2e-06 to twice"),
    # float() reads these; the file format's numbers are plain decimals.
    ("1_0 10 1\n", r"line 1: not a number in '1_0 10 1'"),
    ("\uff11\uff10 10 1\n", r"line 1: not a number"),
    ("10 10 nan\n", r"line 1: values must be finite"),
    ("50 10 1\n", r"line 1: centre \(50, 10\) is outside the 35 m world"),
    ("wall 0 1 2 3\n", r"line 1: wall: expected five numbers x1 y1 x2 y2 thickness, got 4"),
    ("wall 0 1 2 3 0.1\n", r"line 1: the wall's thickness 0.1 is too thin \(at least 0.3: "
                           r"1.5 robot steps\)"),
    ("wall 0 1 2 3 0\n", r"line 1: the wall's thickness 0 is too thin"),
    ("1 1 1\nwall 0 1 40 3 0.5\n", r"line 2: the wall's end \(40, 3\) is outside the 35 m"),
    ("wall 0 1 2 x 0.5\n", r"line 1: not a number"),
])
def test_obstacle_file_errors_name_the_line(tmp_path, text, message):
    p = tmp_path / "bad.obstacles"
    p.write_text(text)
    with pytest.raises(DataError, match=message) as err:
        read_obstacle_file(p, 35.0, 0.3)  # the thinnest wall at SPEC's 0.2 m step
    assert "\n" not in str(err.value)


def test_obstacle_file_missing_or_binary(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_obstacle_file(tmp_path / "nope", 35.0)
    p = tmp_path / "bin"
    p.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DataError, match="not UTF-8"):
        read_obstacle_file(p, 35.0)


@pytest.mark.parametrize("override, key", [
    ("obstacles.count=-1", "obstacles.count"), ("obstacles.min_radius=0", "obstacles.min_radius"),
    ("obstacles.max_radius=0.1", "obstacles.max_radius"),
    ("obstacles.corridor_width=0", "obstacles.corridor_width"),
    ("obstacles.corridor_penalty=-1", "obstacles.corridor_penalty"),
    ("explore.cell=0", "explore.cell"), ("explore.min_step=0.5", "explore.min_step"),
    ("obstacles.colour=1", "obstacles.colour"),
    ("explore.action_clearance=-0.1", "explore.action_clearance"),
    ("explore.clearance_sigmas=-1", "explore.clearance_sigmas"),
    ("explore.screen_actions=1", "explore.screen_actions"),
])
def test_config_keys_are_validated(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(None, [override])


def test_default_sections_are_not_stored():
    # A config without obstacles is stored exactly as before the sections existed.
    d = Config().to_dict()
    assert "obstacles" not in d and "explore" not in d
    cfg = Config().replace(obstacles={"count": 3})
    assert cfg.to_dict()["obstacles"]["count"] == 3
    assert load_config(None, ["obstacles.count=3"]) == cfg


def _hash_run(sim, cfg, sc, actions):
    state = BatchState.fresh(cfg, sc)
    outs = [sim.run(state, sc, leg, actions) for leg in range(sc.legs)]
    return state, outs


def test_corridor_check_and_zero_penalty_change_nothing():
    cfg = Config()
    sc = Scenarios.sample(cfg, seed=2, count=40, legs=2)
    actions = np.arange(40) % 161 - 1
    s0, o0 = _hash_run(LegSimulator(cfg), cfg, sc, actions)
    s1, o1 = _hash_run(LegSimulator(cfg, corridors=True), cfg, sc, actions)
    for a, b in [(s0.mu, s1.mu), (s0.P, s1.P), (s0.true_pose, s1.true_pose)]:
        np.testing.assert_array_equal(a, b)
    for a, b in zip(o0, o1):
        np.testing.assert_array_equal(a.reward, b.reward)
        np.testing.assert_array_equal(a.steps, b.steps)
    assert not o0[0].corridor_exit.any() and not o0[0].deviation.any()  # unchecked
    assert o1[0].deviation.max() > 0  # checked
    # The same draws with obstacles sampled on top: landmarks, start, waypoints, noise equal.
    sc2 = Scenarios.sample(cfg.replace(obstacles={"count": 4}), seed=2, count=40, legs=2)
    for name in ("landmarks", "start", "waypoints", "eps_motion", "eps_meas", "start_true"):
        np.testing.assert_array_equal(getattr(sc, name), getattr(sc2, name))
    assert sc2.obstacles.shape == (40, 4, 3)


def test_corridor_penalty_is_subtracted_per_exit():
    base = Config().replace(obstacles={"corridor_width": 2.0})
    pen = base.replace(obstacles={"corridor_width": 2.0, "corridor_penalty": 7.0})
    sc = Scenarios.sample(base, seed=4, count=60, legs=1)
    actions = np.arange(60) * 3 % 160
    _, (o0,) = _hash_run(LegSimulator(base, corridors=True), base, sc, actions)
    _, (o1,) = _hash_run(LegSimulator(pen), pen, sc, actions)
    np.testing.assert_array_equal(o0.corridor_exit, o1.corridor_exit)
    assert 0 < o1.corridor_exit.sum() < 60
    np.testing.assert_allclose(o0.reward - o1.reward, 7.0 * o1.corridor_exit, rtol=0, atol=1e-12)
    # An exit is an estimated position farther than w / 2 from the leg's line.
    np.testing.assert_array_equal(o1.corridor_exit, o1.deviation > 1.0)


def test_recorded_deviation_is_the_estimated_paths_distance_from_the_line():
    cfg = Config().replace(obstacles={"corridor_width": 2.0})
    sim = LegSimulator(cfg, corridors=True)
    sc = Scenarios.sample(cfg, seed=1, count=6, legs=1)
    state = BatchState.fresh(cfg, sc)
    start = state.mu[:, :2].copy()
    out = sim.run(state, sc, 0, np.array([-1, 0, 17, 60, 101, 150]), record=True)
    for b in range(6):
        path = out.path(b, "est")[1:, :2]
        want = segment_distance(path, start[b], sc.waypoints[b, 0]).max()
        assert out.deviation[b] == pytest.approx(want, rel=1e-12)


def test_collisions_end_the_leg_outside_every_obstacle():
    cfg = Config().replace(obstacles={"count": 10, "max_radius": 2.5, "clearance": 0.5})
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=7, count=200, legs=1)
    state = BatchState.fresh(cfg, sc)
    out = sim.run(state, sc, 0, np.arange(200) % 161 - 1, record=True)
    assert out.collided.sum() > 5
    assert np.all(out.failed[out.collided])
    for b in range(200):
        path = out.path(b, "true")[:, :2]
        inside = inside_any(sc.obstacles[b], path)
        assert not inside.any()  # a colliding step is taken back
        if not out.collided[b]:
            # A leg that did not collide never came inside: the same path is clear.
            assert not inside.any()
    # A collided leg stops early: the robot stands where it was when it hit.
    b = int(np.flatnonzero(out.collided)[0])
    np.testing.assert_array_equal(state.true_pose[b], out.path(b, "true")[-1])


def test_occlusion_hides_landmarks_behind_obstacles():
    cfg = Config().replace(world={"landmarks": 1})
    occ = cfg.replace(obstacles={"occlusion": True})
    sc = Scenarios.sample(cfg, seed=0, count=1, legs=1)
    # A landmark 5 m ahead, a disc half-way between, the waypoint beside the robot's start
    # so that the leg is short and the disc stays in the way.
    sc.start[0] = sc.start_true[0] = (10.0, 10.0, 0.0)
    sc.landmarks[0, 0] = (15.0, 10.0)
    sc.waypoints[0, 0] = (10.0, 11.2)
    sc.obstacles = np.array([[[12.5, 10.0, 1.5]]])
    for c, seen in [(cfg, True), (occ, False)]:
        state = BatchState.fresh(c, sc)
        LegSimulator(c).run(state, sc, 0, np.array([-1]))
        assert bool(state.seen[0, 0]) is seen


def test_the_sensor_and_the_figures_agree_on_a_disc_that_grazes_the_line_of_sight():
    """A disc whose edge the line of sight from the start just touches (its radius the
    distance of its centre from the line, as ``hypot`` gives it): the squared-distance test
    the kernel once had hid the landmark there while the figures' ``segments_blocked`` showed
    it measured. One test now decides both. The robot then drives up into the disc's shadow,
    so the sightings from the start are the only ones."""
    from slampilot.plots import trial_measured

    ax, ay, bx, by, cx, cy = 10.0, 10.0, 15.0, 10.5, 12.0, 11.065
    ux, uy = bx - ax, by - ay
    t = ((cx - ax) * ux + (cy - ay) * uy) / (ux * ux + uy * uy)
    dx, dy = cx - ax - t * ux, cy - ay - t * uy
    r = float(np.hypot(dx, dy))
    assert dx * dx + dy * dy < r * r  # the tie the two tests once settled apart
    cfg = Config().replace(world={"landmarks": 1}, obstacles={"occlusion": True})
    sc = Scenarios.sample(cfg, seed=0, count=1, legs=1)
    sc.start[0] = sc.start_true[0] = (ax, ay, 0.0)
    sc.landmarks[0, 0] = (bx, by)
    sc.waypoints[0, 0] = (ax, ay + 1.2)
    sc.obstacles = np.array([[[cx, cy, r]]])
    assert not segments_blocked(sc.obstacles[0], [[ax, ay]], [[bx, by]])[0]
    state = BatchState.fresh(cfg, sc)
    out = LegSimulator(cfg).run(state, sc, 0, np.array([-1]), record=True)
    measured = trial_measured(cfg, sc, out.path(0, "true"), 0)
    assert measured[0, 0] and not measured[-1, 0]
    assert bool(state.seen[0, 0])


def test_a_world_from_an_obstacle_file_keeps_its_start_clear(tmp_path):
    f = tmp_path / "big.obstacles"
    f.write_text("17.5 17.5 10\n5 5 2\n")
    cfg = Config().replace(obstacles={"file": str(f), "clearance": 1.0})
    sc = Scenarios.sample(cfg, seed=3, count=30, legs=1)
    assert sc.obstacles.shape == (30, 2, 3)
    np.testing.assert_array_equal(sc.obstacles[7], [[17.5, 17.5, 10.0], [5.0, 5.0, 2.0]])
    gaps = np.hypot(sc.start[:, None, 0] - sc.obstacles[:, :, 0],
                    sc.start[:, None, 1] - sc.obstacles[:, :, 1]) - sc.obstacles[:, :, 2]
    assert gaps.min() >= 1.0
    # The same seed gives the same worlds.
    again = Scenarios.sample(cfg, seed=3, count=30, legs=1)
    np.testing.assert_array_equal(sc.start, again.start)
    np.testing.assert_array_equal(sc.start_true, again.start_true)


def test_a_wall_of_too_many_discs_is_refused_before_they_are_made(tmp_path):
    # a 1.4 km wall 1 mm thick is 2.8 million discs: counted, not built (it took gigabytes)
    import tracemalloc

    from slampilot.errors import DataError
    from slampilot.models.obstacles import MAX_OBSTACLES, read_obstacle_file

    p = tmp_path / "wall.obstacles"
    p.write_text("wall 0 0 1000 1000 0.001\n")
    tracemalloc.start()
    try:
        with pytest.raises(DataError, match=f"more than {MAX_OBSTACLES} discs"):
            read_obstacle_file(p, 1000.0, 0.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000
