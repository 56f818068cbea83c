"""Checkpoints of the full solver: ``restart.nc`` holds the unknowns where they live.

Variables (dimensionless, the paper's scaling): ``u``, ``p`` on (sigma, y) cell centres;
``v`` on (sigma, y_face) interior xi-faces; ``w`` on (sigma_face, y) interior sigma-faces;
``s`` on y; scalars ``y_left`` and ``y_right``. Attributes give the grid, the pseudo-time
step reached, the residual and the case it belongs to. Written atomically, so a crash while
writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np

from . import __version__
from .atomic import atomic_path
from .errors import InputError
from .full import FullProblem


def write_restart(path: Path, prob: FullProblem, x: np.ndarray, attrs: dict) -> Path:
    f = prob.unpack(x)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"refusing to write {path.name}: the state has NaN or Inf")
    with atomic_path(Path(path)) as tmp, netCDF4.Dataset(tmp, "w", format="NETCDF4") as ds:
        ds.Conventions = "CF-1.11"
        ds.title = "fvsolver full-solver checkpoint"
        ds.fvsolver_version = __version__
        for key, value in attrs.items():
            ds.setncattr(key, value)
        ds.nsigma = prob.nsigma
        ds.ny = prob.ny
        ds.createDimension("sigma", prob.nsigma)
        ds.createDimension("sigma_face", prob.nsigma - 1)
        ds.createDimension("y", prob.ny)
        ds.createDimension("y_face", prob.ny - 1)
        dims = {"u": ("sigma", "y"), "p": ("sigma", "y"), "v": ("sigma", "y_face"),
                "w": ("sigma_face", "y"), "s": ("y",)}
        for name, dd in dims.items():
            var = ds.createVariable(name, "f8", dd)
            var[:] = f[name]
        for name in ("yl", "yr"):
            var = ds.createVariable({"yl": "y_left", "yr": "y_right"}[name], "f8", ())
            var.assignValue(f[name])
    return Path(path)


def read_restart(path: Path, prob: FullProblem) -> tuple[np.ndarray, dict]:
    """The state vector stored in ``path`` for ``prob``'s grid, and the file's attributes."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no checkpoint to resume from: {path} does not exist",
                         file=str(path), key="--resume")
    try:
        with netCDF4.Dataset(path) as ds:
            attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
            grid = (int(ds.nsigma), int(ds.ny))
            if grid != (prob.nsigma, prob.ny):
                raise InputError(
                    f"the checkpoint is for a {grid[0]} x {grid[1]} (nsigma x ny) grid, the "
                    f"case asks for {prob.nsigma} x {prob.ny}; allowed: the same grid",
                    file=str(path), key="grid")
            data = {k: np.array(ds[k][:], dtype=float) for k in ("u", "v", "w", "p", "s")}
            yl = float(ds["y_left"][...])
            yr = float(ds["y_right"][...])
    except InputError:
        raise
    except (OSError, KeyError, AttributeError, IndexError, ValueError, TypeError) as exc:
        raise InputError(f"not a readable fvsolver checkpoint ({exc})", file=str(path),
                         key="--resume") from exc
    for name, arr in data.items():
        if arr.shape != prob.shapes[name]:
            raise InputError(f"variable {name} has shape {arr.shape}, the grid needs "
                             f"{prob.shapes[name]}", file=str(path), key="--resume")
    x = prob.pack(data["u"], data["v"], data["w"], data["p"], data["s"], yl, yr)
    if not np.all(np.isfinite(x)):
        raise InputError("the checkpoint holds NaN or Inf", file=str(path), key="--resume")
    from .full import _admissible

    if not _admissible(prob, x):
        raise InputError("the checkpoint is not a usable state (contact lines out of order or "
                         "a column of zero or negative depth)", file=str(path), key="--resume")
    return x, attrs
