"""``slampilot drive`` with a learned policy (``--controller policy:FILE``) and with a plot
(``--plot``): the actions are those of the policy file, step by step, on the trial the command
describes, and a plot changes nothing but the file it writes.

The expectation is a leg-by-leg drive written out here: a fresh filter on ``make_trial``'s trial,
at each leg ``Policy.act`` on the current estimate with the step for the legs remaining
(``pi_1`` then ``pi_2`` for a two-step policy over two legs), then ``LegSimulator.run``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import load_config
from slampilot.controllers import make_trial
from slampilot.learning import load_policy
from slampilot.learning.psdp import train_in_process
from slampilot.sim import BatchState, LegSimulator

SMALL = ["world.landmarks=8", "actions.start_tangent=[0.5, 1.0]",
         "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]", "actions.arrival_tangent=[0.5, 1.0]",
         "psdp.m1=30", "psdp.chunk=15", "psdp.horizon=2"]


@pytest.fixture(scope="module")
def two_step(tmp_path_factory):
    path = tmp_path_factory.mktemp("pol") / "two.policy"
    pol = train_in_process(load_config(None, SMALL))
    # Both steps must decide something other than one constant, or the order goes unseen.
    assert pol.steps[0].n_classes > 1 and pol.steps[1].n_classes > 1
    pol.save(path)
    return path


def _drive(capsys, *argv):
    rc = main(["drive", *map(str, argv)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return out


def _step(T: int, n: int, i: int) -> int:
    """0-based step for leg ``i`` of ``n`` of a ``T``-step policy: ``r = n - i`` legs remain,
    pi_{T-r+1} when ``r <= T``, else pi_1."""
    return max(T - (n - i), 0)


def _by_hand(policy, seed: int, legs: int):
    cfg = policy.config
    sim = LegSimulator(cfg)
    sc = make_trial(cfg, seed, legs)
    state = BatchState.fresh(cfg, sc)
    actions = []
    for leg in range(legs):
        step = _step(policy.horizon, legs, leg)
        wps = sc.waypoints[0, leg:leg + policy.lookahead]
        a, _ = policy.act(state.estimate[0].copy(), wps, step=step)
        sim.run(state, sc, leg, np.array([a]))
        actions.append(int(a))
    return actions, state.metrics(sc, cfg.world.size)


@pytest.mark.parametrize("legs", [1, 2, 3])
def test_drive_with_a_policy_file_takes_its_decisions(two_step, tmp_path, capsys, legs):
    out = tmp_path / "d.json"
    text = _drive(capsys, "--controller", f"policy:{two_step}", "--legs", legs, "--seed", 5,
                  "--json", out)
    d = json.loads(out.read_text())
    policy = load_policy(two_step)
    actions, m = _by_hand(policy, 5, legs)
    assert d["controller"] == "learned"
    assert (d["seed"], d["legs"]) == (5, legs)
    assert d["actions"] == actions
    for name in ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq"):
        assert d[name] == pytest.approx(float(m[name][0]), rel=1e-12), name
    assert f"actions           {' '.join(map(str, actions))}" in text


def test_step_rule_of_the_hand_drive():
    """The step taken above for leg ``i`` of ``n``: pi_{T-r+1} with r legs remaining, pi_1 past
    the horizon (0-based: T - r, at least 0)."""
    for T, n, want in ((2, 1, [1]), (2, 2, [0, 1]), (2, 3, [0, 0, 1]), (1, 2, [0, 0])):
        got = [_step(T, n, i) for i in range(n)]
        assert got == want


def _with_and_without(capsys, policy, tmp_path, *figure) -> dict:
    """The policy's two-leg drive of seed 9 with the ``figure`` flags and without: asserts that
    the printed report and the JSON are the same; the JSON."""
    plain, other = tmp_path / "plain.json", tmp_path / "other.json"
    argv = ("--controller", f"policy:{policy}", "--legs", 2, "--seed", 9, "--json")
    t1 = _drive(capsys, *argv, plain)
    t2 = _drive(capsys, *argv, other, *figure)
    assert t1 == t2 and json.loads(plain.read_text()) == json.loads(other.read_text())
    return json.loads(plain.read_text())


def test_drive_plot_is_written_and_changes_nothing_else(two_step, tmp_path, capsys):
    png = tmp_path / "trial.png"
    _with_and_without(capsys, two_step, tmp_path, "--plot", png)
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The hand controller and an SVG figure too.
    svg = tmp_path / "hand.svg"
    _drive(capsys, "--controller", "hand", "--seed", 9, "--plot", svg)
    assert svg.read_text().lstrip().startswith(("<?xml", "<svg"))


def test_drive_with_a_policy_uses_its_config_unless_told_otherwise(two_step, tmp_path, capsys):
    """Without ``--config`` the trial lives in the policy's world (8 landmarks here); ``--set``
    changes it."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    _drive(capsys, "--controller", f"policy:{two_step}", "--legs", 1, "--seed", 3, "--json", a)
    _drive(capsys, "--controller", f"policy:{two_step}", "--legs", 1, "--seed", 3, "--json", b,
           "--set", "noise.rot=0.6")
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    policy = load_policy(two_step)
    _, m = _by_hand(policy, 3, 1)
    assert da["map_sse"] == pytest.approx(float(m["map_sse"][0]), rel=1e-12)
    assert da["pose_uncertainty"] != db["pose_uncertainty"]


def test_a_plot_that_fails_to_save_leaves_the_json_written(tmp_path, capsys, monkeypatch):
    """The results are written before the figure, so a figure that cannot be saved (a full
    disk) loses nothing computed; a format that needs TeX (pgf) is refused before the work."""
    import slampilot.plots as plots

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "plot_trial", full_disk)
    out = tmp_path / "d.json"
    rc = main(["drive", "--legs", "1", "--json", str(out), "--plot", str(tmp_path / "d.png")])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1 and "No space left on device" in err
    assert json.loads(out.read_text())["legs"] == 1
    rc = main(["drive", "--legs", "1", "--json", str(tmp_path / "p.json"),
               "--plot", str(tmp_path / "d.pgf")])
    err = capsys.readouterr().err
    assert rc != 0 and "unsupported image format 'pgf'" in err and err.count("\n") == 1
    assert not (tmp_path / "p.json").exists()


def test_one_file_for_two_outputs_names_both_flags(tmp_path, capsys):
    """Before: "--plot: x.png is also the output of json" (the library's parameter name)."""
    same = tmp_path / "x.png"
    rc = main(["drive", "--legs", "1", "--plot", str(same), "--json", str(same)])
    err = capsys.readouterr().err.splitlines()
    assert rc == 2 and err == [f"slampilot: error: --plot: {same} is also the output of --json; "
                               f"give them different files"]
    assert not same.exists()


@pytest.mark.parametrize("theta, expect", [(0.5, 0.5), (0.5 + 2 * np.pi, 0.5),
                                           (-np.pi, -np.pi), (1e300, None)])
def test_a_start_heading_is_wrapped(theta, expect):
    """A heading outside [-pi, pi) is the same angle wrapped (left as given, 1e300 swallowed
    the filter's increments); one inside is kept bit for bit, and the caller's array as it was."""
    start = np.array([10.0, 10.0, theta])
    sc = make_trial(load_config(None, []), 3, 1, start=start)
    got = sc.start[0, 2]
    assert -np.pi <= got < np.pi and start[2] == theta
    if expect is not None and theta == expect:
        assert got == theta
    elif expect is not None:
        assert abs(got - expect) < 1e-12
    assert abs(((sc.start_true[0, 2] - got + np.pi) % (2 * np.pi)) - np.pi) < 0.5


def test_a_policy_is_not_driven_with_another_action_set(two_step):
    """Its action k would be another spline than the one it learned as k."""
    from slampilot.controllers import PolicyController, drive
    from slampilot.errors import SlampilotError

    policy = load_policy(two_step)
    other = policy.config.replace(actions={"arrival_tangent": [0.5, 1.5]})  # same count
    sc = make_trial(other, 3, 1)
    with pytest.raises(SlampilotError, match="other splines than the simulator's"):
        drive(LegSimulator(other), PolicyController(policy), sc, 1)
    more = policy.config.replace(actions={"arrival_tangent": [0.5, 1.0, 2.0]})
    with pytest.raises(SlampilotError, match="differ from the simulator's"):
        drive(LegSimulator(more), PolicyController(policy), make_trial(more, 3, 1), 1)


def test_a_policy_spec_is_refused_for_a_config_of_other_actions(two_step):
    """``policy:FILE`` checks the policy's actions against the config when the controller is
    made, before any trial is drawn or driven."""
    from slampilot.controllers import from_spec
    from slampilot.errors import SlampilotError

    policy = load_policy(two_step)
    assert from_spec(f"policy:{two_step}", policy.config).name
    other = policy.config.replace(actions={"arrival_tangent": [0.5, 1.5]})  # same count
    with pytest.raises(SlampilotError, match=r"policy .*other splines than the config's"):
        from_spec(f"policy:{two_step}", other)
    more = policy.config.replace(actions={"arrival_tangent": [0.5, 1.0, 2.0]})
    with pytest.raises(SlampilotError, match=r"differ from the config's \d+"):
        from_spec(f"policy:{two_step}", more)


def test_drive_legs_and_make_trial_waypoints_are_checked():
    from slampilot.controllers import HandController, drive
    from slampilot.errors import SlampilotError

    cfg = load_config(None, [])
    sc = make_trial(cfg, 3, 2)
    with pytest.raises(SlampilotError, match="legs must be an integer, got 1.7"):
        drive(LegSimulator(cfg), HandController(), sc, 1.7)
    with pytest.raises(SlampilotError, match=r"shape \(K, 2\), got \(2, 3\)"):
        make_trial(cfg, 3, 1, waypoints=[[1, 2, 3], [4, 5, 6]])
    one = make_trial(cfg, 3, 1, waypoints=(14.0, 9.0))  # one point, as a pair
    assert one.waypoints[0, 0].tolist() == [14.0, 9.0]


# -- the animation (--animate) ---------------------------------------------------------------------

def test_drive_animation_is_a_gif_and_changes_nothing_else(two_step, tmp_path, capsys):
    from PIL import Image

    gif = tmp_path / "trial.gif"
    steps = _with_and_without(capsys, two_step, tmp_path, "--animate", gif)["steps"]
    with Image.open(gif) as im:
        assert im.format == "GIF"
        # One frame per two steps of each leg, give or take a leg's ends (the final frames,
        # which hold the map, are one picture that the GIF may store once).
        assert steps // 2 - 2 <= im.n_frames <= steps // 2 + 2 * 2 + 13


def test_drive_animation_needs_a_gif_and_says_so_before_the_work(tmp_path, capsys):
    out = tmp_path / "d.json"
    rc = main(["drive", "--legs", "1", "--json", str(out), "--animate", str(tmp_path / "d.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err == f"slampilot: error: --animate: {tmp_path / 'd.png'}: expected a " \
                              f".gif file\n"
    assert not out.exists()


@pytest.mark.parametrize("settings", [["world.landmarks=8"],
                                      ["world.landmarks=15", "obstacles.count=6",
                                       "obstacles.occlusion=true", "sensor.fov_deg=120"]])
def test_the_animations_measured_landmarks_are_those_the_filter_saw(settings):
    """The animation recomputes from the true path which landmarks the sensor measured at each
    step (range, field of view, line of sight); over the trial they are the filter's map."""
    from slampilot.controllers import HandController, drive
    from slampilot.plots import trial_measured

    cfg = load_config(None, settings)
    for seed in range(4):
        sc = make_trial(cfg, seed, 3)
        res = drive(LegSimulator(cfg), HandController(), sc, 3, record=True)
        seen = np.zeros(sc.landmarks.shape[1], dtype=bool)
        for leg in res.legs:
            seen |= trial_measured(cfg, sc, leg.path(0, "true"), 0).any(axis=0)
        np.testing.assert_array_equal(seen, res.state.slot_of[0] >= 0)


def test_the_animation_hides_a_landmark_behind_an_obstacle_as_the_sensor_does():
    """A landmark 5 m ahead with a disc half-way, on a short leg beside it: the filter never
    sees it with occlusion, nor does the animation's recomputation."""
    from slampilot.config import Config
    from slampilot.controllers import HandController, drive
    from slampilot.plots import trial_measured
    from slampilot.sim import Scenarios

    for occlusion, want in ((False, True), (True, False)):
        cfg = Config().replace(world={"landmarks": 1}, obstacles={"occlusion": occlusion})
        sc = Scenarios.sample(cfg, seed=0, count=1, legs=1)
        sc.start[0] = sc.start_true[0] = (10.0, 10.0, 0.0)
        sc.landmarks[0, 0] = (15.0, 10.0)
        sc.waypoints[0, 0] = (10.0, 11.2)
        sc.obstacles = np.array([[[12.5, 10.0, 1.5]]])
        res = drive(LegSimulator(cfg), HandController(), sc, 1, record=True)
        seen = trial_measured(cfg, sc, res.legs[0].path(0, "true"), 0).any(axis=0)
        assert bool(res.state.slot_of[0, 0] >= 0) is want and bool(seen[0]) is want


def test_an_unrecorded_trial_cannot_be_animated(tmp_path):
    from slampilot.controllers import HandController, drive
    from slampilot.errors import SlampilotError
    from slampilot.plots import animate_trial

    cfg = load_config(None, ["world.landmarks=8"])
    sc = make_trial(cfg, 0, 1)
    res = drive(LegSimulator(cfg), HandController(), sc, 1)
    with pytest.raises(SlampilotError, match="record=True"):
        animate_trial(cfg, sc, res, tmp_path / "x.gif")
    assert not (tmp_path / "x.gif").exists()


def test_an_animation_keeps_to_its_frame_budget(tmp_path):
    """The GIF writer holds every frame in memory: a long trial is drawn at a coarser stride,
    keeping its first and last pictures, instead of thousands of frames."""
    from slampilot.controllers import HandController, drive
    from slampilot.drawing import MAX_ANIMATION_FRAMES, animation_ticks
    from slampilot.plots import animate_trial

    assert animation_ticks([5, 3], 2) == [(0, 0), (0, 2), (0, 4), (1, 0), (1, 2)]
    long = animation_ticks([400] * 60, 2)
    assert len(long) == MAX_ANIMATION_FRAMES and long[0] == (0, 0) and long[-1] == (59, 399)
    assert long == sorted(long) and len(set(long)) == len(long)
    cfg = load_config(None, ["world.landmarks=8"])
    sc = make_trial(cfg, 1, 3)
    res = drive(LegSimulator(cfg), HandController(), sc, 3, record=True)
    assert animate_trial(cfg, sc, res, tmp_path / "t.gif", fps=2, max_frames=9) == 9 + 2


# -- other controllers on the same trial (--versus) ------------------------------------------------

def _column(res, name: str) -> dict:
    return {"controller": name, **res.summary(0), "actions": res.actions[0].tolist()}


def test_drive_versus_drives_each_controller_on_the_same_trial(two_step, tmp_path, capsys):
    """The first controller's figures are its drive alone, to the bit; each rival's are its own
    drive on that trial (the policy's world and noise); the table marks each row's lowest."""
    from slampilot.controllers import FixedAction, HandController, drive

    alone, both = tmp_path / "alone.json", tmp_path / "both.json"
    argv = ("--controller", f"policy:{two_step}", "--legs", 2, "--seed", 9, "--json")
    _drive(capsys, *argv, alone)
    text = _drive(capsys, *argv, both, "--versus", "hand", "--versus", "action:1")
    a, b = json.loads(alone.read_text()), json.loads(both.read_text())
    versus = b.pop("versus")
    assert a == b
    cfg = load_policy(two_step).config
    sc = make_trial(cfg, 9, 2)
    for got, ctl in zip(versus, (HandController(), FixedAction(1))):
        assert got == _column(drive(LegSimulator(cfg), ctl, sc, 2), ctl.name)
    lines = text.splitlines()
    assert lines[1].split() == ["learned", "hand", "action:1"]
    columns = [a, *versus]
    for key in ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq"):
        cells = next(line for line in lines if line.startswith(key + " ")).split()[1:4]
        values = [c[key] for c in columns]
        assert [c.endswith("*") for c in cells] == [v == min(values) for v in values], key
    assert lines[-3:] == [f"actions {c['controller']}: {' '.join(map(str, c['actions']))}"
                          for c in columns]


def test_a_rival_that_looks_further_ahead_gets_its_waypoints(two_step, tmp_path, capsys):
    """A hand drive in a one-step config beside the two-step policy: the trial holds the
    policy's second waypoint of the last leg (sampled, not the last one repeated), and every
    column is its drive on that trial."""
    from slampilot.controllers import HandController, PolicyController, drive

    policy = load_policy(two_step)
    config = tmp_path / "c.toml"
    config.write_text(policy.config.to_toml())
    out = tmp_path / "d.json"
    _drive(capsys, "--config", config, "--set", "psdp.horizon=1", "--legs", 2, "--seed", 4,
           "--versus", f"policy:{two_step}", "--json", out)
    d = json.loads(out.read_text())
    cfg = load_config(str(config), ["psdp.horizon=1"])
    sc = make_trial(cfg, 4, 2, lookahead=2)
    assert sc.waypoints.shape == (1, 3, 2) and make_trial(cfg, 4, 2).waypoints.shape == (1, 2, 2)
    hand = drive(LegSimulator(cfg), HandController(), sc, 2)
    learned = drive(LegSimulator(cfg), PolicyController(policy), sc, 2)
    assert d["versus"] == [_column(learned, "learned")]
    assert {k: v for k, v in d.items() if k not in ("seed", "legs", "versus")} == \
        _column(hand, "hand")


def test_make_trial_lookahead_is_checked_and_the_configs_by_default():
    from slampilot.errors import SlampilotError

    cfg = load_config(None, ["psdp.horizon=2"])
    same = make_trial(cfg, 3, 2, lookahead=2)
    assert _same_trial(make_trial(cfg, 3, 2), same)
    for bad in (0, 1.5, "2"):
        with pytest.raises(SlampilotError, match="lookahead"):
            make_trial(cfg, 3, 2, lookahead=bad)


def _same_trial(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f))
               for f in ("landmarks", "start", "start_true", "waypoints", "eps_motion",
                         "eps_meas"))


@pytest.mark.parametrize("argv, needle", [
    (["--versus", "hand"], "--versus hand: named twice (with --controller or --versus)"),
    (["--controller", "oracle", "--versus", "hand", "--versus", "hand"],
     "--versus hand: named twice"),
    (["--versus", "action:1", "--versus", "action:2", "--versus", "action:3",
      "--versus", "action:4"], "--versus: at most 3 controllers beside --controller, got 4"),
    (["--versus", "walk"], "controller 'walk': expected"),
    (["--versus", "action:1", "--animate", "x.png"], "--animate: x.png: expected a .gif file"),
])
def test_drive_versus_refusals_are_one_line_and_before_the_work(tmp_path, capsys, argv, needle):
    out = tmp_path / "d.json"
    rc = main(["drive", "--legs", "1", "--json", str(out), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1, err
    assert not out.exists()


def test_no_output_overwrites_a_versus_policy(two_step, tmp_path, capsys):
    """Each rival's policy file is an input, whatever follows it (a rival after it without a
    policy once took its place in the check)."""
    before = two_step.read_bytes()
    rc = main(["drive", "--legs", "1", "--versus", f"policy:{two_step}", "--versus", "action:1",
               "--json", str(two_step)])
    err = capsys.readouterr().err
    assert rc == 2 and "is the policy of --versus 1" in err and err.count("\n") == 1, err
    assert two_step.read_bytes() == before


def test_two_policies_are_told_apart_by_their_specs(two_step, tmp_path, capsys):
    """Both are "learned"; their columns are named by their specs (here one policy file under
    two names: the same decisions, so the same figures)."""
    import shutil

    other = tmp_path / "again.policy"
    shutil.copyfile(two_step, other)
    out = tmp_path / "d.json"
    text = _drive(capsys, "--controller", f"policy:{two_step}", "--versus", f"policy:{other}",
                  "--legs", 1, "--seed", 2, "--json", out)
    d = json.loads(out.read_text())
    assert (d["controller"], d["versus"][0]["controller"]) == (f"policy:{two_step}",
                                                               f"policy:{other}")
    assert {k: v for k, v in d["versus"][0].items() if k != "controller"} == \
        {k: d[k] for k in d["versus"][0] if k != "controller"}
    assert f"policy:{other}" in text.splitlines()[1]


def test_drive_versus_plot_and_animation_draw_every_controller(two_step, tmp_path, capsys):
    """--plot draws them on one map; --animate side by side, one panel each (the width of a
    panel per controller), and neither changes the figures."""
    from PIL import Image

    png, gif = tmp_path / "v.png", tmp_path / "v.gif"
    plain, other = tmp_path / "plain.json", tmp_path / "other.json"
    argv = ("--controller", f"policy:{two_step}", "--versus", "hand", "--legs", 1, "--seed", 9,
            "--start", "10,10,0", "--waypoints", "14,12")  # a short leg: a few frames to draw
    t1 = _drive(capsys, *argv, "--json", plain)
    t2 = _drive(capsys, *argv, "--json", other, "--plot", png, "--animate", gif)
    assert t1 == t2 and plain.read_text() == other.read_text()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    steps = max(json.loads(plain.read_text())["steps"],
                json.loads(plain.read_text())["versus"][0]["steps"])
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.size[0] > 1.7 * im.size[1]
        assert steps // 2 - 2 <= im.n_frames <= steps // 2 + 2 + 13


def test_comparison_ticks_run_in_lockstep_and_keep_to_the_budget():
    from slampilot.drawing import MAX_ANIMATION_FRAMES, comparison_ticks

    # Two legs of 3 and 2 rows (a leg's step 0 is the last of the one before) against one of 4.
    assert comparison_ticks([[3, 2], [4]], 1, 100) == [
        ((0, 0), (0, 0)), ((0, 1), (0, 1)), ((0, 2), (0, 2)), ((1, 1), (0, 3))]
    # The shorter holds its last step while the longer goes on; every other step and the last.
    assert comparison_ticks([[2], [6]], 2, 100) == [
        ((0, 0), (0, 0)), ((0, 1), (0, 2)), ((0, 1), (0, 4)), ((0, 1), (0, 5))]
    long = comparison_ticks([[400] * 30, [300] * 30], 2, MAX_ANIMATION_FRAMES // 2)
    assert len(long) == MAX_ANIMATION_FRAMES // 2
    assert long[0] == ((0, 0), (0, 0)) and long[-1] == ((29, 399), (29, 299))


def test_animate_comparison_refuses_what_it_cannot_draw(tmp_path):
    from slampilot.controllers import HandController, drive
    from slampilot.errors import InputError, SlampilotError
    from slampilot.plots import animate_comparison

    cfg = load_config(None, ["world.landmarks=8"])
    sc = make_trial(cfg, 1, 2)
    one = drive(LegSimulator(cfg), HandController(), sc, 1, record=True)
    two = drive(LegSimulator(cfg), HandController(), sc, 2, record=True)
    unrecorded = drive(LegSimulator(cfg), HandController(), sc, 1)
    gif = tmp_path / "c.gif"
    for results, match in (([], "1 to 4 results"), ([one] * 5, "1 to 4 results"),
                           ([one, two], "different numbers of legs"),
                           ([one, unrecorded], "record=True")):
        with pytest.raises(SlampilotError, match=match):
            animate_comparison(cfg, sc, results, gif)
    with pytest.raises(InputError, match="max_frames"):
        animate_comparison(cfg, sc, [one, one], gif, max_frames=0)
    assert not gif.exists()
    assert animate_comparison(cfg, sc, [one, one], gif, fps=2, max_frames=5) == 7
    assert gif.exists()


@pytest.mark.parametrize("hold", [0, 3])
def test_save_animation_writes_the_bytes_of_matplotlibs_pillow_writer(tmp_path, hold):
    """Each frame rendered once (FuncAnimation's save renders each twice) and the held ones
    not at all, yet the file matplotlib's writer makes of the same frames, ``hold`` copies of
    the last one included, to the byte."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from PIL import Image

    from slampilot.errors import InputError
    from slampilot.drawing import save_animation, subplots

    def figure():
        fig, ax = subplots(figsize=(1.0, 0.8))
        fig.set_dpi(40)
        return fig, ax

    def drawer(ax, n):
        def draw(t):
            ax.clear()
            ax.plot([0, min(t, n - 1)], [0, 1], "k-")
            ax.set_xlim(-1, 4)
        return draw

    fig, ax = figure()
    ours = tmp_path / "ours.gif"
    assert save_animation(fig, drawer(ax, 3), 3, ours, fps=5, hold=hold) == 3 + hold
    fig, ax = figure()
    theirs = tmp_path / "theirs.gif"
    FuncAnimation(fig, drawer(ax, 3), frames=3 + hold).save(theirs, writer=PillowWriter(fps=5))
    assert ours.read_bytes() == theirs.read_bytes()
    with Image.open(ours) as im:
        assert im.n_frames == 3
        im.seek(2)
        assert im.info["duration"] == 200 * (hold + 1)
    for bad in ({"count": 0}, {"fps": 0}, {"hold": -1}, {"hold": 1.5}):
        with pytest.raises(InputError, match=next(iter(bad))):
            save_animation(fig, drawer(ax, 3), **{"count": 3, "path": tmp_path / "b.gif",
                                                  "fps": 5, **bad})
    assert not (tmp_path / "b.gif").exists()
