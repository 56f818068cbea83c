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
