"""Benchmark of the flat-bed column solver (the full solver's vertical operator).

Reports, for each number of cells: Newton iterations, wall time (median of several runs,
numba cache warm), and the max and L2 errors against the exact Bagnold profile; and the cold
start (compilation) time measured in a fresh process with an empty numba cache.

    .venv/bin/python scripts/bench_column.py [--out docs/performance.md]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime

import numpy as np

from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.column import exact_bagnold, solve_column

RHEOLOGY = {"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
            "N1": 0.1, "N2": -0.1}
THETA = math.radians(29.0)
COLD = """
import math, time
t0 = time.perf_counter()
from fvsolver.solvers.column import solve_column
from fvsolver.model.rheology import make_rheology
rh = make_rheology({rh!r})
th = math.radians(29.0)
solve_column(rh, th, rh.characteristic_inertial_number(th), 32)
print(time.perf_counter() - t0)
"""


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def cold_start() -> float:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", COLD.format(rh=RHEOLOGY)], env=env,
                             capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="append the table to this Markdown file")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    rh = make_rheology(RHEOLOGY)
    i_char = rh.characteristic_inertial_number(THETA)
    st = rh.steady_inertial_number(THETA)
    c = float(rh.C(st.I0))
    solve_column(rh, THETA, i_char, 8)  # compile / load the cache
    rows = []
    for n in (16, 32, 64, 128, 256, 512, 1024):
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            sol = solve_column(rh, THETA, i_char, n)
            times.append(time.perf_counter() - t0)
        err = sol.u - exact_bagnold(sol.z, st.I0 / i_char, c)
        rows.append((n, sol.iterations, statistics.median(times), np.abs(err).max(),
                     float(np.sqrt(np.mean(err**2))), sol.residual))
    cold = cold_start()
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "## Flat-bed column (Bagnold), `fvsolver.solvers.column.solve_column`",
        "",
        f"- date: {stamp}; machine: {machine()}",
        "- command: `.venv/bin/python scripts/bench_column.py --out docs/performance.md`",
        "- scene: theta = 29 deg, Jop glass beads, N1 = 0.1, N2 = -0.1, depth 1, delta = 0,"
        " tolerance 1e-12",
        f"- wall time: median of {args.repeat} runs, numba cache warm; cold start (import, "
        f"compile, first solve, empty cache, fresh process): **{cold:.1f} s**",
        "",
        "| cells | Newton iterations | wall time [ms] | max error | L2 error | order (max) |"
        " order (L2) | residual |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    prev = None
    for n, its, t, emax, el2, res in rows:
        o1 = o2 = ""
        if prev is not None:
            o1 = f"{math.log2(prev[0] / emax):.2f}"
            o2 = f"{math.log2(prev[1] / el2):.2f}"
        lines.append(f"| {n} | {its} | {1e3 * t:.2f} | {emax:.3e} | {el2:.3e} | {o1} | {o2} |"
                     f" {res:.1e} |")
        prev = (emax, el2)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "a", encoding="utf-8") as fh:
            fh.write("\n" + text)


if __name__ == "__main__":
    main()
