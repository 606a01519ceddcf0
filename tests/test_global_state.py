"""What the library leaves alone in the caller's process: torch's thread count (numba's thread
pool shares its OpenMP runtime), numba's cache folder for the caller's own kernels, matplotlib's
backend and pyplot's open figures, the umask, the random states a deep-RL training reseeds, the
SIGTERM handler.

Most checks run in a fresh interpreter: a thread pool starts once per process, and a backend
or a cache folder is chosen at first use.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest


def _python(code: str, tmp_path, **env) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=600,
                         env={**os.environ, **env})
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def _with_torch_on_one_thread(code: str, tmp_path) -> str:
    """Run ``code`` after a caller's ``torch.set_num_threads(1)`` and a parallel torch op, with
    numba on two threads; returns what it prints."""
    pytest.importorskip("torch")
    if os.cpu_count() < 2:
        pytest.skip("one core: numba's pool and torch both run one thread")
    setup = textwrap.dedent("""
        import torch
        torch.set_num_threads(1)
        (torch.ones(256, 256) @ torch.ones(256, 256)).sum()  # torch has run in parallel
    """)
    return _python(setup + textwrap.dedent(code), tmp_path, NUMBA_NUM_THREADS="2")


def test_driving_legs_leaves_torchs_thread_count(tmp_path):
    # Starting numba's pool (the first leg) set torch's count to numba's (2 on two cores).
    got = _with_torch_on_one_thread("""
        from slampilot import Config, HandController, LegSimulator, Scenarios, drive
        cfg = Config()
        drive(LegSimulator(cfg), HandController(), Scenarios.sample(cfg, 0, 2, 1))
        print(torch.get_num_threads())
    """, tmp_path)
    assert got == "1"


def test_a_deep_rl_training_gives_torchs_thread_count_back(tmp_path):
    pytest.importorskip("stable_baselines3")
    got = _with_torch_on_one_thread("""
        from slampilot import Config
        from slampilot.learning.deep_rl import DeepRLSettings, train_network
        during = []
        s = DeepRLSettings(envs=16, net=(8,), ppo_steps=8, ppo_batch=64, ppo_epochs=1,
                           torch_threads=2)
        train_network(Config(), "ppo", legs=256, settings=s,
                      callback=lambda p: during.append(torch.get_num_threads()))
        print(sorted(set(during)), torch.get_num_threads())
    """, tmp_path)
    assert got == "[2] 1"


def test_the_cuda_random_states_come_back_where_cuda_runs(monkeypatch):
    torch = pytest.importorskip("torch")
    from slampilot.learning.deep_rl import kept_global_state

    put = []
    monkeypatch.setattr(torch.cuda, "is_initialized", lambda: True)
    monkeypatch.setattr(torch.cuda, "get_rng_state_all", lambda: ["before"])
    monkeypatch.setattr(torch.cuda, "set_rng_state_all", put.append)
    with kept_global_state(1):
        assert put == []
    assert put == [["before"]]


def test_the_callers_own_kernels_keep_their_cache_folder(tmp_path):
    (tmp_path / "userk.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def f(x):
            return x + 1
    """))
    got = _python(f"""
        import numba
        numba.config.CACHE_DIR = {str(tmp_path / "mine")!r}
        import slampilot
        from slampilot import _jitcache
        from slampilot.models import geometry
        from slampilot.sim import kernel
        import userk
        userk.f(1)
        print(numba.config.CACHE_DIR)
        print(userk.f._cache._cache_path.startswith({str(tmp_path / "mine")!r}))
        print(_jitcache.FOLDER is not None and all(
            k._cache._cache_path.startswith(_jitcache.FOLDER)
            for k in (geometry.wrap, kernel.run_legs_kernel)))
    """, tmp_path, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
                  XDG_CACHE_HOME=str(tmp_path / "xdg"))
    assert got.splitlines() == [str(tmp_path / "mine"), "True", "True"]
    assert any((tmp_path / "mine").rglob("*.nbi"))  # the user's kernel cached where they said


def test_plotting_leaves_the_backend_and_pyplots_figures(tmp_path):
    got = _python(f"""
        import matplotlib
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        from slampilot.errors import SlampilotError
        from slampilot.drawing import new_figure, save_figure
        import slampilot.exploration.figures
        fig, ax = new_figure()
        ax.plot([0, 1], [0, 1])
        save_figure(fig, {str(tmp_path / "a.png")!r})
        for _ in range(3):
            fig, ax = new_figure()
            try:
                save_figure(fig, {str(tmp_path / "a.xyz")!r})
            except SlampilotError:
                pass
        print(matplotlib.get_backend(), plt.get_fignums())
    """, tmp_path)
    assert got == "svg []"
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_umask_is_read_without_being_set(monkeypatch):
    if not os.path.exists("/proc/self/status"):
        pytest.skip("no /proc: os.umask is the only reader")
    from slampilot import fileio

    before = os.umask(0o027)
    try:
        def refuse(mask):
            raise AssertionError("os.umask called")
        monkeypatch.setattr(fileio.os, "umask", refuse)
        assert fileio._umask() == 0o027
    finally:
        monkeypatch.undo()
        os.umask(before)


def test_the_command_line_gives_the_callers_sigterm_handler_back(capsys):
    """``main`` turns SIGTERM into an interrupt only while its command runs: a caller's own
    handler is back after it, whether the command succeeded or failed."""
    import signal

    from slampilot.cli import main

    def mine(signum, frame):
        pass

    previous = signal.signal(signal.SIGTERM, mine)
    try:
        assert main(["config", "show"]) == 0
        assert signal.getsignal(signal.SIGTERM) is mine
        assert main(["drive", "--set", "world.size=-1"]) != 0
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, previous)
    capsys.readouterr()
