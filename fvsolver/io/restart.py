"""Checkpoints of the full solver: ``restart.nc`` holds the unknowns where they live.

The layout of ``solution.nc`` (:func:`fvsolver.io.netcdf.write_fields`): dimensions
``sigma`` and ``xi``, the coordinates ``xi``, ``sigma``, ``y``, ``z``, ``b``, ``s`` (``s``
is the free-surface unknown), ``u`` and ``p`` on (sigma, xi) cell centres; and the face
unknowns on their own dimensions, with coordinate variables: ``v`` on (sigma, xi_face)
interior xi-faces, ``w`` on (sigma_face, xi) interior sigma-faces; scalars ``y_left`` and
``y_right``. All dimensionless (the paper's scaling). Attributes give the grid (``nsigma``,
``ny``), the pseudo-time step reached, the residual and the case it belongs to. Written
atomically, so a failed write leaves the previous checkpoint intact.

Until this layout (fvsolver 0.1.0 before issue 21) the dimensions were ``y``, ``y_face``,
``sigma_face`` without coordinate variables; :func:`read_restart` reads the variables by
name, so those files are still read.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import netCDF4
import numpy as np

from fvsolver.errors import InputError
from fvsolver.io import netcdf

if TYPE_CHECKING:  # a checkpoint takes the problem's grid, pack and unpack, duck-typed
    from fvsolver.solvers.full import FullProblem

#: long_name of the face unknowns and the contact lines (all dimensionless, units "1")
LONG_NAMES = {
    "v": "cross-stream velocity v / U on the interior xi-faces",
    "w": "slope-normal velocity w / U on the interior sigma-faces",
    "yl": "left contact line y_left / W",
    "yr": "right contact line y_right / W",
}


def face_positions(prob: FullProblem, yl: float, yr: float) -> tuple[np.ndarray, ...]:
    """xi and sigma of the cell centres and of the interior faces of ``prob``'s grid.

    The problem's own positions where it has them (``xi_faces``, ``sigma_centres``,
    ``sigma_faces``: a clustered grid); otherwise the centres are those of
    ``prob.centres`` and the faces lie midway between them (the uniform lattice)."""
    yc = prob.centres(yl, yr)
    xi_c = getattr(prob, "xi_centres", None)
    xi_c = netcdf.column_xi(yc, yl, yr) if xi_c is None else np.asarray(xi_c, dtype=float)
    n = prob.nsigma
    xi_f = getattr(prob, "xi_faces", None)
    xi_f = 0.5 * (xi_c[1:] + xi_c[:-1]) if xi_f is None else np.asarray(xi_f, dtype=float)
    sig_c = getattr(prob, "sigma_centres", None)
    sig_c = (np.arange(n) + 0.5) / n if sig_c is None else np.asarray(sig_c, dtype=float)
    sig_f = getattr(prob, "sigma_faces", None)
    sig_f = 0.5 * (sig_c[1:] + sig_c[:-1]) if sig_f is None else np.asarray(sig_f,
                                                                               dtype=float)
    return yc, xi_c, xi_f, sig_c, sig_f


def write_restart(path: Path, prob: FullProblem, x: np.ndarray, attrs: dict) -> Path:
    """Write the checkpoint atomically; ``attrs`` should carry ``history`` (CF 2.6.2)."""
    f = prob.unpack(x)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"refusing to write {Path(path).name}: the state has NaN or Inf")
    yc, xi_c, xi_f, sig_c, sig_f = face_positions(prob, f["yl"], f["yr"])
    b = np.asarray(prob.channel.b(yc), dtype=float)

    def faces(ds):
        for dim, values, long_name in (
                ("xi_face", xi_f, "wetted-width coordinate xi of the interior xi-faces"),
                ("sigma_face", sig_f, "terrain-following coordinate sigma of the interior "
                                      "sigma-faces")):
            ds.createDimension(dim, values.size)
            var = ds.createVariable(dim, "f8", (dim,))
            var.long_name = long_name
            var.units = "1"
            var[:] = values
        for name, dims in (("v", ("sigma", "xi_face")), ("w", ("sigma_face", "xi"))):
            var = ds.createVariable(name, "f8", dims)
            var.long_name = LONG_NAMES[name]
            var.units = "1"
            var[:] = f[name]
        for name in ("yl", "yr"):
            var = ds.createVariable({"yl": "y_left", "yr": "y_right"}[name], "f8", ())
            var.long_name = LONG_NAMES[name]
            var.units = "1"
            var.assignValue(f[name])

    file_attrs = {"title": "fvsolver full-solver checkpoint", **attrs,
                  "nsigma": prob.nsigma, "ny": prob.ny,
                  "column_clustering": float(getattr(prob, "clustering", 0.0))}
    file_attrs.pop("y_left", None)  # (the variables hold them)
    file_attrs.pop("y_right", None)
    netcdf.write_fields(path, yc, sig_c, b, f["s"], {"u": f["u"], "p": f["p"]}, file_attrs,
                        xi=xi_c, extra=faces)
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
                    f"the checkpoint is for a {grid[1]} x {grid[0]} (ny x nsigma) grid, the "
                    f"case asks for {prob.ny} x {prob.nsigma}; allowed: the same grid",
                    file=str(path), key="grid")
            a = float(attrs.get("column_clustering", 0.0))
            if a != getattr(prob, "clustering", 0.0):
                raise InputError(
                    f"the checkpoint's columns have clustering {a:g}, the case asks for "
                    f"{prob.clustering:g}; allowed: the same grid", file=str(path),
                    key="grid.clustering")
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
    if not _usable(prob, x):
        raise InputError("the checkpoint is not a usable state (contact lines out of order or "
                         "a column of zero or negative depth)", file=str(path), key="--resume")
    return x, attrs


def _usable(prob: FullProblem, x: np.ndarray) -> bool:
    """Contact lines ordered, depth positive at every centre (the test the solver's steps
    pass, ``solvers.full.stepping.admissible``, on the checkpoint's own arrays)."""
    f = prob.unpack(x)
    if not (np.all(np.isfinite(x)) and f["yr"] > f["yl"]):
        return False
    b = np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    return bool(np.all(f["s"] - b > 0))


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
    """Refuse (InputError) a checkpoint of another case; return the values that differ
    (``key: checkpoint -> now``), empty when the checkpoint is of these very values."""
    import json

    if "case_path" not in attrs:
        return ["the checkpoint carries no case identity (written by an older fvsolver): "
                "its values cannot be compared"]
    if attrs["case_path"] != identity["case_path"]:
        raise InputError(
            f"the checkpoint belongs to another case: {attrs['case_path']} "
            f"({attrs.get('case_title', '')!r}), this run is {identity['case_path']} "
            f"({identity['case_title']!r}); allowed: a checkpoint written by this case (run "
            "without --resume to start afresh)", file=str(path), key="--resume")
    if attrs.get("case_hash") == identity["case_hash"]:
        return []
    try:
        old = json.loads(attrs.get("case_values", "{}"))
    except ValueError:
        old = {}
    new = json.loads(identity["case_values"])
    return [f"{k}: {old.get(k, '(unset)')!r} in the checkpoint, {new.get(k, '(unset)')!r} now"
            for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)] or [
        "the case values differ from the checkpoint's (not comparable in detail)"]
