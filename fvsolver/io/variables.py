"""The one table of the variables fvsolver writes: :data:`VARIABLES`, one :class:`Variable`
per name. The netCDF writers (:mod:`fvsolver.io.netcdf`, ``transient.nc``), the comparison
(``difference.nc``: the variables with ``compared``) and the docs (the table in
docs/files.md, held to this one by tests/test_netcdf.py) read it. Adding an output variable
is one entry here (docs/extending.md): a solver's field, or one derived from the full
solution's fields (``derive``); a field with no entry is refused by the writer.

Every value is dimensionless in the paper's scaling (3.19)-(3.22), so ``units`` is "1" and
the long name says the scale in the form "quantity q / scale" (xarray labels an axis
"long_name [units]").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: the dimensions of a field on the cells
CELLS = ("sigma", "xi")


@dataclass(frozen=True)
class Variable:
    """What a file says about one variable."""

    name: str
    long_name: str
    #: CF ``comment`` (the equation it comes from, how to read it); "" for none
    comment: str = ""
    units: str = "1"
    #: CF ``standard_name``; "" where CF has no fitting one (docs/files.md says why)
    standard_name: str = ""
    dims: tuple[str, ...] = CELLS
    #: an integer flag: (flag_values, flag_meanings), written as bytes
    flags: tuple[tuple[int, ...], str] | None = None
    #: differenced full - asymptotic in ``difference.nc`` (``fvsolver compare``)
    compared: bool = False
    #: the files that carry it (for the docs)
    files: str = "solution, asymptotic"
    #: a variable derived from the full solution's fields: ``derive(fields)`` -> an array
    #: on the cells, added to ``solution.nc`` by :func:`add_derived`; None: written by a solver
    derive: Callable[[dict], object] | None = None


def _table(*variables: Variable) -> dict[str, Variable]:
    return {v.name: v for v in variables}


VARIABLES: dict[str, Variable] = _table(
    # the grid every file shares (fvsolver.io.netcdf.write_grid)
    Variable("xi", "wetted-width coordinate xi", dims=("xi",), files="every file",
             comment="xi = (y - y_left) / (y_right - y_left) of the column centres: 0 at the "
                     "left contact line, 1 at the right one; the same values in every file "
                     "of a case and grid, so files compare at equal (xi, sigma)"),
    Variable("sigma", "terrain-following coordinate sigma", dims=("sigma",), files="every file",
             comment="sigma = (z - b) / (s - b): 0 on the base, 1 on the free surface "
                     "(upward); z holds the heights"),
    Variable("y", "cross-stream position y / W", dims=("xi",), files="every file",
             comment="the column centres"),
    Variable("z", "slope-normal height z / H", files="every file"),
    Variable("b", "channel base height b / H", dims=("xi",), files="every file"),
    Variable("s", "free-surface height s / H", dims=("xi",), files="every file"),
    # the fields
    Variable("u", "downslope velocity u / U", compared=True,
             files="solution, asymptotic, difference, restart, transient"),
    Variable("v", "cross-stream velocity v / U", compared=True,
             files="solution, asymptotic, difference, transient"),
    Variable("w", "slope-normal velocity w / U", compared=True,
             files="solution, asymptotic, difference, transient"),
    Variable("p", "pressure p / (rho g H cos theta)", compared=True,
             files="solution, asymptotic, difference, restart, transient"),
    Variable("inertial_number", "inertial number I",
             comment="I = gamma_dot d / sqrt(p / rho_p), unscaled; the paper's I~ of (3.22) is "
                     "I / I_char"),
    Variable("u0", "leading-order downslope velocity u0 / U", "u^(0) of (4.16)",
             files="asymptotic"),
    Variable("p0", "leading-order pressure p0 / (rho g H cos theta)", "p^(0) of (4.15)",
             files="asymptotic"),
    Variable("v1", "first-order cross-stream velocity v1 / U",
             "v^(1) of (4.25); v = epsilon * v1", files="asymptotic"),
    Variable("w2", "second-order normal velocity w2 / U",
             "w^(2) of (4.26)-(4.28); w = epsilon**2 * w2", files="asymptotic"),
    Variable("psi", "secondary-flow streamfunction psi / (U H)",
             "psi = int_b^z v1 dz'; v1 = dpsi/dz, w2 = -dpsi/dy; psi > 0: anticlockwise cell",
             files="asymptotic"),
    Variable("ill_posed", "first-order ill-posedness flag of mu1",
             "Barker-Gray first-order well-posedness of mu1 at the local I: 1 where "
             "F = 4x^2 - 4x + mu1^2 (1 - x/2)^2 > 0, x = I mu1'(I)/mu1(I) "
             "(Barker & Gray 2017, eq. 3.9): the first-order mu(I) law is ill-posed "
             "there and the solution is fragile; a diagnostic, see docs/numerics.md",
             units="", flags=((0, 1), "well_posed ill_posed"), files="solution"),
)

#: the entries of the package itself (before any sub-package registers its own)
CORE = tuple(VARIABLES)
#: the variables ``difference.nc`` holds (full minus asymptotic at equal (xi, sigma))
COMPARED = tuple(name for name, v in VARIABLES.items() if v.compared)


def register(variable: Variable) -> Variable:
    """Add a variable to the table (a sub-package's own outputs, as dem.nc's); an entry of
    the same name is kept."""
    return VARIABLES.setdefault(variable.name, variable)


def describe(name: str, file: str = "") -> Variable:
    """The table's entry for ``name``; a ValueError naming the file and the variable when
    there is none (the writers refuse a variable the table does not describe)."""
    try:
        return VARIABLES[name]
    except KeyError:
        where = f"{file}: " if file else ""
        raise ValueError(f"{where}variable {name!r} has no entry in fvsolver.io.variables."
                         "VARIABLES (long_name, units, comment); add one "
                         "(docs/extending.md)") from None


def add_derived(fields: dict) -> dict:
    """Add to ``fields`` (the full solution's, by name) every variable the table derives
    from them (``derive``), in table order; returns ``fields``."""
    import numpy as np

    for v in list(VARIABLES.values()):
        if v.derive is not None:
            fields[v.name] = np.asarray(v.derive(fields), dtype=float)
    return fields


def markdown_table(names=None) -> str:
    """The table as docs/files.md shows it (name, long_name, units, dims, files, comment),
    of ``names`` (default: the package's own entries, :data:`CORE`)."""
    rows = ["| name | long_name | units | dims | files | comment |",
            "|---|---|---|---|---|---|"]
    for v in (VARIABLES[n] for n in (CORE if names is None else names)):
        units = f"flag ({v.flags[1]})" if v.flags else v.units
        rows.append(f"| `{v.name}` | {v.long_name} | {units} | {', '.join(v.dims)} | "
                    f"{v.files} | {v.comment} |")
    return "\n".join(rows)
