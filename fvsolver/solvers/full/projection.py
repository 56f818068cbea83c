"""method = "projection": the pseudo-time pressure-correction scheme (docs/projection.md,
"The scheme of issue 17").

The discrete equations are :class:`fvsolver.solvers.full.FullProblem`'s residual, unchanged;
the pseudo-time step (M/dtau - dR/dx) dx = R and its globalisation are
:func:`fvsolver.solvers.full.pseudo_time`'s. One sweep of the scheme, applied to a right-hand
side r of the step equation A dx = r (A = M/dtau - dR/dx from the coloured Jacobian), is, in
residual-correction form (z = 0, then z += piece(r - A z) for each piece):

1. **momentum predictor**: per column and field, the sigma-line blocks dR_x/du, dR_y/dv,
   dR_z/dw of A (M/dtau, a local pseudo-time step, on their diagonal): one banded solve per
   column and field (:class:`LinePredictor`);
2. **free surface and contact lines** (the barotropic mode): the depth-integrated continuity
   of every column, the flux constraint and the kinematic contact-line rows, as a banded
   1-D problem for s(y) bordered by the constraint and the two contact lines, solved
   directly (:mod:`fvsolver.solvers.full.projection_surface`); then the predictor again;
3. **pressure correction**: D K G phi = residual of continuity, K = 1/diag(predictor), by one
   W-cycle of the numba pressure multigrid (:mod:`fvsolver.solvers.full.pressure_multigrid`,
   kappa = K on the lattice; the rheology's p-dependence lagged); then the predictor again.

As a stationary iteration this SIMPLE-type sweep diverges (measured, docs/projection.md);
it is used as the preconditioner of GMRES on the exact (finite-difference) Jacobian action
(:class:`ProjectionLinear`), so the fixed point is the coupled solution by construction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers.full.linear import PreconditionedKrylov
from fvsolver.solvers.full.pressure_multigrid import PoissonMultigrid
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.projection_surface import SurfaceSolve
from fvsolver.solvers.full.stepping import pseudo_time_with


def velocity_layout(prob: FullProblem):
    """(unknowns, rows, field id, column id) of the velocity unknowns u, v, w and their
    momentum rows x, y, z, ordered field by field and, within a field, column by column
    (k fastest): each line block is contiguous. The z-line of a column is closed by its top
    half-cell row and the unknown it holds, p_top (the surface condition)."""
    n, ny = prob.nsigma, prob.ny
    rs = prob.row_slices()
    cols, rows, fid, jid = [], [], [], []
    for f, (name, rname, nk, nj) in enumerate((("u", "x", n, ny), ("v", "y", n, ny - 1),
                                               ("w", "z", n - 1, ny))):
        k, j = np.meshgrid(np.arange(nk), np.arange(nj), indexing="xy")  # j-major, k fastest
        k, j = k.ravel(), j.ravel()
        col = prob.offsets[name][0] + k * nj + j
        row = rs[rname].start + k * nj + j
        if name == "w":  # the top half cell's z-row holds p_top: it closes the w-line
            k1, j1 = np.meshgrid(np.arange(n), np.arange(nj), indexing="xy")
            k1, j1 = k1.ravel(), j1.ravel()
            col = np.where(k1 < n - 1, prob.offsets["w"][0] + np.minimum(k1, n - 2) * nj + j1,
                           prob.offsets["p"][0] + (n - 1) * nj + j1)
            row = rs["z"].start + k1 * nj + j1
            k, j = k1, j1
        cols.append(col)
        rows.append(row)
        fid.append(np.full(k.size, f))
        jid.append(j)
    return (np.concatenate(cols), np.concatenate(rows), np.concatenate(fid),
            np.concatenate(jid))


class LinePredictor:
    """The momentum predictor: the sigma-line blocks of A (same field, same column), one
    banded LU (natural order: the blocks are contiguous and banded, so no fill outside the
    band), and K = 1/diag of them."""

    def __init__(self, prob: FullProblem, A: sp.csr_matrix):
        self.cols, self.rows, fid, jid = velocity_layout(prob)
        sub = A[self.rows][:, self.cols].tocoo()
        keep = (fid[sub.row] == fid[sub.col]) & (jid[sub.row] == jid[sub.col])
        m = self.cols.size
        F = sp.csc_matrix((sub.data[keep], (sub.row[keep], sub.col[keep])), shape=(m, m))
        self.diag = F.diagonal()
        self.lu = spla.splu(F, permc_spec="NATURAL")
        self.size = prob.size

    def solve(self, res_rows: np.ndarray) -> np.ndarray:
        """Fl^-1 on the velocity rows of a full-size residual; a full-size correction."""
        out = np.zeros(self.size)
        out[self.cols] = self.lu.solve(res_rows[self.rows])
        return out


def lattice_kappa(prob: FullProblem, diag: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """kappa on the (2n+1, 2ny+1) half-cell lattice: 1/diag of the v-lines on the xi-faces,
    of the w-lines on the sigma-faces (the top row's at the surface face), the other lattice
    points by the mean of their lattice neighbours (coarse levels subsample the lattice)."""
    n, ny = prob.nsigma, prob.ny
    kinv = np.zeros(prob.size)
    kinv[cols] = 1.0 / diag
    f = prob.unpack(kinv)
    kap = np.full((2 * n + 1, 2 * ny + 1), np.nan)
    kap[1:2 * n:2, 2:2 * ny - 1:2] = f["v"]
    kap[2:2 * n - 1:2, 1::2] = f["w"]
    kap[2 * n, 1::2] = f["w"][-1]
    kap[1:2 * n:2, 0] = f["v"][:, 0]
    kap[1:2 * n:2, -1] = f["v"][:, -1]
    kap[0, 1::2] = f["w"][0]
    for _ in range(2):  # centres from faces, then corners from centres and faces
        pad = np.pad(kap, 1, constant_values=np.nan)
        nb = np.stack([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]])
        cnt = np.sum(np.isfinite(nb), axis=0)
        mean = np.nansum(nb, axis=0) / np.maximum(cnt, 1)
        fill = np.isnan(kap) & (cnt > 0)
        kap[fill] = mean[fill]
    return np.abs(kap)


def lattice_surface(prob: FullProblem, x: np.ndarray):
    """(L, b_by (2, 2ny+1), S (2ny+1)) of the state x, as the full solver's lattice."""
    f = prob.unpack(x)
    b, by = prob.lattice_columns(f["yl"], f["yr"])
    s = f["s"]
    S = np.empty(2 * prob.ny + 1)
    S[1::2] = s
    S[2:-1:2] = 0.5 * (s[:-1] + s[1:])
    S[0], S[-1] = b[0], b[-1]
    return float(f["yr"] - f["yl"]), np.stack([b, by]), S


class ProjectionSweep:
    """One sweep of the scheme (module docstring) for the step matrix A at the state x: a
    linear operator r -> z ~ A^-1 r, O(N) per application."""

    def __init__(self, prob: FullProblem, x: np.ndarray, A, cycle: str = "W"):
        self.prob = prob
        self.A = sp.csr_matrix(A)
        self.pred = LinePredictor(prob, self.A)
        self.surface = SurfaceSolve(prob, x, self.A, self.pred)
        L, b_by, S = lattice_surface(prob, x)
        kap = lattice_kappa(prob, self.pred.diag, self.pred.cols)
        self.poisson = PoissonMultigrid(prob.nsigma, prob.ny, L, prob.epsilon, b_by, S, kap,
                                        cycle=cycle)
        self.p = slice(*prob.offsets["p"])
        self.c = prob.row_slices()["c"]

    def pressure(self, res: np.ndarray) -> np.ndarray:
        """The pressure correction from the continuity residual (row (0, 0), the constraint,
        replaced by minus the sum of the others: the sum of all continuity rows of A is zero
        identically)."""
        n, ny = self.prob.nsigma, self.prob.ny
        rc = res[self.c].reshape(n, ny).copy()
        rc[0, 0] = 0.0
        rc[0, 0] = -rc.sum()
        phi = self.poisson.cycle(np.zeros((n, ny)), rc)
        out = np.zeros(self.prob.size)
        out[self.p] = phi.ravel()
        return out

    def __call__(self, r: np.ndarray) -> np.ndarray:
        A = self.A
        r = np.asarray(r, dtype=float)
        z = self.pred.solve(r)
        z += self.surface.correction(r - A @ z)
        z += self.pred.solve(r - A @ z)
        z += self.pressure(r - A @ z)
        z += self.pred.solve(r - A @ z)
        return z


class ProjectionLinear(PreconditionedKrylov):
    """Drop-in for ``fvsolver.solvers.full.linear.Linear``: GMRES(``max_krylov``) on the
    exact Jacobian action, preconditioned by one :class:`ProjectionSweep` built from the
    coloured Jacobian; ``solve`` returns None when GMRES ends above ``accept`` (the caller
    refreshes, or cuts dtau)."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 300,
                 rtol: float = 1e-4, accept: float = 0.1, cycle: str = "W"):
        if not isinstance(prob, FullProblem):
            raise TypeError("the projection scheme needs a FullProblem (whole domain)")
        super().__init__(prob, mass, max_krylov=max_krylov, rtol=rtol, accept=accept)
        self.cycle = cycle
        self.solves = 0
        self.x = None

    def refresh(self, x, r, dtau):
        self.x = x.copy()
        super().refresh(x, r, dtau)

    def build(self, a):
        return ProjectionSweep(self.prob, self.x, a, cycle=self.cycle)


@dataclass
class ProjectionReport:
    iterations: int  # accepted pseudo-time steps (outer)
    inner_iterations: int  # GMRES iterations, all steps together (one sweep each)
    jacobians: int
    preconditioners: int  # sweeps built (line LUs, surface matrix, pressure hierarchy)
    residual_history: list = field(default_factory=list)  # max |R| after each step
    wall_time_s: float = 0.0


def solve_projection(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                     dtau0: float = 1.0, callback=None, options: dict | None = None, **kw):
    """Steady state of ``prob`` from ``x0`` by pseudo-time steps, each solved by GMRES with
    the projection sweep as preconditioner. Returns (FullSolution, ProjectionReport); raises
    SolverError as ``pseudo_time`` does."""
    t0 = time.perf_counter()
    sol, lin = pseudo_time_with(ProjectionLinear, options, prob, x0, tol=tol, max_iter=max_iter,
                                dtau0=dtau0, callback=callback, **kw)
    rep = ProjectionReport(iterations=sol.iterations, inner_iterations=lin.krylov_iterations,
                           jacobians=lin.jacobians, preconditioners=lin.factorisations,
                           residual_history=[h[2] for h in sol.history],
                           wall_time_s=time.perf_counter() - t0)
    return sol, rep
