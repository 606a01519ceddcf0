"""``slampilot compile`` (:mod:`slampilot.precompile`): every kernel that Python calls is built
by its workloads, once each."""

from __future__ import annotations

import json
import subprocess
import sys

from slampilot.cli import main
from slampilot.precompile import LEFT_OUT, WORKLOADS, cache_folder, package_kernels

#: The kernels called from Python: each must be built by a workload.
CALLED_FROM_PYTHON = {
    "slampilot.exploration.grid._sight_nb",
    "slampilot.learning.svm.ovo_predict",
    "slampilot.models.ekf.ekf_observe",
    "slampilot.models.features.features_into",
    "slampilot.models.obstacles._inside_any_points_nb",
    "slampilot.models.obstacles._polylines_clearance_nb",
    "slampilot.models.obstacles._segments_blocked_nb",
    "slampilot.models.splines.coefficients_into",
    "slampilot.realdata.replay.replay_loop",
    "slampilot.sim.counter_noise._fill_tables",
    "slampilot.sim.counter_noise._fill_worlds",
    "slampilot.sim.counter_noise._trial_keys",
    "slampilot.sim.kernel.run_legs_kernel",
}
#: The kernels called only by other kernels: their code is built into their callers' (a cache
#: that is loaded does not load them on their own).
CALLED_BY_KERNELS = {
    "slampilot.models.follower.closest_index",
    "slampilot.models.follower.cumulative_length",
    "slampilot.models.follower.heading_error",
    "slampilot.models.follower.pd_turn",
    "slampilot.models.follower.point_at_length",
    "slampilot.models.follower.step_cap",
    "slampilot.models.splines.spline_polyline",
    "slampilot.realdata.replay.innovation_logdet",
    "slampilot.sim.kernel.run_one_leg",
}


def name(kernel) -> str:
    return f"{kernel.py_func.__module__}.{kernel.py_func.__name__}"


def test_every_kernel_of_the_package_is_accounted_for():
    """A new kernel is either called from Python (add a workload that calls it, then its name
    here) or compiled into another kernel."""
    names = [name(k) for k in package_kernels()]
    assert len(names) == len(set(names))
    assert set(names) == CALLED_FROM_PYTHON | CALLED_BY_KERNELS
    assert not any(n.startswith(LEFT_OUT) for n in names)


GROUP = r"""
import json, sys
from slampilot.precompile import package_kernels, run_workloads
rows = run_workloads(json.loads(sys.argv[1]))
print(json.dumps({"rows": rows, "signatures": {
    f"{k.py_func.__module__}.{k.py_func.__name__}": len(k.signatures)
    for k in package_kernels() if k.signatures}}))
"""


def test_each_group_builds_its_own_kernels_with_one_signature():
    """Each group of workloads in a fresh process (this one's kernels may have been called by
    other tests), as ``compile --workers 2`` runs them: every kernel called from Python is built
    by exactly one group, with exactly one signature there, compiled or loaded (and every
    kernel called by kernels, where a cold cache compiles it), so that groups running at once
    never compile a kernel twice."""
    from slampilot.precompile import GROUPS

    assert sorted(n for g in GROUPS for n in g) == sorted(n for n, _ in WORKLOADS)
    owner = {}
    for group in GROUPS:
        r = subprocess.run([sys.executable, "-c", GROUP, json.dumps(list(group))],
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr
        got = json.loads(r.stdout.splitlines()[-1])
        assert [row["name"] for row in got["rows"]] == list(group)
        assert set(got["signatures"].values()) == {1}, got["signatures"]
        for kernel in got["signatures"]:
            assert kernel not in owner, f"{kernel}: built by {owner.get(kernel)} and {group}"
            owner[kernel] = group
        compiled = [n for row in got["rows"] for n in row["compiled"]]
        assert len(compiled) == len(set(compiled))  # a kernel compiled twice shows twice
        # (none, with a warm cache) and one more: the filter class calls the prediction that
        # the kernels inline
        assert set(compiled) - (CALLED_FROM_PYTHON | CALLED_BY_KERNELS) <= \
            {"slampilot.models.ekf.ekf_predict"}
    # The kernels that others call have signatures of their own only where they were compiled
    # (a cold cache) rather than loaded with their callers; in either case in one group only.
    assert CALLED_FROM_PYTHON <= set(owner) <= CALLED_FROM_PYTHON | CALLED_BY_KERNELS


def _printed(out: str) -> list[str]:
    lines = out.splitlines()
    assert [ln.split("  ")[0] for ln in lines[:-2]] == [n for n, _ in WORKLOADS]
    assert lines[-2].startswith("total") and "compiled" in lines[-2]
    folder = cache_folder() or "numba's own cache folder"
    assert lines[-2].endswith(f"in {folder}")
    return lines


def test_compile_command_prints_each_workload_and_the_total(capsys):
    assert main(["compile", "--quiet", "--workers", "1"]) == 0
    out, err = capsys.readouterr()
    wall = _printed(out)[-1]
    assert wall.startswith("wall") and wall.endswith("in 1 process")
    assert err == ""


def test_compile_in_two_processes_reports_every_workload_in_order(capsys):
    assert main(["compile", "--workers", "2"]) == 0
    out, err = capsys.readouterr()
    wall = _printed(out)[-1]
    assert wall.startswith("wall") and wall.endswith("in 2 processes")
    # One progress line per workload, each group's as it ends, in its own order.
    done = [ln.split(": ", 1)[1].rsplit(" done", 1)[0] for ln in err.splitlines()]
    assert sorted(done) == sorted(n for n, _ in WORKLOADS)
    from slampilot.precompile import GROUPS
    for group in GROUPS:
        assert [n for n in done if n in group] == list(group)
    assert [ln.rsplit("(", 1)[1] for ln in err.splitlines()] == \
        [f"{k}/{len(WORKLOADS)})" for k in range(1, len(WORKLOADS) + 1)]


def test_compile_refuses_a_bad_worker_count(capsys):
    assert main(["compile", "--workers", "0"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "--workers" in err
