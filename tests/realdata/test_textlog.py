"""A robot's own text log (``replay log``, ``fit-noise log``): the format read back bit for bit,
the same replay and fit as the same log in MRCLAM format, bad files as one-line errors."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from test_fit_noise_cli import _one_line_error, _run
from test_fit_noise_cli import write_log as write_mrclam
from test_noisefit import simulate_log

from slampilot.errors import DataError
from slampilot.realdata.log import RobotLog
from slampilot.realdata.replay import replay_log
from slampilot.realdata.textlog import MAX_LANDMARKS, load_log, write_log

#: Landmark ids unlike their indices, so that a mix-up of the two shows.
IDS = 100 + 7 * np.arange(15)


def _with_ids(log: RobotLog) -> RobotLog:
    return RobotLog(robot=log.robot, odometry=log.odometry, meas_time=log.meas_time,
                    meas_landmark=log.meas_landmark, meas_range=log.meas_range,
                    meas_bearing=log.meas_bearing, landmark_subjects=IDS,
                    landmarks_true=log.landmarks_true)


@pytest.fixture(scope="module")
def log():
    return _with_ids(simulate_log(seconds=300.0, seed=5))


@pytest.fixture
def folder(tmp_path, log):
    write_log(tmp_path / "mine", log)
    return tmp_path / "mine"


def test_a_written_log_reads_back_bit_for_bit(folder, log):
    back = load_log(folder, 1)
    for name in ("odometry", "meas_time", "meas_landmark", "meas_range", "meas_bearing",
                 "landmark_subjects", "landmarks_true"):
        np.testing.assert_array_equal(getattr(back, name), getattr(log, name), err_msg=name)
    assert back.meas_landmark.dtype == np.int64 and back.skipped_unknown == 0


def test_sightings_in_any_order_are_sorted_by_time_keeping_ties_in_order(folder, log):
    path = folder / "robot1_measurements.txt"
    lines = path.read_text().splitlines(keepends=True)
    rows = lines[1:]
    # Reverse the blocks of simultaneous sightings, keeping each block's own order.
    blocks: dict[str, list[str]] = {}
    for r in rows:
        blocks.setdefault(r.split()[0], []).append(r)
    path.write_text(lines[0] + "".join(x for k in reversed(list(blocks)) for x in blocks[k]))
    back = load_log(folder, 1)
    np.testing.assert_array_equal(back.meas_time, log.meas_time)
    np.testing.assert_array_equal(back.meas_landmark, log.meas_landmark)


def test_ids_missing_from_the_landmark_file_are_dropped_and_counted(folder, log):
    gt = folder / "landmarks.txt"
    lines = gt.read_text().splitlines(keepends=True)
    gt.write_text("".join(line for line in lines if not line.startswith(f"{IDS[3]} ")))
    back = load_log(folder, 1)
    assert back.skipped_unknown == int((log.meas_landmark == 3).sum()) > 0
    assert len(back.landmark_subjects) == 14 and IDS[3] not in back.landmark_subjects
    assert len(back.meas_time) == len(log.meas_time) - back.skipped_unknown


def test_without_a_landmark_file_every_sighted_id_is_a_landmark(folder, log):
    (folder / "landmarks.txt").unlink()
    back = load_log(folder, 1)
    sighted = np.unique(log.meas_landmark)
    np.testing.assert_array_equal(back.landmark_subjects, IDS[sighted])
    assert np.isnan(back.landmarks_true).all()
    np.testing.assert_array_equal(back.landmark_subjects[back.meas_landmark],
                                  IDS[log.meas_landmark])


def test_replay_log_is_the_replay_of_the_same_log_in_mrclam_format(folder, log, tmp_path,
                                                                    capsys):
    write_mrclam(tmp_path / "mrclam", log)
    reports = {}
    for fmt, where in (("log", folder), ("mrclam", tmp_path / "mrclam")):
        out = tmp_path / f"{fmt}.json"
        rc, _, err = _run(capsys, "replay", fmt, where, "--robot", 1, "--json", out)
        assert rc == 0, err
        reports[fmt] = json.loads(out.read_text())
    a, b = reports["log"], reports["mrclam"]
    for key in ("median_error_m", "rmse_m", "updates", "mean_nis", "landmarks_mapped"):
        assert a[key] == b[key], key
    # The same landmarks, each under its own data's number.
    mapped = IDS[np.unique(log.meas_landmark)].tolist()
    assert [d["subject"] for d in a["per_landmark"]] == mapped
    assert [d["error_m"] for d in a["per_landmark"]] == [d["error_m"] for d in b["per_landmark"]]
    direct = replay_log(load_log(folder, 1))
    assert direct.median_error_m == a["median_error_m"]


def test_replay_without_ground_truth_is_a_one_line_error(folder, capsys):
    (folder / "landmarks.txt").unlink()
    _one_line_error(*_run(capsys, "replay", "log", folder, "--robot", 1)[::2],
                    "in the ground truth")


def test_fit_noise_log_is_the_fit_of_the_same_log_in_mrclam_format(folder, log, tmp_path,
                                                                    capsys):
    """The fit needs no ground truth: without landmarks.txt, the same fit as from MRCLAM files
    (whose loader reads the same numbers)."""
    write_mrclam(tmp_path / "mrclam", log)
    (folder / "landmarks.txt").unlink()
    frags = {}
    for fmt, where in (("log", folder), ("mrclam", tmp_path / "mrclam")):
        out = tmp_path / f"{fmt}.toml"
        rc, _, err = _run(capsys, "fit-noise", fmt, where, "--robot", 1, "--bootstrap", 0,
                          "--latency", "none", "--cross-terms", "none", "--out", out, "--quiet")
        assert rc == 0, err
        frags[fmt] = tomllib.loads(out.read_text())
    assert frags["log"]["noise"] == frags["mrclam"]["noise"]
    assert frags["log"]["sensor"] == frags["mrclam"]["sensor"]
    assert frags["log"]["provenance"]["dataset"] == "mine"


@pytest.mark.parametrize("robot, needle", [(0, "robot numbers start at 1"),
                                           (2, "robot2_odometry.txt not found")])
def test_unknown_robot_is_a_one_line_error(folder, capsys, robot, needle):
    _one_line_error(*_run(capsys, "replay", "log", folder, "--robot", robot)[::2],
                    f"unknown robot {robot}", needle)


@pytest.mark.parametrize("name, line, text, needle", [
    ("robot1_measurements.txt", 3, "1000.5 seven 2.0 0.1\n", "field 2 is not a finite number"),
    ("robot1_measurements.txt", 3, "1000.5 100.5 2.0 0.1\n", "field 2 must be an integer"),
    ("robot1_measurements.txt", 3, f"1000.5 {IDS[0]} -2.0 0.1\n", "range must be positive"),
    ("robot1_odometry.txt", 4, "1.0 0.1 0.0\n", "time goes backwards"),
    ("landmarks.txt", 3, f"{IDS[0]} 1.0 2.0\n", f"landmark {IDS[0]} appears again"),
    ("landmarks.txt", 3, "5 1.0\n", "expected 3 fields"),
])
def test_bad_lines_name_the_file_and_line(folder, capsys, name, line, text, needle):
    path = folder / name
    lines = path.read_text().splitlines(keepends=True)
    lines[line - 1] = text
    path.write_text("".join(lines))
    for cmd in (["replay", "log", folder, "--robot", 1],
                ["fit-noise", "log", folder, "--robot", 1, "--out", folder / "x.toml"]):
        _one_line_error(*_run(capsys, *cmd)[::2], name, f"line {line}", needle)
    assert not (folder / "x.toml").exists()


def test_too_many_landmarks_is_refused(folder):
    (folder / "landmarks.txt").write_text(
        "".join(f"{i} {float(i)} 0.0\n" for i in range(MAX_LANDMARKS + 1)))
    with pytest.raises(DataError, match=f"at most {MAX_LANDMARKS}"):
        load_log(folder, 1)
    (folder / "landmarks.txt").unlink()
    (folder / "robot1_measurements.txt").write_text(
        "".join(f"1000.0 {i} 2.0 0.1\n" for i in range(MAX_LANDMARKS + 1)))
    with pytest.raises(DataError, match=f"{MAX_LANDMARKS + 1} landmarks sighted"):
        load_log(folder, 1)


def test_an_output_over_an_input_is_refused(folder, capsys):
    before = (folder / "robot1_odometry.txt").read_bytes()
    for cmd in (["replay", "log", folder, "--robot", 1, "--json",
                 folder / "robot1_odometry.txt"],
                ["fit-noise", "log", folder, "--robot", 1, "--out", folder / "landmarks.toml",
                 "--json", folder / "landmarks.txt"]):
        rc, _, err = _run(capsys, *cmd)
        assert rc != 0 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert (folder / "robot1_odometry.txt").read_bytes() == before
