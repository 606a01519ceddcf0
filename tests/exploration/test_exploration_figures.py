"""What the exploration figures draw, read back from their matplotlib artists: the map of the
leg asked for (not the run's last), coverage as unseen-is-grey, corridors of the configured
width, collisions counted up to that leg, and an animation frame that shows what the robot knew
when the leg began, with the robot where it is at that step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.patches import Polygon

from slampilot import Config
from slampilot.controllers import from_spec
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.figures import _draw_exploration_frame, draw_exploration
from slampilot.drawing import subplots

CFG = Config().replace(obstacles={"count": 3}, explore={"max_legs": 4})


@pytest.fixture(scope="module")
def run():
    r = explore(CFG, planner_from_name("frontier", CFG), from_spec("hand", CFG), 40.0, 3,
                record=True)
    assert r.legs >= 3
    # the maps of the first and the last leg differ, so that drawing one for the other shows
    assert not np.array_equal(np.isfinite(r.frames[0].landmarks[:, 0]),
                              np.isfinite(r.frames[-1].landmarks[:, 0]))
    return r


def _red_dots(ax) -> np.ndarray:
    """The landmark estimates drawn: the red '.' markers, (n, 2) in drawing order."""
    pts = [np.concatenate([ln.get_xdata(), ln.get_ydata()]) for ln in ax.lines
           if ln.get_marker() == "." and ln.get_color() == "tab:red"]
    return np.array(pts).reshape(-1, 2)


def _mapped(frame) -> np.ndarray:
    return frame.landmarks[np.isfinite(frame.landmarks).all(axis=1)]


def _corridor_widths(ax) -> list[float]:
    widths = []
    for p in ax.patches:
        if isinstance(p, Polygon):
            a_plus, _, _, a_minus = p.get_xy()[:4]
            widths.append(float(np.hypot(*(a_plus - a_minus))))
    return widths


@pytest.mark.parametrize("legs", [1, 2, None])
def test_the_map_drawn_is_the_one_at_the_end_of_the_leg_asked_for(run, legs):
    fig, ax = subplots()
    draw_exploration(ax, CFG, run, legs=legs)
    n = len(run.frames) if legs is None else legs
    frame = run.frames[n - 1]
    np.testing.assert_array_equal(_red_dots(ax), _mapped(frame))
    np.testing.assert_array_equal(ax.images[0].get_array(), ~frame.seen)  # grey: unseen
    assert _corridor_widths(ax) == pytest.approx([CFG.obstacles.corridor_width] * n)
    assert ax.get_xlabel().startswith(f"{run.timeline[n - 1]['path_length_m']:.0f} m, "
                                      f"coverage {run.timeline[n - 1]['coverage']:.0%}")


def test_the_collisions_shown_are_those_up_to_the_leg_drawn(run):
    timeline = [dict(t) for t in run.timeline]
    timeline[-1]["collided"] = True  # a bump on the last leg only
    bumped = dataclasses.replace(run, timeline=timeline)
    for legs, want in ((1, 0), (len(run.frames), 1 + sum(t["collided"] for t in run.timeline))):
        fig, ax = subplots()
        draw_exploration(ax, CFG, bumped, legs=legs)
        assert ax.get_xlabel().endswith(f"collisions {want}"), legs


@pytest.mark.parametrize("leg", [0, 1, 2])
def test_an_animation_frame_shows_the_map_as_the_leg_began_and_the_robot_at_its_step(run, leg):
    fig, ax = subplots()
    f = run.frames[leg]
    s = len(f.true_path) // 2
    _draw_exploration_frame(ax, CFG, run, leg, s)
    before = run.frames[leg - 1] if leg else None
    want = _mapped(before) if before is not None else np.zeros((0, 2))
    np.testing.assert_array_equal(_red_dots(ax), want)
    seen = before.seen if before is not None else np.zeros_like(f.seen)
    np.testing.assert_array_equal(ax.images[0].get_array(), ~seen)
    robots = [np.array([ln.get_xdata()[0], ln.get_ydata()[0]]) for ln in ax.lines
              if ln.get_marker() == "o" and len(ln.get_xdata()) == 1]
    np.testing.assert_array_equal(robots, [f.true_path[s, :2], f.est_path[s, :2]])
    assert _corridor_widths(ax) == pytest.approx([CFG.obstacles.corridor_width])
