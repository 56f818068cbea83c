"""The Python API, for notebooks and scripts (re-exported by :mod:`fvsolver`).

- :func:`load_case`: a case from a folder, a ``case.toml`` file or a dict, with overrides
  (``{"grid.ny": 64}`` or ``["grid.ny=64"]``); ``case.with_overrides(...)`` for variants.
- :func:`solve`: ``method="full"``, ``"asymptotic"`` or ``"compare"``; the result as an
  :class:`xarray.Dataset` (a :class:`Comparison` of three for ``"compare"``).
- :func:`compare`: ``solve(case, "compare", out)``, the command ``fvsolver compare``.
- :func:`open_dataset`: any file fvsolver writes, as an :class:`xarray.Dataset`.
- :func:`diff`: the largest differences between two files fvsolver wrote (``fvsolver diff``).

:func:`solve` with ``method="full"`` writes what ``fvsolver run`` writes (``asymptotic.nc``
too), ``"asymptotic"`` what ``fvsolver asymptotic`` writes, ``"compare"`` what ``fvsolver
compare`` writes. The datasets carry ``y`` and ``z`` under a :class:`SectionIndex`, so that
arithmetic between files of one grid keeps the left operand's ``y`` and ``z``:
``(full - asym).u.plot(x="y", y="z")`` draws the difference at the full solution's points.

:func:`solve` runs exactly what the command line runs and reads back the files it writes, so
the datasets have the same variables, coordinates and attributes as the files (``history``
records the call: ``fvsolver.solve(fvsolver.load_case('CASE', [...]), 'full', ...)``).
With ``out=None`` the files go to a temporary folder, deleted afterwards, and no figures
are drawn; with ``out`` a folder, the files (``log.txt`` and ``case.resolved.toml`` too,
figures as ``[output] figures`` says) stay there.

xarray is a dependency of fvsolver because these functions return its datasets.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from fvsolver.io.case import Case
from fvsolver.io.case import load_case as _read_case

if TYPE_CHECKING:
    import xarray

log = logging.getLogger(__name__)

#: None (the case's own [solver] method, as `fvsolver run`), a method of the registry
#: (fvsolver.front.methods: "full", "transient", "asymptotic"), or "compare"
METHODS = (None, "full", "transient", "asymptotic", "compare")


def _section_index_class():
    import xarray as xr

    class SectionIndex(xr.Index):
        """The physical coordinates ``y(xi)`` and ``z(sigma, xi)`` of a file, indexed together.

        Files of one case and grid share ``xi`` and ``sigma`` (their own indexes), but each
        solution has its own wetted section, so ``y`` and ``z`` differ and plain xarray drops
        them from ``full - asym``. Two SectionIndexes are equal when their coordinates have
        the same names, dimensions and shapes (the values of ``xi`` and ``sigma`` are
        compared by their own indexes), so arithmetic keeps the left operand's ``y`` and
        ``z``, as ``difference.nc`` does (full minus asymptotic at equal (xi, sigma), on the
        full solution's points). Selecting (``isel``, ``sel``) keeps them as plain
        coordinates. ``ds.drop_indexes(["y", "z"])`` gives xarray's plain behaviour (needed
        for ``xr.concat``).
        """

        def __init__(self, variables):
            self._variables = dict(variables)

        @classmethod
        def from_variables(cls, variables, *, options):
            return cls(variables)

        @classmethod
        def concat(cls, indexes, dim, positions=None):
            raise NotImplementedError(
                "fvsolver's SectionIndex (y, z) cannot be concatenated; drop it first: "
                "ds.drop_indexes(['y', 'z'])")

        def create_variables(self, variables=None):
            return {k: v.copy(deep=False) for k, v in self._variables.items()}

        def equals(self, other, *, exclude=None):
            if not isinstance(other, type(self)) or set(other._variables) != set(
                    self._variables):
                return False
            return all(v.dims == other._variables[k].dims and v.shape == other._variables[
                k].shape for k, v in self._variables.items())

        def isel(self, indexers):
            return None  # y and z stay, as plain coordinates of the selection

        def __repr__(self):
            return f"SectionIndex({', '.join(self._variables)})"

    return SectionIndex


_SECTION_INDEX = []


def section_index():
    """The :class:`SectionIndex` class (defined on first use: xarray loads lazily)."""
    if not _SECTION_INDEX:
        _SECTION_INDEX.append(_section_index_class())
    return _SECTION_INDEX[0]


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

    ds = xr.load_dataset(Path(path))
    if {"y", "z"} <= set(ds.coords) and "xi" in ds.dims:
        ds = ds.set_xindex(["y", "z"], section_index())
    return ds


def diff(a: str | Path, b: str | Path, rtol: float = 1e-6, atol: float = 0.0,
         variables: Iterable[str] | None = None, ignore: Iterable[str] = (),
         tolerances: Mapping[str, tuple[float, float]] | None = None, missing_ok: bool = False):
    """Compare file ``b`` with the reference ``a`` (two ``.nc`` files fvsolver wrote, or two
    ``infer`` JSON files), as ``fvsolver diff A B`` does: a
    :class:`fvsolver.front.diff.DiffResult` (``.ok``, ``.exceeded``, ``res["u"].max_abs``,
    ``str(res)`` the report). A variable exceeds its tolerance where
    ``max|B - A| > atol + rtol * max|A|``; ``tolerances`` gives ``{name: (rtol, atol)}`` of
    particular quantities; ``variables`` only these names (each in both files, or with
    ``missing_ok`` a note for those that are not); ``ignore`` more names to leave
    out (wall times, iteration counts and residuals are always left out). Files on other
    grids are interpolated linearly in (xi, sigma) onto ``a``'s grid (``.interpolated``).
    Files that cannot be compared raise :class:`fvsolver.errors.InputError`."""
    from fvsolver.front.diff import diff_files

    return diff_files(a, b, rtol, atol, variables, ignore, tolerances, missing_ok)


def solve(case: Case, method: str | None = None, out: str | Path | None = None):
    """Solve ``case`` and return the solution as an :class:`xarray.Dataset`.

    ``method``: None (the case's ``[solver] method``, exactly as ``fvsolver run``: the same
    files), ``"full"`` (the full solver: ``solution.nc``), ``"transient"`` (in time:
    ``transient.nc``), ``"asymptotic"`` (section 4: ``asymptotic.nc``) or ``"compare"`` (both
    and their difference: a :class:`Comparison`). Every method but "compare" writes
    ``asymptotic.nc`` too.
    ``out``: a folder that keeps the files, or None (a temporary one, no figures).
    Raises :class:`fvsolver.errors.InputError` (invalid input, laws the full problem cannot
    carry) or :class:`fvsolver.errors.SolverError` (no steady state; the last good state is
    in ``out/restart.nc`` when ``out`` is given).
    """
    if method not in METHODS:
        from fvsolver.errors import InputError

        raise InputError(f"method = {method!r} is not allowed; allowed: "
                         f"{', '.join(repr(m) for m in METHODS)}", key="method")
    from fvsolver.front.invocation import invoked_as

    call = f"fvsolver.solve({_case_call(case)}, {method!r}, out={_out_text(out)})"
    with invoked_as(call):
        if out is None:
            with tempfile.TemporaryDirectory(prefix="fvsolver-") as tmp:
                return _solve(case, method, Path(tmp), figures=False)
        return _solve(case, method, Path(out), figures=None)


def compare(case: Case, out: str | Path | None = None) -> Comparison:
    """Both solvers and their difference (the command ``fvsolver compare``): a
    :class:`Comparison` of the datasets of ``solution.nc``, ``asymptotic.nc`` and
    ``difference.nc``; ``comparison.full - comparison.asymptotic`` equals
    ``comparison.difference``, ``y`` and ``z`` included."""
    return solve(case, "compare", out)


def _case_call(case: Case) -> str:
    """``fvsolver.load_case(...)`` as it would be typed, for ``history``."""
    from fvsolver.io.case import DICT_CASE

    where = "<dict>" if case.file == DICT_CASE else str(
        case.directory if Path(case.file).name == "case.toml" else case.file)
    sets = f", {list(case.overrides)!r}" if case.overrides else ""
    return f"fvsolver.load_case({where!r}{sets})"


def _out_text(out) -> str:
    return "None" if out is None else repr(str(out))


def _solve(case: Case, method: str, out: Path, figures: bool | None):
    from fvsolver.front import methods
    from fvsolver.front.attributes import write_resolved
    from fvsolver.front.compare import run_compare
    from fvsolver.front.logs import log_file
    from fvsolver.front.preflight import preflight
    from fvsolver.io.lock import output_lock

    with output_lock(out, f"fvsolver.solve(case, {method!r}, out={str(out)!r})"), \
            log_file(out / "log.txt"):
        write_resolved(case, out)
        if method != "compare":  # what `fvsolver run` writes, through the same registry
            chosen = methods.of(case) if method is None else methods.REGISTRY[method]
            preflight(case, chosen.full, warn=log.warning)  # refusals, as on the command line
            return open_dataset(methods.run(case, out, chosen, figures=figures))
        run_compare(case, out, figures)
        return Comparison(*(open_dataset(out / name) for name in
                            ("solution.nc", "asymptotic.nc", "difference.nc")))


def __getattr__(name: str):
    if name == "SectionIndex":  # (defined on first use: xarray loads lazily)
        return section_index()
    raise AttributeError(f"module 'fvsolver.api' has no attribute {name!r}")
