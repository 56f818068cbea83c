"""Rheology laws as numba kernels: ``law_value(code, p, I)`` and ``law_derivative(code, p, I)``
dispatch on the law code to the kernels of every registered law (:mod:`fvsolver.laws`).

A law is a pair ``(code, p)``: an integer code and a float64 parameter array, packed by
:class:`fvsolver.model.rheology.Law`; each law's file gives its ``value_kernel(p, I)`` and
``derivative_kernel(p, I)`` and the layout of ``p``. The dispatch is written from the registry
when this module is first imported (a factory: the kernels that call it are compiled against
every registered law), into a file of the kernel cache folder named by the sources' hash
(:mod:`fvsolver.kernels.cache`), so numba can cache it. The NumPy implementation of each law
is the reference; ``tests/test_rheology.py`` holds these kernels to it.
"""

from __future__ import annotations

import importlib.util
import os
import sys

from numba import njit

from fvsolver.kernels.cache import install
from fvsolver.laws import REGISTRY

#: the codes of the built-in laws (fixed: the built-ins register first, in this order)
CONSTANT = REGISTRY["constant"].code
LINEAR = REGISTRY["linear"].code
JOP = REGISTRY["jop"].code
BARKER_GRAY = REGISTRY["barker-gray"].code
SATURATING = REGISTRY["saturating"].code


def dispatch_source(n_laws: int) -> str:
    """The text of the dispatch module over laws 0 .. n_laws - 1."""
    lines = ['"""Written by fvsolver.kernels.laws from the law registry; do not edit."""',
             "from numba import njit", "from fvsolver.laws import by_code", ""]
    for c in range(n_laws):
        lines += [f"_v{c} = by_code({c}).value_kernel", f"_d{c} = by_code({c}).derivative_kernel"]
    for kind, prefix in (("value", "_v"), ("derivative", "_d")):
        lines += ["", "", '@njit(cache=True, error_model="numpy")',
                  f"def law_{kind}(code, p, inertial):"]
        for c in range(n_laws - 1):
            lines += [f"    if code == {c}:", f"        return {prefix}{c}(p, inertial)"]
        lines.append(f"    return {prefix}{n_laws - 1}(p, inertial)")
    return "\n".join(lines) + "\n"


def _dispatch_module():
    folder = install()  # also loads the plugins and freezes the registry
    text = dispatch_source(len(REGISTRY))
    path = folder / "law_dispatch.py"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)  # atomic: another process may be reading it
    name = "fvsolver.kernels.law_dispatch"  # in sys.modules: numba's cache pickles it by name
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


_dispatch = _dispatch_module()
law_value = _dispatch.law_value
law_derivative = _dispatch.law_derivative


@njit(cache=True, error_model="numpy")
def law_value_array(code, p, inertial, out):
    """Fill ``out`` with the law evaluated at every entry of ``inertial`` (any shape, flat)."""
    flat_in = inertial.ravel()
    flat_out = out.ravel()
    for k in range(flat_in.size):
        flat_out[k] = law_value(code, p, flat_in[k])
