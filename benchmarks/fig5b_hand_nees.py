"""Which trials carry the hand controller's mean pose NEES on figure 5(b)'s four-leg trials.

Usage: python benchmarks/fig5b_hand_nees.py [--top K] [--set KEY=VALUE ...]

Drives the hand controller on the 300 four-leg trials of ``slampilot reproduce``'s figure 5(b)
(the defaults, the same seeds) and prints the mean and median end-of-trial pose NEES, the K
trials with the largest NEES (landmark count, NEES, true squared pose error, pose trace,
landmarks seen, the nearest landmark's distance from the true start), and the mean without the
top three; then drives the worst trial again with its nearest landmark moved 2 m further in x,
everything else the same (docs/reproduction.md).  ``--set`` changes the config the trials are
driven in (the trials themselves stay those of the defaults), e.g. ``--set sensor.min_range=0.5``
for a sensor blind within half a metre.
"""

import argparse

import numpy as np

from slampilot.config import Config, load_config
from slampilot.controllers import HandController, drive
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.sim import LegSimulator

SEED = 20060515 + 2  # figure 5(b)'s trials in slampilot reproduce


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--top", type=int, default=5)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    trial_cfg = Config().replace(psdp={"horizon": 4})
    cfg = load_config(None, ["psdp.horizon=4", *args.overrides])
    sim = LegSimulator(cfg)
    rows, trials = [], []
    for sc in evaluation_scenarios(trial_cfg, 300, 4, list(cfg.eval.landmarks), SEED,
                                   lookahead=cfg.lookahead):
        r = drive(sim, HandController(), sc)
        seen = r.state.seen.sum(axis=1)
        nearest = np.linalg.norm(sc.landmarks - sc.start_true[:, None, :2], axis=2).min(axis=1)
        for i in range(len(sc)):
            rows.append((sc.landmarks.shape[1], r.pose_nees[i], r.pose_error_sq[i],
                         r.pose_uncertainty[i], seen[i], nearest[i]))
            trials.append((sc, i))
    a = np.array(rows)
    print(f"hand, {len(a)} four-leg trials: mean pose NEES {a[:, 1].mean():.2f}, "
          f"median {np.median(a[:, 1]):.2f}, mean without the top 3 "
          f"{np.sort(a[:, 1])[:-3].mean():.2f}")
    for i in np.argsort(-a[:, 1])[:args.top]:
        n, nees, err, trace, seen, near = a[i]
        print(f"  {int(n):2d} landmarks: NEES {nees:8.1f}, true squared pose error {err:8.3f}, "
              f"pose trace {trace:7.3f}, {int(seen)} landmarks seen, nearest landmark "
              f"{near:.2f} m from the start")
    sc, i = trials[int(np.argmax(a[:, 1]))]
    one = sc.subset([i])
    j = int(np.argmin(np.linalg.norm(one.landmarks[0] - one.start_true[0, :2], axis=1)))
    one.landmarks[0, j, 0] += 2.0
    r = drive(sim, HandController(), one)
    print(f"the worst trial with its nearest landmark moved 2 m: NEES {r.pose_nees[0]:.2f}, "
          f"true squared pose error {r.pose_error_sq[0]:.3f}")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
