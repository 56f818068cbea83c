"""Benchmark of the full solver on the reference scene (issue: the first benchmark).

Scene: parabola b = 4 y^2, theta = 29 deg, eps = 0.09, Fr = 0, Jop glass beads, N1 = 0.1,
N2 = -0.1, tolerance 1e-8, regularisation 1e-6. Grids 32x8 ... 256x64 (ny x nsigma).

For each grid and solver variant (each in a fresh process, numba cache warm): the median wall
time of several runs, pseudo-time steps on the final grid, Jacobians, LU factorisations,
GMRES iterations, peak memory, and the error against the finest grid (surface s, u, v, w,
contact line). Cold start: one run in a process with an empty numba cache.

Variants:
- ``default``: grid sequencing, the exact half domain (the parabola is symmetric) and JFNK
  steps preconditioned by the last LU (what `run` does);
- ``whole-domain``: the same on the whole section (what an asymmetric channel costs);
- ``newton-lu``: one grid, a fresh Jacobian and sparse LU at every step (the limit: a
  Newton solve of the same discrete equations with a direct factorisation).

    python scripts/bench_reference.py                 # writes docs/performance-full.md + png
    python scripts/bench_reference.py --quick         # 32x8 ... 128x32 only
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GRIDS = [(32, 8), (64, 16), (128, 32), (256, 64)]

WORKER = r"""
import json, math, resource, sys, time
import numpy as np
from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import solve_full
ny, n, variant = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
repeats, warm = int(sys.argv[4]), int(sys.argv[5])
rh = make_rheology({"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
                    "N1": 0.1, "N2": -0.1})
kw = dict(tol=1e-8, delta=1e-6)
if variant == "newton-lu":
    kw.update(sequence=False, krylov=False, dtau0=1e3, symmetry=False)
elif variant == "whole-domain":
    kw.update(symmetry=False)
t0 = time.perf_counter()
if warm:
    solve_full(Parabola(), rh, math.radians(29), 0.09, ny=16, nsigma=4, **kw)
first = time.perf_counter() - t0
times = []
for _ in range(repeats):
    t = time.perf_counter()
    sol = solve_full(Parabola(), rh, math.radians(29), 0.09, ny=ny, nsigma=n, **kw)
    times.append(time.perf_counter() - t)
st = sol.state
np.savez(sys.argv[6], u=st["u"], v=st["v"], w=st["w"], p=st["p"], s=st["s"], yl=st["yl"],
         yr=st["yr"])
print(json.dumps({"times": times, "first_call_s": first, "steps": sol.iterations,
                  "counts": {k: (v if not isinstance(v, list) else str(v))
                             for k, v in sol.counts.items()},
                  "residual": sol.residual,
                  "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_worker(ny, n, variant, repeats, path, env=None, warm=True):
    cmd = [sys.executable, "-c", WORKER, str(ny), str(n), variant, str(repeats),
           str(int(warm)), str(path)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def centres(m):
    return (np.arange(m) + 0.5) / m


def errors_against(ref: dict, ref_grid, state: dict, grid) -> dict:
    """Max-norm differences at the coarse grid's points, the fine solution interpolated
    bilinearly in (xi, sigma) (the mapped coordinates of each solution's own section)."""
    from scipy.interpolate import RegularGridInterpolator

    nyf, nf = ref_grid
    ny, n = grid
    out = {}
    pos = {"u": (centres(nf), centres(nyf), centres(n), centres(ny)),
           "v": (centres(nf), np.arange(1, nyf) / nyf, centres(n), np.arange(1, ny) / ny),
           "w": (np.arange(1, nf) / nf, centres(nyf), np.arange(1, n) / n, centres(ny))}
    for key, (sf, xf, sc, xc) in pos.items():
        it = RegularGridInterpolator((sf, xf), ref[key], bounds_error=False, fill_value=None)
        pts = np.stack(np.meshgrid(sc, xc, indexing="ij"), axis=-1)
        diff = it(pts) - state[key]
        out[key] = float(np.max(np.abs(diff)))
        out[key + " rms"] = float(np.sqrt(np.mean(diff**2)))
    s_ref = np.interp(centres(ny), centres(nyf), ref["s"])
    out["s"] = float(np.max(np.abs(s_ref - state["s"])))
    out["contact line"] = float(abs(ref["yr"] - state["yr"]))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "docs"))
    args = ap.parse_args()
    grids = GRIDS[:3] if args.quick else GRIDS
    results = {}
    tmp = Path(tempfile.mkdtemp())
    for variant in ("default", "whole-domain", "newton-lu"):
        for ny, n in grids:
            if variant != "default" and ny > 128:
                continue  # minutes per run: the limit is clear from the smaller grids
            repeats = 5 if ny <= 64 else (3 if ny <= 128 else 1)
            path = tmp / f"{variant}-{ny}x{n}.npz"
            print(f"{variant} {ny}x{n} ...", file=sys.stderr, flush=True)
            res = run_worker(ny, n, variant, repeats, path)
            res["state"] = dict(np.load(path))
            results[(variant, ny, n)] = res
    # cold start: an empty numba cache in a fresh process
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "numba-cold"))
    t = time.perf_counter()
    cold = run_worker(32, 8, "default", 1, tmp / "cold.npz", env=env, warm=False)
    cold_total = time.perf_counter() - t
    finest = max((ny, n) for (v, ny, n) in results if v == "default")
    ref = results[("default", *finest)]["state"]
    rows = []
    for (variant, ny, n), res in results.items():
        err = (errors_against(ref, finest, res["state"], (ny, n))
               if (ny, n) != finest else None)
        rows.append((variant, ny, n, res, err))
    write_report(Path(args.out), rows, cold, cold_total, finest)


def write_report(out: Path, rows, cold, cold_total, finest):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    machine = f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}"
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Full solver: reference-scene benchmark",
        "",
        f"Date: {stamp}. Machine: {machine}. Command: `python scripts/bench_reference.py`.",
        "",
        "Scene: parabola, theta = 29 deg, eps = 0.09, Fr = 0, Jop glass beads, N1 = 0.1, "
        "N2 = -0.1; tolerance 1e-8 (max-norm residual), delta = 1e-6. Wall time: median of "
        "5 (<= 64 columns), 3 (128) or 1 (256) runs, each variant and grid in its own "
        "process with a warm numba cache. Errors: max norm against the finest default run "
        f"({finest[0]} x {finest[1]}), interpolated in (xi, sigma).",
        "",
        "| variant | ny x nsigma | wall s | steps | Jacobians | LU | GMRES its | peak MB "
        "| err s | err u max / rms | err v max / rms | err w max / rms | err contact line |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for variant, ny, n, res, err in rows:
        c = res["counts"]
        e = err or {}

        def fmt(k, e=e):
            return f"{e[k]:.2e}" if k in e else "-"
        lines.append(
            f"| {variant} | {ny} x {n} | {np.median(res['times']):.3f} | {res['steps']} | "
            f"{c['jacobians']} | {c['factorisations']} | {c['krylov_iterations']} | "
            f"{res['maxrss_mb']:.0f} | {fmt('s')} | {fmt('u')} / {fmt('u rms')} | "
            f"{fmt('v')} / {fmt('v rms')} | {fmt('w')} / {fmt('w rms')} | "
            f"{fmt('contact line')} |")
    lines += ["", "Observed order (default variant, successive grids against the finest):", ""]
    dflt = [(ny, n, err) for v, ny, n, _, err in rows if v == "default" and err]
    for (ny1, _, e1), (ny2, _, e2) in zip(dflt, dflt[1:]):
        orders = ", ".join(f"{k} {np.log2(e1[k] / e2[k]):.2f}" for k in e1)
        lines.append(f"- {ny1} -> {ny2}: {orders}")
    warm32 = [np.median(r["times"]) for v, ny, n, r, _ in rows if v == "default" and ny == 32]
    lines += ["", f"Cold start (empty numba cache, 32 x 8, fresh process): the first solve "
              f"takes {cold['times'][0]:.1f} s (numba compilation of the kernels included; "
              f"warm: {warm32[0]:.2f} s); the whole process, imports included, "
              f"{cold_total:.1f} s.", ""]
    (out / "performance-full.md").write_text("\n".join(lines) + "\n")
    fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
    for variant, marker in (("default", "o-"), ("whole-domain", "^-"), ("newton-lu", "s--")):
        pts = [(err["u"], np.median(res["times"]), ny) for v, ny, n, res, err in rows
               if v == variant and err]
        if pts:
            x, y, lab = zip(*pts)
            ax.loglog(x, y, marker, label=variant)
            for xi, yi, li in zip(x, y, lab):
                ax.annotate(f"{li}", (xi, yi), fontsize=7, textcoords="offset points",
                            xytext=(4, 4))
    ax.set_xlabel("max error in u against the finest grid")
    ax.set_ylabel("wall time (s), median")
    ax.set_title(f"reference scene, work-precision\n{machine}, {stamp}", fontsize=9)
    ax.legend()
    fig.savefig(out / "performance-full.png", dpi=120)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
