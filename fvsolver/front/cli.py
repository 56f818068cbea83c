"""Command line: ``fvsolver run|asymptotic|compare|sweep|infer|check|diff|dem``."""

from __future__ import annotations

import logging
import math
import sys
from typing import TYPE_CHECKING

from fvsolver.errors import EXIT_INPUT, InputError, Interrupted, SolverError, WriteError
from fvsolver.front.arguments import build_parser
from fvsolver.front.invocation import invoked_as
from fvsolver.front.logs import FILE_ONLY, LEVELS, log_file, terminal
from fvsolver.version import __version__

if TYPE_CHECKING:
    from fvsolver.io.case import Case

# Only what parsing needs is imported here: `fvsolver --version` and `--help` load no solver
# module (tests/test_architecture.py); a command imports what it uses when it runs.

log = logging.getLogger(__name__)


def main(argv: list[str] | None = None) -> int:
    import shlex

    parser = build_parser()
    args = parser.parse_args(argv)
    command = "fvsolver " + shlex.join(sys.argv[1:] if argv is None else argv)
    with terminal(LEVELS[args.verbosity]), invoked_as(command):  # history: this command
        try:
            from fvsolver.laws import plugin_error

            if plugin_error() is not None:  # FVSOLVER_PLUGINS names what does not import
                raise plugin_error()
            return _dispatch(args)
        except InputError as exc:
            log.error("fvsolver: error: %s", exc)
            return exc.exit_code
        except SolverError as exc:
            log.error("fvsolver: solver error: %s", exc)
            return exc.exit_code
        except WriteError as exc:  # a full disk: one line; nothing written before is lost
            log.error("fvsolver: error: %s; %s", exc, _kept(exc))
            return exc.exit_code
        except Interrupted as exc:  # SIGINT / SIGTERM: one line, no traceback
            log.error("fvsolver: %s", exc)
            return exc.exit_code
        except OSError as exc:  # an output folder that cannot be made, a file not readable
            log.error("fvsolver: error: %s: %s", exc.filename or "", exc.strerror or exc)
            return EXIT_INPUT


def _dispatch(args) -> int:
    if args.command == "diff":
        from fvsolver.front.diff import main_diff

        return main_diff(args)
    if args.command == "infer":
        from fvsolver.inference.command import main_infer

        return main_infer(args)
    if args.command == "dem":
        from fvsolver.front.dem import main_dem

        return main_dem(args)
    if args.command == "sweep":
        from fvsolver.front.sweep import SweepError, sweep

        if args.workers < 1:
            raise InputError(f"--workers {args.workers}: must be >= 1", key="--workers")
        try:
            sweep(args.case_dir, args.vary, args.overrides, args.out, args.executor,
                  args.workers, args.scheduler, resume=args.resume)
        except SweepError as exc:
            log.error("fvsolver: %s", exc)
            return exc.exit_code
        except KeyboardInterrupt:  # before the first run started (validating the cases)
            log.error("fvsolver: sweep interrupted (Ctrl-C) before any run finished")
            return 130
        return 0
    from fvsolver.asymptotic.edge import check_line as edge_check_line
    from fvsolver.front.attributes import output_dir
    from fvsolver.front.preflight import preflight
    from fvsolver.front.signals import signals_raise
    from fvsolver.io.case import load_case
    from fvsolver.io.lock import output_lock
    from fvsolver.io.toml_writer import dump_toml

    case = load_case(args.case_dir, args.overrides)
    if args.command == "check":  # the result, on standard output
        print(dump_toml(case.resolved, header=f"resolved case {case.file}"))
        print(format_numbers(case))
        print(edge_check_line(case))  # the estimated end of the steady branch in Fr
        if case.channel.bounded:
            print(case.admissibility().summary())
        preflight(case, case.method in ("full", "transient"), warn=log.warning)
        return 0
    out = output_dir(case, args.out)
    try:
        with signals_raise(), output_lock(out, _command(args)), log_file(out / "log.txt"):
            try:
                return _solve(args, case, out)
            except SolverError as exc:
                log.error("solver error: %s", exc, extra=FILE_ONLY)  # main() says it
                raise
            except WriteError as exc:  # (log.txt may be on the full disk too)
                log.error("error: %s", exc, extra=FILE_ONLY)
                raise
    except InputError as exc:  # raised while solving: name the case file too
        if exc.file is None:
            exc.file = case.file
        raise


def _solve(args, case: Case, out) -> int:
    from fvsolver.front import methods
    from fvsolver.front.attributes import write_resolved
    from fvsolver.front.compare import run_compare
    from fvsolver.front.preflight import preflight

    log.info("fvsolver %s %s %s", __version__, args.command, case.file)
    write_resolved(case, out)
    if args.command == "compare":
        run_compare(case, out)
        return 0
    method = methods.of(case) if args.command == "run" else methods.REGISTRY["asymptotic"]
    preflight(case, method.full)  # what `check` refuses, before any output (run_full warns)
    if not method.full and case.channel.bounded and not case.admissibility().well_posed:
        log.warning("warning: the asymptotic solution uses only I0, but %s (the full solver "
                    "refuses these laws)", case.admissibility().reason())
    # `run` always writes the asymptotic solution too
    methods.run(case, out, method, resume=getattr(args, "resume", False))
    return 0


def _command(args) -> str:
    """The command line, for the output folder's lock file."""
    return " ".join(["fvsolver", args.command, str(getattr(args, "case_dir", ""))])


def _kept(exc: WriteError) -> str:
    """What a failed write left: the file named was not replaced, nor any earlier one."""
    from pathlib import Path

    path = Path(exc.path)
    restart = path.parent / "restart.nc"
    kept = f"{path.name} was not replaced and every file written before it is intact"
    if restart.is_file() and path.name != "restart.nc":
        kept += f"; the last saved state is in {restart} (resume with --resume)"
    elif path.name == "restart.nc" and path.is_file():
        kept += " (restart.nc holds the previous checkpoint; resume with --resume)"
    return kept


def format_numbers(case: Case) -> str:
    """The numbers ``check`` prints, one a line."""
    rows = []
    for key, value in case.numbers().items():
        rows.append(f"{key:>14} = {value:.8g}" if math.isfinite(value) else f"{key:>14} = {value}")
    rows.append(f"{'I0 roots':>14} : {case.steady.note}")
    rows.append(f"{'I_char':>14} : {case.I_char_note}")
    return "\n".join(rows)



def entry() -> None:  # console script
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


__all__ = ["main", "build_parser", "EXIT_INPUT"]
