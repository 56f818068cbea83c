"""Run a written scene through the ``lammps`` Python module, with progress (ETA from the
measured step rate). One rank runs in this process; N ranks run
``mpirun -n N python -m fvsolver.dem.runner DIR STEPS`` (each rank a LAMMPS instance on
MPI_COMM_WORLD; rank 0 reports).

The wheel's ``lammps`` module finds ``libmpi.so.12`` only when the environment's ``lib/``
is on the loader's path, so :func:`load_lammps` loads that library first (RTLD_GLOBAL).
"""

from __future__ import annotations

import ctypes
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from fvsolver.errors import InputError

log = logging.getLogger("fvsolver")
INSTALL = "pip install 'fvsolver[dem]' (the lammps and mpich wheels)"


def mpi_library() -> Path:
    return Path(sys.prefix) / "lib" / "libmpi.so.12"


def load_lammps():
    """The ``lammps`` module, or InputError (exit 2) saying why it cannot load."""
    lib = mpi_library()
    if lib.is_file():
        try:
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
        except OSError as exc:
            raise InputError(f"cannot load {lib.name} ({exc}); {INSTALL}",
                             key="--run") from None
    try:
        import lammps
    except ImportError as exc:
        raise InputError(f"the lammps Python module is not installed ({exc}); {INSTALL}",
                         key="--run") from None
    return lammps


def lammps_version() -> str:
    """The installed LAMMPS version (e.g. "20250722"), or why there is none."""
    try:
        mod = load_lammps()
        lmp = mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            return str(lmp.version())
        finally:
            lmp.close()
    except (InputError, OSError, Exception) as exc:  # noqa: BLE001 - a record, not a check
        return f"unknown ({str(exc).splitlines()[0]})"


def run_scene(folder: Path, steps: int, ranks: int = 1) -> dict:
    """Run ``in.setup`` then ``steps`` steps in ``folder``; return the record."""
    folder = Path(folder).resolve()
    if ranks == 1:
        command = f"{sys.executable} (lammps module): file in.setup; run {steps}"
        rate = _run_here(folder, steps)
    else:
        mpirun = Path(sys.prefix) / "bin" / "mpirun"
        mpirun = str(mpirun) if mpirun.is_file() else shutil.which("mpirun")
        if mpirun is None:
            raise InputError(f"--ranks {ranks}: no mpirun found; {INSTALL}", key="--ranks")
        argv = [mpirun, "-n", str(ranks), sys.executable, "-m", "fvsolver.dem.runner",
                str(folder), str(steps)]
        command = " ".join(argv)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        env["LD_LIBRARY_PATH"] = os.pathsep.join(
            [str(mpi_library().parent), env.get("LD_LIBRARY_PATH", "")]).rstrip(os.pathsep)
        t0 = time.perf_counter()
        proc = subprocess.run(argv, env=env, check=False)
        if proc.returncode != 0:
            raise InputError(f"{command} failed (exit {proc.returncode}); see "
                             f"{folder / 'log.lammps'}", key="--ranks")
        rate = steps / max(time.perf_counter() - t0, 1e-9)
    return {"command": command, "steps": steps, "ranks": ranks, "steps_per_s": rate,
            "rate_includes_start_up": ranks > 1}


def _run_here(folder: Path, steps: int, report: bool = True) -> float:
    mod = load_lammps()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cwd = os.getcwd()
    os.chdir(folder)
    lmp = mod.lammps(cmdargs=["-log", "log.lammps", "-screen", "none", "-nocite"])
    try:
        lmp.file("in.setup")
        t0 = time.perf_counter()
        done, chunk = 0, min(steps, 100)
        while done < steps:
            chunk = max(1, min(chunk, steps - done))
            t = time.perf_counter()
            lmp.command(f"run {chunk} pre {'yes' if done == 0 else 'no'} post no")
            done += chunk
            dt = max(time.perf_counter() - t, 1e-9)
            rate = chunk / dt
            if report:
                eta = (steps - done) / rate
                log.info(f"dem: step {done}/{steps} ({100 * done / steps:.0f} %), "
                         f"{rate:.4g} steps/s, ETA {_clock(eta)}")
            every = 5.0 if time.perf_counter() - t0 < 60 else 30.0  # seconds a report
            chunk = int(max(10, min(rate * every, 1e7)))
        return steps / max(time.perf_counter() - t0, 1e-9)
    finally:
        lmp.close()
        os.chdir(cwd)


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


if __name__ == "__main__":  # one rank of mpirun -n N: rank 0 reports
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rank = int(os.environ.get("PMI_RANK", os.environ.get("OMPI_COMM_WORLD_RANK", "0")))
    _run_here(Path(sys.argv[1]), int(sys.argv[2]), report=rank == 0)
