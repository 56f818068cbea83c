"""Every shipped channel case on 32x8, 64x16, 128x32 and 256x64: does it converge, and do the
width and the surface ratio converge with the grid?

    python scripts/shipped_convergence.py [--out docs/shipped-cases.md] [--grids 32x8,...]

Each run is a separate `fvsolver run` process (figures off) with a time limit; the table
records the exit code, the steps on the final grid, the residual, the wetted width, the
fitted s_y/b_y, the largest local I and the fraction of cells where Barker-Gray's first-order
criterion fails, and the observed order of the width and of s_y/b_y from successive grids.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = ["parabola-29deg", "lab-parabola-dimensional", "asymmetric-polynomial",
         "validity-steep-linear", "validity-barker-gray", "validity-lab-like",
         "measured-section"]
GRIDS = [(32, 8), (64, 16), (128, 32), (256, 64)]


def run(case: str, ny: int, n: int, timeout: float) -> dict:
    from fvsolver.io.netcdf import read

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "fvsolver", "run", str(ROOT / "cases" / case), "--out",
               tmp, "--quiet", "--set", f"grid.ny={ny}", "--set", f"grid.nsigma={n}",
               "--set", "output.figures=false"]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            rc, err = proc.returncode, proc.stderr.strip().splitlines()[-1:] or [""]
        except subprocess.TimeoutExpired:
            rc, err = "timeout", [f"no outcome in {timeout:g} s"]
        wall = time.perf_counter() - t0
        row = {"case": case, "grid": f"{ny}x{n}", "rc": rc, "wall_s": wall, "error": err[0]}
        sol = Path(tmp) / "solution.nc"
        if rc == 0 and sol.exists():
            d, a = read(sol)
            row.update(steps=int(a["iterations"]), residual=float(a["residual"]),
                       width=float(a["width"]), r_fit=float(a["surface_ratio_fit"]),
                       r=float(a["surface_ratio"]), flux=float(a["flux"]),
                       I_max=float(np.max(d["inertial_number"])),
                       ill_posed=float(a.get("ill_posed_fraction", math.nan)))
        return row


def order(vals):
    """Observed orders from three successive grids: log2(|f1 - f2| / |f2 - f3|)."""
    out = [""] * len(vals)
    for k in range(2, len(vals)):
        a, b, c = vals[k - 2], vals[k - 1], vals[k]
        if None in (a, b, c) or b == c or a == b:
            continue
        out[k] = f"{math.log2(abs(a - b) / abs(b - c)):.2f}"
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "shipped-cases.md"))
    ap.add_argument("--grids", default=",".join(f"{a}x{b}" for a, b in GRIDS))
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    args = ap.parse_args()
    grids = [tuple(int(v) for v in g.split("x")) for g in args.grids.split(",")]
    lines = [
        "# Shipped cases: convergence from 32x8 to 256x64",
        "",
        f"Made by `python scripts/shipped_convergence.py` on {date.today()} ("
        f"{platform.machine()} machine, {platform.processor() or 'cpu'}, Python "
        f"{platform.python_version()}); each run is a separate `fvsolver run` process, figures "
        "off, so the wall time includes the start-up (about 1-2 s).",
        "",
        "Columns: exit code, steps on the final grid, max residual, wetted width (units of W), "
        "fitted s_y/b_y against the asymptotic r, the largest local inertial number, the "
        "fraction of cells where Barker-Gray's first-order criterion fails for mu1, and the "
        "observed orders of the width and of s_y/b_y from three successive grids.",
        "",
    ]
    for case in args.cases.split(","):
        rows = []
        for ny, n in grids:
            row = run(case, ny, n, args.timeout)
            print(row, flush=True)
            rows.append(row)
        ow = order([r.get("width") for r in rows])
        orr = order([r.get("r_fit") for r in rows])
        lines += [f"## {case}", "",
                  "| grid | rc | steps | residual | width | s_y/b_y (r) | max I | ill-posed | "
                  "order width | order s_y/b_y | wall s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for k, r in enumerate(rows):
            if r["rc"] == 0:
                lines.append(
                    f"| {r['grid']} | 0 | {r['steps']} | {r['residual']:.1e} | "
                    f"{r['width']:.6f} | {r['r_fit']:.5f} ({r['r']:.4f}) | {r['I_max']:.3g} | "
                    f"{100 * r['ill_posed']:.2g} % | {ow[k]} | {orr[k]} | {r['wall_s']:.1f} |")
            else:
                lines.append(f"| {r['grid']} | {r['rc']} | | | | | | | | | {r['wall_s']:.1f} |")
                lines.append(f"|  | {r['error'][:160]} |||||||||")
        lines.append("")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
