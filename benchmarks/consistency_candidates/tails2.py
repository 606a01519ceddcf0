"""Split end-of-leg pose NEES by 'landmarks within range at the start' over 5x400 trials."""
import sys, numpy as np, harness as H
from run import REGIMES, VARIANTS, prm_of
from slampilot.config import load_config
from slampilot.rollout import Scenarios
from slampilot.splines import ActionSet
reg, presense = sys.argv[1], bool(int(sys.argv[2])); vns = sys.argv[3].split(","); acts = [int(x) for x in sys.argv[4].split(",")]
cfg = load_config(None, REGIMES[reg]); S = 400
P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2); n = cfg.noise; coef = np.array([n.trans, n.rot, 0, 0])
prm = prm_of(cfg); params = ActionSet.from_config(cfg.actions).params
res = {(a, v): [] for a in acts for v in vns}; nv = []
for ch in range(5):
    sc = Scenarios.sample(cfg, 12345 + ch, S, 1)
    est = sc.start.copy(); ts = est + np.random.default_rng(7 + ch).multivariate_normal(np.zeros(3), P0, size=S)
    em = np.ascontiguousarray(sc.eps_motion[:, 0]); ez = np.ascontiguousarray(sc.eps_meas[:, 0]); wp = np.ascontiguousarray(sc.waypoints[:, 0])
    nv.append((np.linalg.norm(sc.landmarks - ts[:, None, :2], axis=-1) <= 10).sum(1))
    for a in acts:
        for v in vns:
            pk, uk, nsub, kappa, infl = VARIANTS[v]; out = np.zeros((S, 8))
            H.run_batch(ts, est, P0, sc.landmarks, wp, a, params, em, ez, prm, coef, pk, uk, nsub, kappa, infl, 10, presense, out)
            res[a, v].append(out)
nv = np.concatenate(nv); z = nv == 0
print(f"{reg} presense={presense}: {z.sum()} of {len(nv)} trials have no landmark within range at the start")
for a in acts:
    for v in vns:
        o = np.concatenate(res[a, v]); pn = o[:, 0]; mn = o[:, 1]
        chm = [f"{c[:, 0].mean():.2f}" for c in res[a, v]]
        print(f"  a={a:4d} {v:8s} all {pn.mean():7.2f} | >=1 in view: {pn[~z].mean():5.2f} (se {pn[~z].std()/np.sqrt((~z).sum()):.2f}) map/dof {np.nanmean(mn[~z]):5.2f} | none in view: {pn[z].mean():8.2f} | per-400 chunk means {chm}")
