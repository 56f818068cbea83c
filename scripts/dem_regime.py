"""Which laws and edge resolutions reach a steady state in the paper's DEM regime (29 deg,
eps = 0.09, Fr ~ 10), and how much each moves the surface ratio, the width and the vortices.

    PYTHONPATH=. python scripts/dem_regime.py [--grids 32x8,64x16] [--clustering 0,0.7]
        [--fr 10] [--only NAME,...] [--out docs/dem-regime.csv]

For every law below and every grid and column clustering, the steady state at Fr = 0 is
followed in Fr on the symmetric half by pseudo-arclength continuation
(fvsolver.solvers.full.arclength.continue_arclength) towards --fr, stopping at the first fold.
Each row: the law, its slope x = I mu1'/mu1 at I0 and its reserve mu1/C - tan(theta) at large
I, how the walk ended (reached, or the fold Fr*), and at Fr = 0 and at the end point the
width, the surface ratios (all columns weighted by width, and the central |xi - 1/2| <= 0.3)
and the vortex strength max psi/eps in the right half. docs/results.md discusses the table.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from pathlib import Path

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.figures.plots import streamfunction
from fvsolver.io.case import load_case
from fvsolver.model import columns
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import solve_full
from fvsolver.solvers.full.arclength import continue_arclength
from fvsolver.solvers.full.families import family
from fvsolver.solvers.full.stability import stability, whole

ROOT = Path(__file__).resolve().parents[1]
THETA = 29.0
EPS = 0.09
N1, N2 = 0.1, -0.1
C = 1.0 + (N1 - N2) / 3.0


def linear_through_jop_i0(x: float) -> dict:
    """mu1 = a + b I with the Jop law's steady I0 (mu1(I0) = C tan(theta)) and slope x."""
    i0 = make_rheology({"mu1": LAWS["jop (glass beads)"], "N1": N1, "N2": N2}) \
        .steady_inertial_number(math.radians(THETA)).I0
    mu0 = C * math.tan(math.radians(THETA))
    return {"law": "linear", "a": mu0 * (1.0 - x), "b": x * mu0 / i0}


LAWS = {
    "jop (glass beads)": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
    "barker-gray mu_inf 0.05": {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643,
                                "I_0": 0.279, "mu_inf": 0.05, "alpha": 1.9},
    "barker-gray mu_inf 0.2": {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643,
                               "I_0": 0.279, "mu_inf": 0.2, "alpha": 1.9},
}


def all_laws() -> dict:
    out = dict(LAWS)
    for x in (0.2, 0.7):
        out[f"linear x = {x:g} (Jop's I0)"] = linear_through_jop_i0(x)
    return out


def describe(prob, x) -> dict:
    full, xf = whole(prob, x)
    grid, f = full.fields(xf)
    st = full.unpack(xf)
    psi = streamfunction(grid.z, f["v"]) / full.epsilon
    right = slice(full.ny // 2, full.ny)
    big = np.max(np.abs(psi[:, right]))
    signed = float(psi[:, right].flat[np.argmax(np.abs(psi[:, right]))])
    return {"width": float(st["yr"] - st["yl"]),
            "r_all": columns.surface_ratio_fit(grid.xi, grid.b, grid.s),
            "r_central": columns.surface_ratio_fit(grid.xi, grid.b, grid.s,
                                                   band=columns.CENTRAL_BAND),
            "psi_dominant": signed if big > 0 else 0.0, "max_u": float(np.max(f["u"]))}


def run(name, law, ny, n, a, fr_target):
    case = load_case(ROOT / "cases" / "parabola-29deg",
                     [f"flow.theta_deg={THETA}", f"flow.epsilon={EPS}"])
    rh = make_rheology({"mu1": law, "N1": N1, "N2": N2})
    theta = math.radians(THETA)
    st = rh.steady_inertial_number(theta)
    x_slope = float(st.I0 * rh.mu1.derivative(st.I0) / rh.mu1(st.I0))
    big = 1e4
    reserve = float(rh.mu1(big) / rh.C(big) - math.tan(theta))
    row = {"law": name, "x_slope": round(x_slope, 4), "I0": round(st.I0, 4),
           "reserve_at_I_1e4": round(reserve, 4), "grid": f"{ny}x{n}", "clustering": a}
    t0 = time.perf_counter()
    try:
        sol = solve_full(case.channel, rh, theta, EPS, 0.0, ny=ny, nsigma=n, tol=1e-10,
                         clustering=a)
    except SolverError as exc:
        row.update(ended=f"no Fr = 0 state: {str(exc)[:120]}")
        return row
    make = family(sol.problem, "froude", half=True)
    hp = make(0.0)
    x0 = hp.restrict(sol.x)
    row.update({f"{k}_Fr0": v for k, v in describe(hp, x0).items()})
    res = continue_arclength(make, 0.0, x0, fr_target, tol=1e-10, max_steps=120)
    row["ended"] = res.status
    if res.reached:
        row["Fr_end"] = fr_target
        mu = stability(make(fr_target), res.x, k=6)
        row["stable"] = bool(mu.real.max() < 0)
        row.update({f"{k}_end": v for k, v in describe(make(fr_target), res.x).items()})
    elif res.status == "fold":
        row["Fr_end"] = res.fold_lam
        row.update({f"{k}_end": v for k, v in describe(make(res.lam), res.x).items()})
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="32x8,64x16")
    ap.add_argument("--clustering", default="0,0.7")
    ap.add_argument("--fr", type=float, default=10.0)
    ap.add_argument("--only", default="")
    ap.add_argument("--out", default=str(ROOT / "docs" / "dem-regime.csv"))
    args = ap.parse_args(argv)
    laws = all_laws()
    if args.only:
        laws = {k: v for k, v in laws.items() if any(o in k for o in args.only.split(","))}
    rows = []
    for g in args.grids.split(","):
        ny, n = (int(v) for v in g.split("x"))
        for a in (float(v) for v in args.clustering.split(",")):
            for name, law in laws.items():
                rows.append(run(name, law, ny, n, a, args.fr))
                print({k: (f"{v:.5g}" if isinstance(v, float) else v)
                       for k, v in rows[-1].items()}, flush=True)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    out = Path(args.out)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
