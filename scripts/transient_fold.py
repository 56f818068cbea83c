"""Past the fold: the reference scene integrated in physical time at Fr beyond the fold of
the steady branch (docs/transient.md). Writes one .npz of diagnostics per run and a figure.

    python scripts/transient_fold.py OUTDIR --froude 4 6 10 --grids 32x8 64x16 --t-end 2000
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fvsolver.api import load_case
from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.front.transient_run import diagnostics, figure
from fvsolver.solvers.full import FullProblem
from fvsolver.solvers.full.starts import initial_state
from fvsolver.solvers.full.transient import TransientSettings, integrate


def run(case_dir, fr, ny, n, t_end, wall, out: Path):
    c = load_case(case_dir, {"flow.froude": fr, "grid.ny": ny, "grid.nsigma": n})
    start = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, fr, c.I_char, n, ny)
    asym = solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon, c.I_char)
    x0 = initial_state(start, asym)
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, fr, c.I_char, n, ny,
                       control="area", area=start.area_of(x0))
    series = [(0.0, diagnostics(prob, x0))]
    umax = []

    def on_step(t, x, dt, info):
        d = diagnostics(prob, x)
        d["dt"] = dt
        d["u_max"] = float(np.max(prob.unpack(x)["u"]))
        series.append((t, d))

    t0 = time.perf_counter()
    status, why = "?", ""
    try:
        r = integrate(prob, x0, TransientSettings(t_end=t_end, max_wall_time_s=wall),
                      on_step=on_step)
        status = r.status
    except SolverError as exc:
        status, why = "failed", str(exc)
    wall_s = time.perf_counter() - t0
    tag = f"fr{fr:g}-{ny}x{n}"
    keys = list(series[-1][1])
    np.savez(out / f"{tag}.npz", t=[s[0] for s in series],
             **{k: [s[1].get(k, np.nan) for s in series] for k in keys})
    figure(out / f"{tag}.png", series, f"reference scene, Fr = {fr:g}, {ny} x {n} (ny x nsigma)")
    info = {"froude": fr, "grid": [ny, n], "status": status, "why": why, "steps": len(series) - 1,
            "t": series[-1][0], "wall_s": wall_s, "final": series[-1][1]}
    print(json.dumps(info), flush=True)
    del umax
    return info


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--case", default="cases/parabola-29deg")
    ap.add_argument("--froude", type=float, nargs="+", default=[4.0, 6.0, 10.0])
    ap.add_argument("--grids", nargs="+", default=["32x8", "64x16"])
    ap.add_argument("--t-end", type=float, default=2000.0)
    ap.add_argument("--wall", type=float, default=300.0)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for g in a.grids:
        ny, n = (int(v) for v in g.split("x"))
        for fr in a.froude:
            rows.append(run(a.case, fr, ny, n, a.t_end, a.wall, out))
    (out / "summary.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
