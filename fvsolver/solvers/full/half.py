"""Exact mirror symmetry: the left half of a symmetric problem as a square problem."""

from __future__ import annotations

import copy

import numpy as np
import scipy.sparse as sp

from fvsolver.solvers.full.problem import FullProblem


class HalfProblem:
    """The left half of a mirror-symmetric problem (symmetric channel, even ny): exact symmetry.

    The half state holds u, w, p, s of the left columns, v of the left faces (v = 0 on the
    centreline face by symmetry, so it is not an unknown) and y_l (y_r = -y_l). The full state
    is x = E x_half (even fields mirrored, v mirrored with a sign change); the residual is
    the full residual restricted to the left-half rows (the mirrored rows are the same
    equations, and the y-momentum row on the centreline face vanishes identically), and the
    Jacobian is P J E by the chain rule. Square: one row per unknown.
    """

    def __init__(self, full: FullProblem):
        if full.ny % 2 or not full.channel.symmetric:
            raise ValueError("the half problem needs a symmetric channel and an even ny")
        self.full = full
        n, ny = full.nsigma, full.ny
        h = ny // 2
        cols_e, rows_e, vals_e = [], [], []  # E: full index <- half index, with sign
        half_index = {}
        size = 0

        def add_half(name, k, j):
            nonlocal size
            half_index[(name, k, j)] = size
            size += 1

        for name, (nk, nj_half) in (("u", (n, h)), ("v", (n, h - 1)), ("w", (n - 1, h)),
                                    ("p", (n, h))):
            for k in range(nk):
                for j in range(nj_half):
                    add_half(name, k, j)
        for j in range(h):
            add_half("s", 0, j)
        add_half("yl", 0, 0)
        self.size = size
        off = full.offsets

        def link(name, k, j, nj, src, sign):
            a, _ = off[name]
            rows_e.append(a + k * nj + j)
            cols_e.append(half_index[src])
            vals_e.append(sign)

        for name, nk, nj in (("u", n, ny), ("p", n, ny), ("w", n - 1, ny)):
            for k in range(nk):
                for j in range(nj):
                    jm = j if j < h else ny - 1 - j
                    link(name, k, j, nj, (name, k, jm), 1.0)
        for k in range(n):
            for j in range(ny - 1):  # face j + 1/2; the centreline face is j = h - 1
                if j < h - 1:
                    link("v", k, j, ny - 1, ("v", k, j), 1.0)
                elif j > h - 1:
                    link("v", k, j, ny - 1, ("v", k, ny - 2 - j), -1.0)
        for j in range(ny):
            link("s", 0, j, ny, ("s", 0, j if j < h else ny - 1 - j), 1.0)
        rows_e += [off["yl"][0], off["yr"][0]]
        cols_e += [half_index[("yl", 0, 0)]] * 2
        vals_e += [1.0, -1.0]
        self.E = sp.csr_matrix((vals_e, (rows_e, cols_e)), shape=(full.size, size))
        rs = full.row_slices()
        keep = []
        for block, nj, jmax in (("x", ny, h), ("y", ny - 1, h - 1), ("z", ny, h), ("c", ny, h)):
            start = rs[block].start
            nk = n
            for k in range(nk):
                keep.extend(start + k * nj + j for j in range(jmax))
        keep.append(rs["edges"].start)  # the left contact line
        self.rows = np.array(keep)
        if self.rows.size != size:
            raise AssertionError("half problem is not square")
        self.channel = full.channel
        #: the half state's layout (FullProblem's order on the h = ny/2 left columns, with
        #: y_l only): name -> (start, stop), and the rows' blocks
        self.columns = h
        self.offsets, off = {}, 0
        for name, count in (("u", n * h), ("v", n * (h - 1)), ("w", (n - 1) * h),
                            ("p", n * h), ("s", h), ("yl", 1)):
            self.offsets[name] = (off, off + count)
            off += count
        self._row_mirror = None

    @property
    def nsigma(self) -> int:
        return self.full.nsigma

    def row_slices(self) -> dict:
        """The half residual's blocks (FullProblem.row_slices on h columns, one edge row)."""
        n, h = self.full.nsigma, self.columns
        out, off = {}, 0
        for k, count in (("x", n * h), ("y", n * (h - 1)), ("z", n * h), ("c", n * h),
                         ("edges", 1)):
            out[k] = slice(off, off + count)
            off += count
        return out

    def selection(self) -> sp.csr_matrix:
        """Half unknowns <- full unknowns (the matrix of :meth:`restrict`)."""
        e = self.E.tocoo()
        plus = e.data > 0
        first = np.full(self.size, self.full.size)
        np.minimum.at(first, e.col[plus], e.row[plus])  # the left copy of each unknown
        return sp.csr_matrix((np.ones(self.size), (np.arange(self.size), first)),
                             shape=(self.size, self.full.size))

    def row_mirror(self) -> sp.csr_matrix:
        """Full residual rows <- half rows at a mirror-symmetric state: x, z and continuity
        rows even, y-momentum rows odd (zero on the centreline face), the right contact
        line's row and the continuity row of cell (0, ny - 1) (whose mirror, cell (0, 0),
        holds the flux/area constraint) left zero. Exact on the rows it maps
        (tests/test_newton_multigrid.py)."""
        if self._row_mirror is None:
            full, n, ny = self.full, self.full.nsigma, self.full.ny
            rs = full.row_slices()
            half_of = {int(r): i for i, r in enumerate(self.rows)}
            rows, cols, vals = [], [], []
            for block, nj, odd in (("x", ny, False), ("y", ny - 1, True), ("z", ny, False),
                                   ("c", ny, False)):
                for k in range(n):
                    for j in range(nj):
                        i = rs[block].start + k * nj + j
                        if i in half_of:
                            rows.append(i), cols.append(half_of[i]), vals.append(1.0)
                            continue
                        jm = nj - 1 - j
                        if (block == "c" and k == 0 and jm == 0) or (odd and j == jm):
                            continue
                        rows.append(i)
                        cols.append(half_of[rs[block].start + k * nj + jm])
                        vals.append(-1.0 if odd else 1.0)
            rows.append(rs["edges"].start), cols.append(half_of[rs["edges"].start])
            vals.append(1.0)
            self._row_mirror = sp.csr_matrix((vals, (rows, cols)), shape=(full.size, self.size))
        return self._row_mirror

    def with_full(self, full: FullProblem) -> HalfProblem:
        """This half problem for another FullProblem on the same grid (the mirror maps depend
        on the grid only, and are shared)."""
        hp = copy.copy(self)
        hp.full = full
        return hp

    # the interface pseudo_time uses ----------------------------------------------------
    def expand(self, xh: np.ndarray) -> np.ndarray:
        return self.E @ xh

    def restrict(self, x: np.ndarray) -> np.ndarray:
        """The half state of a (symmetric) full state: the entries E picks with sign +1."""
        e = self.E.tocoo()
        xh = np.empty(self.size)
        plus = e.data > 0
        xh[e.col[plus]] = x[e.row[plus]]
        return xh

    def residual(self, xh: np.ndarray) -> np.ndarray:
        return self.full.residual(self.expand(xh))[self.rows]

    def jacobian(self, xh: np.ndarray, r0: np.ndarray | None = None) -> sp.csc_matrix:
        jac = self.full.jacobian(self.expand(xh))
        return (jac.tocsr()[self.rows] @ self.E).tocsc()

    def mass(self) -> np.ndarray:
        return self.full.mass()[self.rows]

    def scales(self, xh: np.ndarray) -> np.ndarray:
        """The half unknowns' scales: the full problem's at the mirrored state."""
        return self.restrict(self.full.scales(self.expand(xh)))

    def unpack(self, xh: np.ndarray) -> dict:
        return self.full.unpack(self.expand(xh))

    def centres(self, yl, yr):
        return self.full.centres(yl, yr)

    def residual_norms(self, xh: np.ndarray) -> dict:
        return self.full.residual_norms(self.expand(xh))
