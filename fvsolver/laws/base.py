"""The law type every rheology law derives from, and the registry of laws.

A law type is a class with the law's name, its parameters (:class:`fvsolver.spec.Spec`, in
the order they are packed for the kernels), the coefficients that accept it (mu1, N1, N2),
its NumPy value, derivative and inverse, its behaviour as I -> infinity (admissibility,
:mod:`fvsolver.model.wellposed`) and its two numba kernels ``value_kernel(p, I)`` and
``derivative_kernel(p, I)`` over the packed parameters ``p``. Defining the class registers
it (``__init_subclass__``): case files, ``check``, the solver's kernels (which are compiled
against every registered law, :mod:`fvsolver.kernels.laws`) and the docs see it. A law
defined outside the package must be imported before the kernels are, or named in the
environment variable ``FVSOLVER_PLUGINS``.
"""

from __future__ import annotations

import importlib
import inspect
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from fvsolver.spec import Spec

if TYPE_CHECKING:
    from fvsolver.model.rheology import Law

#: every registered law type by name, in registration order (its kernel code)
REGISTRY: dict[str, type[LawType]] = {}
_STATE = {"frozen": False}

# Search range for inertial numbers: roots are bracketed on a log grid over it.
I_MIN, I_MAX, N_GRID = 1e-9, 1e4, 4001


class LawType:
    """One rheology law (subclass it: see docs/extending.md)."""

    #: the ``law = "..."`` name in case files
    name: ClassVar[str]
    #: the parameters, in the order of the packed array ``p`` of the kernels
    parameters: ClassVar[dict[str, Spec]]
    #: the coefficients that accept this law
    coefficients: ClassVar[tuple[str, ...]] = ("mu1", "N1", "N2")
    #: parameters in which the law is linear (s N(I) multiplies them by s); () if none
    scaled_parameters: ClassVar[tuple[str, ...]] = ()
    #: set at registration: the law's code in the kernels
    code: ClassVar[int]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__:
            return  # an intermediate base class
        if _STATE["frozen"]:
            raise RuntimeError(
                f"law {cls.name!r} ({inspect.getfile(cls)}) was defined after the kernels "
                "were compiled against the registered laws; import its module before "
                "fvsolver's solvers, or name it in FVSOLVER_PLUGINS")
        for attr in ("value_kernel", "derivative_kernel"):
            if not hasattr(cls, attr):
                raise TypeError(f"law {cls.name!r} has no {attr}")
        cls.code = REGISTRY[cls.name].code if cls.name in REGISTRY else len(REGISTRY)
        REGISTRY[cls.name] = cls

    # ---- to be defined by each law -------------------------------------------------------
    @classmethod
    def value(cls, law: Law, i: np.ndarray) -> np.ndarray:
        """The law at the inertial numbers ``i`` (NumPy, the reference of the kernel)."""
        raise NotImplementedError

    @classmethod
    def derivative(cls, law: Law, i: np.ndarray) -> np.ndarray:
        """d(value)/dI at ``i`` (NumPy, analytic)."""
        raise NotImplementedError

    @classmethod
    def asymptote(cls, q: dict) -> tuple[float, float]:
        """(c, k) with value ~ c I^k as I -> infinity (k = 0: the limit c; c = 0 with k = 0
        for a law tending to 0). The admissibility of the full problem is decided from it
        beyond the kernel's cap on I."""
        raise NotImplementedError

    # ---- defaults ------------------------------------------------------------------------
    @classmethod
    def inverse(cls, law: Law, value: float) -> float | None:
        """I > 0 with law(I) = value, or None; bracketed on a log grid (no monotonicity
        assumed). Laws with an analytic inverse override it."""
        roots = bracket_roots(lambda i: law(i) - value)
        return roots[0] if roots else None

    @classmethod
    def check(cls, q: dict) -> str | None:
        """None if the parameters ``q`` are allowed, else why not (beyond each Spec's range,
        which is checked first)."""
        return None

    @classmethod
    def pack(cls, q: dict) -> np.ndarray:
        """The parameter array ``p`` of the kernels (the parameters in order; a law may
        append precomputed constants)."""
        return np.array([q[k] for k in cls.parameters], dtype=np.float64)

    @classmethod
    def is_constant(cls, q: dict) -> bool:
        """True when the law does not depend on I for these parameters."""
        return False

    @classmethod
    def source_file(cls) -> Path:
        return Path(inspect.getfile(cls)).resolve()


def by_code(code: int) -> type[LawType]:
    """The law type of kernel code ``code``."""
    return list(REGISTRY.values())[code]


def freeze() -> None:
    """No law may register from now on (the kernels are being compiled against the registry)."""
    _STATE["frozen"] = True


def load_plugins() -> list[str]:
    """Import the modules named in ``FVSOLVER_PLUGINS`` (comma-separated): the laws and shapes
    they define register. (No entry-point scan: importlib.metadata costs 0.05-0.15 s a
    process.)"""
    names = [n.strip() for n in os.environ.get("FVSOLVER_PLUGINS", "").split(",") if n.strip()]
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 - whatever the plugin raises, one line
            from fvsolver.errors import InputError

            err = InputError(f"{name!r} cannot be imported ({type(exc).__name__}: {exc}); "
                             "allowed: importable module names (on sys.path or PYTHONPATH), "
                             "comma-separated", key="FVSOLVER_PLUGINS",
                             file="the environment")
            _STATE["plugin_error"] = err
            raise err from None
    return names


def plugin_error():
    """The InputError of a plugin that did not import (raised again by the command line and
    by load_case, so that it is a clear exit 2, not an import-time traceback), or None."""
    return _STATE.get("plugin_error")


def bracket_roots(fun, lo: float = I_MIN, hi: float = I_MAX, n: int = N_GRID) -> list[float]:
    """All sign changes of ``fun`` on a log grid over [lo, hi], each refined with brentq.

    Never assumes monotonicity (design fact 7).
    """
    from scipy.optimize import brentq

    grid = np.logspace(math.log10(lo), math.log10(hi), n)
    vals = np.asarray(fun(grid), dtype=float)
    roots = []
    for k in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) <= 0)[0]:
        a, b = grid[k], grid[k + 1]
        fa, fb = vals[k], vals[k + 1]
        if fa == 0.0:
            r = a
        elif fb == 0.0:
            continue  # counted as the left end of the next interval
        else:
            r = brentq(lambda x: float(fun(x)), a, b, xtol=1e-15, rtol=1e-15, maxiter=200)
        if not roots or abs(r - roots[-1]) > 1e-12 * r:
            roots.append(float(r))
    return roots
