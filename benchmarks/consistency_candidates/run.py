"""Driver: variants x controllers x regimes, one-leg trials.

usage: run.py [--trials 400] [--seed 12345] [--regimes def,turn,trans] [--variants ekf,ukf,...]
              [--actions -1,12,151] [--nodraw]
"""
import argparse
import json
import time

import numpy as np

import harness as H
from slampilot.config import load_config
from slampilot.rollout import Scenarios
from slampilot.splines import ActionSet

REGIMES = {"def": [], "turn": ["noise.rot=0.5", "noise.trans=0.01"],
           "trans": ["noise.rot=0.02", "noise.trans=0.5"],
           "rot02": ["noise.rot=0.02"], "x01": ["noise.rot=0.02", "noise.trans=0.005"]}
# name: (predict kind, update kind, nsub, kappa, rot_infl)
VARIANTS = {
    "ekf": (H.PK_EKF, H.UK_EKF, 1, 0.0, 1.0),
    "ukf": (H.PK_UKF, H.UK_EKF, 1, 0.0, 1.0),
    "ukf_k-2": (H.PK_UKF, H.UK_EKF, 1, -2.0, 1.0),
    "sub4": (H.PK_SUB, H.UK_EKF, 4, 0.0, 1.0),
    "iekf": (H.PK_EKF, H.UK_IEKF, 1, 0.0, 1.0),
    "biekf": (H.PK_EKF, H.UK_BIEKF, 1, 0.0, 1.0),
    "fej": (H.PK_FEJ, H.UK_FEJ, 1, 0.0, 1.0),
    "fejH": (H.PK_EKF, H.UK_FEJ, 1, 0.0, 1.0),
    "ukf+biekf": (H.PK_UKF, H.UK_BIEKF, 1, 0.0, 1.0),
    "ukf+iekf": (H.PK_UKF, H.UK_IEKF, 1, 0.0, 1.0),
    "inv": (H.PK_EKF, H.UK_INV, 1, 0.0, 1.0),
    "ukf+inv": (H.PK_UKF, H.UK_INV, 1, 0.0, 1.0),
    "infl1.5": (H.PK_EKF, H.UK_EKF, 1, 0.0, 1.5),
    "infl2": (H.PK_EKF, H.UK_EKF, 1, 0.0, 2.0),
}


def prm_of(cfg):
    r, c, s = cfg.robot, cfg.controller, cfg.sensor
    return np.array([r.speed * r.dt, r.omega_max * r.dt, c.lookahead, c.kp, c.kd,
                     c.arrival_radius, c.step_factor, float(c.step_margin),
                     np.deg2rad(c.turn_tolerance_deg), s.max_range, np.deg2rad(s.fov_deg) / 2.0,
                     s.range_std, s.bearing_std])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--regimes", default="def,turn,trans")
    ap.add_argument("--variants", default="ekf")
    ap.add_argument("--actions", default="-1,12,151")
    ap.add_argument("--nodraw", action="store_true")
    ap.add_argument("--presense", action="store_true")
    ap.add_argument("--chunks", type=int, default=1)
    ap.add_argument("--maxit", type=int, default=10)
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    rows = []
    acts = [int(x) for x in a.actions.split(",")]
    vns = a.variants.split(",")
    for reg in a.regimes.split(","):
        cfg = load_config(None, REGIMES[reg])
        S = a.trials
        P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
        n = cfg.noise
        coef = np.array([n.trans, n.rot, n.trans_from_rot, n.rot_from_trans])
        params = ActionSet.from_config(cfg.actions).params
        prm = prm_of(cfg)
        acc = {(act, vn): [] for act in acts for vn in vns}
        tim = {(act, vn): 0.0 for act in acts for vn in vns}
        for ch in range(a.chunks):
            sc = Scenarios.sample(cfg, a.seed + ch, S, 1)
            est = sc.start.copy()
            tstart = est.copy()
            if not a.nodraw:
                tstart += np.random.default_rng(7 + ch).multivariate_normal(np.zeros(3), P0, size=S)
            em = np.ascontiguousarray(sc.eps_motion[:, 0])
            ez = np.ascontiguousarray(sc.eps_meas[:, 0])
            wps = np.ascontiguousarray(sc.waypoints[:, 0])
            del sc.eps_meas
            for act in acts:
                for vn in vns:
                    pk, uk, nsub, kappa, infl = VARIANTS[vn]
                    out = np.zeros((S, 8))
                    H.run_batch(tstart[:2], est[:2], P0, sc.landmarks[:2], wps[:2], act, params,
                                em[:2], ez[:2], prm, coef, pk, uk, nsub, kappa, infl, a.maxit,
                                a.presense, out[:2])  # compile / warm
                    t0 = time.perf_counter()
                    H.run_batch(tstart, est, P0, sc.landmarks, wps, act, params, em, ez, prm,
                                coef, pk, uk, nsub, kappa, infl, a.maxit, a.presense, out)
                    tim[act, vn] += time.perf_counter() - t0
                    acc[act, vn].append(out)
            del em, ez
        for act in acts:
            for vn in vns:
                out = np.concatenate(acc[act, vn])
                T = len(out)
                dt = tim[act, vn]
                pn, mn = out[:, 0], out[:, 1]
                mn = mn[np.isfinite(mn)]
                row = dict(regime=reg, action=act, variant=vn, N=T, pose_nees=float(pn.mean()),
                           pose_nees_se=float(pn.std() / np.sqrt(T)),
                           pose_nees_median=float(np.median(pn)),
                           frac_gt_chi2_95=float(np.mean(pn > 7.815)),
                           map_nees_dof=float(mn.mean()), fail=float(out[:, 2].mean()),
                           steps=float(out[:, 3].mean()), ms_per_leg=1e3 * dt / T,
                           us_per_step=1e6 * dt / out[:, 3].sum(),
                           pos_err2=float(out[:, 5].mean()), head_err2=float(out[:, 6].mean()),
                           tr_P=float(out[:, 7].mean()), presense=a.presense, draw=not a.nodraw)
                rows.append(row)
                print(f"{reg:5s} a={act:4d} {vn:10s} N={T} poseNEES {row['pose_nees']:7.2f} "
                      f"(se {row['pose_nees_se']:.2f}, med {row['pose_nees_median']:.2f}, "
                      f">chi95 {row['frac_gt_chi2_95']:.2f})  mapNEES/dof {row['map_nees_dof']:6.2f}"
                      f"  fail {row['fail']:.3f} steps {row['steps']:.0f}  "
                      f"{row['us_per_step']:.1f} us/step", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
