"""Parameter sweeps: the Cartesian product of ``--vary`` values, one sub-folder per run.

Every combination is validated before any run starts, so a bad value fails at once
(exit 2). Runs execute serially, in local processes (``--workers N``), or on a Dask cluster
(``--executor dask``, optional extra ``fvsolver[dask]``).

A run that fails while solving (an input error found only then, exit 2, or a solver that
does not converge, exit 3) does not stop the sweep: ``sweep.csv`` is rewritten (atomically)
after every finished run, one row per finished run with its ``status`` (``ok`` or
``failed``), ``exit_code`` and ``error``; the sweep exits non-zero at the end if any run
failed. ``--resume`` keeps the rows already ``ok`` in ``sweep.csv`` (same run folder, same
varied values) and runs only the others. Ctrl-C keeps the finished rows and exits 130.
"""

from __future__ import annotations

import csv
import itertools
import logging
import signal
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from fvsolver.errors import EXIT_INPUT, EXIT_SOLVER, InputError, SolverError, WriteError
from fvsolver.figures.plots import streamfunction
from fvsolver.front.attributes import output_dir, write_resolved
from fvsolver.front.compare import differences
from fvsolver.front.invocation import invoked_as
from fvsolver.front.logs import log_file, terminal_silenced
from fvsolver.front.run import run_asymptotic, run_full
from fvsolver.io.atomic import atomic_write
from fvsolver.io.case import load_case
from fvsolver.io.lock import output_lock
from fvsolver.io.netcdf import read
from fvsolver.io.schema import parse_override
from fvsolver.model import columns

log = logging.getLogger(__name__)

#: exit code of a sweep stopped by Ctrl-C (128 + SIGINT, the shell convention)
EXIT_INTERRUPTED = 130
#: exit code recorded for a run that failed with an unexpected error (a bug: see its
#: ``traceback.txt``)
EXIT_INTERNAL = 1
#: the outcome columns of ``sweep.csv``, after ``run`` and the varied keys
STATUS_COLUMNS = ("status", "exit_code", "error")


class SweepError(Exception):
    """A sweep that finished with failed runs, or was interrupted (``exit_code``)."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


#: scalar results collected per run (from the asymptotic solution and the full solver)
RESULT_KEYS = ("epsilon", "froude", "I_char", "I0", "C", "surface_ratio", "fill_level",
               "width", "y_left", "y_right", "max_depth", "flux")


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` on commas outside brackets and braces."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts if p.strip()]


def combinations(varies: list[str]) -> tuple[list[str], list[list[str]]]:
    """Keys and, for every run, its list of ``KEY=VALUE`` overrides."""
    keys, values = [], []
    for text in varies:
        if "=" not in text:
            raise InputError(f"--vary {text!r}: expected KEY=V1,V2,...", key="--vary")
        key, raw = text.split("=", 1)
        vals = split_values(raw)
        if not vals:
            raise InputError(f"--vary {text!r}: no values", key="--vary")
        keys.append(key.strip())
        values.append(vals)
    runs = [[f"{k}={v}" for k, v in zip(keys, combo)] for combo in itertools.product(*values)]
    return keys, runs


def run_one(case_dir: str, overrides: list[str], out: str) -> dict:
    """One run of a sweep (a top-level function, so that processes and Dask can ship it); its
    messages go to its own ``log.txt``, none to the terminal."""
    case = load_case(case_dir, overrides)
    out_path = Path(out)
    with terminal_silenced(), log_file(out_path / "log.txt"), invoked_as(None):  # history:
        # the member's own command (fvsolver run CASE --set ...), wherever it runs
        return _run_one(case, out_path)


def _run_one(case, out_path: Path) -> dict:
    try:
        write_resolved(case, out_path)
        sol = run_asymptotic(case, out_path)
        row = {k: v for k, v in sol.summary().items() if k in RESULT_KEYS}
        row.update(epsilon=case.epsilon, froude=case.froude)
        if case.method == "full":
            full = run_full(case, out_path)
            attrs = read(out_path / "solution.nc")[1]
            row.update(full_iterations=int(attrs["iterations"]),
                       full_residual=float(attrs["residual"]),
                       full_wall_time_s=float(attrs["wall_time_s"]))
            if full is not None:  # a bounded channel: the comparison with section 4
                row.update(comparison(full, sol))
        return row
    except InputError as exc:  # found while solving: name the case file
        if exc.file is None:
            exc.file = case.file
        raise


def _failed(exit_code: int, kind: str, exc: BaseException) -> dict:
    message = " ".join(str(exc).split())  # one line in the table
    return {"status": "failed", "exit_code": exit_code, "error": f"{kind}: {message}"}


def run_member(case_dir: str, overrides: list[str], out: str) -> dict:
    """:func:`run_one` with its outcome as the row: ``status``, ``exit_code``, ``error``.

    Input errors (exit code 2) and solver errors (3) become a ``failed`` row; so does any
    other exception (1, an internal error), whose traceback goes to ``OUT/traceback.txt``.
    Only ``KeyboardInterrupt`` and ``SystemExit`` pass through.
    """
    import time

    t0 = time.perf_counter()
    row = _member(case_dir, overrides, out)
    return {**row, "run_time_s": round(time.perf_counter() - t0, 3)}


def _member(case_dir: str, overrides: list[str], out: str) -> dict:
    try:
        row = run_one(case_dir, overrides, out)
    except InputError as exc:
        return _failed(exc.exit_code, "input error", exc)
    except SolverError as exc:
        return _failed(exc.exit_code, "solver error", exc)
    except WriteError as exc:  # a full disk: exit code 3, as on the command line
        return _failed(exc.exit_code, "write error", exc)
    except Exception as exc:
        tb = Path(out) / "traceback.txt"
        try:
            text = traceback.format_exc()
            atomic_write(tb, lambda fh: fh.write(text))
        except (OSError, WriteError):
            pass
        row = _failed(EXIT_INTERNAL, "internal error", exc)
        row["error"] += f" (traceback in {tb})"
        return row
    return {"status": "ok", "exit_code": 0, "error": "", **row}


def comparison(full, asym) -> dict:
    """Scalars comparing a full solution with the asymptotic one (a sweep row's columns)."""
    grid, fields = full.fields()
    _, scalars = differences(grid, fields, asym)
    st = full.state
    eps = asym.epsilon
    psi = streamfunction(grid.z, fields["v"]) / eps
    ny = grid.y.size
    ga = asym.grid_at(asym.y_left + asym.width * grid.xi, grid.sigma)
    right = slice(ny // 2, ny)
    psi_a = asym.psi(np.broadcast_to(ga.y, ga.z.shape), ga.z)
    out = {f"full_{k}": v for k, v in scalars.items()}
    out.update(full_width=float(st["yr"] - st["yl"]), full_y_left=float(st["yl"]),
               full_y_right=float(st["yr"]),
               full_surface_ratio_fit=columns.surface_ratio_fit(grid.xi, grid.b, grid.s),
               full_surface_ratio_fit_central=columns.surface_ratio_fit(
                   grid.xi, grid.b, grid.s, band=columns.CENTRAL_BAND),
               full_psi_over_eps_max_right=float(psi[:, right].max()),
               full_psi_over_eps_min_right=float(psi[:, right].min()),
               asymptotic_psi1_max_right=float(psi_a[:, right].max()),
               asymptotic_psi1_min_right=float(psi_a[:, right].min()))
    return out




def read_table(path: Path) -> dict[str, dict]:
    """The rows of an existing ``sweep.csv`` by run name (empty if there is none).

    A table written before the status columns existed holds only successful runs (it was
    written only when every run succeeded): its rows count as ``ok``.
    """
    if not path.is_file():
        return {}
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"--resume: cannot read the table ({exc}); allowed: a sweep.csv "
                         "written by fvsolver sweep (or remove it to start again)",
                         file=str(path), key="--resume") from None
    out = {}
    for row in rows:
        if row.get("run"):
            row = {k: v for k, v in row.items() if k is not None}
            row.setdefault("status", "ok")
            row["status"] = row["status"] or "ok"
            row.setdefault("exit_code", "0")
            row.setdefault("error", "")
            out[row["run"]] = row
    return out


def _ignore_sigint() -> None:  # worker processes: Ctrl-C is the parent's to handle
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _execute(todo, jobs, finished, executor, workers, scheduler) -> None:
    """Run ``jobs[i]`` for ``i`` in ``todo``; call ``finished(i, row)`` as each one ends."""
    if executor == "dask":
        try:
            from dask.distributed import Client, LocalCluster
            from dask.distributed import as_completed as dask_completed
        except ImportError:
            raise InputError("--executor dask needs Dask: pip install 'fvsolver[dask]'",
                             key="--executor") from None
        cluster = None if scheduler else LocalCluster(n_workers=workers, threads_per_worker=1)
        try:
            with Client(scheduler or cluster) as client:
                futures = [client.submit(run_member, *jobs[i], pure=False) for i in todo]
                index = {f.key: i for f, i in zip(futures, todo)}
                for fut in dask_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as exc:  # the worker died
                        row = _failed(EXIT_INTERNAL, "internal error (Dask worker)", exc)
                    finished(index[fut.key], row)
        finally:
            if cluster is not None:
                cluster.close()
    elif workers > 1:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
        try:
            futures = {pool.submit(run_member, *jobs[i]): i for i in todo}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # the worker process died (memory, a crash)
                    row = _failed(EXIT_INTERNAL, "internal error (worker process)", exc)
                finished(futures[fut], row)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()  # the workers ignore SIGINT: stop the runs in progress
            raise
        pool.shutdown()
    else:
        for i in todo:
            finished(i, run_member(*jobs[i]))


def sweep(case_dir: str, varies: list[str], base_overrides: list[str], out: str | None,
          executor: str = "local", workers: int = 1, scheduler: str | None = None,
          resume: bool = False) -> Path:
    """Run every combination; return the path of ``sweep.csv``.

    Raises :class:`SweepError` (after writing the table) if any run failed, with exit code
    2 if any failure was an input error, else 3 for solver errors (1 for internal errors
    only), or 130 if interrupted by Ctrl-C.
    """
    keys, runs = combinations(varies)
    case = load_case(case_dir, base_overrides)
    # --out DIR: DIR/sweep.csv and DIR/run-NNNN; by default a sweep/ folder in the case's
    # output folder, apart from the files of a run there
    root = Path(out) if out else output_dir(case, None) / "sweep"
    for ov in runs:  # validate everything before running anything
        load_case(case_dir, base_overrides + ov)
    with output_lock(root, f"fvsolver sweep {case_dir}"):  # one sweep per folder
        return _sweep(case_dir, keys, runs, base_overrides, root, executor, workers,
                      scheduler, resume)


def _sweep(case_dir, keys, runs, base_overrides, root: Path, executor, workers, scheduler,
           resume) -> Path:
    import time

    names = [f"run-{i:04d}" for i in range(len(runs))]
    values = [{k: str(parse_override(o)[1]) for k, o in zip(keys, ov)} for ov in runs]
    jobs = [(case_dir, base_overrides + ov, str(root / name)) for ov, name in zip(runs, names)]
    table = root / "sweep.csv"
    rows: dict[int, dict] = {}
    if resume:
        previous = read_table(table)
        for i, name in enumerate(names):
            old = previous.get(name)
            if (old is not None and old["status"] == "ok"
                    and all(old.get(k) == values[i][k] for k in keys)):
                rows[i] = old
    todo = [i for i in range(len(jobs)) if i not in rows]
    note = f" ({len(rows)} already ok in {table.name}, {len(todo)} to run)" if resume else ""
    log.info("sweep: %d runs into %s%s", len(jobs), root, note)

    def write_table() -> None:
        extra = sorted({k for r in rows.values() for k in r}
                       - {"run", *keys, *STATUS_COLUMNS})
        columns = ["run", *keys, *STATUS_COLUMNS, *extra]

        def write(fh):
            writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
            writer.writeheader()
            for i in sorted(rows):
                writer.writerow({**rows[i], "run": names[i], **values[i]})

        atomic_write(table, write)

    t_start = time.perf_counter()
    ran = []

    def finished(i: int, row: dict) -> None:
        rows[i] = row
        ran.append(i)
        write_table()
        done = len(rows)
        state = "ok" if row["status"] == "ok" else \
            f"FAILED (exit {row['exit_code']}): {row['error']}"
        took = f" ({float(row['run_time_s']):.1f} s)" if "run_time_s" in row else ""
        left = len(jobs) - done
        # the ETA from this sweep's throughput so far (parallel runs included)
        eta = ((time.perf_counter() - t_start) / len(ran) * left) if left else 0.0
        tail = f"; ETA {eta:.0f} s for {left} more" if left else ""
        log.info("sweep: %d/%d %s %s %s%s%s", done, len(jobs), names[i], " ".join(runs[i]),
                 state, took, tail)

    if rows or not todo:
        write_table()
    try:
        _execute(todo, jobs, finished, executor, workers, scheduler)
    except KeyboardInterrupt:
        kept = f"their rows are in {table}" if rows else "no table written"
        raise SweepError(
            f"sweep interrupted (Ctrl-C): {len(rows)} of {len(jobs)} runs finished, {kept}; "
            "continue with --resume", EXIT_INTERRUPTED) from None
    log.info("wrote %s", table)
    failed = [i for i in sorted(rows) if rows[i]["status"] != "ok"]
    if failed:
        codes = {int(rows[i]["exit_code"]) for i in failed}
        code = EXIT_INPUT if EXIT_INPUT in codes else (
            EXIT_SOLVER if EXIT_SOLVER in codes else EXIT_INTERNAL)
        listed = "; ".join(f"{names[i]} ({' '.join(runs[i])}): {rows[i]['error']}"
                           for i in failed[:5])
        more = f"; and {len(failed) - 5} more" if len(failed) > 5 else ""
        raise SweepError(
            f"{len(failed)} of {len(jobs)} sweep runs failed: {listed}{more}. Every run's "
            f"outcome is in {table}; after fixing, rerun with --resume to run only the failed "
            "ones", code)
    return table
