"""Why a branch ends: the fold's null vector and the edge force balance (docs/edge.md).

    python scripts/edge_folds.py scenes [--grid 32x8] [--only NAME,...] [--name scenes.csv]
    python scripts/edge_folds.py cached            # the folds of scripts/edge_study.py solve

``scenes``: for each scene (laws mu1 Jop / linear / Barker-Gray, theta, N1, N2, eps) the Fr
branch from the Fr = 0 steady state to its first fold (pseudo-arclength on the symmetric
half, scripts/fold_study.py follow_fr), and at the fold:

- the null vector: the right singular vector of the smallest singular value of the scaled
  whole-domain Jacobian D_r J D_c (as fvsolver.solvers.full.diagnostics scales it), by
  inverse iteration on (J^T J)^-1; the share of its squared norm per row block (u, v, w, p,
  s, contact lines) and per column band (edge: the 2 columns next to each contact line,
  next: the next 4, centre: the rest);
- at its peak (the u entry of largest |.|): the cell, the local I and mu1(I)/sup mu1, the
  x-inertia -Fr^2 (eps v u_y + w u_z) there (the residual at Fr minus that at Fr = 0);
- the surface-layer balance (docs/edge.md): in the top cell the friction reserve
  sup(mu1)/C - tan(theta) against the inertia there.

``predict`` adds fvsolver.asymptotic.edge's estimate to a scenes csv; ``surface`` the
surface-layer bound from the Fr = 0 state.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent))

from edge_study import band_of, cache_path, problem_of  # noqa: E402
from fold_study import JOP, follow_fr, grid_of, write  # noqa: E402
from validity import law_for  # noqa: E402

from fvsolver.asymptotic import edge  # noqa: E402
from fvsolver.errors import SolverError  # noqa: E402
from fvsolver.io.case import load_case  # noqa: E402
from fvsolver.model.rheology import make_rheology  # noqa: E402
from fvsolver.solvers.full import solve_full  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BG = {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279, "mu_inf": 0.05,
      "alpha": 1.9}


def scenes():
    """(name, theta_deg, eps, N1, N2, mu1 table): at least 12 scenes."""
    ref = (29.0, 0.09, 0.1, -0.1)
    out = [("reference", *ref, JOP),
           ("N1=0", 29.0, 0.09, 0.0, -0.1, JOP),
           ("N1=0.2", 29.0, 0.09, 0.2, -0.1, JOP),
           ("N2=-0.03", 29.0, 0.09, 0.1, -0.03, JOP),
           ("N2=-0.2", 29.0, 0.09, 0.1, -0.2, JOP),
           ("theta=28", 28.0, 0.09, 0.1, -0.1, JOP),
           ("theta=27", 27.0, 0.09, 0.1, -0.1, JOP),
           ("eps=0.06", 29.0, 0.06, 0.1, -0.1, JOP),
           ("eps=0.12", 29.0, 0.12, 0.1, -0.1, JOP),
           ("jop x=0.2", *ref, law_for("jop", 0.2, -0.1)),
           ("linear x=0.07", *ref, law_for("linear", 0.07, -0.1)),
           ("linear x=0.2", *ref, law_for("linear", 0.2, -0.1)),
           ("barker-gray mu_inf=0.05", *ref, BG),
           ("barker-gray mu_inf=0.01", *ref, {**BG, "mu_inf": 0.01}),
           ]
    return out


def make_scene(theta, eps, n1, n2, mu1):
    case = load_case(ROOT / "cases" / "parabola-29deg",
                     [f"flow.theta_deg={theta}", f"flow.epsilon={eps}"])
    rh = make_rheology({"mu1": mu1, "N1": {"law": "constant", "value": n1},
                        "N2": {"law": "constant", "value": n2}})
    # the case's I_char belongs to the case's laws: rebuild the case with these laws
    table = {k: dict(v) if isinstance(v, dict) else v for k, v in case.resolved.items()}
    table["rheology"] = {"mu1": mu1, "N1": {"law": "constant", "value": n1},
                         "N2": {"law": "constant", "value": n2}}
    case = load_case(table)
    return case, rh


# ---- the null vector -----------------------------------------------------------------------
def null_vector(prob, x, iterations: int = 30):
    """(sigma_min, v, D_c): smallest singular value and right singular vector of the scaled
    Jacobian D_r J D_c (fvsolver.solvers.full.diagnostics), v in scaled unknowns."""
    jac = prob.jacobian(x).tocsc()
    dcv = prob.scales(x)
    rmax = np.asarray(abs(jac).max(axis=1).todense()).ravel()
    dr = sp.diags(1.0 / np.where(rmax > 0, rmax, 1.0))
    js = (dr @ jac @ sp.diags(dcv)).tocsc()
    lu = spla.splu(js)
    v = np.random.default_rng(0).standard_normal(js.shape[0])
    v /= np.linalg.norm(v)
    lam = 1.0
    for _ in range(iterations):
        w = lu.solve(lu.solve(v, trans="T"))
        lam = float(np.linalg.norm(w))
        v = w / lam
    return 1.0 / math.sqrt(lam), v, dcv


def shares(prob, v) -> dict:
    """Share of |v|^2 per block and per column band (u, v, w, p, s entries by column)."""
    out = {}
    tot = float(np.sum(v**2))
    ny = prob.ny
    band_sq = np.zeros(3)
    for name, (a, b) in prob.offsets.items():
        part = v[a:b]
        out[f"share_{name}"] = float(np.sum(part**2)) / tot
        shape = prob.shapes[name]
        if not shape:
            band_sq[0] += float(np.sum(part**2))  # the contact lines belong to the edge
            continue
        arr = part.reshape(shape)
        nj = arr.shape[-1]
        j = np.arange(nj)
        d = np.minimum(j, (ny - 2 if nj == ny - 1 else ny - 1) - j)
        bands = band_of(d)
        sq = arr**2 if arr.ndim == 1 else np.sum(arr**2, axis=0)
        for k in range(3):
            band_sq[k] += float(np.sum(sq[bands == k]))
    for k, name in enumerate(("edge", "next", "centre")):
        out[f"share_band_{name}"] = float(band_sq[k] / tot)
    out["share_contact"] = out.pop("share_yl") + out.pop("share_yr")
    return out


def analyse(prob, x) -> dict:
    """The fold state x of the whole-domain FullProblem prob (its froude the fold's)."""
    t0 = time.perf_counter()
    smin, v, dcv = null_vector(prob, x)
    row = {"sigma_min": smin, **shares(prob, v)}
    a, b = prob.offsets["u"]
    vu = v[a:b].reshape(prob.shapes["u"])
    k, j = np.unravel_index(int(np.argmax(np.abs(vu))), vu.shape)
    _, f = prob.fields(x)
    rh = prob.rheology
    i_loc = float(f["inertial_number"][k, j])
    i0 = rh.steady_inertial_number(prob.theta).I0
    sup = edge.mu1_sup(rh.mu1)  # mu1(I0) for a law without bound ("mu1/sup" is mu1/mu1(I0))
    sup = sup if math.isfinite(sup) else float(rh.mu1(i0))
    inert = (prob.blocks(x)["x"] - replace(prob, froude=0.0).blocks(x)["x"])
    c = float(rh.C(i0))
    reserve = sup / c - math.tan(prob.theta)
    top = prob.nsigma - 1
    row.update({"peak_k": int(k), "peak_j": int(j), "peak_from_top": int(top - k),
                "peak_I": i_loc, "peak_mu1_over_sup": float(rh.mu1(i_loc)) / sup,
                "peak_inertia_x": float(inert[k, j]),
                "reserve": reserve,
                "top_inertia_edge": float(np.max(inert[top, [0, 1, -2, -1]])),
                "top_inertia_max": float(np.max(inert[top])),
                "top_inertia_centre": float(inert[top, prob.ny // 2]),
                "top_I_edge": float(np.max(f["inertial_number"][top, [0, 1, -2, -1]])),
                "top_mu1_over_sup_edge": float(rh.mu1(float(np.max(
                    f["inertial_number"][top, [0, 1]])))) / sup,
                "null_s": round(time.perf_counter() - t0, 1)})
    return row


def fr0_row(prob, x) -> dict:
    """Fr = 0 numbers: max |v|, the top cells' I and mu1/sup next to the contact lines."""
    _, f = prob.fields(x)
    st = prob.unpack(x)
    top = prob.nsigma - 1
    sup = edge.mu1_sup(prob.rheology.mu1)
    if not math.isfinite(sup):
        sup = float(prob.rheology.mu1(prob.rheology.steady_inertial_number(prob.theta).I0))
    i_e = float(np.max(f["inertial_number"][top, [0, 1, -2, -1]]))
    return {"max_v0": float(np.max(np.abs(st["v"]))), "max_u0": float(np.max(st["u"])),
            "top_I_edge0": i_e, "top_mu1_over_sup_edge0": float(prob.rheology.mu1(i_e)) / sup,
            "width0": float(st["yr"] - st["yl"])}


def fold_row(case, rh, ny, n, a=0.0):
    """Fr = 0 state, the branch to the first fold, and analyse() there."""
    t0 = time.perf_counter()
    sol = solve_full(case.channel, rh, case.theta, case.epsilon, 0.0, ny=ny, nsigma=n,
                     tol=1e-10, clustering=a)
    make, br, _ = follow_fr(sol.problem, sol.x, max_folds=1, fr_max=15.0)
    row = {"wall_s": None, **fr0_row(sol.problem, sol.x)}
    if not br.folds:
        row.update({"Fr_fold": None, "ended": br.reason, "last_Fr": br.points[-1].lam})
    else:
        fo = br.folds[0]
        prob = make(fo.lam).full
        row.update({"Fr_fold": fo.lam, "ended": "fold", **analyse(prob, make(fo.lam).expand(
            fo.x))})
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def scenes_csv(args) -> str:
    tail = f"-a{args.clustering:g}" if args.clustering else ""
    return args.name or f"scenes-{args.grid}{tail}.csv"


def part_scenes(args):
    ny, n = grid_of(args.grid)
    rows = []
    only = set(args.only.split(",")) if args.only else None
    for name, theta, eps, n1, n2, mu1 in scenes():
        if only and name not in only:
            continue
        case, rh = make_scene(theta, eps, n1, n2, mu1)
        st = rh.steady_inertial_number(case.theta)
        x = float(st.I0 * rh.mu1.derivative(st.I0) / rh.mu1(st.I0))
        row = {"scene": name, "theta_deg": theta, "eps": eps, "N1": n1, "N2": n2,
               "mu1": mu1["law"], "x_slope": x, "I0": st.I0, "grid": args.grid,
               "clustering": args.clustering, **prediction(case)}
        try:
            row.update(fold_row(case, rh, ny, n, args.clustering))
        except (SolverError, RuntimeError, ValueError) as exc:
            row["ended"] = f"failed: {exc}"[:200]
        rows.append(row)
        print({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()},
              flush=True)
        write(Path(args.out) / scenes_csv(args), rows)


def prediction(case) -> dict:
    p = edge.predicted_froude_limit(case)
    return {"Fr_pred": p.froude, "growth_reserve": p.reserve, "deceleration0": p.demand,
            "I_over_I0_at_reserve": p.i_ratio,
            "surface_reserve": edge.mu1_sup(case.rheology.mu1) / float(case.rheology.C(
                case.steady.I0)) - math.tan(case.theta)}


def part_predict(args):
    """The a-priori estimate added to a scenes csv written by ``scenes`` (no solve)."""
    path = Path(args.out) / scenes_csv(args)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    table = {s[0]: s for s in scenes()}
    for r in rows:
        _, theta, eps, n1, n2, mu1 = table[r["scene"]]
        case, _ = make_scene(theta, eps, n1, n2, mu1)
        r.update(prediction(case))
        for k in [k for k in r if k.startswith(("Fr_pred_", "pred_", "demand0"))]:
            del r[k]
        fold = float(r["Fr_fold"]) if r.get("Fr_fold") else math.nan
        r["fold_over_pred"] = fold / r["Fr_pred"]
        print(r["scene"], f"Fr* {fold:.4g} predicted {r['Fr_pred']:.4g} ratio "
              f"{r['fold_over_pred']:.3f}")
    write(path, rows)


def part_surface(args):
    """The surface-layer bound Fr^2 max(-A)_top <= sup mu1/C - tan(theta) with A of the
    Fr = 0 state (the top cells' x-row inertia per Fr^2), against the fold of the scenes
    csv: docs/edge.md shows it does not bind."""
    ny, n = grid_of(args.grid)
    with (Path(args.out) / f"scenes-{args.grid}.csv").open() as fh:
        folds = {r["scene"]: r for r in csv.DictReader(fh)}
    rows = []
    for name, theta, eps, n1, n2, mu1 in scenes():
        case, rh = make_scene(theta, eps, n1, n2, mu1)
        sol = solve_full(case.channel, rh, case.theta, case.epsilon, 0.0, ny=ny, nsigma=n,
                         tol=1e-10)
        p = sol.problem
        demand = (replace(p, froude=1.0).blocks(sol.x)["x"]
                  - replace(p, froude=0.0).blocks(sol.x)["x"])[-1]
        i0 = rh.steady_inertial_number(case.theta).I0
        reserve = edge.mu1_sup(rh.mu1) / float(rh.C(i0)) - math.tan(case.theta)
        bound = math.sqrt(reserve / demand.max()) if demand.max() > 0 else math.inf
        fold = float(folds[name]["Fr_fold"]) if name in folds else math.nan
        rows.append({"scene": name, "grid": args.grid, "reserve": reserve,
                     "max_top_deceleration0": float(demand.max()),
                     "column": int(np.argmax(demand)), "Fr_bound": bound, "Fr_fold": fold,
                     "bound_over_fold": bound / fold})
        print(rows[-1], flush=True)
    write(Path(args.out) / f"surface-bound-{args.grid}.csv", rows)


def part_cached(args):
    """analyse() at the folds cached by scripts/edge_study.py solve (reference scene)."""
    from fold_study import scene

    case, rh = scene()
    rows = []
    for a in (float(v) for v in args.clusterings.split(",")):
        for g in args.grids.split(","):
            path = cache_path(Path(args.cache), a, g)
            if not path.is_file():
                continue
            c = np.load(path)
            if "fold_lam" not in c:
                continue
            ny, n = grid_of(g)
            prob = replace(problem_of(case, rh, ny, n, a), froude=float(c["fold_lam"]))
            row = {"clustering": a, "grid": g, "Fr_fold": float(c["fold_lam"]),
                   **analyse(prob, c["fold_x"])}
            rows.append(row)
            print({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()},
                  flush=True)
    write(Path(args.out) / "null-reference.csv", rows)


def main():
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("scenes", "cached", "predict", "surface"))
    ap.add_argument("--grid", default="32x8")
    ap.add_argument("--grids", default="32x8,64x16,128x32")
    ap.add_argument("--clusterings", default="0,0.5,0.7,0.85")
    ap.add_argument("--only", default="")
    ap.add_argument("--clustering", type=float, default=0.0, help="scenes: [grid] clustering")
    ap.add_argument("--name", default="")
    ap.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "edge-study-cache"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "edge"))
    args = ap.parse_args()
    {"scenes": part_scenes, "cached": part_cached, "predict": part_predict,
     "surface": part_surface}[args.part](args)


if __name__ == "__main__":
    main()
