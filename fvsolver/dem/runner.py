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
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from fvsolver.errors import InputError, Interrupted, SolverError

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


class DemRunError(SolverError):
    """A DEM run that stopped before its last step (exit 3): a LAMMPS error, a lost grain, a
    full disk, a signal. ``step`` is the last step reached, ``restart`` the newest restart
    file (None before the first), from which ``--resume`` continues."""

    def __init__(self, message: str, step: int, restart: str | None):
        super().__init__(message)
        self.step = step
        self.restart = restart


RESTARTS = ("restart.a", "restart.b", "restart.stop")
#: the state at the end of a run (positions, velocities; no contact history), for [dem] start
STATE = "state.data"


def latest_restart(folder: Path) -> Path | None:
    """The newest of restart.a, restart.b (written every dump) and restart.stop (written on
    a signal), or None."""
    found = [folder / n for n in RESTARTS if (folder / n).is_file()]
    return max(found, key=lambda f: f.stat().st_mtime_ns) if found else None


def lammps_cause(exc: BaseException | str) -> str:
    """LAMMPS's error as one line, with the grains lost spelled out."""
    text = str(exc).strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    line = next((ln for ln in lines if "ERROR" in ln), lines[0] if lines else "unknown")
    line = re.sub(r"^.*?ERROR(?: on proc \d+)?:\s*", "", line)
    line = re.sub(r"\s*\(src/[^)]*\)", "", line).split(" For more information")[0]
    lost = re.search(r"Lost atoms: original (\d+) current (\d+)", line)
    if lost:
        n = int(lost.group(1)) - int(lost.group(2))
        line = f"{n} grain{'s' * (n != 1)} lost ({line})"
    return line


def run_scene(folder: Path, steps: int, ranks: int = 1, resume: bool = False,
              progress=None, dump_bytes: int = 0) -> dict:
    """Run ``in.setup`` (or, with ``resume``, the newest restart and ``in.model``) up to
    step ``steps`` in ``folder``; return the record. ``progress(step)`` is called after
    every chunk; ``dump_bytes`` (the size of one dump and one restart) is what must stay
    free on the disk. Raises DemRunError (exit 3) when the run stops early."""
    folder = Path(folder).resolve()
    restart = latest_restart(folder) if resume else None
    if resume and restart is None:
        raise InputError(f"no restart file in {folder} ({', '.join(RESTARTS)}): nothing to "
                         "resume; run without --resume", key="--resume")
    if ranks == 1:
        command = f"{sys.executable} (lammps module): " + (
            f"read_restart {restart.name}; file in.model" if restart else "file in.setup") \
            + f"; run up to step {steps}"
        start, rate = _run_here(folder, steps, restart, progress=progress,
                                dump_bytes=dump_bytes)
    else:
        command, start, rate = _run_mpi(folder, steps, ranks, restart)
    return {"command": command, "steps": steps, "first_step": start, "ranks": ranks,
            "steps_per_s": rate, "rate_includes_start_up": ranks > 1,
            "resumed_from": restart.name if restart else None}


def _run_mpi(folder: Path, steps: int, ranks: int, restart):
    mpirun = Path(sys.prefix) / "bin" / "mpirun"
    mpirun = str(mpirun) if mpirun.is_file() else shutil.which("mpirun")
    if mpirun is None:
        raise InputError(f"--ranks {ranks}: no mpirun found; {INSTALL}", key="--ranks")
    argv = [mpirun, "-n", str(ranks), sys.executable, "-m", "fvsolver.dem.runner",
            str(folder), str(steps)] + (["--resume"] if restart else [])
    command = " ".join(argv)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        [str(mpi_library().parent), env.get("LD_LIBRARY_PATH", "")]).rstrip(os.pathsep)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, check=False)
    if proc.returncode != 0:
        log_path = folder / "log.lammps"
        text = log_path.read_text(errors="replace") if log_path.is_file() else ""
        cause = lammps_cause(text[text.find("ERROR"):]) if "ERROR" in text else \
            f"exit {proc.returncode}"
        last = latest_restart(folder)
        raise DemRunError(f"{command} stopped: {cause}; "
                          + (f"continue from {last.name} with --resume" if last else
                             "no restart written yet"), step=-1,
                          restart=last.name if last else None)
    return command, 0, steps / max(time.perf_counter() - t0, 1e-9)


def _run_here(folder: Path, steps: int, restart=None, report: bool = True, progress=None,
              dump_bytes: int = 0) -> tuple[int, float]:
    mod = load_lammps()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cwd = os.getcwd()
    os.chdir(folder)
    args = ["-log", "none" if restart else "log.lammps", "-screen", "none", "-nocite"]
    lmp = mod.lammps(cmdargs=args)
    step = 0
    try:
        try:
            if restart is not None:
                lmp.command("log log.lammps append")
                lmp.command(f"read_restart {restart.name}")
                lmp.file("in.model")
            else:
                lmp.file("in.setup")
        except Exception as exc:  # noqa: BLE001 - LAMMPS raises plain Exceptions
            raise DemRunError(f"LAMMPS refused the scene: {lammps_cause(exc)}", 0,
                              restart.name if restart else None) from None
        start = step = int(lmp.extract_global("ntimestep"))
        t0 = time.perf_counter()
        chunk = min(max(steps - step, 1), 100)
        first = True
        while step < steps:
            _check_disk(folder, dump_bytes, step)
            chunk = max(1, min(chunk, steps - step))
            t = time.perf_counter()
            try:
                lmp.command(f"run {chunk} pre {'yes' if first else 'no'} post no")
            except Interrupted as exc:
                _stop_on_signal(lmp, folder, exc, step)
            except Exception as exc:  # noqa: BLE001 - LAMMPS raises plain Exceptions
                last = latest_restart(folder)
                raise DemRunError(
                    f"LAMMPS stopped near step {step + chunk} of {steps}: "
                    f"{lammps_cause(exc)}; "
                    + (f"the newest restart is {last.name} (fvsolver dem --resume)" if last
                       else "no restart written yet"), step, last.name if last else None
                ) from None
            first = False
            step = int(lmp.extract_global("ntimestep"))
            rate = chunk / max(time.perf_counter() - t, 1e-9)
            if progress is not None:
                progress(step)
            if report:
                eta = (steps - step) / rate
                log.info(f"dem: step {step}/{steps} ({100 * step / steps:.0f} %), "
                         f"{rate:.4g} steps/s, ETA {_clock(eta)}")
            every = 5.0 if time.perf_counter() - t0 < 60 else 30.0  # seconds a report
            chunk = int(max(10, min(rate * every, 1e7)))
        lmp.command(f"write_data {STATE} nocoeff")  # the end state: [dem] start of a new run
        return start, (steps - start) / max(time.perf_counter() - t0, 1e-9)
    finally:
        lmp.close()
        os.chdir(cwd)


def _check_disk(folder: Path, need: int, step: int) -> None:
    """Stop before a chunk whose dump and restart would not fit on the disk."""
    if need <= 0:
        return
    free = shutil.disk_usage(folder).free
    if free < 3 * need:
        last = latest_restart(folder)
        raise DemRunError(f"the disk holding {folder} is full ({free / 1e6:.3g} MB free, a dump "
                          f"and a restart need {3 * need / 1e6:.3g} MB): stopped at step "
                          f"{step}; free space, then fvsolver dem --resume"
                          + (f" (from {last.name})" if last else ""), step,
                          last.name if last else None)


def _stop_on_signal(lmp, folder: Path, exc: Interrupted, step: int):
    """A signal between two chunks: write restart.stop at the current step, then stop."""
    step = int(lmp.extract_global("ntimestep"))
    try:
        lmp.command("write_restart restart.stop")
        where = "restart.stop"
    except Exception:  # noqa: BLE001
        last = latest_restart(folder)
        where = last.name if last else None
    raise DemRunError(f"{exc.name} at step {step}: the state is in {where}; "
                      "fvsolver dem --resume continues", step, where) from None


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


if __name__ == "__main__":  # one rank of mpirun -n N: rank 0 reports
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    rank = int(os.environ.get("PMI_RANK", os.environ.get("OMPI_COMM_WORLD_RANK", "0")))
    where = Path(sys.argv[1])
    resume_from = latest_restart(where) if "--resume" in sys.argv[3:] else None
    try:
        _run_here(where, int(sys.argv[2]), resume_from, report=rank == 0)
    except DemRunError as exc:
        if rank == 0:
            log.error(f"fvsolver: {exc}")
        sys.exit(3)
