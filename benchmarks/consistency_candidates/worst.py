"""The worst hand trials (inv, presense, defaults, 5x400): geometry."""
import numpy as np, harness as H
from run import REGIMES, VARIANTS, prm_of
from slampilot.config import load_config
from slampilot.rollout import Scenarios
from slampilot.splines import ActionSet
cfg = load_config(None, []); S = 400
P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2); coef = np.array([0.05, 0.2, 0, 0])
rows = []
for ch in range(5):
    sc = Scenarios.sample(cfg, 12345 + ch, S, 1)
    est = sc.start.copy(); ts = est + np.random.default_rng(7 + ch).multivariate_normal(np.zeros(3), P0, size=S)
    em = np.ascontiguousarray(sc.eps_motion[:, 0]); ez = np.ascontiguousarray(sc.eps_meas[:, 0]); wp = np.ascontiguousarray(sc.waypoints[:, 0])
    out = np.zeros((S, 8))
    H.run_batch(ts, est, P0, sc.landmarks, wp, -1, ActionSet.from_config(cfg.actions).params, em, ez, prm_of(cfg), coef, 0, H.UK_INV, 1, 0.0, 1.0, 10, True, out)
    for s in np.argsort(-out[:, 0])[:3]:
        a, b = ts[s, :2], wp[s]
        L = sc.landmarks[s]; t = np.clip(((L - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        dseg = np.linalg.norm(a + t[:, None] * (b - a) - L, axis=1)
        d0 = np.linalg.norm(L - a, axis=1)
        rows.append((out[s, 0], out[s, 1], ch, s, (d0 <= 10).sum(), np.sort(d0)[:3].round(2), dseg.min().round(2), out[s, 6], out[s, 3]))
for r in sorted(rows, key=lambda r: -r[0])[:8]:
    print(f"NEES {r[0]:8.1f} map {r[1]:7.1f} chunk {r[2]} trial {r[3]:3d} in-view0 {r[4]} nearest-at-start {r[5]} min dist to path {r[6]} headerr2 {r[7]:.4f} steps {r[8]:.0f}")
