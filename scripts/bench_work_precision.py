"""Work against precision of the full solver: error against wall time for every method.

    python scripts/bench_work_precision.py                  # all scenes, 16x4 ... 256x64
    python scripts/bench_work_precision.py --grids 16x4,32x8,64x16 --scenes reference
    python scripts/bench_work_precision.py --finest 512x128 # adds the finest grid (slow)
    python scripts/bench_work_precision.py --report         # table + figure from the csv

Scenes (well-posed, from the shipped cases): ``reference`` (cases/parabola-29deg), ``asymmetric``
(cases/asymmetric-polynomial, I-dependent laws, no symmetry), ``inertial`` (the reference at Fr =
1). Variants are changes of :class:`fvsolver.solvers.full.SolverSettings`; one that this version
does not know is recorded as unavailable. Each run is a fresh process (numba cache warm, one warm-up
solve on 16x4 first). ``coupled``: the default method (grid sequence, half domain where symmetric,
JFNK steps preconditioned by the last LU) with SuperLU; ``coupled-pardiso``: the same with PARDISO;
``newton-lu``: one grid, a fresh Jacobian and LU every step (the yardstick); ``projection``
(the key kept for the csv's rows): the coupled equations with multigrid-preconditioned GMRES
steps (``linear = "multigrid"``, whole domain; not a pressure-correction scheme);
``pressure-correction``: ``method = "projection"`` (GMRES preconditioned by the
pressure-correction sweep, whole domain): the
solver's wall time (median of ``--repeats``), the whole-process peak memory
(ru_maxrss), the pseudo-time steps on the final grid, and the quantities of interest: the wetted
width, the depth at the centre of the section, the fitted s_y/b_y. Errors are against the finest
grid's value of the default variant and against the Richardson extrapolation of the two finest
(order 2, the scheme's; the observed order is in the table). Results: docs/work-precision.csv
(resumable), docs/work-precision.png and a section of docs/performance.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CSV = ROOT / "docs" / "work-precision.csv"
PNG = ROOT / "docs" / "work-precision.png"
SCENES = {"reference": ("parabola-29deg", []),
          "asymmetric": ("asymmetric-polynomial", []),
          "inertial": ("parabola-29deg", ["flow.froude=1.0"])}
VARIANTS = {"coupled": {"linear": "superlu"},
            "coupled-pardiso": {"linear": "pardiso"},
            "newton-lu": {"sequence": False, "krylov": False, "dtau0": 1e3,
                          "linear": "superlu"},
            "projection": {"linear": "multigrid"},
            "pressure-correction": {"linear": "projection"},
            "newton-multigrid": {"linear": "newton-multigrid"}}
LABELS = {"coupled": "coupled, SuperLU", "coupled-pardiso": "coupled, PARDISO",
          "newton-lu": "Newton-LU (yardstick)", "projection": "Newton-Krylov, column multigrid",
          "pressure-correction": "Newton-Krylov, pressure-correction sweep",
          "newton-multigrid": "Newton-Krylov, rediscretised multigrid"}
COLOURS = {v: f"C{i}" for i, v in enumerate(VARIANTS)}
GRIDS = ["16x4", "32x8", "64x16", "128x32", "256x64"]
FIELDS = ["scene", "variant", "grid", "N", "status", "wall_s", "wall_min_s", "steps",
          "peak_mb", "width", "depth", "r_fit", "residual", "error"]

WORKER = r"""
import json, math, resource, sys, time
import numpy as np
from fvsolver.io.case import load_case
from fvsolver.solvers.full import SolverSettings, solve_full
case_dir, grid, changes, overrides, repeats = sys.argv[1:6]
ny, n = (int(v) for v in grid.split("x"))
changes, overrides, repeats = json.loads(changes), json.loads(overrides), int(repeats)
case = load_case(case_dir, overrides + [f"grid.ny={ny}", f"grid.nsigma={n}"])
try:
    settings = case.solver_settings().replace(**changes)
except TypeError as exc:
    print(json.dumps({"status": "unavailable", "error": str(exc)[:200]})); sys.exit(0)
args = (case.channel, case.rheology, case.theta, case.epsilon, case.froude)
warm = load_case(case_dir, overrides + ["grid.ny=16", "grid.nsigma=4"])
try:
    solve_full(*args, ny=16, nsigma=4, I_char=case.I_char, settings=settings)
except Exception as exc:  # a variant that cannot run at all
    print(json.dumps({"status": "failed", "error": str(exc)[:200]})); sys.exit(0)
times = []
for _ in range(repeats):
    t0 = time.perf_counter()
    sol = solve_full(*args, ny=ny, nsigma=n, I_char=case.I_char, settings=settings)
    times.append(time.perf_counter() - t0)
st = sol.state
y = sol.problem.centres(st["yl"], st["yr"])
b = np.asarray(case.channel.b(y), dtype=float)
h = st["s"] - b
yb = case.channel.y_bottom
depth = float(np.interp(yb, y, h))
print(json.dumps({"status": "ok", "wall_s": float(np.median(times)), "wall_min_s": min(times),
                  "steps": sol.iterations, "residual": sol.residual,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "width": float(st["yr"] - st["yl"]), "depth": depth,
                  "r_fit": float(np.polyfit(b, st["s"], 1)[0])}))
"""


def run_one(scene: str, variant: str, grid: str, repeats: int, timeout: float) -> dict:
    case, overrides = SCENES[scene]
    ny, n = (int(v) for v in grid.split("x"))
    row = {"scene": scene, "variant": variant, "grid": grid, "N": ny * n * 4 + ny}
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [sys.executable, "-c", WORKER, str(ROOT / "cases" / case), grid,
           json.dumps(VARIANTS[variant]), json.dumps(overrides), str(repeats)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                              cwd=ROOT)
        lines = proc.stdout.strip().splitlines()
        if proc.returncode == 0 and lines:
            row.update(json.loads(lines[-1]))
        else:
            err = (proc.stderr.strip().splitlines() or ["?"])[-1]
            row.update(status=f"exit {proc.returncode}", error=err[:200])
    except subprocess.TimeoutExpired:
        row.update(status="timeout", error=f"no outcome in {timeout:g} s")
    return row


def load() -> list[dict]:
    if not CSV.exists():
        return []
    with CSV.open() as f:
        return list(csv.DictReader(f))


def save(rows: list[dict]) -> None:
    tmp = CSV.with_suffix(".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(CSV)


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


#: which variant's row stands for a grid in the error reference (every method reaches the
#: same discrete solution; the default first)
REFERENCE_ORDER = ("coupled-pardiso", "coupled", "newton-multigrid", "projection",
                   "pressure-correction", "newton-lu")


def errors(rows: list[dict]) -> dict:
    """Per scene: the reference values (the finest grid any variant solved, the default
    variant's row where it has one) and the Richardson extrapolation of the two finest, for
    each quantity of interest."""
    out = {}
    for scene in SCENES:
        ok = [r for r in rows if r["scene"] == scene and r["status"] == "ok"]
        by_n = {}
        for r in sorted(ok, key=lambda r: REFERENCE_ORDER.index(r["variant"])
                        if r["variant"] in REFERENCE_ORDER else len(REFERENCE_ORDER)):
            by_n.setdefault(int(_num(r["N"])), r)
        if len(by_n) < 2:
            continue
        ns = sorted(by_n)
        fine, coarse = by_n[ns[-1]], by_n[ns[-2]]
        ref = {"grid": fine["grid"]}
        for q in ("width", "depth", "r_fit"):
            f, c = _num(fine[q]), _num(coarse[q])
            ref[q] = {"finest": f, "richardson": f + (f - c) / 3.0}
        out[scene] = ref
    return out


def cost_figure(rows: list[dict], path: Path, machine: str) -> None:
    """Time per unknown and peak memory against the unknowns, per scene and variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = [s for s in SCENES if any(r["scene"] == s for r in rows)]
    fig, axes = plt.subplots(2, max(len(scenes), 1), figsize=(4.2 * max(len(scenes), 1), 6.6),
                             squeeze=False, sharex=True)
    for i, scene in enumerate(scenes):
        for variant in VARIANTS:
            pts = sorted((r for r in rows if r["scene"] == scene and r["variant"] == variant
                          and r["status"] == "ok"), key=lambda r: _num(r["N"]))
            if not pts:
                continue
            n = [_num(r["N"]) for r in pts]
            style = dict(color=COLOURS[variant], label=LABELS.get(variant, variant))
            axes[0][i].loglog(n, [1e6 * _num(r["wall_s"]) / _num(r["N"]) for r in pts], "o-",
                              **style)
            axes[1][i].loglog(n, [_num(r["peak_mb"]) for r in pts], "o-", **style)
        axes[0][i].set_title(scene)
        axes[0][i].set_ylabel("solver wall time per unknown [us]")
        axes[1][i].set_ylabel("peak memory of the process [MB]\n(~190 MB: interpreter and "
                              "libraries)", fontsize=8)
        axes[1][i].set_xlabel("unknowns N (whole domain)")
        for ax in (axes[0][i], axes[1][i]):
            ax.grid(True, which="both", alpha=0.3)
        axes[0][i].legend(fontsize=7)
    fig.suptitle(f"cost against N (a flat line in the upper row: cost linear in N); "
                 f"{machine}, a shared machine", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(rows: list[dict], machine: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = errors(rows)
    scenes = [s for s in SCENES if s in ref]
    fig, axes = plt.subplots(1, max(len(scenes), 1), figsize=(4.2 * max(len(scenes), 1), 3.8),
                             squeeze=False)
    lines = ["| scene | variant | grid | status | wall [s] | steps | peak [MB] | width | "
             "error (Richardson) | error (finest) |", "|" + "---|" * 10]
    for ax, scene in zip(axes[0], scenes, strict=False):
        for variant in VARIANTS:
            pts = sorted((r for r in rows if r["scene"] == scene and r["variant"] == variant),
                         key=lambda r: _num(r["N"]))
            xs, ys = [], []
            for r in pts:
                e_r = abs(_num(r.get("width")) - ref[scene]["width"]["richardson"])
                e_f = abs(_num(r.get("width")) - ref[scene]["width"]["finest"])
                lines.append(f"| {scene} | {variant} | {r['grid']} | {r['status']} | "
                             f"{_num(r.get('wall_s')):.3g} | {r.get('steps', '')} | "
                             f"{_num(r.get('peak_mb')):.0f} | {_num(r.get('width')):.6f} | "
                             f"{e_r:.2e} | {e_f:.2e} |")
                if r["status"] == "ok" and e_r > 0:
                    xs.append(_num(r["wall_s"]))
                    ys.append(e_r)
            if xs:
                ax.loglog(xs, ys, "o-", color=COLOURS[variant], label=LABELS.get(variant, variant))
        ax.set_title(f"{scene}\n(extrapolated from {ref[scene]['grid']} and the next coarser)",
                     fontsize=8)
        ax.set_xlabel("solver wall time [s]")
        ax.set_ylabel("|width - Richardson extrapolation|", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    import textwrap

    grids = sorted({r["grid"] for r in rows}, key=lambda g: int(g.split("x")[0]))
    title = (f"work-precision: the grids {grids[0]} ... {grids[-1]} from left to right on "
             f"each line (same discrete solution for every method); {machine}, a shared "
             "machine")
    fig.suptitle("\n".join(textwrap.wrap(title, 50 * max(len(scenes), 1))), fontsize=8)
    fig.tight_layout()
    fig.savefig(PNG, dpi=120)
    plt.close(fig)
    cost_figure(rows, PNG.with_name(PNG.stem + "-cost.png"), machine)
    return "\n".join(lines)


def matrix(rows: list[dict]) -> str:
    """The compact table: per scene and variant, wall time / peak memory / time per unknown
    on every grid (status where not ok)."""
    grids = sorted({r["grid"] for r in rows}, key=lambda g: int(g.split("x")[0]))
    out = ["| scene | method | " + " | ".join(grids) + " |", "|---|---|" + "---|" * len(grids)]
    for scene in SCENES:
        for variant in VARIANTS:
            cells = []
            for g in grids:
                key = (scene, variant, g)
                r = [x for x in rows if (x["scene"], x["variant"], x["grid"]) == key]
                if not r:
                    cells.append("")
                elif r[0]["status"] != "ok":
                    cells.append(r[0]["status"])
                else:
                    w, n = _num(r[0]["wall_s"]), _num(r[0]["N"])
                    cells.append(f"{w:.3g} s, {_num(r[0]['peak_mb']):.0f} MB, {1e6 * w / n:.0f} us")
            if any(cells):
                out.append(f"| {scene} | {LABELS.get(variant, variant)} | " + " | ".join(cells)
                           + " |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--grids", default=",".join(GRIDS))
    ap.add_argument("--finest", default="", help="an extra finest grid, e.g. 512x128")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--redo", action="store_true", help="rerun rows already in the csv")
    ap.add_argument("--report", action="store_true", help="only the table and the figure")
    ap.add_argument("--stem", default="work-precision",
                    help="docs/STEM.csv and docs/STEM.png (default work-precision)")
    args = ap.parse_args()
    global CSV, PNG
    CSV, PNG = ROOT / "docs" / f"{args.stem}.csv", ROOT / "docs" / f"{args.stem}.png"
    machine = (f"{platform.machine()}, {os.cpu_count()} cores, Python "
               f"{platform.python_version()}, {datetime.now(UTC):%Y-%m-%d %H:%M} UTC")
    rows = load()
    if not args.report:
        grids = args.grids.split(",") + ([args.finest] if args.finest else [])
        for scene in args.scenes.split(","):
            for variant in args.variants.split(","):
                for grid in grids:
                    done = [r for r in rows if (r["scene"], r["variant"], r["grid"]) ==
                            (scene, variant, grid)]
                    if done and not args.redo:
                        continue
                    rows = [r for r in rows if r not in done]
                    row = run_one(scene, variant, grid, args.repeats, args.timeout)
                    print(json.dumps(row), flush=True)
                    rows.append({k: row.get(k, "") for k in FIELDS})
                    save(rows)
                    if row["status"] == "unavailable":
                        break  # the other grids of this variant are unavailable too
                    if row["status"] != "ok":  # timed out or failed: a finer grid would too
                        break
    print(report(rows, machine))
    print()
    print(matrix(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
