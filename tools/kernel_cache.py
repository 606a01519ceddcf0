#!/usr/bin/env python
"""How many signatures of each kernel a numba cache folder holds.

numba writes one ``.nbc`` file per compiled signature of a cached function (named
``<module>.<function>-<line>.py<version>.<n>.nbc``, beside one ``.nbi`` index), so the files
alone say how often each kernel was compiled, without reading them.  A kernel with more than one
signature was compiled more than once: some caller hands it arguments of another type (a
read-only array, an argument left to its default), which costs a compile on every fresh machine
(``tests/test_kernel_arguments.py``).

Usage::

    python tools/kernel_cache.py [FOLDER] [--several]

FOLDER defaults to the package's cache folder for the source as it is now
(``slampilot._jitcache``); ``--several`` lists only the kernels with more than one signature,
and exits 1 when there is one.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import Counter
from pathlib import Path

NBC = re.compile(r"^(?P<name>.+)-\d+\.py\d+\.\d+\.nbc$")


def signatures(folder: Path) -> Counter:
    """Kernel (``subfolder/module.function``) -> number of compiled signatures."""
    counts: Counter = Counter()
    for f in sorted(folder.rglob("*.nbc")):
        m = NBC.match(f.name)
        if m:
            counts[f"{f.parent.name.split('_')[0]}/{m['name']}"] += 1
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", type=Path)
    ap.add_argument("--several", action="store_true",
                    help="only the kernels with more than one signature; exit 1 if any")
    args = ap.parse_args(argv)
    folder = args.folder
    if folder is None:
        from slampilot import _jitcache

        if _jitcache.FOLDER is None:
            sys.exit("kernel_cache: the package has no cache folder of its own here "
                     "(NUMBA_CACHE_DIR is set, or the cache is not writable): name one")
        folder = Path(_jitcache.FOLDER)
    if not folder.is_dir():
        sys.exit(f"kernel_cache: {folder}: no such folder")
    counts = signatures(folder)
    shown = {k: n for k, n in counts.items() if n > 1 or not args.several}
    for k, n in sorted(shown.items()):
        print(f"{n:3d}  {k}")
    print(f"{len(counts)} kernels, {sum(counts.values())} signatures in {folder}"
          + (f"; {len(shown)} with more than one" if args.several else ""))
    return 1 if args.several and shown else 0


if __name__ == "__main__":
    sys.exit(main())
