"""CF-1.11 netCDF output, written atomically (temporary file, then rename).

Layout: dimensions ``(sigma, xi)``; coordinate variables ``xi(xi)``, the wetted-width
coordinate ``(y - y_left) / (y_right - y_left)`` of the column centres, and ``sigma(sigma)``;
the auxiliary coordinates ``y(xi)`` (cross-stream position) and ``z(sigma, xi)``
(``coordinates = "z y"`` on every field); ``b(xi)``, ``s(xi)``; fields on ``(sigma, xi)``.

Every file of a case and grid (solution, asymptotic, difference) has the same ``xi`` and
``sigma`` values, bit for bit, so xarray arithmetic between them aligns on the full grid
(``y`` and ``z`` differ between the files and xarray drops them from the result). Until
0.1.0 the dimension was ``y`` with ``y(y)`` its coordinate (the first interface); the values of
``y`` are unchanged. All values are dimensionless in the paper's scaling (3.19)-(3.22).
"""

from __future__ import annotations

import sys
from datetime import UTC, datetime
from pathlib import Path

import netCDF4
import numpy as np

from fvsolver.io.atomic import write_netcdf
from fvsolver.io.variables import Variable, describe
from fvsolver.version import __version__

#: the relation of z to sigma, b and s, recorded on z (``formula`` and ``formula_terms``;
#: docs/files.md says why not CF's ocean_sigma_coordinate)
Z_FORMULA = "z = b + sigma * (s - b)"
Z_FORMULA_TERMS = "sigma: sigma b: b s: s"


def history_line(argv: list[str] | None = None) -> str:
    """CF ``history``: a time stamp and ``fvsolver ARGS``."""
    args = sys.argv[1:] if argv is None else argv
    return history_entry(f"fvsolver {' '.join(args)}")


def history_entry(text: str) -> str:
    """CF ``history``: a time stamp (UTC) and what was run (a command or an API call)."""
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{stamp} {text}".rstrip()


def column_xi(y: np.ndarray, y_left: float, y_right: float) -> np.ndarray:
    """xi = (y - y_left) / (y_right - y_left) of column centres; the exact centres
    (j + 1/2) / ny of a uniform xi grid where y is one to rounding (every fvsolver grid), so
    that files of one grid share their xi values bit for bit."""
    y = np.asarray(y, dtype=float)
    xi = (y - y_left) / (y_right - y_left)
    uniform = (np.arange(y.size) + 0.5) / y.size
    return uniform if np.allclose(xi, uniform, rtol=0.0, atol=1e-9) else xi


def write_fields(path: str | Path, y: np.ndarray, sigma: np.ndarray, b: np.ndarray,
                 s: np.ndarray, fields: dict[str, np.ndarray], attrs: dict,
                 xi: np.ndarray | None = None, prefix: str = "", extra=None) -> Path:
    """Write one solution file atomically; ``fields`` maps names to (sigma, xi) arrays.

    ``xi`` defaults to :func:`column_xi` of ``y`` with the contact lines ``attrs["y_left"]``
    and ``attrs["y_right"]``, or, without them, half a column beyond the outer centres.
    ``prefix`` starts every field's long name (``"full - asymptotic "`` in difference.nc);
    ``extra(ds)`` adds what a file needs beyond the fields (restart.nc: the face unknowns).
    """
    path = Path(path)
    if xi is None:
        if "y_left" in attrs and "y_right" in attrs:
            xi = column_xi(y, float(attrs["y_left"]), float(attrs["y_right"]))
        else:
            yy = np.asarray(y, dtype=float)
            half = 0.5 * (yy[-1] - yy[0]) / max(yy.size - 1, 1) if yy.size > 1 else 0.5
            xi = column_xi(yy, yy[0] - half, yy[-1] + half)
    xi = np.asarray(xi, dtype=float)
    if xi.shape != np.shape(y):
        raise ValueError(f"{path.name}: xi has shape {xi.shape}, y has {np.shape(y)}")
    for name, arr in fields.items():
        describe(name, path.name)  # every field has its entry in the one table
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"refusing to write {path.name}: field {name} has NaN or Inf")

    def fill(ds):
        ds.Conventions = "CF-1.11"
        ds.fvsolver_version = __version__
        ds.source = "fvsolver"
        for key, value in attrs.items():
            ds.setncattr(key, _attr(value))
        ds.createDimension("sigma", sigma.size)
        ds.createDimension("xi", xi.size)
        write_grid(ds, xi, y, sigma, b, s)
        for name, arr in fields.items():
            v = define(ds, describe(name, path.name), prefix, zlib=True, complevel=4)
            v.coordinates = "z y"
            v[:] = arr
        if extra is not None:
            extra(ds)

    write_netcdf(path, fill)
    return path


def define(ds, var: Variable, prefix: str = "", dims: tuple[str, ...] | None = None,
           **options):
    """Create ``var`` in ``ds`` with its table's attributes (long_name, units,
    standard_name, comment, flags); ``prefix`` starts its long name, ``dims`` replaces
    its dimensions (a time axis in front), ``options`` go to createVariable."""
    if var.flags is not None:
        v = ds.createVariable(var.name, "i1", dims or var.dims, **options)
        v.flag_values = np.array(var.flags[0], dtype=np.int8)
        v.flag_meanings = var.flags[1]
    else:
        v = ds.createVariable(var.name, "f8", dims or var.dims, **options)
        v.units = var.units
    v.long_name = prefix + var.long_name
    if var.standard_name:
        v.standard_name = var.standard_name
    if var.comment:
        v.comment = var.comment
    return v


def write_grid(ds, xi, y, sigma, b, s) -> None:
    """The coordinates every file shares: ``xi(xi)``, ``sigma(sigma)``, the auxiliary
    ``y(xi)`` and ``z(sigma, xi)``, and ``b(xi)``, ``s(xi)`` (dimensions already made)."""
    v = define(ds, describe("xi"))
    # cartesian_axis, not CF's axis: the CF checker reads an axis-X variable as a longitude
    # and wants Z left of any other dimension (docs/files.md); cf_xarray reads either
    v.cartesian_axis = "X"
    v[:] = xi
    v = define(ds, describe("y"))
    v[:] = y
    v = define(ds, describe("sigma"))
    v.cartesian_axis = "Z"
    v[:] = sigma
    z = b[None, :] + sigma[:, None] * (s - b)[None, :]
    v = define(ds, describe("z"))
    v.formula = Z_FORMULA
    v.formula_terms = Z_FORMULA_TERMS
    v.comment = (f"{Z_FORMULA}, exactly: formula_terms names the variables of the formula "
                 "(not one of CF's parametric forms: see fvsolver's docs/files.md)")
    v[:] = z
    for name in ("b", "s"):
        v = define(ds, describe(name))
        v.coordinates = "y"
        v[:] = b if name == "b" else s


def _attr(value):
    if isinstance(value, bool):
        return int(value)
    if value is None:
        return "none"
    return value


def read(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """All variables (as arrays) and global attributes of a file fvsolver wrote."""
    with netCDF4.Dataset(path) as ds:
        data = {name: np.array(var[:]) for name, var in ds.variables.items()}
        attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
    return data, attrs
