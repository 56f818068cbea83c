"""SIGINT and SIGTERM as an exception (:class:`fvsolver.errors.Interrupted`), so that a run
saves its state on the way out: the steady and transient solvers write restart.nc, a DEM
run writes restart.stop. The wall-time limit the same way (SIGALRM:
:class:`fvsolver.errors.WallTimeExpired`, exit 3), wherever the run is: a Newton or Krylov
loop, a continuation, a time step (between two compiled kernels or library calls: a signal
is handled when the running C call returns)."""

from __future__ import annotations

import math
import signal
import threading
import time
from contextlib import contextmanager

from fvsolver.errors import Interrupted, WallTimeExpired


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


#: the solvers check the limit between steps and end there with their own message; the
#: alarm, this much later, ends a step that does not end (a factorisation, a Krylov solve)
GRACE_S = 5.0


@contextmanager
def wall_clock_limit(limit_s: float, started: float | None = None, grace_s: float = GRACE_S):
    """Within the block, raise WallTimeExpired once ``limit_s + grace_s`` seconds have
    passed since ``started`` (a time.perf_counter() value; default now). No limit (inf) or
    not the main thread (a sweep's worker): nothing."""
    if not math.isfinite(limit_s) or threading.current_thread() is not threading.main_thread():
        yield
        return
    now = time.perf_counter()
    left = limit_s + grace_s - (now - (now if started is None else started))

    def handler(signum, frame):
        raise WallTimeExpired(limit_s)

    previous = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, max(left, 1e-3))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
