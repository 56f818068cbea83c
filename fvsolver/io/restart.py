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

from fvsolver.errors import InputError
from fvsolver.io.atomic import atomic_path
from fvsolver.solvers.full import FullProblem
from fvsolver.version import __version__

#: long_name of every variable of a checkpoint (all dimensionless, units "1")
LONG_NAMES = {
    "u": "downslope velocity at the cell centres, in units of U",
    "p": "pressure at the cell centres, in units of rho g H cos(theta)",
    "v": "cross-stream velocity on the interior xi-faces, in units of U",
    "w": "slope-normal velocity on the interior sigma-faces, in units of U",
    "s": "free-surface height at the column centres, in units of H",
    "yl": "left contact line y_left, in units of W",
    "yr": "right contact line y_right, in units of W",
}


def write_restart(path: Path, prob: FullProblem, x: np.ndarray, attrs: dict) -> Path:
    """Write the checkpoint atomically; ``attrs`` should carry ``history`` (CF 2.6.2)."""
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
            var.long_name = LONG_NAMES[name]
            var.units = "1"
            var[:] = f[name]
        for name in ("yl", "yr"):
            var = ds.createVariable({"yl": "y_left", "yr": "y_right"}[name], "f8", ())
            var.long_name = LONG_NAMES[name]
            var.units = "1"
            var.assignValue(f[name])
    return Path(path)


def read_restart(path: Path, prob: FullProblem, check=None) -> tuple[np.ndarray, dict]:
    """The state vector stored in ``path`` for ``prob``'s grid, and the file's attributes.

    ``check(attrs)`` (e.g. :func:`check_identity`) runs on the attributes first, before the
    grid and the state are checked, so a checkpoint of another case is refused as such."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no checkpoint to resume from: {path} does not exist",
                         file=str(path), key="--resume")
    try:
        with netCDF4.Dataset(path) as ds:
            attrs = {k: ds.getncattr(k) for k in ds.ncattrs()}
            if check is not None:
                check(attrs)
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
    from fvsolver.solvers.full.stepping import admissible

    if not admissible(prob, x):
        raise InputError("the checkpoint is not a usable state (contact lines out of order or "
                         "a column of zero or negative depth)", file=str(path), key="--resume")
    return x, attrs


# ---- what a checkpoint holds: the case and the stage --------------------------------------
#: resolved keys that may change on resume without changing the problem solved
VOLATILE_KEYS = frozenset({"title", "solver.tolerance", "solver.max_iterations",
                           "solver.max_wall_time_s", "solver.method", "output.figures"})

#: what each stage of a checkpoint means for --resume
STAGES = {
    "initial": "the starting state of a run stopped before its first solve ended",
    "coarse": "a coarse-grid state of the grid sequence, interpolated to this grid",
    "continuation": "a steady state of a continuation point, not of the case",
    "final": "a state of the final grid at the case's values",
}


def _flatten(resolved: dict) -> dict:
    out = {}
    for key, value in resolved.items():
        if isinstance(value, dict) and key != "rheology":
            for k, v in value.items():
                out[f"{key}.{k}"] = v
        elif key == "rheology":
            for k, v in value.items():
                out[f"rheology.{k}"] = v
        else:
            out[key] = value
    return out


def case_identity(case) -> dict:
    """Attributes naming the case a checkpoint belongs to: the case file, its title, and a
    hash of the resolved values that define the problem (VOLATILE_KEYS left out)."""
    import hashlib
    import json

    values = {k: v for k, v in _flatten(case.resolved).items() if k not in VOLATILE_KEYS}
    text = json.dumps(values, sort_keys=True, default=str)
    return {"case_path": str(Path(case.file).resolve()), "case_title": case.title,
            "case_hash": hashlib.sha256(text.encode()).hexdigest()[:16], "case_values": text}


def check_identity(attrs: dict, identity: dict, path: Path) -> list[str]:
    """Refuse (InputError) a checkpoint of another case (another case file, or the same file
    with another channel: the state lives on another section); return the values that differ
    (``key: checkpoint -> now``), empty when the checkpoint is of these very values."""
    import json

    if "case_path" not in attrs:
        return ["the checkpoint carries no case identity (written by an older fvsolver): "
                "its values cannot be compared"]
    try:
        old = json.loads(attrs.get("case_values", "{}"))
    except ValueError:
        old = {}
    new = json.loads(identity["case_values"])
    if attrs["case_path"] != identity["case_path"]:
        raise InputError(
            f"the checkpoint belongs to another case: {attrs['case_path']} "
            f"({attrs.get('case_title', '')!r}), this run is {identity['case_path']} "
            f"({identity['case_title']!r}); allowed: a checkpoint written by this case (run "
            "without --resume to start afresh)", file=str(path), key="--resume")
    if attrs.get("case_hash") == identity["case_hash"]:
        return []
    channel = [k for k in sorted(set(old) | set(new))
               if k.startswith("channel.") and old.get(k) != new.get(k)] if old else []
    if channel:  # the same file, edited: the state lives on another channel
        def values(d):
            return ", ".join(f"{k} = {d.get(k, '(unset)')!r}" for k in channel)

        raise InputError(
            f"the checkpoint belongs to another case: it was written for {attrs['case_path']} "
            f"with {values(old)}, and this run is {identity['case_path']} with {values(new)} "
            "(the channel changed since); allowed: a checkpoint of this channel (run without "
            "--resume to start afresh)", file=str(path), key="--resume")
    return [f"{k}: {old.get(k, '(unset)')!r} in the checkpoint, {new.get(k, '(unset)')!r} now"
            for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)] or [
        "the case values differ from the checkpoint's (not comparable in detail)"]
