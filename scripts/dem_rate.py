"""The cost of a DEM scene on one core: CPU and wall time per atom-step, measured from the
newest restart of a run (read_restart, the run's in.model, dumps and restarts off), for
docs/dem.md ("Cost").

    python scripts/dem_rate.py OUT/dem [--steps 3000] [--repeats 3]

Run it on a quiet machine: rates measured beside other jobs are 20-40 % higher.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

from fvsolver.dem.runner import latest_restart, load_lammps


def measure(folder: Path, steps: int) -> tuple[int, float, float]:
    mod = load_lammps()
    restart = latest_restart(folder)
    if restart is None:
        raise SystemExit(f"{folder}: no restart file to start from")
    cwd = os.getcwd()
    os.chdir(folder)
    lmp = mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.command(f"read_restart {restart.name}")
        lmp.file("in.model")
        lmp.command("undump grains")
        lmp.command("restart 0")
        lmp.command("run 100")  # neighbour lists, caches
        atoms = int(lmp.get_natoms())
        c0, w0 = time.process_time(), time.perf_counter()
        lmp.command(f"run {steps} pre no post no")
        return atoms, time.process_time() - c0, time.perf_counter() - w0
    finally:
        lmp.close()
        os.chdir(cwd)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="a scene folder with a restart (OUT/dem)")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.machine()}, "
          f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    for k in range(args.repeats):
        atoms, cpu, wall = measure(Path(args.folder).resolve(), args.steps)
        n = atoms * args.steps
        print(f"run {k + 1}: {atoms} atoms x {args.steps} steps: CPU {cpu:.2f} s "
              f"({1e6 * cpu / n:.3f} us per atom-step), wall {wall:.2f} s "
              f"({1e6 * wall / n:.3f} us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
