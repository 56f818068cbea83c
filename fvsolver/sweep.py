"""Parameter sweeps: the Cartesian product of ``--vary`` values, one sub-folder per run.

Every combination is validated before any run starts, so a bad value fails at once
(exit 2). Runs execute serially, in local processes (``--workers N``), or on a Dask cluster
(``--executor dask``, optional extra ``fvsolver[dask]``).
"""

from __future__ import annotations

import csv
import itertools
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .atomic import atomic_write
from .case import load_case, parse_override
from .errors import InputError
from .pipeline import Log, output_dir, run_asymptotic, run_full, write_resolved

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
    """One run of a sweep (a top-level function, so that processes and Dask can ship it)."""
    case = load_case(case_dir, overrides)
    out_path = Path(out)
    log = Log(out_path / "log.txt", quiet=True)
    try:
        write_resolved(case, out_path)
        sol = run_asymptotic(case, out_path, log)
        row = {k: v for k, v in sol.summary().items() if k in RESULT_KEYS}
        row.update(epsilon=case.epsilon, froude=case.froude)
        if case.method == "full":
            full = run_full(case, out_path, log)
            from .netcdf import read

            attrs = read(out_path / "solution.nc")[1]
            row.update(full_iterations=int(attrs["iterations"]),
                       full_residual=float(attrs["residual"]),
                       full_wall_time_s=float(attrs["wall_time_s"]))
            if full is not None:  # a bounded channel: the comparison with section 4
                row.update(comparison(full, sol))
        return row
    finally:
        log.close()


def comparison(full, asym) -> dict:
    """Scalars comparing a full solution with the asymptotic one (a sweep row's columns)."""
    from .pipeline import differences
    from .plotting import streamfunction

    grid, fields = full.fields()
    _, scalars = differences(grid, fields, asym)
    st = full.state
    eps = asym.epsilon
    psi = streamfunction(grid.z, fields["v"]) / eps
    ny = grid.y.size
    ga = asym.grid_at(asym.y_left + asym.width * (np.arange(ny) + 0.5) / ny, grid.sigma)
    right = slice(ny // 2, ny)
    psi_a = asym.psi(np.broadcast_to(ga.y, ga.z.shape), ga.z)
    out = {f"full_{k}": v for k, v in scalars.items()}
    out.update(full_width=float(st["yr"] - st["yl"]), full_y_left=float(st["yl"]),
               full_y_right=float(st["yr"]),
               full_surface_ratio_fit=float(np.polyfit(grid.b, grid.s, 1)[0]),
               full_psi_over_eps_max_right=float(psi[:, right].max()),
               full_psi_over_eps_min_right=float(psi[:, right].min()),
               asymptotic_psi1_max_right=float(psi_a[:, right].max()),
               asymptotic_psi1_min_right=float(psi_a[:, right].min()))
    return out


def sweep(case_dir: str, varies: list[str], base_overrides: list[str], out: str | None,
          executor: str = "local", workers: int = 1, scheduler: str | None = None) -> Path:
    keys, runs = combinations(varies)
    case = load_case(case_dir, base_overrides)
    root = output_dir(case, out) / "sweep"
    for ov in runs:  # validate everything before running anything
        load_case(case_dir, base_overrides + ov)
    jobs = [(case_dir, base_overrides + ov, str(root / f"run-{i:04d}"))
            for i, ov in enumerate(runs)]
    print(f"sweep: {len(jobs)} runs into {root}")
    if executor == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError("--executor dask needs Dask: pip install 'fvsolver[dask]'",
                             key="--executor") from None
        cluster = None if scheduler else LocalCluster(n_workers=workers, threads_per_worker=1)
        with Client(scheduler or cluster) as client:
            futures = [client.submit(run_one, *job, pure=False) for job in jobs]
            rows = client.gather(futures)
        if cluster is not None:
            cluster.close()
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(run_one, *zip(*jobs)))
    else:
        rows = []
        for i, job in enumerate(jobs):
            rows.append(run_one(*job))
            print(f"sweep: {i + 1}/{len(jobs)} {' '.join(runs[i])}")
    table = root / "sweep.csv"
    columns = ["run", *keys, *sorted({k for r in rows for k in r})]

    def write(fh):
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        for i, (ov, row) in enumerate(zip(runs, rows)):
            values = {k: parse_override(o)[1] for k, o in zip(keys, ov)}
            writer.writerow({"run": f"run-{i:04d}", **values, **row})

    atomic_write(table, write)
    print(f"wrote {table}")
    return table
