"""fvsolver's messages through the standard :mod:`logging` module.

Every module logs to its own child of the ``"fvsolver"`` logger (``logging.getLogger(
__name__)``); nothing is configured on import, so a program or notebook using fvsolver sees
warnings only (Python's last-resort handler) until it configures logging itself. The command
line attaches two handlers for the length of a command:

- the terminal (:func:`terminal`): standard error as it is at each message, messages only,
  from INFO up (progress, "wrote FILE", warnings), DEBUG too with ``--verbose``, from
  WARNING up with ``--quiet``;
- ``log.txt`` in the output folder (:func:`log_file`): every message from DEBUG up, time-stamped.

Levels: DEBUG for what only ``log.txt`` needs (the steps of a short intermediate stage of the
full solver); INFO for progress and results; WARNING and ERROR as usual. A record logged with
``extra=FILE_ONLY`` never reaches the terminal (an error the command line reports itself);
one with ``extra={"log_file": False}`` never reaches log.txt (the terminal's heartbeat).
What a command produces as its result (``check``'s resolved case, ``infer``'s estimates) is
printed on standard output, not logged.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOGGER = logging.getLogger("fvsolver")
#: ``logger.error(msg, extra=FILE_ONLY)``: to log.txt, not to the terminal
FILE_ONLY = {"terminal": False}
#: terminal levels of ``--verbose``, the default and ``--quiet``
LEVELS = {"verbose": logging.DEBUG, "default": logging.INFO, "quiet": logging.WARNING}


#: progress lines on the terminal are wrapped to this width (log.txt keeps one line each)
WIDTH = 119


class WrappingFormatter(logging.Formatter):
    """The message, and for progress (below WARNING) each line longer than WIDTH wrapped at
    spaces with a 4-space indent. Warnings and errors stay whole: one line each, to copy."""

    def format(self, record):
        import textwrap

        text = super().format(record)
        if record.levelno >= logging.WARNING:
            return text
        out = []
        for line in text.splitlines() or [""]:
            if len(line) <= WIDTH:
                out.append(line)
                continue
            indent = " " * (len(line) - len(line.lstrip()))
            out.extend(textwrap.wrap(line, WIDTH, initial_indent="", subsequent_indent=indent
                                     + "    ", break_long_words=False,
                                     break_on_hyphens=False) or [line])
        return "\n".join(out)


class TerminalHandler(logging.StreamHandler):
    """Messages to ``sys.stderr`` as it is when each one is written (so a redirection made
    after the handler, e.g. by pytest's capsys, is honoured); progress wrapped to WIDTH."""

    def __init__(self, level: int):
        super().__init__()
        self.setLevel(level)
        self.setFormatter(WrappingFormatter("%(message)s"))
        self.addFilter(lambda record: getattr(record, "terminal", True))

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):  # StreamHandler.__init__ sets it; stderr is looked up instead
        pass


@contextmanager
def _attached(handler: logging.Handler) -> Iterator[logging.Handler]:
    level = LOGGER.level
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.DEBUG)  # the handlers choose what they show
    try:
        yield handler
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.setLevel(level)
        handler.close()


@contextmanager
def terminal(level: int = logging.INFO) -> Iterator[logging.Handler]:
    """Show fvsolver's messages from ``level`` up on standard error while the block runs."""
    with _attached(TerminalHandler(level)) as handler:
        yield handler


class LogFileHandler(logging.FileHandler):
    """``log.txt``: a write that fails (a full disk) stops the file quietly instead of
    printing logging's "--- Logging error ---" traceback at every message; ``error`` keeps
    the first failure, which :func:`log_file` raises as a WriteError when its block ends."""

    error: OSError | None = None

    def handleError(self, record):  # noqa: N802 (logging's name)
        import sys

        exc = sys.exc_info()[1]
        if isinstance(exc, OSError):
            self._stop(exc)
        else:
            super().handleError(record)

    def emit(self, record):
        if self.error is None:
            super().emit(record)

    def close(self):
        try:
            super().close()
        except OSError as exc:  # the last buffered lines could not be written
            self.error = self.error or exc

    def _stop(self, exc: OSError) -> None:
        self.error = self.error or exc
        stream, self.stream = self.stream, None
        try:
            if stream is not None:
                stream.close()
        except OSError:
            pass


@contextmanager
def log_file(path: Path) -> Iterator[logging.Handler]:
    """Append every message (DEBUG up, time-stamped) to ``path`` while the block runs.

    A failure to write ``path`` (a full disk) ends the block's success: when the block has
    raised nothing else, :class:`fvsolver.errors.WriteError` for ``path`` is raised.
    """
    from fvsolver.errors import WriteError

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handler = LogFileHandler(path, mode="a", encoding="utf-8")
    handler.setLevel(logging.DEBUG)
    handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%Y-%m-%d %H:%M:%S"))
    handler.addFilter(lambda record: getattr(record, "log_file", True))  # terminal-only lines
    with _attached(handler):
        yield handler
    if handler.error is not None:
        raise WriteError(path, handler.error)


@contextmanager
def terminal_silenced() -> Iterator[None]:
    """No fvsolver message on the terminal while the block runs (a sweep's runs: their
    messages are in their own log.txt, their outcome in the sweep's table)."""
    handlers = [h for h in LOGGER.handlers if isinstance(h, TerminalHandler)]
    levels = [h.level for h in handlers]
    for h in handlers:
        h.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for h, level in zip(handlers, levels):
            h.setLevel(level)

