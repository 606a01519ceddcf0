"""Why the held-out NIS of the MRCLAM fits misses its band: outliers, motion, or a level that
moves in time?  (issue 13; docs/real-robot.md, "Held-out check")

    python benchmarks/heldout_nis_shape.py

Needs ``../shared/data/mrclam/MRCLAM_Dataset1`` beside the repository and the fits of
``benchmarks/results/real_robot.json`` (``python benchmarks/real_robot.py``).  Each robot's log is
replayed with its fitted noise; its updates are split at the fit's end (70% of the log) and, for
the fitted part and the held-out part, printed: the mean NIS, the median (chi-square(2): 1.386),
the share above 13.8 (chi-square(2): 0.1%) and the mean without those, then the mean NIS by the
robot's turn rate |w| at the update (odometry's, rad/s).  If outliers made the miss, the means
without them would agree; if the robot's motion did, the parts would agree within a |w| bin.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slampilot.realdata.mrclam import load_robot
from slampilot.realdata.noisefit import innovations

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
RESULTS = ROOT / "benchmarks" / "results" / "real_robot.json"
OUTLIER = 13.8  # chi-square(2) 99.9% point
TURN_BINS = (0.0, 0.02, 0.1, 0.3, np.inf)


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    if not (DATA / "Barcodes.dat").exists():
        sys.exit("MRCLAM data not found at ../shared/data/mrclam/MRCLAM_Dataset1")
    fits = json.loads(RESULTS.read_text())["fits"]
    for f in fits:
        log = load_robot(DATA, f["robot"])
        rec = innovations(log, f["values"], f["step_s"], None, f.get("filter_kind", "inekf"),
                          f.get("latency_s", 0.0))
        held = rec[:, 4] >= f["fit_until"]  # by the recorded stamps, as the fit cuts it
        odo = log.odometry
        k = np.clip(np.searchsorted(odo[:, 0], rec[:, 0]) - 1, 0, len(odo) - 1)
        turn = np.abs(odo[k, 2])
        print(f"robot {f['robot']}")
        for name, part in (("fitted", ~held), ("held-out", held)):
            x = rec[part, 1]
            print(f"  {name:8s} {len(x):5d} updates: mean {x.mean():.3f}, median "
                  f"{np.median(x):.3f}, > {OUTLIER}: {np.mean(x > OUTLIER):.2%}, mean without "
                  f"them {x[x <= OUTLIER].mean():.3f}")
        cells = []
        for lo, hi in zip(TURN_BINS[:-1], TURN_BINS[1:]):
            m = (turn >= lo) & (turn < hi)
            a, b = rec[m & ~held, 1], rec[m & held, 1]
            show = lambda v: f"{v.mean():.2f} ({len(v)})" if len(v) else "- (0)"
            cells.append(f"|w| {lo:g}-{hi:g}: {show(a)} / {show(b)}")
        print("  mean NIS by turn rate, fitted / held-out (updates): " + "; ".join(cells))
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
