"""``fvsolver diff A B``: the largest differences between two files fvsolver wrote.

Every numeric variable the two files share (the coordinates ``xi`` and ``sigma`` excepted:
they are the grid) and every numeric scalar global attribute they share is compared, apart
from the volatile ones (:data:`VOLATILE`: wall time, iteration counts, residuals). A
variable's difference is measured against its own scale, ``max |A|``, so that fields which
change sign (v, w, psi) have a meaningful relative difference; it exceeds the tolerance when

    max |B - A| > atol + rtol * max |A|

(an attribute: ``|B - A| > atol + rtol * |A|``). Files on different grids are compared on
A's grid: B is interpolated linearly in (xi, sigma), each file with its own coordinate
values (xi need not be uniform), and linearly extrapolated beyond B's outer cell centres.
A JSON file (``inference.json``) is compared number by number, its keys flattened as
``a.b[2].c``. Files that cannot be compared raise :class:`InputError` (exit 2).
"""

from __future__ import annotations

import fnmatch
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fvsolver.errors import InputError
from fvsolver.front.arguments import ATOL, RTOL, VOLATILE

#: attributes that say how a run went, not what it found: never compared by default
#: the grid: compared as coordinates (same grid, or interpolation), not as fields
GRID = ("xi", "sigma")
#: the default tolerances of the command line


@dataclass(frozen=True)
class Difference:
    """The largest difference of one quantity: ``where`` holds the index and (xi, sigma),
    (y, z) of the point in A's grid (variables), ``a`` and ``b`` the values (attributes)."""

    name: str
    kind: str  # "variable" or "attribute"
    max_abs: float
    max_rel: float
    rtol: float
    atol: float
    within: bool
    where: dict = field(default_factory=dict)
    a: float | None = None
    b: float | None = None


@dataclass
class DiffResult:
    """What :func:`diff_files` found; ``ok`` when every quantity is within its tolerance,
    ``exit_code`` 0 or 1 as the command line returns, ``str()`` the command's report."""

    a: Path
    b: Path
    grid: str
    interpolated: bool
    rows: list[Difference]
    notes: list[str]

    @property
    def exceeded(self) -> list[Difference]:
        return [r for r in self.rows if not r.within]

    @property
    def ok(self) -> bool:
        return not self.exceeded

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def __getitem__(self, name: str) -> Difference:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)

    def __str__(self) -> str:
        return report(self)


@dataclass
class _File:
    path: Path
    variables: dict  # name -> (dims, array, integer?)
    attrs: dict  # numeric scalar attributes
    coords: dict  # "xi", "sigma" -> 1-D arrays, when the file has them


def diff_files(a, b, rtol: float = RTOL, atol: float = ATOL,
               variables: Iterable[str] | None = None, ignore: Iterable[str] = (),
               tolerances: Mapping[str, tuple[float, float]] | None = None,
               missing_ok: bool = False) -> DiffResult:
    """Compare file ``b`` with file ``a`` (the reference). ``variables``: only these names
    (variables or attributes; each must be in both files, unless ``missing_ok``: then those
    missing from one are listed in the notes); ``ignore``: more names or
    fnmatch patterns to leave out (added to :data:`VOLATILE`, unless named in
    ``variables``); ``tolerances``: ``{name: (rtol, atol)}`` for particular quantities."""
    fa, fb = _open(Path(a)), _open(Path(b))
    tolerances = dict(tolerances or {})
    for name, tol in tolerances.items():
        if len(tuple(tol)) != 2 or min(tol) < 0:
            raise InputError(f"tolerance {tol!r}: allowed: (rtol, atol), both >= 0", key=name)
    if rtol < 0 or atol < 0:
        raise InputError(f"rtol = {rtol}, atol = {atol}: allowed: >= 0", key="--rtol/--atol")
    wanted = None if variables is None else list(variables)
    skip = [*VOLATILE, *ignore]
    notes = []

    def chosen(names_a, names_b, kind):
        common = [n for n in names_a if n in names_b]
        if wanted is not None:
            return [n for n in common if n in wanted]
        only_a = [n for n in names_a if n not in names_b]
        only_b = [n for n in names_b if n not in names_a]
        if only_a or only_b:
            notes.append(f"{kind}s not compared: only in A: {', '.join(only_a) or '-'}; "
                         f"only in B: {', '.join(only_b) or '-'}")
        left_out = [n for n in common if any(fnmatch.fnmatchcase(n, p) for p in skip)]
        if left_out:
            notes.append(f"{kind}s not compared (volatile or ignored): {', '.join(left_out)}")
        return [n for n in common if n not in left_out]

    var_names = chosen([n for n in fa.variables if n not in GRID],
                       [n for n in fb.variables if n not in GRID], "variable")
    att_names = chosen(list(fa.attrs), list(fb.attrs), "attribute")
    if wanted is not None:
        for n in wanted:
            for f, other in ((fa, "B"), (fb, "A")):
                if n not in f.variables and n not in f.attrs:
                    if not missing_ok:
                        raise InputError(f"no numeric variable or attribute {n!r} (--vars)",
                                         file=str(f.path), key=n)
                    notes.append(f"{n}: not in {f.path.name}, only in {other}: not compared")
    if not var_names and not att_names:
        raise InputError(f"nothing to compare: the files share no numeric variable or "
                         f"attribute (A: {', '.join(fa.variables) or 'none'}; B: "
                         f"{', '.join(fb.variables) or 'none'})", file=str(fb.path))
    same, grid = _grid(fa, fb)
    rows = []
    for n in var_names:
        r_, a_ = tolerances.get(n, (rtol, atol))
        row = _variable(n, fa, fb, same, r_, a_, notes)
        if row is not None:
            rows.append(row)
    for n in att_names:
        r_, a_ = tolerances.get(n, (rtol, atol))
        va, vb = fa.attrs[n], fb.attrs[n]
        if va == vb or (math.isnan(va) and math.isnan(vb)):
            d = 0.0
        else:  # NaN against a number, or infinities of opposite sign: beyond any tolerance
            d = abs(vb - va) if math.isfinite(va) and math.isfinite(vb) else math.inf
        rel = d / abs(va) if va != 0 else (0.0 if d == 0 else math.inf)
        rows.append(Difference(n, "attribute", d, rel, r_, a_, d <= a_ + r_ * abs(va),
                               a=va, b=vb))
    return DiffResult(fa.path, fb.path, grid, not same, rows, notes)


# reading ----------------------------------------------------------------------------------
def _open(path: Path) -> _File:
    if not path.is_file():
        raise InputError("no such file" if not path.exists() else "not a file", file=str(path))
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise InputError(f"not a JSON file ({exc})", file=str(path)) from None
        attrs = {}
        _flatten(data, "", attrs)
        return _File(path, {}, attrs, {})
    import netCDF4

    try:
        ds = netCDF4.Dataset(path)
    except OSError as exc:
        raise InputError(f"not a netCDF file fvsolver can read ({exc.strerror or exc}); "
                         "allowed: the .nc files fvsolver writes, or a .json", file=str(path)
                         ) from None
    with ds:
        ds.set_auto_mask(False)
        xdim = "xi" if "xi" in ds.dimensions else ("y" if "y" in ds.dimensions else None)
        variables = {}
        for name, var in ds.variables.items():
            if var.dtype.kind not in "fiub":
                continue
            dims = tuple("xi" if d == xdim else d for d in var.dimensions)
            variables[name] = (dims, np.array(var[:], dtype=float), var.dtype.kind != "f")
        attrs = {}
        for k in ds.ncattrs():
            v = ds.getncattr(k)
            if isinstance(v, np.ndarray) and v.size == 1:
                v = v.item()
            if isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool):
                attrs[k] = float(v)
    coords = {}
    if "sigma" in variables and variables["sigma"][0] == ("sigma",):
        coords["sigma"] = variables["sigma"][1]
    if "xi" in variables and variables["xi"][0] == ("xi",):
        coords["xi"] = variables["xi"][1]
    elif xdim == "y" and "y" in variables:  # the layout before 0.1.0: xi from y itself
        y = variables["y"][1]
        if "y_left" in attrs and "y_right" in attrs:
            coords["xi"] = (y - attrs["y_left"]) / (attrs["y_right"] - attrs["y_left"])
        elif y.size > 1:
            h = (y[-1] - y[0]) / (y.size - 1)
            coords["xi"] = (y - y[0] + h / 2) / (y[-1] - y[0] + h)
    return _File(path, variables, attrs, coords)


def _flatten(obj, prefix: str, out: dict) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _flatten(v, f"{prefix}[{i}]", out)
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        out[prefix] = float(obj)


# the grids ----------------------------------------------------------------------------------
def _shape(f: _File) -> str:
    return " x ".join(str(f.coords[k].size) for k in ("sigma", "xi") if k in f.coords)


def _grid(fa: _File, fb: _File) -> tuple[bool, str]:
    keys = [k for k in GRID if k in fa.coords or k in fb.coords]
    if not keys:
        return True, "no (xi, sigma) grid: variables compared as they are"
    same = all(k in fa.coords and k in fb.coords and fa.coords[k].shape == fb.coords[k].shape
               and np.allclose(fa.coords[k], fb.coords[k], rtol=0, atol=1e-12) for k in keys)
    if same:
        return True, f"the same (sigma x xi = {_shape(fa)})"
    for k in keys:
        for f in (fa, fb):
            c = f.coords.get(k)
            if c is None:
                raise InputError(f"the grids differ and this file has no coordinate {k!r} to "
                                 "interpolate in", file=str(f.path), key=k)
            if c.size > 1 and not np.all(np.diff(c) > 0):
                raise InputError(f"coordinate {k} is not increasing: cannot interpolate",
                                 file=str(f.path), key=k)
    sizes = (f"A {_shape(fa)}, B {_shape(fb)}" if _shape(fa) != _shape(fb) else
             f"{_shape(fa)} in both, other coordinate values: max |dxi| = "
             f"{_max_shift(fa, fb, 'xi'):.3g}, max |dsigma| = {_max_shift(fa, fb, 'sigma'):.3g}")
    return False, (f"different (sigma x xi: {sizes}): B interpolated "
                   "linearly in (xi, sigma) onto A's cell centres, each file with its own xi "
                   "and sigma values (linear extrapolation beyond B's outer centres)")


def _max_shift(fa: _File, fb: _File, k: str) -> float:
    a, b = fa.coords.get(k), fb.coords.get(k)
    return float(np.max(np.abs(a - b))) if a is not None and b is not None else 0.0


def _interp(x_new: np.ndarray, x_old: np.ndarray, f: np.ndarray, axis: int) -> np.ndarray:
    """Linear interpolation of f along ``axis``, linear extrapolation beyond the ends
    (constant when x_old has one point)."""
    if x_old.size == 1:
        return np.repeat(np.take(f, [0], axis=axis), x_new.size, axis=axis)
    i = np.clip(np.searchsorted(x_old, x_new) - 1, 0, x_old.size - 2)
    t = (x_new - x_old[i]) / (x_old[i + 1] - x_old[i])
    shape = [1] * f.ndim
    shape[axis] = x_new.size
    t = t.reshape(shape)
    f0, f1 = np.take(f, i, axis=axis), np.take(f, i + 1, axis=axis)
    return f0 + t * (f1 - f0)


def _variable(name, fa, fb, same, rtol, atol, notes) -> Difference | None:
    dims, va, integer = fa.variables[name]
    dims_b, vb, _ = fb.variables[name]
    if dims != dims_b:
        raise InputError(f"variable {name} has the dimensions {dims} in A ({fa.path}) but "
                         f"{dims_b} here: cannot be compared", file=str(fb.path), key=name)
    if va.shape != vb.shape or not same:
        bad = [d for d, m, n in zip(dims, va.shape, vb.shape, strict=True)
               if m != n and not (d in GRID and d in fa.coords and d in fb.coords)]
        if bad:
            raise InputError(f"variable {name}: dimension {bad[0]} has {va.shape} in A, "
                             f"{vb.shape} here; only xi and sigma, with their coordinate "
                             "values in both files, can be interpolated",
                             file=str(fb.path), key=name)
        if integer:
            notes.append(f"{name}: an integer flag, not interpolated between grids: not "
                         "compared")
            return None
        for axis, d in enumerate(dims):
            if d in GRID and d in fa.coords and d in fb.coords:
                vb = _interp(fa.coords[d], fb.coords[d], vb, axis)
    with np.errstate(invalid="ignore", over="ignore"):
        d = np.abs(vb - va)
    equal = (va == vb) | (np.isnan(va) & np.isnan(vb))
    d = np.where(equal, 0.0, np.where(np.isfinite(d), d, np.inf))
    scale = float(np.max(np.abs(np.where(np.isfinite(va), va, 0.0)))) if va.size else 0.0
    if d.size == 0:
        return Difference(name, "variable", 0.0, 0.0, rtol, atol, True)
    k = np.unravel_index(int(np.argmax(d)), d.shape)
    dmax = float(d[k])
    rel = dmax / scale if scale > 0 else (0.0 if dmax == 0 else math.inf)
    where = {"index": tuple(int(i) for i in k), "dims": dims}
    for axis, dd in enumerate(dims):
        if dd in fa.coords:
            where[dd] = float(fa.coords[dd][k[axis]])
    for c in ("y", "z"):
        if c in fa.variables and c != name:
            cd, cv, _ = fa.variables[c]
            if all(x in dims for x in cd):
                where[c] = float(cv[tuple(k[dims.index(x)] for x in cd)])
    return Difference(name, "variable", dmax, rel, rtol, atol, dmax <= atol + rtol * scale,
                      where)


# the report ---------------------------------------------------------------------------------
def _g(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def report(res: DiffResult) -> str:
    lines = [f"A: {res.a}", f"B: {res.b}", f"grid: {res.grid}",
             "tolerance: exceeded where max|B - A| > atol + rtol * max|A| (attributes: "
             "|B - A| > atol + rtol * |A|)"]
    var = [r for r in res.rows if r.kind == "variable"]
    att = [r for r in res.rows if r.kind == "attribute"]
    if var:
        lines += ["", f"{'variable':<22}{'max|B-A|':>11}{'relative':>11}  {'rtol':>8}"
                      f"{'atol':>8}   where (index; xi, sigma; y, z)"]
        for r in var:
            w = r.where
            loc = ", ".join(str(i) for i in w.get("index", ()))
            pos = "; ".join(", ".join(f"{c} = {w[c]:.4g}" for c in pair if c in w)
                            for pair in (("xi", "sigma"), ("y", "z")))
            lines.append(f"{r.name:<22}{_g(r.max_abs):>11}{_g(r.max_rel):>11}  {_g(r.rtol, 2):>8}"
                         f"{_g(r.atol, 2):>8}   ({loc}) {pos.strip('; ')}"
                         f"{'' if r.within else '   EXCEEDED'}")
    if att:
        lines += ["", f"{'attribute':<30}{'A':>17}{'B':>17}{'|B-A|':>10}{'relative':>10}"
                      f"{'rtol':>8}{'atol':>8}"]
        for r in att:
            lines.append(f"{r.name:<30}{r.a:>17.10g}{r.b:>17.10g}{_g(r.max_abs):>10}"
                         f"{_g(r.max_rel):>10}{_g(r.rtol, 2):>8}{_g(r.atol, 2):>8}"
                         f"{'' if r.within else '   EXCEEDED'}")
    lines += ["", *res.notes] if res.notes else []
    bad = res.exceeded
    lines.append(f"result: all {len(res.rows)} quantities within tolerance" if not bad else
                 f"result: {len(bad)} of {len(res.rows)} quantities exceed the tolerance: "
                 f"{', '.join(r.name for r in bad)}")
    return "\n".join(lines)


# the command --------------------------------------------------------------------------------
def main_diff(args) -> int:
    tols = {}
    for t in args.tol:
        name, _, val = t.partition("=")
        try:
            parts = [float(x) for x in val.split(",")]
            tols[name.strip()] = (parts[0], parts[1] if len(parts) > 1 else args.atol)
        except (ValueError, IndexError):
            raise InputError(f"{t!r}: allowed: NAME=RTOL or NAME=RTOL,ATOL (numbers)",
                             key="--tol") from None
    res = diff_files(args.file_a, args.file_b, args.rtol, args.atol, args.vars, args.ignore,
                     tols)
    print(res)
    return res.exit_code
