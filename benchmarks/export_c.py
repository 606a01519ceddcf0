"""A policy's C header against Policy.act: the same decisions, and what one costs in each.

``python benchmarks/export_c.py POLICY [--states N] [--json OUT]``

Writes the header of ``slampilot policy export``, compiles a harness with the machine's C
compiler (``-O3 -ffp-contract=off``), and on N random states (poses and waypoints uniform in
the world, legs remaining from 1 to the horizon + 1) checks that the C code chooses the same
action as ``Policy.act`` and builds the same spline coefficients, bit for bit; then times one
decision (features, vote, spline) in C, as the median over the states of each state decided
alone, beside ``Policy.act``'s median on the same states.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from slampilot.errors import SlampilotError
from slampilot.fileio import atomic_write_json
from slampilot.learning import load_policy
from slampilot.learning.export_c import policy_header

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "policy.h"
static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}
int main(void)
{
    static double work[SP_WORK];
    double pose[3], wps[2 * SP_LOOKAHEAD], x[SP_FEATURES], coef[2][4];
    int remaining;
    while (scanf("%d %lf %lf %lf", &remaining, &pose[0], &pose[1], &pose[2]) == 4) {
        for (int i = 0; i < 2 * SP_LOOKAHEAD; i++)
            if (scanf("%lf", &wps[i]) != 1) return 2;
        int a = 0, reps = 20;
        double t0 = now();
        for (int r = 0; r < reps; r++) {
            sp_features(pose, wps, x);
            a = sp_decide(sp_step_for_remaining(remaining), x, work);
            sp_spline(pose, wps, a, coef);
        }
        double dt = (now() - t0) / reps;
        printf("%d %a", a, dt);
        for (int r = 0; r < 2; r++)
            for (int c = 0; c < 4; c++) printf(" %a", coef[r][c]);
        printf("\n");
    }
    return 0;
}
"""


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--states", type=int, default=2000)
    ap.add_argument("--json", default=None, metavar="OUT")
    args = ap.parse_args(argv)
    if args.states < 1:
        ap.error(f"--states must be >= 1, got {args.states}")
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise SlampilotError("no C compiler (cc, gcc or clang) on this machine")
    policy = load_policy(args.policy)
    text = policy_header(policy, Path(args.policy).name)
    rng = np.random.default_rng(0)
    n, k, T = args.states, policy.lookahead, policy.horizon
    size = policy.config.world.size
    poses = np.c_[rng.uniform(0, size, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    wps = rng.uniform(0, size, (n, k, 2))
    remaining = rng.integers(1, T + 2, n)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "policy.h").write_text(text)
        (tmp / "main.c").write_text(HARNESS)
        t0 = time.perf_counter()
        built = subprocess.run([cc, "-std=c99", "-O3", "-ffp-contract=off", "-o",
                                str(tmp / "run"), str(tmp / "main.c"), "-lm"],
                               capture_output=True, text=True)
        if built.returncode != 0:
            first = (built.stderr.strip().splitlines() or ["no message"])[0]
            raise SlampilotError(f"{Path(cc).name} failed on the header: {first}")
        compile_s = time.perf_counter() - t0
        lines = [" ".join([str(int(r))] + [float(v).hex() for v in np.r_[p, w.ravel()]])
                 for r, p, w in zip(remaining, poses, wps)]
        out = subprocess.run([str(tmp / "run")], input="\n".join(lines) + "\n",
                             capture_output=True, text=True, check=True).stdout.split("\n")
    c_times, py_times, same_action, same_coef = [], [], 0, 0
    for r, p, w, line in zip(remaining, poses, wps, out):
        f = line.split()
        step = policy.step_for_remaining(int(r))
        t0 = time.perf_counter()
        a, coef = policy.act(p, w, step=step)
        py_times.append(time.perf_counter() - t0)
        c_times.append(float.fromhex(f[1]))
        same_action += int(f[0]) == a
        same_coef += np.array_equal(np.array([float.fromhex(v) for v in f[2:]]).reshape(2, 4),
                                    coef)
    res = {"policy": Path(args.policy).name, "horizon": T, "actions": policy.n_actions,
           "support_vectors": [s.n_support_vectors for s in policy.steps],
           "classes": [s.n_classes for s in policy.steps], "header_bytes": len(text),
           "compile_s": compile_s, "compiler": Path(cc).name, "states": n,
           "same_action": same_action, "same_coefficients": same_coef,
           "c_decision_us": 1e6 * float(np.median(c_times)),
           "python_act_us": 1e6 * float(np.median(py_times))}
    print(f"{args.policy}: {T} step(s), {res['support_vectors']} support vectors, "
          f"{res['classes']} classes; header {len(text) / 1e6:.1f} MB, compiled in "
          f"{compile_s:.1f} s ({res['compiler']} -O3 -ffp-contract=off)")
    print(f"  same action on {same_action} of {n} states, same spline coefficients on "
          f"{same_coef} (bit for bit)")
    print(f"  one decision (features, vote, spline): C {res['c_decision_us']:.1f} us, "
          f"Policy.act {res['python_act_us']:.1f} us (medians)")
    if args.json:
        atomic_write_json(args.json, res)
    return res


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
