"""Compiled (numba) kernels: small pure functions over plain arrays, ``cache=True``.

Importing this package first points numba's disk cache at a folder named by the hash of
every kernel source (:mod:`fvsolver.kernels.cache`), so an edited kernel or law is compiled
afresh on the next run, with no ``make clean``.
"""

from fvsolver.kernels.cache import install as _install_cache

_install_cache()
