"""The C header of a policy decides and builds splines exactly as Policy.act does."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import Config
from slampilot.errors import SlampilotError
from slampilot.learning import Policy, load_policy
from slampilot.learning.export_c import policy_header
from slampilot.learning.psdp import train_in_process
from slampilot.learning.svm import OneStepClassifier
from slampilot.models.features import features

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler on this machine")

HARNESS = r"""
#include <stdio.h>
#include "policy.h"
/* stdin: lines "legs_remaining x y theta wx1 wy1 ... wxk wyk"; stdout: step, features, action
 * and the spline's coefficients, every double as a hex float. */
int main(void)
{
    static double work[SP_WORK];
    double pose[3], wps[2 * SP_LOOKAHEAD], x[SP_FEATURES], coef[2][4];
    int remaining;
    while (scanf("%d %lf %lf %lf", &remaining, &pose[0], &pose[1], &pose[2]) == 4) {
        for (int i = 0; i < 2 * SP_LOOKAHEAD; i++)
            if (scanf("%lf", &wps[i]) != 1) return 2;
        int step = sp_step_for_remaining(remaining);
        sp_features(pose, wps, x);
        int a = sp_decide(step, x, work);
        int ok = sp_spline(pose, wps, a, coef);
        printf("%d %d %d", step, a, ok);
        for (int f = 0; f < SP_FEATURES; f++) printf(" %a", x[f]);
        for (int r = 0; r < 2; r++)
            for (int c = 0; c < 4; c++) printf(" %a", coef[r][c]);
        printf("\n");
    }
    return 0;
}
"""


def _build(tmp_path, policy):
    (tmp_path / "policy.h").write_text(policy_header(policy, "test.policy"))
    (tmp_path / "main.c").write_text(HARNESS)
    exe = tmp_path / "decide"
    subprocess.run([CC, "-std=c99", "-O3", "-ffp-contract=off", "-o", str(exe),
                    str(tmp_path / "main.c"), "-lm"], check=True, cwd=tmp_path,
                   capture_output=True)
    return exe


def _states(policy, n, seed):
    rng = np.random.default_rng(seed)
    k = policy.lookahead
    poses = np.c_[rng.uniform(0, 35, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    wps = rng.uniform(0, 35, (n, k, 2))
    remaining = rng.integers(1, policy.horizon + 2, n)
    return remaining, poses, wps


def _compare(exe, policy, n=400, seed=0):
    remaining, poses, wps = _states(policy, n, seed)
    lines = [" ".join([str(int(r))] + [float(v).hex() for v in np.r_[p, w.ravel()]])
             for r, p, w in zip(remaining, poses, wps)]
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True).stdout.split("\n")
    actions = set()
    for r, p, w, line in zip(remaining, poses, wps, out):
        f = line.split()
        step = policy.step_for_remaining(int(r))
        a, coef = policy.act(p, w, step=step)
        assert (int(f[0]), int(f[1]), int(f[2])) == (step, a, 0)
        F = 3 * policy.lookahead
        got_x = np.array([float.fromhex(v) for v in f[3:3 + F]])
        got_coef = np.array([float.fromhex(v) for v in f[3 + F:]]).reshape(2, 4)
        np.testing.assert_array_equal(got_x, features(p, w))  # bit for bit
        np.testing.assert_array_equal(got_coef, coef)
        actions.add(a)
    return actions


@needs_cc
def test_a_trained_one_step_policy_in_c(tmp_path):
    policy = train_in_process(Config().replace(psdp={"m1": 60, "chunk": 30}))
    actions = _compare(_build(tmp_path, policy), policy)
    assert len(actions) > 1  # a real vote, not a constant


@needs_cc
def test_a_multi_step_policy_with_lookahead_in_c(tmp_path):
    cfg = Config().replace(psdp={"m1": 24, "chunk": 12, "horizon": 2}, mdp={"lookahead": 2})
    policy = train_in_process(cfg)
    assert policy.horizon == 2 and policy.lookahead == 2
    _compare(_build(tmp_path, policy), policy, n=300, seed=1)


@needs_cc
def test_constant_steps_and_bad_arguments_in_c(tmp_path):
    cfg = Config()
    policy = Policy(cfg, [OneStepClassifier.constant(17, n_features=3)])
    exe = _build(tmp_path, policy)
    assert _compare(exe, policy, n=20) == {17}
    (tmp_path / "bad.c").write_text(r"""
#include <stdio.h>
#include "policy.h"
int main(void)
{
    static double work[SP_WORK];
    double x[SP_FEATURES] = {1.0, 1.0, 0.0}, pose[3] = {1.0, 2.0, 0.0}, coef[2][4];
    printf("%d %d %d %d\n", sp_decide(-1, x, work), sp_decide(SP_HORIZON, x, work),
           sp_spline(pose, pose, 0, coef), sp_spline(pose, x, SP_ACTIONS, coef));
    return 0;
}
""")
    subprocess.run([CC, "-std=c99", "-o", str(tmp_path / "bad"), str(tmp_path / "bad.c"), "-lm"],
                   check=True, cwd=tmp_path, capture_output=True)
    out = subprocess.run([str(tmp_path / "bad")], capture_output=True, text=True).stdout
    assert out.split() == ["-1", "-1", "-1", "-1"]  # bad steps, a zero-length leg, bad action


def test_the_command_writes_a_header_and_refuses_bad_outputs(tmp_path, capsys):
    pol = tmp_path / "p.policy"
    Policy(Config(), [OneStepClassifier.constant(3, n_features=3)]).save(pol)
    out = tmp_path / "p.h"
    assert main(["policy", "export", str(pol), "--c", str(out)]) == 0
    text = out.read_text()
    assert "#define SP_HORIZON 1" in text and "sp_decide" in text
    assert main(["policy", "export", str(pol), "--c", str(tmp_path / "p.txt")]) != 0
    assert main(["policy", "export", str(pol), "--c", str(pol)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "expected a .h file" in err[0]
    assert load_policy(pol).horizon == 1  # the input is untouched


def test_only_psdp_policies_export():
    class Network:
        kind = "network"

    with pytest.raises(SlampilotError, match="only PSDP policies export to C"):
        policy_header(Network(), "net.policy")
