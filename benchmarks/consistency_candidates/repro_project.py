"""Reproduce the issue's NEES numbers with the project's own LegSimulator (frozen copy)."""
import sys, time
import numpy as np
from slampilot.config import load_config
from slampilot.rollout import LegSimulator, Scenarios, BatchState
from slampilot.geometry import wrap_angle

def nees(state, sc):
    e = state.true_pose - state.mu[:, :3]
    e[:, 2] = wrap_angle(e[:, 2])
    pn = np.einsum('bi,bi->b', e, np.linalg.solve(state.P[:, :3, :3], e[..., None])[..., 0])
    mn = []
    for b in range(len(state)):
        k = int(state.n_seen[b])
        if k == 0: continue
        idx = []
        for s in range(k):
            j = state.lm_of_slot[b, s]
            idx += [3 + 2 * s, 4 + 2 * s]
        idx = np.array(idx)
        est = state.mu[b, idx]
        tru = sc.landmarks[state.scenario[b]][state.lm_of_slot[b, :k]].ravel()
        d = tru - est
        C = state.P[b][np.ix_(idx, idx)]
        mn.append(d @ np.linalg.solve(C, d) / len(idx))
    return pn, np.array(mn)

overrides = sys.argv[1:]
cfg = load_config(None, overrides)
sim = LegSimulator(cfg, threads=1)
S = 400
sc = Scenarios.sample(cfg, 12345, S, 1)
P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
for a in (-1, 12, 78, 151):
    for draw in (True, False):
        st = BatchState.fresh(cfg, sc)
        if draw:
            rng = np.random.default_rng(7)
            st.true_pose = st.true_pose + rng.multivariate_normal(np.zeros(3), P0, size=S)
        t = time.time()
        out = sim.run(st, sc, 0, np.full(S, a))
        pn, mn = nees(st, sc)
        print(f"{' '.join(overrides) or 'defaults'} action {a:4d} draw={draw:d}: pose NEES mean {pn.mean():7.2f} median {np.median(pn):5.2f}  map/dof {mn.mean():6.2f}  fail {out.failed.mean():.3f} steps {out.steps.mean():.0f} ({time.time()-t:.1f}s)", flush=True)
