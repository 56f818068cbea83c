"""Speed of the full solver's residual kernel, and its output, for comparing kernel options.

    python scripts/bench_kernel.py worker OUT.npz [--grid 128x32] [--calls 200]
        time fvsolver.kernels.full.residual (residual_into with reused work arrays, where the
        package on PYTHONPATH has it) on the reference
        scene, at a fixed perturbed state: the median over 5 batches of ``calls`` calls
        (numba compiled and warm beforehand); save the residual blocks to OUT.npz
    python scripts/bench_kernel.py compare BASE_TREE [--grid 128x32] [--rounds 3]
        run the worker for the package at BASE_TREE and for this tree, alternately, in fresh
        processes; print the median times, their ratio, and the largest difference of the
        residual blocks (absolute, and relative to max|block|); then the largest difference of
        this tree's kernel from the NumPy reference (fvsolver.verification.reference) at 6 x 8

Scene: scripts/bench_reference.py's (parabola, theta = 29 deg, eps = 0.09, Jop glass beads,
N1 = 0.1, N2 = -0.1, delta = 1e-6), plus Fr = 0.5 so the inertia terms run; state: the
asymptotic start times (1 + 0.01 N(0, 1)), seed 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = ("x", "y", "z", "c", "edges")


def _scene(ny, n):
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.model.channel import Parabola
    from fvsolver.model.rheology import make_rheology
    from fvsolver.solvers.full import FullProblem, initial_state

    rh = make_rheology({"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
                        "N1": 0.1, "N2": -0.1})
    theta, eps = math.radians(29), 0.09
    ich = rh.characteristic_inertial_number(theta)
    asym = solve_asymptotic(Parabola(), rh, theta, eps, ich)
    prob = FullProblem(Parabola(), rh, theta, eps, 0.5, ich, n, ny, 1e-6)
    x = initial_state(prob, asym)
    x = x * (1 + 0.01 * np.random.default_rng(1).standard_normal(x.size))
    return prob, x, rh, ich


def worker(out, ny, n, calls):
    from fvsolver.kernels import full as kfull

    prob, x, _, _ = _scene(ny, n)
    f = prob.unpack(x)
    b_f, by_f = prob.lattice_columns(f["yl"], f["yr"])
    rx, ry, rz, rc = (np.empty((n, ny)), np.empty((n, ny - 1)), np.empty((n, ny)),
                      np.empty((n, ny)))
    edges = np.empty(2)
    lattice = (b_f, by_f, prob.xi_lattice) if hasattr(prob, "xi_lattice") else (b_f, by_f)
    args = (f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], *lattice, prob.epsilon,
            prob.tan_theta, prob.fr2, *prob.laws, prob.I_char, prob.delta, prob.has_n1, 0, 0.0,
            rx, ry, rz, rc, edges)
    kernel = kfull.residual
    if hasattr(kfull, "residual_into"):  # reused work arrays
        kernel = kfull.residual_into
        args = args + (np.empty((kfull.WORK_PLANES, 2 * n + 1, 2 * ny + 1)),
                       np.empty((kfull.WORK_ROWS, 2 * ny + 1)))
    kernel(*args)
    batches = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(calls):
            kernel(*args)
        batches.append((time.perf_counter() - t) / calls)
    np.savez(out, x=rx, y=ry, z=rz, c=rc, edges=edges)
    print(json.dumps({"median_s": statistics.median(batches), "batches": batches}))


def _run(tree, out, grid, calls):
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "worker", str(out), "--grid", grid,
           "--calls", str(calls)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])["median_s"]


def compare(base, grid, rounds, calls):
    times = {"base": [], "this": []}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {"base": Path(tmp) / "base.npz", "this": Path(tmp) / "this.npz"}
        for _ in range(rounds):
            for key, tree in (("base", Path(base)), ("this", ROOT)):
                times[key].append(_run(tree, paths[key], grid, calls))
        a, b = np.load(paths["base"]), np.load(paths["this"])
        diffs = {k: (float(np.max(np.abs(a[k] - b[k]))),
                     float(np.max(np.abs(a[k] - b[k])) / np.max(np.abs(a[k])))) for k in BLOCKS}
    tb, tt = statistics.median(times["base"]), statistics.median(times["this"])
    print(f"grid {grid}: base {1e3 * tb:.3f} ms, this {1e3 * tt:.3f} ms, speed-up {tb / tt:.2f} "
          f"(medians of {rounds} processes; all: {times})")
    print("this - base, max abs / relative to max|block|: "
          + ", ".join(f"{k} {d[0]:.1e} / {d[1]:.1e}" for k, d in diffs.items()))
    print("bit-identical:", all(d[0] == 0.0 for d in diffs.values()))
    # this tree against the NumPy reference
    sys.path.insert(0, str(ROOT))
    from fvsolver.model.channel import Parabola
    from fvsolver.verification.reference import reference_residual

    prob, x, rh, ich = _scene(8, 6)
    got = prob.blocks(x)
    f = prob.unpack(x)
    ref = reference_residual(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"],
                             channel=Parabola(), rheology=rh, theta=math.radians(29),
                             eps=0.09, froude=0.5, i_char=ich, delta=1e-6)
    rel = {k: float(np.max(np.abs(got[k] - ref[k])) / max(1.0, np.max(np.abs(ref[k]))))
           for k in BLOCKS}
    print("this tree vs the NumPy reference at 6 x 8, max |diff| / max(1, max|ref|): "
          + ", ".join(f"{k} {v:.1e}" for k, v in rel.items()))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("worker", "compare"))
    ap.add_argument("path", help="OUT.npz (worker) or BASE_TREE (compare)")
    ap.add_argument("--grid", default="128x32", help="ny x nsigma")
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    ny, n = (int(v) for v in args.grid.split("x"))
    if args.mode == "worker":
        worker(args.path, ny, n, args.calls)
    else:
        compare(args.path, args.grid, args.rounds, args.calls)


if __name__ == "__main__":
    main()
