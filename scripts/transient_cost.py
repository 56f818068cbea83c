"""Cost of the transient against pseudo-time relaxation (docs/transient.md): the same
problem (reference scene, area control at the asymptotic state's area), the same start.

    python scripts/transient_cost.py --froude 2 --grids 32x8 64x16
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from fvsolver.api import load_case
from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.solvers.full import FullProblem, pseudo_time
from fvsolver.solvers.full.starts import initial_state
from fvsolver.solvers.full.transient import TransientSettings, integrate


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="cases/parabola-29deg")
    ap.add_argument("--froude", type=float, default=2.0)
    ap.add_argument("--grids", nargs="+", default=["32x8", "64x16"])
    ap.add_argument("--tol", type=float, default=1e-8)
    a = ap.parse_args()
    for g in a.grids:
        ny, n = (int(v) for v in g.split("x"))
        c = load_case(a.case, {"flow.froude": a.froude, "grid.ny": ny, "grid.nsigma": n})
        p0 = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, a.froude, c.I_char, n, ny)
        x0 = initial_state(p0, solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon,
                                                c.I_char))
        prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, a.froude, c.I_char, n,
                           ny, control="area", area=p0.area_of(x0))
        r0 = float(np.max(np.abs(prob.residual(x0))))
        marks = []
        w0 = time.perf_counter()

        def on_step(t, x, dt, info, marks=marks, w0=w0):
            marks.append((t, time.perf_counter() - w0))

        r = integrate(prob, x0, TransientSettings(tol=a.tol), on_step=on_step)
        wall_t = time.perf_counter() - w0
        t100 = next((w for t, w in marks if t >= 100.0), math.nan)
        w0 = time.perf_counter()
        try:
            s = pseudo_time(prob, x0, tol=a.tol, max_iter=2000)
            ps = {"steps": s.iterations, "wall_s": time.perf_counter() - w0,
                  "jacobians": s.counts.get("jacobians")}
        except Exception as exc:  # report, do not hide
            ps = {"failed": str(exc)[:200], "wall_s": time.perf_counter() - w0}
        decades = math.log10(r0 / a.tol)
        print(json.dumps({"grid": g, "froude": a.froude, "decades": decades,
                          "transient": {"status": r.status, "steps": r.steps, "t_final": r.t,
                                        "wall_s": wall_t, "wall_to_t100_s": t100,
                                        "jacobians": r.counts["jacobians"],
                                        "factorisations": r.counts["factorisations"],
                                        "rejected": r.counts["rejected"]},
                          "pseudo_time": ps}), flush=True)


if __name__ == "__main__":
    main()
