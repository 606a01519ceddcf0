"""What every benchmark script does when it is run: its ``main`` under one handler, so that a
failure to read or write a file, or a bad value that slampilot refuses, ends the script with a
one-line error and exit status 1 instead of a traceback (``python benchmarks/X.py`` puts this
folder on the import path)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, NoReturn

from slampilot.errors import SlampilotError
from slampilot.fileio import describe_os_error


def run_script(main: Callable[[], object]) -> NoReturn:
    """Exit with ``main()``'s status when it returns an int (anything else, such as the results
    some scripts return for their callers: 0); an ``OSError`` or a ``SlampilotError`` exits with
    status 1 and one line on stderr, naming the script and, for an OS error, the file."""
    prog = Path(sys.argv[0]).name
    try:
        status = main()
    except SlampilotError as exc:
        sys.exit(f"{prog}: {exc}")
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        sys.exit(f"{prog}: {where}{describe_os_error(exc)}")
    sys.exit(status if isinstance(status, int) else 0)


def child_failed(script: str, exc, what: str) -> NoReturn:
    """Exit with one line for a child process that ran past its time
    (``subprocess.TimeoutExpired``) or failed (``subprocess.CalledProcessError``: its last line
    of stderr, or its status); ``what`` names the child (``"slampilot reproduce"``)."""
    import subprocess

    if isinstance(exc, subprocess.TimeoutExpired):
        sys.exit(f"{script}: {what} took more than {exc.timeout:.0f} s")
    detail = (exc.stderr or "").strip().splitlines()
    sys.exit(f"{script}: {what} failed: "
             f"{detail[-1] if detail else 'exit status ' + str(exc.returncode)}")
