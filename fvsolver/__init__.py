"""fvsolver: steady dense granular flows in channels with a second-order mu(I) rheology.

The shallow asymptotic solution of Gadal, Johnson & Gray (section 4) and a full
finite-volume solver of the same equations; see README.md. The Python API
(:mod:`fvsolver.api`): ``load_case``, ``solve``, ``compare``, ``open_dataset``,
``Comparison``, ``diff``, imported on first use so that ``import fvsolver`` stays cheap.
"""

from fvsolver.version import __version__

#: the names of fvsolver.api that ``fvsolver`` re-exports
API = ("load_case", "solve", "compare", "open_dataset", "Comparison", "diff")
__all__ = ["__version__", *API]


def __getattr__(name: str):
    if name in API:
        from fvsolver import api

        return getattr(api, name)
    raise AttributeError(f"module 'fvsolver' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *API})
