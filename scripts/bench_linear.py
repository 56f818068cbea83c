"""Sparse direct back-ends (fvsolver.solvers.direct) on the full solver's real Jacobian.

Scene: the reference scene of scripts/bench_reference.py (parabola b = 4 y^2, theta = 29 deg,
eps = 0.09, Fr = 0, Jop glass beads, N1 = 0.1, N2 = -0.1, delta = 1e-6), on the whole
section (FullProblem) and on the exact half (HalfProblem, what `run` factorises). The matrix
is the implicit step's A = M/dtau - dR/dx at the asymptotic start state, dtau = 1e3 (nearly a
Newton step). For each back-end available in this process (after one untimed
factorisation): the median time of the factorisation and of one solve, the fill nnz(L+U)
where the back-end tells it, the relative residual |A x - b| / |b| and the difference from
SuperLU |x - x_superlu| / |x_superlu| (max norms), b = R(x).

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 python scripts/bench_linear.py [--grids 64x16,128x32]
        [--repeats 5] [--out docs/linear-backends.md]

Run it with pypardiso installed to get the PARDISO rows (pip install 'fvsolver[fast]').
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers import direct as linear
from fvsolver.solvers.full import FullProblem, HalfProblem, initial_state

ROOT = Path(__file__).resolve().parents[1]


def scene_matrix(ny: int, n: int, half: bool, dtau: float = 1e3):
    rh = make_rheology({"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
                        "N1": 0.1, "N2": -0.1})
    theta, eps = math.radians(29), 0.09
    i_char = rh.characteristic_inertial_number(theta)
    asym = solve_asymptotic(Parabola(), rh, theta, eps, i_char)
    prob = FullProblem(Parabola(), rh, theta, eps, 0.0, i_char, n, ny, 1e-6)
    x = initial_state(prob, asym)
    if half:
        hp = HalfProblem(prob)
        x = hp.restrict(x)
        prob = hp
    r = prob.residual(x)
    jac = prob.jacobian(x, r)
    a = (sp.diags(prob.mass() / dtau) - jac).tocsc()
    return a, r


def time_backend(a, b, backend: str, repeats: int):
    tf, ts = [], []
    linear.factorize(a, backend).solve(b)  # untimed: loads the library, warms caches
    for _ in range(repeats):
        t = time.perf_counter()
        f = linear.factorize(a, backend)
        tf.append(time.perf_counter() - t)
        t = time.perf_counter()
        x = f.solve(b)
        ts.append(time.perf_counter() - t)
    fill = getattr(f._impl, "fill", None)
    note = ""
    if getattr(f._impl, "fallback", None) is not None:
        note = "solved by the SuperLU fallback"
    elif getattr(f._impl, "refined", False):
        note = f"{linear.PARDISO_MORE_REFINEMENT} refinement steps"
    del f
    return statistics.median(tf), statistics.median(ts), fill, x, note


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="64x16,128x32,256x64", help="ny x nsigma, comma list")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=None, help="markdown file to write (default: print)")
    args = ap.parse_args()
    grids = [tuple(int(v) for v in g.split("x")) for g in args.grids.split(",")]
    backends = linear.available_backends()
    rows = []
    for ny, n in grids:
        for half in (False, True):
            a, b = scene_matrix(ny, n, half)
            ref = None
            res = {}
            for be in ["superlu"] + [x for x in backends if x != "superlu"]:
                tf, ts, fill, x, note = time_backend(a, b, be, args.repeats)
                if ref is None:
                    ref = x
                rel = float(np.max(np.abs(a @ x - b)) / np.max(np.abs(b)))
                diff = float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))
                res[be] = (tf, ts)
                rows.append(dict(grid=f"{ny} x {n}", domain="half" if half else "whole",
                                 size=a.shape[0], nnz=a.nnz, backend=be, factor=tf, solve=ts,
                                 fill=fill, speedup=res["superlu"][0] / tf,
                                 residual=rel, diff=diff, note=note))
                print(rows[-1], flush=True)
    threads = {k: os.environ.get(k, "unset") for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    lines = [
        "# Sparse direct back-ends on the full solver's Jacobian",
        "",
        f"Date: {datetime.now(UTC):%Y-%m-%d %H:%M} UTC. Machine: 2-core shared VM "
        f"({platform.machine()}, Python {platform.python_version()}), "
        + ", ".join(f"{k}={v}" for k, v in threads.items()) + ". Command: "
        f"`python scripts/bench_linear.py --grids {args.grids} --repeats {args.repeats}`. "
        f"Back-ends available: {', '.join(backends)}.",
        "",
        "Matrix: A = M/dtau - dR/dx (dtau = 1e3) of the reference scene (scripts/"
        "bench_reference.py) at the asymptotic start state, on the whole section and on the "
        "exact half (what `run` factorises for the symmetric parabola); b = R. Times: median of "
        f"{args.repeats}; `x SuperLU` is the factorisation speed-up over SuperLU/COLAMD; "
        "`residual` = max|A x - b| / max|b|; `diff` = max|x - x_SuperLU| / max|x_SuperLU|.",
        "",
        "| grid (ny x nsigma) | domain | unknowns | nnz(A) | back-end | factorise s | solve ms "
        "| x SuperLU | nnz(L+U) | residual | diff | note |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        fill = "-" if r["fill"] is None else f"{r['fill']:,}"
        lines.append(f"| {r['grid']} | {r['domain']} | {r['size']} | {r['nnz']:,} | "
                     f"{r['backend']} | {r['factor']:.4f} | {1e3 * r['solve']:.2f} | "
                     f"{r['speedup']:.2f} | {fill} | {r['residual']:.1e} | {r['diff']:.1e} | "
                     f"{r['note']} |")
    text = "\n".join(lines) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
