"""No normal stresses (N1 = N2 = 0): the full problem reduced to u and the fill level.

With mu1 alone the stress is -p 1 + mu1 p D/|D|, and the discrete scheme is well-balanced:
v = w = 0, a flat surface s = level, the contact lines where b = level and the hydrostatic
pressure p = h (1 - sigma) at the centres satisfy the y-, z-momentum, continuity and contact-line
rows exactly (to rounding: docs/numerics.md section 12; the x-derivatives vanish, so inertia
adds nothing either). The steady state is then the solution of the x-momentum rows and the
constraint (flux or area) in the unknowns u and the level: n ny + 1 unknowns instead of about
4 n ny, a Jacobian of 25 colours instead of 99. The state is expanded to the full one for every
residual, so the equations solved are the full solver's own; a solve whose expanded state does
not satisfy every full row to the tolerance is redone on the full problem (``solve_level``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fvsolver.errors import InputError
from fvsolver.solvers.full.problem import FullProblem


def reducible(prob: FullProblem) -> bool:
    """Whether ``prob`` has no normal stresses (the reduction holds exactly)."""
    rh = prob.rheology
    return rh.N1.is_zero and rh.N2.is_zero and prob.sources is None


class ReducedProblem:
    """u and the fill level of a FullProblem without normal stresses; the interface
    pseudo_time uses (residual, jacobian, mass, unpack, residual_norms, expand, restrict)."""

    def __init__(self, full: FullProblem):
        if not reducible(full):
            raise ValueError("the reduction needs N1 = N2 = 0")
        self.full = full
        self.channel = full.channel
        n, ny = full.nsigma, full.ny
        self.nu = n * ny
        self.size = self.nu + 1
        self.crow = full.row_slices()["c"].start
        # the residual rows kept: x-momentum (the first n ny rows) and the constraint
        self.rows = np.concatenate([np.arange(self.nu), [self.crow]])
        self._sigma = (np.arange(n) + 0.5) / n

    # the state ------------------------------------------------------------------------
    def expand(self, xr: np.ndarray) -> np.ndarray:
        f, n, ny = self.full, self.full.nsigma, self.full.ny
        level = float(xr[-1])
        try:
            yl, yr = self.channel.contact_lines(level)
        except (InputError, ValueError, ArithmeticError):  # below the bottom, over the rim:
            return np.full(f.size, np.nan)  # an inadmissible state (the step is rejected)
        b = np.asarray(self.channel.b(f.centres(yl, yr)), dtype=float)
        h = level - b
        p = h[None, :] * (1.0 - self._sigma[:, None])
        return f.pack(xr[:-1].reshape(n, ny), np.zeros((n, ny - 1)), np.zeros((n - 1, ny)), p,
                      np.full(ny, level), yl, yr)

    def restrict(self, x: np.ndarray) -> np.ndarray:
        st = self.full.unpack(x)
        return np.concatenate([np.ravel(st["u"]), [float(np.mean(st["s"]))]])

    def unpack(self, xr: np.ndarray) -> dict:
        return self.full.unpack(self.expand(xr))

    def scales(self, xr: np.ndarray) -> np.ndarray:
        """The reduced unknowns' scales: u's as the full problem's, the level's as s's."""
        sc = self.full.scales(self.expand(xr))
        a, b = self.full.offsets["u"]
        return np.concatenate([sc[a:b], [np.abs(xr[-1]) + 1.0]])

    def centres(self, yl, yr):
        return self.full.centres(yl, yr)

    # the equations --------------------------------------------------------------------
    def residual(self, xr: np.ndarray) -> np.ndarray:
        return self.full.residual(self.expand(xr))[self.rows]

    def residual_norms(self, xr: np.ndarray) -> dict:
        return self.full.residual_norms(self.expand(xr))

    def mass(self) -> np.ndarray:
        m = np.ones(self.size)
        m[-1] = 0.0
        return m

    def jacobian(self, xr: np.ndarray, r0: np.ndarray | None = None) -> sp.csc_matrix:
        """Coloured forward differences in u (the full problem's u colours, rows restricted
        to the x-momentum rows), the constraint row's u entries exactly, the level column by
        a forward difference."""
        f = self.full
        x = self.expand(xr)
        rfull = f.residual(x)
        scale = f.scales(x)
        a_u, b_u = f.offsets["u"]
        rows_all, cols_all, vals_all = [], [], []
        for members, grows, owners in f.pattern():
            if members[0] < a_u or members[0] >= b_u:
                continue  # not a u colour
            keep = grows < self.nu  # x-momentum rows only (the constraint exactly, below)
            if not np.any(keep):
                continue
            rr, oo = grows[keep], owners[keep]
            rows_all.append(rr)
            cols_all.append(oo)
            vals_all.append(f.coloured_entries(x, rfull, scale, members, rr, oo))
        g = f.constraint_gradient(x)[a_u:b_u]
        nz = np.nonzero(g)[0]
        rows_all.append(np.full(nz.size, self.nu))
        cols_all.append(nz)
        vals_all.append(g[nz])
        d = 1e-7 * max(1.0, abs(float(xr[-1])))
        xq = xr.copy()
        xq[-1] += d
        col = (self.residual(xq) - rfull[self.rows]) / d
        nz = np.nonzero(col)[0]
        rows_all.append(nz)
        cols_all.append(np.full(nz.size, self.nu))
        vals_all.append(col[nz])
        rows, cols, vals = (np.concatenate(a) for a in (rows_all, cols_all, vals_all))
        ok = vals != 0.0
        return sp.csc_matrix((vals[ok], (rows[ok], cols[ok])), shape=(self.size, self.size))
