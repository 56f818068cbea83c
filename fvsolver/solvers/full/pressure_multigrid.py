"""Geometric multigrid (numba) for the pressure-Poisson operator on the terrain-following grid.

The operator (docs/projection.md, "The pressure operator") is the transformed
eps^2 phi_yy + phi_zz, times the Jacobian L h, on the cell centres (k, j) of the
(xi, sigma) grid of docs/numerics.md section 12, in flux form:

    (A phi)_kj = [Fx_{k,j+1/2} - Fx_{k,j-1/2}]/dxi + [Fs_{k+1/2,j} - Fs_{k-1/2,j}]/dsigma,
    Fx = kappa (a11 phi_xi + a12 phi_sigma),   Fs = kappa (a12 phi_xi + a22 phi_sigma),
    a11 = eps^2 h / L,   a12 = -eps^2 z_y,   a22 = L (1 + eps^2 z_y^2) / h,

with the staggered layout's boundary conditions: no flux through the base (E_s = 0 there) and
through the contact-line faces (E_xi = eps h V = 0 there), phi = 0 on the free surface. On a
face the normal derivative is the difference across it, the tangential one the mean of the two
centre derivatives (central inside; second-order one-sided at the base and the contact lines;
at the top row from phi = 0 on the surface, half a cell away); on the surface face
Fs = kappa a22 (0 - phi_{n-1})/(dsigma/2) (phi_xi = 0 along the surface). kappa >= 0 is an
optional coefficient on the half-cell lattice (1 by default).

The geometry is given on the finest half-cell lattice J = 0..2ny (b, b_y, S as the full
solver's lattice); every coarse level uses the subsampled lattice and recomputes its own
surface slope, so each level is the same discretisation on a coarser grid (rediscretisation).
Smoother: zebra line Gauss-Seidel, each column's (pentadiagonal) system solved exactly (the
strong coupling is in sigma: a22/dsigma^2 >> a11/dxi^2 for thin layers). Full coarsening
(n, ny) -> (n/2, ny/2), restriction by the mean of the four children, bilinear prolongation
(mirror ghosts at no-flux boundaries, odd ghosts at the surface), V- or W-cycles, a dense
solve on the coarsest grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

R = 2  # stencil reach: offsets -2..2 in k and j (one-sided derivatives at the boundaries)
W5 = 2 * R + 1


# ---- geometry and stencil -----------------------------------------------------------------
@njit(cache=True)
def lattice_slopes(n, ny, L, b_by, S, hJ, zy):
    """h_J = S_J - b_J (0 at the ends when S meets b) and z_y(K, J) on the level's lattice."""
    nj = 2 * ny + 1
    dxi = 1.0 / ny
    for jj in range(nj):
        hJ[jj] = S[jj] - b_by[0, jj]
    for kk in range(2 * n + 1):
        sg = kk / (2.0 * n)
        for jj in range(nj):
            if jj == 0 or jj == nj - 1:
                sy = 0.0
            else:
                sy = (S[jj + 1] - S[jj - 1]) / (L * dxi)
            zy[kk, jj] = (1.0 - sg) * b_by[1, jj] + sg * sy


@njit(cache=True)
def _add_ds(C, row_k, row_j, k, j, n, w, dsg):
    """C[row] += w * (d phi / d sigma at centre (k, j))."""
    if n == 1:
        C[row_k, row_j, R, j - row_j + R] += w * (-2.0 / dsg)
    elif k == 0:
        if n >= 3:
            C[row_k, row_j, 0 - row_k + R, j - row_j + R] += w * (-1.5 / dsg)
            C[row_k, row_j, 1 - row_k + R, j - row_j + R] += w * (2.0 / dsg)
            C[row_k, row_j, 2 - row_k + R, j - row_j + R] += w * (-0.5 / dsg)
        else:
            C[row_k, row_j, 0 - row_k + R, j - row_j + R] += w * (-1.0 / dsg)
            C[row_k, row_j, 1 - row_k + R, j - row_j + R] += w * (1.0 / dsg)
    elif k == n - 1:
        # quadratic through phi_{n-2}, phi_{n-1} and phi = 0 on the surface (dsigma/2 above)
        C[row_k, row_j, n - 2 - row_k + R, j - row_j + R] += w * (-1.0 / (3.0 * dsg))
        C[row_k, row_j, n - 1 - row_k + R, j - row_j + R] += w * (-1.0 / dsg)
    else:
        C[row_k, row_j, k - 1 - row_k + R, j - row_j + R] += w * (-0.5 / dsg)
        C[row_k, row_j, k + 1 - row_k + R, j - row_j + R] += w * (0.5 / dsg)


@njit(cache=True)
def _add_dx(C, row_k, row_j, k, j, ny, w, dxi):
    """C[row] += w * (d phi / d xi at centre (k, j))."""
    if j == 0:
        C[row_k, row_j, k - row_k + R, 0 - row_j + R] += w * (-1.5 / dxi)
        C[row_k, row_j, k - row_k + R, 1 - row_j + R] += w * (2.0 / dxi)
        C[row_k, row_j, k - row_k + R, 2 - row_j + R] += w * (-0.5 / dxi)
    elif j == ny - 1:
        C[row_k, row_j, k - row_k + R, ny - 3 - row_j + R] += w * (0.5 / dxi)
        C[row_k, row_j, k - row_k + R, ny - 2 - row_j + R] += w * (-2.0 / dxi)
        C[row_k, row_j, k - row_k + R, ny - 1 - row_j + R] += w * (1.5 / dxi)
    else:
        C[row_k, row_j, k - row_k + R, j - 1 - row_j + R] += w * (-0.5 / dxi)
        C[row_k, row_j, k - row_k + R, j + 1 - row_j + R] += w * (0.5 / dxi)


@njit(cache=True)
def assemble(n, ny, L, eps, hJ, zy, kappa, C):
    """The stencil C[k, j, dk + 2, dj + 2] of A (C zeroed first); ny >= 3."""
    dxi = 1.0 / ny
    dsg = 1.0 / n
    e2 = eps * eps
    C[:] = 0.0
    # interior xi-faces f = 1..ny-1 between cells f-1 and f
    for k in range(n):
        kk = 2 * k + 1
        for f in range(1, ny):
            jj = 2 * f
            kap = kappa[kk, jj]
            a11 = kap * e2 * hJ[jj] / L
            a12 = -kap * e2 * zy[kk, jj]
            for side in range(2):
                row_j = f - 1 if side == 0 else f
                sgn = 1.0 / dxi if side == 0 else -1.0 / dxi
                C[k, row_j, R, f - row_j + R] += sgn * a11 / dxi
                C[k, row_j, R, f - 1 - row_j + R] -= sgn * a11 / dxi
                _add_ds(C, k, row_j, k, f - 1, n, sgn * 0.5 * a12, dsg)
                _add_ds(C, k, row_j, k, f, n, sgn * 0.5 * a12, dsg)
    # interior sigma-faces kf = 1..n-1 between cells kf-1 and kf, and the surface face
    for j in range(ny):
        jj = 2 * j + 1
        for kf in range(1, n + 1):
            kk = 2 * kf
            kap = kappa[kk, jj]
            a12 = -kap * e2 * zy[kk, jj]
            a22 = kap * L * (1.0 + e2 * zy[kk, jj] ** 2) / hJ[jj]
            if kf == n:
                C[n - 1, j, R, R] -= 2.0 * a22 / (dsg * dsg)
                continue
            for side in range(2):
                row_k = kf - 1 if side == 0 else kf
                sgn = 1.0 / dsg if side == 0 else -1.0 / dsg
                C[row_k, j, kf - row_k + R, R] += sgn * a22 / dsg
                C[row_k, j, kf - 1 - row_k + R, R] -= sgn * a22 / dsg
                _add_dx(C, row_k, j, kf - 1, j, ny, sgn * 0.5 * a12, dxi)
                _add_dx(C, row_k, j, kf, j, ny, sgn * 0.5 * a12, dxi)


@njit(cache=True)
def apply(C, phi, out):
    """out = A phi with the stencil C."""
    n, ny = phi.shape
    for k in range(n):
        for j in range(ny):
            acc = 0.0
            for a in range(W5):
                kk = k + a - R
                if kk < 0 or kk >= n:
                    continue
                for b in range(W5):
                    jj = j + b - R
                    if jj < 0 or jj >= ny:
                        continue
                    acc += C[k, j, a, b] * phi[kk, jj]
            out[k, j] = acc


@njit(cache=True)
def residual(C, phi, f, out):
    """out = f - A phi."""
    apply(C, phi, out)
    n, ny = phi.shape
    for k in range(n):
        for j in range(ny):
            out[k, j] = f[k, j] - out[k, j]


@njit(cache=True)
def _column_solve(C, phi, f, j, band, rhs):
    """Solve column j's equations for phi[:, j] exactly, the other columns held fixed.

    The in-column couplings (offsets -2..2 in k) form a pentadiagonal system, eliminated
    without pivoting (the a22 terms make it diagonally dominant)."""
    n, ny = phi.shape
    for k in range(n):
        acc = f[k, j]
        for a in range(W5):
            kk = k + a - R
            if kk < 0 or kk >= n:
                continue
            for b in range(W5):
                if b == R:
                    continue
                jj = j + b - R
                if jj < 0 or jj >= ny:
                    continue
                acc -= C[k, j, a, b] * phi[kk, jj]
        rhs[k] = acc
        for a in range(W5):
            band[k, a] = C[k, j, a, R] if 0 <= k + a - R < n else 0.0
    # forward elimination (band[k, a] multiplies phi[k + a - 2])
    for k in range(n):
        piv = band[k, R]
        for i in range(1, R + 1):
            r = k + i
            if r >= n:
                break
            m = band[r, R - i] / piv
            if m == 0.0:
                continue
            for a in range(R, W5):
                c = a - i  # column k + a - R seen from row r
                band[r, c] -= m * band[k, a]
            rhs[r] -= m * rhs[k]
    for k in range(n - 1, -1, -1):
        acc = rhs[k]
        for a in range(R + 1, W5):
            kk = k + a - R
            if kk < n:
                acc -= band[k, a] * phi[kk, j]
        phi[k, j] = acc / band[k, R]


@njit(cache=True)
def zebra(C, phi, f, sweeps, band, rhs):
    """``sweeps`` zebra line Gauss-Seidel sweeps in place (even columns, then odd ones)."""
    ny = phi.shape[1]
    for _ in range(sweeps):
        for colour in range(2):
            for j in range(colour, ny, 2):
                _column_solve(C, phi, f, j, band, rhs)


@njit(cache=True)
def restrict(r, rc):
    """Coarse right-hand side: the mean of the four children (the equations are per unit
    (xi, sigma) area)."""
    nc, nyc = rc.shape
    for k in range(nc):
        for j in range(nyc):
            rc[k, j] = 0.25 * (r[2 * k, 2 * j] + r[2 * k + 1, 2 * j] + r[2 * k, 2 * j + 1]
                               + r[2 * k + 1, 2 * j + 1])


@njit(cache=True)
def _coarse_at(ec, k, j):
    """Coarse value with ghosts: mirrored at the base and the ends, odd above the surface."""
    nc, nyc = ec.shape
    if j < 0:
        j = 0
    elif j >= nyc:
        j = nyc - 1
    if k < 0:
        k = 0
    elif k >= nc:
        return -ec[nc - 1, j]
    return ec[k, j]


@njit(cache=True)
def prolong_add(ec, phi):
    """phi += bilinear interpolation of the coarse correction ec (cell-centred)."""
    n, ny = phi.shape
    for k in range(n):
        kc = k // 2
        dk = -1 if k % 2 == 0 else 1
        for j in range(ny):
            jc = j // 2
            dj = -1 if j % 2 == 0 else 1
            phi[k, j] += (0.5625 * _coarse_at(ec, kc, jc) + 0.1875 * _coarse_at(ec, kc + dk, jc)
                          + 0.1875 * _coarse_at(ec, kc, jc + dj)
                          + 0.0625 * _coarse_at(ec, kc + dk, jc + dj))


# ---- the hierarchy ------------------------------------------------------------------------
@dataclass
class Level:
    n: int
    ny: int
    C: np.ndarray
    phi: np.ndarray
    f: np.ndarray
    r: np.ndarray
    band: np.ndarray
    rhs: np.ndarray


class PoissonMultigrid:
    """Multigrid for A phi = f (module docstring) on an n x ny grid.

    ``b_by`` is (2, 2ny+1): b and b_y at the lattice columns; ``S`` the surface on the lattice
    (S_J = b_J at the contact lines gives h = 0 there); ``kappa`` (2n+1, 2ny+1) or None.
    """

    def __init__(self, n, ny, L, eps, b_by, S, kappa=None, min_n=2, min_ny=4, pre=2, post=2,
                 cycle="W"):
        self.pre, self.post, self.gamma = pre, post, (2 if cycle == "W" else 1)
        self.levels = []
        b_by = np.ascontiguousarray(b_by, dtype=float)
        S = np.ascontiguousarray(S, dtype=float)
        kap = (np.ones((2 * n + 1, 2 * ny + 1)) if kappa is None
               else np.ascontiguousarray(kappa, dtype=float))
        while True:
            hJ = np.empty(2 * ny + 1)
            zy = np.empty((2 * n + 1, 2 * ny + 1))
            lattice_slopes(n, ny, L, b_by, S, hJ, zy)
            C = np.empty((n, ny, W5, W5))
            assemble(n, ny, L, eps, hJ, zy, kap, C)
            self.levels.append(Level(n, ny, C, np.zeros((n, ny)), np.zeros((n, ny)),
                                     np.zeros((n, ny)), np.zeros((n, W5)), np.zeros(n)))
            if n % 2 or ny % 2 or n // 2 < min_n or ny // 2 < min_ny:
                break
            n, ny = n // 2, ny // 2
            b_by, S, kap = b_by[:, ::2].copy(), S[::2].copy(), kap[::2, ::2].copy()
        last = self.levels[-1]
        self._coarse_lu = np.linalg.inv(stencil_matrix(last.C))

    @property
    def shape(self):
        return self.levels[0].n, self.levels[0].ny

    def apply(self, phi):
        out = np.empty_like(phi)
        apply(self.levels[0].C, np.ascontiguousarray(phi, dtype=float), out)
        return out

    def residual(self, phi, f):
        out = np.empty_like(phi)
        residual(self.levels[0].C, phi, f, out)
        return out

    def _cycle(self, i):
        lev = self.levels[i]
        if i == len(self.levels) - 1:
            lev.phi[:] = (self._coarse_lu @ lev.f.ravel()).reshape(lev.phi.shape)
            return
        zebra(lev.C, lev.phi, lev.f, self.pre, lev.band, lev.rhs)
        residual(lev.C, lev.phi, lev.f, lev.r)
        nxt = self.levels[i + 1]
        restrict(lev.r, nxt.f)
        nxt.phi[:] = 0.0
        for _ in range(self.gamma if i + 1 < len(self.levels) - 1 else 1):
            self._cycle(i + 1)
        prolong_add(nxt.phi, lev.phi)
        zebra(lev.C, lev.phi, lev.f, self.post, lev.band, lev.rhs)

    def cycle(self, phi, f):
        """One cycle from phi (returned, a new array) for A phi = f."""
        top = self.levels[0]
        top.phi[:] = phi
        top.f[:] = f
        self._cycle(0)
        return top.phi.copy()

    def solve(self, f, phi0=None, rtol=1e-10, max_cycles=50):
        """Cycles until |f - A phi|_2 <= rtol |f|_2; returns (phi, residual norms)."""
        phi = np.zeros(self.shape) if phi0 is None else np.array(phi0, dtype=float)
        f = np.ascontiguousarray(f, dtype=float)
        hist = [float(np.linalg.norm(self.residual(phi, f)))]
        target = rtol * float(np.linalg.norm(f))
        while hist[-1] > target and len(hist) <= max_cycles:
            phi = self.cycle(phi, f)
            hist.append(float(np.linalg.norm(self.residual(phi, f))))
        return phi, hist


def stencil_matrix(C) -> np.ndarray:
    """The dense matrix of the stencil C (small grids: coarsest level, tests)."""
    n, ny = C.shape[:2]
    A = np.zeros((n * ny, n * ny))
    for k in range(n):
        for j in range(ny):
            for a in range(W5):
                for b in range(W5):
                    kk, jj = k + a - R, j + b - R
                    if 0 <= kk < n and 0 <= jj < ny and C[k, j, a, b] != 0.0:
                        A[k * ny + j, kk * ny + jj] += C[k, j, a, b]
    return A
