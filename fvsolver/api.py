"""The Python API, for notebooks and scripts (re-exported by :mod:`fvsolver`).

- :func:`load_case`: a case from a folder, a ``case.toml`` file or a dict, with overrides
  (``{"grid.ny": 64}`` or ``["grid.ny=64"]``); ``case.with_overrides(...)`` for variants.
- :func:`solve`: ``method="full"``, ``"asymptotic"`` or ``"compare"``; the result as an
  :class:`xarray.Dataset` (a :class:`Comparison` of three for ``"compare"``).
- :func:`open_dataset`: any file fvsolver writes, as an :class:`xarray.Dataset`.

:func:`solve` runs exactly what the command line runs and reads back the files it writes, so
the datasets have the same variables, coordinates and attributes as the files (``history``
records the case's overrides as ``--set`` options). With ``out=None`` the files go to a
temporary folder, deleted afterwards, and no figures are drawn; with ``out`` a folder, the
files (``log.txt`` and ``case.resolved.toml`` too, figures as ``[output] figures`` says) stay
there.

xarray is a dependency of fvsolver because these functions return its datasets.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from fvsolver.io.case import Case
from fvsolver.io.case import load_case as _read_case

if TYPE_CHECKING:
    import xarray

METHODS = ("full", "asymptotic", "compare")


class Comparison(NamedTuple):
    """The three datasets of ``solve(case, method="compare")``: ``full - asymptotic`` at
    equal (xi, sigma) equals ``difference`` (the files share their ``xi`` and ``sigma``)."""

    full: xarray.Dataset
    asymptotic: xarray.Dataset
    difference: xarray.Dataset


def load_case(case: str | Path | Mapping[str, Any],
              overrides: Mapping[str, Any] | Iterable[str] | None = None) -> Case:
    """A validated case: a case folder, a ``.toml`` file or a dict of the TOML tables, with
    ``overrides`` as a mapping ``{"grid.ny": 64}`` or ``--set`` texts ``["grid.ny=64"]``.

    Invalid input raises :class:`fvsolver.errors.InputError`, whose message names the file,
    the key, the value and what is allowed (the command line's exit code 2).
    """
    return _read_case(case, overrides)


def open_dataset(path: str | Path) -> xarray.Dataset:
    """A file fvsolver wrote (``solution.nc``, ``asymptotic.nc``, ``difference.nc``,
    ``restart.nc``), loaded into memory and closed: an :class:`xarray.Dataset` whose
    coordinates are those of the file (``xi``, ``sigma``, and ``y``, ``z`` as auxiliary
    coordinates; with cf_xarray, ``ds.cf["X"]`` is ``xi`` and ``ds.cf["Z"]`` is ``sigma``)."""
    import xarray as xr

    return xr.load_dataset(Path(path))


def solve(case: Case, method: str = "full", out: str | Path | None = None):
    """Solve ``case`` and return the solution as an :class:`xarray.Dataset`.

    ``method``: ``"full"`` (the full solver: ``solution.nc``), ``"asymptotic"`` (section 4:
    ``asymptotic.nc``) or ``"compare"`` (both and their difference: a :class:`Comparison`).
    ``out``: a folder that keeps the files, or None (a temporary one, no figures).
    Raises :class:`fvsolver.errors.InputError` (invalid input, laws the full problem cannot
    carry) or :class:`fvsolver.errors.SolverError` (no steady state; the last good state is
    in ``out/restart.nc`` when ``out`` is given).
    """
    if method not in METHODS:
        from fvsolver.errors import InputError

        raise InputError(f"method = {method!r} is not allowed; allowed: "
                         f"{', '.join(repr(m) for m in METHODS)}", key="method")
    if out is None:
        with tempfile.TemporaryDirectory(prefix="fvsolver-") as tmp:
            return _solve(case, method, Path(tmp), figures=False)
    return _solve(case, method, Path(out), figures=None)


def _solve(case: Case, method: str, out: Path, figures: bool | None):
    from fvsolver.front.attributes import write_resolved
    from fvsolver.front.compare import run_compare
    from fvsolver.front.logs import log_file
    from fvsolver.front.run import run_asymptotic, run_full
    from fvsolver.io.lock import output_lock

    with output_lock(out, f"fvsolver.solve(case, {method!r}, out={str(out)!r})"), \
            log_file(out / "log.txt"):
        write_resolved(case, out)
        if method == "asymptotic":
            run_asymptotic(case, out, figures)
            return open_dataset(out / "asymptotic.nc")
        if method == "full":
            case.require_admissible()  # refused before any output, as on the command line
            run_full(case, out, figures=figures)
            return open_dataset(out / "solution.nc")
        run_compare(case, out, figures)
        return Comparison(*(open_dataset(out / name) for name in
                            ("solution.nc", "asymptotic.nc", "difference.nc")))
