"""A coarse space for the surface (lubrication) mode of the block-preconditioned Newton-Krylov
step (docs/projection.md, section 5).

The permuted bulk step matrix (block_preconditioner.py) is A0 = [[F, G], [D, E]] with the
velocity-like unknowns V = (u, v, w, p_top) first and the pressure-like Q = (p below the top
row, s) after. The coarse basis holds m pressure-like profiles per column j (z: the surface
s_j, or pressures 1 - sigma, sigma of column j) together with their velocity response
v = -F^-1 G z, so that A0 [v; z] has no momentum part and its continuity part is the Schur
complement S z. The test functions are weighted column sums of the continuity rows (weight 1:
the depth-integrated mass balance of column j, i.e. the kinematic equation of s_j); in column
0, whose bottom continuity row is the flux constraint, the first test is that row alone. The
coarse matrix A_c = W^T A0 Phi is the discrete lubrication operator of these modes.

O(N) construction by probing with c colours: the modes of the columns j = q (mod c) are
summed and F is solved once for the sum (c solves per mode instead of ny). Measured in
docs/projection.md section 5: exact with enough colours, but the responses and A_c have a
channel-wide tail, so at fixed c the probed space degrades as ny grows.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _columns(n: int, ny: int):
    """Column index of every V entry (u, v on faces j+1/2 -> column j+1, w, p_top) and of
    every Q entry (p below the top row, s), as in block_preconditioner._layout."""
    c = np.tile(np.arange(ny), n)
    f = np.tile(np.arange(1, ny), n)
    return np.concatenate([c, f, c]), c


def _profile(n: int, name: str) -> np.ndarray:
    """A column profile over the Q entries k = 0..n-1 of one column (k = n - 1 is s)."""
    sig = (np.arange(n - 1) + 0.5) / n
    table = {"s": (0 * sig, 1.0), "hydrostatic": (1.0 - sig, 1.0), "p": (1.0 - sig, 0.0),
             "p1": (1.0 + 0 * sig, 0.0), "ps": (sig, 0.0)}
    if name not in table:
        raise ValueError(f"unknown profile {name!r}")
    low, top = table[name]
    return np.append(low, top)


def _weights(n: int, name: str) -> np.ndarray:
    """Weights of a test function over the continuity rows k = 0..n-1 of one column."""
    sig = (np.arange(n) + 0.5) / n
    table = {"sum": np.ones(n), "moment": sig, "moment2": sig**2}
    if name not in table:
        raise ValueError(f"unknown test {name!r}")
    return table[name]


def _stack(n: int, ny: int, per_column: list) -> sp.csr_matrix:
    """nQ x (m ny) matrix, column i*ny + j = profile i placed in column j."""
    blocks = [sp.kron(sp.csr_matrix(prof[:, None]), sp.identity(ny)) for prof in per_column]
    return sp.hstack(blocks).tocsr()


def modes(n: int, ny: int, names=("s",)) -> sp.csr_matrix:
    """Pressure-like modes (nQ x m ny), one per profile name and column: ``"s"`` the surface
    s_j alone, ``"hydrostatic"`` s_j with the pressure change (1 - sigma_k) of a
    hydrostatic column below it (sigma_k = (k + 1/2)/n, k < n - 1), ``"p"`` the pressure
    1 - sigma_k alone, ``"p1"`` a constant pressure, ``"ps"`` the pressure sigma_k."""
    return _stack(n, ny, [_profile(n, nm) for nm in names])


def tests(n: int, ny: int, names=("sum",)) -> sp.csr_matrix:
    """Test functions (nQ rows x m ny): weighted column sums of the continuity rows
    (``"sum"``: weights 1, the depth-integrated mass balance; ``"moment"``: sigma_k). Row 0
    (column 0, k = 0) is the flux constraint: the first test of column 0 is that row alone,
    the others leave it out."""
    Wt = _stack(n, ny, [_weights(n, nm) for nm in names]).tolil()
    Wt[0, :] = 0.0
    Wt[:, 0] = 0.0
    Wt[0, 0] = 1.0
    return Wt.tocsr()


def responses(F, G, Z, n: int, ny: int, fsolve, colours: int | None = None) -> sp.csr_matrix:
    """Velocity parts -F^-1 G z of the coarse basis (nV x m ny, in the order of Z's columns;
    mode i of column j is column i ny + j). ``colours=None``: one solve
    per column (exact); otherwise probing with ``colours`` solves (see the module doc)."""
    cv, _ = _columns(n, ny)
    GZ = (G @ Z).tocsc()
    m = Z.shape[1] // ny
    if colours is None or colours >= ny:
        cols = [-fsolve(GZ[:, i].toarray().ravel()) for i in range(m * ny)]
        return sp.csr_matrix(np.column_stack(cols))
    rows, cols, vals = [], [], []
    for i in range(m):
        for q in range(colours):
            js = np.arange(q, ny, colours)
            vq = -fsolve(np.asarray(GZ[:, i * ny + js].sum(axis=1)).ravel())
            owner = js[np.argmin(np.abs(cv[:, None] - js[None, :]), axis=1)]
            nz = np.nonzero(vq)[0]
            rows.append(nz)
            cols.append(i * ny + owner[nz])
            vals.append(vq[nz])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(F.shape[0], m * ny))


def coarse_matrix(A0, nV: int, Z, W, ny: int, fsolve, colours: int) -> np.ndarray:
    """A_c = W^T A0 Phi (W given transposed, m ny x nQ) with Phi = [-F^-1 G Z; Z], by probing:
    for each mode i and colour q the modes of the columns j = q (mod colours) are summed, F is
    solved once, and test t (of column t mod ny) takes the result as its entry for the mode
    of the nearest of those columns (banded: |j - j_t| <= colours/2; exact for
    colours >= ny)."""
    G, Dc = A0[:nV, nV:], A0[nV:]
    m = Z.shape[1] // ny
    Ac = np.zeros((W.shape[0], m * ny))
    jt = np.arange(W.shape[0]) % ny
    for i in range(m):
        for q in range(min(colours, ny)):
            js = np.arange(q, ny, colours)
            zq = np.asarray(Z[:, i * ny + js].sum(axis=1)).ravel()
            t = W @ (Dc @ np.concatenate([-fsolve(G @ zq), zq]))
            owner = js[np.argmin(np.abs(jt[:, None] - js[None, :]), axis=1)]
            Ac[np.arange(W.shape[0]), i * ny + owner] = t
    return Ac


class SurfaceCoarse:
    """Two-level preconditioner on the bulk A0: the smoother ``m0`` (any approximate inverse
    of A0) and the coarse correction Phi A_c^-1 W^T on the continuity rows, multiplicative in
    the ``order`` given ("post": smoother, then coarse; "pre": coarse, then smoother; "sym":
    coarse, smoother, coarse).

    ``prolong=None``: Phi is stored (velocity parts from :func:`responses`, probed with
    ``colours``, or exact for ``colours=None``). ``prolong`` a callable ~ F^-1 (a fixed
    linear operator, e.g. one multigrid cycle): Phi is never stored; Phi c = [-prolong(G Z c);
    Z c] costs one such application, and A_c comes from :func:`coarse_matrix` (probed with
    ``colours`` accurate solves ``fsolve``)."""

    def __init__(self, A0, nV: int, n: int, ny: int, m0, fsolve, colours: int | None = 6,
                 modes_=("s", "p", "ps"), tests_=("sum", "moment", "moment2"),
                 order: str = "sym", prolong=None):
        A0 = sp.csr_matrix(A0)
        self.A0, self.nV, self.m0, self.order = A0, nV, m0, order
        F, G = A0[:nV, :nV], A0[:nV, nV:]
        if len(modes_) != len(tests_):
            raise ValueError("as many test functions as modes per column")
        Z = modes(n, ny, modes_)
        self.W = tests(n, ny, tests_).T.tocsr()
        self.prolong, self.Z, self.G = prolong, Z.tocsr(), G.tocsr()
        if prolong is None:
            self.Phi = sp.vstack([responses(F, G, Z, n, ny, fsolve, colours), Z]).tocsr()
            Ac = (self.W @ (A0[nV:] @ self.Phi)).toarray()
        else:
            self.Phi = None
            Ac = coarse_matrix(A0, nV, Z, self.W, ny, fsolve, colours or ny)
        if not np.all(np.isfinite(Ac)) or np.linalg.cond(Ac) > 1e14:
            raise RuntimeError("singular coarse (lubrication) matrix")
        self.Ac = Ac
        self.lu = spla.splu(sp.csc_matrix(Ac))

    @property
    def nnz(self) -> int:
        return (0 if self.Phi is None else self.Phi.nnz) + self.lu.L.nnz + self.lu.U.nnz

    def coarse(self, r):
        c = self.lu.solve(self.W @ r[self.nV:])
        if self.Phi is not None:
            return self.Phi @ c
        zc = self.Z @ c
        return np.concatenate([-self.prolong(self.G @ zc), zc])

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if self.order == "post":
            x = self.m0(r)
            return x + self.coarse(r - self.A0 @ x)
        x = self.coarse(r)
        x = x + self.m0(r - self.A0 @ x)
        if self.order == "sym":
            x = x + self.coarse(r - self.A0 @ x)
        return x
