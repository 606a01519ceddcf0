"""Hand's pose NEES on the judging draws of the 128-draw first-look ceiling, trial by trial.

``python benchmarks/fig3b_ceiling_hand_nees.py``

``benchmarks/fig3b_knowledge_ceiling.py --draws 128`` reports hand's mean pose NEES over its
judging draws (300 trials x 16).  This rebuilds those draws with the ceiling's recipe (the
trial's generator ``trial_seed(seed, N, i)``; per draw the motion noise, the measurement noise,
the true start and, for the 128 choosing draws, the unseen landmarks placed anew), drives hand
on the 16 judging draws of every trial, and prints the mean, the median, the largest values and
the mean without the five largest: is the mean carried by a few diverged draws?
"""

import argparse

import numpy as np

from slampilot.config import Config
from slampilot.controllers import HandController, drive
from slampilot.evaluation.ceilings import KNOWLEDGE, first_look_sees, unseen_moved
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.sim import LegSimulator
from slampilot.sim.scenarios import sample_true_start, trial_seed

SEED = 20060515  # figure 3's trials in `slampilot reproduce`
K, J = 128, 16


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    cfg = Config()
    sim = LegSimulator(cfg)
    sets = evaluation_scenarios(cfg, 300, 1, list(cfg.eval.landmarks), SEED)
    seed = SEED + 7 + KNOWLEDGE.index("first_look")  # the seed the script gives this ceiling
    values = []
    for trials in sets:
        N = trials.landmarks.shape[1]
        rep = trials.subset(np.repeat(np.arange(len(trials)), J))
        for i in range(len(trials)):
            rng = np.random.default_rng(trial_seed(seed, N, i))
            seen = first_look_sees(cfg, trials.start_true[i], trials.landmarks[i])
            for d in range(K + J):  # the same draws, in the same order, as the ceiling's
                em = rng.standard_normal(rep.eps_motion.shape[1:])
                ez = rng.standard_normal(rep.eps_meas.shape[1:])
                start = sample_true_start(rng, trials.start[i], cfg.mdp.initial_pose_std)
                if d < K:
                    unseen_moved(cfg, rng, trials.start_true[i], trials.landmarks[i], seen)
                else:
                    r = i * J + d - K
                    rep.eps_motion[r], rep.eps_meas[r], rep.start_true[r] = em, ez, start
        values.append(drive(sim, HandController(), rep).pose_nees)
    v = np.sort(np.concatenate(values))
    print(f"hand's pose NEES over {v.size} judging draws: mean {v.mean():.2f}, median "
          f"{np.median(v):.2f}, largest {', '.join(f'{x:.0f}' for x in v[-5:][::-1])}; mean "
          f"without the five largest {v[:-5].mean():.2f}")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
