"""Time, steps, Krylov iterations and peak memory of the coupled (LU), the projection
(column-multigrid Newton-Krylov) and the block-preconditioned (BlockLinear) linear solvers
against the grid size.

    PYTHONPATH=. python scripts/bench_projection.py [--grids 32x8,64x16,128x32,256x64]
                                                    [--case cases/parabola-29deg]
                                                    [--methods coupled,projection,block]
    PYTHONPATH=. python scripts/bench_projection.py --iterations [--grids 16x4,...]
    PYTHONPATH=. python scripts/bench_projection.py --surface [--grids 16x4,...]

``--iterations``: right-preconditioned GMRES iterations (true residual, 1e-8, random
right-hand side) on the assembled step matrix at the converged state, dtau = 1 and 1e12, for
every preconditioner kind of research/projection/block_preconditioner.py and the column
multigrid of projection.py. ``--surface``: the same at dtau = 1e12 for LSC with the surface
coarse space (docs/projection.md section 5). ``--methods`` may name ``block-surface`` (LSC
with the surface coarse space, 16 colours).

Each (method, grid) runs in its own process (peak resident memory from getrusage), on the
same discrete problem from the same start (the asymptotic solution sampled on that grid, no
grid sequence), to max |R| <= 1e-8; the two states are compared. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: the block preconditioners are negative-result experiments kept outside the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research" / "projection"))


def one(case_dir, ny, n, method, out):
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import FullProblem, initial_state, pseudo_time
    from fvsolver.solvers.full.column_multigrid import solve_column_multigrid as solve_projection

    case = load_case(case_dir)
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, n, ny)
    x0 = initial_state(prob, asym)
    prob.residual(x0)  # compiled kernels loaded before the clock starts
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    if method == "coupled":
        sol = pseudo_time(prob, x0, tol=1e-8, max_iter=100)
        inner = sol.counts["krylov_iterations"]
        builds = sol.counts["factorisations"]
    elif method == "block":
        from block_preconditioner import solve_block
        sol, lin = solve_block(prob, x0, tol=1e-8, max_iter=100)
        inner, builds = lin.krylov_iterations, lin.factorisations
    elif method == "block-surface":
        from block_preconditioner import solve_block
        opts = dict(kind="lsc", coarse=dict(colours=16))
        sol, lin = solve_block(prob, x0, tol=1e-8, max_iter=100, linear_options=opts)
        inner, builds = lin.krylov_iterations, lin.factorisations
    elif method.startswith("newton-multigrid"):  # newton-multigrid[-W]
        from fvsolver.solvers.full.newton_multigrid import solve_multigrid
        cyc = dict(gamma=2) if "-W" in method else {}
        if "-vanka" in method:
            cyc["smoother"] = "vanka"
        if "-column" in method:
            cyc["smoother"] = "column"
        if "@" in method:  # newton-multigrid@1e-3: GMRES's relative tolerance
            cyc["rtol"] = float(method.split("@")[1])
        if "-stale" in method:  # step matrices never rebuilt at a new dtau
            cyc["refactor"] = 0.0
        sol, lin = solve_multigrid(prob, x0, tol=1e-8, max_iter=100, cycle=cyc,
                                   krylov="-fresh" not in method)
        inner, builds = lin.krylov_iterations, lin.factorisations
    else:
        sol, rep = solve_projection(prob, x0, tol=1e-8, max_iter=100)
        inner, builds = rep.inner_iterations, rep.preconditioners
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    np.save(out, sol.x)
    print(json.dumps({"wall_s": wall, "steps": sol.iterations, "inner": inner,
                      "builds": builds, "peak_rss_mb": rss / 1024,
                      "rss_before_mb": rss0 / 1024, "size": int(prob.size)}))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grids", default="32x8,64x16,128x32,256x64")
    ap.add_argument("--case", default="cases/parabola-29deg")
    ap.add_argument("--methods", default="coupled,projection,block")
    ap.add_argument("--iterations", action="store_true")
    ap.add_argument("--surface", action="store_true")
    ap.add_argument("--one", nargs=5, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.iterations or a.surface:
        iterations(a.case, a.grids, SURFACE if a.surface else None)
        return
    if a.one:
        case_dir, ny, n, method, out = a.one
        one(case_dir, int(ny), int(n), method, out)
        return
    import tempfile
    from pathlib import Path

    print("| grid | unknowns | method | wall s | steps | Krylov its | its/step | builds | "
          "peak RSS MB | max rel. difference |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for g in a.grids.split(","):
            ny, n = (int(v) for v in g.split("x"))
            res, xs = {}, {}
            for method in a.methods.split(","):
                out = str(Path(tmp) / f"{method}-{g}.npy")
                p = subprocess.run([sys.executable, __file__, "--one", a.case, str(ny), str(n),
                                    method, out], capture_output=True, text=True)
                if p.returncode:
                    res[method] = None
                    print(f"| {g} | | {method} | failed: {p.stderr.strip().splitlines()[-1]} |")
                    continue
                res[method] = json.loads(p.stdout.strip().splitlines()[-1])
                xs[method] = np.load(out)
            for method, r in res.items():
                if r is None:
                    continue
                diff = ""
                if method != "coupled" and "coupled" in xs and method in xs:
                    d = np.max(np.abs(xs[method] - xs["coupled"]))
                    diff = f"{d / np.max(np.abs(xs['coupled'])):.1e}"
                print(f"| {g} | {r['size']} | {method} | {r['wall_s']:.2f} | {r['steps']} | "
                      f"{r['inner']} | {r['inner'] / max(r['steps'], 1):.1f} | {r['builds']} | "
                      f"{r['peak_rss_mb']:.0f} | {diff} |",
                      flush=True)


#: --surface: LSC with the surface coarse space of surface_coarse.py (docs/projection.md
#: section 5); name: (kind, coarse options)
EXACT = dict(response="exact", prolong="exact")
SURFACE = {
    "lsc-exact": ("lsc-exact", None),
    "+1 mode exact": ("lsc-exact", dict(EXACT, colours=None, modes_=("hydrostatic",),
                                        tests_=("sum",))),
    "+2 modes exact": ("lsc-exact", dict(EXACT, colours=None, modes_=("s", "p"),
                                         tests_=("sum", "moment"))),
    "+3 modes exact": ("lsc-exact", dict(EXACT, colours=None)),
    "+3 stored Phi, c=8": ("lsc-exact", dict(EXACT, colours=8, prolong=None)),
    "+3 probed A_c, c=8": ("lsc-exact", dict(EXACT, colours=8)),
    "+3 probed A_c, c=16": ("lsc-exact", dict(EXACT, colours=16)),
    "lsc +3, c=16, MG": ("lsc", dict(colours=16)),
}


def iterations(case_dir, grids, surface=None):
    import scipy.sparse as sp
    from block_preconditioner import BlockPreconditioner, krylov_iterations

    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import FullProblem, initial_state, pseudo_time
    from fvsolver.solvers.full.column_multigrid import ColumnMultigrid

    kinds = (list(surface) if surface else
             ["simple-exact", "lsc-exact", "simple", "lsc", "coupled", "column-mg"])
    print("| grid | dtau | " + " | ".join(kinds) + " | stored entries / unknown (last) |")
    print("| --- | --- | " + " | ".join("---" for _ in kinds) + " | --- |")
    case = load_case(case_dir)
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    for g in grids.split(","):
        ny, n = (int(v) for v in g.split("x"))
        prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                           case.I_char, n, ny)
        x = pseudo_time(prob, initial_state(prob, asym), tol=1e-9, max_iter=100).x
        jac = prob.jacobian(x)
        for dtau in ((1e12,) if surface else (1.0, 1e12)):
            A = (sp.diags(prob.mass() / dtau) - jac).tocsr()
            b = np.random.default_rng(0).standard_normal(A.shape[0])
            cells = []
            for kind in kinds:
                if surface:
                    m = BlockPreconditioner(A, n, ny, kind=surface[kind][0],
                                            coarse=surface[kind][1])
                else:
                    m = (ColumnMultigrid(A, n, ny) if kind == "column-mg"
                         else BlockPreconditioner(A, n, ny, kind=kind))
                if kind in ("coupled", "lsc +3, c=16, MG"):
                    per = m.nnz / A.shape[0]
                k, res = krylov_iterations(A, b, m)
                cells.append(f"{k}" + ("" if res <= 1e-6 else f" ({res:.0e})"))
            print(f"| {g} | {dtau:g} | " + " | ".join(cells) + f" | {per:.0f} |", flush=True)


if __name__ == "__main__":
    main()
