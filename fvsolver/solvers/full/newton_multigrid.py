"""Newton-multigrid with rediscretised coarse grids (docs/projection.md, section 6).

The pseudo-time step (M/dtau - dR/dx) dx = R of :func:`fvsolver.solvers.full.pseudo_time`
is solved by GMRES on the exact (finite-difference) Jacobian action, preconditioned by one
multigrid cycle whose coarse operators are not Galerkin products but the step matrices of
*rediscretised* coarse problems: the same FullProblem at half the columns (and, with full
coarsening, half the sigma cells), linearised at the restricted state. Each coarse grid has
its own surface s_j and top-row pressure, so the column-integrated (surface, lubrication)
modes that Galerkin coarse spaces built by probing could not represent (sections 4 and 5)
are unknowns of every level.

- smoother: the column-block Gauss-Seidel step of :class:`ColumnMultigrid` (every unknown
  and row of one column, its left face's v, in ``colours`` groups), on every level;
- transfers: :mod:`fvsolver.solvers.full.grid_transfer` (the prolongation is the matrix of
  ``starts.prolong``; residual rows by full weighting; states by cell averages);
- coarsest grid: sparse LU.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers.full.column_multigrid import block_smooth, stored_entries
from fvsolver.solvers.full.gmres import right_gmres, step_action
from fvsolver.solvers.full.grid_transfer import half_transfers, transfers
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.linear import Linear
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stepping import pseudo_time_with

_HALVES: dict = {}


def coarse_problem(prob, coarsening: str = "full"):
    """The rediscretised coarse problem (half the columns; half the sigma cells too with
    ``coarsening = "full"`` while nsigma >= 4), or None when ny cannot be halved. Of a
    HalfProblem: the half of the coarse whole-domain problem, while the half has an even
    number of columns (so that no coarse column straddles the centreline)."""
    if isinstance(prob, HalfProblem):
        pc = coarse_problem(prob.full, coarsening) if prob.columns % 2 == 0 else None
        if pc is None:
            return None
        key = (pc.nsigma, pc.ny)  # the mirror maps depend on the grid only
        if key not in _HALVES:
            if len(_HALVES) > 16:
                _HALVES.clear()
            _HALVES[key] = HalfProblem(pc)
        return _HALVES[key].with_full(pc)
    ny, n = prob.ny, prob.nsigma
    if ny % 2 or ny // 2 < 4:
        return None
    nc = n // 2 if coarsening == "full" and n % 2 == 0 and n >= 4 else n
    return dataclasses.replace(prob, ny=ny // 2, nsigma=nc)


def coarsens(prob, levels: int) -> bool:
    """Whether ``prob``'s grid has at least ``levels`` coarser rediscretised grids."""
    for _ in range(levels):
        prob = coarse_problem(prob)
        if prob is None:
            return False
    return True


def columns_of(n: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """The column of every unknown and of every row (FullProblem's order); a face j + 1/2
    belongs to the column on its right, the contact lines and edge rows to the end columns
    (the layout of :class:`fvsolver.solvers.full.column_multigrid.ColumnMultigrid`)."""
    centre = np.tile(np.arange(ny), n)
    face = np.tile(np.arange(1, ny), n)
    below = np.tile(np.arange(ny), n - 1)
    ucol = np.concatenate([centre, face, below, centre, np.arange(ny), [0], [ny - 1]])
    rcol = np.concatenate([centre, face, centre, centre, [0, ny - 1]])
    return ucol, rcol


def layout(prob) -> tuple[np.ndarray, np.ndarray]:
    """:func:`columns_of` for a FullProblem or a HalfProblem (the same order on its h left
    columns, without y_r and the right contact line's row)."""
    if isinstance(prob, HalfProblem):
        ucol, rcol = columns_of(prob.nsigma, prob.columns)
        return ucol[:-1], rcol[:-1]
    return columns_of(prob.nsigma, prob.ny)


def column_groups(A: sp.csr_matrix, prob, colours: int = 4) -> list:
    """The smoother's groups (rows, unknowns, LU of the column blocks, A[rows]): the block
    step of :class:`fvsolver.solvers.full.column_multigrid.ColumnMultigrid`."""
    ucol, rcol = layout(prob)
    coo = A.tocoo()
    same = rcol[coo.row] == ucol[coo.col]
    bd = sp.csr_matrix((coo.data[same], (coo.row[same], coo.col[same])), shape=A.shape)
    groups = []
    for c in range(colours):
        rows = np.nonzero(rcol % colours == c)[0]
        cols = np.nonzero(ucol % colours == c)[0]
        groups.append((rows, cols, spla.splu(bd[rows][:, cols].tocsc()), A[rows]))
    return groups


def vanka_groups(A: sp.csr_matrix, prob: FullProblem, colours: int = 4) -> list:
    """Vanka patches: column j's unknowns and rows (as in :func:`column_groups`) together
    with both of its faces' v and y-momentum rows (5n unknowns, 5n rows: square); patches
    j = c (mod colours) form group c (disjoint for colours >= 2), solved at once; a face
    is updated by both its patches (multiplicative Schwarz)."""
    ucol, rcol = layout(prob)
    vu = np.zeros(ucol.size, dtype=bool)
    vu[slice(*prob.offsets["v"])] = True
    vr = np.zeros(rcol.size, dtype=bool)
    vr[prob.row_slices()["y"]] = True
    coo = A.tocoo()
    groups = []
    for c in range(colours):
        def patch(col, face, c=c):
            pid = np.where(col % colours == c, col, -1)
            left = face & ((col - 1) % colours == c) & (col >= 1)
            return np.where(left & (pid < 0), col - 1, pid)

        pu, pr = patch(ucol, vu), patch(rcol, vr)
        cols, rows = np.nonzero(pu >= 0)[0], np.nonzero(pr >= 0)[0]
        keep = (pr[coo.row] >= 0) & (pr[coo.row] == pu[coo.col])
        bd = sp.csr_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=A.shape)
        groups.append((rows, cols, spla.splu(bd[rows][:, cols].tocsc()), A[rows]))
    return groups


def without_geometry(jac: sp.csr_matrix, prob: FullProblem) -> sp.csr_matrix:
    """``jac`` without the continuity rows' direct dependence on the geometry unknowns
    (s, yl, yr); the flux/area constraint row keeps its own (docs/projection.md section 6)."""
    coo = jac.tocoo()
    rs = prob.row_slices()["c"]
    a, b = prob.offsets["s"][0], prob.size  # s and the contact lines come last
    drop = ((coo.row > rs.start) & (coo.row < rs.stop) & (coo.col >= a) & (coo.col < b))
    return sp.csr_matrix((coo.data[~drop], (coo.row[~drop], coo.col[~drop])), shape=jac.shape)


@dataclass
class Grid:
    """One level: its problem, the state it is linearised at, its Jacobian and (after
    ``factor``) its step matrix with smoother or LU; P, R connect it to the next coarser."""

    prob: FullProblem
    x: np.ndarray
    jac: sp.csr_matrix
    A: sp.csr_matrix | None = None
    groups: list = field(default_factory=list)
    lu: object = None
    P: sp.csr_matrix | None = None
    R: sp.csr_matrix | None = None


class NewtonMultigrid:
    """The cycle on the step matrices of the rediscretised grid sequence.

    ``levels``: how many grids at most (the finest included); ``coarsening``: "full"
    (ny, nsigma halved) or "y" (ny only); ``coarse``: "rediscretised" (default) or
    "galerkin" (R A P, for comparison); ``gamma`` 1 (V) or 2 (W)."""

    def __init__(self, prob, x, jac=None, levels=8, coarsening="full", colours=4, pre=1,
                 post=1, gamma=1, coarse="rediscretised", min_ny=4, smoother="column",
                 geometry=False, woodbury_below=1e-3):
        self.pre, self.post, self.gamma, self.colours = pre, post, gamma, colours
        self.smoother = smoother
        self.coarse = coarse
        jac = sp.csr_matrix(prob.jacobian(x) if jac is None else jac)
        #: False: every level's step matrix (and so smoother and coarse solve) is built without
        #: the continuity rows' d/d(s, yl, yr) (GMRES still applies the whole Jacobian)
        self.geometry = geometry
        self.grids = [Grid(prob, x, jac if geometry else without_geometry(jac, prob))]
        #: the whole step matrix is A' + C, C = -(the dropped Jacobian entries), nonzero in
        #: ny + 2 columns only (s, yl, yr); at dtau <= woodbury_below the cycle is corrected
        #: for C exactly (Sherman-Morrison-Woodbury with the cycle for A'^-1: ny + 2 cycles
        #: per factorisation), otherwise GMRES needs about ny + 2 more iterations
        self.woodbury_below = woodbury_below
        self._dropped = None if geometry else (self.grids[0].jac - jac).tocsc()
        self._wb = None
        while len(self.grids) < levels:
            g = self.grids[-1]
            pc = coarse_problem(g.prob, coarsening)
            if pc is None or getattr(pc, "full", pc).ny < min_ny:
                break
            g.P, g.R, restrict = (half_transfers if isinstance(pc, HalfProblem)
                                  else transfers)(pc, g.prob)
            xc = restrict @ g.x
            jc = None if coarse == "galerkin" else sp.csr_matrix(pc.jacobian(xc))
            if jc is not None and not geometry:
                jc = without_geometry(jc, pc)
            self.grids.append(Grid(pc, xc, jc))
        self.jacobian_calls = len(self.grids) if coarse != "galerkin" else 1

    def factor(self, dtau):
        """Step matrices M/dtau - J on every level; block LUs; the coarsest LU."""
        for i, g in enumerate(self.grids):
            if i > 0 and self.coarse == "galerkin":
                up = self.grids[i - 1]
                g.A = (up.R @ up.A @ up.P).tocsr()
            else:
                g.A = (sp.diags(g.prob.mass() / dtau) - g.jac).tocsr()
            if i == len(self.grids) - 1:
                g.lu, g.groups = spla.splu(g.A.tocsc()), []
            else:
                g.lu = None
                if self.smoother == "vanka":
                    g.groups = vanka_groups(g.A, g.prob, self.colours)
                else:
                    g.groups = column_groups(g.A, g.prob, self.colours)
        self._wb = None
        if self._dropped is not None and dtau <= self.woodbury_below:
            cols = np.unique(self._dropped.tocoo().col)
            c = self._dropped[:, cols].toarray()
            bc = np.column_stack([self.cycle(c[:, i]) for i in range(cols.size)])
            self._wb = (cols, bc, sla.lu_factor(np.eye(cols.size) + bc[cols]))
        return self

    @property
    def nnz(self) -> int:
        return stored_entries(self.grids)

    def _smooth(self, g, x, b, order):
        block_smooth(g.groups, x, b, order)

    def cycle(self, b, i=0, x=None):
        g = self.grids[i]
        if g.lu is not None:
            return g.lu.solve(b)
        x = np.zeros_like(b) if x is None else x.copy()
        order = list(range(len(g.groups)))
        for _ in range(self.pre):
            self._smooth(g, x, b, order)
        for _ in range(self.gamma if i + 1 < len(self.grids) - 1 else 1):
            x += g.P @ self.cycle(g.R @ (b - g.A @ x), i + 1)
        for _ in range(self.post):
            self._smooth(g, x, b, order[::-1])
        return x

    def __call__(self, b):
        z = self.cycle(np.asarray(b, dtype=float))
        if self._wb is not None:  # (A' + C)^-1 = B - B C (I + E^T B C)^-1 E^T B, B ~ A'^-1
            cols, bc, k = self._wb
            z = z - bc @ sla.lu_solve(k, z[cols])
        return z


def contraction(mg: NewtonMultigrid, cycles: int = 12, seed: int = 0) -> list:
    """Error reduction per cycle of the stationary iteration x <- x + C(b - A x) on the finest
    step matrix (b = 0, random start): the ratios |e_k+1| / |e_k| in the norm scaled by the
    unknowns' typical sizes (FullProblem.scales at the state)."""
    g = mg.grids[0]
    w = 1.0 / g.prob.scales(g.x)
    rng = np.random.default_rng(seed)
    e = rng.standard_normal(g.prob.size) / w
    out = []
    for _ in range(cycles):
        en = mg.cycle(np.zeros_like(e), 0, e)
        out.append(float(np.linalg.norm(w * en) / np.linalg.norm(w * e)))
        e = en / max(np.linalg.norm(w * en), 1e-300)
    return out


class NewtonMultigridLinear(Linear):
    """Drop-in for ``fvsolver.solvers.full.linear.Linear`` (``pseudo_time(..., linear=...)``):
    GMRES(``max_krylov``) on the exact Jacobian action, preconditioned by one cycle of
    :class:`NewtonMultigrid` (V by default). ``refresh`` assembles the Jacobians of every
    level (the fine one at x, the coarse ones at the restricted states) and factors;
    ``solve`` returns the step, or None when GMRES ends above ``accept``."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 100,
                 rtol: float = 1e-6, accept: float = 0.1, refactor: float = 10.0,
                 rebuild_after: int = 45, **cycle):
        if not isinstance(prob, (FullProblem, HalfProblem)):
            raise TypeError("Newton-multigrid needs a FullProblem or a HalfProblem")
        # rtol 1e-6, not the LU path's 1e-4: at 1e-4 the steps were inexact along the edge
        # columns' ill-conditioned directions (1024x256, Fr = 1: 13 final-grid steps with
        # rejections at dtau ~ 4e6, 813 s; at 1e-6: 5 steps, 287 s; docs/projection.md)
        super().__init__(prob, mass, max_krylov=max_krylov, rtol=rtol, accept=accept)
        self.cycle = cycle
        #: > 1: the step matrices are rebuilt (same Jacobians) when dtau has changed by more
        #: than this factor since the last build
        self.refactor = refactor
        #: a step that took more GMRES iterations than this rebuilds the Jacobians and the
        #: hierarchy at the next step's state (a cycle costs ~ a residual per 0.1 N; a
        #: Jacobian ~ 100 residuals)
        self.rebuild_after = rebuild_after
        self.stale = False
        self.mg = None
        self.solves = 0
        self.max_nnz = 0

    def refresh(self, x, r, dtau):
        self.jac = self.prob.jacobian(x, r)
        self.jacobians += 1
        self.mg = NewtonMultigrid(self.prob, x, jac=self.jac, **self.cycle)
        self.fresh = True
        self._factor(dtau)

    def _factor(self, dtau):
        try:
            self.lu = self.mg.factor(dtau)
            self.max_nnz = max(self.max_nnz, self.lu.nnz)
        except RuntimeError:  # a singular block or coarse matrix: the step is rejected
            self.lu = None
        self.dtau = dtau
        self.factorisations += 1

    def solve(self, x, r, dtau):
        if self.stale and not self.fresh:
            self.refresh(x, r, dtau)
        self.stale = False
        if self.fresh and dtau != self.dtau:
            self._factor(dtau)
        elif (self.refactor > 1.0 and self.mg is not None
              and max(dtau / self.dtau, self.dtau / dtau) > self.refactor):
            self._factor(dtau)
        if self.lu is None:
            return None
        matvec = step_action(self.prob, self.mass, x, dtau)
        dx, res, its = right_gmres(matvec, self.lu, r, self.rtol, self.max_krylov)
        self.krylov_iterations += its
        self.stale = its > self.rebuild_after
        if dx is None or not res <= self.accept:
            return None
        self.solves += 1
        return dx


def auto_linear(prob, mass):
    """``linear = "auto"``: the sparse LU (its back-end by the matrix size,
    :func:`fvsolver.solvers.direct.resolve`) where its estimated memory fits in what the
    machine has, else the Newton-multigrid (a FullProblem or HalfProblem whose grid
    coarsens at least twice), which needs less (linear in N) and is about as fast on the
    largest grids: docs/performance.md (PARDISO against it at 512x128: 45 s against 45.5 s,
    1.9 against 1.65 GB; 1024x256: 296 s against 233 s, 7.9 against 6.05 GB, but at Fr = 1
    the multigrid took 13 pseudo-time steps and 813 s there)."""
    from fvsolver.solvers import memory

    whole = getattr(prob, "full", prob)
    if (isinstance(prob, (FullProblem, HalfProblem))
            and not memory.lu_fits(whole.ny, whole.nsigma, prob is not whole)
            and coarsens(prob, 2)):
        return NewtonMultigridLinear(prob, mass)
    return Linear(prob, mass, backend="auto")


def solve_multigrid(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                    dtau0: float = 1.0, callback=None, cycle: dict | None = None, **kw):
    """Steady state of ``prob`` from ``x0`` by pseudo-time / Newton-Krylov steps with the
    rediscretised multigrid preconditioner. Returns (FullSolution, NewtonMultigridLinear);
    raises SolverError as ``pseudo_time`` does."""
    t0 = time.perf_counter()
    sol, lin = pseudo_time_with(NewtonMultigridLinear, cycle, prob, x0, tol=tol, max_iter=max_iter,
                                dtau0=dtau0, callback=callback, **kw)
    sol.wall_time_s = time.perf_counter() - t0
    return sol, lin
