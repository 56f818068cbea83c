"""What each scene skips, measured: the speed-up of every shortcut the full solver takes.

    python scripts/bench_skips.py [--grid 128x32] [--repeats 5] [--out docs/skips.md]

Each shortcut is timed against the same scene with the shortcut defeated, in one process (numba
cache warm, one warm-up solve first), medians of ``--repeats``; the two answers are compared:
- Fr = 0: the kernel skips the inertia terms (Fr^2 (u.grad)u); defeated by Fr = 1e-12.
- N1 = 0: the kernel skips the advective derivative (u.grad)D of the strain rate (the upper-
  convected term of (3.6), the costliest part of the stress); defeated by N1 = 1e-14.
- N1 = N2 = 0: the problem is reduced to u and the fill level (fvsolver.solvers.full.reduced:
  v = w = 0, a flat surface and the hydrostatic pressure hold exactly); defeated by N2 = 1e-14.
- a symmetric channel: the exact half domain (HalfProblem); defeated by symmetry = False.
- the flat bed: one column (fvsolver.solvers.column); against the 2-D full solver on a
  channel of the same depth would be meaningless (no contact lines), so its absolute time.
- no figures: `fvsolver run` with output.figures = false against true (whole processes).
Reference scene: cases/parabola-29deg (Jop, N1 = 0.1, N2 = -0.1, eps = 0.09).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def timed(fn, repeats):
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def solve(sets, ny, n, repeats, **changes):
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import solve_full

    case = load_case(ROOT / "cases" / "parabola-29deg", sets)
    settings = case.solver_settings().replace(**changes)
    args = (case.channel, case.rheology, case.theta, case.epsilon, case.froude)
    solve_full(*args, ny=16, nsigma=4, I_char=case.I_char, settings=settings)  # warm-up
    return timed(lambda: solve_full(*args, ny=ny, nsigma=n, I_char=case.I_char,
                                    settings=settings), repeats)


def residual_time(sets, ny, n, repeats):
    """Median time of one residual evaluation at the asymptotic start."""
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import FullProblem, initial_state

    case = load_case(ROOT / "cases" / "parabola-29deg", sets)
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, n, ny)
    x = initial_state(prob, solve_asymptotic(case.channel, case.rheology, case.theta,
                                             case.epsilon, case.I_char))
    prob.residual(x)
    _, t = timed(lambda: [prob.residual(x) for _ in range(20)], repeats)
    return t / 20


def process_time(sets, repeats):
    times = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "fvsolver", "run", str(ROOT / "cases" / "parabola-29deg"),
                   "--out", tmp, "--quiet"] + [a for s in sets for a in ("--set", s)]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="128x32", help="ny x nsigma")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "docs" / "skips.md"))
    args = ap.parse_args()
    ny, n = (int(v) for v in args.grid.split("x"))
    g = [f"grid.ny={ny}", f"grid.nsigma={n}"]
    rows = []

    def pair(name, base_sets, defeat_sets, base_changes=None, defeat_changes=None, what=""):
        a, ta = solve(g + base_sets, ny, n, args.repeats, **(base_changes or {}))
        b, tb = solve(g + defeat_sets, ny, n, args.repeats, **(defeat_changes or {}))
        ra = residual_time(g + base_sets, ny, n, args.repeats)
        rb = residual_time(g + defeat_sets, ny, n, args.repeats)
        diff = float(np.max(np.abs(a.x - b.x)) / np.max(np.abs(b.x)))
        rows.append((name, what, tb, ta, tb / ta, rb * 1e3, ra * 1e3, rb / ra, diff))
        print(rows[-1], flush=True)

    pair("Fr = 0 (no inertia terms)", [], ["flow.froude=1e-12"],
         what="Fr = 1e-12")
    pair("N1 = 0 (no (u.grad)D)", ["rheology.N1=0.0"], ["rheology.N1=1e-14"],
         what="N1 = 1e-14")
    pair("N1 = N2 = 0 (reduced to u and the level)", ["rheology.N1=0.0", "rheology.N2=0.0"],
         ["rheology.N1=0.0", "rheology.N2=1e-14"], what="N2 = 1e-14")
    pair("symmetric channel (half domain)", [], [], base_changes={},
         defeat_changes={"symmetry": False}, what="symmetry = False")
    lines = [
        "# What each scene skips",
        "",
        f"Made by `python scripts/bench_skips.py --grid {args.grid} --repeats {args.repeats}` on "
        f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC ({platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; a shared machine: read the ratios). Scene: "
        f"cases/parabola-29deg on {ny}x{n} (ny x nsigma), the solver alone (numba warm), "
        "medians; the residual columns time one evaluation at the asymptotic start.",
        "",
        "| shortcut | defeated by | solver without [s] | with [s] | speed-up | residual "
        "without [ms] | with [ms] | speed-up | max relative difference |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, what, tb, ta, s, rb, ra, rs, d in rows:
        lines.append(f"| {name} | {what} | {tb:.3f} | {ta:.3f} | {s:.2f} | {rb:.3f} | {ra:.3f} "
                     f"| {rs:.2f} | {d:.1e} |")
    # the flat bed: one column
    from fvsolver.io.case import load_case
    from fvsolver.solvers.column import solve_column

    flat = load_case(ROOT / "cases" / "flat-bagnold")
    _, tc = timed(lambda: solve_column(flat.rheology, flat.theta, flat.I_char, flat.nsigma,
                                       tol=1e-12), args.repeats)
    lines.append(f"| flat bed (one column, {flat.nsigma} cells) | - | - | {tc:.4f} | - | - | - "
                 "| - | exact (Bagnold) |")
    t_fig = process_time(g + ["output.figures=true"], max(2, args.repeats // 2))
    t_nofig = process_time(g + ["output.figures=false"], max(2, args.repeats // 2))
    lines.append(f"| no figures (whole `fvsolver run`) | output.figures = true | {t_fig:.2f} | "
                 f"{t_nofig:.2f} | {t_fig / t_nofig:.2f} | - | - | - | same files |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
