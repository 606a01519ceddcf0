"""The SVM decision kernel of this checkout against an earlier commit's, on a policy's own steps.

    python benchmarks/svm_decisions.py --base REV --policy FILE [--states 20000] [--rounds 5]
                                       [--json OUT]

``learning/svm.py`` of ``REV`` is loaded from git as a module of its own beside this checkout's.
For every step of the policy, both kernels decide the same states (support vectors of that step
perturbed by N(0, 0.3^2) per feature, from a fixed seed): all of them in one batched call, and
500 of them one call per state (``Policy.act``'s path). Reported: whether every decision is the
same, and microseconds per decision of each, best of ``--rounds`` interleaved runs.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from slampilot.learning import svm as head
from slampilot.learning.policy import Policy

REPO = Path(__file__).resolve().parents[1]


def load_base(rev: str, tmp: Path):
    text = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:src/slampilot/learning/svm.py"],
                          check=True, capture_output=True, text=True).stdout
    path = tmp / "svm_base.py"
    path.write_text(text.replace("from ..", "from slampilot."))
    spec = importlib.util.spec_from_file_location("svm_base", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["svm_base"] = mod
    spec.loader.exec_module(mod)
    return mod


def best_of(fn, rounds: int) -> float:
    return min(fn() for _ in range(rounds))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--base", required=True)
    p.add_argument("--policy", required=True, type=Path)
    p.add_argument("--states", type=int, default=20000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--json", type=Path, default=None, metavar="OUT")
    args = p.parse_args(argv)
    if args.states < 500 or args.rounds < 1:
        p.error("--states must be >= 500 and --rounds >= 1")
    if args.json is not None and args.json.resolve() == args.policy.resolve():
        p.error("--json must not be the policy file")
    policy = Policy.load(args.policy)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = load_base(args.base, Path(tmp))
        for t, clf in enumerate(policy.steps):
            if clf.is_constant:
                continue
            rng = np.random.default_rng(t)
            sv = clf.support_vectors
            X = np.ascontiguousarray(sv[rng.integers(0, len(sv), args.states)]
                                     + 0.3 * rng.standard_normal((args.states, sv.shape[1])))
            svT, coefT, starts = head.kernel_layouts(clf.support_vectors, clf.dual_coef,
                                                     clf.n_support)
            arrays = (svT, coefT, clf.intercept, starts, clf.gamma)
            a, b, one = (np.empty(args.states, np.int64), np.empty(args.states, np.int64),
                         np.empty(1, np.int64))
            base.ovo_predict(X, *arrays, a)
            head.ovo_predict(X, *arrays, b)
            same = bool(np.array_equal(a, b))
            for m in range(500):
                head.ovo_predict(X[m:m + 1], *arrays, one)
                same &= bool(one[0] == a[m])

            def batched(mod, out):
                def run():
                    t0 = time.perf_counter()
                    mod.ovo_predict(X, *arrays, out)
                    return (time.perf_counter() - t0) / args.states
                return run

            def single(mod):
                def run():
                    t0 = time.perf_counter()
                    for m in range(500):
                        mod.ovo_predict(X[m:m + 1], *arrays, one)
                    return (time.perf_counter() - t0) / 500
                return run

            times = {"base_batched": [], "head_batched": [], "base_single": [], "head_single": []}
            for _ in range(args.rounds):  # interleaved, so a load that comes and goes hits both
                times["base_batched"].append(batched(base, a)())
                times["head_batched"].append(batched(head, b)())
                times["base_single"].append(single(base)())
                times["head_single"].append(single(head)())
            us = {k: 1e6 * min(v) for k, v in times.items()}
            row = {"step": t + 1, "classes": clf.n_classes,
                   "support_vectors": clf.n_support_vectors, "same_decisions": same, **us,
                   "batched_ratio": us["base_batched"] / us["head_batched"],
                   "single_ratio": us["base_single"] / us["head_single"]}
            rows.append(row)
            print(f"step {t + 1}: {clf.n_classes} classes, {clf.n_support_vectors} support "
                  f"vectors, same decisions: {same}; batched {us['base_batched']:.1f} -> "
                  f"{us['head_batched']:.1f} us ({row['batched_ratio']:.2f}x); one state "
                  f"{us['base_single']:.1f} -> {us['head_single']:.1f} us "
                  f"({row['single_ratio']:.2f}x)")
    if args.json is not None:
        try:
            args.json.write_text(json.dumps({"base": args.base, "states": args.states,
                                             "rounds": args.rounds, "steps": rows}, indent=1))
        except OSError as e:
            sys.exit(f"svm_decisions: cannot write {args.json}: {e.strerror}")
    return 0 if all(r["same_decisions"] for r in rows) else 1


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
