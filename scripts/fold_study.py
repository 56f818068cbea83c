"""The Froude fold of the reference scene by pseudo-arclength continuation
(fvsolver/solvers/full/arclength.py).

    python scripts/fold_study.py branch --grids 64x16,128x32 [--stability-every 1]
    python scripts/fold_study.py laws [--grid 64x16]
    python scripts/fold_study.py terms [--grid 64x16]
    python scripts/fold_study.py dem [--grid 64x16]
    python scripts/fold_study.py refine [--grids 128x32 --fine 256x64]
    python scripts/fold_study.py figure

Each part writes a csv under --out (default docs/fold-study/); grids are ny x nsigma. The
branch is followed on the symmetric half (HalfProblem); stability is that of the whole domain
(fvsolver.solvers.full.stability.stability: the slow eigenvalues of J v = mu M v, stable
when all have Re mu < 0). docs/fold-study.md discusses the results.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.figures.plots import streamfunction
from fvsolver.io.case import load_case
from fvsolver.model import columns
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import (
    FullProblem,
    HalfProblem,
    prolong,
    smallest_singular_value,
    solve_full,
)
from fvsolver.solvers.full.arclength import Arclength, continue_arclength, newton, state_weights
from fvsolver.solvers.full.families import family
from fvsolver.solvers.full.stability import stability, whole

ROOT = Path(__file__).resolve().parents[1]
JOP = {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}


def grid_of(text):
    ny, n = text.split("x")
    return int(ny), int(n)


def scene(theta_deg=29.0, eps=0.09, n1=0.1, n2=-0.1, mu1=None):
    sets = [f"flow.theta_deg={theta_deg}", f"flow.epsilon={eps}"]
    case = load_case(ROOT / "cases" / "parabola-29deg", sets)
    rh = make_rheology({"mu1": mu1 or JOP, "N1": {"law": "constant", "value": n1},
                        "N2": {"law": "constant", "value": n2}})
    return case, rh


def start(case, rh, ny, n, tol=1e-10):
    """The Fr = 0 steady state (solve_full); where that fails, the state of the grid twice
    coarser prolonged and Newton's method at fixed parameters."""
    try:
        sol = solve_full(case.channel, rh, case.theta, case.epsilon, 0.0, ny=ny, nsigma=n,
                         tol=tol)
        return sol.problem, sol.x
    except SolverError as exc:
        if ny % 4 or n % 2:
            raise
        coarse, xc = start(case, rh, ny // 2, n // 2, tol)
        fine = replace(coarse, ny=ny, nsigma=n)
        x = newton(fine, prolong(coarse, xc, fine), tol)
        if x is None:
            raise SolverError(f"{ny}x{n}: no Fr = 0 state from the coarse grid either") from exc
        print(f"{ny}x{n}: Fr = 0 by Newton from the {ny // 2}x{n // 2} state", flush=True)
        return fine, x


def describe(prob, x) -> dict:
    full, xf = whole(prob, x)
    grid, f = full.fields(xf)
    st = full.unpack(xf)
    psi = streamfunction(grid.z, f["v"]) / full.epsilon
    right = slice(full.ny // 2, full.ny)
    return {"max_u": float(np.max(f["u"])), "max_v": float(np.max(np.abs(f["v"]))),
            "width": float(st["yr"] - st["yl"]),
            "r_fit": columns.surface_ratio_fit(grid.xi, grid.b, grid.s),
            "psi_max_right": float(psi[:, right].max()),
            "psi_min_right": float(psi[:, right].min())}


def follow_fr(prob0, x0_full, beyond=1.0, fr_max=15.0, max_steps=80, ds=0.5, tol=1e-10,
              on_point=None, max_folds=None):
    """The Fr branch of the half problem from Fr = 0; ends ``beyond`` in Fr after the fold."""
    make = family(prob0, "froude", half=True)
    hp = make(0.0)
    x0 = hp.restrict(x0_full)
    ac = Arclength(make, state_weights(hp, x0), tol=tol)

    def stop(br, q):
        return bool(br.folds) and q.lam < br.folds[0].lam - beyond

    br = ac.follow(x0, 0.0, ds=ds, max_steps=max_steps, lam_bounds=(-1.0, fr_max), stop=stop,
                   on_point=on_point, ds_max=1.0, max_folds=max_folds)
    return make, br, ac


def write(path: Path, rows: list[dict]):
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, keys)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def part_branch(args):
    case, rh = scene()
    rows, folds = [], []
    for g in args.grids.split(","):
        ny, n = grid_of(g)
        t0 = time.perf_counter()
        prob, sol_x = start(case, rh, ny, n)
        count = [0]

        def on_point(p, g=g, count=count, prob=prob):
            make = family(prob, "froude", half=True)
            hp = make(p.lam)
            row = {"grid": g, "Fr": p.lam, "s": p.s, "dFr_ds": p.tl, "det_sign": p.det_sign,
                   "newton": p.newton, "residual": p.residual, **describe(hp, p.x)}
            if args.stability_every and count[0] % args.stability_every == 0:
                mu = stability(hp, p.x, k=6)
                row["mu_max_real"] = float(mu.real.max())
                row["stable"] = bool(mu.real.max() < 0)
            count[0] += 1
            rows.append(row)
            print({k: (f"{v:.5g}" if isinstance(v, float) else v) for k, v in row.items()},
                  flush=True)

        make, br, ac = follow_fr(prob, sol_x, on_point=on_point, max_steps=args.max_steps)
        for f in br.folds:
            full, xf = whole(make(f.lam), f.x)
            smin = smallest_singular_value(full, xf)
            mu = stability(make(f.lam), f.x, k=6)
            folds.append({"grid": g, "Fr_fold": f.lam, "dFr_ds": f.tl, "sigma_min": smin,
                          "mu_max_real": float(mu.real.max()), **describe(make(f.lam), f.x),
                          "wall_s": round(time.perf_counter() - t0, 1),
                          "jacobians": ac.jacobians})
            print("FOLD", folds[-1], flush=True)
        print(g, "ended:", br.reason, "rejected", br.rejected, flush=True)
    write(Path(args.out) / "branch.csv", rows)
    write(Path(args.out) / "folds.csv", folds)


def part_refine(args):
    """The first fold on --grids located by regula falsi (|dFr/ds| < 1e-6) from Fr = 0, and
    on --fine near the fold only: the point of the last grid about 0.01 below its fold,
    prolonged (bilinear), Newton at fixed Fr, then a few arclength steps through the fold
    (regula falsi to |dFr/ds| < 1e-4, which puts Fr* within ~1e-8 of the turning point)."""
    case, rh = scene()
    rows = []
    last = None
    for g in args.grids.split(","):
        ny, n = grid_of(g)
        t0 = time.perf_counter()
        prob, x = start(case, rh, ny, n)
        pts = []
        make, br, ac = follow_fr(prob, x, max_folds=1, on_point=pts.append)
        f = br.folds[0]
        mu = stability(make(f.lam), f.x, k=6)
        rows.append({"grid": g, "Fr_fold": f.lam, "dFr_ds": f.tl, "mu_max_real":
                     float(mu.real.max()), "steps": len(pts) - 1, "jacobians": ac.jacobians,
                     "wall_s": round(time.perf_counter() - t0, 1), **describe(make(f.lam),
                                                                               f.x)})
        print(rows[-1], flush=True)
        below = [p for p in pts if p.lam < f.lam - 0.01 and p.tl > 0]
        last = (prob, make, below[-1])
    if not args.fine:
        write(Path(args.out) / "refine.csv", rows)
        return
    prob, make, p = last
    ny, n = grid_of(args.fine)
    t0 = time.perf_counter()
    fine = replace(prob, ny=ny, nsigma=n)
    xf = prolong(prob, make(p.lam).expand(p.x), fine)
    make_f = family(fine, "froude", half=True)
    hp = make_f(p.lam)
    x0 = newton(hp, hp.restrict(xf), 1e-10)
    if x0 is None:
        raise SystemExit(f"{args.fine}: Newton at Fr = {p.lam} from the prolonged state failed")
    t1 = time.perf_counter()
    print(f"{args.fine}: Newton at Fr = {p.lam:.6g} in {t1 - t0:.1f} s", flush=True)
    ac = Arclength(make_f, state_weights(hp, x0), tol=1e-10)
    ac.locate_fold = partial(ac.locate_fold, tol=1e-4, max_iter=8)
    pts = []

    def on_point(q):
        pts.append(q)
        print(f"  {args.fine} Fr = {q.lam:.7g} dFr/ds = {q.tl:.3g} newton {q.newton} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)

    br = ac.follow(x0, p.lam, ds=0.02, ds_max=0.04, max_steps=12, max_folds=1,
                   on_point=on_point)
    if not br.folds:
        raise SystemExit(f"{args.fine}: no fold in 12 steps ({br.reason})")
    f = br.folds[0]
    rows.append({"grid": args.fine, "Fr_fold": f.lam, "dFr_ds": f.tl, "steps": len(pts) - 1,
                 "jacobians": ac.jacobians, "wall_s": round(time.perf_counter() - t0, 1),
                 "start": f"{g} point at Fr = {p.lam:.6g}, prolonged",
                 **describe(make_f(f.lam), f.x)})
    print(rows[-1], flush=True)
    write(Path(args.out) / "refine.csv", rows)


def part_laws(args):
    """The first fold against N1, N2 (constant laws, the other at the reference, Jop mu1) and
    the slope x = I mu1'/mu1 at the steady I0 (validity.law_for (scripts/validity.py): the linear
    family, and Jop with mu_2 tuned, at the reference N1, N2), on each of --grids."""
    from validity import law_for

    todo = [("reference", 0.1, -0.1, "jop", JOP)]
    todo += [("N1", v, -0.1, "jop", JOP) for v in (0.0, 0.2)]
    todo += [("N2", 0.1, v, "jop", JOP) for v in (-0.03, -0.3)]
    todo += [("x", 0.1, -0.1, f"linear x={x:g}", law_for("linear", x, -0.1))
             for x in (0.07, 0.2, 0.7)]
    todo += [("x", 0.1, -0.1, "jop x=0.2", law_for("jop", 0.2, -0.1))]
    if args.only:
        todo = [t for t in todo if t[0] in args.only.split(",") or t[3] in args.only.split(",")]
    rows = []
    for g in args.grids.split(","):
        ny, n = grid_of(g)
        for what, n1, n2, name, law in todo:
            case, rh = scene(n1=n1, n2=n2, mu1=law)
            st = rh.steady_inertial_number(case.theta)
            x = float(st.I0 * rh.mu1.derivative(st.I0) / rh.mu1(st.I0))
            t0 = time.perf_counter()
            try:
                fr, why, d0, d1 = fold_of(case, rh, ny, n)
            except SolverError as exc:
                rows.append({"vary": what, "N1": n1, "N2": n2, "mu1": name, "I0": st.I0,
                             "x_slope": x, "grid": g, "ended": f"no Fr = 0 state: {exc}"})
                print(rows[-1], flush=True)
                continue
            rows.append({"vary": what, "N1": n1, "N2": n2, "mu1": name, "I0": st.I0,
                         "x_slope": x, "grid": g, "Fr_fold": fr, "ended": why,
                         "max_v_Fr0": d0["max_v"], "max_v_fold": d1.get("max_v"),
                         "r_fit_Fr0": d0["r_fit"], "r_fit_fold": d1.get("r_fit"),
                         "wall_s": round(time.perf_counter() - t0, 1)})
            print(rows[-1], flush=True)
    write(Path(args.out) / (args.name or "laws.csv"), rows)


def fold_of(case, rh, ny, n, fr_max=15.0):
    """(first fold Fr* or None, why the walk ended, describe at Fr = 0, at the fold)."""
    prob, x = start(case, rh, ny, n)
    make, br, _ = follow_fr(prob, x, fr_max=fr_max, max_folds=1, max_steps=80)
    d0 = describe(make(0.0), br.points[0].x)
    if br.folds:
        f = br.folds[0]
        return f.lam, br.reason, d0, describe(make(f.lam), f.x)
    return None, br.reason, d0, {}


class MaskedInertia:
    """make(Fr) with inertia only on some momentum rows: R0 + mask (R_Fr - R0)."""

    def __init__(self, prob: HalfProblem, prob0: HalfProblem, mask: np.ndarray):
        self.p, self.p0, self.mask = prob, prob0, mask
        self.size = prob.size
        self.channel = prob.channel

    def residual(self, x):
        r0 = self.p0.residual(x)
        return r0 + self.mask * (self.p.residual(x) - r0)

    def jacobian(self, x, r=None):
        import scipy.sparse as sp

        j0 = self.p0.jacobian(x)
        m = sp.diags(self.mask)
        return (j0 + m @ (self.p.jacobian(x) - j0)).tocsc()

    def mass(self):
        return self.p.mass()


def part_terms(args):
    """What makes the branch turn. (a) The size of the inertia term -Fr^2 (eps v d/dy +
    w d/dz) of each momentum row at the first fold, against the body term of that row
    (x: tan(theta); y: the surface-slope term eps s' on the y-faces; z: 1, gravity, which the
    hydrostatic split takes out of the z rows). (b) The first fold with inertia switched on
    in some momentum rows only (R = R_0 + mask (R_Fr - R_0)); "all" must give (a)'s fold."""
    ny, n = grid_of(args.grid)
    case, rh = scene()
    prob, x_full = start(case, rh, ny, n)
    base = family(prob, "froude", half=True)
    hp = base(0.0)
    rs = prob.row_slices()
    rows = []
    make, br, _ = follow_fr(prob, x_full, max_folds=1)
    f = br.folds[0]
    full, xf = whole(make(f.lam), f.x)
    inert = full.residual(xf) - replace_fr(full, 0.0).residual(xf)
    st = full.unpack(xf)
    sy = np.diff(st["s"]) / ((st["yr"] - st["yl"]) / full.ny)
    body = {"x": math.tan(full.theta), "y": full.epsilon * float(np.max(np.abs(sy))),
            "z": 1.0}
    d0, d1 = describe(hp, hp.restrict(x_full)), describe(make(f.lam), f.x)
    for blk in ("x", "y", "z"):
        a = float(np.max(np.abs(inert[rs[blk]])))
        rows.append({"part": "size at the fold", "rows": blk, "grid": args.grid, "Fr": f.lam,
                     "max_inertia": a, "rms_inertia": float(np.sqrt(np.mean(
                         inert[rs[blk]] ** 2))), "body_term": body[blk],
                     "ratio": a / body[blk]})
        print(rows[-1], flush=True)
    rows.append({"part": "growth to the fold", "rows": "all", "grid": args.grid, "Fr": f.lam,
                 "max_v_ratio": d1["max_v"] / d0["max_v"],
                 "psi_min_ratio": d1["psi_min_right"] / d0["psi_min_right"],
                 "r_fit_ratio": d1["r_fit"] / d0["r_fit"],
                 "max_u_ratio": d1["max_u"] / d0["max_u"]})
    print(rows[-1], flush=True)
    x0 = hp.restrict(x_full)
    for label, blocks in (("all", ("x", "y", "z")), ("x only", ("x",)),
                          ("y and z only", ("y", "z")), ("y only", ("y",)),
                          ("z only", ("z",))):
        mfull = np.zeros(prob.size)
        for blk in blocks:
            mfull[rs[blk]] = 1.0
        mask = mfull[hp.rows]

        def make_m(lam, mask=mask):
            return MaskedInertia(base(lam), base(0.0), mask)

        t0 = time.perf_counter()
        ac = Arclength(make_m, state_weights(hp, x0), tol=1e-10)
        brm = ac.follow(x0, 0.0, ds=0.5, max_steps=60, lam_bounds=(-1.0, args.fr_max),
                        max_folds=1, ds_max=1.0)
        row = {"part": "inertia switched on in", "rows": label, "grid": args.grid,
               "Fr": brm.folds[0].lam if brm.folds else None, "ended": brm.reason,
               "last_Fr": brm.points[-1].lam}
        q = brm.folds[0] if brm.folds else brm.points[-1]
        dq = describe(hp, q.x)
        row.update({"max_v_ratio": dq["max_v"] / d0["max_v"],
                    "psi_min_ratio": dq["psi_min_right"] / d0["psi_min_right"],
                    "r_fit_ratio": dq["r_fit"] / d0["r_fit"],
                    "max_u_ratio": dq["max_u"] / d0["max_u"],
                    "wall_s": round(time.perf_counter() - t0, 1)})
        rows.append(row)
        print(rows[-1], flush=True)
    write(Path(args.out) / "terms.csv", rows)


def replace_fr(prob: FullProblem, fr: float) -> FullProblem:
    from dataclasses import replace

    return replace(prob, froude=fr)


def part_dem(args):
    """DEM-like parameters: Fr = I_char (H/d) sqrt(phi) (3.16) for theta 23-29 deg and each
    H/d of --h-over-d; the branch from Fr = 0 followed to that Fr by arclength, stopping at
    the first fold. Reached: the state there (and its stability) against Fr = 0; fold: the
    fold's Fr* and the state there."""
    ny, n = grid_of(args.grid)
    rows = []
    for theta in (23.0, 25.0, 27.0, 29.0):
        case, rh = scene(theta_deg=theta)
        sol = solve_full(case.channel, rh, case.theta, case.epsilon, 0.0, ny=ny, nsigma=n,
                         tol=1e-10)
        make = family(sol.problem, "froude", half=True)
        hp = make(0.0)
        x0 = hp.restrict(sol.x)
        d0 = describe(hp, x0)
        for hd in (float(v) for v in args.h_over_d.split(",")):
            fr_dem = case.I_char * hd * math.sqrt(args.phi)
            t0 = time.perf_counter()
            res = continue_arclength(make, 0.0, x0, fr_dem, tol=1e-10, max_steps=80)
            row = {"theta_deg": theta, "H_over_d": hd, "I_char": case.I_char,
                   "Fr_DEM": fr_dem, "grid": args.grid, "status": res.status,
                   "Fr_fold": res.fold_lam, "sigma_min_fold": res.sigma_min,
                   **{f"{k}_Fr0": v for k, v in d0.items()}}
            if res.reached:
                row.update({f"{k}_FrDEM": v for k, v in describe(make(fr_dem),
                                                                 res.x).items()})
                mu = stability(make(fr_dem), res.x, k=6)
                row["mu_max_real_FrDEM"] = float(mu.real.max())
                row["stable_FrDEM"] = bool(mu.real.max() < 0)
            elif res.status == "fold":
                row.update({f"{k}_fold": v for k, v in describe(make(res.lam),
                                                                res.x).items()})
            row["wall_s"] = round(time.perf_counter() - t0, 1)
            rows.append(row)
            print(row, flush=True)
    write(Path(args.out) / "dem.csv", rows)


def richardson(f):
    """(limit, observed order) from a fold on three grids refined by 2 each time."""
    f0, f1, f2 = (float(v) for v in f)
    order = math.log2((f1 - f0) / (f2 - f1))
    return f2 + (f2 - f1) / (2**order - 1), order


def _read(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


def part_figure(args):
    """docs/fold-study.png: the branch (max |v|, r), the first fold against the grid, and
    against N1, N2 and the slope x (laws.csv)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(args.out)
    br, laws = _read(out / "branch.csv"), _read(out / "laws.csv")
    folds = {r["grid"]: float(r["Fr_fold"]) for r in _read(out / "folds.csv")[::-1]}
    folds.update({r["grid"]: float(r["Fr_fold"]) for r in _read(out / "refine.csv")})
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.4))
    ax = ax.ravel()
    for g in dict.fromkeys(r["grid"] for r in br):
        rr = [r for r in br if r["grid"] == g]
        fr = np.array([float(r["Fr"]) for r in rr])
        v = np.array([float(r["max_v"]) for r in rr])
        rf = np.array([float(r["r_fit"]) for r in rr])
        (line,) = ax[0].plot(fr, v, "-", lw=1, label=f"{g} (ny x nsigma)")
        for i, st in enumerate(r.get("stable", "") for r in rr):
            if st in ("True", "False"):
                ax[0].plot(fr[i], v[i], "o" if st == "True" else "x", color=line.get_color(),
                           ms=4)
        ax[1].plot(fr, rf, "-", lw=1, color=line.get_color())
    for a in ax[:2]:
        a.set_xlabel("Fr")
        if folds:
            a.axvline(max(folds.values()), color="0.6", ls=":", lw=1)
    ax[0].set_ylabel("max |v|")
    ax[0].set_title("branch in Fr (o: no growing mode found, x: growing)", fontsize=10)
    ax[0].legend(fontsize=8)
    ax[1].set_ylabel("fitted surface ratio r = ds/db")
    ax[1].set_title("surface ratio along the branch (dotted: finest fold)", fontsize=10)
    if folds:
        gs = sorted(folds, key=lambda g: grid_of(g)[0])
        h2 = np.array([(32.0 / grid_of(g)[0]) ** 2 for g in gs])
        fs = np.array([folds[g] for g in gs])
        ax[2].plot(h2, fs, "o-", label="first fold on the grid")
        for hh, g in zip(h2, gs):
            ax[2].annotate(f"{g}: {folds[g]:.4f}", (hh, folds[g]), fontsize=8,
                           textcoords="offset points", xytext=(6, -4))
        if len(fs) >= 3:
            fr_inf, order = richardson(fs[-3:])
            ax[2].plot([0.0], [fr_inf], "*", ms=10,
                       label=f"Richardson (order {order:.2f}): {fr_inf:.4f}")
        ax[2].legend(fontsize=8, loc="lower left")
        ax[2].set_xlim(-0.03, 1.25)
    ax[2].set_xlabel("(32 / ny)^2 (h^2, h = 1 / ny, 32x8 at 1)")
    ax[2].set_ylabel("first fold Fr*")
    ax[2].set_title("first fold against the grid (reference scene)", fontsize=10)
    for a, what, key, label in ((ax[3], "N1", "N1", "N1 (N2 = -0.1)"),
                                (ax[4], "N2", "N2", "N2 (N1 = 0.1)"),
                                (ax[5], "x", "x_slope", "x = I mu1'/mu1 at I0")):
        for g in dict.fromkeys(r["grid"] for r in laws):
            rr = [r for r in laws if r["grid"] == g and r["vary"] in (what, "reference")]
            if what == "x":
                rr = [r for r in rr if r["vary"] == "x" and r["mu1"].startswith("linear")]
            rr.sort(key=lambda r: float(r[key]))
            xs = [float(r[key]) for r in rr if r["Fr_fold"]]
            ys = [float(r["Fr_fold"]) for r in rr if r["Fr_fold"]]
            (line,) = a.plot(xs, ys, "o-", label=g)
            none = [float(r[key]) for r in rr if not r["Fr_fold"] and "bounds" in r["ended"]]
            if none:
                a.plot(none, [15.0] * len(none), "^", color=line.get_color(), ms=8)
                a.annotate("no fold up to Fr = 15", (none[0], 15.0), fontsize=8,
                           textcoords="offset points", xytext=(-90, -14))
        a.set_xlabel(label)
        a.set_ylabel("first fold Fr*")
        a.legend(fontsize=8)
    ax[3].set_title("fold against N1 (Jop mu1)", fontsize=10)
    ax[4].set_title("fold against N2 (Jop mu1; 64x16 has no Fr = 0 state at -0.3)",
                    fontsize=10)
    ax[5].set_title("fold against the slope x (linear mu1, N1 = 0.1, N2 = -0.1)",
                    fontsize=10)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "fold-study.png", dpi=100)
    print("wrote docs/fold-study.png")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("branch", "refine", "laws", "terms", "dem", "figure"))
    ap.add_argument("--grids", default="32x8,64x16,128x32")
    ap.add_argument("--grid", default="64x16")
    ap.add_argument("--fr-max", type=float, default=30.0, help="terms: the largest Fr walked")
    ap.add_argument("--only", default="", help="laws: only these 'vary' or mu1 labels")
    ap.add_argument("--name", default="", help="laws: the csv's name (default laws.csv)")
    ap.add_argument("--fine", default="", help="refine: a finer grid near the fold only")
    ap.add_argument("--stability-every", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=80)
    ap.add_argument("--h-over-d", default="25,27", help="dem: H/d values, comma-separated")
    ap.add_argument("--phi", type=float, default=0.54)
    ap.add_argument("--out", default=str(ROOT / "docs" / "fold-study"))
    args = ap.parse_args()
    {"branch": part_branch, "refine": part_refine, "laws": part_laws, "terms": part_terms,
     "dem": part_dem, "figure": part_figure}[args.part](args)


if __name__ == "__main__":
    main()
