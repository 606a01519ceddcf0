"""The benchmark scripts end on an OS error or a refused value with one line and status 1, not a
traceback: each runs its ``main`` through ``benchmarks/_script.py``'s ``run_script``."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
#: Scripts with their own handler around main.
OWN_HANDLER = {"compare_explore.py", "fig3b_knowledge_ceiling.py"}


@pytest.fixture(scope="module")
def script_module():
    path = BENCH / "_script.py"
    if not path.is_file():
        pytest.skip("benchmarks/ is not beside the tests (not a repository checkout)")
    spec = importlib.util.spec_from_file_location("slampilot_bench_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_script_with_a_main_runs_it_through_the_handler(script_module):
    scripts = [p for p in sorted(BENCH.glob("*.py")) if not p.name.startswith("_")]
    assert len(scripts) >= 25
    for p in scripts:
        text = p.read_text()
        tail = text[text.index('if __name__ == "__main__":'):]
        if p.name in OWN_HANDLER:
            assert re.search(r"except (OSError|SlampilotError)", tail), p.name
        else:
            assert "run_script(main)" in tail, p.name


def test_every_script_parses_its_arguments_so_help_runs_nothing():
    # a script without a parser ran its whole work for `--help` (or read it as a file name)
    tools = BENCH.parent / "tools"
    scripts = [p for d in (BENCH, tools) for p in sorted(d.glob("*.py"))
               if not p.name.startswith("_")]
    assert len(scripts) >= 25
    assert [p.name for p in scripts if "ArgumentParser(" not in p.read_text()] == []


def test_run_script_turns_errors_into_one_line(script_module, tmp_path, capsys):
    from slampilot.errors import SlampilotError

    def missing():
        open(tmp_path / "no" / "such.json")

    def refused():
        raise SlampilotError("config: world.size must be > 0")

    for main, text in ((missing, "such.json: No such file or directory"),
                       (refused, "world.size must be > 0")):
        with pytest.raises(SystemExit) as e:
            script_module.run_script(main)
        assert isinstance(e.value.code, str) and text in e.value.code
        assert "\n" not in e.value.code
    for ret, code in ((None, 0), (3, 3), ({"results": 1}, 0)):
        with pytest.raises(SystemExit) as e:
            script_module.run_script(lambda: ret)
        assert e.value.code == code


def test_a_script_that_cannot_write_its_results_exits_with_one_line(tmp_path):
    if not (BENCH / "compare_engines.py").is_file():
        pytest.skip("benchmarks/ is not beside the tests")
    out = tmp_path / "missing-folder" / "x.json"
    # micro_ops.py times a few compiled operations (seconds), then writes its --json.
    res = subprocess.run([sys.executable, str(BENCH / "micro_ops.py"), "--json", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        f"micro_ops.py: {out}: No such file or directory"], res.stderr


@pytest.mark.slow
def test_the_training_profile_finds_every_group_it_names(tmp_path):
    """Its groups name functions by file and name; after the restructure they named modules
    that no longer existed, and every second went to "other" without a word."""
    import json

    if not (BENCH / "profile_training.py").is_file():
        pytest.skip("benchmarks/ is not beside the tests (not a repository checkout)")
    out = tmp_path / "p.json"
    proc = subprocess.run([sys.executable, str(BENCH / "profile_training.py"), "--set",
                           "psdp.m1=4", "--set", "psdp.chunk=2", "--top", "0", "--json",
                           str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    groups = json.loads(out.read_text())["groups"]
    assert all(v["calls"] > 0 for k, v in groups.items() if k != "other"), groups
    assert groups["leg kernel"]["fraction"] > 0.5
    assert 0.0 <= groups["other"]["fraction"] < 0.5
