"""Compiled (numba) kernels: small pure functions over plain arrays, ``cache=True``."""
