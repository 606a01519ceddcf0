"""Faults at the command line: no lost input, no hang, bounded memory, one-line errors.

Every command either does its work or fails with exactly one line on stderr
(``slampilot: error: ...``) and a non-zero status; an input is never overwritten, an earlier
output is never damaged, nothing waits forever and nothing allocates without a bound.  Cases
that would hang or exhaust memory before the checks existed run in a subprocess with a timeout
and an address-space limit.  The last test fuzzes config values and ``--set`` strings.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from _policy_zip import members_of, rezip
from slampilot.cli import main
from slampilot.config import Config
from slampilot.learning import train_in_process

# 8 actions, 3 landmarks, 4 start states: a policy in about a second.
SMALL = {"world": {"landmarks": 3}, "psdp": {"m1": 4, "chunk": 2},
         "actions": {"start_tangent": [1.0], "arrival_tangent": [1.0]}}
SMALL_SETS = ["world.landmarks=3", "psdp.m1=4", "psdp.chunk=2", "actions.start_tangent=[1.0]",
              "actions.arrival_tangent=[1.0]"]
SMALL_TOML = """seed = 1
[world]
landmarks = 3
[psdp]
m1 = 4
chunk = 2
[actions]
start_tangent = [1.0]
arrival_tangent = [1.0]
"""


def _sets(overrides) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def run(capsys, *argv) -> tuple[int, str, str]:
    """``main(argv)`` in this process: status, stdout, stderr (an argparse error is status 2)."""
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc: int, err: str, *needles: str) -> str:
    assert rc != 0, err
    assert "Traceback" not in err, err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("slampilot: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def run_subprocess(argv, timeout: float = 120, memory: int = 6 << 30, fsize: int | None = None,
                   cwd=None) -> subprocess.CompletedProcess:
    """``python -m slampilot ARGV`` with a wall-clock timeout and an address-space limit (a run
    that would allocate without bound fails instead of taking the machine)."""
    def limits():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    try:
        return subprocess.run([sys.executable, "-m", "slampilot", *map(str, argv)],
                              capture_output=True, text=True, timeout=timeout,
                              preexec_fn=limits, cwd=cwd)
    except subprocess.TimeoutExpired:
        pytest.fail(f"slampilot {' '.join(map(str, argv))} did not return in {timeout} s")


@pytest.fixture(scope="module")
def small_policy(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("policy") / "p.policy"
    train_in_process(Config().replace(**SMALL)).save(path)
    return path


@pytest.fixture
def policy(small_policy, tmp_path) -> Path:
    """A private copy of the small policy (tests may try to overwrite it)."""
    p = tmp_path / "p.policy"
    p.write_bytes(small_policy.read_bytes())
    return p


def write_mrclam(folder: Path, robot: int = 1) -> None:
    """A tiny valid MRCLAM data set: a robot standing at the origin of the ground-truth frame
    sees all 15 landmarks once."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "Barcodes.dat").write_text(
        "# subject barcode\n" + "".join(f"{s} {100 + s}\n" for s in range(1, 21)))
    ang = np.linspace(0, 2 * np.pi, 15, endpoint=False)
    lms = np.column_stack([3 * np.cos(ang), 3 * np.sin(ang) + 0.1 * np.arange(15)])
    (folder / "Landmark_Groundtruth.dat").write_text(
        "".join(f"{s} {x:.6f} {y:.6f} 0.001 0.001\n" for s, (x, y) in zip(range(6, 21), lms)))
    (folder / f"Robot{robot}_Odometry.dat").write_text(
        "".join(f"{100 + 0.1 * k:.3f} 0.0 0.0\n" for k in range(10)))
    r = np.hypot(lms[:, 0], lms[:, 1])
    b = np.arctan2(lms[:, 1], lms[:, 0])
    (folder / f"Robot{robot}_Measurement.dat").write_text(
        "".join(f"100.450 {106 + j} {r[j]:.9f} {b[j]:.9f}\n" for j in range(15)))


# -- 1: an output that is an input -----------------------------------------------------------------

def _snapshot(*paths: Path) -> dict:
    return {p: p.read_bytes() for p in paths}


def test_evaluate_json_onto_the_policy_is_refused(policy, capsys):
    before = _snapshot(policy)
    rc, out, err = run(capsys, "evaluate", policy, "--trials", 1, "--landmarks", "2", "--quiet",
                       "--json", policy)
    one_line_error(rc, err, "--json", "refusing to overwrite")
    assert out == "" and _snapshot(policy) == before


def test_evaluate_plots_onto_the_policy_is_refused(tmp_path, small_policy, capsys):
    plots = tmp_path / "plots"
    plots.mkdir()
    pol = plots / "metrics.png"  # a policy that happens to have the name of a plot
    pol.write_bytes(small_policy.read_bytes())
    rc, _, err = run(capsys, "evaluate", pol, "--trials", 1, "--landmarks", "2", "--quiet",
                     "--plots", plots)
    one_line_error(rc, err, "--plots")
    assert pol.read_bytes() == small_policy.read_bytes()


def test_drive_json_onto_the_policy_is_refused(policy, capsys):
    before = _snapshot(policy)
    rc, _, err = run(capsys, "drive", "--controller", f"policy:{policy}", "--json", policy)
    one_line_error(rc, err, "--json")
    assert _snapshot(policy) == before


def test_drive_plot_onto_the_config_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.png"  # a config of any name is read
    cfg.write_text(SMALL_TOML)
    rc, _, err = run(capsys, "drive", "--config", cfg, "--plot", cfg)
    one_line_error(rc, err, "--plot")
    assert cfg.read_text() == SMALL_TOML


def test_bench_json_onto_the_policy_through_a_link_is_refused(policy, tmp_path, capsys):
    link = tmp_path / "link.json"
    link.symlink_to(policy)
    before = _snapshot(policy)
    rc, _, err = run(capsys, "bench", "--policy", policy, "--json", link, "--quick", "--quiet")
    one_line_error(rc, err, "--json")
    assert _snapshot(policy) == before and link.is_symlink()


def test_train_out_onto_the_config_is_refused(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL_TOML)
    rc, _, err = run(capsys, "train", cfg, "--out", cfg, "--workers", 1, "--quiet")
    one_line_error(rc, err, "--out")
    assert cfg.read_text() == SMALL_TOML


def test_train_log_or_checkpoint_onto_the_config_is_refused(tmp_path, capsys):
    # The config is where the log of --out would go.
    cfg = tmp_path / "p.policy.log.json"
    cfg.write_text(SMALL_TOML)
    rc, _, err = run(capsys, "train", cfg, "--out", tmp_path / "p.policy", "--workers", 1,
                     "--quiet")
    one_line_error(rc, err, "--out")
    assert cfg.read_text() == SMALL_TOML and not (tmp_path / "p.policy").exists()
    # The config lies in the checkpoint folder of --out, which training removes at the end.
    ckpt = tmp_path / "q.policy.ckpt"
    ckpt.mkdir()
    inner = ckpt / "c.toml"
    inner.write_text(SMALL_TOML)
    rc, _, err = run(capsys, "train", inner, "--out", tmp_path / "q.policy", "--workers", 1,
                     "--quiet")
    one_line_error(rc, err, "--out")
    assert inner.read_text() == SMALL_TOML


@pytest.mark.parametrize("flag", ["--json", "--plot"])
def test_replay_output_onto_its_log_is_refused(tmp_path, capsys, flag):
    data = tmp_path / "data"
    write_mrclam(data)
    log = data / "Robot1_Odometry.dat"
    target = log
    if flag == "--plot":  # through a link: outputs are written through to a link's target
        target = tmp_path / "map.png"
        target.symlink_to(data / "Robot1_Measurement.dat")
        log = data / "Robot1_Measurement.dat"
    before = log.read_bytes()
    rc, _, err = run(capsys, "replay", "mrclam", data, "--robot", 1, flag, target)
    one_line_error(rc, err, flag)
    assert log.read_bytes() == before


def test_tiny_data_set_replays(tmp_path, capsys):
    """The data set the refusals above use is valid: the refusal is about the output."""
    data = tmp_path / "data"
    write_mrclam(data)
    rc, out, err = run(capsys, "replay", "mrclam", data, "--robot", 1, "--json",
                       tmp_path / "r.json")
    assert rc == 0, err
    assert json.loads((tmp_path / "r.json").read_text())["landmarks_mapped"] == 15


# -- 2: infeasible waypoint spacing ----------------------------------------------------------------

INFEASIBLE = ["world.size=10", "mdp.min_leg=9", "mdp.max_leg=9.5"]


def test_drive_with_infeasible_spacing_fails_fast(tmp_path):
    t0 = time.monotonic()
    proc = run_subprocess(["drive", "--seed", 4, *_sets(INFEASIBLE)], timeout=60)
    one_line_error(proc.returncode, proc.stderr, "mdp.min_leg", "world.size")
    assert time.monotonic() - t0 < 60


def test_train_with_infeasible_spacing_fails_fast(tmp_path):
    proc = run_subprocess(["train", *_sets(SMALL_SETS + INFEASIBLE), "--out",
                           tmp_path / "p.policy", "--workers", 1, "--quiet"], timeout=60)
    one_line_error(proc.returncode, proc.stderr, "mdp.min_leg")
    assert sorted(os.listdir(tmp_path)) == []


def _with_stored_config(data: bytes, change) -> bytes:
    """A policy file whose stored config is edited by ``change(dict)``."""
    return rezip(members_of(data), header=lambda head: change(head["config"]))


def test_policy_storing_infeasible_spacing_fails_fast(small_policy, tmp_path):
    def infeasible(cfg):
        cfg["world"]["size"], cfg["mdp"]["min_leg"], cfg["mdp"]["max_leg"] = 10.0, 9.0, 9.5

    bad = tmp_path / "bad.policy"
    bad.write_bytes(_with_stored_config(small_policy.read_bytes(), infeasible))
    proc = run_subprocess(["evaluate", bad, "--trials", 1, "--landmarks", "2", "--quiet"],
                          timeout=60)
    one_line_error(proc.returncode, proc.stderr, "mdp.min_leg")
    proc = run_subprocess(["drive", "--controller", f"policy:{bad}"], timeout=60)
    one_line_error(proc.returncode, proc.stderr, "mdp.min_leg")


# -- 3: memory bounded before allocation -----------------------------------------------------------

def test_tiny_dt_is_refused_before_allocating():
    # The address-space limit turns an unchecked allocation into a failure, not a swap storm.
    t0 = time.monotonic()
    proc = run_subprocess(["drive", "--set", "robot.dt=1e-6"], memory=3 << 30, timeout=60)
    line = one_line_error(proc.returncode, proc.stderr, "robot.dt", "memory limit")
    assert "GiB" in line
    assert time.monotonic() - t0 < 60


def test_memory_limit_is_configurable(capsys, monkeypatch):
    argv = ["drive", "--set", "robot.dt=0.002", "--set", "world.landmarks=3"]
    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "1M")
    rc, out, err = run(capsys, *argv)
    one_line_error(rc, err, "memory limit of 1.0 MiB", "SLAMPILOT_MEMORY_LIMIT", "robot.dt")
    assert out == ""
    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "500M")
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "lots")
    rc, _, err = run(capsys, *argv)
    one_line_error(rc, err, "SLAMPILOT_MEMORY_LIMIT")


def test_train_refuses_a_chunk_beyond_the_memory_limit(tmp_path):
    # 25 start states x 160 actions = 4000 filters over 500 landmarks: 32 GB.
    proc = run_subprocess(["train", "--set", "world.landmarks=500", "--out",
                           tmp_path / "p.policy", "--workers", 1, "--quiet"], memory=3 << 30)
    one_line_error(proc.returncode, proc.stderr, "psdp.chunk", "world.landmarks")
    assert os.listdir(tmp_path) == []


def test_evaluate_refuses_trials_beyond_the_memory_limit(policy, capsys, monkeypatch):
    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "1M")
    rc, _, err = run(capsys, "evaluate", policy, "--trials", 2000, "--landmarks", "3",
                     "--quiet")
    one_line_error(rc, err, "trials", "memory limit")


# -- 4: drive checks a policy's actions ------------------------------------------------------------

def test_drive_policy_refuses_other_actions(policy, tmp_path, capsys):
    cfg = tmp_path / "default.toml"
    cfg.write_text("seed = 0\n")  # all 160 actions; the policy has 8
    rc, _, err = run(capsys, "drive", "--controller", f"policy:{policy}", "--config", cfg)
    one_line_error(rc, err, "actions")
    # Same number of actions, other splines.
    rc, _, err = run(capsys, "drive", "--controller", f"policy:{policy}", "--set",
                     "actions.start_tangent=[0.5]")
    one_line_error(rc, err, "actions")
    rc, _, err = run(capsys, "drive", "--controller", f"policy:{policy}")
    assert rc == 0, err


# -- 5: operating-system faults --------------------------------------------------------------------

READ_ONLY = Path("/sys")  # not writable even by root


def _read_only_or_skip() -> Path:
    probe = READ_ONLY / "slampilot-probe"
    try:
        probe.mkdir()
    except OSError:
        return READ_ONLY
    probe.rmdir()
    pytest.skip(f"{READ_ONLY} is writable here: no read-only folder to test with")


def test_train_out_under_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc, out, err = run(capsys, "train", *_sets(SMALL_SETS), "--out", f / "p.policy",
                       "--workers", 1, "--quiet")
    one_line_error(rc, err, "--out", "not a folder")
    assert f.read_text() == "x" and out == ""


def test_train_out_in_a_read_only_folder(capsys):
    ro = _read_only_or_skip()
    rc, _, err = run(capsys, "train", *_sets(SMALL_SETS), "--out", ro / "slampilot-t.policy",
                     "--workers", 1, "--quiet")
    one_line_error(rc, err, str(ro))


def test_reproduce_out_read_only_or_under_a_file(tmp_path, capsys):
    ro = _read_only_or_skip()
    rc, _, err = run(capsys, "reproduce", "--out", ro / "slampilot-repro", "--quiet")
    one_line_error(rc, err, str(ro))
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = run(capsys, "reproduce", "--out", f / "out", "--quiet")
    one_line_error(rc, err, "--out", "not a folder")


def test_reproduce_with_a_bad_config_is_one_line_before_any_work(tmp_path, capsys):
    out = tmp_path / "rep"
    rc, _, err = run(capsys, "reproduce", "--config", tmp_path / "missing.toml", "--out", out,
                     "--quiet")
    one_line_error(rc, err, "missing.toml")
    rc, _, err = run(capsys, "reproduce", "--set", "psdp.start_states=uniform", "--out", out,
                     "--quiet")
    one_line_error(rc, err, "psdp.start_states")
    assert not out.exists()


def test_drive_plot_to_a_folder_or_a_read_only_folder(tmp_path, capsys):
    rc, out, err = run(capsys, "drive", "--set", "world.landmarks=3", "--plot", tmp_path)
    one_line_error(rc, err, "--plot", "folder")
    assert out == ""
    ro = _read_only_or_skip()
    rc, out, err = run(capsys, "drive", "--set", "world.landmarks=3", "--plot",
                       ro / "slampilot.png")
    one_line_error(rc, err, str(ro))
    assert out == ""


def test_unreadable_config(capsys):
    mem = Path("/proc/self/mem")  # a regular file whose first page cannot be read
    if not mem.exists():
        pytest.skip("no /proc/self/mem")
    rc, _, err = run(capsys, "config", "show", mem)
    one_line_error(rc, err, "cannot read")


def test_full_disk_keeps_the_previous_policy(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(SMALL_TOML)
    out = tmp_path / "p.policy"
    out.write_bytes(b"the previous good policy")
    proc = run_subprocess(["train", cfg, "--out", out, "--workers", 1, "--quiet"],
                          fsize=1024, timeout=120, cwd=tmp_path)
    one_line_error(proc.returncode, proc.stderr, "File too large")
    assert out.read_bytes() == b"the previous good policy"
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name != "p.policy.ckpt")
    assert leftovers == ["c.toml", "p.policy"]  # no temporary file


# -- 6: extreme values the config accepted ---------------------------------------------------------

@pytest.mark.parametrize("override, key", [
    ("controller.step_factor=1e12", "controller.step_factor"),
    ("controller.step_margin=9e18", "controller.step_margin"),
    ("actions.start_tangent=[1e300]", "actions.start_tangent"),
    ("eval.landmarks=[1000000000]", "eval.landmarks"),
    ("world.size=1e308", "world.size"),
    ("robot.speed=1e-300", "robot.speed"),
    ("sensor.range_std=1e-300", "sensor.range_std"),
    ("psdp.m1=1e18", "psdp.m1"),
    ("seed=1e300", "seed"),
])
def test_extreme_values_are_one_line_errors(capsys, override, key):
    rc, out, err = run(capsys, "drive", "--set", "world.landmarks=3", "--set", override)
    one_line_error(rc, err, key)
    assert out == ""


def test_extreme_eval_landmarks_in_evaluate(policy, capsys):
    rc, _, err = run(capsys, "evaluate", policy, "--set", "eval.landmarks=[1000000000]",
                     "--trials", 1, "--quiet")
    one_line_error(rc, err, "eval.landmarks")


# -- 7: a non-finite result is an error ------------------------------------------------------------

def test_drive_with_overflowing_noise_writes_no_json(tmp_path, capsys):
    out_json = tmp_path / "n.json"
    rc, _, err = run(capsys, "drive", "--set", "noise.rot=1e300", "--json", out_json)
    one_line_error(rc, err, "noise.rot")
    assert not out_json.exists()


def test_non_finite_metrics_are_a_numerical_failure(tmp_path, capsys, monkeypatch):
    from slampilot.sim.state import BatchState

    real = BatchState.metrics

    def nan_metrics(self, scenarios, world_size):
        m = real(self, scenarios, world_size)
        m["map_sse"] = np.full_like(m["map_sse"], np.nan)
        return m

    monkeypatch.setattr(BatchState, "metrics", nan_metrics)
    out_json = tmp_path / "n.json"
    out_json.write_text("{}\n")
    rc, out, err = run(capsys, "drive", "--set", "world.landmarks=3", "--json", out_json)
    one_line_error(rc, err, "numerical failure", "map_sse")
    assert out == "" and out_json.read_text() == "{}\n"


# -- 10 and 18: one run per folder -----------------------------------------------------------------

def _hold_lock(path: Path):
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_second_train_on_the_same_out_is_told_another_run_holds_it(tmp_path, capsys):
    out = tmp_path / "p.policy"
    fd = _hold_lock(tmp_path / "p.policy.lock")  # what a running train holds
    try:
        rc, _, err = run(capsys, "train", *_sets(SMALL_SETS), "--out", out, "--workers", 1,
                         "--quiet")
    finally:
        os.close(fd)
    line = one_line_error(rc, err, "another run holds")
    assert "remove" not in line and "--resume" not in line
    assert not out.exists() and not (tmp_path / "p.policy.ckpt").exists()


def test_second_reproduce_on_the_same_out_is_told_another_run_holds_it(tmp_path, capsys,
                                                                       monkeypatch):
    from slampilot.learning import training

    def must_not_train(*a, **k):
        raise AssertionError("the second run trained")

    monkeypatch.setattr(training, "train", must_not_train)
    out = tmp_path / "out"
    (out / "policies").mkdir(parents=True)
    fd = _hold_lock(out / ".slampilot-reproduce.lock")
    try:
        rc, _, err = run(capsys, "reproduce", "--out", out, "--quiet")
    finally:
        os.close(fd)
    line = one_line_error(rc, err, "another run holds", str(out))
    assert "--resume" not in line


# -- 11: negative seeds ----------------------------------------------------------------------------

def test_negative_seed_is_a_one_line_error(policy, capsys):
    rc, _, err = run(capsys, "drive", "--seed", -1)
    one_line_error(rc, err, "--seed")
    rc, _, err = run(capsys, "evaluate", policy, "--seed", -1, "--trials", 1, "--landmarks", "2",
                     "--quiet")
    one_line_error(rc, err, "--seed")
    rc, _, err = run(capsys, "evaluate", policy, "--seed", 2**32, "--trials", 1,
                     "--landmarks", "2", "--quiet")
    one_line_error(rc, err, "seed", str(2**32 - 1))


# -- 12 and 13: what policy info reads -------------------------------------------------------------

@pytest.mark.parametrize("log", ["folder", "[1, 2]", '{"steps": [1]}', '{"steps": {"1": 5}}',
                                 "not json"])
def test_malformed_training_log_is_ignored_with_a_warning(policy, capsys, log):
    path = policy.with_name(policy.name + ".log.json")
    if log == "folder":
        path.mkdir()
    else:
        path.write_text(log)
    rc, out, err = run(capsys, "policy", "info", policy, "--brief")
    assert rc == 0, err
    assert "horizon T = 1" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("slampilot: warning: ") and "ignored" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("log", ["folder", "fifo", "[1]", '{"steps": [1]}',
                                 '{"steps": {"1": [2]}}', '{"steps": {"1": {"svm_seconds": NaN, '
                                 '"seconds": NaN}}}', "not json"])
def test_reproduce_reads_a_malformed_training_log_as_no_timing(tmp_path, log):
    # reproduce reads every OUT.log.json in its policies folder after the trainings: a stray
    # one must not end the run with a traceback, a hang (a FIFO) or a NaN in its report
    from slampilot.learning.training import read_training_log
    from slampilot.reproduce import _logged_seconds, _svm_seconds

    path = tmp_path / "p.policy.log.json"
    if log == "folder":
        path.mkdir()
    elif log == "fifo":
        os.mkfifo(path)
    else:
        path.write_text(log)
    assert _svm_seconds(tmp_path) == 0.0
    assert _logged_seconds(tmp_path / "p.policy") is None
    # only the log with a table of steps reads as a log (its steps then give no timing)
    assert (read_training_log(path)[0] is not None) == (log == '{"steps": {"1": [2]}}')


def test_good_training_log_is_shown_without_warning(policy, capsys):
    path = policy.with_name(policy.name + ".log.json")
    path.write_text(json.dumps({"executor": "in-process", "steps": {
        "1": {"seconds": 1.0, "legs_per_second": 100.0, "svm_seconds": 0.1}}}))
    rc, out, err = run(capsys, "policy", "info", policy, "--brief")
    assert rc == 0 and err == ""
    assert "training log: pi_1" in out


def test_policy_info_refuses_devices_and_fifos(tmp_path):
    fifo = tmp_path / "fifo.policy"
    os.mkfifo(fifo)
    for path, what in ((Path("/dev/zero"), "device"), (fifo, "FIFO")):
        if not path.exists():
            continue
        proc = run_subprocess(["policy", "info", path], timeout=60, memory=3 << 30)
        one_line_error(proc.returncode, proc.stderr, "not a regular file", what)


def test_config_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)
    proc = run_subprocess(["config", "show", fifo], timeout=60)
    one_line_error(proc.returncode, proc.stderr, "FIFO")


# -- 16: tampered checkpoints (see tests/learning/test_training.py) --------------------------------
# -- 19 and 20: messages ---------------------------------------------------------------------------

def test_config_with_a_byte_order_mark(tmp_path, capsys):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + SMALL_TOML.encode())
    rc, out, err = run(capsys, "config", "show", p)
    assert rc == 0, err
    assert out.startswith("seed = 1\n")


@pytest.mark.parametrize("command, action", [("config", "show"), ("policy", "info"),
                                             ("replay", "mrclam"), ("fit-noise", "log")])
def test_command_without_action_is_that_commands_usage_error(capsys, command, action):
    rc, out, err = run(capsys, command)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"slampilot {command}: error: expected ")
    assert action in err and f"slampilot {command} --help" in err
    assert "COMMAND" not in err  # not the top-level help


# -- fuzz: config values and --set strings ---------------------------------------------------------

# For every key: values near its default (most draws run), its boundaries, and absurd values.
_ABSURD = st.one_of(
    st.sampled_from([0, -1, 1e-300, 1e-6, 1e6, 1e12, 9e18, 1e300, -1e300, 2**63, 2**64, "x",
                     True, [], [1e300], [-1]]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-(2**70), max_value=2**70))
_FACTORS = st.one_of(st.sampled_from([0.5, 0.9, 1.0, 1.1, 2.0]),
                     st.sampled_from([0.0, 0.1, 5.0, 10.0, 100.0]))
# Keys whose valid values make a run long (landmarks, trials) get only modest valid values.
_CHEAP = {"world.landmarks": st.sampled_from([0, 1, 2, 3, -1, 501, 2.5, 1e9, "3"]),
          "eval.trials": st.sampled_from([1, 2, 0, -1, 1e9]),
          "psdp.m1": st.sampled_from([1, 2, 0, 1e18]),
          "world.size": st.sampled_from([22.0, 35.0, 50.0, 1e4, 10.0, 0.0, 1e308])}


def _near(default):
    if isinstance(default, bool) or isinstance(default, str):
        return st.sampled_from(["trace", "logdet", "map_trace", "entropy", ""])
    if isinstance(default, int):
        return st.one_of(_FACTORS.map(lambda f: int(round(default * f))),
                         st.integers(min_value=-3, max_value=30))
    if isinstance(default, float):
        scale = abs(default) or 1.0
        return st.one_of(_FACTORS.map(lambda f: default * f),
                         st.floats(min_value=0.0, max_value=3 * scale))
    if isinstance(default, tuple):
        item = default[0] if default else 1.0
        return st.lists(_near(item), min_size=0, max_size=4)
    return _ABSURD


def _key_values(key: str):
    if key in _CHEAP:
        return _CHEAP[key]
    section, _, name = key.partition(".")
    default = Config().seed if key == "seed" else getattr(getattr(Config(), section), name)
    near = _near(default)
    return st.one_of(near, near, near, _ABSURD)


_KEYS = [f"{section}.{key}" for section, keys in Config().to_dict().items()
         if isinstance(keys, dict) for key in keys] + ["seed"]


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return str(value)


_SETTING = st.sampled_from(_KEYS).flatmap(
    lambda k: _key_values(k).map(lambda v: f"{k}={_toml(v)}"))
_OVERRIDE = st.one_of(_SETTING, _SETTING, _SETTING, _SETTING, _SETTING,
                      st.text(max_size=30))  # anything at all, "=" or not


def _no_traceback(rc: int, out: str, err: str) -> None:
    assert "Traceback" not in err and "Traceback" not in out
    if rc != 0:
        one_line_error(rc, err)
    for text in (out,):
        assert "nan" not in text.split() and "inf" not in text.split()


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(overrides=st.lists(_OVERRIDE, min_size=1, max_size=3))
def test_fuzz_config_values_and_set_strings(overrides, capsys, monkeypatch):
    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "64M")  # each draw stays small
    sets = [f"--set={o}" for o in overrides]  # "--set=-x": a value, never an option
    t0 = time.monotonic()
    rc, out, err = run(capsys, "config", "show", *sets)
    _no_traceback(rc, out, err)
    event(f"config show: {'ok' if rc == 0 else 'refused'}")
    if rc != 0:
        return
    rc, out, err = run(capsys, "drive", "--legs", 1, "--set", "world.landmarks=2", *sets)
    _no_traceback(rc, out, err)
    event(f"drive: {'ok' if rc == 0 else 'refused'}")
    if rc == 0:
        assert "pose_uncertainty" in out
    assert time.monotonic() - t0 < 60, f"{overrides} took {time.monotonic() - t0:.0f} s"


# -- counts and flags found by an audit of bad input -----------------------------------------------

def test_too_many_local_workers_is_refused_before_anything_is_written(tmp_path, capsys):
    from slampilot.learning.executors import max_local_workers

    out = tmp_path / "w.policy"
    rc, _, err = run(capsys, "train", "--set", "psdp.m1=4", "--workers",
                     max_local_workers() + 1, "--out", out)
    one_line_error(rc, err, "--workers", f"at most {max_local_workers()}")
    assert list(tmp_path.iterdir()) == []  # no checkpoint folder, no lock
    rc, _, err = run(capsys, "reproduce", "--out", tmp_path / "rep", "--workers", 0)
    one_line_error(rc, err, "--workers", "must be >= 1")
    assert list(tmp_path.iterdir()) == []


def test_reproduce_refuses_a_config_inside_its_output_folder(tmp_path, capsys):
    rep = tmp_path / "rep"
    rep.mkdir()
    cfg = rep / "results.json"
    cfg.write_text("seed = 1\n")
    rc, _, err = run(capsys, "reproduce", "--out", rep, "--config", cfg, "--quiet")
    one_line_error(rc, err, "--out", "the config")
    assert cfg.read_text() == "seed = 1\n"


def test_fit_noise_refuses_a_negative_seed(tmp_path, capsys):
    write_mrclam(tmp_path / "d")
    rc, _, err = run(capsys, "fit-noise", "mrclam", tmp_path / "d", "--robot", 1, "--out",
                     tmp_path / "n.toml", "--seed", -1)
    one_line_error(rc, err, "--seed", "must be >= 0")


@pytest.mark.parametrize("argv, needles", [
    (["bench", "--legs", 10**15, "--quiet"], ("--legs", "memory limit")),
    (["explore", "--compare", "--worlds", 10**12, "--quiet"], ("--worlds", "between 1 and")),
    (["explore", "--worlds", 3, "--quiet"], ("--worlds applies only with --compare",)),
    (["explore", "--pairs", "frontier:hand", "--quiet"], ("--pairs applies only with",)),
    (["train", "--legs", 5, "--out", "x.policy"], ("--legs is deep RL's",)),
    (["train", "--envs", 4, "--out", "x.policy"], ("--envs is deep RL's",)),
])
def test_counts_without_bound_and_flags_that_do_not_apply_are_refused(tmp_path, capsys,
                                                                      monkeypatch, argv, needles):
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    rc, _, err = run(capsys, *argv)
    one_line_error(rc, err, *needles)
    assert time.perf_counter() - t0 < 60  # refused up front, not after the work
    assert list(tmp_path.iterdir()) == []


def test_policy_export_names_its_own_flag(tmp_path, capsys, small_policy):
    header = tmp_path / "p.h"
    header.write_bytes(small_policy.read_bytes())
    rc, _, err = run(capsys, "policy", "export", header, "--c", header)
    one_line_error(rc, err, "--c:", "is the policy")


# -- 20: found by an audit of every command's bad input ---------------------------------------------

@pytest.mark.parametrize("command", ["replay", "fit-noise"])
def test_outputs_onto_any_file_of_the_data_folder_are_refused(tmp_path, capsys, command):
    # not only the replayed robot's own files: the other robots' logs are the data set too
    data = tmp_path / "data"
    write_mrclam(data, robot=1)
    write_mrclam(data, robot=2)
    other = data / "Robot2_Odometry.dat"
    before = _snapshot(*data.iterdir())
    extra = ["--out", tmp_path / "n.toml"] if command == "fit-noise" else []
    rc, _, err = run(capsys, command, "mrclam", data, "--robot", 1, *extra, "--json", other)
    one_line_error(rc, err, "--json", "Robot2_Odometry.dat", "refusing to overwrite")
    assert _snapshot(*data.iterdir()) == before


def test_a_diverging_filter_stops_the_trials_on_its_leg():
    # an EKF far from the truth can diverge within a leg; the next decision must not see it
    from slampilot import HandController, LegSimulator, Scenarios, drive
    from slampilot.errors import SlampilotError

    cfg = Config()
    sim = LegSimulator(cfg)
    legs_run = []
    real_run = sim.run

    def run_and_break(state, scenarios, leg, *a, **k):
        out = real_run(state, scenarios, leg, *a, **k)
        legs_run.append(leg)
        if leg == 1:
            state.mu[2, 0] = np.nan
        return out

    sim.run = run_and_break
    trials = Scenarios.sample(cfg, seed=0, count=4, legs=3)
    with pytest.raises(SlampilotError, match="filter of trial 2 diverged on leg 2 of 3"):
        drive(sim, HandController(), trials)
    assert legs_run == [0, 1]


def test_a_filter_that_diverges_inside_a_leg_is_a_numerical_failure(tmp_path, capsys):
    """Noise ten times the defaults drives an estimate so far off (some 1e32 m) within a leg
    that a landmark placed from it lies on it after rounding, and the compiled update divided
    by zero: a traceback of numba's SystemError, before the checks after a leg could see it."""
    out = tmp_path / "d.json"
    rc, _, err = run(capsys, "drive", "--legs", 3, "--seed", 7, "--set", "noise.trans=10",
                     "--set", "noise.rot=10", "--json", out)
    one_line_error(rc, err, "numerical failure", "filter diverged")
    assert not out.exists()
    rc, _, err = run(capsys, "train", "--set", "psdp.m1=20", "--set", "psdp.horizon=1",
                     "--set", "robot.dt=10", "--workers", 1, "--out", tmp_path / "p.policy",
                     "--quiet")
    one_line_error(rc, err, "numerical failure", "filter diverged")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_legs_of_more_steps_than_any_run_can_drive_are_refused():
    """Counter noise needs no tables, so the memory limit did not see a config whose legs take
    8e10 steps (robot.dt = 1e-6 at 1 mm/s): one leg drove without a word until a 60 s limit
    stopped it."""
    from slampilot import LegSimulator
    from slampilot.errors import ConfigError

    cfg = Config().replace(noise={"streams": "counter"}, robot={"dt": 1e-6, "speed": 1e-3})
    with pytest.raises(ConfigError, match=r"79,187,095,462 time steps, more than 1,000,000"):
        LegSimulator(cfg)
    LegSimulator(Config().replace(noise={"streams": "counter"}, robot={"dt": 1e-3}))  # 83,400


@pytest.mark.parametrize("make", ["config file", "override", "checkpoint"])
def test_deeply_nested_inputs_are_one_line_errors(tmp_path, capsys, make):
    deep = "[" * 2000 + "]" * 2000
    if make == "config file":
        (tmp_path / "deep.toml").write_text(f"a = {deep}\n")
        rc, _, err = run(capsys, "config", "show", tmp_path / "deep.toml")
        one_line_error(rc, err, "deep.toml", "nested too deeply")
    elif make == "override":
        rc, _, err = run(capsys, "config", "show", "--set", f"actions.start_tangent={deep}")
        one_line_error(rc, err, "start_tangent", "nested too deeply")
    else:
        ckpt = tmp_path / "p.policy.ckpt"
        ckpt.mkdir()
        (ckpt / "meta.json").write_text(deep)
        rc, _, err = run(capsys, "train", *_sets(SMALL_SETS), "--out", tmp_path / "p.policy",
                         "--workers", 1, "--resume", "--quiet")
        one_line_error(rc, err, "meta.json", "nested too deeply")


def test_outputs_ending_in_a_slash_are_refused(tmp_path, capsys):
    rc, _, err = run(capsys, "drive", "--legs", 1, "--json", f"{tmp_path / 'new.json'}/")
    one_line_error(rc, err, "--json", "names a folder")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [
    ["drive", "--seed", 2**32],
    ["explore", "--seed", 2**32, "--budget-m", 5, "--quiet"],
    ["explore", "--seed", 2**32, "--budget-m", 5, "--quiet", "--compare", "--worlds", 1],
    ["drive", "--set", f"seed={2**32}"],
])
def test_seeds_beyond_the_config_range_are_refused(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(capsys, *argv)
    one_line_error(rc, err, "seed", str(2**32 - 1))


def test_fit_noise_seed_range_and_an_interval_without_replicates(tmp_path, capsys):
    write_mrclam(tmp_path / "d")
    common = ["fit-noise", "mrclam", tmp_path / "d", "--robot", 1, "--out", tmp_path / "n.toml"]
    rc, _, err = run(capsys, *common, "--seed", 2**32)
    one_line_error(rc, err, "--seed", "at most 4294967295")
    rc, _, err = run(capsys, *common, "--interval", "percentile", "--bootstrap", 0)
    one_line_error(rc, err, "--bootstrap", "no percentile interval")
    assert not (tmp_path / "n.toml").exists()


def test_train_refuses_a_continuous_box_without_width_before_training(tmp_path, capsys):
    pytest.importorskip("stable_baselines3", reason="deep RL needs the optional extra rl")
    rc, _, err = run(capsys, "train", "--out", tmp_path / "c.policy", "--algo", "ppo",
                     "--continuous", "--legs", 128, "--quiet", "--set",
                     "actions.start_tangent=[1.0]")
    one_line_error(rc, err, "actions.start_tangent", "two different")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, needles", [
    (["train", "--algo", "ppo", "--legs", 10**12, "--out", "x.policy", "--quiet"],
     ("--legs", "more than PSDP's largest run")),
    (["train", "--algo", "ppo", "--envs", 10**8, "--legs", 10**9, "--out", "x.policy",
      "--quiet"], ("sub-environments: between 1 and 1000",)),
])
def test_deep_rl_budgets_without_bound_are_refused(tmp_path, capsys, monkeypatch, argv,
                                                   needles):
    pytest.importorskip("stable_baselines3", reason="deep RL needs the optional extra rl")
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(capsys, *argv)
    one_line_error(rc, err, *needles)
    assert list(tmp_path.iterdir()) == []


def test_a_vector_environment_past_the_memory_limit_is_refused_before_it_allocates():
    # the deep-RL training refuses more than 1000 sub-environments first; the environment
    # itself, driven directly, checks the memory its noise tables would take
    pytest.importorskip("gymnasium", reason="the environments need the optional extra rl")
    from slampilot.envs import LegVectorEnv
    from slampilot.errors import SlampilotError

    with pytest.raises(SlampilotError, match="memory limit"):
        LegVectorEnv(10**8)


@pytest.fixture(scope="module")
def continuous_network_policy(tmp_path_factory) -> Path:
    pytest.importorskip("stable_baselines3", reason="deep RL needs the optional extra rl")
    from slampilot.learning.deep_rl import DeepRLSettings, train_network

    tiny = DeepRLSettings(envs=16, net=(8,), ppo_steps=4, ppo_batch=32, ppo_epochs=1)
    path = tmp_path_factory.mktemp("network") / "sac.policy"
    train_network(Config(), "ppo", True, legs=64, settings=tiny).policy.save(path)
    return path


@pytest.mark.parametrize("argv, needles", [
    (["bench", "--legs", 10, "--reference-legs", 2, "--quiet", "--policy"],
     ("--policy", "network policy")),
    (["explore", "--budget-m", 20, "--quiet", "--controller"], ("continuous",)),
    (["explore", "--compare", "--worlds", 1, "--budget-m", 20, "--quiet", "--pairs"],
     ("--pairs", "continuous")),
])
def test_network_policies_where_only_svm_or_discrete_ones_apply(tmp_path, capsys, monkeypatch,
                                                                continuous_network_policy,
                                                                argv, needles):
    monkeypatch.chdir(tmp_path)
    pol = continuous_network_policy
    last = {"--policy": pol, "--controller": f"policy:{pol}",
            "--pairs": f"frontier:hand,frontier:policy:{pol}"}[argv[-1]]
    rc, _, err = run(capsys, *argv, last)
    one_line_error(rc, err, *needles)
    assert list(tmp_path.iterdir()) == []
