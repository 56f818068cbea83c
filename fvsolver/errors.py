"""Errors that the command line turns into exit codes."""

from __future__ import annotations

EXIT_INPUT = 2
EXIT_SOLVER = 3


class InputError(ValueError):
    """Invalid input: a case file, a command-line value or a data file (exit code 2).

    ``str(err)`` reads ``FILE: KEY: MESSAGE``; the message gives the value and what is
    allowed. ``file`` may be filled in later by whoever knows it (the case loader).
    """

    exit_code = EXIT_INPUT

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.key = key

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.key) if p]
        return ": ".join([*parts, self.message])


class PhysicsError(InputError):
    """A well-formed case with no steady uniform flow (still an input error, exit 2)."""


class SolverError(RuntimeError):
    """The solver did not reach a steady state or diverged (exit code 3)."""

    exit_code = EXIT_SOLVER

    def __init__(self, message: str, *, solution=None):
        super().__init__(message)
        #: the last good state, when the solver has one (written to restart.nc)
        self.solution = solution


class WriteError(Exception):
    """An output file could not be written (a full disk, a quota, a file-size limit, a
    read-only or vanished folder): exit code 3, like a solver that stops, because the run
    ended without its result. Every write is atomic (temporary file, then rename), so the
    file named was not replaced and every file written before it is intact.

    Not a RuntimeError or an OSError, so that no solver's ``except RuntimeError`` (a
    singular factorisation) and no ``except OSError`` (an unreadable input) takes it.
    """

    exit_code = EXIT_SOLVER

    def __init__(self, path, reason: BaseException | str):
        import errno as _errno

        self.path = str(path)
        if isinstance(reason, OSError) and reason.errno is not None:
            code = _errno.errorcode.get(reason.errno, str(reason.errno))
            why = f"{reason.strerror or reason} ({code})"
        else:
            why = str(reason)
        self.reason = why
        super().__init__(f"could not write {self.path}: {why}")


class Interrupted(BaseException):
    """SIGINT or SIGTERM during a run (exit code 128 + the signal number: 130, 143).

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` in the solver
    swallows it; the run writes a checkpoint of its current state on the way out.
    """

    def __init__(self, signum: int, message: str = ""):
        import signal

        super().__init__(message)
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        self.message = message

    def __str__(self) -> str:
        return self.message or f"interrupted by {self.name}"


class WallTimeExpired(Interrupted):
    """``[solver] max_wall_time_s`` reached, wherever the run is (SIGALRM,
    :func:`fvsolver.front.signals.wall_clock_limit`): the state is saved as on SIGTERM, and
    the exit code is the solver's (3)."""

    def __init__(self, limit_s: float):
        import signal

        super().__init__(signal.SIGALRM)
        self.name = f"the wall-time limit (solver.max_wall_time_s = {limit_s:g} s)"
        self.exit_code = EXIT_SOLVER
