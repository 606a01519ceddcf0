"""A FIFO's readers released: the tool of the tests that hand a named pipe to a reader."""

from __future__ import annotations

import os
import threading
import time


def release_blocked_readers(fifo, seconds: float = 3.0) -> None:
    """For ``seconds``, let any reader blocked on ``fifo`` see end of file (so that code which
    waits on a FIFO fails this test instead of hanging it)."""

    def run():
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:
                time.sleep(0.01)
                continue
            os.close(fd)

    threading.Thread(target=run, daemon=True).start()
