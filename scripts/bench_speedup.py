"""The whole solver on the reference scene: a base tree against this one, per linear back-end.

    python scripts/bench_speedup.py BASE_TREE [--grids 128x32,256x64] [--repeats 3,2]
        [--out docs/linear-backends-solver.md]

BASE_TREE: a checkout of the package before the change (e.g. ``git archive`` of main). Each
(tree, back-end, grid) runs in a fresh process with its working directory and PYTHONPATH at
the tree: one warm-up solve at 16 x 4 (numba compilation), then ``repeats`` timed solves of
scripts/bench_reference.py's default variant (grid sequencing, exact half, JFNK steps
preconditioned by the last factorisation); the median is reported with the counts of the
last run. This tree runs once per back-end of fvsolver.linear.available_backends(); the base
tree with its own (SuperLU). The rounds alternate base and this tree.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, math, sys, time
import numpy as np
import fvsolver.full as full
from fvsolver.channel import Parabola
from fvsolver.rheology import make_rheology
ny, n, repeats, backend = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
if backend != "base":
    full.LINEAR_BACKEND = backend
rh = make_rheology({"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
                    "N1": 0.1, "N2": -0.1})
kw = dict(tol=1e-8, delta=1e-6)
full.solve_full(Parabola(), rh, math.radians(29), 0.09, ny=16, nsigma=4, **kw)
times = []
for _ in range(repeats):
    t = time.perf_counter()
    sol = full.solve_full(Parabola(), rh, math.radians(29), 0.09, ny=ny, nsigma=n, **kw)
    times.append(time.perf_counter() - t)
c = sol.counts
print(json.dumps({"times": times, "steps": sol.iterations, "residual": sol.residual,
                  "width": float(sol.y_right - sol.y_left), "jacobians": c.get("jacobians"),
                  "factorisations": c.get("factorisations"),
                  "gmres": c.get("krylov_iterations")}))
"""


def run(tree: Path, ny: int, n: int, repeats: int, backend: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", WORKER, str(ny), str(n), str(repeats),
                          backend], cwd=tree, env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="the base tree")
    ap.add_argument("--grids", default="128x32,256x64")
    ap.add_argument("--repeats", default="3,2", help="timed solves per grid, comma list")
    ap.add_argument("--rounds", type=int, default=1, help="processes per (tree, back-end)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from fvsolver import linear

    grids = [tuple(int(v) for v in g.split("x")) for g in args.grids.split(",")]
    repeats = [int(r) for r in args.repeats.split(",")]
    variants = [("base", Path(args.base).resolve(), "base")] + [
        ("this", ROOT, b) for b in linear.available_backends()]
    rows = []
    for (ny, n), rep in zip(grids, repeats):
        res = {v[2]: [] for v in variants}
        last = {}
        for _ in range(args.rounds):
            for _name, tree, backend in variants:
                r = run(tree, ny, n, rep, backend)
                res[backend] += r["times"]
                last[backend] = r
                print(ny, n, backend, r, flush=True)
        t_base = statistics.median(res["base"])
        for name, _tree, backend in variants:
            t = statistics.median(res[backend])
            r = last[backend]
            rows.append(f"| {ny} x {n} | {name} | {'SuperLU' if backend == 'base' else backend}"
                        f" | {t:.3f} | {t_base / t:.2f} | {r['steps']} | {r['jacobians']} | "
                        f"{r['factorisations']} | {r['gmres']} | {r['residual']:.1e} | "
                        f"{r['width']:.10f} |")
    threads = ", ".join(f"{k}={os.environ.get(k, 'unset')}"
                        for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"))
    text = "\n".join([
        "## The whole solver, before and after",
        "",
        f"Date: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC. Machine: 2-core shared VM "
        f"({platform.machine()}, Python {platform.python_version()}), {threads}. Command: "
        f"`python scripts/bench_speedup.py BASE --grids {args.grids} --repeats {args.repeats}"
        f" --rounds {args.rounds}` (BASE: the package before this change).",
        "",
        "Reference scene, default variant of scripts/bench_reference.py (grid sequence, exact "
        "half, JFNK steps preconditioned by the last factorisation), tolerance 1e-8. Wall: the "
        "median of all timed solves; counts of the final grid, last run.",
        "",
        "| grid | tree | back-end | wall s | speed-up | steps | Jacobians | factorisations | "
        "GMRES its | max residual | width y_r - y_l |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        *rows]) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
