"""Why the one-step policy loses to hand on map uncertainty in some trials (docs/reproduction.md).

Usage: python benchmarks/fig3b_map_losses.py [POLICY]
(default: docs/reproduction/policies/one_step.policy, made by `slampilot reproduce --scale paper
--out docs/reproduction`).  Drives the policy and the hand controller on 50 one-leg trials per
landmark count and counts the trials where learned is not better on map uncertainty, and among
them those where the learned path saw fewer landmarks (each unseen landmark counts at the prior
2 W^2 / 12, about 204 m^2, far more than a seen one), those where it saw as many, and of these
the ones it also lost on pose uncertainty.
"""

import argparse

from slampilot.learning.policy import Policy
from slampilot.controllers import PolicyController
from slampilot.controllers import HandController, drive
from slampilot.sim import LegSimulator, Scenarios


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", nargs="?", default="docs/reproduction/policies/one_step.policy",
                    help="the one-step policy (default: %(default)s)")
    pol = Policy.load(ap.parse_args().policy)
    sim = LegSimulator(pol.config)
    lost = fewer = same = same_pose = n = 0
    for N in (5, 10, 15, 20, 25, 30):
        sc = Scenarios.sample(pol.config, 20060515, 50, legs=1, n_landmarks=N)
        learned = drive(sim, PolicyController(pol), sc)
        hand = drive(sim, HandController(), sc)
        seen_l = (learned.state.slot_of >= 0).sum(axis=1)
        seen_h = (hand.state.slot_of >= 0).sum(axis=1)
        loss = learned.map_uncertainty >= hand.map_uncertainty
        lost += int(loss.sum())
        fewer += int((loss & (seen_l < seen_h)).sum())
        as_many = loss & (seen_l == seen_h)
        same += int(as_many.sum())
        same_pose += int((as_many & (learned.pose_uncertainty >= hand.pose_uncertainty)).sum())
        n += len(sc)
    print(f"learned not better on map uncertainty in {lost} of {n} trials; "
          f"in {fewer} of those it saw fewer landmarks than hand, in {same} as many ({same_pose} of "
          f"these also not better on pose uncertainty)")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
