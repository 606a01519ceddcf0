"""The ``train`` job (:mod:`slampilot.learning.training`) and ``slampilot policy info``: byte-identical
policies whatever executes the chunks (this process, local worker processes, a Dask cluster),
resuming after SIGKILL, the atomic appearance of the policy file, and one-line errors for bad
input.

Every run uses fixed seeds, so the suite is deterministic.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import load_config
from slampilot.errors import SlampilotError
from slampilot.learning import psdp, training
from slampilot.learning.policy import Policy

# 12 actions, 5 landmarks, 2 steps, 3 chunks per step: about a second in this process.
TINY = ["world.landmarks=5", "actions.start_tangent=[0.5, 1.0]",
        "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]", "actions.arrival_tangent=[0.5, 1.0]",
        "psdp.horizon=2", "psdp.m1=6", "psdp.chunk=2"]
# All 160 actions, 12 chunks per step: several seconds, long enough to be killed mid-run.
KILLABLE = ["world.landmarks=5", "psdp.horizon=2", "psdp.m1=24", "psdp.chunk=2"]


def _sets(overrides) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def _train_argv(out, overrides=TINY, *extra: str) -> list[str]:
    return ["train", *_sets(overrides), "--out", str(out), "--quiet", *extra]


def _one_line_error(err: str) -> str:
    """The stderr of a failed command: exactly one line, ``slampilot: error: ...``."""
    assert "Traceback" not in err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith("slampilot: error: "), err
    return lines[0]


def _run_cli(capsys, argv) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> bytes:
    """The TINY policy trained in this process (``--workers 1``), as bytes."""
    out = tmp_path_factory.mktemp("ref") / "ref.policy"
    assert main(_train_argv(out, TINY, "--workers", "1")) == 0
    return out.read_bytes()


@pytest.fixture(scope="module")
def reference_file(tmp_path_factory, reference) -> Path:
    p = tmp_path_factory.mktemp("reffile") / "tiny.policy"
    p.write_bytes(reference)
    return p


# -- determinism --------------------------------------------------------------------------------

def test_same_seed_same_bytes_other_seed_other_bytes(tmp_path, capsys, reference):
    a = tmp_path / "a" / "p.policy"
    b = tmp_path / "b" / "p.policy"
    a.parent.mkdir()
    b.parent.mkdir()
    rc, out, _ = _run_cli(capsys, _train_argv(a, TINY, "--workers", "1"))
    assert rc == 0 and out.startswith(f"wrote {a}: 2-step policy")
    assert main(_train_argv(b, TINY + ["seed=0"], "--workers", "1")) == 0  # seed 0 is the default
    assert a.read_bytes() == reference == b.read_bytes()

    other = tmp_path / "c.policy"
    assert main(_train_argv(other, TINY + ["seed=7"], "--workers", "1")) == 0
    assert other.read_bytes() != reference
    # Not just the stored seed: the learned classifiers differ.
    p_ref, p_other = Policy.from_bytes(reference), Policy.load(other)
    assert p_other.config.seed == 7
    assert not all(s.same_as(o) for s, o in zip(p_ref.steps, p_other.steps))


def test_training_log_rates_leave_out_the_svm_fit(tmp_path):
    # The log's legs per second is the roll-outs' rate: the SVM fit's seconds are not in it.
    out = tmp_path / "p.policy"
    assert main(_train_argv(out, TINY, "--workers", "1")) == 0
    log = json.loads(training.log_path(out).read_text())
    assert log["executor"] == "in-process" and set(log["steps"]) == {"1", "2"}
    for t, step in log["steps"].items():
        assert step["seconds"] > step["svm_seconds"] > 0
        assert step["legs_run"] == psdp.legs_per_step(load_config(None, TINY), int(t))
        assert step["legs_per_second"] == pytest.approx(
            step["legs_run"] / (step["seconds"] - step["svm_seconds"]), rel=1e-12)


@pytest.mark.slow
def test_two_local_workers_give_the_same_bytes(tmp_path, reference):
    out = tmp_path / "p.policy"
    assert main(_train_argv(out, TINY, "--workers", "2")) == 0
    assert out.read_bytes() == reference
    log = json.loads(training.log_path(out).read_text())
    assert log["executor"] == "2 local processes"


@pytest.mark.slow
def test_counter_noise_gives_the_same_bytes_on_two_workers_and_in_other_chunks(tmp_path):
    # counter noise computes each normal from the trial's key where a leg reads it: the bytes
    # must not depend on which process ran a chunk, nor on how the start states were chunked
    counter = TINY + ["noise.streams=\"counter\""]
    runs = {}
    for name, extra, workers in (("one", [], "1"), ("two", [], "2"),
                                 ("chunks", ["psdp.chunk=4"], "1")):
        out = tmp_path / f"{name}.policy"
        assert main(_train_argv(out, counter + extra, "--workers", workers)) == 0
        runs[name] = out.read_bytes()
    assert runs["one"] == runs["two"]
    # the chunk size is stored in the policy's config, so compare the learned steps
    one, chunks = Policy.from_bytes(runs["one"]), Policy.from_bytes(runs["chunks"])
    assert all(a.same_as(b) for a, b in zip(one.steps, chunks.steps))


@pytest.mark.slow
def test_policy_bytes_do_not_depend_on_the_hash_seed(tmp_path):
    # set and dict orders of strings change with PYTHONHASHSEED: nothing learned may follow them
    outs = []
    for hash_seed in ("0", "12345"):
        out = tmp_path / f"h{hash_seed}.policy"
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        r = subprocess.run([sys.executable, "-m", "slampilot", *_train_argv(out, TINY,
                                                                            "--workers", "1")],
                           env=env, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_bytes(tmp_path, reference):
    from distributed import Client, LocalCluster

    out = tmp_path / "p.policy"
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        address = cluster.scheduler_address
        assert main(_train_argv(out, TINY, "--scheduler", address)) == 0
        # The chunks ran on the cluster's workers.
        assert len(client.scheduler_info()["workers"]) == 2
    assert out.read_bytes() == reference
    log = json.loads(training.log_path(out).read_text())
    assert log["executor"] == f"Dask cluster at {address}"
    assert not training.checkpoint_dir(out).exists()


# -- checkpoints, SIGKILL and resuming --------------------------------------------------------

# The training run to be killed: ``train`` in a process of its own, which stops (sleeps) in
# ``on_chunk`` right after the first chunk of step ``STOP_AT`` is checkpointed, having first
# written the file ``READY``.  The test waits for that file and kills a process that can no
# longer move on, so what the checkpoint holds at the kill is known exactly: no race with a
# poll.
_BLOCKING_TRAIN = """
import os, sys, time
from pathlib import Path
from slampilot.config import load_config
from slampilot.learning import training

out, stop_at, ready, resume = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3]), sys.argv[4]
overrides = sys.argv[5:]

def on_chunk(t, c):
    if t == stop_at:
        tmp = ready.with_name(ready.name + ".tmp")
        tmp.write_text(f"{t} {c}")
        os.replace(tmp, ready)
        while True:
            time.sleep(60)

training.train(load_config(None, overrides), out, workers=1, resume=resume == "1",
               on_chunk=on_chunk)
sys.exit(3)  # not reached: the run is killed in on_chunk
"""


def _start_blocking_train(out: Path, overrides, stop_at: int, ready: Path,
                          resume: bool = False) -> subprocess.Popen:
    cmd = [sys.executable, "-c", _BLOCKING_TRAIN, str(out), str(stop_at), str(ready),
           "1" if resume else "0", *overrides]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=out.parent, start_new_session=True)


def _kill_when_ready(proc: subprocess.Popen, ready: Path, timeout: float = 300.0) -> str:
    """Wait for ``ready`` (the run is then parked in ``on_chunk``), SIGKILL the run and return
    what ``ready`` says (``"t c"``).  Fails if the run ends first; ``timeout`` only guards
    against a hang (the run takes seconds)."""
    deadline = time.monotonic() + timeout
    try:
        while not ready.exists():
            if proc.poll() is not None:
                out, err = proc.communicate()
                pytest.fail(f"training ended (rc {proc.returncode}) before it could be killed: "
                            f"{out.decode()} {err.decode()}")
            if time.monotonic() > deadline:
                pytest.fail(f"no {ready.name} after {timeout:.0f} s")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    return ready.read_text()


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_same_bytes(tmp_path, capsys):
    cfg = load_config(None, KILLABLE)
    n = psdp.n_chunks(cfg)
    assert n == 12

    # The uninterrupted run.
    full = tmp_path / "full" / "p.policy"
    full.parent.mkdir()
    training.train(cfg, full, workers=1)
    expected = full.read_bytes()

    out = tmp_path / "run" / "p.policy"
    out.parent.mkdir()
    ckpt = training.checkpoint_dir(out)

    # Kill 1: in step 2, right after its first chunk is checkpointed.
    proc = _start_blocking_train(out, KILLABLE, 2, tmp_path / "ready1")
    assert _kill_when_ready(proc, tmp_path / "ready1") == "2 0"
    assert not out.exists(), "a killed run left a policy file"
    assert not training.log_path(out).exists()
    done2 = {p.name for p in ckpt.glob("step2_chunk*.npz")}
    assert done2 == {"step2_chunk0.npz"} and not (ckpt / "step2.npz").exists()

    # Without --resume, a rerun refuses to touch the checkpoint; with another config too.
    before = _leftovers(ckpt)
    rc, stdout, err = _run_cli(capsys, _train_argv(out, KILLABLE, "--workers", "1"))
    assert rc == 2 and "--resume" in _one_line_error(err) and stdout == ""
    rc, stdout, err = _run_cli(capsys, _train_argv(out, KILLABLE + ["seed=3"], "--workers", "1",
                                                   "--resume"))
    assert rc == 2 and "different config" in _one_line_error(err)
    assert _leftovers(ckpt) == before and not out.exists()

    # Kill 2: the resumed run finishes step 2 and is killed after the first chunk of step 1.
    proc = _start_blocking_train(out, KILLABLE, 1, tmp_path / "ready2", resume=True)
    assert _kill_when_ready(proc, tmp_path / "ready2") == "1 0"
    assert not out.exists()
    assert (ckpt / "step2.npz").exists()
    done1 = {p.name for p in ckpt.glob("step1_chunk*.npz")}
    assert done1 == {"step1_chunk0.npz"}

    # Resume to completion: only the missing chunks of step 1 are computed.
    ran = []
    policy = training.train(cfg, out, workers=1, resume=True,
                            on_chunk=lambda t, c: ran.append((t, c)))
    assert ran == [(1, c) for c in range(1, n)]
    assert out.read_bytes() == expected
    assert policy.to_bytes() == expected
    assert not ckpt.exists()
    assert _leftovers(out.parent) == ["p.policy", "p.policy.log.json"]


class _Stop(Exception):
    pass


def _interrupt_after(k: int):
    calls = []

    def on_chunk(t, c):
        calls.append((t, c))
        if len(calls) == k:
            raise _Stop

    return on_chunk


def test_interrupted_run_refusals_and_resume(tmp_path, capsys, reference):
    cfg = load_config(None, TINY)
    out = tmp_path / "p.policy"
    ckpt = training.checkpoint_dir(out)
    with pytest.raises(_Stop):
        training.train(cfg, out, workers=1, on_chunk=_interrupt_after(4))
    assert not out.exists() and not training.log_path(out).exists()
    assert (ckpt / "meta.json").exists() and (ckpt / "step2.npz").exists()
    before = _leftovers(ckpt)

    rc, stdout, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1"))
    assert rc == 2 and stdout == ""
    assert "interrupted run" in _one_line_error(err) and "--resume" in err
    for changed in (["seed=1"], ["psdp.m1=8"], ["svm.C=2.0"]):
        rc, stdout, err = _run_cli(capsys, _train_argv(out, TINY + changed, "--workers", "1",
                                                       "--resume"))
        assert rc == 2 and stdout == ""
        assert "different config" in _one_line_error(err)
    assert _leftovers(ckpt) == before and not out.exists()

    rc, stdout, _ = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 0 and stdout.startswith(f"wrote {out}")
    assert out.read_bytes() == reference
    assert not ckpt.exists()


def test_damaged_checkpoint_is_a_one_line_error(tmp_path, capsys):
    cfg = load_config(None, TINY)
    out = tmp_path / "p.policy"
    with pytest.raises(_Stop):
        training.train(cfg, out, workers=1, on_chunk=_interrupt_after(1))
    ckpt = training.checkpoint_dir(out)
    (chunk,) = ckpt.glob("step2_chunk*.npz")
    chunk.write_bytes(chunk.read_bytes()[:50])
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "unreadable" in _one_line_error(err)
    (ckpt / "meta.json").write_text("{not json")
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "not a usable checkpoint" in _one_line_error(err)
    assert not out.exists()


def test_policy_file_appears_atomically(tmp_path, reference):
    cfg = load_config(None, TINY)
    out = tmp_path / "p.policy"
    ckpt = training.checkpoint_dir(out)
    seen = []

    def on_chunk(t, c):
        # Mid-training: no policy file, no log, the chunk is checkpointed.
        assert not out.exists()
        assert not training.log_path(out).exists()
        assert (ckpt / f"step{t}_chunk{c}.npz").exists()
        assert (ckpt / "meta.json").exists()
        seen.append((t, c))

    training.train(cfg, out, workers=1, on_chunk=on_chunk)
    n = psdp.n_chunks(cfg)
    assert sorted(seen) == sorted((t, c) for t in (1, 2) for c in range(n))
    assert out.read_bytes() == reference
    assert not ckpt.exists()
    assert _leftovers(tmp_path) == ["p.policy", "p.policy.log.json"]  # no temporary files
    log = json.loads(training.log_path(out).read_text())
    assert log["executor"] == "in-process"
    assert set(log["steps"]) == {"1", "2"}
    assert all(s["legs_run"] == psdp.legs_per_step(cfg, int(t))
               for t, s in log["steps"].items())


def test_failure_before_any_chunk_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    """A run that cannot start (here: no executor) leaves no checkpoint folder that would make
    the next run demand --resume."""
    def no_executor(workers, scheduler):
        raise SlampilotError("cannot reach the Dask scheduler at tcp://nowhere:1: refused")

    monkeypatch.setattr(training, "make_executor", no_executor)
    out = tmp_path / "p.policy"
    for _ in range(2):  # the second attempt fails the same way, not with "interrupted run"
        rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--scheduler", "tcp://nowhere:1"))
        assert rc == 2 and "cannot reach the Dask scheduler" in _one_line_error(err)
        assert _leftovers(tmp_path) == []


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("override, key", [
    ("psdp.m1=0", "psdp.m1"),
    ("psdp.horizon=0", "psdp.horizon"),
    ("actions.start_tangent=[]", "actions.start_tangent"),
    ("psdp.chunk=0", "psdp.chunk"),
    ("psdp.m2=-1", "psdp.m2"),
])
def test_bad_config_is_a_one_line_error(tmp_path, capsys, override, key):
    out = tmp_path / "p.policy"
    rc, stdout, err = _run_cli(capsys, _train_argv(out, TINY + [override], "--workers", "1"))
    assert rc != 0 and stdout == ""
    assert key in _one_line_error(err)
    assert _leftovers(tmp_path) == []


def test_out_in_a_missing_folder(tmp_path, capsys):
    out = tmp_path / "missing" / "p.policy"
    rc, stdout, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1"))
    assert rc != 0 and stdout == ""
    assert "does not exist" in _one_line_error(err)
    assert _leftovers(tmp_path) == []


def test_out_is_a_folder(tmp_path, capsys):
    rc, _, err = _run_cli(capsys, _train_argv(tmp_path, TINY, "--workers", "1"))
    assert rc != 0 and "is a folder" in _one_line_error(err)
    assert _leftovers(tmp_path) == []


def test_zero_workers(tmp_path, capsys):
    rc, _, err = _run_cli(capsys, _train_argv(tmp_path / "p.policy", TINY, "--workers", "0"))
    assert rc != 0 and "--workers" in _one_line_error(err)
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    """The real thing, in a process of its own.  How long it takes is not asserted (a loaded
    machine makes any bound flaky); that the wait is bounded is the next test's business.  The
    subprocess timeout only guards against a hang."""
    out = tmp_path / "p.policy"
    cmd = [sys.executable, "-m", "slampilot", *_train_argv(out, TINY, "--scheduler",
                                                           "tcp://127.0.0.1:1")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode != 0 and proc.stdout == ""
    assert "tcp://127.0.0.1:1" in _one_line_error(proc.stderr)
    assert _leftovers(tmp_path) == []  # no policy, no log, no checkpoint folder


def test_scheduler_connection_is_given_a_bounded_timeout(tmp_path, capsys, monkeypatch):
    """The Dask client is asked to give up after a finite, short timeout, and its timeout error
    becomes the one-line error naming the address (no clock involved)."""
    import distributed

    calls = []

    def client(address, **kw):
        calls.append((address, kw))
        raise TimeoutError(f"Timed out trying to connect to {address} after {kw['timeout']} s")

    monkeypatch.setattr(distributed, "Client", client)
    rc, stdout, err = _run_cli(capsys, _train_argv(tmp_path / "p.policy", TINY, "--scheduler",
                                                   "tcp://127.0.0.1:1"))
    assert rc != 0 and stdout == ""
    line = _one_line_error(err)
    assert "tcp://127.0.0.1:1" in line and "Timed out" in line
    assert len(calls) == 1 and calls[0][0] == "tcp://127.0.0.1:1"
    assert 0 < calls[0][1]["timeout"] <= 10
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("address", ["no-port", "bogus://127.0.0.1:1"])
def test_malformed_scheduler_address(tmp_path, capsys, address):
    rc, _, err = _run_cli(capsys, _train_argv(tmp_path / "p.policy", TINY, "--scheduler",
                                              address))
    assert rc != 0 and address in _one_line_error(err)
    assert _leftovers(tmp_path) == []


def _hostile_files(reference: bytes) -> dict[str, bytes]:
    rng = np.random.default_rng(99)
    random = rng.bytes(4096)
    return {
        "random": random,
        "random-zip-magic": b"PK\x03\x04" + random,
        "empty": b"",
        "text": b"hello, not a policy\n",
        "truncated-10": reference[:10],
        "truncated-half": reference[: len(reference) // 2],
        "truncated-1": reference[:-1],
        "flipped-byte": reference[:200] + bytes([reference[200] ^ 0xFF]) + reference[201:],
    }


@pytest.mark.parametrize("kind", ["random", "random-zip-magic", "empty", "text", "truncated-10",
                                  "truncated-half", "truncated-1", "flipped-byte"])
@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
def test_policy_info_on_hostile_file(tmp_path, capsys, reference, kind, as_json):
    p = tmp_path / "bad.policy"
    p.write_bytes(_hostile_files(reference)[kind])
    rc, stdout, err = _run_cli(capsys, ["policy", "info", str(p)] + (["--json"] if as_json else []))
    assert rc != 0 and stdout == ""
    assert "bad.policy" in _one_line_error(err)


def test_policy_info_missing_file(tmp_path, capsys):
    rc, stdout, err = _run_cli(capsys, ["policy", "info", str(tmp_path / "nope.policy")])
    assert rc != 0 and stdout == "" and "nope.policy" in _one_line_error(err)


# -- policy info -----------------------------------------------------------------------------------

def test_policy_info_text(capsys, reference_file):
    policy = Policy.load(reference_file)
    rc, out, err = _run_cli(capsys, ["policy", "info", str(reference_file)])
    assert rc == 0 and err == ""
    assert "horizon T = 2" in out
    lines = out.splitlines()
    for t, fig in enumerate(policy.training["steps"], start=1):
        counts = fig["label_counts"]
        assert sum(counts.values()) == 6
        (row,) = [ln for ln in lines if ln.startswith(f"pi_{t} ")]
        top_label, top_count = max(counts.items(), key=lambda kv: (kv[1], -int(kv[0])))
        assert f"{top_label} ({top_count})" in row
        assert f"{policy.steps[t - 1].n_classes}" in row.split()
    assert "config:" in out and "[psdp]" in out and "  horizon = 2" in out and "  m1 = 6" in out
    rc, brief, _ = _run_cli(capsys, ["policy", "info", "--brief", str(reference_file)])
    assert rc == 0 and "horizon T = 2" in brief and "[psdp]" not in brief


def test_policy_info_json(capsys, reference_file):
    rc, out, err = _run_cli(capsys, ["policy", "info", "--json", str(reference_file)])
    assert rc == 0 and err == ""
    d = json.loads(out)
    cfg = load_config(None, TINY)
    assert d["horizon"] == 2 and d["actions"] == cfg.n_actions == 12
    assert d["config"] == cfg.to_dict()
    assert [s["step"] for s in d["steps"]] == [1, 2]
    for s in d["steps"]:
        assert sum(s["label_counts"].values()) == cfg.psdp.m1
        assert all(0 <= int(a) < 12 for a in s["label_counts"])
    assert d["training"]["legs"] == sum(psdp.legs_per_step(cfg, t) for t in (1, 2))


# -- one run per checkpoint folder (reliability issue, case 10) ------------------------------------

def test_concurrent_run_is_told_another_run_holds_the_folder(tmp_path, capsys):
    out = tmp_path / "p.policy"
    ready = tmp_path / "READY"
    # The first run is parked after its first chunk of step 2: live, holding the folder.
    proc = _start_blocking_train(out, KILLABLE, 2, ready)
    try:
        deadline = time.monotonic() + 300
        while not ready.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the first run made no checkpoint in time"
            time.sleep(0.05)
        # The first run is live: the second neither races it nor is told to remove its folder.
        for extra in ((), ("--resume",)):
            rc, stdout, err = _run_cli(capsys, _train_argv(out, KILLABLE, "--workers", "1",
                                                           *extra))
            line = _one_line_error(err)
            assert rc == 2 and stdout == ""
            assert "another run holds" in line and "remove" not in line
    finally:
        proc.kill()
        proc.communicate(timeout=30)
    # Killed, it holds nothing: a rerun may resume.
    rc, _, err = _run_cli(capsys, _train_argv(out, KILLABLE, "--workers", "1"))
    assert rc == 2 and "--resume" in _one_line_error(err)


def test_lock_is_taken_and_released(tmp_path):
    import fcntl

    from slampilot.learning.checkpoint import lock_path

    cfg = load_config(None, TINY)
    out = tmp_path / "p.policy"
    held = []

    def on_chunk(t, c):
        fd = os.open(lock_path(out), os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
        held.append((t, c))

    training.train(cfg, out, workers=1, on_chunk=on_chunk)
    assert held and not lock_path(out).exists()
    assert _leftovers(tmp_path) == ["p.policy", "p.policy.log.json"]


# -- tampered checkpoint chunks (reliability issue, case 16) ---------------------------------------

def _interrupted(tmp_path: Path, after: int = 1) -> Path:
    """The policy file of a TINY run stopped after ``after`` chunks (its checkpoint kept)."""
    out = tmp_path / "p.policy"
    with pytest.raises(_Stop):
        training.train(load_config(None, TINY), out, workers=1,
                       on_chunk=_interrupt_after(after))
    return out


def _rewrite_npz(path: Path, change) -> None:
    import io

    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


def _tamper_missing_key(a):
    del a["values"]


def _tamper_width(a):
    a["features"] = np.zeros((a["features"].shape[0], a["features"].shape[1] + 1))


def _tamper_nan(a):
    a["values"] = a["values"].copy()
    a["values"][0, 0] = np.nan


def _tamper_labels(a):
    a["labels"] = a["labels"] + 1000


def _tamper_legs(a):
    a["legs"] = np.array(int(a["legs"]) + 1)


def _tamper_run(a):
    a["run"] = np.array("0" * 64)  # a chunk of another run (another seed, another world)


@pytest.mark.parametrize("tamper", [_tamper_missing_key, _tamper_width, _tamper_nan,
                                    _tamper_labels, _tamper_legs, _tamper_run],
                         ids=["missing-key", "wrong-width", "nan", "labels", "legs", "run"])
def test_tampered_chunk_is_a_one_line_error_naming_it(tmp_path, capsys, tamper):
    out = _interrupted(tmp_path)
    (chunk,) = training.checkpoint_dir(out).glob("step2_chunk*.npz")
    _rewrite_npz(chunk, tamper)
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    line = _one_line_error(err)
    assert rc == 2 and chunk.name in line and "delete" in line and "start over" in line
    assert not out.exists()
    # Deleting the chunk, as the message says, lets the run resume.
    chunk.unlink()
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 0, err


def test_tampered_step_is_a_one_line_error(tmp_path, capsys):
    out = _interrupted(tmp_path, after=4)
    step = training.checkpoint_dir(out) / "step2.npz"
    _rewrite_npz(step, lambda a: a.update(n_features=np.array(int(a["n_features"]) + 3)))
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "step2.npz" in _one_line_error(err)


@pytest.mark.parametrize("change, needle", [
    (lambda a: a.update(gamma=np.array(7.5)), "gamma 7.5, the config's is"),
    (lambda a: a.update(classes=a["classes"] + 500), "classes outside"),
    (lambda a: a.update(run=np.array("0" * 64)), "made by another run"),
], ids=["gamma", "classes", "run"])
def test_a_step_of_another_run_is_refused(tmp_path, capsys, change, needle):
    out = _interrupted(tmp_path, after=4)
    step = training.checkpoint_dir(out) / "step2.npz"
    _rewrite_npz(step, change)
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    line = _one_line_error(err)
    assert rc == 2 and "step2.npz" in line and needle in line
    assert not out.exists()


def test_a_chunk_of_another_seed_is_refused(tmp_path, capsys):
    # the same shapes and leg counts: only the run's digest tells the two apart
    runs = {}
    for seed in (0, 7):
        out = tmp_path / f"s{seed}" / "p.policy"
        out.parent.mkdir()
        with pytest.raises(_Stop):
            training.train(load_config(None, TINY + [f"seed={seed}"]), out, workers=1,
                           on_chunk=_interrupt_after(1))
        runs[seed] = training.checkpoint_dir(out)
    (theirs,) = runs[7].glob("step2_chunk*.npz")
    for mine in runs[0].glob("step2_chunk*.npz"):
        mine.unlink()
    (runs[0] / theirs.name).write_bytes(theirs.read_bytes())
    rc, _, err = _run_cli(capsys, _train_argv(tmp_path / "s0" / "p.policy", TINY, "--workers",
                                              "1", "--resume"))
    assert rc == 2 and "made by another run" in _one_line_error(err)


def test_a_landmark_file_changed_under_its_name_is_refused_on_resume(tmp_path, capsys):
    lm = tmp_path / "lm.txt"
    lm.write_text("".join(f"{x} {y}\n" for x, y in [(5, 5), (10, 20), (30, 8), (33, 33),
                                                     (22, 31)]))
    over = TINY + [f"world.landmark_file={lm}"]
    out = tmp_path / "p.policy"
    with pytest.raises(_Stop):
        training.train(load_config(None, over), out, workers=1, on_chunk=_interrupt_after(1))
    lm.write_text(lm.read_text().replace("30 8", "30.5 8"))
    rc, _, err = _run_cli(capsys, _train_argv(out, over, "--workers", "1", "--resume"))
    assert rc == 2 and "landmark or obstacle file" in _one_line_error(err)
    assert not out.exists()


@pytest.mark.parametrize("meta", ['{"format": "slampilot-checkpoint", "config": null}',
                                  '{"format": "slampilot-checkpoint", "config": [1]}', "[1]",
                                  "fifo", "latin-1"])
def test_a_meta_file_that_is_no_checkpoint_is_one_line(tmp_path, capsys, meta):
    out = _interrupted(tmp_path)
    path = training.checkpoint_dir(out) / "meta.json"
    text = path.read_text()
    path.unlink()
    if meta == "fifo":
        os.mkfifo(path)  # read as a file, it would block the run forever
    elif meta == "latin-1":
        path.write_bytes(b"\xff\xfe" + text.encode())  # before: "Expecting value: line 1 ..."
    else:
        path.write_text(meta)
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "not a usable checkpoint" in _one_line_error(err)
    if meta == "latin-1":
        assert "not UTF-8 text (invalid start byte at byte 0)" in _one_line_error(err)


def test_a_checkpoint_member_claiming_a_huge_array_is_refused_before_allocating(tmp_path,
                                                                                capsys):
    """Before: np.load believed the member's header and tried to allocate what it claimed."""
    import io
    import zipfile

    out = _interrupted(tmp_path)
    (chunk,) = training.checkpoint_dir(out).glob("step2_chunk*.npz")
    with zipfile.ZipFile(chunk) as zf:
        members = {i.filename: zf.read(i.filename) for i in zf.infolist()}
    raw = members["features.npy"]
    buf = io.BytesIO(raw)
    np.lib.format.read_magic(buf)
    _, fortran, dtype = np.lib.format.read_array_header_1_0(buf)
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": np.lib.format.dtype_to_descr(dtype),
                                                "fortran_order": fortran,
                                                "shape": (10**11, 6)})
    members["features.npy"] = head.getvalue() + raw[buf.tell():]
    with zipfile.ZipFile(chunk, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    line = _one_line_error(err)
    assert rc == 2 and chunk.name in line and "not the size its header claims" in line


def test_a_compressed_or_oversized_checkpoint_member_is_refused(tmp_path, capsys):
    import zipfile

    out = _interrupted(tmp_path)
    (chunk,) = training.checkpoint_dir(out).glob("step2_chunk*.npz")
    with np.load(chunk) as z:
        arrays = {k: z[k] for k in z.files}
    # a member that inflates far past the file (a zip bomb): refused before it is inflated
    arrays["features"] = np.zeros((200_000, 6))
    with zipfile.ZipFile(chunk, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for k, v in arrays.items():
            import io

            buf = io.BytesIO()
            np.save(buf, v)
            zf.writestr(k + ".npy", buf.getvalue())
    assert chunk.stat().st_size < 100_000
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "compressed member" in _one_line_error(err)
    chunk.write_bytes(b"PK" + b"\0" * (1 << 21))  # larger than any chunk of this config
    rc, _, err = _run_cli(capsys, _train_argv(out, TINY, "--workers", "1", "--resume"))
    assert rc == 2 and "larger than" in _one_line_error(err)
