"""The coarse-grained DEM against the section-4 solution of a case, at equal (xi, sigma):
RMS differences of u, v, w, p (dimensionless, the cells of dem.nc) and the surface ratio
s_y / b_y of each (the paper's figures 6 and 7)."""

from __future__ import annotations

import numpy as np

from fvsolver.asymptotic.solution import solve_asymptotic


def against_asymptotic(case, dem: dict, rheology=None) -> dict[str, float]:
    """``dem``: the arrays of dem.nc (:func:`fvsolver.io.netcdf.read`); ``rheology``:
    laws to use instead of the case's (e.g. those fitted to the DEM)."""
    laws = case.rheology if rheology is None else rheology
    sol = solve_asymptotic(case.channel, laws, case.theta, case.epsilon, case.I_char
                           if rheology is None else None)
    nsigma, ny = dem["u"].shape
    _, f = sol.fields(ny, nsigma)
    out = {"model_surface_ratio": float(sol.r), "model_width": float(sol.width),
           "model_I0": float(sol.I0)}
    b, s = dem["b"], dem["s"]
    out["dem_surface_ratio"] = float(np.polyfit(b, s, 1)[0])
    scale = sol.I_char / case.I_char  # in the case's U: U scales with I_char (3.16)
    for name in ("u", "v", "w", "p"):
        model = f[name] * (scale if name in "uvw" else 1.0)
        diff = dem[name] - model
        out[f"rms_{name}"] = float(np.sqrt(np.mean(diff**2)))
        out[f"rms_{name}_model"] = float(np.sqrt(np.mean(model**2)))
    return out


def write_dem_differences(dem_path, path, grid, full_fields: dict, asym, attrs: dict,
                          velocity_scale: float = 1.0):
    """``fvsolver compare`` with a ``dem.nc`` beside: DEM minus full and DEM minus
    asymptotic at equal (xi, sigma), on the DEM's grid (``dem_difference.nc``); None (and a
    warning) when the grids differ. ``velocity_scale`` turns dem.nc's velocities into the
    model's units (its U follows its law's I_char: U(case) / U(model)). The secondary flow
    of each (fvsolver.dem.secondary) goes into the attributes, with the DEM's errors."""
    import logging

    from fvsolver.dem import secondary
    from fvsolver.io import netcdf
    from fvsolver.io.variables import COMPARED, Variable, describe, register

    log = logging.getLogger("fvsolver")
    dem, dattrs = netcdf.read(dem_path)
    for k in ("u", "v", "w"):
        dem[k] = dem[k] * velocity_scale
    if dem["u"].shape != full_fields["u"].shape:
        log.warning(f"warning: {dem_path} is on a {dem['u'].shape} (sigma, xi) grid, the "
                    f"solution on {full_fields['u'].shape}: no DEM comparison")
        return None
    ny = dem["u"].shape[1]
    xi = (np.arange(ny) + 0.5) / ny
    _, fa = asym.fields_at(asym.grid_at(asym.y_left + asym.width * xi, grid.sigma))
    diff, out = {}, dict(attrs)
    for ref_name, ref in (("full", full_fields), ("asymptotic", fa)):
        for k in COMPARED:
            d = dem[k] - ref[k]
            diff[f"{k}_dem_minus_{ref_name}"] = d
            register(Variable(f"{k}_dem_minus_{ref_name}",
                              f"DEM - {ref_name}: {describe(k).long_name}",
                              files="dem_difference"))
            norm = float(np.sqrt(np.mean(ref[k] ** 2)))
            if norm > 0:
                out[f"rms_relative_difference_{k}_dem_{ref_name}"] = float(
                    np.sqrt(np.mean(d**2))) / norm
    xi_full = grid.xi if grid.xi is not None else xi
    for label, v, w, x in (("dem", dem["v"], dem["w"], xi), ("full", full_fields["v"],
                                                             full_fields["w"], xi_full),
                           ("asymptotic", fa["v"], fa["w"], xi)):
        bands = secondary.bands(v, w, x, grid.sigma)
        se = {k: float(dattrs.get(f"{k}_se", -1.0)) * velocity_scale
              if label == "dem" else 0.0 for k in bands}
        for k, val in bands.items():
            out[f"{k}_{label}"] = val
            if label == "dem":
                out[f"{k}_{label}_se"] = se[k]
        stats = {k: (val, se[k] if se[k] > 0 else 0.0) for k, val in bands.items()}
        out[f"secondary_sense_{label}"] = secondary.sense(stats) if label != "dem" or \
            min(se.values()) > 0 else "unknown (no errors in dem.nc)"
    out["dem_velocity_scale"] = velocity_scale
    out["dem_surface_ratio_fit"] = float(np.polyfit(dem["b"], dem["s"], 1)[0])
    out["dem_width"] = float(dattrs.get("width", np.nan))
    out["dem_n_snapshots"] = int(dattrs.get("n_snapshots", 0))
    out["comment"] = ("DEM (dem.nc) minus the full and the asymptotic solutions at equal "
                      "(xi, sigma), on the DEM's own grid; the asymptotic solution closes its "
                      "own fill by the flux (4.34), so under area control it is not at the "
                      "DEM's state: compare its sense, not its size")
    for k, v in out.items():
        if k.startswith("rms_relative_difference_") and "_dem_" in k:
            log.info(f"compare: {k} = {v:.4g}")
    return netcdf.write_fields(path, dem["y"], dem["sigma"], dem["b"], dem["s"], diff, out)
