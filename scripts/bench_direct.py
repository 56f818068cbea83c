"""The direct path's parts, before and after (issue "a solver whose cost grows like N", item 3),
A/B in one process, the variants interleaved (run k of every variant before run k + 1).

    python scripts/bench_direct.py [--grids 64x16,128x32] [--repeats 5]

On the reference scene's half domain (the matrix the default solver factorises): the step
matrix A1 = M/dtau - dR/dx at the asymptotic start (dtau = 1), A2 the same Jacobian at
dtau = 3 (the same pattern), A3 a Jacobian at a perturbed state (its exact zeros differ):

- the coloured layout: NumPy's argsort (before) against the counting sort (after), identical
  output; the colouring and the layout rebuilt for each Jacobian (after) and the memory they
  held for the problem's life (before);
- PARDISO: through pypardiso (before: analysis and factorisation every time, each solve
  compares the matrix with its copy, two refinement steps and the residual check) against the
  direct calls (after: the analysis kept, numerical factorisation only; checked solves for the
  direct step; unchecked, unrefined solves for the preconditioner);
- orderings: SuperLU COLAMD against MMD on A^T + A (grids below 64x16 only: it is slow);
  PARDISO nested dissection (METIS, iparm[1] = 2) against minimum degree (iparm[1] = 0).

Prints medians and the before/after ratios as markdown.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fvsolver.kernels.assemble import coloured_layout  # noqa: E402
from fvsolver.solvers import direct  # noqa: E402
from fvsolver.solvers.full import HalfProblem  # noqa: E402
from fvsolver.solvers.mkl_pardiso import Handle  # noqa: E402
from tests.scenes import scene_problem  # noqa: E402


def relres(a, x, b):
    return float(np.max(np.abs(a @ x - b)) / np.max(np.abs(b)))


def bench(grid: str, repeats: int) -> dict:
    ny, n = (int(v) for v in grid.split("x"))
    full, x = scene_problem("reference", ny, n)
    half = HalfProblem(full)
    xh = half.restrict(x)
    rng = np.random.default_rng(1)
    m = half.mass()
    jac = half.jacobian(xh)
    a1 = (sp.diags(m) - jac).tocsc()
    a2 = (sp.diags(m / 3.0) - jac).tocsc()  # a new dtau
    a3 = (sp.diags(m / 3.0)
          - half.jacobian(xh * (1 + 1e-3 * rng.standard_normal(xh.size)))).tocsc()
    b = rng.standard_normal(a1.shape[0])
    crow = full.row_slices()["c"].start
    rows: dict[str, list] = {}

    def add(key, value):
        rows.setdefault(key, []).append(value)

    mod = direct._import_pypardiso()
    direct._pardiso_solver(mod)
    csr1, csr2 = (sp.csr_matrix(a) for a in (a1, a2))
    for c in (csr1, csr2):
        c.sort_indices()
    for _ in range(repeats):
        full._pattern = None
        t0 = time.perf_counter()
        groups = full.pattern()
        t = time.perf_counter() - t0
        add("colouring (pattern) [s]", t)
        add("colouring kept [MB]", sum(g[0].nbytes + g[1].nbytes + g[2].nbytes
                                       for g in groups) / 1e6)
        t0 = time.perf_counter()
        ref = coloured_layout(groups, full.size, crow, sort="argsort")
        t = time.perf_counter() - t0
        add("layout, argsort [s]", t)
        t0 = time.perf_counter()
        new = coloured_layout(groups, full.size, crow)
        t = time.perf_counter() - t0
        add("layout, counting sort [s]", t)
        add("layout kept [MB]", sum(v.nbytes for v in ref) / 1e6)
        assert all(np.array_equal(p, q) for p, q in zip(ref, new, strict=True))
        full._pattern = None
        t0 = time.perf_counter()
        _ = half.jacobian(xh)
        t = time.perf_counter() - t0
        add("Jacobian, colouring and layout rebuilt [s]", t)
        # PARDISO before: pypardiso, a fresh solver per factorisation, checked solves
        old = direct._pardiso_solver(mod)
        for k, v in direct.PARDISO_IPARM.items():
            old.iparm[k] = v
        t0 = time.perf_counter()
        _ = old.factorize(csr1)
        t = time.perf_counter() - t0
        add("PARDISO before: factorise A1 [s]", t)

        def old_solve(old=old):  # the earlier _Pardiso.solve: check, then 20 steps
            xo = np.asarray(old.solve(csr1, b))
            if not relres(csr1, xo, b) <= direct.PARDISO_CHECK_RTOL:
                old.iparm[7] = direct.PARDISO_MORE_REFINEMENT
                xo = np.asarray(old.solve(csr1, b))
            return xo, relres(csr1, xo, b)

        t0 = time.perf_counter()
        old_solve()
        t = time.perf_counter() - t0
        add("PARDISO before: solve (checked) [s]", t)
        t0 = time.perf_counter()
        old_solve()
        t = time.perf_counter() - t0
        add("PARDISO before: later solve (checked) [s]", t)
        old2 = direct._pardiso_solver(mod)
        for k, v in direct.PARDISO_IPARM.items():
            old2.iparm[k] = v
        t0 = time.perf_counter()
        _ = old2.factorize(csr2)
        t = time.perf_counter() - t0
        add("PARDISO before: factorise A2 [s]", t)
        old.free_memory(everything=True)
        old2.free_memory(everything=True)
        # PARDISO after
        t0 = time.perf_counter()
        f1 = direct.factorize(a1, "pardiso")
        t = time.perf_counter() - t0
        add("PARDISO after: analyse + factorise A1 [s]", t)
        t0 = time.perf_counter()
        _ = f1.solve(b)
        t = time.perf_counter() - t0
        add("PARDISO after: solve (checked) [s]", t)
        t0 = time.perf_counter()
        f1.solve(b)
        t = time.perf_counter() - t0
        add("PARDISO after: later solve (checked) [s]", t)
        t0 = time.perf_counter()
        xu = f1.solve(b, check=False)
        t = time.perf_counter() - t0
        add("PARDISO after: solve (unchecked, unrefined) [s]", t)
        add("PARDISO after: unchecked relative residual", relres(a1, xu, b))
        t0 = time.perf_counter()
        f2 = direct.factorize(a2, "pardiso", reuse=f1)
        t = time.perf_counter() - t0
        add("PARDISO after: factorise A2, analysis kept [s]", t)
        add("PARDISO after: A2 analysis kept (1 = yes)", float(f2._impl.reused))
        add("PARDISO after: A2 checked relative residual", relres(a2, f2.solve(b), b))
        t0 = time.perf_counter()
        f3 = direct.factorize(a3, "pardiso", reuse=f2)
        t = time.perf_counter() - t0
        add("PARDISO after: factorise A3 (new Jacobian), reuse [s]", t)
        add("PARDISO after: A3 analysis kept (1 = yes)", float(f3._impl.reused))
        add("PARDISO after: A3 checked relative residual", relres(a3, f3.solve(b), b))
        del f1, f2, f3
        # orderings
        for order in (2, 0):
            h = Handle(direct._MKL_RT[0], {**direct.PARDISO_IPARM, 1: order, 17: -1})
            t0 = time.perf_counter()
            _ = h.analyse_and_factor(csr1)
            t = time.perf_counter() - t0
            add(f"PARDISO iparm[1]={order}: analyse + factorise [s]", t)
            add(f"PARDISO iparm[1]={order}: nnz(L+U) [1e6]", h.iparm[17] / 1e6)
            pos = h.positions(csr1)
            t0 = time.perf_counter()
            _ = h.refactor(csr1, pos)
            t = time.perf_counter() - t0
            add(f"PARDISO iparm[1]={order}: factorise only [s]", t)
            t0 = time.perf_counter()
            xo = h.solve(b, 2)
            t = time.perf_counter() - t0
            add(f"PARDISO iparm[1]={order}: solve [s]", t)
            add(f"PARDISO iparm[1]={order}: relative residual", relres(csr1, xo, b))
            h.release()
        for spec in ("COLAMD", "MMD_AT_PLUS_A") if a1.shape[0] < 2000 else ("COLAMD",):
            t0 = time.perf_counter()
            lu = spla.splu(a1, permc_spec=spec)
            t = time.perf_counter() - t0
            add(f"SuperLU {spec}: factorise [s]", t)
            add(f"SuperLU {spec}: nnz(L+U) [1e6]", (lu.L.nnz + lu.U.nnz) / 1e6)
    return {k: statistics.median(v) for k, v in rows.items()} | {"N": a1.shape[0]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="64x16,128x32")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    results = {g: bench(g, args.repeats) for g in args.grids.split(",")}
    grids = list(results)
    print("| part | " + " | ".join(f"{g} (N = {results[g]['N']})" for g in grids) + " |")
    print("|---|" + "---:|" * len(grids))
    for key in results[grids[0]]:
        if key != "N":
            print(f"| {key} | " + " | ".join(f"{results[g][key]:.3g}" for g in grids) + " |")
    for label, before, after in (
            ("ratio: layout argsort / counting", "layout, argsort [s]",
             "layout, counting sort [s]"),
            ("ratio: PARDISO factorise before / after (analysis kept)",
             "PARDISO before: factorise A2 [s]", "PARDISO after: factorise A2, analysis kept [s]"),
            ("ratio: PARDISO solve before / after (checked)",
             "PARDISO before: later solve (checked) [s]",
             "PARDISO after: later solve (checked) [s]"),
            ("ratio: PARDISO solve before / after (preconditioner)",
             "PARDISO before: later solve (checked) [s]",
             "PARDISO after: solve (unchecked, unrefined) [s]")):
        print(f"| {label} | " + " | ".join(
            f"{results[g][before] / results[g][after]:.2f}" for g in grids) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
