"""linear = "multigrid": the column-block step as a multigrid preconditioner of Newton-Krylov
on the coupled discrete equations (docs/projection.md; not a pressure-correction scheme:
method = "projection" is fvsolver/solvers/full/projection.py).

The discrete equations are those of :class:`fvsolver.solvers.full.FullProblem` (docs/numerics.md
section 12), unchanged; the pseudo-time steps (M/dtau - dR/dx) dx = R and their
globalisation are :func:`fvsolver.solvers.full.pseudo_time`'s, so the fixed point is the coupled
solver's. Only the linear solve differs: the sparse LU of the whole Jacobian (fill ~ N^1.3)
is replaced by GMRES on the exact Jacobian action, preconditioned by one multigrid cycle
that costs O(N):

- **Block step (smoother).** The unknowns and rows of one column j of the grid (u, w, p, s of
  the column, v on its left face, the contact line at an end; x-, y-, z-momentum and
  continuity rows of the same places, the flux constraint and the contact-line rows at the
  ends) form a square block: the whole vertical coupling (vertical shear, hydrostatic and
  non-hydrostatic pressure, the surface, continuity of the column) is solved exactly in
  it, a local coupled projection. v is given to the column on the face's right so that
  every block but the first holds a velocity that carries its column's net lateral flux (the
  first holds the flux constraint instead: the sum of all continuity rows vanishes
  identically). Blocks are visited in ``colours`` groups (j mod colours), the groups one
  after another (multiplicative), the blocks of one group at once.
- **Coarse grids (semi-coarsening in xi).** What the column blocks miss is the lateral
  coupling (the surface, whose lateral slope drives the cross-stream flux that each
  column's continuity must cancel, is an elliptic problem in xi). Columns are merged in
  pairs: P interpolates every field linearly in xi (faces as vertex values, centres with
  weights 3/4, 1/4), the coarse operator is Galerkin, P_rows^T A P (the flux-constraint row
  is kept apart), down to 4 columns, where it is factorised. sigma is not coarsened: the
  blocks hold whole columns.

:class:`MultigridLinear` has the interface of ``fvsolver.solvers.full.linear.Linear`` (``refresh``,
``solve``, ``lu``, ``fresh``, counters), so that ``pseudo_time(..., linear=MultigridLinear)``
uses it in place of the LU; :func:`solve_column_multigrid` is that call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers.full.linear import PreconditionedKrylov
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stepping import pseudo_time_with


# ---- layout of the unknowns and rows, per level (n rows in sigma, ny columns) -------------
def _blocks(n, ny):
    """(unknown blocks, row blocks): name -> (shape, offset), FullProblem's order."""
    un = {"u": (n, ny), "v": (n, ny - 1), "w": (n - 1, ny), "p": (n, ny), "s": (1, ny),
          "yl": (1, 1), "yr": (1, 1)}
    rw = {"x": (n, ny), "y": (n, ny - 1), "z": (n, ny), "c": (n, ny), "edges": (1, 2)}
    out = []
    for d in (un, rw):
        off, o = 0, {}
        for name, shape in d.items():
            o[name] = (shape, off)
            off += shape[0] * shape[1]
        out.append(o)
    return out


def _columns(n, ny):
    """The column (block) of every unknown and of every row."""
    un, rw = _blocks(n, ny)

    def centre(nk):
        return np.tile(np.arange(ny), nk)

    def face(nk):  # face j + 1/2 belongs to the column on its right
        return np.tile(np.arange(1, ny), nk)

    ucol = np.concatenate([centre(n), face(n), centre(n - 1), centre(n), np.arange(ny),
                           [0], [ny - 1]])
    rcol = np.concatenate([centre(n), face(n), centre(n), centre(n), [0, ny - 1]])
    return ucol, rcol


def interp_1d(nyc, faces):
    """Linear interpolation in xi from nyc coarse to 2 nyc fine columns (centres), or between
    their interior faces."""
    ny = 2 * nyc
    rows, cols, vals = [], [], []
    if faces:  # fine face f (1..ny-1) from coarse faces F (1..nyc-1); boundary faces are 0
        for f in range(1, ny):
            for F, wgt in (((f // 2), 1.0),) if f % 2 == 0 else ((f // 2, 0.5), (f // 2 + 1, 0.5)):
                if 1 <= F <= nyc - 1:
                    rows.append(f - 1)
                    cols.append(F - 1)
                    vals.append(wgt)
        return sp.csr_matrix((vals, (rows, cols)), shape=(ny - 1, nyc - 1))
    for j in range(ny):
        J = j // 2
        other = J - 1 if j % 2 == 0 else J + 1
        if 0 <= other < nyc:
            rows += [j, j]
            cols += [J, other]
            vals += [0.75, 0.25]
        else:
            rows.append(j)
            cols.append(J)
            vals.append(1.0)
    return sp.csr_matrix((vals, (rows, cols)), shape=(ny, nyc))


def _prolongations(n, nyc):
    """(P_cols, P_rows): fine unknowns <- coarse unknowns and fine rows <- coarse rows."""
    pc, pf = interp_1d(nyc, False), interp_1d(nyc, True)

    def eye(m):
        return sp.identity(m, format="csr")

    p_cols = sp.block_diag([sp.kron(eye(n), pc), sp.kron(eye(n), pf), sp.kron(eye(n - 1), pc),
                            sp.kron(eye(n), pc), pc, eye(1), eye(1)], format="lil")
    c_rows = sp.kron(eye(n), pc, format="lil")
    # the flux constraint (continuity row (0, 0)) is restricted to itself only
    c_rows[0, :] = 0.0
    c_rows[:, 0] = 0.0
    c_rows[0, 0] = 1.0
    p_rows = sp.block_diag([sp.kron(eye(n), pc), sp.kron(eye(n), pf), sp.kron(eye(n), pc),
                            c_rows.tocsr(), eye(2)], format="csr")
    return p_cols.tocsr(), p_rows


def stored_entries(levels) -> int:
    """Entries of every level's step matrix A, block factors (``groups``) and coarsest LU
    (``lu``, or None): the multigrids' memory measure."""
    tot = 0
    for lev in levels:
        tot += lev.A.nnz
        for *_, lu, _ in lev.groups:
            tot += lu.L.nnz + lu.U.nnz
        if lev.lu is not None:
            tot += lev.lu.L.nnz + lev.lu.U.nnz
    return tot


def block_smooth(groups, x, b, order) -> None:
    """One block Gauss-Seidel sweep over the groups (rows, unknowns, LU of their block,
    A[rows]) in ``order``, in place on x."""
    for c in order:
        rows, cols, lu, a_rows = groups[c]
        x[cols] += lu.solve(b[rows] - a_rows @ x)


@dataclass
class Level:
    """One level of a semi-coarsening hierarchy: the matrix, the smoother's groups
    (rows, unknowns, LU of the block, A[rows]), the transfers (P: coarse -> fine unknowns,
    R: fine rows -> coarse rows), or the LU of the coarsest matrix."""

    A: sp.csr_matrix
    groups: list
    P: sp.csr_matrix | None = None
    R: sp.csr_matrix | None = None
    lu: object = None


class SemiCoarsening:
    """The cycle of a hierarchy of :class:`Level` (built by a subclass into ``levels``):
    multiplicative group smoothing, the coarse correction once (V) or twice (W)."""

    levels: list
    pre: int = 1
    post: int = 1
    gamma: int = 1

    @property
    def nnz(self) -> int:
        """Stored entries: matrices and factors (a memory measure)."""
        return stored_entries(self.levels)

    def _smooth(self, lev, x, b, order):
        block_smooth(lev.groups, x, b, order)

    def _cycle(self, i, b):
        lev = self.levels[i]
        if lev.lu is not None:
            return lev.lu.solve(b)
        x = np.zeros_like(b)
        order = list(range(len(lev.groups)))
        for _ in range(self.pre):
            self._smooth(lev, x, b, order)
        for _ in range(self.gamma):  # W: the coarse correction twice
            x += lev.P @ self._cycle(i + 1, lev.R @ (b - lev.A @ x))
        for _ in range(self.post):
            self._smooth(lev, x, b, order[::-1])
        return x

    def __call__(self, b):
        return self._cycle(0, np.asarray(b, dtype=float))


class ColumnMultigrid(SemiCoarsening):
    """The preconditioner: one V-cycle of column-block smoothing and Galerkin semi-coarsening
    in xi, for the matrix A (M/dtau - dR/dx) of an n x ny FullProblem."""

    def __init__(self, A, n, ny, colours=4, pre=1, post=1, min_ny=4, cycle="V"):
        self.pre, self.post = pre, post
        self.gamma = 2 if cycle == "W" else 1
        self.levels = []
        A = sp.csr_matrix(A)
        while True:
            lev = Level(A, [])
            if ny % 2 or ny // 2 < min_ny:
                lev.lu = spla.splu(A.tocsc())
                self.levels.append(lev)
                break
            ucol, rcol = _columns(n, ny)
            coo = A.tocoo()
            same = rcol[coo.row] == ucol[coo.col]
            bd = sp.csr_matrix((coo.data[same], (coo.row[same], coo.col[same])), shape=A.shape)
            for c in range(colours):
                rows = np.nonzero(rcol % colours == c)[0]
                cols = np.nonzero(ucol % colours == c)[0]
                sub = bd[rows][:, cols].tocsc()
                lev.groups.append((rows, cols, spla.splu(sub), A[rows]))
            p_cols, p_rows = _prolongations(n, ny // 2)
            lev.P, lev.R = p_cols, p_rows.T.tocsr()
            self.levels.append(lev)
            A = (lev.R @ A @ lev.P).tocsr()
            ny //= 2


class MultigridLinear(PreconditionedKrylov):
    """Drop-in for ``fvsolver.solvers.full.linear.Linear``: GMRES on the exact
    (finite-difference) Jacobian action, preconditioned by :class:`ColumnMultigrid` built from the
    coloured Jacobian.
    ``refresh`` assembles the Jacobian and builds the hierarchy; ``solve`` returns the step dx
    of (M/dtau - dR/dx) dx = R, or None when GMRES ends above ``accept`` (the caller then
    refreshes, or cuts dtau)."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 60,
                 rtol: float = 1e-4, accept: float = 0.1, colours: int = 4, pre: int = 1,
                 post: int = 1, cycle: str = "V"):
        if not isinstance(prob, FullProblem):
            raise TypeError("the projection preconditioner needs a FullProblem (whole domain)")
        super().__init__(prob, mass, max_krylov=max_krylov, rtol=rtol, accept=accept)
        self.cycle = dict(colours=colours, pre=pre, post=post, cycle=cycle)
        self.solves = 0
        self.max_nnz = 0

    def build(self, a):
        mg = ColumnMultigrid(a, self.prob.nsigma, self.prob.ny, **self.cycle)
        self.max_nnz = max(self.max_nnz, mg.nnz)
        return mg


@dataclass
class ColumnMultigridReport:
    iterations: int  # accepted pseudo-time (Newton) steps
    inner_iterations: int  # preconditioned GMRES iterations, all steps together
    jacobians: int
    preconditioners: int  # hierarchies built
    residual_history: list = field(default_factory=list)  # max |R| after each step
    wall_time_s: float = 0.0
    max_stored_entries: int = 0  # largest hierarchy (matrices + factors), entries


def solve_column_multigrid(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8,
                           max_iter: int = 100, dtau0: float = 1.0, callback=None,
                           cycle: dict | None = None, **kw):
    """Steady state of ``prob`` from ``x0`` by pseudo-time / Newton-Krylov steps with the
    column-multigrid preconditioner. Returns (FullSolution, ColumnMultigridReport); raises
    SolverError as ``pseudo_time`` does."""
    t0 = time.perf_counter()
    sol, lin = pseudo_time_with(MultigridLinear, cycle, prob, x0, tol=tol, max_iter=max_iter,
                                dtau0=dtau0, callback=callback, **kw)
    rep = ColumnMultigridReport(iterations=sol.iterations, inner_iterations=lin.krylov_iterations,
                           jacobians=lin.jacobians, preconditioners=lin.factorisations,
                           residual_history=[h[2] for h in sol.history],
                           wall_time_s=time.perf_counter() - t0, max_stored_entries=lin.max_nnz)
    return sol, rep
