"""method = "multigrid" against method = "full" through solve_full (grid sequence, the case's
columns), one process per entry: wall time, pseudo-time steps on the final grid, GMRES
iterations, peak memory (docs/projection.md section 6, docs/performance.md).

    PYTHONPATH=. python scripts/bench_newton_multigrid.py --grids 32x8,64x16,128x32,256x64
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def one(case, ny, n, method, out):
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import solve_full

    sets = [f"grid.ny={ny}", f"grid.nsigma={n}"]
    if method == "multigrid":
        sets.append("solver.method=multigrid")
    elif method == "full-superlu":
        sets.append("solver.linear=superlu")
    c = load_case(ROOT / "cases" / case, sets)
    settings = c.solver_settings()
    if method == "full-whole":  # the whole domain, as the multigrid solves it
        settings = settings.replace(symmetry=False, linear="superlu")
    args = (c.channel, c.rheology, c.theta, c.epsilon, c.froude)
    t0 = time.perf_counter()
    sol = solve_full(*args, ny=ny, nsigma=n, I_char=c.I_char, settings=settings)
    wall = time.perf_counter() - t0
    np.save(out, sol.x)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"wall_s": wall, "steps": sol.iterations, "size": int(sol.x.size),
                      "krylov": sol.counts.get("krylov_iterations"),
                      "builds": sol.counts.get("factorisations"), "rss_mb": rss}))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grids", default="32x8,64x16,128x32")
    ap.add_argument("--case", default="parabola-29deg")
    ap.add_argument("--methods", default="full,full-whole,multigrid")
    ap.add_argument("--one", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        case, ny, n, method, out = a.one
        one(case, int(ny), int(n), method, out)
        return
    print("| grid | unknowns | method | wall s | us / unknown | final-grid steps | GMRES its "
          "(final grid) | builds | peak RSS MB | max rel. difference to full |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for g in a.grids.split(","):
            ny, n = (int(v) for v in g.split("x"))
            xs = {}
            for m in a.methods.split(","):
                out = str(Path(tmp) / f"{m}-{g}.npy")
                p = subprocess.run([sys.executable, __file__, "--one", a.case, str(ny), str(n),
                                    m, out], capture_output=True, text=True)
                if p.returncode:
                    print(f"| {g} | | {m} | failed: {p.stderr.strip().splitlines()[-1][:200]} |")
                    continue
                r = json.loads(p.stdout.strip().splitlines()[-1])
                xs[m] = np.load(out)
                diff = ""
                if m != "full" and "full" in xs:
                    d = np.max(np.abs(xs[m] - xs["full"])) / np.max(np.abs(xs["full"]))
                    diff = f"{d:.1e}"
                print(f"| {g} | {r['size']} | {m} | {r['wall_s']:.2f} | "
                      f"{1e6 * r['wall_s'] / r['size']:.0f} | {r['steps']} | {r['krylov']} | "
                      f"{r['builds']} | {r['rss_mb']:.0f} | {diff} |", flush=True)


if __name__ == "__main__":
    main()
