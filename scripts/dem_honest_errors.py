"""Checks of a DEM run's coarse-graining on its own dumps (docs/dem.md):

1. disjoint groups: the steady dumps split into G groups of consecutive snapshots, each
   coarse-grained and fitted as a run of its own; the scatter of each fitted constant over
   the groups against the errors the fits report (their RMS);
2. kernel width: the fields and the laws at w = 0.5, 1, 2 d, over the cells every width
   uses, with their errors.

    python scripts/dem_honest_errors.py CASE_DIR DUMP_DIR --from 1.5 [--groups 8]
        [--window 0.3] [--widths 0.5,1,2] [--out table.md]

Only the public pieces of fvsolver.dem are used: Dumps, coarse_grain, valid_cells,
cell_positions, fit_laws.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from fvsolver.dem.coarse import Dumps
from fvsolver.dem.fields import cell_positions, coarse_grain, valid_cells
from fvsolver.dem.laws import fit_laws
from fvsolver.dem.scene import build_scene
from fvsolver.io.case import load_case


def steady_dumps(folder: Path, t_from: float, dt: float) -> list[Path]:
    def step(p: Path) -> int:
        return int(re.findall(r"\d+", p.name)[0])

    paths = sorted(folder.glob("dump.*.txt"), key=step)
    return [p for p in paths if step(p) * dt >= t_from - 1e-9]


def fit(paths, scene, case, width, window, form="constant"):
    result, attrs = coarse_grain(Dumps(paths), scene, case.ny, case.nsigma, width, window)
    cells = valid_cells(result, scene, width)
    if cells.sum() < 3:  # no cell whose kernel fits in the flow at this width
        return result, attrs, cells, {}
    fits = fit_laws(result["fields"], cells, cell_positions(result, scene), width,
                    result["replicates"])
    out = {}
    for name, rows in fits.items():
        row = next((r for r in rows if r["law"] == form), None)
        if row is not None:
            out[name] = (row["params"]["value"], row["errors"]["value"], rows[0])
    return result, attrs, cells, out


def groups_table(paths, scene, case, groups: int, window) -> list[str]:
    chunks = np.array_split(np.arange(len(paths)), groups)
    est, err = {}, {}
    for chunk in chunks:
        _, attrs, cells, out = fit([paths[k] for k in chunk], scene, case, scene.d, window)
        for name, (v, e, _) in out.items():
            est.setdefault(name, []).append(v)
            err.setdefault(name, []).append(e)
    lines = ["| coefficient (constant form) | mean over groups | scatter (std) | reported "
             "error (RMS) | ratio |", "|---|---|---|---|---|"]
    for name in est:
        sd = float(np.std(est[name], ddof=1))
        rep = float(np.sqrt(np.mean(np.square(err[name]))))
        lines.append(f"| {name} | {np.mean(est[name]):.4f} | {sd:.4f} | {rep:.4f} | "
                     f"{sd / rep:.2f} |")
    return lines


def width_table(paths, scene, case, widths, window) -> list[str]:
    runs = []
    for w in widths:
        result, attrs, cells, out = fit(paths, scene, case, w * scene.d, window)
        runs.append((w, result, cells, out))
    used = [r for r in runs if r[2].sum() >= 3]
    common = np.logical_and.reduce([r[2] for r in used])
    skipped = [f"{r[0]:g} d" for r in runs if r[2].sum() < 3]
    lines = [f"Cells every width with cells uses: {int(common.sum())}"
             + (f"; no cell fits the kernel of {', '.join(skipped)}" if skipped else "")
             + ".", "",
             "| w / d | phi | u / U | p / P | I | mu1 | N1 | N2 | best mu1 law (all its cells) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for w, result, _cells, out in used:
        f = result["fields"]
        row = [f"{w:g}"]
        for name in ("phi", "u", "p", "inertial_number", "mu1", "N1", "N2"):
            # the mean over the common cells, its error from the windows' scatter of that
            # mean (the cells correlate: their own errors do not add up independently)
            per_window = f[name + "_window"][:, common].mean(axis=1)
            mean = float(np.mean(f[name][common]))
            err = float(np.std(per_window, ddof=1) / np.sqrt(per_window.size))
            row.append(f"{mean:.4f} +- {err:.4f}")
        best = out.get("mu1", (None, None, None))[2]
        params = {k: round(v, 4) for k, v in best["params"].items()} if best else {}
        row.append(f"{best['law']} {json.dumps(params)}" if best else "none")
        lines.append("| " + " | ".join(row) + " |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case_dir")
    ap.add_argument("dump_dir")
    ap.add_argument("--from", dest="t_from", type=float, required=True,
                    help="first time (s) of the steady part")
    ap.add_argument("--groups", type=int, default=8)
    ap.add_argument("--window", type=float, default=None)
    ap.add_argument("--widths", default="0.5,1,2")
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    case = load_case(args.case_dir)
    scene = build_scene(case)
    paths = steady_dumps(Path(args.dump_dir), args.t_from, scene.dt)
    text = [f"{len(paths)} dumps from t = {args.t_from:g} s; window "
            + (f"{args.window:g} s" if args.window else "automatic"), "",
            f"Disjoint groups ({args.groups}):", ""]
    if args.groups > 1:
        text += groups_table(paths, scene, case, args.groups, args.window)
    text += ["", "Kernel widths:", ""]
    text += width_table(paths, scene, case, [float(w) for w in args.widths.split(",")],
                        args.window)
    out = "\n".join(text) + "\n"
    print(out)
    if args.out:
        Path(args.out).write_text(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
