"""The contact-line columns: truncation error by tau-estimation, self-convergence and work
against precision, uniform against clustered columns (docs/edge.md).

    python scripts/edge_study.py solve [--clusterings 0,0.5,0.7,0.85] [--grids ...] [--fine 256x64]
    python scripts/edge_study.py tau
    python scripts/edge_study.py converge

``solve``: per clustering a and grid, the Fr = 0 steady state (solve_full from scratch, its
wall time recorded) and the Froude branch at eps = 0.09 followed from Fr = 0 by
pseudo-arclength continuation on the symmetric half to its first fold Fr*; on --fine only
the Fr = 0 state and the state at 0.99 Fr* of the grid twice coarser (that grid's state
there prolonged, Newton at fixed Fr). States go to --cache (not committed).

``tau``: for each grid N of --grids with its grid 2N solved, the 2N state interpolated to N's
unknowns by 4th-order Lagrange interpolation in (zeta, sigma) (both uniform; one-sided
4-point stencils next to the boundaries; the staggered positions that coincide are copied),
and the package's NumPy reference residual (reference_residual, clustering = a) evaluated on
grid N at Fr = 0 and at Fr = 0.99 Fr*_N. Max |R| per block and per column band: the 2
columns next to each contact line ("edge"), the next 4 ("next"), the rest ("centre").

``converge``: width, surface_ratio_fit (column-width weighted), surface_ratio_fit_central
(|xi - 1/2| <= 0.3) and max |psi| of the Fr = 0 states against the grid, observed orders,
and docs/edge-work-precision.png (error against wall time).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fold_study import follow_fr, grid_of, scene, write  # noqa: E402

from fvsolver.figures.plots import streamfunction  # noqa: E402
from fvsolver.model import columns  # noqa: E402
from fvsolver.solvers.full import prolong, solve_full  # noqa: E402
from fvsolver.solvers.full.arclength import newton  # noqa: E402
from fvsolver.solvers.full.families import family  # noqa: E402
from fvsolver.verification.reference import reference_residual  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BANDS = ("edge", "next", "centre")


# ---- 4th-order restriction of a fine state to the coarse grid's unknowns -------------------
def lagrange_weights(nodes: np.ndarray, t: float) -> np.ndarray:
    w = np.ones(nodes.size)
    for i, xi in enumerate(nodes):
        for j, xj in enumerate(nodes):
            if i != j:
                w[i] *= (t - xj) / (xi - xj)
    return w


def mid4(a: np.ndarray, axis: int) -> np.ndarray:
    """Values at fine cell centres i = 0..M-1 (position i + 1/2) to the M/2 coarse centres
    (position 2c + 1): cubic Lagrange on the 4 nearest fine centres, shifted inward at the
    ends (4th-order accurate for smooth data)."""
    a = np.moveaxis(np.asarray(a, dtype=float), axis, 0)
    m = a.shape[0]
    out = np.empty((m // 2,) + a.shape[1:])
    for c in range(m // 2):
        i0 = min(max(2 * c - 1, 0), m - 4)
        nodes = np.arange(i0, i0 + 4) + 0.5
        w = lagrange_weights(nodes, 2.0 * c + 1.0)
        out[c] = np.tensordot(w, a[i0:i0 + 4], axes=1)
    return np.moveaxis(out, 0, axis)


def restrict4(fine, xf: np.ndarray, coarse) -> np.ndarray:
    """The fine state at the coarse grid's unknowns (both FullProblems, ny and nsigma halved;
    the same clustering, so zeta is the common uniform coordinate)."""
    f = fine.unpack(xf)
    u = mid4(mid4(f["u"], 0), 1)
    p = mid4(mid4(f["p"], 0), 1)
    v = mid4(f["v"], 0)[:, 1::2]  # coarse xi-face j at fine face 2j + 1
    w = mid4(f["w"], 1)[1::2, :]  # coarse sigma-face k at fine face 2k + 1
    s = mid4(f["s"], 0)
    return coarse.pack(u, v, w, p, s, f["yl"], f["yr"])


def band_of(d: np.ndarray) -> np.ndarray:
    """Column band from the distance d (in columns) to the nearest contact line."""
    return np.where(d < 2, 0, np.where(d < 6, 1, 2))


def band_max(r: np.ndarray, faces: bool = False) -> list[float]:
    ny = r.shape[1] + (1 if faces else 0)
    j = np.arange(r.shape[1])
    d = np.minimum(j, (ny - 2 if faces else ny - 1) - j)
    b = band_of(d)
    return [float(np.max(np.abs(r[:, b == k]))) for k in range(3)]


# ---- states --------------------------------------------------------------------------------
def cache_path(cache: Path, a: float, g: str) -> Path:
    return cache / f"a{a:g}_{g}.npz"


def fr0_state(case, rh, ny, n, a):
    """(problem, Fr = 0 state, CPU seconds of this process for the solve): CPU time, not
    wall time, because the machine is shared (the wall time is a few times larger there)."""
    t0 = time.process_time()
    sol = solve_full(case.channel, rh, case.theta, case.epsilon, 0.0, ny=ny, nsigma=n,
                     tol=1e-10, clustering=a)
    return sol.problem, sol.x, time.process_time() - t0


def at_froude(prob, lams, xs, fr):
    """The whole-domain state at Fr from the branch point just below it (Newton, half)."""
    lams = np.asarray(lams, dtype=float)
    i = int(np.argmax(np.where(lams <= fr, lams, -np.inf)))
    hp = family(prob, "froude", half=True)(fr)
    x = newton(hp, hp.restrict(xs[i]), 1e-10)
    if x is None:
        raise RuntimeError(f"Newton at Fr = {fr} from the branch point at {lams[i]} failed")
    return hp.expand(x)


def part_solve(args):
    case, rh = scene()
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    fr0_state(case, rh, 32, 8, 0.0)  # compile
    grids = args.grids.split(",")
    for a in (float(v) for v in args.clusterings.split(",")):
        for g in grids:
            path = cache_path(cache, a, g)
            if path.is_file():
                continue
            ny, n = grid_of(g)
            prob, x0, wall0 = fr0_state(case, rh, ny, n, a)
            t0 = time.perf_counter()
            if g not in args.walk.split(","):  # only the state at 0.99 Fr* of the coarser
                fr, x = near_state(prob, cache_path(cache, a, grids[grids.index(g) - 1]))
                np.savez(path, x0=x0, cpu0=wall0, lams=[fr], xs=np.array([x]))
                print(f"a = {a:g} {g}: Fr = 0 in {wall0:.1f} s CPU, Fr = {fr:.5f} by Newton",
                      flush=True)
                continue
            make, br, _ = follow_fr(prob, x0, max_folds=1)
            wall_b = time.perf_counter() - t0
            pts = [p for p in br.points if p.tl > 0]
            f = br.folds[0]
            np.savez(path, x0=x0, cpu0=wall0, wall_branch=wall_b, fold_lam=f.lam,
                     fold_x=make(f.lam).expand(f.x), lams=[p.lam for p in pts],
                     xs=np.array([make(p.lam).expand(p.x) for p in pts]))
            print(f"a = {a:g} {g}: Fr = 0 in {wall0:.1f} s CPU, fold Fr* = {f.lam:.6f} "
                  f"({wall_b:.1f} s, {len(br.points)} points)", flush=True)
        if not args.fine:
            continue
        path = cache_path(cache, a, args.fine)
        if path.is_file() and "near_x" in np.load(path):
            continue
        ny, n = grid_of(args.fine)
        if path.is_file():  # the Fr = 0 state of `fr0`
            old = np.load(path)
            prob, x0, wall0 = problem_of(case, rh, ny, n, a), old["x0"], float(old["cpu0"])
        else:
            prob, x0, wall0 = fr0_state(case, rh, ny, n, a)
            print(f"a = {a:g} {args.fine}: Fr = 0 in {wall0:.1f} s CPU", flush=True)
        cpath = cache_path(cache, a, grids[-1])
        cy, cn = grid_of(grids[-1])
        cprob = replace(prob, ny=cy, nsigma=cn)
        c = dict(np.load(cpath))
        if "fold_lam" not in c:  # the last grid's own fold, near it only
            t0 = time.perf_counter()
            make, br = near_fold(cprob, cache_path(cache, a, grids[-2]))
            f = br.folds[0]
            pts = [p for p in br.points if p.tl > 0]
            c.update(fold_lam=f.lam, fold_x=make(f.lam).expand(f.x),
                     lams=np.concatenate([c["lams"], [p.lam for p in pts]]),
                     xs=np.concatenate([c["xs"], [make(p.lam).expand(p.x) for p in pts]]))
            np.savez(cpath, **c)
            print(f"a = {a:g} {grids[-1]}: fold Fr* = {f.lam:.6f} near it "
                  f"({time.perf_counter() - t0:.1f} s)", flush=True)
        fr = 0.99 * float(c["fold_lam"])
        xc = at_froude(cprob, c["lams"], c["xs"], fr)
        hp = family(prob, "froude", half=True)(fr)
        t0 = time.perf_counter()
        x = newton(hp, hp.restrict(prolong(cprob, xc, prob)), 1e-10)
        if x is None:
            raise SystemExit(f"a = {a:g} {args.fine}: Newton at Fr = {fr} failed")
        print(f"a = {a:g} {args.fine}: Fr = {fr:.5f} by Newton in "
              f"{time.perf_counter() - t0:.1f} s", flush=True)
        np.savez(path, x0=x0, cpu0=wall0, near_lam=fr, near_x=hp.expand(x))


def near_state(prob, coarse_path):
    """(Fr, whole state) of prob at 0.99 Fr* of the grid twice coarser: that grid's state
    there prolonged (bilinear), Newton at fixed Fr on the half."""
    c = np.load(coarse_path)
    cprob = replace(prob, ny=prob.ny // 2, nsigma=prob.nsigma // 2)
    fr = 0.99 * float(c["fold_lam"])
    xc = at_froude(cprob, c["lams"], c["xs"], fr)
    hp = family(prob, "froude", half=True)(fr)
    x = newton(hp, hp.restrict(prolong(cprob, xc, prob)), 1e-10)
    if x is None:
        raise SystemExit(f"{prob.ny}x{prob.nsigma}: Newton at Fr = {fr} failed")
    return fr, hp.expand(x)


def near_fold(prob, coarse_path):
    """The branch of prob near its fold only: the state of the grid twice coarser at 0.99 of
    its fold prolonged (bilinear), Newton at fixed Fr, arclength steps of 0.01 through the
    fold (as scripts/fold_study.py refine does)."""
    from fvsolver.solvers.full.arclength import Arclength, state_weights

    c = np.load(coarse_path)
    cprob = replace(prob, ny=prob.ny // 2, nsigma=prob.nsigma // 2)
    fr = 0.99 * float(c["fold_lam"])
    xc = at_froude(cprob, c["lams"], c["xs"], fr)
    make = family(prob, "froude", half=True)
    hp = make(fr)
    x = newton(hp, hp.restrict(prolong(cprob, xc, prob)), 1e-10)
    if x is None:
        raise SystemExit(f"{prob.ny}x{prob.nsigma}: Newton at Fr = {fr} failed")
    ac = Arclength(make, state_weights(hp, x), tol=1e-10)
    br = ac.follow(x, fr, ds=0.01, ds_max=0.02, max_steps=20, max_folds=1)
    if not br.folds:
        raise SystemExit(f"{prob.ny}x{prob.nsigma}: no fold near {fr} ({br.reason})")
    return make, br


def part_fr0(args):
    """Only the Fr = 0 state (and its CPU time) on --grids, where not cached."""
    case, rh = scene()
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    fr0_state(case, rh, 32, 8, 0.0)  # compile
    for a in (float(v) for v in args.clusterings.split(",")):
        for g in args.grids.split(","):
            path = cache_path(cache, a, g)
            if path.is_file():
                continue
            ny, n = grid_of(g)
            _, x0, cpu = fr0_state(case, rh, ny, n, a)
            np.savez(path, x0=x0, cpu0=cpu)
            print(f"a = {a:g} {g}: Fr = 0 in {cpu:.1f} s CPU", flush=True)


def fine_state(cache, a, g, fr, prob):
    """The whole state of grid g at Fr (0, or 0.99 Fr* of the grid twice coarser)."""
    c = np.load(cache_path(cache, a, g))
    if fr == 0.0:
        return c["x0"]
    if "near_x" in c:
        assert abs(float(c["near_lam"]) - fr) < 1e-12
        return c["near_x"]
    return at_froude(prob, c["lams"], c["xs"], fr)


def part_tau(args):
    case, rh = scene()
    cache = Path(args.cache)
    rows = []
    for a in (float(v) for v in args.clusterings.split(",")):
        for g in args.grids.split(","):
            ny, n = grid_of(g)
            gf = f"{2 * ny}x{2 * n}"
            if not (cache_path(cache, a, g).is_file() and cache_path(cache, a, gf).is_file()):
                continue
            coarse0 = problem_of(case, rh, ny, n, a)
            fine0 = problem_of(case, rh, 2 * ny, 2 * n, a)
            cn, cf = np.load(cache_path(cache, a, g)), np.load(cache_path(cache, a, gf))
            states = [("Fr = 0", 0.0)]
            if "fold_lam" in cn and ("lams" in cf or "near_x" in cf):
                states.append(("0.99 Fr*", 0.99 * float(cn["fold_lam"])))
            for label, fr in states:
                fine = replace(fine0, froude=fr)
                coarse = replace(coarse0, froude=fr)
                xf = fine_state(cache, a, gf, fr, fine)
                xc = restrict4(fine, xf, coarse)
                st = coarse.unpack(xc)
                t0 = time.perf_counter()
                ref = reference_residual(
                    st["u"], st["v"], st["w"], st["p"], st["s"], st["yl"], st["yr"],
                    channel=coarse.channel, rheology=coarse.rheology, theta=coarse.theta,
                    eps=coarse.epsilon, froude=fr, i_char=coarse.I_char,
                    delta=coarse.delta, clustering=a)
                t_ref = time.perf_counter() - t0
                ker = coarse.blocks(xc)
                # the solution's own convergence per band: grid N's state against the 2N
                # state at N's unknowns (the scheme converges at second order in the
                # solution while its pointwise residual does not: docs/edge.md)
                xn = fine_state(cache, a, g, fr, coarse)
                dn, dc = coarse.unpack(xn), coarse.unpack(xc)
                sol_diff = {}
                for k in ("u", "v", "w"):
                    scale = float(np.max(np.abs(dc[k])))
                    for name, v in zip(BANDS, band_max((dn[k] - dc[k]) / scale,
                                                       faces=(k == "v"))):
                        sol_diff[f"d{k}_{name}"] = v
                sol_diff["ds_edge"], _, sol_diff["ds_centre"] = band_max(
                    (dn["s"] - dc["s"])[None, :])
                sol_diff["d_width"] = abs((dn["yr"] - dn["yl"]) - (dc["yr"] - dc["yl"]))
                gap = max(float(np.max(np.abs(ref[k] - ker[k]))) for k in "xyzc")
                row = {"clustering": a, "grid": g, "state": label, "Fr": fr,
                       "ref_minus_kernel": gap, "ref_s": round(t_ref, 1),
                       "constraint": abs(ref["constraint"]),
                       "edges": float(np.max(np.abs(ref["edges"]))), **sol_diff}
                for k in "xyzc":
                    for name, v in zip(BANDS, band_max(ref[k], faces=(k == "y"))):
                        row[f"{k}_{name}"] = v
                for name in BANDS:
                    row[f"all_{name}"] = max(row[f"{k}_{name}"] for k in "xyzc")
                # a band fixed in xi (|xi - 1/2| <= 0.3) and rows away from the base and the
                # surface (1 <= k <= n - 2): where the solution is smooth
                mid = np.abs(coarse.xi_centres - 0.5) <= columns.CENTRAL_BAND
                for k in "xzc":
                    row[f"{k}_mid_inner"] = float(np.max(np.abs(ref[k][1:-1, mid])))
                    row[f"{k}_edge_inner"] = band_max(ref[k][1:-1])[0]
                # the top half cell of z separately (one-sided)
                row["z_top_edge"] = band_max(ref["z"][-1:], False)[0]
                rows.append(row)
                print({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in row.items()},
                      flush=True)
    write(Path(args.out) / "tau.csv", rows)


def part_mms(args):
    """The independent check of docs/edge.md section 1: the kernel's residual of the exact
    manufactured state of tests/mms_full.py (sources from the paper's stress in sympy), max
    over all cells and over the central 60 % of the width away from base and surface."""
    sys.path.insert(0, str(ROOT))
    from fvsolver.solvers.full import FullProblem
    from tests.mms_full import DELTA, EPS, FROUDE, THETA, manufactured

    m = manufactured()
    rows = []
    for ny, n in ((16, 8), (32, 16), (64, 32), (128, 64)):
        ex = m.exact_state(n, ny)
        prob = FullProblem(m.channel, m.rheology, THETA, EPS, FROUDE, 1.0, n, ny, DELTA,
                           flux_target=m.flux(), sources=m.sources(n, ny))
        r = prob.blocks(prob.pack(ex["u"], ex["v"], ex["w"], ex["p"], ex["s"], ex["yl"],
                                  ex["yr"]))
        mid = np.abs(prob.xi_centres - 0.5) <= columns.CENTRAL_BAND
        row = {"grid": f"{ny}x{n}"}
        for k in "xyzc":
            cols = mid if k != "y" else slice(None)
            row[f"{k}_all"] = float(np.max(np.abs(r[k])))
            row[f"{k}_mid_inner"] = float(np.max(np.abs(r[k][1:-1, cols])))
        rows.append(row)
        print({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in row.items()})
    write(Path(args.out) / "mms-residual.csv", rows)


def problem_of(case, rh, ny, n, a):
    from fvsolver.solvers.full import FullProblem

    return FullProblem(case.channel, rh, case.theta, case.epsilon, 0.0, case.I_char, n, ny,
                       clustering=a)


# ---- self-convergence and work against precision -----------------------------------------
def measures(prob, x) -> dict:
    grid, f = prob.fields(x)
    st = prob.unpack(x)
    psi = streamfunction(grid.z, f["v"])
    return {"width": float(st["yr"] - st["yl"]),
            "r_fit": columns.surface_ratio_fit(grid.xi, grid.b, grid.s),
            "r_fit_central": columns.surface_ratio_fit(grid.xi, grid.b, grid.s,
                                                       band=columns.CENTRAL_BAND),
            "psi_max": float(np.max(np.abs(psi)))}


QUANTITIES = ("width", "r_fit", "r_fit_central", "psi_max")


def retime(case, rh, ny, n, a):
    return fr0_state(case, rh, ny, n, a)[2]


def part_converge(args):
    case, rh = scene()
    cache = Path(args.cache)
    grids = args.grids.split(",") + ([args.fine] if args.fine else [])
    if args.retime:
        fr0_state(case, rh, 32, 8, 0.0)  # load the compiled kernels before timing
    rows = []
    for a in (float(v) for v in args.clusterings.split(",")):
        for g in grids:
            path = cache_path(cache, a, g)
            if not path.is_file():
                continue
            c = np.load(path)
            ny, n = grid_of(g)
            cpu = (retime(case, rh, ny, n, a) if args.retime or "cpu0" not in c
                   else float(c["cpu0"]))
            row = {"clustering": a, "grid": g, "cpu_fr0_s": cpu,
                   **measures(problem_of(case, rh, ny, n, a), c["x0"])}
            if "fold_lam" in c:
                row["Fr_fold"] = float(c["fold_lam"])
                row["wall_branch_s"] = float(c["wall_branch"])
            rows.append(row)
    # observed orders from each clustering's three finest grids, and Richardson limits
    for a in dict.fromkeys(r["clustering"] for r in rows):
        rr = [r for r in rows if r["clustering"] == a]
        for q in QUANTITIES + ("Fr_fold",):
            vals = [r[q] for r in rr if q in r]
            if len(vals) >= 3:
                f0, f1, f2 = vals[-3:]
                ratio = (f1 - f0) / (f2 - f1) if f2 != f1 else float("nan")
                order = math.log2(abs(ratio)) if ratio == ratio and ratio != 0 else float("nan")
                rr[-1][f"{q}_order"] = order
                rr[-1][f"{q}_richardson2"] = f2 + (f2 - f1) / 3.0
    write(Path(args.out) / "converge.csv", rows)
    for r in rows:
        print({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    figure(rows, args)


def figure(rows, args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # the reference: the order-2 Richardson limit of the finest two grids of the clustering
    # whose finest pair differs least (stated on the figure)
    finest = {}
    for a in dict.fromkeys(r["clustering"] for r in rows):
        rr = [r for r in rows if r["clustering"] == a]
        if len(rr) >= 2:
            finest[a] = rr[-2:]
    fig, ax = plt.subplots(1, 4, figsize=(17, 4.6))
    for q, axq in zip(QUANTITIES, ax):
        # the reference: the median over the clusterings of the order-2 Richardson limits of
        # their two finest grids; their spread is the floor of the comparison
        lims = [hi[q] + (hi[q] - lo[q]) / 3.0 for lo, hi in finest.values()]
        ref = float(np.median(lims))
        spread = max(lims) - min(lims)
        for a in finest:
            rr = [r for r in rows if r["clustering"] == a]
            t = [r["cpu_fr0_s"] for r in rr]
            e = [max(abs(r[q] - ref), 1e-14) for r in rr]
            axq.loglog(t, e, "o-", label=f"a = {a:g}")
            for ti, ei, r in zip(t, e, rr):
                axq.annotate(r["grid"], (ti, ei), fontsize=6, textcoords="offset points",
                             xytext=(3, 3))
        axq.set_xlabel("CPU time of the Fr = 0 solve from scratch (s)")
        axq.set_ylabel(f"|{q} - reference|")
        axq.axhline(max(spread, 1e-14), color="0.6", ls=":", lw=1)
        axq.set_title(f"{q}: reference {ref:.6g}\n(median Richardson limit of the finest "
                      f"pairs;\ndotted: their spread {spread:.1e})", fontsize=8)
        axq.legend(fontsize=7)
    fig.suptitle(f"parabola-29deg, Fr = 0, eps = 0.09: uniform (a = 0) against clustered "
                 f"columns. {time.strftime('%Y-%m-%d', time.gmtime())}, "
                 f"{platform.machine()} {platform.node()}, 2 shared cores; "
                 f"python scripts/edge_study.py converge", fontsize=9)
    fig.tight_layout()
    out = ROOT / "docs" / "edge-work-precision.png"
    fig.savefig(out, dpi=90)
    print(f"wrote {out}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("solve", "fr0", "tau", "converge", "mms"))
    ap.add_argument("--clusterings", default="0,0.5,0.7,0.85")
    ap.add_argument("--grids", default="32x8,64x16,128x32")
    ap.add_argument("--fine", default="256x64")
    ap.add_argument("--retime", action="store_true",
                    help="converge: time every Fr = 0 solve again, in this one process")
    ap.add_argument("--walk", default="32x8,64x16",
                    help="grids whose branch is walked from Fr = 0 (the others: near_fold)")
    ap.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "edge-study-cache"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "edge"))
    args = ap.parse_args()
    {"solve": part_solve, "fr0": part_fr0, "tau": part_tau, "converge": part_converge,
     "mms": part_mms}[args.part](args)


if __name__ == "__main__":
    main()
