"""Outputs of ``fvsolver infer``: JSON records and the table (atomic writes); figures 9 and
10 are drawn by :mod:`fvsolver.figures.inference`."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from fvsolver.io.atomic import atomic_write


# ---- writing ------------------------------------------------------------------------------
def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(path: Path, record: dict) -> Path:
    text = json.dumps(_clean(record), indent=2) + "\n"
    return atomic_write(path, lambda fh: fh.write(text))


TABLE_COLUMNS = ("file", "theta_deg", "flux_kg_s", "inertial_number", "inertial_number_std",
                 "mu1", "mu1_std", "N2", "N2_std", "surface_ratio", "surface_ratio_std",
                 "r_parabola", "r_parabola_std", "C", "C_choice", "n_points_used",
                 "max_depth_m", "width_m", "uncertainty_method", "warnings")


def table_rows(records: list[dict]) -> tuple[list[str], list[dict]]:
    truth_keys = sorted({k for r in records for k, v in r["metadata"].items()
                         if k.startswith("true_") and isinstance(v, float)})
    full = ["N2_full_model", "N2_full_model_std"] if any("full_model" in r for r in records) \
        else []
    cols = [*TABLE_COLUMNS, *full, *truth_keys]
    rows = []
    for r in records:
        row = {"file": Path(r["file"]).name, "theta_deg": r["inputs"]["theta_deg"],
               "flux_kg_s": r["inputs"]["flux_kg_s"],
               "r_parabola": r["parabola_fit"]["r"], "r_parabola_std": r["parabola_fit"]["r_std"],
               "max_depth_m": r["wetted_region"]["max_depth_m"],
               "width_m": r["wetted_region"]["width_m"],
               "uncertainty_method": r["uncertainty"]["method"],
               "warnings": "; ".join(r.get("warnings") or [])}
        for k in (*TABLE_COLUMNS, *full):
            row.setdefault(k, r.get(k))
        for k in truth_keys:
            row[k] = r["metadata"].get(k)
        rows.append(row)
    return cols, rows


def write_table(path: Path, records: list[dict]) -> Path:
    cols, rows = table_rows(records)

    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else ""
        return str(v)

    def writer(fh):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for row in rows:
            w.writerow([fmt(row.get(c)) for c in cols])

    return atomic_write(path, writer)
