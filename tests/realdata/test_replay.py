"""Real-data replay (``slampilot replay mrclam``): loader, filter loop, alignment, CLI errors.

The MRCLAM checks need ``../shared/data/mrclam/MRCLAM_Dataset1`` beside the repository and are
skipped without it; everything else runs on small synthetic logs written to ``tmp_path``.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from _fifo import release_blocked_readers
from slampilot.cli import main
from slampilot.errors import DataError
from slampilot.realdata.mrclam import load_robot
from slampilot.realdata.tables import read_table
from slampilot.realdata.replay import rigid_align, robust_align

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
needs_data = pytest.mark.skipif(
    not (DATA / "Barcodes.dat").exists(),
    reason="MRCLAM data not found at ../shared/data/mrclam/MRCLAM_Dataset1 (beside the repo)")

JSON_KEYS = {"robot", "landmarks_mapped", "median_error_m", "rmse_m", "per_landmark", "outliers",
             "runtime_s", "updates", "gated", "mean_nis", "filter_kind", "latency_s",
             "sightings_outside_odometry"}


# -- a small synthetic data set in MRCLAM format ---------------------------------------------------

def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def write_synthetic(folder: Path, robot: int = 1, seconds: float = 40.0) -> np.ndarray:
    """Write a noise-free MRCLAM-format log of a robot driving a circle; return the landmarks.

    Measurements sit exactly on odometry timestamps, and the true pose is integrated with the
    same translate-then-turn steps the filter uses, so the replay should map almost exactly.
    """
    folder.mkdir(parents=True, exist_ok=True)
    header = "# synthetic\n# produced by test_replay\n"
    subjects = np.arange(1, 21)
    barcodes = 100 + 3 * subjects  # deliberately unlike the subject numbers
    (folder / "Barcodes.dat").write_text(
        header + "".join(f"  {s} \t {b}\n" for s, b in zip(subjects, barcodes)))
    ang = np.linspace(0, 2 * np.pi, 15, endpoint=False)
    rad = np.where(np.arange(15) % 2 == 0, 3.0, 4.5)
    lms = np.column_stack([1.0 + rad * np.cos(ang), -0.5 + rad * np.sin(ang)])
    (folder / "Landmark_Groundtruth.dat").write_text(
        header + "".join(f"  {s} \t {x:.8f} \t {y:.8f} \t 0.0001 \t 0.0001\n"
                         for s, (x, y) in zip(range(6, 21), lms)))
    t0, dt = 1248272272.0, 0.01
    n = int(seconds / dt)
    t = t0 + dt * np.arange(n)
    times = np.round(t, 3)
    v, w = 0.25, 0.15
    odo_lines, meas_lines = [], []
    # The robot's own frame starts at the origin; the world pose of that origin is arbitrary.
    pose = np.zeros(3)
    start_world = (1.2, -0.4, 0.7)
    R0 = _rot(start_world[2])
    lm_robotframe = (lms - start_world[:2]) @ R0  # landmarks in the robot's start frame
    for k in range(n):
        odo_lines.append(f"{times[k]:.3f} \t {v:.3f} \t {w:.3f}\n")
        if k % 25 == 0:
            d = lm_robotframe - pose[:2]
            r = np.hypot(d[:, 0], d[:, 1])
            b = (np.arctan2(d[:, 1], d[:, 0]) - pose[2] + np.pi) % (2 * np.pi) - np.pi
            for j in np.nonzero(r < 5.0)[0]:
                meas_lines.append(f"{times[k]:.3f} \t {barcodes[j + 5]} \t {r[j]:.9f} \t "
                                  f"{b[j]:.9f}\n")
            # A sighting of another robot and an unknown barcode: both must be skipped.
            meas_lines.append(f"{times[k]:.3f} \t {barcodes[1]} \t 2.0 \t 0.1\n")
            meas_lines.append(f"{times[k]:.3f} \t 999 \t 2.0 \t 0.1\n")
        if k + 1 < n:
            h = times[k + 1] - times[k]
            pose = np.array([pose[0] + v * h * np.cos(pose[2]), pose[1] + v * h * np.sin(pose[2]),
                             pose[2] + w * h])
    (folder / f"Robot{robot}_Odometry.dat").write_text(header + "".join(odo_lines))
    (folder / f"Robot{robot}_Measurement.dat").write_text(header + "".join(meas_lines))
    return lms


@pytest.fixture
def synth(tmp_path):
    folder = tmp_path / "synth"
    write_synthetic(folder)
    return folder


def _run(capsys, *argv):
    rc = main(["replay", "mrclam", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def _assert_one_line_error(rc, out, err, *needles):
    assert rc != 0
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("slampilot: error:")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


# -- alignment ------------------------------------------------------------------------------------

def test_rigid_align_recovers_known_transform():
    rng = np.random.default_rng(0)
    src = rng.uniform(-5, 5, size=(12, 2))
    R_true, t_true = _rot(2.3), np.array([4.0, -1.5])
    R, t = rigid_align(src, src @ R_true.T + t_true)
    np.testing.assert_allclose(R, R_true, atol=1e-12)
    np.testing.assert_allclose(t, t_true, atol=1e-12)


def test_rigid_align_never_reflects():
    rng = np.random.default_rng(1)
    src = rng.uniform(-5, 5, size=(10, 2))
    mirrored = src * [1.0, -1.0]  # best unconstrained fit would be a reflection
    R, _ = rigid_align(src, mirrored)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R.T @ R, np.eye(2), atol=1e-12)


def test_robust_align_flags_swapped_pair_and_fits_the_rest():
    rng = np.random.default_rng(2)
    true = rng.uniform(-6, 6, size=(15, 2))
    R_true, t_true = _rot(-0.8), np.array([0.5, 2.0])
    est = (true - t_true) @ R_true + rng.normal(scale=0.02, size=true.shape)
    true_swapped = true.copy()
    true_swapped[[5, 11]] = true[[11, 5]]
    R, t, err, out = robust_align(est, true_swapped)
    assert set(np.nonzero(out)[0]) == {5, 11}
    assert np.median(err[~out]) < 0.05
    np.testing.assert_allclose(R, R_true, atol=0.02)


# -- loader ---------------------------------------------------------------------------------------

def test_loader_maps_barcodes_and_skips_robots(synth):
    log = load_robot(synth, 1)
    assert log.meas_landmark.min() >= 0 and log.meas_landmark.max() <= 14
    assert log.skipped_robot > 0 and log.skipped_unknown > 0
    assert np.all(np.diff(log.meas_time) >= 0)


def test_read_table_names_file_and_line(tmp_path):
    p = tmp_path / "t.dat"
    p.write_text("# header\n1 2 3\n\n4 5 x\n")
    with pytest.raises(DataError, match=r"t\.dat: line 4"):
        read_table(p, 3)
    p.write_text("# header\n1 2 3\n4 5\n")
    with pytest.raises(DataError, match=r"t\.dat: line 3: expected 3 fields"):
        read_table(p, 3)


@pytest.mark.parametrize("field", ["1_0", "\uff12", "\u0661\u0660"])
def test_read_table_reads_plain_decimals_only(tmp_path, field):
    """float() reads "1_0" as 10 and full-width or Arabic-Indic digits as numbers; a data
    file's numbers are ASCII decimals (the other text formats refuse the same)."""
    p = tmp_path / "t.dat"
    p.write_text(f"1 2 3\n4 {field} 6\n", encoding="utf-8")
    with pytest.raises(DataError, match=r"t\.dat: line 2: field 2 is not a finite number"):
        read_table(p, 3)


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
def test_read_table_reads_every_kind_of_line_end(tmp_path, end):
    """Unix, Windows and old-Mac (CR only) line ends: the same rows and line numbers (the rows
    reserved are counted from every CR and LF)."""
    p = tmp_path / "t.dat"
    p.write_bytes(end.join(["1 2", "3 4", "# a comment", "5 6", ""]).encode())
    data, lines = read_table(p, 2, return_lines=True)
    np.testing.assert_array_equal(data, [[1, 2], [3, 4], [5, 6]])
    np.testing.assert_array_equal(lines, [1, 2, 4])


def test_read_table_skips_a_byte_order_mark(tmp_path):
    """Some editors save UTF-8 with a byte-order mark: before, it made the first line's first
    field "not a finite number" (or a comment line a line of one field)."""
    p = tmp_path / "t.dat"
    for text in ("1248272272.841 2 3\n4 5 6\n", "# header\n1 2 3\n4 5 6\n"):
        p.write_bytes(b"\xef\xbb\xbf" + text.encode())
        np.testing.assert_array_equal(read_table(p, 3)[-1], [4, 5, 6])


# -- synthetic end to end -------------------------------------------------------------------------

def test_synthetic_replay_maps_exactly(synth, tmp_path, capsys):
    out_json = tmp_path / "out" / "r.json"
    rc, out, err = _run(capsys, synth, "--robot", 1, "--json", out_json,
                        "--plot", tmp_path / "out" / "r.png")
    assert rc == 0, err
    rep = json.loads(out_json.read_text())
    assert set(rep) == JSON_KEYS
    assert rep["landmarks_mapped"] == 15 and rep["outliers"] == []
    assert rep["median_error_m"] < 0.01
    assert (tmp_path / "out" / "r.png").stat().st_size > 0
    assert "median error" in out and "runtime" in out


def test_sightings_outside_the_odometry_are_counted_and_named(synth, tmp_path, capsys):
    """Before: skipped without a count, and a log whose sightings all fall outside was
    reported as 'only 0 landmarks both mapped', which did not say why."""
    meas = synth / "Robot1_Measurement.dat"
    lines = meas.read_text().splitlines(keepends=True)
    last = float((synth / "Robot1_Odometry.dat").read_text().splitlines()[-1].split()[0])
    meas.write_text("".join(lines) + f"{last + 10:.3f} \t 118 \t 2.0 \t 0.1\n")  # subject 6
    out = tmp_path / "r.json"
    rc, _, err = _run(capsys, synth, "--robot", 1, "--json", out)
    assert rc == 0, err
    rep = json.loads(out.read_text())
    assert rep["sightings_outside_odometry"] == 1 and rep["landmarks_mapped"] == 15
    odo = synth / "Robot1_Odometry.dat"
    odo_lines = odo.read_text().splitlines(keepends=True)
    odo.write_text("".join(odo_lines[:2]) + "".join(  # every row at the first stamp
        f"{odo_lines[2].split()[0]} \t 0.250 \t 0.150\n" for _ in odo_lines[2:]))
    rc, _, err = _run(capsys, synth, "--robot", 1)
    _assert_one_line_error(rc, "", err, "only 0 landmarks both mapped")
    assert "sightings fall outside the odometry's time span" in err


# -- bad input ------------------------------------------------------------------------------------

def test_missing_folder(tmp_path, capsys):
    _assert_one_line_error(*_run(capsys, tmp_path / "nope", "--robot", 1), "not found")


def test_empty_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    _assert_one_line_error(*_run(capsys, tmp_path / "empty", "--robot", 1), "empty")


def test_missing_file(synth, capsys):
    (synth / "Landmark_Groundtruth.dat").unlink()
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1), "Landmark_Groundtruth.dat")


@pytest.mark.parametrize("robot", [0, 7, 2])  # 2: a valid number whose files are absent
def test_unknown_robot(synth, capsys, robot):
    _assert_one_line_error(*_run(capsys, synth, "--robot", robot), f"unknown robot {robot}")


@pytest.mark.parametrize("name, line, text", [
    ("Robot1_Odometry.dat", 9, "1248272272.050 \t 0.250 \t oops\n"),
    ("Robot1_Odometry.dat", 5, "1248272272.000 \t 0.250\n"),
    ("Robot1_Measurement.dat", 6, "1248272272.000 \t 118 \t 2.0 \t nan\n"),
    ("Barcodes.dat", 7, "3 41 extra\n"),
    # Two barcodes of subject 6 (line 8 is its first): before, landmark 20's sightings were
    # merged into landmark 6 and the replay reported a wrong map with exit status 0.
    ("Barcodes.dat", 22, "6 199\n"),
    ("Robot1_Odometry.dat", 9, "1248272272.050 \t 0.2_50 \t 0.150\n"),
])
def test_malformed_line_names_file_and_line(synth, tmp_path, capsys, name, line, text):
    path = synth / name
    lines = path.read_text().splitlines(keepends=True)
    lines[line - 1] = text
    path.write_text("".join(lines))
    out_json = tmp_path / "r.json"
    out_json.write_text('{"previous": true}\n')
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1, "--json", out_json),
                           name, f"line {line}")
    # The earlier report is untouched and no temporary file is left beside it.
    assert out_json.read_text() == '{"previous": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "synth"]


def test_unsupported_plot_format(synth, tmp_path, capsys):
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1, "--plot", tmp_path / "map.xyz"),
                           "unsupported image format")


def test_no_json_written_on_error(tmp_path, capsys):
    out_json = tmp_path / "r.json"
    _run(capsys, tmp_path / "nope", "--robot", 1, "--json", out_json)
    assert not out_json.exists()


# -- the real data --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def mrclam_reports(tmp_path_factory):
    out = tmp_path_factory.mktemp("mrclam")
    reports = {}
    for robot in range(1, 6):
        path = out / f"robot{robot}.json"
        assert main(["replay", "mrclam", str(DATA), "--robot", str(robot),
                     "--json", str(path)]) == 0
        reports[robot] = json.loads(path.read_text())
    return reports


@needs_data
@pytest.mark.parametrize("robot", range(1, 6))
def test_mrclam_map_accuracy(mrclam_reports, robot):
    rep = mrclam_reports[robot]
    assert set(rep) == JSON_KEYS
    assert rep["robot"] == robot
    assert rep["landmarks_mapped"] == 15
    assert len(rep["per_landmark"]) == 15
    assert all(set(d) == {"subject", "error_m"} for d in rep["per_landmark"])
    assert rep["median_error_m"] <= 0.12
    assert rep["sightings_outside_odometry"] == 0  # what replay.py's docstring says
    # The ground truth of 11 and 17 is swapped in this copy (see the data README).
    assert {11, 17} <= set(rep["outliers"])


@needs_data
def test_mrclam_runtime_reported(mrclam_reports):
    # Lenient: the acceptance figure is 2 s per robot; the compiled loop takes ~0.02 s, so only a
    # gross regression (e.g. falling back to object mode or timing the compile) trips this.
    assert all(0 < rep["runtime_s"] <= 2.0 for rep in mrclam_reports.values())


@needs_data
def test_mrclam_copy_with_bad_line(tmp_path, capsys):
    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("Barcodes.dat", "Landmark_Groundtruth.dat", "Robot4_Odometry.dat"):
        shutil.copy(DATA / name, folder / name)
    lines = (DATA / "Robot4_Measurement.dat").read_text().splitlines(keepends=True)
    lines[99] = "1248272300.000 \t 72 \t 2.0\n"
    (folder / "Robot4_Measurement.dat").write_text("".join(lines))
    _assert_one_line_error(*_run(capsys, folder, "--robot", 4),
                           "Robot4_Measurement.dat", "line 100")


# -- overflowing data and settings (reliability issue, case 8) -------------------------------------

def _replace_line(path: Path, line: int, text: str) -> None:
    lines = path.read_text().splitlines(keepends=True)
    lines[line - 1] = text
    path.write_text("".join(lines))


def _first_data_line(path: Path) -> int:
    return next(i for i, ln in enumerate(path.read_text().splitlines(), 1)
                if ln.strip() and not ln.startswith("#"))


def test_overflowing_range_is_a_data_error(synth, capsys):
    meas = synth / "Robot1_Measurement.dat"
    no = _first_data_line(meas)
    t, code, _, b = meas.read_text().splitlines()[no - 1].split()
    _replace_line(meas, no, f"{t} {code} 1e300 {b}\n")
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1), "Robot1_Measurement.dat",
                           f"line {no}", "range")


def test_overflowing_speed_is_a_data_error(synth, capsys):
    odo = synth / "Robot1_Odometry.dat"
    no = _first_data_line(odo) + 10
    t = odo.read_text().splitlines()[no - 1].split()[0]
    _replace_line(odo, no, f"{t} 1e300 0.1\n")
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1), "Robot1_Odometry.dat",
                           f"line {no}", "speed")


@pytest.mark.parametrize("flag, value", [("--trans-noise", "1e308"), ("--rot-noise", "1e308"),
                                         ("--range-std", "1e-300"), ("--bearing-std", "1e300"),
                                         ("--floor-xy", "1e200"), ("--floor-rot", "1e200"),
                                         ("--trans-from-rot", "1e200")])
def test_overflowing_settings_are_one_line_errors_naming_the_flag(synth, capsys, flag, value):
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1, flag, value), flag)


def test_numerical_failure_in_the_filter_is_a_data_error(synth, monkeypatch):
    from slampilot.realdata import replay

    log = load_robot(synth, 1)
    monkeypatch.setattr(replay, "_warm_up", lambda: None)

    def overflow(*args):
        args[7][:] = np.inf  # the filter's mean
        return np.zeros(3, dtype=np.int64), 0.0

    monkeypatch.setattr(replay, "replay_loop", overflow)
    with pytest.raises(DataError, match="numerical failure"):
        replay.replay_log(log)

    def divide(*args):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(replay, "replay_loop", divide)
    with pytest.raises(DataError, match="numerical failure"):
        replay.replay_log(log)


# -- memory near the data's size (reliability issue, case 9) ---------------------------------------

def test_read_table_memory_is_near_the_size_of_the_data(tmp_path):
    import tracemalloc

    p = tmp_path / "odo.dat"
    rows = 200_000
    t = 1248272272.0 + 0.01 * np.arange(rows)
    with p.open("w") as f:
        f.write("# Time [sec]  v [m/s]  w [rad/s]\n")
        for i in range(0, rows, 10_000):
            f.write("".join(f"{t[k]:.3f}   {0.1 + k % 7 * 0.01:.3f}   {-0.2:.3f}\n"
                            for k in range(i, min(i + 10_000, rows))))
    size = p.stat().st_size
    tracemalloc.start()
    try:
        data, lines = read_table(p, 3, return_lines=True)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert data.shape == (rows, 3) and lines[0] == 2 and lines[-1] == rows + 1
    np.testing.assert_array_equal(data[:, 0], np.round(t, 3))
    own = data.nbytes + lines.nbytes
    # The whole text as Python strings took ~12x the file; now: the arrays and one batch.
    assert peak < own + 0.5 * size + (8 << 20), (peak, own, size)


def test_read_table_out_of_memory_is_a_data_error(tmp_path, monkeypatch):
    from slampilot.realdata import tables

    p = tmp_path / "t.dat"
    p.write_text("1 2 3\n4 5 6\n")

    class Tight:
        """numpy, except that allocating the table fails."""

        def __getattr__(self, name):
            return getattr(np, name)

        @staticmethod
        def array(*a, **k):
            raise MemoryError

        empty = array

    monkeypatch.setattr(tables, "np", Tight())
    with pytest.raises(DataError, match=r"t\.dat: out of memory"):
        read_table(p, 3)


def test_read_table_keeps_line_numbers_across_batches(tmp_path, monkeypatch):
    from slampilot.realdata import tables

    monkeypatch.setattr(tables, "_BATCH_LINES", 3)
    p = tmp_path / "t.dat"
    p.write_text("# h\n1 2\n\n3 4 # c\n5 6\r\n7 8\r9 10\n11 x\n")
    with pytest.raises(DataError, match=r"line 8: field 2"):
        read_table(p, 2)
    p.write_text("# h\n1 2\n\n3 4 # c\n5 6\r\n7 8\r9 10\n")
    data, lines = read_table(p, 2, return_lines=True)
    assert data.tolist() == [[1, 2], [3, 4], [5, 6], [7, 8], [9, 10]]
    assert lines.tolist() == [2, 4, 5, 6, 7]


def test_read_table_refuses_what_is_not_a_regular_file(tmp_path):
    import os

    fifo = tmp_path / "fifo.dat"
    os.mkfifo(fifo)
    release_blocked_readers(fifo)
    with pytest.raises(DataError, match="FIFO"):
        read_table(fifo, 3)


# -- ground truth (reliability issue, case 17) -----------------------------------------------------

def test_duplicate_ground_truth_subject_is_refused(synth, capsys):
    gt = synth / "Landmark_Groundtruth.dat"
    text = gt.read_text()
    dup = [ln for ln in text.splitlines() if ln.strip().startswith("9 ")][0]
    gt.write_text(text + dup.replace("9 ", "9 ", 1) + "\n")
    _assert_one_line_error(*_run(capsys, synth, "--robot", 1), "Landmark_Groundtruth.dat",
                           "subject 9 appears again")


def test_mapped_landmark_without_ground_truth_is_reported_as_such(synth, capsys):
    gt = synth / "Landmark_Groundtruth.dat"
    gt.write_text("".join(ln + "\n" for ln in gt.read_text().splitlines()
                          if not ln.strip().startswith("12 ")))
    rc, out, err = _run(capsys, synth, "--robot", 1)
    assert rc == 0, err
    row = [ln for ln in out.splitlines() if ln.split()[:1] == ["12"]][0]
    assert "mapped, no ground truth" in row and "not mapped" not in row
    assert "landmarks mapped: 15" in out


# -- messages (reliability issue, case 20) ---------------------------------------------------------

@pytest.mark.parametrize("value, shown", [("90.5", "90.5"), ("1e300", "1e+300")])
def test_non_integer_barcode_message_is_plain_and_warning_free(synth, capsys, value, shown):
    import warnings

    bc = synth / "Barcodes.dat"
    no = _first_data_line(bc)
    _replace_line(bc, no, f"1 {value}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning before the error fails the test
        rc, out, err = _run(capsys, synth, "--robot", 1)
    _assert_one_line_error(rc, out, err, "Barcodes.dat", f"line {no}", f"found {shown}")
    assert "np." not in err


# -- every noise and gate option of the command ---------------------------------------------------

OPTIONS = ["--trans-noise", "0.31", "--rot-noise", "0.32", "--trans-from-rot", "0.033",
           "--rot-from-trans", "0.034", "--floor-xy", "0.0035", "--floor-rot", "0.0036",
           "--range-std", "0.137", "--bearing-std", "0.038", "--gate", "13.9",
           "--filter-kind", "ekf"]


def test_every_replay_option_reaches_the_filter(synth, capsys, monkeypatch):
    """Distinct values for every option; each must arrive at ``replay_log`` as the argument it
    names (a swap of two would show)."""
    import slampilot.realdata.replay as replay

    seen = {}
    real = replay.replay_log

    def spy(log, **kw):
        seen.update(kw, robot=log.robot)
        return real(log, **kw)

    monkeypatch.setattr(replay, "replay_log", spy)
    rc, out, err = _run(capsys, synth, "--robot", 1, *OPTIONS)
    assert rc == 0, err
    m = seen["motion"]
    assert (m.trans, m.rot, m.trans_from_rot, m.rot_from_trans) == (0.31, 0.32, 0.033, 0.034)
    assert (m.trans_bias, m.rot_bias) == (0.0, 0.0)
    assert (seen["floor_xy"], seen["floor_rot"]) == (0.0035, 0.0036)
    assert (seen["range_std"], seen["bearing_std"]) == (0.137, 0.038)
    assert seen["gate"] == 13.9 and seen["kind"] == "ekf" and seen["robot"] == 1
    assert "ekf filter" in out
    # The defaults: the module's coefficients, no floor, no gate, the invariant filter.
    seen.clear()
    rc, out, err = _run(capsys, synth, "--robot", 1)
    assert rc == 0, err
    m = seen["motion"]
    assert (m.trans, m.rot, m.trans_from_rot, m.rot_from_trans) == (
        replay.DEFAULT_TRANS_NOISE, replay.DEFAULT_ROT_NOISE, replay.DEFAULT_TRANS_FROM_ROT,
        replay.DEFAULT_ROT_FROM_TRANS)
    assert (seen["range_std"], seen["bearing_std"]) == (replay.DEFAULT_RANGE_STD,
                                                        replay.DEFAULT_BEARING_STD)
    assert (seen["floor_xy"], seen["floor_rot"], seen["gate"], seen["kind"]) == \
        (0.0, 0.0, float("inf"), "inekf")


def test_robot_option_picks_that_robots_log(tmp_path, capsys):
    """A folder with robots 2 and 4, whose logs differ: ``--robot N`` replays robot N's."""
    folder = tmp_path / "two"
    write_synthetic(folder, robot=2, seconds=40.0)
    write_synthetic(folder, robot=4, seconds=20.0)  # shorter: a different path and map
    reps = {}
    for robot in (2, 4):
        out = tmp_path / f"r{robot}.json"
        rc, _, err = _run(capsys, folder, "--robot", robot, "--json", out)
        assert rc == 0, err
        reps[robot] = json.loads(out.read_text())
        assert reps[robot]["robot"] == robot
    assert reps[2]["per_landmark"] != reps[4]["per_landmark"]
    rc, out, err = _run(capsys, folder, "--robot", 1)
    _assert_one_line_error(rc, out, err)


@pytest.fixture
def noisy_synth(tmp_path):
    """The synthetic log with seeded noise on every range, bearing and odometry command (a
    noise-free log maps exactly whatever the filter's noise settings)."""
    folder = tmp_path / "noisy"
    write_synthetic(folder)
    rng = np.random.default_rng(12)
    for name, cols, std in (("Robot1_Measurement.dat", (2, 3), (0.05, 0.02)),
                            ("Robot1_Odometry.dat", (1, 2), (0.02, 0.02))):
        lines = (folder / name).read_text().splitlines(keepends=True)
        out = []
        for line in lines:
            if line.startswith("#"):
                out.append(line)
                continue
            f = line.split()
            for c, s in zip(cols, std):
                f[c] = f"{float(f[c]) + s * rng.standard_normal():.9f}"
            out.append(" \t ".join(f) + "\n")
        (folder / name).write_text("".join(out))
    return folder


@pytest.mark.parametrize("option, value", [
    ("--trans-noise", "0.6"), ("--rot-noise", "0.6"), ("--trans-from-rot", "0.05"),
    ("--rot-from-trans", "0.05"), ("--floor-xy", "0.05"), ("--floor-rot", "0.05"),
    ("--range-std", "0.3"), ("--bearing-std", "0.2"), ("--filter-kind", "ekf"),
])
def test_each_replay_option_changes_the_map(noisy_synth, tmp_path, capsys, option, value):
    """On the same noisy log, each option alone moves the landmark estimates away from those of
    the defaults (a flag that is parsed but not used would leave them bit for bit the same)."""
    base, other = tmp_path / "a.json", tmp_path / "b.json"
    assert _run(capsys, noisy_synth, "--robot", 1, "--json", base)[0] == 0
    assert _run(capsys, noisy_synth, "--robot", 1, "--json", other, option, value)[0] == 0
    a = [d["error_m"] for d in json.loads(base.read_text())["per_landmark"]]
    b = [d["error_m"] for d in json.loads(other.read_text())["per_landmark"]]
    assert len(a) == len(b) == 15 and a != b


def test_gate_rejects_resightings_it_should(noisy_synth, capsys):
    """On a noisy log, a gate below any innovation rejects every re-sighting; a wide one rejects
    none."""
    synth = noisy_synth
    rc, out, err = _run(capsys, synth, "--robot", 1, "--gate", "1e-9")
    assert rc == 0, err
    line = [x for x in out.splitlines() if x.startswith("runtime:")][0]
    assert " 0 updates, " in line and " 0 gated" not in line
    rc, out, err = _run(capsys, synth, "--robot", 1, "--gate", "1e9")
    line = [x for x in out.splitlines() if x.startswith("runtime:")][0]
    assert line.endswith(" 0 gated)") and " 0 updates" not in line


def test_random_walk_floor_adds_its_variance_per_second():
    """A robot standing still for 10 s with no motion noise and no sightings: the floor alone
    adds ``floor_xy^2 t`` to each position variance and ``floor_rot^2 t`` to the heading's."""
    from slampilot.realdata.replay import NO_INNOVATIONS, replay_loop

    t = np.linspace(0.0, 10.0, 101)
    zeros = np.zeros_like(t)
    N = 2
    mu, P = np.zeros(3 + 2 * N), np.zeros((3 + 2 * N, 3 + 2 * N))
    slot_of, lm_of_slot = np.full(N, -1, dtype=np.int64), np.full(N, -1, dtype=np.int64)
    none_f, none_i = np.zeros(0), np.zeros(0, dtype=np.int64)
    replay_loop(t, zeros, zeros, none_f, none_i, none_f, none_f, mu, P, slot_of, lm_of_slot,
                np.zeros(1, dtype=np.int64), np.zeros(6), 0.01, 0.01, np.inf, 0.2**2, 0.1**2,
                np.zeros((t.size, 3)), True, 0.0, NO_INNOVATIONS)
    np.testing.assert_allclose(np.diag(P)[:3], [0.4, 0.4, 0.1], rtol=1e-12)
    np.testing.assert_array_equal(mu, 0.0)


# -- a log built or edited by hand (the replay's compiled loop does no bounds checks) -----------

def _edited(synth, edit):
    from dataclasses import replace

    from slampilot.realdata.replay import replay_log

    log = load_robot(synth, 1)
    fields = edit(log)
    return lambda: replay_log(replace(log, **fields) if isinstance(fields, dict) else log)


@pytest.mark.parametrize("edit, needle", [
    (lambda log: {"meas_landmark": np.where(np.arange(len(log.meas_landmark)) == 5, 10**7,
                                            log.meas_landmark)}, "meas_landmark must be in"),
    (lambda log: {"meas_landmark": np.where(np.arange(len(log.meas_landmark)) == 5, -3,
                                            log.meas_landmark)}, "meas_landmark must be in"),
    (lambda log: {"meas_landmark": log.meas_landmark.astype(float)},
     "meas_landmark must hold integer landmark indices"),
    (lambda log: {"meas_range": log.meas_range[:10]}, "1-D of one length"),
    (lambda log: {"odometry": log.odometry[:1]}, "odometry must be (K, 3)"),
    (lambda log: {"odometry": log.odometry[:, :2]}, "odometry must be (K, 3)"),
    (lambda log: {"odometry": log.odometry[::-1].copy()}, "odometry time goes backwards"),
    (lambda log: {"meas_time": log.meas_time[::-1].copy()}, "meas_time goes backwards"),
])
def test_a_log_whose_arrays_do_not_fit_is_a_data_error(synth, edit, needle):
    with pytest.raises(DataError, match=re.escape(needle)) as info:
        _edited(synth, edit)()
    assert str(info.value).startswith("robot 1's log: ")


def test_a_log_edited_in_place_after_it_was_made_is_checked_by_the_replay(synth):
    def in_place(log):
        log.meas_landmark[5] = 10**7  # the dataclass is mutable: no __post_init__ sees it
        return None

    with pytest.raises(DataError, match="meas_landmark must be in"):
        _edited(synth, in_place)()


# -- the compiled loop against the full-matrix steps ----------------------------------------------

def _full_matrix_replay(odo, mt, mj, mr, mb, N, coef, var_r, var_b, gate, floor_xy, invariant,
                        noise_step):
    """The replay's loop in Python on the full-matrix steps (``ekf_predict``, ``ekf_observe``,
    which mirror after every step), as the loop ran before it kept the upper triangle only."""
    from slampilot.models.ekf import ekf_observe, ekf_predict
    from slampilot.realdata.replay import innovation_logdet
    D = 3 + 2 * N
    mu, P = np.zeros(D), np.zeros((D, D))
    slot_of, lm_of_slot = np.full(N, -1, np.int64), np.full(N, -1, np.int64)
    n_seen = np.zeros(1, np.int64)
    path, rec, counts = np.zeros((len(odo), 3)), [], [0, 0, 0]
    im = 0
    for k in range(len(odo)):
        path[k] = mu[:3]
        if k == len(odo) - 1:
            break
        t_prev, t_end, v, w = odo[k, 0], odo[k + 1, 0], odo[k, 1], odo[k, 2]
        while True:
            fuse = im < len(mt) and mt[im] < t_end
            t_to = mt[im] if fuse else t_end
            dt = t_to - t_prev
            if dt > 0.0:
                scale = np.sqrt(noise_step / dt) if noise_step > 0.0 else 1.0
                ekf_predict(mu, P, 3 + 2 * n_seen[0], v * dt, w * dt, coef, scale)
                P[0, 0] += floor_xy * dt
                P[1, 1] += floor_xy * dt
                t_prev = t_to
            if not fuse:
                break
            logdet = 0.0
            if slot_of[mj[im]] >= 0:
                logdet = innovation_logdet(mu, P, 3 + 2 * slot_of[mj[im]], var_r, var_b)
            nis = ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, mj[im], mr[im], mb[im], var_r,
                              var_b, gate, invariant)
            if nis == -1.0:
                counts[0] += 1
            elif nis == -2.0:
                counts[2] += 1
            else:
                counts[1] += 1
                rec.append((mt[im], nis, logdet, mj[im], im))
            im += 1
    return mu, P, path, np.array(rec), counts


@pytest.mark.parametrize("invariant, noise_step, gate, floor_xy", [
    (True, 0.0, np.inf, 0.0), (False, 0.0, np.inf, 0.0), (True, 0.2, 6.0, 0.0),
    (False, 0.2, 6.0, 1e-4)])
def test_the_compiled_loop_is_the_full_matrix_filter_bit_for_bit(invariant, noise_step, gate,
                                                                  floor_xy):
    """The loop keeps the upper triangle of P and mirrors it once at the end: its estimate, its
    whole covariance, its path and its innovation record (NIS and log det S) are those of the
    full-matrix steps, bit for bit, with either update, either noise convention, a gate that
    rejects some sightings and a random-walk floor."""
    from slampilot.realdata import simulated
    from slampilot.realdata.replay import replay_loop
    log = simulated.simulate_log(np.random.default_rng(3), seconds=60.0, n_landmarks=6,
                                 noise={"trans": 0.6, "rot": 0.6, "trans_from_rot": 0.0,
                                        "rot_from_trans": 0.0, "range_std": 0.1,
                                        "bearing_std": 0.05})
    odo, N = np.ascontiguousarray(log.odometry), len(log.landmark_subjects)
    coef = np.array([0.05, 0.1, 0.01, 0.02, 0.0, 0.0])
    args = (log.meas_time, log.meas_landmark, log.meas_range, log.meas_bearing)
    mu0, P0, path0, rec0, counts0 = _full_matrix_replay(odo, *args, N, coef, 0.01, 0.0025, gate,
                                                        floor_xy, invariant, noise_step)
    D = 3 + 2 * N
    mu, P, path = np.zeros(D), np.zeros((D, D)), np.zeros((len(odo), 3))
    slot_of, lm_of_slot = np.full(N, -1, np.int64), np.full(N, -1, np.int64)
    rec = np.empty((len(log.meas_time), 5))
    counts, _ = replay_loop(np.ascontiguousarray(odo[:, 0]), np.ascontiguousarray(odo[:, 1]),
                            np.ascontiguousarray(odo[:, 2]), *args, mu, P, slot_of, lm_of_slot,
                            np.zeros(1, np.int64), coef, 0.01, 0.0025, gate, floor_xy, 0.0,
                            path, invariant, noise_step, rec)
    assert list(counts) == counts0 and counts0[1] > 50 and counts0[0] >= 3
    assert (counts0[2] > 0) == np.isfinite(gate)
    assert np.array_equal(mu, mu0) and np.array_equal(path, path0)
    assert np.array_equal(P, P0) and np.array_equal(P, P.T)
    assert np.array_equal(rec[:counts[1]], rec0)
