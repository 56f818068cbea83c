"""``compare``: both solvers, and their differences at equal (xi, sigma) (``difference.nc``)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic, Grid
from fvsolver.front.attributes import case_attributes, full_attributes
from fvsolver.front.run import run_asymptotic, run_full
from fvsolver.io import netcdf
from fvsolver.io.case import Case
from fvsolver.io.variables import COMPARED

log = logging.getLogger(__name__)


def differences(sol_grid, full_fields, asym: Asymptotic) -> tuple[dict, dict]:
    """Full minus asymptotic at equal (xi, sigma): the same relative position in each
    solution's own wetted section. Returns the difference fields and scalar measures."""
    ny = sol_grid.y.size
    xi = sol_grid.xi if sol_grid.xi is not None else (np.arange(ny) + 0.5) / ny
    ga = asym.grid_at(asym.y_left + asym.width * xi, sol_grid.sigma, xi=xi)
    _, fa = asym.fields_at(ga)
    diff = {k: full_fields[k] - fa[k] for k in COMPARED}
    scalars = {}
    for k in COMPARED:
        ref = float(np.sqrt(np.mean(fa[k] ** 2)))
        if ref > 0:  # (v and w of the flat bed are zero in both: nothing to compare)
            scalars[f"rms_relative_difference_{k}"] = float(np.sqrt(np.mean(diff[k] ** 2))) / ref
    return diff, scalars


def run_compare(case: Case, out: Path, figures: bool | None = None,
                dem_velocity_scale: float = 1.0) -> None:
    """Both solvers, then ``difference.nc`` (full - asymptotic at equal xi, sigma); with a
    ``dem.nc`` in ``out``, ``dem_difference.nc`` too (its velocities times
    ``dem_velocity_scale`` are in the model's units)."""
    case.require_admissible()  # refused before any output (run_full warns in "warn" mode)
    asym = run_asymptotic(case, out, figures)
    sol = run_full(case, out, figures=figures)
    if sol is None:  # the flat bed: compare the files directly
        full, _ = netcdf.read(out / "solution.nc")
        grid_fields = {k: full[k] for k in COMPARED}
        grid = Grid(y=full["y"], sigma=full["sigma"], b=full["b"], s=full["s"])
        attrs = case_attributes(case, "compare")
        attrs.update(y_left=-0.5, y_right=0.5, width=1.0)
    else:
        grid, grid_fields = sol.fields()
        attrs = full_attributes(case, sol, grid, "compare")
    diff, scalars = differences(grid, grid_fields, asym)
    attrs.update(scalars)
    attrs["comment"] = ("full minus asymptotic at equal (xi, sigma), i.e. the same relative "
                        "position in each solution's own wetted cross-section")
    if sol is not None:
        attrs["surface_ratio_difference"] = attrs["surface_ratio_fit"] - attrs["surface_ratio"]
        attrs["width_difference"] = attrs["width"] - asym.width
    path = netcdf.write_fields(out / "difference.nc", grid.y, grid.sigma, grid.b, grid.s,
                               diff, attrs, xi=grid.xi, prefix="full - asymptotic: ")
    for k, v in scalars.items():
        log.info(f"compare: {k} = {v:.4g}")
    if sol is not None:
        log.info(f"compare: s_y/b_y {attrs['surface_ratio_fit']:.4f} (full) vs "
                 f"{attrs['surface_ratio']:.4f} (asymptotic); width {attrs['width']:.5f} vs "
                 f"{asym.width:.5f}")
    log.info(f"wrote {path}")
    if (out / "dem.nc").is_file():  # the grains beside (fvsolver dem --coarse-grain)
        from fvsolver.dem.compare import write_dem_differences

        dem = write_dem_differences(out / "dem.nc", out / "dem_difference.nc", grid,
                                    grid_fields, asym, attrs, dem_velocity_scale)
        if dem is not None:
            log.info(f"wrote {dem}")
