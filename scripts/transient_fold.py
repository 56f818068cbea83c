"""Past the fold: the reference scene integrated in physical time at Fr beyond the fold of
the steady branch (docs/transient.md). Writes one .npz of diagnostics per run and a figure.

    python scripts/transient_fold.py OUTDIR --froude 4 6 10 --grids 32x8 64x16 --t-end 1e5
    python scripts/transient_fold.py OUTDIR --froude 4 6 10 --grids 32x8 64x16 --chain
"""

from __future__ import annotations

import argparse
import json
import re
import time
from pathlib import Path

import numpy as np

from fvsolver.api import load_case
from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.figures.transient import figure_transient
from fvsolver.front.transient_run import diagnostics
from fvsolver.solvers.full import FullProblem
from fvsolver.solvers.full.starts import initial_state
from fvsolver.solvers.full.transient import TransientSettings, integrate


def run(case_dir, fr, ny, n, t_end, wall, out: Path, start: Path | None = None,
        clustering: float | None = None, rtol: float = 1e-4, dt_max: float = np.inf,
        tag_extra: str = "", dt0: float = 1e-3, error_norm: str = "max"):
    start_file = start
    sets = {"flow.froude": fr, "grid.ny": ny, "grid.nsigma": n}
    if clustering is not None:
        sets["grid.clustering"] = clustering
    c = load_case(case_dir, sets)
    a = c.clustering  # the case's column clustering (the default 0.7, or --set grid.clustering)
    start = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, fr, c.I_char, n, ny,
                        clustering=a)
    asym = solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon, c.I_char)
    x0 = initial_state(start, asym)
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, fr, c.I_char, n, ny,
                       control="area", area=start.area_of(x0), clustering=a)
    if start_file is not None:  # a steady state of a lower Fr (same grid and area)
        x0 = np.load(start_file)["x"]
    series = [(0.0, extra(prob, x0, diagnostics(prob, x0)))]

    def on_step(t, x, dt, info):
        d = extra(prob, x, diagnostics(prob, x))
        d["dt"] = dt
        series.append((t, d))
        last[0] = x.copy()

    last = [x0]

    t0 = time.perf_counter()
    status, why = "?", ""
    try:
        r = integrate(prob, x0, TransientSettings(t_end=t_end, max_wall_time_s=wall,
                                                  rtol=rtol, dt_max=dt_max, dt0=dt0,
                                                  error_norm=error_norm),
                      on_step=on_step)
        status = r.status
    except SolverError as exc:
        status, why = "failed", str(exc)
    wall_s = time.perf_counter() - t0
    tag = f"fr{fr:g}-{ny}x{n}"
    keys = list(series[-1][1])
    if start_file is not None:
        tag += "-from-steady"
    tag += tag_extra
    np.savez(out / f"{tag}.npz", t=[s[0] for s in series], x=last[0],
             **{k: [s[1].get(k, np.nan) for s in series] for k in keys})
    figure_transient(out / f"{tag}.png", series,
                     f"reference scene, Fr = {fr:g}, {ny} x {n} (ny x nsigma)")
    info = {"froude": fr, "grid": [ny, n], "status": status, "why": why, "steps": len(series) - 1,
            "t": series[-1][0], "wall_s": wall_s, "final": series[-1][1]}
    print(json.dumps(info), flush=True)
    return info


def extra(prob, x, d):
    """Where the flow is fastest: max u, its column, u and h in the edge columns."""
    f = prob.unpack(x)
    u = f["u"]
    h = f["s"] - np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    d.update(u_max=float(u.max()), j_umax=int(np.unravel_index(np.argmax(u), u.shape)[1]),
             u_edge=float(max(u[:, 0].max(), u[:, -1].max())),
             u_centre=float(u[:, u.shape[1] // 2].max()),
             h_edge=float(min(h[0], h[-1])), flux=prob.flux(x))
    return d


def late_figure(out: Path, tags: list[str], path: Path, case_dir: str) -> Path:
    """Contact lines, edge and centre velocity, max |v|, the time step and the fastest
    column against linear time, one column per run (the .npz files of earlier runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(5, len(tags), figsize=(4 * len(tags), 11), squeeze=False)
    for i, tag in enumerate(tags):
        d = np.load(out / f"{tag}.npz")
        t = d["t"]
        ax[0, i].plot(t, d["y_left"] - d["y_left"][0], label="y_l - y_l(0)")
        ax[0, i].plot(t, d["y_right"] - d["y_right"][0], label="y_r - y_r(0)")
        ax[0, i].set_title(tag, fontsize=9)
        ax[1, i].semilogy(t, d["u_edge"], label="max u, edge columns")
        ax[1, i].semilogy(t, d["u_centre"], label="max u, centre column")
        ax[2, i].semilogy(t, d["max_abs_v"], label="max |v|")
        if "dt" in d and len(d["dt"]) == len(t):
            ax[3, i].semilogy(t[1:], d["dt"][1:], label="time step")
        ny, n = (int(v) for v in re.search(r"-(\d+)x(\d+)", tag).groups())
        c = load_case(case_dir, {"grid.ny": ny, "grid.nsigma": n})
        p = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, 0.0, c.I_char, n, ny,
                        clustering=c.clustering)
        xi = p.fields(d["x"])[0].xi  # the columns' centres (fixed in xi)
        xj = xi[np.asarray(d["j_umax"])]
        ax[4, i].plot(t, np.minimum(xj, 1.0 - xj), ".", ms=2,
                      label="fastest column: xi from the nearer edge")
        ax[4, i].set_ylim(0.0, 0.52)
        ax[4, i].set_xlabel("t (units of H/U)")
        for a in ax[:, i]:
            a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--late-figure", nargs="+", default=None,
                    help="only draw the linear-time figure of these run tags")
    ap.add_argument("--case", default="cases/parabola-29deg")
    ap.add_argument("--froude", type=float, nargs="+", default=[4.0, 6.0, 10.0])
    ap.add_argument("--grids", nargs="+", default=["32x8", "64x16"])
    ap.add_argument("--t-end", type=float, default=2000.0)
    ap.add_argument("--wall", type=float, default=300.0)
    ap.add_argument("--chain", action="store_true", help="start every Froude number after "
                    "the first from the first one's final state (its steady state)")
    ap.add_argument("--rtol", type=float, default=1e-4, help="local error tolerance")
    ap.add_argument("--dt-max", type=float, default=np.inf, help="the largest time step")
    ap.add_argument("--dt0", type=float, default=1e-3, help="the first time step")
    ap.add_argument("--error-norm", default="max", choices=("max", "rms"),
                    help="the norm of the local error estimate (max, the solver's default)")
    ap.add_argument("--tag", default="", help="appended to each run's file names")
    ap.add_argument("--clustering", type=float, default=None,
                    help="[grid] clustering (default: the case's)")
    ap.add_argument("--start", default=None, help="NPZ{grid} of a steady state to start from "
                    "('{grid}' is replaced by e.g. 32x8)")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.late_figure:
        print(late_figure(out, a.late_figure, out / f"late{a.tag}.png", a.case))
        return
    rows = []
    for g in a.grids:
        ny, n = (int(v) for v in g.split("x"))
        for fr in a.froude:
            start = Path(a.start.replace("{grid}", g)) if a.start else None
            if a.chain and fr != a.froude[0]:  # from the first Froude number's final state
                start = out / f"fr{a.froude[0]:g}-{ny}x{n}.npz"
            rows.append(run(a.case, fr, ny, n, a.t_end, a.wall, out, start, a.clustering,
                            a.rtol, a.dt_max, a.tag, a.dt0, a.error_norm))
    name = "summary-from-steady.json" if (a.start or a.chain) else "summary.json"
    name = name.replace(".json", f"{a.tag}.json")
    (out / name).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
