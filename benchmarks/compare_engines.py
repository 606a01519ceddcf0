"""The leg engine of this checkout against the engine of an earlier commit, side by side.

    python benchmarks/compare_engines.py --base REV [--rounds 3] [--legs 2000] [--train 1,4]
                                         [--json OUT]

The earlier commit is checked out into a temporary git worktree (removed afterwards). Then, in
alternating processes (``--rounds`` times each, best kept, so a load that comes and goes hits
both alike), both trees drive the same ``--legs`` random first legs (``slampilot.bench``'s
kind: random scenario, random action, fresh filter) on **one** numba thread, for the default
filter and for the textbook EKF, and save their final states. Reported: legs/s of each, the
ratio, and whether the two engines' results are the same bit for bit (means, covariances,
true poses, steps, failures, distances, rewards).

``--train 1,4`` also runs ``slampilot train`` of the paper's protocol with horizon 1 and 4 in
both trees (all cores, the defaults otherwise; alternating, ``--rounds`` times each, the best
wall time kept), and compares the wall time and the policy
files: their bytes, and their content (every array member byte for byte, and the header with
each stored config read as the library reads it, so a config key added since the base, at its
default, does not count as a difference).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Run in a child process with one tree's sources first on the path: legs/s on one thread,
# best of a few repeats, and the final state saved for the bitwise check.
CHILD = r"""
import sys, time, numpy as np
from slampilot.config import Config
from slampilot.bench import random_legs
from slampilot.sim import BatchState, LegSimulator, Scenarios
kind, n, reps, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
cfg = Config()
if kind == "ekf":
    cfg = cfg.replace(filter={"kind": "ekf", "sense_at_start": False})
sim = LegSimulator(cfg, threads=1)
rngs, actions = random_legs(cfg, n, 0, sim.n_actions)
sc = Scenarios.from_generators(cfg, rngs, 1)
best = float("inf")
for r in range(reps + 1):  # the first run compiles or loads the kernel: not timed
    st = BatchState.fresh(cfg, sc)
    t0 = time.perf_counter()
    res = sim.run(st, sc, 0, actions)
    if r:
        best = min(best, time.perf_counter() - t0)
np.savez(out, mu=st.mu, P=st.P, true_pose=st.true_pose, steps=res.steps, failed=res.failed,
         distance=res.distance, reward=res.reward)
print(n / best)
"""


def child(tree: Path, kind: str, legs: int, reps: int, out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), NUMBA_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", CHILD, kind, str(legs), str(reps), str(out)],
                       env=env, capture_output=True, text=True, check=True)
    return float(r.stdout.strip().splitlines()[-1])


def same_bits(a: Path, b: Path) -> dict:
    import numpy as np

    x, y = np.load(a), np.load(b)
    return {k: bool(np.array_equal(x[k], y[k], equal_nan=True)) for k in x.files}


def same_policy_content(a: Path, b: Path) -> bool:
    """Whether two policy files hold the same policy: every member but the header byte for
    byte, and the headers equal once each stored config is loaded (defaults filled in)."""
    import json
    import zipfile

    from slampilot.config import config_from_dict, migrate_renamed

    with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
        names = sorted(za.namelist())
        if names != sorted(zb.namelist()):
            return False
        heads = []
        for z in (za, zb):
            head = json.loads(z.read("policy.json"))
            head["config"] = config_from_dict(migrate_renamed(head["config"])).to_dict()
            heads.append(head)
        return heads[0] == heads[1] and all(za.read(n) == zb.read(n) for n in names
                                            if n != "policy.json")


def train(tree: Path, horizon: int, out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "slampilot", "train", "--set",
                    f"psdp.horizon={horizon}", "--out", str(out), "--quiet"],
                   env=env, check=True, capture_output=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--base", required=True, help="the earlier commit (any git revision)")
    p.add_argument("--rounds", type=int, default=3, help="alternating runs of each (default 3)")
    p.add_argument("--legs", type=int, default=2000, help="legs per run (default 2000)")
    p.add_argument("--reps", type=int, default=3, help="timed repeats within a run (default 3)")
    p.add_argument("--train", default="", help="also time `slampilot train` at these horizons")
    p.add_argument("--json", default=None, metavar="OUT")
    args = p.parse_args(argv)
    if min(args.rounds, args.legs, args.reps) < 1:
        p.error("--rounds, --legs and --reps must be >= 1")
    try:
        horizons = [int(h) for h in args.train.split(",") if h]
    except ValueError:
        p.error(f"--train: expected comma-separated horizons, got {args.train!r}")
    if any(h < 1 for h in horizons):
        p.error("--train: horizons must be >= 1")
    try:
        return run(args, horizons)
    except subprocess.CalledProcessError as e:
        detail = (e.stderr or "").strip().splitlines()
        sys.exit(f"compare_engines: {' '.join(map(str, e.cmd[:3]))} failed: "
                 f"{detail[-1] if detail else 'exit status ' + str(e.returncode)}")
    except OSError as e:
        sys.exit(f"compare_engines: {e.filename or ''}: {e.strerror or e}")


@contextlib.contextmanager
def base_worktree(rev: str, where: Path):
    """``rev`` checked out into a detached git worktree at ``where`` (removed afterwards)."""
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(where), rev],
                   check=True, capture_output=True, text=True)
    try:
        yield where
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(where)],
                       capture_output=True)


def run(args, horizons) -> int:
    """The comparison itself (see the module's text)."""
    result = {"base": args.base, "head": subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
        text=True).stdout.strip(), "legs": args.legs, "rounds": args.rounds,
        "load_before": os.getloadavg()[0], "engine": {}, "train": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with base_worktree(args.base, tmp / "base") as base:
            trees = {"base": base, "head": REPO}
            for kind in ("inekf", "ekf"):
                best = {"base": 0.0, "head": 0.0}
                for _ in range(args.rounds):
                    for name, tree in trees.items():
                        rate = child(tree, kind, args.legs, args.reps, tmp / f"{name}_{kind}.npz")
                        best[name] = max(best[name], rate)
                bits = same_bits(tmp / f"base_{kind}.npz", tmp / f"head_{kind}.npz")
                result["engine"][kind] = {
                    "base_legs_per_second": best["base"], "head_legs_per_second": best["head"],
                    "ratio": best["head"] / best["base"], "identical": bits,
                    "all_identical": all(bits.values())}
                print(f"{kind:>5}: base {best['base']:8.0f} legs/s, head {best['head']:8.0f} "
                      f"legs/s on one thread: {best['head'] / best['base']:.2f}x; results "
                      + ("identical bit for bit" if all(bits.values())
                         else f"DIFFER: {bits}"))
            for h in horizons:
                secs, files = {"base": float("inf"), "head": float("inf")}, {}
                for _ in range(args.rounds):  # alternating, best kept
                    for name, tree in trees.items():
                        files[name] = tmp / f"{name}_T{h}.policy"
                        secs[name] = min(secs[name], train(tree, h, files[name]))
                same = files["base"].read_bytes() == files["head"].read_bytes()
                content = same_policy_content(files["base"], files["head"])
                result["train"][str(h)] = {"base_s": secs["base"], "head_s": secs["head"],
                                           "ratio": secs["base"] / secs["head"],
                                           "same_policy_bytes": same,
                                           "same_policy_content": content}
                print(f"train T={h}: base {secs['base']:.1f} s, head {secs['head']:.1f} s wall "
                      f"({secs['base'] / secs['head']:.2f}x); policy bytes "
                      f"{'the same' if same else 'differ'}, policy "
                      f"{'the same' if content else 'DIFFERS'}")
    return finish(result, args.json)


def finish(result: dict, out: str | None) -> int:
    """Add the load average after the run to ``result``, print it beside the one before (its
    ``load_before``), and write ``result`` to ``out`` when given; 0."""
    result["load_after"] = os.getloadavg()[0]
    print(f"load average {result['load_before']:.2f} -> {result['load_after']:.2f} on "
          f"{os.cpu_count()} CPUs")
    if out:
        from slampilot.fileio import atomic_write_json

        atomic_write_json(out, result)
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
