"""SIGINT and SIGTERM as an exception (:class:`fvsolver.errors.Interrupted`), so that a run
saves its state on the way out: the steady and transient solvers write restart.nc, a DEM
run writes restart.stop."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

from fvsolver.errors import Interrupted


@contextmanager
def signals_raise():
    """Within the block, SIGINT and SIGTERM raise Interrupted (in the main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
