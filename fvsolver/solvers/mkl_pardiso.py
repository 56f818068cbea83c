"""MKL PARDISO called directly (ctypes), its three phases apart: the analysis (ordering,
symbolic factorisation, weighted matching and scaling: phase 11), the numerical
factorisation (22) and the solves (33).

pypardiso (the optional package that finds and loads MKL) redoes the analysis with every
factorisation and, on every solve, compares the matrix with its stored copy and copies the
index arrays to one-based ones: O(nnz) work per solve that a preconditioner applied 30 times
a step pays 30 times. Here the CSR index arrays are passed as they are (zero-based,
``iparm[34] = 1``), one analysis serves every matrix whose pattern it holds (:meth:`refactor`),
and the number of refinement steps is chosen per solve. Successive Jacobians differ in a few
exact zeros, so a matrix whose pattern is not inside the analysed one is analysed on the union
of both (the extra entries explicit zeros). The weighted matching and the
scaling are computed from the values given to the analysis; a later matrix of the same
pattern is factorised with them, which is why :mod:`fvsolver.solvers.direct` checks the
solves it must trust and analyses afresh when a check fails (docs/performance.md).
"""

from __future__ import annotations

import ctypes

import numpy as np
import scipy.sparse as sp

#: real nonsymmetric
MTYPE = 11


class PardisoError(RuntimeError):
    """PARDISO returned an error code (-4: zero pivot, -1: inconsistent input, ...)."""


class Handle:
    """One PARDISO instance (its internal memory ``pt``) for square CSR matrices of one
    pattern. ``iparm``: {0-based index: value}, the caller's settings."""

    def __init__(self, library: str, iparm: dict):
        lib = ctypes.CDLL(library)
        self._fn = lib.pardiso
        i32p = ctypes.POINTER(ctypes.c_int32)
        self._fn.argtypes = [ctypes.POINTER(ctypes.c_int64), i32p, i32p, i32p, i32p, i32p,
                             ctypes.c_void_p, i32p, i32p, i32p, i32p, i32p, i32p,
                             ctypes.c_void_p, ctypes.c_void_p, i32p]
        self._fn.restype = None
        self.pt = np.zeros(64, dtype=np.int64)
        self.iparm = np.zeros(64, dtype=np.int32)
        for k, v in iparm.items():
            self.iparm[k] = v
        self.iparm[34] = 1  # zero-based ia, ja (scipy's own arrays)
        self.iparm[11] = 0  # A x = b (not the transposed system)
        self._perm = np.zeros(1, dtype=np.int32)
        self.indptr = self.indices = self.data = None
        self._pattern_keys = None
        self.n = 0
        self.analysed = False

    def _call(self, phase: int, b=None, x=None, nrhs: int = 1):
        err = ctypes.c_int32(0)
        one = ctypes.c_int32(1)
        i32p = ctypes.POINTER(ctypes.c_int32)
        dummy = np.zeros(1)
        self._fn(self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), ctypes.byref(one),
                 ctypes.byref(one), ctypes.byref(ctypes.c_int32(MTYPE)),
                 ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(self.n)),
                 (self.data if self.data is not None else dummy).ctypes.data,
                 self.indptr.ctypes.data_as(i32p) if self.indptr is not None else None,
                 self.indices.ctypes.data_as(i32p) if self.indices is not None else None,
                 self._perm.ctypes.data_as(i32p), ctypes.byref(ctypes.c_int32(nrhs)),
                 self.iparm.ctypes.data_as(i32p), ctypes.byref(ctypes.c_int32(0)),
                 (b if b is not None else dummy).ctypes.data,
                 (x if x is not None else dummy).ctypes.data, ctypes.byref(err))
        if err.value != 0:
            raise PardisoError(f"PARDISO error {err.value} in phase {phase}")

    def _keys(self, a: sp.csr_matrix) -> np.ndarray:
        rows = np.repeat(np.arange(a.shape[0], dtype=np.int64), np.diff(a.indptr))
        return rows * a.shape[0] + a.indices

    def positions(self, a: sp.csr_matrix) -> np.ndarray | None:
        """Where a's entries lie in the analysed pattern, or None when it does not hold them
        all (a: sorted CSR)."""
        if not self.analysed or a.shape[0] != self.n:
            return None
        keys = self._keys(a)
        pos = np.searchsorted(self._pattern_keys, keys)
        if np.any(pos >= self._pattern_keys.size):
            return None
        if not np.array_equal(self._pattern_keys[pos], keys):
            return None
        return pos

    def analyse_and_factor(self, a: sp.csr_matrix, union: bool = False):
        """Phase 12: the analysis with a's values, then its numerical factorisation.
        ``union``: analyse the union of a's pattern and the one analysed before (explicit
        zeros there), so that the next matrices, whose exact zeros differ a little, fit."""
        if union and self.analysed and a.shape[0] == self.n:
            one = sp.csr_matrix((np.ones(self.indices.size), self.indices, self.indptr),
                                shape=a.shape)
            mine = sp.csr_matrix((np.ones(a.indices.size), a.indices, a.indptr), shape=a.shape)
            s = mine + one  # positive entries, no cancellation: the union of the patterns
            s.sort_indices()
            s.data[:] = 0.0
            keys_u = self._keys(s)
            s.data[np.searchsorted(keys_u, self._keys(a))] = a.data
            a = s
        self.release()
        self.n = a.shape[0]
        self.indptr = np.ascontiguousarray(a.indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(a.indices, dtype=np.int32)
        self.data = np.ascontiguousarray(a.data, dtype=np.float64)
        self._pattern_keys = self._keys(a)
        self._call(12)
        self.analysed = True

    def refactor(self, a: sp.csr_matrix, pos: np.ndarray):
        """Phase 22 only: a, whose entries lie at ``pos`` (:meth:`positions`) of the analysed
        pattern, factorised with the kept analysis."""
        data = np.zeros(self.indices.size)
        data[pos] = a.data
        self.data = data
        self._call(22)

    def solve(self, b: np.ndarray, refinement: int) -> np.ndarray:
        """Phase 33 with at most ``refinement`` steps of iterative refinement (PARDISO adds
        two when it perturbed pivots and ``refinement`` is 0)."""
        b = np.asfortranarray(b, dtype=np.float64)
        x = np.zeros_like(b)
        self.iparm[7] = refinement
        self._call(33, b, x, 1 if b.ndim == 1 else b.shape[1])
        return np.ascontiguousarray(x)

    def release(self):
        """Phase -1: all of PARDISO's memory."""
        if self.analysed:
            self.analysed = False
            try:
                self._call(-1)
            except Exception:  # interpreter shutdown: nothing left to release
                pass
            self.pt[:] = 0

    def __del__(self):
        self.release()
