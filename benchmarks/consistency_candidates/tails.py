"""Which trials carry the NEES tail in the turn-noisy regime (hand, presense, inv)?"""
import numpy as np, harness as H
from run import REGIMES, VARIANTS, prm_of
from slampilot.config import load_config
from slampilot.rollout import Scenarios
from slampilot.splines import ActionSet
import sys
reg, vn, presense = sys.argv[1], sys.argv[2], bool(int(sys.argv[3]))
cfg = load_config(None, REGIMES[reg]); S = 400
sc = Scenarios.sample(cfg, 12345, S, 1)
P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
est = sc.start.copy(); ts = est + np.random.default_rng(7).multivariate_normal(np.zeros(3), P0, size=S)
n = cfg.noise; coef = np.array([n.trans, n.rot, 0, 0])
pk, uk, nsub, kappa, infl = VARIANTS[vn]
out = np.zeros((S, 8))
em = np.ascontiguousarray(sc.eps_motion[:, 0]); ez = np.ascontiguousarray(sc.eps_meas[:, 0]); wp = np.ascontiguousarray(sc.waypoints[:, 0])
H.run_batch(ts, est, P0, sc.landmarks, wp, -1, ActionSet.from_config(cfg.actions).params, em, ez, prm_of(cfg), coef, pk, uk, nsub, kappa, infl, 10, presense, out)
d = np.linalg.norm(sc.landmarks - ts[:, None, :2], axis=-1)
nvis0 = (d <= 10).sum(1)
# initial heading error to waypoint (turn angle)
bear = np.arctan2(wp[:, 1] - est[:, 1], wp[:, 0] - est[:, 0]) - est[:, 2]
turn = np.abs((bear + np.pi) % (2 * np.pi) - np.pi)
pn = out[:, 0]
o = np.argsort(-pn)
print("top 12 trials: NEES, map, landmarks in view at start, turn angle (rad), head err^2, trP")
for s in o[:12]:
    print(f"{pn[s]:9.1f} {out[s,1]:8.1f} {nvis0[s]:3d} {turn[s]:5.2f} {out[s,6]:.4f} {out[s,7]:.4f}")
for k in range(0, 8):
    m = nvis0 == k
    if m.any(): print(f"in view at start={k}: n={m.sum():3d} mean NEES {pn[m].mean():8.2f} median {np.median(pn[m]):.2f}")
m = nvis0 >= 8; print(f"in view>=8: n={m.sum()} mean {pn[m].mean():.2f}")
for lo, hi in [(0, 1), (1, 2), (2, 3.2)]:
    m = (turn >= lo) & (turn < hi); print(f"turn in [{lo},{hi}): n={m.sum()} mean NEES {pn[m].mean():.2f} median {np.median(pn[m]):.2f}")
