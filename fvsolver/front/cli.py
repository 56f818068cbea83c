"""Command line: ``fvsolver run|asymptotic|compare|sweep|infer|check|diff|dem``."""

from __future__ import annotations

import argparse
import logging
import math
import sys

from fvsolver.asymptotic.edge import check_line as edge_check_line
from fvsolver.errors import EXIT_INPUT, InputError, Interrupted, SolverError, WriteError
from fvsolver.front import methods
from fvsolver.front.attributes import invoked_as, output_dir, write_resolved
from fvsolver.front.compare import run_compare
from fvsolver.front.logs import FILE_ONLY, LEVELS, log_file, terminal
from fvsolver.front.preflight import preflight
from fvsolver.front.signals import signals_raise
from fvsolver.io.case import Case, load_case
from fvsolver.io.lock import output_lock
from fvsolver.io.toml_writer import dump_toml
from fvsolver.version import __version__

log = logging.getLogger(__name__)


def _case_args(p: argparse.ArgumentParser, out: bool = True) -> None:
    p.add_argument("case_dir", metavar="CASE_DIR", help="directory holding case.toml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case value, e.g. --set grid.ny=64 (value parsed as TOML)")
    if out:
        p.add_argument("--out", metavar="DIR", help="output folder (default CASE_DIR/output)")


def _verbosity() -> argparse.ArgumentParser:
    """``--verbose`` / ``--quiet``, on every command."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("messages").add_mutually_exclusive_group()
    g.add_argument("--verbose", "-v", dest="verbosity", action="store_const", const="verbose",
                   default="default", help="every message on the terminal (log.txt has them "
                                           "all anyway)")
    g.add_argument("--quiet", "-q", dest="verbosity", action="store_const", const="quiet",
                   help="no progress on the terminal, only warnings and errors")
    return p


EXIT_CODES = """exit codes:
  0    success
  1    fvsolver diff: a difference beyond the tolerance
  2    invalid input: the message names the file, the key, the value and what is allowed
  3    no result: no steady state, a stall, max_iterations or max_wall_time_s (the last
       good state is in OUT/restart.nc: --resume), a DEM run that stopped, a DEM that is
       not steady or has no admissible law set
  130, 143  interrupted by SIGINT or SIGTERM (the current state saved)"""

EXAMPLES = {
    "top": """examples:
  fvsolver check cases/parabola-29deg                 # validate; print the case resolved
  fvsolver run cases/parabola-29deg --out out         # solve: asymptotic.nc, solution.nc
  fvsolver run cases/parabola-29deg --set grid.ny=64 --set flow.froude=2
  fvsolver compare cases/parabola-29deg               # both solvers and their difference
  fvsolver diff ref/solution.nc out/solution.nc       # the largest differences
  fvsolver COMMAND --help                             # a command's options""",
    "run": """examples:
  fvsolver run cases/parabola-29deg
  fvsolver run cases/parabola-29deg --set solver.method=transient --set flow.t_end=50
  fvsolver run cases/parabola-29deg --out out --resume   # after exit 3 or a signal""",
    "check": """examples:
  fvsolver check cases/parabola-29deg
  fvsolver check cases/parabola-29deg --set solver.method=full --set flow.theta_deg=31""",
    "compare": """examples:
  fvsolver compare cases/parabola-29deg --out out   # solution.nc, asymptotic.nc, difference.nc""",
}


def _sub(sub, name: str, summary: str, description: str, common, examples: str = ""):
    """A sub-command whose --help has a description, examples and the exit codes."""
    import textwrap

    return sub.add_parser(name, help=summary, description=textwrap.fill(description, 79),
                          parents=common,
                          epilog="\n\n".join(t for t in (examples, EXIT_CODES) if t),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fvsolver",
        description="Steady dense granular flow in a channel with a second-order mu(I) "
                    "rheology: shallow asymptotics and full solver.",
        epilog=EXAMPLES["top"] + "\n\n" + EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"fvsolver {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    common = [_verbosity()]

    p = _sub(sub, "run", "solve with [solver].method; also writes asymptotic.nc",
             "Solve the case with its [solver] method (full: the steady full solver, any "
             "linear method; transient: in time; asymptotic) into OUT: asymptotic.nc always, "
             "solution.nc (or transient.nc), restart.nc checkpoints, figures, log.txt.",
             common, EXAMPLES["run"])
    _case_args(p)
    p.add_argument("--resume", action="store_true", help="continue from OUT/restart.nc")

    p = sub.add_parser("asymptotic", help="write the section-4 asymptotic solution only",
                       parents=common)
    _case_args(p)

    p = _sub(sub, "compare", "run both solvers and write their differences",
             "The full and the asymptotic solutions of the case and difference.nc (full "
             "minus asymptotic at equal (xi, sigma)); with a dem.nc in OUT, "
             "dem_difference.nc too.", common, EXAMPLES["compare"])
    _case_args(p)

    p = sub.add_parser("sweep", help="run a case over the product of --vary values",
                       parents=common)
    _case_args(p)
    p.add_argument("--vary", action="append", default=[], required=True,
                   metavar="KEY=V1,V2,...", help="a case key and its values (TOML)")
    p.add_argument("--executor", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (default: local)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="parallel runs (local processes or Dask workers)")
    p.add_argument("--resume", action="store_true",
                   help="keep the runs already ok in OUT/sweep/sweep.csv (same varied values); "
                        "run only the failed and missing ones")

    p = _sub(sub, "check", "validate a case; print it resolved and its numbers",
             "Validate the case as run would (the same refusals, exit 2), then print it "
             "resolved (every default filled in), its numbers (I0, C, r, Fr, ...), the "
             "estimated end of its steady branch and whether the laws are admissible.",
             common, EXAMPLES["check"])
    _case_args(p, out=False)

    p = sub.add_parser("infer", help="infer I, mu1 and N2 from measured surface profiles",
                       parents=common)
    from fvsolver.inference.command import add_arguments  # local: keeps `check` start-up light

    add_arguments(p)

    p = _sub(sub, "diff", "the largest differences between two files fvsolver wrote "
                          "(exit 1 beyond the tolerance)",
             "Compare file B with the reference A (two .nc files fvsolver wrote, on the "
             "same or other grids, or two infer JSON files): per variable the largest "
             "absolute and relative difference and where; exit 1 where one exceeds "
             "atol + rtol max|A|.", common,
             "examples:\n  fvsolver diff ref/solution.nc out/solution.nc --rtol 1e-6\n"
             "  fvsolver diff ref/solution.nc out/solution.nc --vars u s")
    from fvsolver.front.diff import add_arguments as diff_arguments

    diff_arguments(p)

    p = sub.add_parser("dem", help="the case's grain-scale scene (LAMMPS): write, run, "
                       "coarse-grain into dem.nc, fit laws", parents=common)
    from fvsolver.front.dem import add_arguments as dem_arguments

    dem_arguments(p)
    return parser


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
