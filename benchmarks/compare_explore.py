"""Whole explorations of this checkout against those of an earlier commit, side by side.

    python benchmarks/compare_explore.py --base REV [--rounds 3] [--worlds 4] [--json OUT]
                                         [--set KEY=VALUE ...] [--controller SPEC]
                                         [--planner frontier|infogain]

The earlier commit is checked out into a temporary git worktree (removed afterwards). Then, in
alternating processes (``--rounds`` times each, the best kept, so a load that comes and goes
hits both alike), both trees explore the same ``--worlds`` seeded worlds (``--planner``,
default frontier; ``--controller``, default hand; 150 m) on two floors: ``configs/explore.toml``'s open world of eight discs,
and the office floor of ``configs/office.obstacles`` (walls: 260 discs). Reported: seconds per
exploration in each tree, the ratio, the time inside the engine and the planner, and whether
the explorations' results (every timeline entry but its decision time) are the same.
``--set`` applies to this checkout only (a key the base does not know would fail there).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from compare_engines import base_worktree  # noqa: E402 - the scripts' folder is on the path

from slampilot.errors import SlampilotError
from slampilot.fileio import atomic_write_json, check_outputs

REPO = Path(__file__).resolve().parents[1]
FLOORS = {"open": [], "office": [f"obstacles.file={REPO / 'configs' / 'office.obstacles'}"]}

CHILD = r"""
import json, sys, time
from pathlib import Path
from slampilot.config import load_config
from slampilot.controllers import from_spec
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.compare import world_seed
repo, worlds, out = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
sets, spec, planner_name = json.loads(sys.argv[4]), sys.argv[5], sys.argv[6]
cfg = load_config(repo / "configs" / "explore.toml", sets)
planner, hand = planner_from_name(planner_name, cfg), from_spec(spec, cfg)
explore(cfg, planner, hand, 20.0, world_seed(14, 0))  # compiles or loads the kernels
runs, wall = [], 0.0
for i in range(worlds):
    t0 = time.perf_counter()
    r = explore(cfg, planner, hand, 150.0, world_seed(14, i))
    wall += time.perf_counter() - t0
    s = r.summary()
    for t in s["timeline"]:
        t.pop("decision_ms")
    runs.append({k: s[k] for k in ("coverage", "map_sse", "pose_error_sq", "collisions",
                                   "path_length_m", "timeline")})
    runs[-1]["engine_s"], runs[-1]["decision_s"] = r.leg_s, r.decision_s
json.dump({"wall_s": wall, "runs": runs}, open(out, "w"))
"""


def child(tree: Path, worlds: int, sets: list, out: Path, spec: str = "hand",
          planner: str = "frontier") -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    subprocess.run([sys.executable, "-c", CHILD, str(REPO), str(worlds), str(out),
                    json.dumps(sets), spec, planner], env=env, capture_output=True, text=True,
                   check=True)
    return json.loads(out.read_text())


def same_results(a: dict, b: dict) -> bool:
    strip = lambda r: {k: v for k, v in r.items() if k not in ("engine_s", "decision_s")}
    return [strip(r) for r in a["runs"]] == [strip(r) for r in b["runs"]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the earlier commit")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--worlds", type=int, default=4)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for this checkout only")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--controller", default="hand",
                    help="the controller spec both trees explore with (default hand)")
    ap.add_argument("--planner", default="frontier", choices=("frontier", "infogain"),
                    help="the planner both trees explore with (default frontier)")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.worlds < 1:
        sys.exit("--rounds and --worlds must be >= 1")
    # Before the minutes of exploring: the figures must not land on an input.
    policy = args.controller.partition(":")[2] if args.controller.startswith("policy:") else None
    check_outputs({"json": args.json}, {"the policy": policy})
    shown = args.controller
    if policy is not None and Path(policy).resolve().is_relative_to(REPO):
        # the figures name the policy as the repository sees it, not as this machine does
        shown = "policy:" + Path(policy).resolve().relative_to(REPO).as_posix()
    out = {"base": args.base, "rounds": args.rounds, "worlds": args.worlds, "set": args.set,
           "controller": shown, "planner": args.planner, "floors": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with base_worktree(args.base, tmp / "base") as base:
            for floor, sets in FLOORS.items():
                best = {"base": None, "this": None}
                for r in range(args.rounds):
                    for name, tree, extra in (("base", base, []), ("this", REPO, args.set)):
                        res = child(tree, args.worlds, sets + extra, tmp / f"{name}.json",
                                    args.controller, args.planner)
                        if best[name] is None or res["wall_s"] < best[name]["wall_s"]:
                            best[name] = res
                b, t = best["base"], best["this"]
                n = args.worlds
                row = {"base_s_per_exploration": b["wall_s"] / n,
                       "this_s_per_exploration": t["wall_s"] / n,
                       "ratio": b["wall_s"] / t["wall_s"],
                       "base_engine_s": sum(r["engine_s"] for r in b["runs"]) / n,
                       "this_engine_s": sum(r["engine_s"] for r in t["runs"]) / n,
                       "base_decision_s": sum(r["decision_s"] for r in b["runs"]) / n,
                       "this_decision_s": sum(r["decision_s"] for r in t["runs"]) / n,
                       "same_results": same_results(b, t)}
                out["floors"][floor] = row
                print(f"{floor:7s} {row['base_s_per_exploration']:.3f} s -> "
                      f"{row['this_s_per_exploration']:.3f} s per exploration "
                      f"({row['ratio']:.2f}x); planner {row['base_decision_s']:.3f} -> "
                      f"{row['this_decision_s']:.3f} s, engine {row['base_engine_s']:.3f} -> "
                      f"{row['this_engine_s']:.3f} s; results "
                      f"{'identical' if row['same_results'] else 'DIFFER'}")
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except subprocess.CalledProcessError as e:
        sys.exit(f"compare_explore: {' '.join(map(str, e.cmd[:3]))}...: failed\n{e.stderr}")
    except OSError as e:
        sys.exit(f"compare_explore: {e.filename or ''}: {e.strerror or e}")
    except SlampilotError as e:
        sys.exit(f"compare_explore: {e}")
