"""The command line's parser: every command's arguments, descriptions, examples and exit
codes, importing nothing of the solver, so that ``fvsolver --version`` and ``--help`` start
in a few tens of milliseconds (the commands import what they use when they run)."""

from __future__ import annotations

import argparse

from fvsolver.inference.keys import FILE_KEYS, UNITS
from fvsolver.version import __version__

#: `fvsolver diff`'s defaults, and the names it always leaves out (wall times, iteration
#: counts, residuals)
RTOL, ATOL = 1e-6, 0.0
VOLATILE = ("wall_time_s", "iterations", "iteration", "residual", "residual_*", "*_seconds",
            "*_time_s")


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
    add_infer_arguments(p)

    p = _sub(sub, "diff", "the largest differences between two files fvsolver wrote "
                          "(exit 1 beyond the tolerance)",
             "Compare file B with the reference A (two .nc files fvsolver wrote, on the "
             "same or other grids, or two infer JSON files): per variable the largest "
             "absolute and relative difference and where; exit 1 where one exceeds "
             "atol + rtol max|A|.", common,
             "examples:\n  fvsolver diff ref/solution.nc out/solution.nc --rtol 1e-6\n"
             "  fvsolver diff ref/solution.nc out/solution.nc --vars u s")
    add_diff_arguments(p)

    p = sub.add_parser("dem", help="the case's grain-scale scene (LAMMPS): write, run, "
                       "coarse-grain into dem.nc, fit laws", parents=common)
    add_dem_arguments(p)
    return parser


def add_diff_arguments(p) -> None:
    p.add_argument("file_a", metavar="A", help="the reference file (.nc, or .json of infer)")
    p.add_argument("file_b", metavar="B", help="the file compared with it")
    p.add_argument("--rtol", type=float, default=RTOL,
                   help=f"relative tolerance, against max|A| of each variable (default {RTOL})")
    p.add_argument("--atol", type=float, default=ATOL,
                   help=f"absolute tolerance (default {ATOL})")
    p.add_argument("--vars", nargs="+", metavar="NAME",
                   help="compare only these variables or attributes (each must be in both)")
    p.add_argument("--ignore", nargs="+", default=[], metavar="NAME",
                   help="leave out these names or patterns too (always left out: "
                        f"{', '.join(VOLATILE)})")
    p.add_argument("--tol", action="append", default=[], metavar="NAME=RTOL[,ATOL]",
                   help="a tolerance of its own for one quantity, e.g. --tol v=1e-4,1e-9")


def add_infer_arguments(p) -> None:
    p.description = (
        "Infer the inertial number I, the friction mu1 = C tan(theta) and the second normal "
        "stress difference N2 from measured profiles (paper section 6). Each PROFILE is a CSV "
        "with columns y,s,b (flow surface and empty-channel base at the same y); lines "
        "starting with # are comments. A comment line '# key = value' with key one of "
        f"{', '.join(FILE_KEYS)} sets that value for its file: command-line values are the "
        "defaults, file values override them.")
    p.add_argument("profiles", nargs="+", metavar="PROFILE",
                   help="CSV files or folders of *.csv files")
    g = p.add_argument_group("run parameters (defaults for every file; a '# key = value' "
                             "line in a file overrides them)")
    g.add_argument("--theta-deg", dest="theta_deg", type=float, metavar="X",
                   help="slope angle in degrees (required, here or per file)")
    g.add_argument("--flux-kg-s", dest="flux_kg_s", type=float, metavar="Q",
                   help="mass flux in kg/s (required, here or per file)")
    g.add_argument("--grain-diameter-m", dest="grain_diameter_m", type=float, metavar="D",
                   help="grain diameter in m (required, here or per file)")
    g.add_argument("--particle-density-kg-m3", dest="particle_density_kg_m3", type=float,
                   metavar="RHO", help="particle density in kg/m^3 (required, here or per file)")
    g.add_argument("--volume-fraction", dest="volume_fraction", type=float, metavar="PHI",
                   help="solid volume fraction in (0, 1] (required, here or per file)")
    g.add_argument("--gravity-m-s2", dest="gravity_m_s2", type=float, metavar="G",
                   help="gravity in m/s^2 (default 9.81)")
    g.add_argument("--units", choices=tuple(UNITS), default=None,
                   help="units of y, s, b in the files (default m)")
    p.add_argument("--N1", dest="N1", type=float, metavar="VALUE",
                   help="first normal stress difference: C = 1 + (N1 - N2)/3 is then solved "
                        "with N2; without it C = 1 as in the paper")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N",
                   help="parametric bootstrap samples for the uncertainties (default 200; "
                        "0: linearised fit covariances)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="random seed of the bootstrap (default 0)")
    p.add_argument("--full-model", dest="full_model", metavar="RHEOLOGY.toml",
                   help="also fit N2 through the full solver at the measured eps and Fr: a "
                        "TOML file (a case file, or one holding [rheology]) giving mu1 and N1")
    p.add_argument("--fit-area", dest="fit_area", action="store_true",
                   help="with --full-model: fit the cross-section area too (area control) "
                        "instead of imposing the measured flux")
    p.add_argument("--full-grid", dest="full_grid", default="48x12", metavar="NYxNSIGMA",
                   help="with --full-model: the full solves' grid, columns x cells per column "
                        "(default 48x12; clustered toward the contact lines as a case's)")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: ./inference, in the current folder)")


def add_dem_arguments(p) -> None:
    p.add_argument("case_dir", metavar="CASE_DIR", help="directory holding case.toml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case value, e.g. --set dem.duration_s=1.0")
    p.add_argument("--out", metavar="DIR", help="output folder (default CASE_DIR/output); "
                   "the scene goes to DIR/dem, dem.nc and rheology-dem.toml to DIR")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--run", action="store_true", help="write the scene and run it "
                   "(lammps Python module; pip install 'fvsolver[dem]')")
    g.add_argument("--resume", action="store_true",
                   help="continue a run that stopped from its newest restart file")
    g.add_argument("--script-only", action="store_true",
                   help="write the scene and an mpirun script only (the default)")
    g.add_argument("--coarse-grain", nargs="+", metavar="DUMP",
                   help="coarse-grain these LAMMPS text dumps into dem.nc and fit laws")
    g.add_argument("--compare", action="store_true",
                   help="the full and the asymptotic solutions with the laws fitted to the "
                        "grains (OUT/rheology-dem.toml) at the DEM's area and Froude number, "
                        "against OUT/dem.nc: OUT/dem-compare/dem_difference.nc")
    p.add_argument("--ranks", type=int, default=1, metavar="N",
                   help="MPI ranks of the run and of the script (default 1)")
    p.add_argument("--width", type=float, metavar="D",
                   help="coarse-graining kernel width in grain diameters (default 1)")
    p.add_argument("--window", type=float, metavar="SECONDS",
                   help="time window of the block averages (default [dem] window_s, else "
                        "four autocorrelation times; 0: one window)")
    p.add_argument("--from", dest="t_from", type=float, metavar="SECONDS",
                   help="coarse-grain only the dumps from this time on (the steady part; "
                        "the step in each dump's name times the case's dt)")
    p.add_argument("--unsteady-ok", action="store_true",
                   help="fit laws even where the steadiness gate finds a drift")
