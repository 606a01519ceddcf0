"""A fixed landmark layout (``world.landmark_file``): the file format and its errors, worlds
that hold exactly the file's landmarks on both noise layouts with every other draw as without
the file, the config's rules, and the commands that take it (train, evaluate, drive, explore;
reproduce refuses it)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import Config, config_from_dict, load_config
from slampilot.errors import ConfigError, DataError
from slampilot.learning import load_policy
from slampilot.models.world import MAX_LAYOUT_LANDMARKS, fixed_layout, read_landmark_file
from slampilot.sim import BatchState, LegSimulator, Scenarios
from slampilot.sim.scenarios import check_world_files

LAYOUT = np.array([[5.0, 5.0], [30.0, 5.0], [5.0, 30.0], [30.0, 30.0], [17.5, 17.5]])


@pytest.fixture
def layout_file(tmp_path):
    p = tmp_path / "beacons.txt"
    p.write_text("# four corners and the middle\n5 5\n30, 5\n\n5 30\n30 30   # corner\n"
                 "17.5 17.5\n", encoding="utf-8")
    return p


def layout_cfg(path, **sections):
    return Config().replace(world={"landmark_file": str(path), "landmarks": 5}, **sections)


def test_file_format(layout_file):
    np.testing.assert_array_equal(read_landmark_file(layout_file, 35.0), LAYOUT)
    # A byte-order mark and CRLF line ends are accepted.
    bom = layout_file.with_name("bom.txt")
    bom.write_bytes(b"\xef\xbb\xbf1 2\r\n3 4\r\n")
    np.testing.assert_array_equal(read_landmark_file(bom, 35.0), [[1.0, 2.0], [3.0, 4.0]])


@pytest.mark.parametrize("text, message", [
    ("", "no landmark in the file"),
    ("# only a comment\n\n", "no landmark in the file"),
    ("1 2 3\n", "line 1: expected two numbers x y, got 3 fields"),
    ("1 2\n4\n", "line 2: expected two numbers x y, got 1 fields"),
    ("1 two\n", "line 1: not a number in '1 two'"),
    ("1 nan\n", "line 1: values must be finite"),
    ("1 inf\n", "line 1: values must be finite"),
    ("1 2\n40 3\n", "line 2: (40, 3) is outside the 35 m world"),
    ("-0.5 3\n", "line 1: (-0.5, 3) is outside the 35 m world"),
    ("3 36\n", "line 1: (3, 36) is outside the 35 m world"),
    ("1 2\n3 -0.5\n", "line 2: (3, -0.5) is outside the 35 m world"),
])
def test_bad_files_name_the_line(tmp_path, text, message):
    p = tmp_path / "lm.txt"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(DataError) as err:
        read_landmark_file(p, 35.0)
    assert message in str(err.value) and str(p) in str(err.value)
    assert "\n" not in str(err.value)


def test_missing_too_many_and_binary(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_landmark_file(tmp_path / "none.txt", 35.0)
    many = tmp_path / "many.txt"
    many.write_text("1 1\n" * (MAX_LAYOUT_LANDMARKS + 1))
    with pytest.raises(DataError, match=f"more than {MAX_LAYOUT_LANDMARKS} landmarks"):
        read_landmark_file(many, 35.0)
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\xff\xfe1 2\n")
    with pytest.raises(DataError, match="not UTF-8"):
        read_landmark_file(binary, 35.0)


def test_an_edited_file_is_read_again(layout_file):
    assert len(read_landmark_file(layout_file, 35.0)) == 5
    layout_file.write_text("1 1\n2 2\n")
    np.testing.assert_array_equal(read_landmark_file(layout_file, 35.0), [[1, 1], [2, 2]])


def test_count_must_match(layout_file):
    with pytest.raises(ConfigError, match=r"holds 5 landmark\(s\), but the worlds have 15 "
                                          r"\(set world.landmarks = 5\)"):
        fixed_layout(layout_file, 35.0, 15)
    bad = Config().replace(world={"landmark_file": str(layout_file)})
    with pytest.raises(ConfigError, match="set world.landmarks = 5"):
        check_world_files(bad)
    with pytest.raises(ConfigError, match="set world.landmarks = 5"):
        Scenarios.sample(bad, 0, 2, 1)


@pytest.mark.parametrize("streams", ["tables", "counter"])
def test_worlds_hold_the_layout_and_every_other_draw(layout_file, streams):
    plain = Config().replace(world={"landmarks": 5}, noise={"streams": streams})
    fixed = layout_cfg(layout_file, noise={"streams": streams})
    a = Scenarios.sample(plain, 3, 6, 2, extra_waypoints=1)
    b = Scenarios.sample(fixed, 3, 6, 2, extra_waypoints=1)
    np.testing.assert_array_equal(b.landmarks, np.broadcast_to(LAYOUT, (6, 5, 2)))
    assert not np.array_equal(a.landmarks, b.landmarks)
    for name in ("start", "waypoints", "eps_motion", "eps_meas", "start_true"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    if streams == "counter":
        np.testing.assert_array_equal(a.noise_keys, b.noise_keys)


def test_legs_measure_the_layout(layout_file):
    """Driven on the layout, a leg's filter maps the file's landmarks (the only ones there)."""
    cfg = layout_cfg(layout_file)
    sc = Scenarios.sample(cfg, 0, 8, 1)
    st = BatchState.fresh(cfg, sc)
    LegSimulator(cfg, threads=1).run(st, sc, 0, np.full(8, -1))
    for b in range(8):
        seen = st.lm_of_slot[b][st.lm_of_slot[b] >= 0]
        assert len(seen) > 0
        est = np.array([st.mu[b, 3 + 2 * s: 5 + 2 * s] for s in range(len(seen))])
        err = np.linalg.norm(est - LAYOUT[seen], axis=1)
        assert err.max() < 3.0, err


def test_obstacles_keep_clear_of_the_layout(layout_file):
    cfg = layout_cfg(layout_file, obstacles={"count": 6, "clearance": 1.5})
    sc = Scenarios.sample(cfg, 1, 10, 1)
    gaps = (np.linalg.norm(sc.obstacles[:, :, None, :2] - LAYOUT[None, None], axis=-1)
            - sc.obstacles[:, :, None, 2])
    assert gaps.min() >= 1.5


def test_config_rules(layout_file):
    with pytest.raises(ConfigError, match="world.landmarks"):
        Config().replace(world={"landmark_file": str(layout_file), "landmarks": 0})
    with pytest.raises(ConfigError, match="psdp.resample_landmarks"):
        layout_cfg(layout_file, psdp={"resample_landmarks": True, "m2": 2})
    # Stored configs without the key are what they were before it existed; with it, it is kept.
    assert "landmark_file" not in Config().to_dict()["world"]
    cfg = layout_cfg(layout_file)
    assert cfg.to_dict()["world"]["landmark_file"] == str(layout_file)
    assert config_from_dict(cfg.to_dict()) == cfg


SMALL = ["actions.start_tangent=[0.5, 1.0]", "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]",
         "actions.arrival_tangent=[0.5, 1.0]", "psdp.m1=20", "psdp.chunk=10"]


def _sets(values):
    return [a for v in values for a in ("--set", v)]


def test_commands(tmp_path, layout_file, capsys):
    lm = [f"world.landmark_file={layout_file}", "world.landmarks=5"]
    pol = tmp_path / "p.policy"
    assert main(["train", *_sets(SMALL + lm), "--workers", "1", "--out", str(pol),
                 "--quiet"]) == 0
    assert load_policy(pol).config.world.landmark_file == str(layout_file)
    # evaluate splits its trials over the layout's own count, whatever eval.landmarks holds.
    out = tmp_path / "e.json"
    assert main(["evaluate", str(pol), "--trials", "4", "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["landmark_counts"] == [5]
    capsys.readouterr()
    # No output may overwrite the layout, whichever command.
    for argv in (["evaluate", str(pol), "--trials", "2", "--json", str(layout_file)],
                 ["drive", *_sets(lm), "--json", str(layout_file)],
                 ["explore", *_sets(lm), "--budget-m", "10", "--json", str(layout_file)],
                 ["train", *_sets(SMALL + lm), "--workers", "1", "--out", str(layout_file)]):
        assert main(argv) != 0, argv
        err = capsys.readouterr().err
        assert "landmark file" in err and err.count("\n") == 1, (argv, err)
    assert len(read_landmark_file(layout_file, 35.0)) == 5
    # A bad file is refused before any work, in one line.
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n")
    assert main(["train", *_sets(SMALL), "--set", f"world.landmark_file={bad}", "--set",
                 "world.landmarks=1", "--workers", "1", "--out", str(tmp_path / "q.policy"),
                 "--quiet"]) != 0
    err = capsys.readouterr().err
    assert "line 1: expected two numbers x y" in err and err.count("\n") == 1
    assert not (tmp_path / "q.policy").exists()
    assert main(["reproduce", *_sets(lm), "--out", str(tmp_path / "rep")]) != 0
    assert "world.landmark_file fixes them" in capsys.readouterr().err


EXPLORE = Path(__file__).resolve().parents[2] / "configs" / "explore.toml"


def test_explore_on_the_layout(layout_file, capsys, tmp_path):
    out = tmp_path / "x.json"
    cfg = load_config(EXPLORE, [f"world.landmark_file={layout_file}", "world.landmarks=5"])
    assert cfg.obstacles.count > 0
    assert main(["explore", "--config", str(EXPLORE), "--set",
                 f"world.landmark_file={layout_file}", "--set", "world.landmarks=5",
                 "--budget-m", "30", "--json", str(out), "--quiet"]) == 0
    res = json.loads(out.read_text())
    assert 0 < res["landmarks_mapped"] <= 5


# -- a sensor's blind zone: sensor.min_range ------------------------------------------------------

NEAR = np.array([[10.0, 10.0], [10.8, 10.0], [12.5, 10.0], [10.0, 13.5], [20.0, 20.0]])


@pytest.mark.parametrize("streams", ["tables", "counter"])
@pytest.mark.parametrize("kind", ["inekf", "ekf"])
def test_no_landmark_nearer_than_min_range_is_measured(tmp_path, streams, kind):
    """Hand and spline legs that start on a landmark, facing another 0.8 m away: a landmark is
    in a leg's map only if the true path came within ``min_range`` to ``max_range`` of it at
    some recorded step; without the blind zone the same legs' first look maps both."""
    p = tmp_path / "near.txt"
    p.write_text("\n".join(f"{x} {y}" for x, y in NEAR))
    base = {"world": {"landmark_file": str(p), "landmarks": len(NEAR), "size": 30.0},
            "noise": {"streams": streams}, "filter": {"kind": kind},
            "mdp": {"min_leg": 3.0, "max_leg": 6.0}}
    blind = Config().replace(**base, sensor={"min_range": 2.0, "max_range": 6.0})
    sc = Scenarios.sample(blind, 5, 40, 1)
    # Start every leg at landmark 0, facing landmark 1 (0.8 m away): both are in the blind zone.
    sc.start[:] = [10.0, 10.0, 0.0]
    sc.start_true[:] = [10.0, 10.0, 0.0]
    actions = np.arange(40) % 3 - 1  # hand (-1) and splines 0, 1
    st = BatchState.fresh(blind, sc)
    out = LegSimulator(blind, threads=1).run(st, sc, 0, actions, record=True)
    for b in range(40):
        path = out.path(b)[:int(out.steps[b]) + 1, :2]
        dist = np.linalg.norm(path[:, None, :] - NEAR[None], axis=-1)  # (steps + 1, N)
        could = ((dist >= 2.0) & (dist <= 6.0)).any(axis=0)
        mapped = st.slot_of[b] >= 0
        assert not (mapped & ~could).any(), (b, mapped, could)
    # The blind zone is what keeps them out: without it the first look maps landmark 1.
    seeing = Config().replace(**base, sensor={"max_range": 6.0})
    st0 = BatchState.fresh(seeing, sc)
    LegSimulator(seeing, threads=1).run(st0, sc, 0, actions)
    assert (st0.slot_of[:, 1] >= 0).all() and (st0.slot_of[:, 0] >= 0).all()


def test_min_range_config():
    with pytest.raises(ConfigError, match="sensor.min_range"):
        Config().replace(sensor={"min_range": 10.0})
    with pytest.raises(ConfigError, match="sensor.min_range"):
        Config().replace(sensor={"min_range": -0.1})
    assert "min_range" not in Config().to_dict()["sensor"]
    assert Config().replace(sensor={"min_range": 0.5}).to_dict()["sensor"]["min_range"] == 0.5
