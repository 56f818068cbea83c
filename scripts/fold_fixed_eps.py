"""The fold exit 3 reports, against natural continuation at the case's own eps, and
`--resume` from a converged checkpoint against a fresh run (issue 15, items 3 and 4).

    python scripts/fold_fixed_eps.py [--grid 64x16] [--below 3.6] [--near 3.68] [--target 4]
                                     [--out DIR]

On the reference scene (cases/parabola-29deg) and the grid (ny x nsigma), it runs, each as
`fvsolver run` in a subprocess (timed, the command printed):

1. a fresh run at Fr = target: exit 3, the fold Fr* its message gives;
2. a fresh run at Fr = below (converges; its checkpoint is kept);
3. `--resume` from a copy of that checkpoint at Fr = near (should converge) and at Fr = target
   (exit 3 at the fold, from the checkpoint);

then natural continuation in Fr at the case's eps from the converged Fr = below state
(:func:`fvsolver.solvers.full.families.natural_limit`: Newton from the previous state,
steps 0.02 bisected to 1e-5): the last Fr that converges and the first that does not. The
fold of the message must lie between them (within 1e-5). Prints a Markdown record.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "parabola-29deg"
#: the bisection's resolution, and the slack of the comparison
SLACK = 1e-5
FOLD = re.compile(r"finds a fold of the steady branch at \(eps, Fr\) = \(([0-9.eE+-]+), "
                  r"([0-9.eE+-]+)\)")


def run(out: Path, grid: tuple[int, int], froude: float, *extra: str):
    """(exit code, seconds, stderr, the command) of one `fvsolver run`."""
    cmd = [sys.executable, "-m", "fvsolver", "run", str(CASE), "--out", str(out), "--quiet",
           "--set", f"grid.ny={grid[0]}", "--set", f"grid.nsigma={grid[1]}",
           "--set", f"flow.froude={froude}", "--set", "output.figures=false", *extra]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    shown = " ".join(["fvsolver", *cmd[3:]]).replace(str(ROOT) + "/", "").replace(str(out),
                                                                                    "OUT")
    return p.returncode, time.perf_counter() - t0, p.stderr, shown


def fold_of(message: str):
    m = FOLD.search(message)
    return None if m is None else (float(m.group(1)), float(m.group(2)))


def natural_reference(out: Path, grid: tuple[int, int], below: float, target: float):
    """Natural continuation in Fr at the case's eps from the checkpoint in ``out``."""
    from fvsolver.io.case import load_case
    from fvsolver.io.restart import read_restart
    from fvsolver.solvers.full import FullProblem
    from fvsolver.solvers.full.families import family, natural_limit

    case = load_case(CASE, [f"grid.ny={grid[0]}", f"grid.nsigma={grid[1]}",
                            f"flow.froude={below}"])
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, below,
                       case.I_char, case.nsigma, case.ny)
    x, attrs = read_restart(out / "restart.nc", prob)
    assert int(attrs["converged"]) == 1
    return natural_limit(family(prob, "froude"), below, x, target, 0.02, SLACK)[:2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", default="64x16")
    ap.add_argument("--below", type=float, default=3.6)
    ap.add_argument("--near", type=float, default=3.68)
    ap.add_argument("--target", type=float, default=4.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    ny, n = (int(v) for v in args.grid.split("x"))
    grid = (ny, n)
    work = Path(args.out or tempfile.mkdtemp(prefix="fold-fixed-eps-"))
    rows = []

    def record(what, res, expect):
        rc, wall, err, cmd = res
        fold = fold_of(err)
        rows.append((what, cmd, rc, wall, fold))
        print(f"{what}: exit {rc} (expected {expect}), {wall:.1f} s, fold {fold}", flush=True)
        if rc not in (0, 3):
            print(err[-3000:], file=sys.stderr)
        return fold

    fresh = record("fresh run at the target", run(work / "fresh", grid, args.target), 3)
    record("fresh run below the fold", run(work / "below", grid, args.below), 0)
    for name in ("near", "target"):
        shutil.copytree(work / "below", work / name, dirs_exist_ok=True)
    near = run(work / "near", grid, args.near, "--resume")
    record(f"--resume to Fr = {args.near:g}", near, 0)
    resumed = run(work / "target", grid, args.target, "--resume")
    rfold = record(f"--resume to Fr = {args.target:g}", resumed, 3)
    fresh_start = "starting afresh" in resumed[2]
    last, failed = natural_reference(work / "below", grid, args.below, args.target)
    print(f"\n### Fold at fixed eps, {ny}x{n} (ny x nsigma)\n")
    print("| run | command (OUT a fresh folder) | exit | wall s | fold (eps, Fr*) |")
    print("|---|---|---|---|---|")
    for what, cmd, rc, wall, fold in rows:
        f = "" if fold is None else f"({fold[0]:.4g}, {fold[1]:.6g})"
        print(f"| {what} | `{cmd}` | {rc} | {wall:.1f} | {f} |")
    print(f"\nnatural continuation in Fr at eps = 0.09 from the Fr = {args.below:g} state (steps "
          f"0.02 bisected to 1e-5, Newton): converges at Fr = {last:.6g}, fails at "
          f"{'-' if failed is None else f'{failed:.6g}'}")
    print(f"resume started afresh: {fresh_start}")
    ok = (fresh is not None and rfold is not None and failed is not None
          and last - SLACK <= fresh[1] <= failed + SLACK and abs(rfold[1] - fresh[1]) < 1e-4
          and rows[2][2] == 0 and not fresh_start)
    print(f"fold of the message within the natural bracket, resume = fresh: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
