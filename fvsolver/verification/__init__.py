"""Verification oracles: independent solutions the tests hold the solvers to, reached by no
command and no API function (tests/test_architecture.py declares this place).

- ``reference`` (+ ``reference_lattice``): the NumPy reference residual of the full solver,
  a literal transcription of docs/numerics.md section 12 that the numba kernel is held to
  (tests/test_full.py, tests/test_transient.py; scripts/bench_kernel.py);
- ``rectilinear/``: the exact rectilinear state (N2 = 0: v = w = 0, a flat surface) on the
  terrain-following grid, the oracle of tests/test_rectilinear.py and tests/test_full.py.
"""
