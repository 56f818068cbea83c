"""The stability stress test: the full solver over a wide matrix of scenes, every outcome checked.

    python scripts/stress_stability.py [--workers 2] [--timeout 300] [--only N] [--out docs]

Each run is a separate `fvsolver run` process (figures off) on a copy of a shipped case with
`--set` overrides, under a wall-clock limit. The matrix (deterministic, seeded) has

- one-factor sweeps around the reference scene (parabola, 29 deg, eps 0.09, Jop glass beads,
  N1 = 0.1, N2 = -0.1): eps 0.005-0.5, theta over the whole range where steady flow exists,
  N1 0-0.5, N2 -0.3..+0.1, Fr 0-20, grids 8x4-512x128;
- every channel shape (parabola, asymmetric polynomial, quartic polynomial, cosine, power,
  a measured table) at small and large eps;
- Barker-Gray against the unregularised Jop mu1, saturating and linear normal stresses;
- extreme starts: `--resume` from the converged state of a very different scene;
- random combinations of all of the above.

Every run ends in one of these outcomes:

- ``converged``: exit 0 and every check passed: no NaN or Inf in solution.nc, flux 1 (or the
  area), depth > 0 in every column, the residual below the tolerance, and on symmetric
  channels u, p, s even and v odd about the centre;
- ``silent failure``: exit 0 but a check failed (the worst outcome: must never happen);
- ``refused``: exit 2, a clear input or physics error (no steady uniform flow, laws the full
  problem cannot carry, an overflowing channel): there is no steady state to find;
- ``no steady state``: exit 3, the solver's own diagnosis (stalled or diverged), with the last
  good state kept;
- ``hang``: no outcome within the limit; ``crash``: any other exit code (a traceback).

Results: `docs/robustness.csv` (every run) and `docs/robustness.md` (the tables).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import random
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REF = "parabola-29deg"
JOP = '{ law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }'
BG = ('{ law = "barker-gray", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279, mu_inf = 0.05, '
      'alpha = 1.9 }')
SHAPES = {
    "parabola": [],
    "asym-poly": ['channel.shape="polynomial"', "channel.coefficients=[0.0, 0.5, 4.0, 1.0]"],
    "quartic": ['channel.shape="polynomial"', "channel.coefficients=[0.0, 0.0, 0.0, 0.0, 16.0]"],
    "asym-quartic": ['channel.shape="polynomial"',
                     "channel.coefficients=[0.0, 0.3, 2.0, 0.0, 16.0]"],
    "cosine": ['channel.shape="cosine"', "channel.wavelength=2.0"],
    "cosine-1.5": ['channel.shape="cosine"', "channel.wavelength=1.5"],
    "power-3": ['channel.shape="power"', "channel.exponent=3.0"],
}


def scene(label, shape="parabola", eps=0.09, theta=29.0, n1="0.1", n2="-0.1", fr=0.0,
          grid=(64, 16), mu1=JOP, extra=(), case=REF, start=None):
    """One run: a label, the case it copies and its --set overrides."""
    sets = list(SHAPES[shape]) + [f"flow.epsilon={eps}", f"flow.theta_deg={theta}",
                                  f"flow.froude={fr}", f"rheology.mu1={mu1}",
                                  f"rheology.N1={n1}", f"rheology.N2={n2}",
                                  f"grid.ny={grid[0]}", f"grid.nsigma={grid[1]}", *extra]
    return {"label": label, "case": case, "shape": shape, "eps": eps, "theta": theta,
            "N1": n1, "N2": n2, "Fr": fr, "grid": f"{grid[0]}x{grid[1]}",
            "mu1": "bg" if mu1 == BG else ("jop" if mu1 == JOP else mu1), "sets": sets,
            "start": start}


def lin(a, b):
    return f'{{ law = "linear", a = {a}, b = {b} }}'


def sat(a, b, i_s):
    return f'{{ law = "saturating", a = {a}, b = {b}, I_s = {i_s} }}'


def matrix(seed: int = 20261215) -> list[dict]:
    runs = []
    for eps in (0.005, 0.01, 0.02, 0.05, 0.09, 0.15, 0.2, 0.3, 0.4, 0.5):
        runs.append(scene(f"eps={eps}", eps=eps))
    for theta in (20.0, 21.0, 22.0, 24.0, 26.0, 28.0, 30.0, 31.0, 32.0):
        runs.append(scene(f"theta={theta}", theta=theta))
    for n1 in ("0.0", "0.2", "0.3", "0.5", lin(0.05, 0.1), sat(0.1, 0.3, 1.0)):
        runs.append(scene(f"N1={n1}", n1=n1))
    for n2 in ("-0.3", "-0.2", "-0.05", "-0.02", "0.0", "0.05", "0.1", lin(-0.02, -0.15),
               sat(-0.02, -0.15, 2.0)):
        runs.append(scene(f"N2={n2}", n2=n2))
    for fr in (0.5, 1.0, 2.0, 3.0, 3.5, 3.7, 4.0, 5.0, 10.0, 20.0):
        runs.append(scene(f"Fr={fr}", fr=fr))
        runs.append(scene(f"Fr={fr} N1=0", fr=fr, n1="0.0"))
    for grid in ((8, 4), (16, 4), (32, 8), (64, 16), (128, 32), (256, 64), (512, 128),
                 (64, 64), (48, 48), (256, 16), (16, 32)):
        runs.append(scene(f"grid={grid[0]}x{grid[1]}", grid=grid))
    for shape in SHAPES:
        for eps in (0.02, 0.09, 0.2, 0.5):
            runs.append(scene(f"{shape} eps={eps}", shape=shape, eps=eps))
        runs.append(scene(f"{shape} BG N(I)", shape=shape, mu1=BG, n1=lin(0.05, 0.1),
                          n2=lin(-0.02, -0.15), theta=27.0))
    for theta in (20.0, 22.0, 25.0, 29.0, 32.0, 35.0):
        runs.append(scene(f"BG theta={theta}", theta=theta, mu1=BG))
    runs.append(scene("lab case", case="lab-parabola-dimensional", shape="parabola",
                      eps=None, grid=(96, 24)))
    runs.append(scene("lab case 256x64", case="lab-parabola-dimensional", eps=None,
                      grid=(256, 64)))
    for grid in ((96, 24), (256, 64)):
        r = scene(f"measured section {grid[0]}x{grid[1]}", case="measured-section", eps=None,
                  grid=grid)
        r["shape"] = "table"
        runs.append(r)
    # extreme starts: resume from the converged state of a very different scene
    runs.append(scene("start from eps=0.5 state", eps=0.02, start=dict(eps=0.5)))
    runs.append(scene("start from N2=-0.3 state", n2="0.05", start=dict(n2="-0.3")))
    runs.append(scene("start from theta=31 state", theta=21.0, start=dict(theta=31.0)))
    runs.append(scene("start from Fr=3 state", fr=0.0, start=dict(fr=3.0)))
    # random combinations
    rng = random.Random(seed)
    for k in range(60):
        mu1 = rng.choice([JOP, BG])
        n1 = rng.choice(["0.0", "0.05", "0.1", "0.2", "0.3", "0.5", lin(0.05, 0.1),
                         sat(0.1, 0.2, 1.0)])
        n2 = rng.choice(["-0.3", "-0.2", "-0.1", "-0.05", "-0.02", "0.0", "0.05", "0.1",
                         lin(-0.02, -0.15), sat(-0.02, -0.15, 2.0)])
        runs.append(scene(
            f"random {k}", shape=rng.choice(list(SHAPES)),
            eps=rng.choice([0.005, 0.02, 0.05, 0.09, 0.15, 0.2, 0.3, 0.5]),
            theta=rng.choice([20.0, 22.0, 24.0, 26.0, 28.0, 29.0, 30.0, 32.0]),
            n1=n1, n2=n2, fr=rng.choice([0.0, 0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0]),
            grid=rng.choice([(8, 4), (16, 4), (32, 8), (64, 16), (96, 24), (128, 32)]),
            mu1=mu1))
    for k, r in enumerate(runs):
        r["id"] = k
        if r["grid"] == "512x128":  # ~100 s and ~14 GB alone: its own, longer limit
            r["timeout"] = 900.0
        if r["eps"] is None:  # dimensional shipped cases: keep their own flow and laws
            r["sets"] = [s for s in r["sets"] if s.startswith("grid.")]
            r["eps"] = r["theta"] = r["Fr"] = ""
            r["N1"] = r["N2"] = r["mu1"] = "case"
    return runs


#: the solver's own wall-time limit, set below the process limit: a run past the process
#: limit did not respect it (a hang)
WALL = {"s": 240.0}


def _cmd(case, out, sets, resume=False, wall=None):
    cmd = [sys.executable, "-m", "fvsolver", "run", str(ROOT / "cases" / case), "--out",
           str(out), "--quiet", "--set", "output.figures=false", "--set",
           f"solver.max_wall_time_s={wall or WALL['s']}"]
    for s in sets:
        cmd += ["--set", s]
    return cmd + (["--resume"] if resume else [])


def check_solution(path: Path, symmetric: bool, control_area: bool) -> list[str]:
    """The checks of a converged run; returns the failures (empty: all passed)."""
    from fvsolver.io.netcdf import read

    d, a = read(path)
    bad = []
    for k, v in d.items():
        if np.issubdtype(np.asarray(v).dtype, np.floating) and not np.all(np.isfinite(v)):
            bad.append(f"{k} has NaN/Inf")
    if not control_area and abs(float(a["flux"]) - 1) > 1e-6:
        bad.append(f"flux {float(a['flux']):.8g} != 1")
    if np.any(d["s"] - d["b"] <= 0):
        bad.append("a column of zero or negative depth")
    if float(a["residual"]) > 1e-6:
        bad.append(f"residual {float(a['residual']):.2e}")
    if symmetric and d["u"].shape[1] > 1:
        scale = float(np.max(np.abs(d["u"])))
        for k, sign in (("u", 1), ("p", 1), ("v", -1)):
            f = d[k]
            err = float(np.max(np.abs(f - sign * f[:, ::-1])))
            ref = float(np.max(np.abs(f))) or scale
            if err > 1e-6 * max(ref, 1e-12):
                bad.append(f"{k} not {'even' if sign > 0 else 'odd'} ({err:.1e})")
        if float(np.max(np.abs(d["s"] - d["s"][::-1]))) > 1e-8:
            bad.append("s not even")
    return bad


def execute(run: dict, timeout: float) -> dict:
    timeout = run.get("timeout", timeout)
    sym = run["shape"] in ("parabola", "quartic", "cosine", "cosine-1.5", "power-3")
    out = dict(run)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        try:
            if run["start"]:  # converge the other scene first, then resume from its state
                other = dict(eps=run["eps"], theta=run["theta"], fr=run["Fr"], n1=run["N1"],
                             n2=run["N2"], shape=run["shape"])
                other.update(run["start"])
                base = scene("start", **other)
                subprocess.run(_cmd(run["case"], tmp, base["sets"]), capture_output=True,
                               timeout=timeout)
            wall = timeout - 60.0 if "timeout" in run else None
            proc = subprocess.run(_cmd(run["case"], tmp, run["sets"], bool(run["start"]), wall),
                                  capture_output=True, text=True, timeout=timeout)
            rc = proc.returncode
            lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
            msg = lines[-1] if lines else ""
            if rc not in (0, 2, 3):
                msg = " | ".join(lines[-3:])
        except subprocess.TimeoutExpired:
            rc, msg = None, f"no outcome within {timeout:g} s"
        out["wall_s"] = round(time.perf_counter() - t0, 2)
        out["rc"] = "" if rc is None else rc
        # no machine's paths in the table: the repository as ".", the run folder as OUT
        msg = msg.replace(str(tmp), "OUT").replace(str(ROOT) + "/", "")
        out["message"] = msg.replace("\n", " ")[:1500]
        if rc == 0:
            sol = tmp / "solution.nc"
            fails = check_solution(sol, sym, False) if sol.exists() else ["no solution.nc"]
            out["outcome"] = "silent failure" if fails else "converged"
            out["checks"] = "; ".join(fails) or "all passed"
        elif rc == 2:
            out["outcome"], out["checks"] = "refused", ""
        elif rc == 3:
            out["outcome"], out["checks"] = "no steady state", ""
            restart = tmp / "restart.nc"
            out["checks"] = "restart.nc kept" if restart.exists() else "no restart.nc"
        elif rc is None:
            out["outcome"], out["checks"] = "hang", ""
        else:
            out["outcome"], out["checks"] = "crash", ""
    return out


FIELDS = ["id", "label", "case", "shape", "eps", "theta", "N1", "N2", "Fr", "mu1", "grid",
          "outcome", "rc", "wall_s", "checks", "message"]


def write_csv(rows, path):
    rows = sorted(rows, key=lambda r: r["id"])
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


#: the kinds of evidence that a run has no steady state on the branch the solver follows
SHOWN = ("fold located by pseudo-arclength continuation", "turning point (singular value "
         "fell along the path)", "overflow (contact lines at the channel's rim)")


def evidence_of(message: str) -> str:
    """What a "no steady state" run's message shows (see docs/numerics.md section 12)."""
    if "finds a fold of the steady branch" in message:
        return SHOWN[0]
    if "channel's rim" in message:
        return SHOWN[2]
    if "smallest singular value fell by a factor" in message:
        return SHOWN[1]
    return "path stalled, branch regular (the solver's failure)"


def write_md(rows, path, args, wall):
    rows = sorted(rows, key=lambda r: r["id"])
    kinds = ["converged", "refused", "no steady state", "silent failure", "hang", "crash"]
    count = {k: sum(r["outcome"] == k for r in rows) for k in kinds}
    exists = len(rows) - count["refused"]
    frac = count["converged"] / exists if exists else math.nan
    evidence = {}
    for r in rows:
        if r["outcome"] == "no steady state":
            evidence.setdefault(evidence_of(r["message"]), []).append(r["id"])
    shown = sum(len(v) for k, v in evidence.items() if k in SHOWN)
    may = exists - shown
    frac_may = count["converged"] / may if may else math.nan
    lines = [
        "# Robustness: the stability stress test",
        "",
        f"Made by `python scripts/stress_stability.py --workers {args.workers} --timeout "
        f"{args.timeout:g}` (the solver's own limit `max_wall_time_s = {WALL['s']:g}`) on "
        f"{date.today()} ({platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}); {len(rows)} runs"
        f"{'' if args.update else f' in {wall / 60:.1f} min'}. Every "
        "run is a separate `fvsolver run` process; the outcome kinds and the checks of a "
        "converged run are defined in the script's docstring.",
        "",
        "| outcome | runs |",
        "|---|---|",
        *[f"| {k} | {count[k]} |" for k in kinds],
        "",
        f"Converged: {count['converged']} of the {exists} runs not refused "
        f"({100 * frac:.1f} %).",
        "",
        "The runs without a steady state, by the evidence their message gives (read from the "
        "message by `evidence_of` in the script):",
        "",
        "| evidence | runs | ids |",
        "|---|---|---|",
        *[f"| {k} | {len(v)} | {', '.join(str(i) for i in sorted(v))} |"
          for k, v in sorted(evidence.items())],
        "",
        f"**Converged fraction of the runs where a steady state may exist** (not refused, not "
        f"shown to lack one by a located fold, a falling singular value or an overflow): "
        f"{count['converged']} / {may} = **{100 * frac_may:.1f} %**.",
        "",
    ]
    notes = ROOT / "docs" / "robustness-notes.md"
    if notes.exists():  # the explanation of each failure kind, written after reading the runs
        lines += [notes.read_text().strip(), ""]
    lines += [
        "## Every run that did not converge",
        "",
        "| id | scene | grid | outcome | wall s | message |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["outcome"] != "converged":
            msg = r["message"].replace("|", "/")
            lines.append(f"| {r['id']} | {r['label']} | {r['grid']} | {r['outcome']} | "
                         f"{r['wall_s']} | {msg[:300]} |")
    lines += ["", "## All runs", "", "| id | scene | shape | eps | theta | N1 | N2 | Fr | mu1 | "
              "grid | outcome | wall s |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['id']} | {r['label']} | {r['shape']} | {r['eps']} | {r['theta']} | "
                     f"{r['N1']} | {r['N2']} | {r['Fr']} | {r['mu1']} | {r['grid']} | "
                     f"{r['outcome']} | {r['wall_s']} |")
    path.write_text("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--only", type=str, default="", help="comma-separated run ids")
    ap.add_argument("--out", default=str(ROOT / "docs"))
    ap.add_argument("--list", action="store_true", help="print the matrix and stop")
    ap.add_argument("--report", action="store_true",
                    help="rewrite robustness.md from the existing robustness.csv, run nothing")
    ap.add_argument("--update", action="store_true",
                    help="with --only: rerun those ids and keep the other rows of the table")
    args = ap.parse_args()
    runs = matrix()
    if args.list:
        for r in runs:
            print(r["id"], r["label"], r["grid"], " ".join(r["sets"]))
        return
    if args.report:  # --timeout/--workers: those the runs had, for the header
        WALL["s"] = max(args.timeout - 60.0, 0.5 * args.timeout)
        out = Path(args.out)
        with (out / "robustness.csv").open() as fh:
            rows = [dict(r, id=int(r["id"])) for r in csv.DictReader(fh)]
        args.update = True
        write_md(rows, out / "robustness.md", args, 0.0)
        print(f"wrote {out / 'robustness.md'}")
        return
    if args.only:
        keep = {int(v) for v in args.only.split(",")}
        runs = [r for r in runs if r["id"] in keep]
    WALL["s"] = max(args.timeout - 60.0, 0.5 * args.timeout)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, t0 = [], time.perf_counter()
    kept = []
    if args.update and (out / "robustness.csv").exists():  # rerun some ids, keep the rest
        ids = {r["id"] for r in runs}
        with (out / "robustness.csv").open() as fh:
            kept = [dict(r, id=int(r["id"])) for r in csv.DictReader(fh)
                    if int(r["id"]) not in ids]

    with ThreadPoolExecutor(args.workers) as pool:
        for k, row in enumerate(pool.map(lambda r: execute(r, args.timeout), runs)):
            rows.append(row)
            print(f"[{k + 1}/{len(runs)}] {row['id']} {row['label']} {row['grid']}: "
                  f"{row['outcome']} ({row['wall_s']} s) {row['checks']} "
                  f"{row['message'][:160] if row['outcome'] != 'converged' else ''}",
                  flush=True)
            write_csv(kept + rows, out / "robustness.csv")
    write_md(kept + rows, out / "robustness.md", args, time.perf_counter() - t0)
    print(f"wrote {out / 'robustness.md'}")


if __name__ == "__main__":
    main()
