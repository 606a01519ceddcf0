"""How much the replay's default noise matters: each MRCLAM robot's map error over a coarse grid
of the filter's noise (docs/replay.md, "Filter noise").

    python benchmarks/replay_noise_sweep.py [--json OUT]

Needs ``../shared/data/mrclam/MRCLAM_Dataset1`` beside the repository.  Each of robots 1-5 is
replayed (``replay_log``, the invariant filter, no gate or floor, as ``slampilot replay mrclam``
by default) with the odometry coefficients (translation and rotation alike) at 0.05, 0.1, 0.2
(the default), 0.5 and 1, the sensor's at its defaults (range 0.1 m, bearing 0.05 rad), and then
the sensor's stds scaled by 0.5, 1 and 2 with the default odometry.  Printed: each robot's median
per-landmark error (m) after the robust alignment, the command's headline figure, and the mean
NIS.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slampilot.models.motion import OdometryModel
from slampilot.realdata import replay as rp
from slampilot.realdata.mrclam import load_robot

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
ROBOTS = (1, 2, 3, 4, 5)
MOTION = (0.05, 0.1, 0.2, 0.5, 1.0)
SENSOR_SCALE = (0.5, 1.0, 2.0)


def one(log, motion: float, sensor: float) -> dict:
    res = rp.replay_log(log, OdometryModel(motion, motion, rp.DEFAULT_TRANS_FROM_ROT,
                                           rp.DEFAULT_ROT_FROM_TRANS),
                        range_std=sensor * rp.DEFAULT_RANGE_STD,
                        bearing_std=sensor * rp.DEFAULT_BEARING_STD)
    return {"median_error_m": float(res.median_error_m), "mean_nis": float(res.mean_nis)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, metavar="OUT", help="write the grid as JSON")
    args = ap.parse_args(argv)
    if not (DATA / "Barcodes.dat").exists():
        sys.exit("MRCLAM data not found at ../shared/data/mrclam/MRCLAM_Dataset1")
    logs = {r: load_robot(DATA, r) for r in ROBOTS}
    rows = []
    grid = [(m, 1.0) for m in MOTION] + [(rp.DEFAULT_TRANS_NOISE, s) for s in SENSOR_SCALE
                                         if s != 1.0]
    print(f"{'odometry':>8} {'sensor x':>8}  " + "  ".join(f"robot {r}: err / NIS" for r in ROBOTS))
    for motion, sensor in grid:
        per = {r: one(logs[r], motion, sensor) for r in ROBOTS}
        rows.append({"odometry": motion, "sensor_scale": sensor,
                     "robots": {str(r): v for r, v in per.items()}})
        print(f"{motion:8.2f} {sensor:8.1f}  " + "  ".join(
            f"{per[r]['median_error_m']:13.3f} / {per[r]['mean_nis']:5.2f}" for r in ROBOTS))
    errs = np.array([[row["robots"][str(r)]["median_error_m"] for r in ROBOTS] for row in rows])
    base = rows.index(next(r for r in rows if r["odometry"] == rp.DEFAULT_TRANS_NOISE
                           and r["sensor_scale"] == 1.0))
    print("median error against the defaults' (ratio), per robot, worst of the grid: "
          + ", ".join(f"{(errs[:, i] / errs[base, i]).max():.2f}" for i in range(len(ROBOTS))))
    if args.json:
        Path(args.json).write_text(json.dumps({"command": "python benchmarks/replay_noise_sweep.py",
                                               "grid": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
