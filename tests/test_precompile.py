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


BUILT = r"""
import json
from slampilot.precompile import package_kernels, precompile
rows = precompile()
print(json.dumps({"rows": rows, "signatures": {
    f"{k.py_func.__module__}.{k.py_func.__name__}": len(k.signatures)
    for k in package_kernels()}}))
"""


def test_the_workloads_build_every_kernel_python_calls_with_one_signature():
    """In a fresh process (this one's kernels may have been called by other tests): every
    kernel called from Python has exactly one signature afterwards, compiled or loaded."""
    r = subprocess.run([sys.executable, "-c", BUILT], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.splitlines()[-1])
    assert {n: got["signatures"][n] for n in CALLED_FROM_PYTHON} == \
        {n: 1 for n in CALLED_FROM_PYTHON}
    assert [row["name"] for row in got["rows"]] == [n for n, _ in WORKLOADS]
    compiled = [n for row in got["rows"] for n in row["compiled"]]
    assert len(compiled) == len(set(compiled))  # a kernel compiled twice would show twice
    # (none, with a warm cache) and one more: the filter class calls the prediction that the
    # kernels inline
    assert set(compiled) - (CALLED_FROM_PYTHON | CALLED_BY_KERNELS) <= \
        {"slampilot.models.ekf.ekf_predict"}


def test_compile_command_prints_each_workload_and_the_total(capsys):
    assert main(["compile", "--quiet"]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert [ln.split("  ")[0] for ln in lines[:-1]] == [n for n, _ in WORKLOADS]
    assert lines[-1].startswith("total") and "compiled" in lines[-1]
    folder = cache_folder() or "numba's own cache folder"
    assert lines[-1].endswith(f"in {folder}")
    assert err == ""
