"""The whole run's ETA and the heartbeat of a silent terminal (docs/guide.md, "Progress").

:class:`RunEstimate` foresees the rest of a full run from the stage sizes: the grid
sequence halves ny and nsigma from the final grid down, so a stage ``level of levels`` on
``ny x nsigma`` names every grid still to come (ny 2^k x nsigma 2^k). A solve on N unknowns
(N = 4 nsigma ny - nsigma + 2) is taken to cost ``k N`` seconds, ``k`` the cost per unknown
measured as the run goes: the wall time of the last finished stage over its N. The run's
first solve is not measured: it holds the one-off costs (loading or compiling the kernels,
1.5 s of the 1.85 s of a 16 x 4 grid). The ETA of the run is the current stage's remainder
(from its residual's fall when it falls at a useful rate, else its modelled cost less its
elapsed time) plus the modelled cost of every grid to come. A continuation point on the
final grid foresees one more final solve (how many points a path takes is not known in
advance). Until a second stage has ended no run ETA is given (a stage's own ETA is).

:class:`Heartbeat` says what is running when nothing has been said for ``quiet_s`` (2 s) on
a terminal (one long factorisation or Jacobian, the first run's compile), and into log.txt
at most every ``file_every_s`` (30 s) of silence. The clock and the output are injected, so
tests drive it step by step; :func:`heartbeat` runs it on a timer thread for a command.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from fvsolver.io.resources import full_unknowns

log = logging.getLogger(__name__)

#: a heartbeat after this long without a line on the terminal
QUIET_S = 2.0
#: ... and into log.txt after this long without one there
FILE_EVERY_S = 30.0
#: ``log.info(msg, extra=TERMINAL_ONLY)``: to the terminal, not to log.txt
TERMINAL_ONLY = {"log_file": False}


def cost_units(ny: int, nsigma: int) -> float:
    """The unknowns N of a grid: what the measured cost per unknown ``k`` multiplies."""
    return float(full_unknowns(ny, nsigma))


def grids_to_come(label) -> list[tuple[int, int]]:
    """The grids (ny, nsigma) a run solves after the stage ``label`` (a Stage of the grid
    sequence: ny, nsigma, level, levels, kind), in order; [] for anything else."""
    try:
        ny, nsigma, level, levels = label.ny, label.nsigma, label.level, label.levels
    except AttributeError:
        return []
    later = [(ny * 2**j, nsigma * 2**j) for j in range(1, levels - level + 1)]
    if getattr(label, "kind", "final") == "continuation":
        later.append((ny, nsigma))  # the case's own point on the final grid, at least
    return later


class RunEstimate:
    """The rest of a full run, in seconds (see the module's text)."""

    def __init__(self):
        self.last_k: float | None = None
        self.finished = 0  # stages finished (the first is not measured)
        self.label = None
        self.units = 0.0
        self.t_stage = 0.0

    @property
    def k(self) -> float | None:
        """Seconds per unknown, measured on the last finished stage but the run's first
        (None before): the latest is the nearest in size to what comes."""
        return self.last_k

    def start(self, label, now: float) -> None:
        self.label, self.t_stage = label, now
        self.units = cost_units(label.ny, label.nsigma) if hasattr(label, "ny") else 0.0

    def finish(self, now: float) -> None:
        """The current stage converged at ``now``: its time measures ``k`` (the label stays,
        naming the grids to come, until the next stage starts)."""
        if self.units > 0:
            if self.finished:
                self.last_k = max(now - self.t_stage, 0.0) / self.units
            self.finished += 1
        self.units = 0.0

    def future_s(self) -> float | None:
        """The modelled cost of the grids after the current stage."""
        k = self.k
        if k is None or self.label is None:
            return None
        return k * sum(cost_units(ny, n) for ny, n in grids_to_come(self.label))

    def remaining_s(self, now: float, stage_left_s: float | None = None) -> float | None:
        """The run's ETA: ``stage_left_s`` (the current stage's own ETA) or the stage's
        modelled cost less its elapsed time, plus the grids to come; None when nothing is
        measured yet."""
        future = self.future_s()
        if future is None:
            return None
        if stage_left_s is None:
            stage_left_s = max(self.k * self.units - (now - self.t_stage), 0.0)
        return stage_left_s + future


def duration(seconds: float) -> str:
    """3.2 s, 42 s, 7 min 5 s, 1 h 02 min."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 60:
        return f"{seconds:.0f} s"
    m, s = divmod(int(round(seconds)), 60)
    if m < 60:
        return f"{m} min {s:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


class Heartbeat:
    """A line when the terminal (``tty``) or log.txt has been silent too long.

    ``what()`` names what is running; ``say(msg, to_file)`` writes the line (to the terminal
    only when ``to_file`` is False). :meth:`heard` records a line said by anyone; at
    :meth:`beat` time the silences are measured on ``clock``. The line names what runs and
    how long since the last line that was not a heartbeat."""

    def __init__(self, what: Callable[[], str], say: Callable[[str, bool], None],
                 clock: Callable[[], float] = time.monotonic, tty: bool = True,
                 quiet_s: float = QUIET_S, file_every_s: float = FILE_EVERY_S):
        self.what, self.say, self.clock, self.tty = what, say, clock, tty
        self.quiet_s, self.file_every_s = quiet_s, file_every_s
        now = clock()
        self.t_terminal = self.t_file = self.t_line = now

    def heard(self, to_terminal: bool = True, to_file: bool = True) -> None:
        """A line was said (not a heartbeat): to the terminal, to log.txt or both."""
        now = self.clock()
        self.t_line = now
        if to_terminal:
            self.t_terminal = now
        if to_file:
            self.t_file = now

    def beat(self) -> str | None:
        """Say a line if a silence is long enough; the line said, or None."""
        now = self.clock()
        terminal = self.tty and now - self.t_terminal >= self.quiet_s
        to_file = now - self.t_file >= self.file_every_s
        if not (terminal or to_file):
            return None
        msg = f"  ... {self.what()}: working ({duration(now - self.t_line)})"
        if len(msg) > 119:
            msg = msg[:116] + "..."
        self.say(msg, to_file)
        self.t_terminal = now  # (a line for the file shows on the terminal too)
        if to_file:
            self.t_file = now
        return msg


class Listener(logging.Handler):
    """Tells the heartbeat of every fvsolver line: log.txt has them all, the terminal those
at INFO and up (its default level)."""

    def __init__(self, beat: Heartbeat):
        super().__init__(logging.DEBUG)
        self.heart = beat

    def emit(self, record):
        if record.getMessage().startswith("  ... "):
            return  # the heartbeat's own line
        self.heart.heard(to_terminal=record.levelno >= logging.INFO
                         and getattr(record, "terminal", True),
                         to_file=getattr(record, "log_file", True))


@contextmanager
def heartbeat(what: Callable[[], str], interval_s: float = 0.5) -> Iterator[Heartbeat]:
    """Run a :class:`Heartbeat` on a daemon timer thread while the block runs (terminal
    lines only when standard error is a terminal)."""
    tty = bool(getattr(sys.stderr, "isatty", lambda: False)())

    def say(msg: str, to_file: bool) -> None:
        log.info(msg, extra={} if to_file else TERMINAL_ONLY)

    beat = Heartbeat(what, say, tty=tty)
    listener = Listener(beat)
    root = logging.getLogger("fvsolver")
    root.addHandler(listener)
    stop = threading.Event()

    def loop():
        while not stop.wait(interval_s):
            beat.beat()

    thread = threading.Thread(target=loop, name="fvsolver-heartbeat", daemon=True)
    thread.start()
    try:
        yield beat
    finally:
        stop.set()
        thread.join(timeout=2 * interval_s)
        root.removeHandler(listener)
