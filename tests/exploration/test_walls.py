"""Walls in the obstacle file (``wall x1 y1 x2 y2 thickness``): their discs cover the wall's band,
bad walls are one-line errors, a leg driven at a wall collides without ever stepping across it,
a wall hides the landmarks behind it, and an exploration goes through a doorway."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import Config
from slampilot.controllers import from_spec
from slampilot.errors import DataError
from slampilot.exploration import explore, planner_from_name
from slampilot.models.obstacles import (MAX_OBSTACLES, WALL_STEP_FACTOR, inside_any,
                                        read_obstacle_file, wall_discs)
from slampilot.sim import BatchState, LegSimulator, Scenarios


@pytest.mark.parametrize("wall", [(1.0, 1.0, 9.0, 4.0, 0.3), (5.0, 5.0, 5.0, 5.2, 0.5),
                                  (2.0, 2.0, 2.0, 2.0, 0.4), (0.0, 7.0, 35.0, 7.0, 0.3)])
def test_wall_discs_cover_the_band(wall):
    x1, y1, x2, y2, t = wall
    d = wall_discs(*wall)
    assert np.all(d[:, 2] == t / 2)
    np.testing.assert_array_equal(d[0, :2], [x1, y1])
    np.testing.assert_array_equal(d[-1, :2], [x2, y2])
    assert np.all(np.hypot(*np.diff(d[:, :2], axis=0).T) <= t / 2 + 1e-12)
    # Every point within 0.43 t of the segment (the band's narrowest half-width, sqrt(3)/4 t,
    # less a little) is inside a disc.
    rng = np.random.default_rng(0)
    s = rng.uniform(0, 1, 4000)
    a = rng.uniform(-np.pi, np.pi, 4000)
    off = rng.uniform(0, 0.43 * t, 4000)
    pts = np.column_stack([x1 + s * (x2 - x1) + off * np.cos(a),
                           y1 + s * (y2 - y1) + off * np.sin(a)])
    assert inside_any(d, pts).all()


def test_walls_in_the_file(tmp_path):
    p = tmp_path / "room.obstacles"
    p.write_text("10 10 1.5\nWALL 0, 17.5, 15, 17.5, 0.3  # left of the door\n"
                 "wall 19 17.5 35 17.5 0.3\n")
    d = read_obstacle_file(p, 35.0, 0.3)
    np.testing.assert_array_equal(d[0], [10, 10, 1.5])
    np.testing.assert_array_equal(d[1:], np.concatenate([wall_discs(0, 17.5, 15, 17.5, 0.3),
                                                         wall_discs(19, 17.5, 35, 17.5, 0.3)]))


def test_too_many_discs_from_walls(tmp_path):
    p = tmp_path / "long.obstacles"
    # Each 35 m wall of 0.3 m is 235 discs: five of them pass the limit.
    p.write_text("".join(f"wall 0 {y} 35 {y} 0.3\n" for y in (3, 9, 15, 21, 27)))
    assert 4 * len(wall_discs(0, 0, 35, 0, 0.3)) <= MAX_OBSTACLES < 5 * len(
        wall_discs(0, 0, 35, 0, 0.3))
    with pytest.raises(DataError, match=f"more than {MAX_OBSTACLES} discs .walls included, "
                                        "line 5."):
        read_obstacle_file(p, 35.0, 0.3)


def _wall_world(tmp_path, extra="", **sections):
    p = tmp_path / "wall.obstacles"
    p.write_text("wall 0 17.5 35 17.5 0.3\n" + extra)
    return Config().replace(obstacles={"file": str(p), **sections.pop("obstacles", {})},
                            **sections), p


def test_a_leg_driven_at_a_wall_collides_and_never_crosses(tmp_path):
    cfg, _ = _wall_world(tmp_path)
    assert 0.3 == pytest.approx(WALL_STEP_FACTOR * cfg.robot.speed * cfg.robot.dt)
    sc = Scenarios.sample(cfg, 0, 24, 1)
    x = np.linspace(3, 32, 24)
    sc.start[:] = np.column_stack([x, np.full(24, 12.0), np.full(24, np.pi / 2)])
    sc.start_true[:] = sc.start
    sc.waypoints[:, 0] = np.column_stack([x, np.full(24, 23.0)])  # across the wall
    st = BatchState.fresh(cfg, sc)
    actions = np.arange(24) % 4 - 1  # the hand controller and three splines
    out = LegSimulator(cfg, threads=1).run(st, sc, 0, actions, record=True)
    for b in range(24):
        path = out.path(b)[:int(out.steps[b]) + 1]
        assert path[:, 1].max() < 17.5, b  # never beyond the wall's near face
    assert out.collided[actions == -1].all()  # hand drives straight at it


def test_a_wall_hides_the_landmarks_behind_it(tmp_path):
    cfg, _ = _wall_world(tmp_path, obstacles={"occlusion": True})
    open_cfg = cfg.replace(obstacles={"occlusion": False})
    sc = Scenarios.sample(cfg, 1, 8, 1)
    sc.landmarks[:, 0] = [17.5, 21.0]  # 4 m behind the wall
    sc.landmarks[:, 1:] = [17.5, 5.0]  # the others far below, out of range
    sc.start[:] = [17.5, 14.0, 0.0]
    sc.start_true[:] = sc.start
    sc.waypoints[:, 0] = [25.0, 14.0]
    seen = {}
    for name, c in (("occluded", cfg), ("open", open_cfg)):
        st = BatchState.fresh(c, sc)
        LegSimulator(c, threads=1).run(st, sc, 0, np.full(8, -1))
        seen[name] = st.slot_of[:, 0] >= 0
    assert not seen["occluded"].any() and seen["open"].all()


def test_exploring_through_a_doorway(tmp_path):
    p = tmp_path / "door.obstacles"
    p.write_text("wall 0 17.5 13 17.5 0.3\nwall 22 17.5 35 17.5 0.3\n")
    cfg = Config().replace(obstacles={"file": str(p), "occlusion": True})
    res = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 400.0, 2,
                  record=True)
    assert res.collisions == 0
    assert res.coverage > 0.9, (res.stop_reason, res.coverage)
    grid = res.grid
    below = grid.seen[grid.centres[..., 1] < 17.0].mean()
    above = grid.seen[grid.centres[..., 1] > 18.0].mean()
    assert below > 0.8 and above > 0.8


def test_a_thin_wall_is_refused_in_one_line(tmp_path, capsys):
    p = tmp_path / "thin.obstacles"
    p.write_text("wall 0 10 35 10 0.1\n")
    assert main(["drive", "--set", f"obstacles.file={p}"]) != 0
    err = capsys.readouterr().err
    assert "too thin (at least 0.3: 1.5 robot steps)" in err and err.count("\n") == 1


def test_after_a_bump_the_robot_maps_the_wall_again():
    """World 64 of the office comparison (docs/exploration.md): hand's estimate drifts while it
    maps a wall, a re-observation then corrects the estimate but not the wall, and every later
    plan drove into the true wall (42 collisions before obstacles were re-mapped after a bump).
    Re-mapped from where the robot stopped, the wall is avoided after the first collision."""
    from pathlib import Path

    from slampilot.config import load_config
    from slampilot.exploration.compare import world_seed

    root = Path(__file__).resolve().parents[2]
    office = f"obstacles.file={root / 'configs' / 'office.obstacles'}"
    # Obstacles kept where first found, legs never cut: the bump's re-mapping alone.
    cfg = load_config(root / "configs" / "explore.toml",
                      [office, "explore.obstacle_view=first", "explore.stop_jump=0"])
    res = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 150.0,
                  world_seed(14, 64))
    assert 1 <= res.collisions <= 2
    assert res.coverage > 0.95
    # The defaults (the latest view, legs cut when the estimate jumps): no collision there.
    cfg = load_config(root / "configs" / "explore.toml", [office])
    res = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 150.0,
                  world_seed(14, 64))
    assert res.collisions == 0 and res.coverage > 0.95
