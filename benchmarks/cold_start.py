"""What numba's first compile costs: the leg kernel from an empty cache, function by function.

    python benchmarks/cold_start.py [--base REV] [--rounds 1] [--workload leg|reproduce]
                                    [--json OUT]

A fresh install has no compiled kernels: its first command compiles them into numba's cache
(later commands load them). A child process with an empty ``NUMBA_CACHE_DIR`` (a temporary
folder) runs the workload and records numba's compile events (``numba.core.event``): for each
compiled function, how many specialisations were compiled and the seconds each took (a
function compiled inside another's compile, as the kernel's ``run_one_leg`` is, counts in both).
``--workload leg`` (default) drives four first legs of the default config, which compiles the
leg kernel as ``train`` and ``evaluate`` use it; ``--workload reproduce`` runs ``slampilot
reproduce`` at the quick scale in one process (``--workers 1``), the README's first command.

``--base REV`` does the same for an earlier commit, checked out into a temporary git worktree,
alternating the two trees ``--rounds`` times (best wall time kept), and says whether the legs'
results are the same bit for bit (``--workload leg``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from numba.core import event

t0 = time.perf_counter()
starts, compiles = [], []


class Compiles(event.Listener):
    def on_start(self, ev):
        starts.append(time.perf_counter())

    def on_end(self, ev):
        f = getattr(ev.data.get("dispatcher"), "py_func", None)
        name = f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', '?')}"
        compiles.append([name, str(ev.data.get("args")), time.perf_counter() - starts.pop()])


event.register("numba:compile", Compiles())
workload, out = sys.argv[1], sys.argv[2]
result = {}
if workload == "leg":
    import numpy as np
    from slampilot.config import Config
    from slampilot.sim import BatchState, LegSimulator, Scenarios

    cfg = Config()
    sc = Scenarios.sample(cfg, 0, 4, 1)
    st = BatchState.fresh(cfg, sc)
    res = LegSimulator(cfg).run(st, sc, 0, np.arange(4))
    result["legs"] = {"mu": st.mu.tolist(), "P": st.P.tolist(), "reward": res.reward.tolist(),
                      "steps": res.steps.tolist()}
else:
    import tempfile
    from slampilot.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        code = main(["reproduce", "--out", tmp + "/rep", "--workers", "1", "--quiet"])
    if code:
        sys.exit(f"reproduce ended with status {code}")
result["wall_s"] = time.perf_counter() - t0
result["compiles"] = compiles
with open(out, "w") as f:
    json.dump(result, f)
"""


#: Seconds a child may take (the quick reproduction compiling from an empty cache: about 4 min).
CHILD_TIMEOUT_S = 3600


def child(tree: Path, workload: str, out: Path) -> dict:
    """Run the workload on ``tree``'s sources with an empty numba cache; its record."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_CACHE_DIR=cache)
        subprocess.run([sys.executable, "-c", CHILD, workload, str(out)], env=env, check=True,
                       capture_output=True, text=True, timeout=CHILD_TIMEOUT_S)
    return json.loads(out.read_text())


def by_function(compiles: list) -> dict:
    """``{function: [seconds of each specialisation compiled]}``, the slowest first."""
    funcs: dict[str, list[float]] = {}
    for name, _sig, secs in compiles:
        funcs.setdefault(name, []).append(secs)
    return dict(sorted(funcs.items(), key=lambda kv: -max(kv[1])))


def report(name: str, rec: dict, top: int = 6) -> None:
    print(f"{name}: {rec['wall_s']:.1f} s wall, {len(rec['compiles'])} compiles")
    for func, secs in list(by_function(rec["compiles"]).items())[:top]:
        each = ", ".join(f"{s:.1f}" for s in secs)
        print(f"    {func}: {len(secs)} specialisation{'s' if len(secs) > 1 else ''} "
              f"({each} s)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--base", default=None, help="also an earlier commit (any git revision)")
    p.add_argument("--rounds", type=int, default=1, help="alternating runs of each (default 1)")
    p.add_argument("--workload", choices=("leg", "reproduce"), default="leg")
    p.add_argument("--json", default=None, metavar="OUT")
    args = p.parse_args(argv)
    if args.rounds < 1:
        p.error("--rounds must be >= 1")
    from slampilot.fileio import check_outputs

    check_outputs({"json": args.json})  # before minutes of compiling, not after
    try:
        return run(args)
    except (subprocess.TimeoutExpired, subprocess.CalledProcessError) as e:
        from _script import child_failed

        child_failed("cold_start", e, "the workload" if isinstance(e, subprocess.TimeoutExpired)
                     else " ".join(map(str, e.cmd[:3])))


def run(args) -> int:
    """The measurement itself (see the module's text)."""
    from compare_engines import base_worktree, finish

    result = {"workload": args.workload, "base": args.base, "load_before": os.getloadavg()[0],
              "trees": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with (base_worktree(args.base, tmp / "base") if args.base
              else contextlib.nullcontext(None)) as base:
            trees = {"head": REPO} if base is None else {"base": base, "head": REPO}
            for _ in range(args.rounds):
                for name, tree in trees.items():
                    rec = child(tree, args.workload, tmp / f"{name}.json")
                    best = result["trees"].get(name)
                    if best is None or rec["wall_s"] < best["wall_s"]:
                        result["trees"][name] = rec
    for name, rec in result["trees"].items():
        report(name, rec)
    if args.base and args.workload == "leg":
        import numpy as np

        a, b = (result["trees"][n]["legs"] for n in ("base", "head"))
        result["legs_identical"] = all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
        print("the legs' results: " + ("identical bit for bit" if result["legs_identical"]
                                       else "DIFFER"))
    for rec in result["trees"].values():
        rec.pop("legs", None)  # compared above; the JSON keeps the compile record
    return finish(result, args.json)


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
