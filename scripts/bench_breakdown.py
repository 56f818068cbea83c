"""Where the time of one `fvsolver run` goes, for this tree and (optionally) an older one.

    python scripts/bench_breakdown.py [--base DIR] [--grids 128x32,256x64] [--repeats 5]

DIR is a source tree of another version (e.g. `git archive <commit> | tar -x -C DIR`); both
trees run with this interpreter, one process per run, `output.figures = false`, the numba
cache warm (one run first, not counted), the trees' runs alternating. Parts: the interpreter
with the imports of the command line (`python -m fvsolver --version`), the full solver's own
wall time (the `full: ... steps` line of log.txt), and the rest of the process (case,
asymptotic solution, numba's cache load, netCDF and checkpoint writes, exit). Medians of
``--repeats``; also the peak memory of the whole process (its ru_maxrss). Prints a markdown
table.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


#: runs ``python -m fvsolver ARGS`` and reports the process's peak memory on its last line
WRAPPER = (
    "import resource, runpy, sys\n"
    "sys.argv = ['fvsolver'] + sys.argv[1:]\n"
    "try:\n"
    "    runpy.run_module('fvsolver', run_name='__main__')\n"
    "finally:\n"
    "    print('PEAK', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n")


def run(tree: Path, args: list[str]) -> tuple[float, float]:
    """(wall time [s], peak memory [MB]) of one process."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True,
                          text=True, env=env, cwd=tree)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{args}: exit {proc.returncode}: {proc.stderr[-300:]}")
    peak = float(re.findall(r"PEAK (\d+)", proc.stderr)[-1]) / 1024
    return wall, peak


def measure(trees: list[Path], ny: int, n: int, repeats: int) -> list[dict]:
    """The parts of a run for every tree, the trees' runs alternating (run k of every tree
    before run k + 1 of any), so that a change of the machine's load hits them alike."""
    sets = ["--set", f"grid.ny={ny}", "--set", f"grid.nsigma={n}",
            "--set", "output.figures=false", "--quiet"]
    version = [[] for _ in trees]
    whole = [[] for _ in trees]
    solver = [[] for _ in trees]
    peaks = [[] for _ in trees]
    for k in range(repeats + 1):
        for i, tree in enumerate(trees):
            if k:
                version[i].append(run(tree, ["--version"])[0])
            case = tree / "cases" / "parabola-29deg"
            with tempfile.TemporaryDirectory() as tmp:
                w, peak = run(tree, ["run", str(case), "--out", tmp, *sets])
                peaks[i].append(peak)
                log = (Path(tmp) / "log.txt").read_text()
                m = re.findall(r"full: \d+ steps on the final grid, max residual \S+, ([\d.]+) s",
                               log)
                if k:  # the first run warms the numba cache
                    whole[i].append(w)
                    solver[i].append(float(m[-1]))
    out = []
    for i in range(len(trees)):
        v, s, w = (statistics.median(x) for x in (version[i], solver[i], whole[i]))
        out.append({"version": v, "solver": s, "rest": w - v - s, "whole": w,
                    "peak_mb": max(peaks[i])})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", help="a source tree of another version")
    ap.add_argument("--grids", default="128x32,256x64")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    trees = [("this tree", ROOT)] + ([("base", Path(args.base).resolve())] if args.base else [])
    print("| tree | grid | imports + interpreter [s] | solver [s] | rest [s] | whole process "
          "[s] | peak memory [MB] |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for grid in args.grids.split(","):
        ny, n = (int(v) for v in grid.split("x"))
        for (name, _), r in zip(trees, measure([t for _, t in trees], ny, n, args.repeats),
                                strict=True):
            print(f"| {name} | {grid} | {r['version']:.2f} | {r['solver']:.2f} | "
                  f"{r['rest']:.2f} | {r['whole']:.2f} | {r['peak_mb']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
