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


def _build(tmp_path, policy, harness=HARNESS, name="decide",
           flags=("-O3", "-ffp-contract=off")):
    """The header of ``policy`` and ``harness`` compiled in ``tmp_path``: the executable."""
    (tmp_path / "policy.h").write_text(policy_header(policy, "test.policy"))
    (tmp_path / f"{name}.c").write_text(harness)
    exe = tmp_path / name
    subprocess.run([CC, "-std=c99", *flags, "-o", str(exe), str(tmp_path / f"{name}.c"), "-lm"],
                   check=True, cwd=tmp_path, capture_output=True)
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
    bad = _build(tmp_path, policy, r"""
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
""", "bad", flags=())
    out = subprocess.run([str(bad)], capture_output=True, text=True).stdout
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


FOLLOWER_HARNESS = r"""
#include <stdio.h>
#include "policy.h"
/* stdin: per leg "action x y theta wx wy n", then n lines "ex ey etheta" (the estimate at each
 * step); stdout: the start's status, then per estimate "status u_trans u_rot". */
int main(void)
{
    static sp_leg_t leg;
    int action, n;
    double pose[3], wp[2];
    while (scanf("%d %lf %lf %lf %lf %lf %d", &action, &pose[0], &pose[1], &pose[2], &wp[0],
                 &wp[1], &n) == 7) {
        printf("%d\n", sp_leg_start(&leg, pose, wp, action));
        for (int i = 0; i < n; i++) {
            double est[3], ut = 0.0, ur = 0.0;
            if (scanf("%lf %lf %lf", &est[0], &est[1], &est[2]) != 3) return 2;
            int st = sp_leg_command(&leg, est, &ut, &ur);
            printf("%d %a %a\n", st, ut, ur);
        }
    }
    return 0;
}
"""


def _python_leg(cfg, policy, start, wp, action, wobble, drift=0.0):
    """The engine's controller (kernel.plan, kernel.control) driving a noiseless estimate that
    turns off its command by ``wobble`` and ``drift`` each step: the estimates and each step's
    (status, command), with the kernel's arrival and step-cap rules."""
    from slampilot.models.follower import SPLINE_RESOLUTION, step_cap
    from slampilot.sim import kernel
    from slampilot.sim.params import kernel_params

    prm = kernel_params(cfg)
    pts, cum = np.empty((SPLINE_RESOLUTION, 2)), np.empty(SPLINE_RESOLUTION)
    x, y, th = start
    total = kernel.plan(x, y, th, wp[0], wp[1], action, policy.params, pts, cum)
    cap = step_cap(total, prm.dtrans, prm.step_factor, prm.step_margin)
    r2 = prm.arrival_radius ** 2
    start_status = 1 if (x - wp[0]) ** 2 + (y - wp[1]) ** 2 <= r2 else 0
    idx, turning, first, e_prev, steps = 0, action < 0, True, 0.0, 0
    estimates, expected = [], []
    for i in range(cap + 3):  # a few past the cap: the C leg must say it failed
        estimates.append((x, y, th))
        if (x - wp[0]) ** 2 + (y - wp[1]) ** 2 <= r2:
            expected.append((1, 0.0, 0.0))
            break
        if steps >= cap:
            expected.append((2, 0.0, 0.0))
            break
        ut, ur, idx, turning, e_prev = kernel.control(action, x, y, th, wp[0], wp[1], pts, cum,
                                                      idx, turning, first, e_prev, prm)
        first = False
        steps += 1
        expected.append((0, ut, ur))
        th = th + ur + wobble * np.sin(0.7 * i) + drift
        x, y = x + ut * np.cos(th), y + ut * np.sin(th)
    return start_status, estimates, expected


@needs_cc
def test_the_leg_controller_in_c_commands_as_the_engine(tmp_path):
    cfg = Config()
    policy = Policy(cfg, [OneStepClassifier.constant(0, n_features=3)])
    exe = _build(tmp_path, policy, FOLLOWER_HARNESS, "leg")
    rng = np.random.default_rng(3)
    legs, text = [], []
    for j in range(40):
        start = (rng.uniform(5, 30), rng.uniform(5, 30), rng.uniform(-np.pi, np.pi))
        ang, dist = rng.uniform(-np.pi, np.pi), rng.uniform(3, 15)
        wp = (start[0] + dist * np.cos(ang), start[1] + dist * np.sin(ang))
        action = -1 if j % 4 == 0 else int(rng.integers(0, policy.n_actions))
        wobble = 0.0 if j % 5 == 0 else rng.uniform(0.0, 0.3)
        if j == 1:
            wp = (start[0] + 0.1, start[1])  # already there
        drift = 0.6 if j in (2, 3) else 0.0  # more than the turn limit: it circles and fails
        st, est, exp = _python_leg(cfg, policy, start, wp, action, wobble, drift)
        legs.append((st, exp))
        text.append(" ".join([str(action)] + [float(v).hex() for v in (*start, *wp)]
                             + [str(len(est))]))
        text += [" ".join(float(v).hex() for v in e) for e in est]
    out = subprocess.run([str(exe)], input="\n".join(text) + "\n", capture_output=True,
                         text=True, check=True).stdout.split("\n")
    pos, statuses = 0, set()
    for st, exp in legs:
        assert int(out[pos]) == st
        pos += 1
        for status, ut, ur in exp:
            f = out[pos].split()
            pos += 1
            assert int(f[0]) == status
            statuses.add(status)
            if status == 0:
                assert (float.fromhex(f[1]), float.fromhex(f[2])) == (ut, ur)  # bit for bit
    assert statuses == {0, 1, 2}  # driving, arrived and failed legs were all compared


FILTER_HARNESS = r"""
#include <stdio.h>
#include "policy.h"
/* stdin: "i x y th" then "p dtrans drot", "o j range bearing" or "g gate" lines; stdout: each
 * observation's return value, then "n_seen", mu (SP_D) and P (SP_D x SP_D). */
int main(void)
{
    static sp_ekf_t f;
    char op;
    double a, b, c, cov[9] = {0};
    if (scanf(" %c %lf %lf %lf", &op, &a, &b, &c) != 4) return 2;
    cov[0] = 0x1p-8; cov[4] = 0x1p-8; cov[8] = 0x1p-10;
    double pose[3] = {a, b, c};
    sp_ekf_init(&f, pose, cov);
    while (scanf(" %c", &op) == 1) {
        if (op == 'p' && scanf("%lf %lf", &a, &b) == 2) sp_ekf_predict(&f, a, b);
        else if (op == 'o' && scanf("%lf %lf %lf", &a, &b, &c) == 3)
            printf("%a\n", sp_ekf_observe(&f, (int64_t)a, b, c));
        else if (op == 'g' && scanf("%lf", &a) == 1) f.gate = a;
        else return 3;
    }
    printf("%lld\n", (long long)f.n_seen);
    for (int k = 0; k < SP_D; k++) printf("%a ", f.mu[k]);
    printf("\n");
    for (int k = 0; k < SP_D * SP_D; k++) printf("%a ", f.P[k]);
    printf("\n");
    return 0;
}
"""


@needs_cc
@pytest.mark.parametrize("kind", ["inekf", "ekf"])
def test_the_filter_in_c_is_the_engines_bit_for_bit(tmp_path, kind):
    from slampilot.models.ekf import filter_from_config

    cfg = Config().replace(filter={"kind": kind}, noise={"trans_from_rot": 0.01})
    policy = Policy(cfg, [OneStepClassifier.constant(0, n_features=3)])
    exe = _build(tmp_path, policy, FILTER_HARNESS, "ekf")
    rng = np.random.default_rng(5 if kind == "inekf" else 6)
    N = cfg.world.landmarks
    lms = rng.uniform(0, 35, (N, 2))
    true = np.array([17.0, 17.0, 0.3])
    cov = np.diag([2.0 ** -8, 2.0 ** -8, 2.0 ** -10])
    f = filter_from_config(cfg, pose=true.copy(), pose_cov=cov)
    lines = ["i " + " ".join(float(v).hex() for v in true)]
    returns = []
    for step in range(120):
        if step == 80:
            f.gate = 3.0  # from here on, some re-sightings are rejected
            lines.append(f"g {float(3.0).hex()}")
        u = (rng.uniform(0.0, 0.2), rng.uniform(-0.4, 0.4))
        f.predict(u)
        lines.append(f"p {float(u[0]).hex()} {float(u[1]).hex()}")
        th = true[2] + u[1] + 0.05 * rng.normal()
        true = np.array([true[0] + u[0] * np.cos(true[2]), true[1] + u[0] * np.sin(true[2]), th])
        for j in rng.choice(N, size=3, replace=False):
            d = lms[j] - true[:2]
            z = (np.hypot(*d) + 0.1 * rng.normal(),
                 np.arctan2(d[1], d[0]) - true[2] + 0.02 * rng.normal())
            returns.append(f.observe(int(j), z))
            lines.append(f"o {int(j)} {float(z[0]).hex()} {float(z[1]).hex()}")
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True).stdout.split("\n")
    got = [float.fromhex(v) for v in out[:len(returns)]]
    assert got == returns  # every NIS, initialisation (-1) and rejection (-2), bit for bit
    assert -1.0 in returns and -2.0 in returns and max(returns) > 0
    assert int(out[len(returns)]) == int(f.n_seen_[0]) == N
    mu = np.array([float.fromhex(v) for v in out[len(returns) + 1].split()])
    P = np.array([float.fromhex(v) for v in out[len(returns) + 2].split()]).reshape(len(mu), -1)
    np.testing.assert_array_equal(mu, f.mu_)
    np.testing.assert_array_equal(P, f.P_)


@needs_cc
def test_a_bad_landmark_index_in_c(tmp_path):
    policy = Policy(Config(), [OneStepClassifier.constant(0, n_features=3)])
    exe = _build(tmp_path, policy, FILTER_HARNESS, "ekf", flags=())
    out = subprocess.run([str(exe)], input="i 0 0 0\no -1 1 0\no 15 1 0\n",
                         capture_output=True, text=True, check=True).stdout.split("\n")
    assert [float.fromhex(v) for v in out[:2]] == [-3.0, -3.0]
    assert int(out[2]) == 0
    # A robot with more landmarks than the config's world: SP_MAX_LANDMARKS before the include.
    exe = _build(tmp_path, policy, FILTER_HARNESS, "ekf40", flags=("-DSP_MAX_LANDMARKS=40",))
    out = subprocess.run([str(exe)], input="i 0 0 0\no 15 1 0\no 39 2 0\n",
                         capture_output=True, text=True, check=True).stdout.split("\n")
    assert [float.fromhex(v) for v in out[:2]] == [-1.0, -1.0]  # both initialised
    assert int(out[2]) == 2 and len(out[3].split()) == 3 + 2 * 40
