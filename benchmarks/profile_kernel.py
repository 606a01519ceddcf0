"""Where the leg kernel's time goes, line by line: a sampling profile with ``perf``.

    python benchmarks/profile_kernel.py [--kind inekf|ekf] [--seconds 8] [--top 30]

Needs Linux ``perf`` and ``gdb`` (neither is a dependency of the project). A child process
drives 2,000 random first legs (``slampilot.bench``'s kind) over and over on one numba thread,
compiled with ``NUMBA_DEBUGINFO=1`` into a fresh numba cache (debug info adds line tables, not
different code); ``perf record`` samples it; ``gdb`` maps each sampled address of the compiled
code to a source line. Samples outside the compiled code are grouped by symbol (``libm``'s
``atan2``, ``sincos``; numba's reference counting ``NRT_incref`` / ``NRT_decref``).

Numba's debug info names the file of the function being compiled for code inlined into it, with
the inlined function's own line numbers: a line reported in ``kernel.py`` may be a line of
``models/ekf.py`` or ``models/follower.py``. The script prints the text of that line number in
each module the kernel inlines, so the reader can tell which it is.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
INLINED = ["sim/kernel.py", "models/ekf.py", "models/follower.py", "models/splines.py",
           "models/geometry.py", "models/motion.py", "models/obstacles.py"]

CHILD = r"""
import sys, time, numpy as np
from slampilot.config import Config
from slampilot.bench import random_legs
from slampilot.sim import BatchState, LegSimulator, Scenarios
kind, ready, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
cfg = Config()
if kind == "ekf":
    cfg = cfg.replace(filter={"kind": "ekf", "sense_at_start": False})
sim = LegSimulator(cfg, threads=1)
rngs, actions = random_legs(cfg, 2000, 0, sim.n_actions)
sc = Scenarios.from_generators(cfg, rngs, 1)
sim.run(BatchState.fresh(cfg, sc), sc, 0, actions)
open(ready, "w").write("1")
t0 = time.time()
while time.time() - t0 < seconds:
    sim.run(BatchState.fresh(cfg, sc), sc, 0, actions)
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--kind", choices=("inekf", "ekf"), default="inekf")
    p.add_argument("--seconds", type=float, default=8.0, help="sampling time (default 8)")
    p.add_argument("--top", type=int, default=30, help="lines shown (default 30)")
    args = p.parse_args(argv)
    if not args.seconds > 0 or args.top < 1:
        p.error("--seconds must be > 0 and --top >= 1")
    for tool in ("perf", "gdb"):
        if shutil.which(tool) is None:
            sys.exit(f"profile_kernel: needs {tool} on PATH")
    with tempfile.TemporaryDirectory() as tmp:
        ready = Path(tmp) / "ready"
        env = dict(os.environ, PYTHONPATH=str(SRC), NUMBA_NUM_THREADS="1", NUMBA_DEBUGINFO="1",
                   NUMBA_CACHE_DIR=str(Path(tmp) / "cache"))
        proc = subprocess.Popen([sys.executable, "-c", CHILD, args.kind, str(ready),
                                 str(args.seconds + 600)], env=env)
        try:
            while not ready.exists():
                if proc.poll() is not None:
                    sys.exit("profile_kernel: the child process failed")
                time.sleep(1)
            data = Path(tmp) / "perf.data"
            rec = subprocess.run(["perf", "record", "-F", "3000", "-p", str(proc.pid), "-o",
                                  str(data), "--", "sleep", str(args.seconds)],
                                 capture_output=True, text=True)
            if rec.returncode != 0:
                lines = rec.stderr.strip().splitlines()
                sys.exit(f"profile_kernel: perf record failed: {lines[-1] if lines else ''}")
            rep = subprocess.run(["perf", "report", "-i", str(data), "--no-children", "--sort",
                                  "sym", "--stdio"], capture_output=True, text=True).stdout
            rows = [(float(m.group(1)), m.group(2).strip()) for m in
                    re.finditer(r"^\s+([0-9.]+)%\s+\[\.\]\s+(\S+)", rep, re.M)]
            addrs = [(pct, s) for pct, s in rows if s.startswith("0x")]
            named = [(pct, s) for pct, s in rows if not s.startswith("0x")]
            script = Path(tmp) / "lines.gdb"
            script.write_text("".join(f"info line *{a}\n" for _, a in addrs))
            out = subprocess.run(["gdb", "-p", str(proc.pid), "-batch", "-x", str(script)],
                                 capture_output=True, text=True).stdout
        finally:
            proc.kill()
    lines = [ln for ln in out.splitlines() if ln.startswith(("Line ", "No line"))]
    by_line: Counter = Counter()
    for (pct, _), ln in zip(addrs, lines):
        m = re.match(r'Line (\d+) of "([^"]+)"', ln)
        by_line[(Path(m.group(2)).name, int(m.group(1))) if m else ("?", 0)] += pct
    texts = {f: (SRC / "slampilot" / f).read_text().splitlines() for f in INLINED}
    print(f"compiled code, {sum(by_line.values()):.1f} % of the samples, by line "
          f"(kind {args.kind}):")
    for (name, n), pct in by_line.most_common(args.top):
        cands = [f"{f}: {t[n - 1].strip()[:60]}" for f, t in texts.items()
                 if 0 < n <= len(t) and t[n - 1].strip()
                 and not t[n - 1].strip().startswith(("#", '"""'))]
        print(f"{pct:6.2f} %  {name}:{n}")
        for c in cands[:3]:
            print(f"           {c}")
    print("other symbols:")
    for pct, s in named[:12]:
        print(f"{pct:6.2f} %  {s}")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
