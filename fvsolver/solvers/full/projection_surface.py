"""The free-surface (barotropic) step of the projection scheme: a 1-D problem for s(y).

Derivation (docs/projection.md, "The scheme of issue 17"). The surface mode of column j is
Z_j: s_j += 1 with the hydrostatic pressure p_kj += 1 - sigma_k, so that sigma'_yy and
sigma'_zz (which hold -p + (1 - sigma) h) do not change; it drives the momentum rows through
the hydrostatic slope -eps s'_J and the metric terms only. Its velocity response is the
predictor's, dV = -Fl^-1 A_V Z_j (line solves: local to a few columns). Summing continuity
over a column telescopes the vertical fluxes (E_s = 0 at the base and, kinematically, at the
surface), so the tests are the column sums of the continuity rows (columns 1 ... ny-1; in
column 0 the flux or area constraint takes the place of the redundant sum) and the two
kinematic contact-line rows; the trial space is Z_0 ... Z_{ny-1} and y_l, y_r. The Schur
complement on it,

    T = W A (Z - P Fl^-1 A_V Z),

is the discrete d/dxi(m h^2 ds/dxi)-type operator of the columns' depth-integrated
mobilities: banded in j (reach 2 x the momentum stencil), bordered by the constraint row and
the two contact-line rows and columns. The banded rows are probed with ``colours`` colour
groups (one predictor solve each; exact while the band is narrower than the colours); the
constraint and contact-line rows are computed exactly with one transposed line solve each;
the contact-line columns with one solve each. T is solved by a sparse LU: O(ny).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers.full.problem import FullProblem


def surface_modes(prob: FullProblem) -> sp.csc_matrix:
    """The trial space (size x (ny + 2)): Z_j (s_j = 1, p_kj = 1 - sigma_k), then y_l, y_r."""
    n, ny = prob.nsigma, prob.ny
    p0, s0 = prob.offsets["p"][0], prob.offsets["s"][0]
    k, j = np.meshgrid(np.arange(n), np.arange(ny), indexing="ij")
    rows = np.concatenate([p0 + (k * ny + j).ravel(), s0 + np.arange(ny),
                           [prob.offsets["yl"][0], prob.offsets["yr"][0]]])
    cols = np.concatenate([j.ravel(), np.arange(ny), [ny, ny + 1]])
    vals = np.concatenate([(1.0 - (k + 0.5) / n).ravel(), np.ones(ny), [1.0, 1.0]])
    return sp.csc_matrix((vals, (rows, cols)), shape=(prob.size, ny + 2))


def surface_tests(prob: FullProblem) -> sp.csr_matrix:
    """The tests ((ny + 2) x size): the constraint row, the column sums of continuity in
    columns 1 ... ny-1, the two contact-line rows."""
    n, ny = prob.nsigma, prob.ny
    rs = prob.row_slices()
    c0 = rs["c"].start
    k, j = np.meshgrid(np.arange(n), np.arange(1, ny), indexing="ij")
    rows = np.concatenate([[0], j.ravel(), [ny, ny + 1]])
    cols = np.concatenate([[c0], c0 + (k * ny + j).ravel(),
                           [rs["edges"].start, rs["edges"].start + 1]])
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(ny + 2, prob.size))


class SurfaceSolve:
    """T (module docstring) for the step matrix A and the predictor ``pred``
    (a :class:`fvsolver.solvers.full.projection.LinePredictor`), factorised."""

    def __init__(self, prob: FullProblem, x, A: sp.csr_matrix, pred, colours: int = 15,
                 exact: bool = False):
        ny = prob.ny
        self.A, self.pred = A, pred
        self.Z = surface_modes(prob)
        self.W = surface_tests(prob)
        T = np.zeros((ny + 2, ny + 2))
        c = ny if exact else min(ny, colours)
        # the banded rows (column sums 1 ... ny-1), probed
        for q in range(c):
            members = np.arange(q, ny, c)
            m = np.asarray(self.Z[:, members].sum(axis=1)).ravel()
            t = self.W @ self._respond(m)
            for i in range(1, ny):
                owner = members[np.argmin(np.abs(members - i))]
                T[i, owner] = t[i]
        # the contact-line columns, exactly
        for col in (ny, ny + 1):
            m = self.Z[:, col].toarray().ravel()
            T[1:ny, col] = (self.W @ self._respond(m))[1:ny]
        # the constraint and contact-line rows, exactly: g = a - A^T P Fl^-T a_V
        for i in (0, ny, ny + 1):
            a = (self.W[i] @ A).toarray().ravel()
            q = np.zeros(prob.size)
            q[pred.rows] = pred.lu.solve(a[pred.cols], trans="T")
            g = a - A.T @ q
            T[i] = self.Z.T @ g
        self.T = T
        self.lu = spla.splu(sp.csc_matrix(T))

    def _respond(self, m: np.ndarray) -> np.ndarray:
        """A (m - P Fl^-1 A_V m): the residual of the mode m with its predicted velocity."""
        A = self.A
        return A @ (m - self.pred.solve(A @ m))

    def correction(self, res: np.ndarray) -> np.ndarray:
        """Z a with T a = W (res - A P Fl^-1 res_V)."""
        rhs = self.W @ (res - self.A @ self.pred.solve(res))
        return self.Z @ self.lu.solve(rhs)
