"""method = "projection" (the pressure-correction sweep as GMRES preconditioner) against the
coupled solver (sparse LU, method = "full" without the grid sequence): time, outer steps,
inner (GMRES) iterations, builds, the cost of one sweep, peak memory, and the difference of
the two states. One process per entry.

    PYTHONPATH=. python scripts/bench_projection_scheme.py [--grids 32x8,64x16,128x32,256x64]
                                                           [--scene reference]

Grids are ny x nsigma; the start is the asymptotic state, tol = 1e-8 (max |R|); each process
first solves 16 x 4 with the same method, untimed (numba loads, first calls).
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

ROOT = Path(__file__).resolve().parents[1]


def one(method: str, ny: int, n: int, scene: str, save: str) -> dict:
    import numpy as np
    import scipy.sparse as sp

    sys.path.insert(0, str(ROOT / "tests"))
    from scenes import scene_problem

    from fvsolver.solvers.full import pseudo_time
    from fvsolver.solvers.full.projection import ProjectionSweep, solve_projection

    # warm-up (numba cache loads, first calls), untimed: the same method on 16 x 4
    warm, w0 = scene_problem(scene, 16, 4)
    if method == "coupled":
        pseudo_time(warm, w0, tol=1e-8, max_iter=100)
    else:
        solve_projection(warm, w0, tol=1e-8, max_iter=100)
    prob, x0 = scene_problem(scene, ny, n)
    t0 = time.perf_counter()
    row = {"grid": f"{ny}x{n}", "unknowns": prob.size, "method": method}
    if method == "coupled":
        sol = pseudo_time(prob, x0, tol=1e-8, max_iter=100)
        row.update(wall=time.perf_counter() - t0, steps=sol.iterations,
                   inner=sol.counts["krylov_iterations"], builds=sol.counts["factorisations"])
        np.save(save, sol.x)
    else:
        sol, rep = solve_projection(prob, x0, tol=1e-8, max_iter=100)
        row.update(wall=time.perf_counter() - t0, steps=sol.iterations,
                   inner=rep.inner_iterations, builds=rep.preconditioners)
        ref = np.load(save)
        row["diff"] = float(np.max(np.abs(sol.x - ref)) / np.max(np.abs(ref)))
        # the cost of one sweep (build, application) and of one residual at the solution
        A = (sp.diags(prob.mass()) - prob.jacobian(sol.x)).tocsr()
        t = time.perf_counter()
        sweep = ProjectionSweep(prob, sol.x, A)
        row["build_s"] = time.perf_counter() - t
        r = prob.residual(sol.x) + 1.0
        t = time.perf_counter()
        for _ in range(5):
            sweep(r)
        row["sweep_ms"] = 1e3 * (time.perf_counter() - t) / 5
        t = time.perf_counter()
        for _ in range(5):
            prob.residual(sol.x)
        row["residual_ms"] = 1e3 * (time.perf_counter() - t) / 5
    row["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grids", default="32x8,64x16,128x32,256x64")
    ap.add_argument("--scene", default="reference")
    ap.add_argument("--one", nargs=4, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        method, grid, save, scene = a.one
        ny, n = map(int, grid.split("x"))
        print(json.dumps(one(method, ny, n, scene, save)))
        return
    print("| grid | unknowns | method | wall s | steps | GMRES its | its/step | builds | "
          "build s | sweep ms | residual ms | peak RSS MB | max rel. difference |")
    print("| --- " * 13 + "|")
    with tempfile.TemporaryDirectory() as tmp:
        for grid in a.grids.split(","):
            save = str(Path(tmp) / f"{grid}.npy")
            for method in ("coupled", "projection"):
                out = subprocess.run([sys.executable, __file__, "--one", method, grid, save,
                                      a.scene], capture_output=True, text=True, cwd=ROOT)
                if out.returncode:
                    print(f"| {grid} | | {method} | failed: {out.stderr.strip()[-200:]} |")
                    continue
                r = json.loads(out.stdout.strip().splitlines()[-1])
                ips = r["inner"] / max(r["steps"], 1)
                extra = (f"{r['build_s']:.3f} | {r['sweep_ms']:.2f} | {r['residual_ms']:.2f}"
                         if method == "projection" else " | | ")
                diff = f"{r['diff']:.1e}" if "diff" in r else ""
                print(f"| {grid} | {r['unknowns']} | {method} | {r['wall']:.2f} | {r['steps']} | "
                      f"{r['inner']} | {ips:.1f} | {r['builds']} | {extra} | {r['rss_mb']:.0f} | "
                      f"{diff} |", flush=True)


if __name__ == "__main__":
    main()
