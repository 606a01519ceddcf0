"""Local worker processes end with the command that started them, however it ends.

``train``, ``reproduce`` and ``evaluate`` are run as a user runs them, in a session of their own,
and killed with SIGKILL mid-run (``train`` and ``reproduce`` parked by a test hook at a known
moment, since a small run can finish between a poll and a kill; ``evaluate``, which starts no
process, after its first progress report of a run of minutes); then no process of that session
may be left 5 s later: no worker, no multiprocessing
resource tracker.  A process's session outlives its parent, so the session finds the workers even
after they are re-parented.  Ctrl-C (SIGINT to the whole process group, as a terminal sends it)
gives the one-line message and exit status 130, no worker traceback; ``--resume`` then gives the
bytes of an uninterrupted run.

The processes are found through ``/proc``: Linux only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from slampilot.config import load_config
from slampilot.learning import psdp, training
from slampilot.learning.executors import LocalProcesses
from test_training import TINY, _train_argv

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or
                                not Path("/proc/self/stat").exists(),
                                reason="finds processes through Linux's /proc")

# 32 actions, 5 landmarks, 2 steps of 8 chunks: a few seconds on two workers.  Killed after the
# first chunk of step 2, a run still has the rest of step 2, two SVM fits and all of step 1 to do.
SMALL = ["psdp.m1=40", "psdp.chunk=5", "psdp.horizon=2", "world.landmarks=5",
         "actions.start_tangent=[0.5, 1.0]", "actions.arrival_tangent=[0.5, 1.0]"]
GONE_WITHIN = 5.0  # seconds after the kill
INTERRUPTED = ("slampilot: interrupted; finished chunks are kept: rerun with --resume "
               "to continue\n")


# -- processes, through /proc ------------------------------------------------------------------

def _stat(pid: int) -> tuple[str, int, int] | None:
    """(state, ppid, session) of ``pid``, or None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read().decode(errors="replace")
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()  # the command name may hold spaces
    return fields[0], int(fields[1]), int(fields[3])


def _session(sid: int) -> dict[int, tuple[int, str]]:
    """The live processes of session ``sid`` (zombies are dead): pid -> (ppid, command line)."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        st = _stat(int(entry))
        if st is None or st[2] != sid or st[0] in "ZXx":
            continue
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(
                errors="replace").strip()
        except OSError:
            cmd = ""
        found[int(entry)] = (st[1], cmd)
    return found


def _wait_gone(sid: int, timeout: float = GONE_WITHIN) -> tuple[float, dict]:
    """Wait until session ``sid`` has no live process; (seconds taken, what is left)."""
    t0 = time.monotonic()
    while True:
        left = _session(sid)
        elapsed = time.monotonic() - t0
        if not left or elapsed > timeout:
            return elapsed, left
        time.sleep(0.05)


# The command line with a test hook in its main process: when the run reaches ``WHEN`` it writes
# the file ``READY`` and sleeps there, until a signal ends it.  A kill or a Ctrl-C then lands at
# a known moment, however fast the machine (a small run takes a second or two, so a test that
# polled for a checkpoint file and then signalled could find the run already finished).
#   step-N-first-chunk: right after the first chunk of PSDP step N is checkpointed (the workers
#                       are running the others);
#   first-fit:          when the SVM of step 2 is about to be fitted (the workers wait);
#   MOMENT+go:          parked at MOMENT until the file ``go`` appears beside ``READY``, then
#                       on with the run.
PARKED_CLI = """
import os, sys, time
from pathlib import Path

ready, when, argv = Path(sys.argv[1]), sys.argv[2], sys.argv[3:]
go = ready.with_name("go")
until_go = when.endswith("+go")
when = when.removesuffix("+go")


def park():
    tmp = ready.with_name(ready.name + ".tmp")
    tmp.write_text(when)
    os.replace(tmp, ready)
    # Short naps: the kernel may hand a Ctrl-C to another thread of this process (native
    # libraries start threads that do not block SIGINT), and Python raises it in the main
    # thread only when that thread next runs (a long sleep here once hid it for a minute).
    while not (until_go and go.exists()):
        time.sleep(0.05)


from slampilot.learning import checkpoint, psdp

if when.startswith("step-") and when.endswith("-first-chunk"):
    step = int(when.split("-")[1])
    save = checkpoint.Checkpoint.save_chunk

    def save_chunk(self, t, r):
        save(self, t, r)
        if t == step:
            park()

    checkpoint.Checkpoint.save_chunk = save_chunk
elif when == "first-fit":
    psdp.fit_step = lambda *args, **kw: park()
else:
    raise SystemExit(f"unknown moment {when}")

from slampilot.cli import main

sys.exit(main(argv))
"""


def _as_in_a_terminal() -> None:
    """In the child before it runs: Ctrl-C at its default, as a terminal starts a command.  A
    suite run from a background job inherits SIGINT ignored (a shell ignores it for its
    background children, and Python keeps an inherited ignore), and the command would then
    never see the Ctrl-C that these tests send."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Command:
    """``python -m slampilot ARGV`` in a session of its own, output to files; with ``park``, the
    same command line parked at that moment (see :data:`PARKED_CLI`)."""

    def __init__(self, argv, folder: Path, park: str | None = None):
        self.out_file = folder / "stdout.txt"
        self.err_file = folder / "stderr.txt"
        self.ready = folder / "parked"
        cmd = [sys.executable, "-m", "slampilot", *argv] if park is None else \
            [sys.executable, "-c", PARKED_CLI, str(self.ready), park, *argv]
        with open(self.out_file, "wb") as out, open(self.err_file, "wb") as err:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=err, cwd=folder,
                                         start_new_session=True, preexec_fn=_as_in_a_terminal)
        self.sid = self.proc.pid  # session (and process group) leader

    def wait_parked(self) -> None:
        """Wait until the run is parked: from then on it cannot move on by itself."""
        self.wait_for(self.ready.exists, "the run parked")

    def go_on(self) -> None:
        """Let a run parked at ``MOMENT+go`` go on."""
        self.ready.with_name("go").write_text("go")

    def output(self) -> tuple[str, str]:
        return self.out_file.read_text(), self.err_file.read_text()

    def wait_for(self, ready, what: str, timeout: float = 300.0) -> None:
        """Wait (generously) until ``ready()``; fail if the command ends first."""
        deadline = time.monotonic() + timeout
        while not ready():
            if self.proc.poll() is not None:
                out, err = self.output()
                pytest.fail(f"the command ended (rc {self.proc.returncode}) before {what}: "
                            f"{out} {err}")
            if time.monotonic() > deadline:
                pytest.fail(f"no {what} within {timeout:.0f} s")
            time.sleep(0.05)

    def children(self) -> dict[int, tuple[int, str]]:
        return {pid: v for pid, v in _session(self.sid).items() if v[0] == self.proc.pid}

    def kill_leader(self, sig=signal.SIGKILL) -> None:
        """Send ``sig`` to the command's own process only (not its group) and reap it."""
        os.kill(self.proc.pid, sig)
        self.proc.wait(timeout=60)

    def cleanup(self) -> None:
        """Whatever a failed test left: kill the command and everything in its group."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=60)
        try:
            os.killpg(self.sid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


@pytest.fixture
def command(tmp_path):
    started = []

    def start(argv, folder: Path | None = None, park: str | None = None) -> Command:
        folder = tmp_path if folder is None else folder
        folder.mkdir(parents=True, exist_ok=True)
        c = Command(argv, folder, park)
        started.append(c)
        return c

    yield start
    for c in started:
        c.cleanup()


@pytest.fixture(scope="module")
def small_reference(tmp_path_factory) -> bytes:
    """The SMALL policy of an uninterrupted run (in this process: the same bytes as on workers)."""
    out = tmp_path_factory.mktemp("small") / "ref.policy"
    training.train(load_config(None, SMALL), out, workers=1)
    return out.read_bytes()


def _assert_workers_running(cmd: Command, n: int) -> None:
    """The command runs ``n`` spawned workers and a resource tracker, all its children."""
    kids = [c for _, c in cmd.children().values()]
    assert sum("spawn_main" in c for c in kids) == n, kids
    assert sum("resource_tracker" in c for c in kids) == 1, kids


def _assert_nothing_left(cmd: Command) -> float:
    elapsed, left = _wait_gone(cmd.sid)
    assert not left, f"alive {elapsed:.1f} s after the kill: {left}"
    return elapsed


# -- SIGKILL ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_sigkilled_train_leaves_no_process_and_resumes_to_the_same_bytes(
        tmp_path, command, small_reference):
    out = tmp_path / "run" / "p.policy"
    ckpt = training.checkpoint_dir(out)
    argv = _train_argv(out, SMALL, "--workers", "2")
    cmd = command(argv, out.parent, park="step-2-first-chunk")
    cmd.wait_parked()
    _assert_workers_running(cmd, 2)
    cmd.kill_leader()
    assert cmd.proc.returncode == -signal.SIGKILL
    _assert_nothing_left(cmd)
    assert not out.exists() and not (ckpt / "step1.npz").exists()  # killed mid-run
    assert len(list(ckpt.glob("step2_chunk*.npz"))) == 1

    resumed = command([*argv, "--resume"], tmp_path / "resume")
    assert resumed.proc.wait(timeout=300) == 0, resumed.output()
    assert out.read_bytes() == small_reference
    assert not ckpt.exists()
    _assert_nothing_left(resumed)  # a run that ends normally leaves nothing either


@pytest.mark.slow
def test_sigkilled_reproduce_leaves_no_process(tmp_path, command):
    out = tmp_path / "rep"
    cmd = command(["reproduce", "--scale", "quick", "--out", str(out), "--workers", "2",
                   "--quiet"], park="step-1-first-chunk")
    ckpt = training.checkpoint_dir(out / "policies" / "one_step.policy")
    cmd.wait_parked()
    assert len(list(ckpt.glob("step1_chunk*.npz"))) == 1
    _assert_workers_running(cmd, 2)
    cmd.kill_leader()
    _assert_nothing_left(cmd)
    assert not (out / "policies" / "one_step.policy").exists()  # killed mid-run


@pytest.mark.slow
def test_sigkilled_evaluate_leaves_no_process(tmp_path, command):
    policy = tmp_path / "tiny.policy"
    training.train(load_config(None, TINY), policy, workers=1)
    cmd = command(["evaluate", str(policy), "--trials", "6000", "--json", "r.json"])
    cmd.wait_for(lambda: "N=5" in cmd.err_file.read_text(errors="replace"),
                 "progress report")
    # evaluate runs in this process, on numba threads: it starts no process at all.
    assert cmd.children() == {}
    cmd.kill_leader()
    _assert_nothing_left(cmd)
    assert not (tmp_path / "r.json").exists()  # killed mid-run


# -- Ctrl-C -------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("moment", ["chunks-running", "workers-idle"])
def test_ctrl_c_with_two_workers_is_one_line_and_resumes_to_the_same_bytes(
        tmp_path, command, small_reference, moment):
    out = tmp_path / "run" / "p.policy"
    ckpt = training.checkpoint_dir(out)
    argv = _train_argv(out, SMALL, "--workers", "2")
    n = psdp.n_chunks(load_config(None, SMALL))
    # chunks-running: the first chunk of step 2 is in, the others are running;
    # workers-idle: all of step 2 is in, its SVM is about to be fitted, the workers wait.
    cmd = command(argv, out.parent,
                  park="step-2-first-chunk" if moment == "chunks-running" else "first-fit")
    cmd.wait_parked()
    done = len(list(ckpt.glob("step2_chunk*.npz")))
    assert done == (1 if moment == "chunks-running" else n)
    _assert_workers_running(cmd, 2)
    os.killpg(cmd.sid, signal.SIGINT)  # a terminal's Ctrl-C: the command and its workers
    assert cmd.proc.wait(timeout=60) == 130
    stdout, stderr = cmd.output()
    assert "Traceback" not in stderr
    assert stderr == INTERRUPTED and stdout == ""
    _assert_nothing_left(cmd)
    assert not out.exists() and not (ckpt / "step1.npz").exists()

    resumed = command([*argv, "--resume"], tmp_path / "resume")
    assert resumed.proc.wait(timeout=300) == 0, resumed.output()
    assert out.read_bytes() == small_reference


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ctrl-c", "sigkill of the command alone"])
def test_compile_in_two_workers_ends_with_them(tmp_path, command, monkeypatch, how):
    """``slampilot compile --workers 2`` compiles in the training's worker processes: Ctrl-C
    ends it in one line and its workers with it, and workers whose command is killed end at
    once rather than compiling on for a minute. An empty cache of its own (a user's
    ``NUMBA_CACHE_DIR`` wins) keeps it compiling long enough to be stopped."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty-cache"))
    cmd = command(["compile", "--workers", "2"])
    cmd.wait_for(lambda: sum("spawn_main" in c for _, c in cmd.children().values()) == 2,
                 "two workers")
    _assert_workers_running(cmd, 2)
    if how == "ctrl-c":
        os.killpg(cmd.sid, signal.SIGINT)
        assert cmd.proc.wait(timeout=60) == 130
        stdout, stderr = cmd.output()
        assert stderr == "slampilot: interrupted\n" and stdout == "", stderr
    else:
        cmd.kill_leader()
    _assert_nothing_left(cmd)


@pytest.mark.slow
@pytest.mark.parametrize("to", ["the command", "its process group"])
def test_sigterm_ends_train_as_ctrl_c_does_and_resumes_to_the_same_bytes(
        tmp_path, command, small_reference, to):
    """SIGTERM, as ``kill`` sends it to the command or a batch scheduler to the whole job:
    the interrupted line, status 143 (128 + SIGTERM), the workers stopped (no semaphores left
    for the resource tracker to warn about), the chunks kept."""
    out = tmp_path / "run" / "p.policy"
    argv = _train_argv(out, SMALL, "--workers", "2")
    cmd = command(argv, out.parent, park="step-2-first-chunk")
    cmd.wait_parked()
    _assert_workers_running(cmd, 2)
    if to == "the command":
        os.kill(cmd.proc.pid, signal.SIGTERM)
    else:
        os.killpg(cmd.sid, signal.SIGTERM)
    assert cmd.proc.wait(timeout=60) == 128 + signal.SIGTERM
    stdout, stderr = cmd.output()
    assert stderr == INTERRUPTED and stdout == "", stderr
    _assert_nothing_left(cmd)
    assert len(list(training.checkpoint_dir(out).glob("step2_chunk*.npz"))) >= 1

    resumed = command([*argv, "--resume"], tmp_path / "resume")
    assert resumed.proc.wait(timeout=300) == 0, resumed.output()
    assert out.read_bytes() == small_reference


def _one_worker_killed(cmd: Command) -> str:
    """SIGKILL one of a parked command's two workers, let the command go on, and check that it
    ends with one line and status 1, no traceback and no process left: its line."""
    cmd.wait_parked()
    _assert_workers_running(cmd, 2)
    os.kill(next(pid for pid, (_, c) in cmd.children().items() if "spawn_main" in c),
            signal.SIGKILL)
    cmd.go_on()
    assert cmd.proc.wait(timeout=120) == 1, cmd.output()
    _, err = cmd.output()
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("slampilot: error: a worker process ended abruptly"), err
    _assert_nothing_left(cmd)
    return err


@pytest.mark.slow
def test_a_worker_killed_mid_train_is_one_line_and_resumes_to_the_same_bytes(
        tmp_path, command, small_reference):
    """A worker killed from outside (the out-of-memory killer, a user) while the run goes on:
    one line, exit status 1, the other worker stopped, no traceback; the chunks kept then
    resume to the bytes of an uninterrupted run."""
    out = tmp_path / "run" / "p.policy"
    argv = _train_argv(out, SMALL, "--workers", "2")
    cmd = command(argv, out.parent, park="step-2-first-chunk+go")
    assert "rerun with --resume" in _one_worker_killed(cmd)
    assert not out.exists()

    resumed = command([*argv, "--resume"], tmp_path / "resume")
    assert resumed.proc.wait(timeout=300) == 0, resumed.output()
    assert out.read_bytes() == small_reference


@pytest.mark.slow
def test_a_worker_killed_mid_reproduce_is_one_line_that_says_how_to_go_on(tmp_path, command):
    out = tmp_path / "rep"
    cmd = command(["reproduce", "--scale", "quick", "--out", str(out), "--workers", "2",
                   "--quiet"], park="step-1-first-chunk+go")
    assert "the same command again goes on from them" in _one_worker_killed(cmd)
    ckpt = training.checkpoint_dir(out / "policies" / "one_step.policy")
    assert len(list(ckpt.glob("step1_chunk*.npz"))) >= 1  # what it goes on from


def _killed(i: int, threads: int) -> int:
    """Runs in a worker: the second call kills its worker, as the out-of-memory killer would."""
    if i == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.5)
    return i


@pytest.mark.slow
def test_a_lost_worker_is_a_slampilot_error_and_the_next_map_has_a_fresh_pool():
    from slampilot.errors import WorkerLostError

    ex = LocalProcesses(2)
    try:
        with pytest.raises(WorkerLostError, match="worker process ended abruptly") as exc:
            list(ex.map(_killed, [(i,) for i in range(4)]))
        assert exc.value.exit_code == 1 and ex.pool is None  # the other worker stopped
        assert sorted(ex.map(_killed, [(0,), (2,)])) == [0, 2]
    finally:
        ex.close()


@pytest.mark.slow
def test_a_task_that_kills_its_dask_worker_is_a_slampilot_error():
    import dask
    from distributed import LocalCluster

    from slampilot.errors import WorkerLostError
    from slampilot.learning.executors import DaskCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), LocalCluster(
            n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        ex = DaskCluster(cluster.scheduler_address)
        try:
            with pytest.raises(WorkerLostError, match="Dask worker") as exc:
                list(ex.map(_killed, [(1,)]))
            assert exc.value.exit_code == 1
        finally:
            ex.close()


def _nap(i: int, threads) -> int:
    time.sleep(0.2 if i == 0 else 8.0)  # the cluster's close waits for these threads
    return i


@pytest.mark.slow
def test_a_dask_map_left_early_cancels_its_tasks():
    """An interrupted or failed run leaves the user's cluster idle: the chunks still queued or
    running when the map is left are cancelled, not run for nobody."""
    from distributed import LocalCluster

    from slampilot.learning.executors import DaskCluster

    with LocalCluster(n_workers=1, processes=False, threads_per_worker=3,
                      dashboard_address=None) as cluster:
        ex = DaskCluster(cluster.scheduler_address)
        try:
            results = ex.map(_nap, [(0,), (1,), (2,)])
            assert next(results) == 0
            results.close()  # as a KeyboardInterrupt in the loop over the results does
            deadline = time.monotonic() + 4.0  # before the naps end and free their tasks
            while cluster.scheduler.tasks and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not cluster.scheduler.tasks  # none left queued or running
        finally:
            ex.close()


# -- how the workers are set up -----------------------------------------------------------------

def _worker_setup(i: int, threads: int) -> dict:
    """Runs in a worker: how it was set up."""
    import ctypes

    import numba

    pdeathsig = ctypes.c_int(-1)
    ctypes.CDLL(None).prctl(2, ctypes.byref(pdeathsig), 0, 0, 0)  # PR_GET_PDEATHSIG
    time.sleep(0.3)  # keep this worker busy, so that the other one takes the other call
    return {"pid": os.getpid(), "ppid": os.getppid(), "pdeathsig": pdeathsig.value,
            "sigint": signal.getsignal(signal.SIGINT) == signal.SIG_IGN,
            "numba_threads": numba.get_num_threads(), "threads": threads,
            "watchdog": any(t.name == "slampilot-watchdog" for t in threading.enumerate())}


@pytest.mark.slow
def test_workers_die_with_their_parent_and_ignore_ctrl_c():
    # A shell's background job starts with Ctrl-C ignored, and its children inherit that: give
    # this process Python's own handler, so that the workers ignore it by their set-up alone.
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    ex = LocalProcesses(2)
    try:
        infos = list(ex.map(_worker_setup, [(i,) for i in range(2)]))
    finally:
        ex.close()
        signal.signal(signal.SIGINT, old)
    assert ex.pool is None
    for info in infos:
        assert info["ppid"] == os.getpid()
        assert info["pdeathsig"] == signal.SIGKILL and not info["watchdog"]
        assert info["sigint"] and info["numba_threads"] == 1 and info["threads"] == 1
        assert _stat(info["pid"]) is None or _stat(info["pid"])[0] in "ZXx"  # joined


@pytest.mark.slow
def test_started_workers_are_set_up_before_the_first_map():
    """``start`` spawns the workers (and has them load the kernel) ahead of the first map, which
    then runs on those same processes, set up as always."""
    ex = LocalProcesses(2)
    try:
        ex.start()
        spawned = set((ex.pool._processes or {}).keys())
        assert spawned
        infos = list(ex.map(_worker_setup, [(i,) for i in range(4)]))
        assert {info["pid"] for info in infos} <= set(ex.pool._processes.keys())
        assert spawned <= set(ex.pool._processes.keys())
    finally:
        ex.close()
    for info in infos:
        assert info["ppid"] == os.getpid() and info["sigint"] and info["numba_threads"] == 1


@pytest.mark.slow
def test_started_workers_are_stopped_by_close_before_any_map():
    """A run refused (or interrupted) after ``start`` and before its first map does not wait for
    the workers' start-up: ``close`` stops them."""
    ex = LocalProcesses(2)
    ex.start()
    procs = list((ex.pool._processes or {}).values())
    assert procs
    ex.close()
    assert ex.pool is None
    for p in procs:
        p.join(timeout=10)
        assert not p.is_alive()
        assert p.exitcode != 0  # stopped, not left to finish loading the kernel and exit


def test_a_worker_whose_parent_is_already_gone_ends_at_once():
    """The parent can die between the spawn and the arming of the death signal: the worker
    then sees another parent than the one it was given, and ends."""
    code = ("import os\n"
            "from slampilot.learning.executors import _end_with_parent\n"
            "_end_with_parent(os.getppid() + 1, death_signal=False)\n"
            "print('went on')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 1 and "went on" not in done.stdout, done.stdout + done.stderr


def _pid(i: int, threads) -> tuple[int, int]:
    return i, os.getpid()


def test_one_worker_runs_the_chunks_in_this_process():
    """--workers 1 runs here: no spawn and its start-up, and a debugger sees the chunks."""
    from slampilot.learning.executors import make_executor

    ex = make_executor(1)
    try:
        assert list(ex.map(_pid, [(0,), (1,)])) == [(0, os.getpid()), (1, os.getpid())]
    finally:
        ex.close()


WATCHDOG_SCRIPT = '''
import json, sys, threading
from slampilot.learning.executors import LocalProcesses
sys.path.insert(0, {tests!r})
from test_workers import _worker_setup

if __name__ == "__main__":
    ex = LocalProcesses(2)
    infos = []
    # From a thread other than the main one: Linux's parent-death signal follows the thread, so
    # the workers get the watchdog instead.
    t = threading.Thread(target=lambda: infos.extend(ex.map(_worker_setup, [(0,), (1,)])))
    t.start()
    t.join()
    print(json.dumps(infos), flush=True)
    threading.Event().wait()  # until killed
'''


@pytest.mark.slow
def test_watchdog_ends_the_workers_of_a_killed_parent(tmp_path):
    """The fallback where the parent-death signal is not used (other platforms, a pool started
    from another thread): a watchdog thread in each worker."""
    import json

    script = tmp_path / "pool_in_a_thread.py"
    script.write_text(textwrap.dedent(WATCHDOG_SCRIPT.format(tests=str(Path(__file__).parent))))
    log = tmp_path / "out.txt"
    with open(log, "wb") as f:
        proc = subprocess.Popen([sys.executable, str(script)], stdout=f,
                                stderr=subprocess.STDOUT, cwd=tmp_path, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not log.read_text().strip().endswith("]"):
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, "the workers did not answer"
            time.sleep(0.05)
        infos = json.loads(log.read_text().strip().splitlines()[-1])
        assert infos and all(i["watchdog"] and i["pdeathsig"] == 0 and i["sigint"]
                             for i in infos)
        workers = {i["pid"] for i in infos}
        assert workers <= set(_session(proc.pid))  # idle, alive, waiting for work
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        elapsed, left = _wait_gone(proc.pid)
        assert not left, f"alive {elapsed:.1f} s after the kill: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=60)
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

