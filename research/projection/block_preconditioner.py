"""Block-triangular (LSC-type) preconditioner of the coupled Newton-Krylov step
(docs/projection.md, section 4).

The step matrix A = M/dtau - dR/dx of :class:`fvsolver.solvers.full.FullProblem` is
permuted into a velocity-like and a pressure-like part,

    A = [[F, G], [D, E]],   velocity  V = (u, v, w, p_top),   rows x-, y-, z-momentum,
                            pressure  Q = (p below the top row, s),   rows continuity,

with the contact lines (y_l, y_r) and their two rows bordered off (a rank-2 correction,
exact). The top row of p is paired with the top half-cell z-momentum row (the surface
condition p = 0 half a cell above it), so that the continuity rows do not depend on any
pressure: E holds only metric terms (the surface moves the grid) and the flux constraint's
d/ds. The preconditioner is the block upper-triangular inverse

    [[F, G], [0, S]]^-1,   S^-1 ~ -P^-1 (D Q F Q G) P^-1,   P = D Q G,   Q = diag(F)^-1

(scaled least-squares commutator, Elman et al. 2006). F and P are solved approximately by
semi-coarsening multigrid (column-block smoothing, Galerkin coarsening in xi) or, for the
diagnostics, exactly.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from surface_coarse import SurfaceCoarse  # research/projection/, beside this file

from fvsolver.solvers.full.column_multigrid import Level, MultigridLinear, SemiCoarsening, interp_1d
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stepping import pseudo_time


# ---- layout ---------------------------------------------------------------------------------
def split(n: int, ny: int):
    """Index sets of the permutation: (V, Q, momentum rows, continuity rows, border unknowns,
    border rows) in FullProblem's ordering."""
    nu, nv, nw = n * ny, n * (ny - 1), (n - 1) * ny
    op = nu + nv + nw
    os_ = op + n * ny
    size = os_ + ny + 2
    pk = np.repeat(np.arange(n), ny)
    pidx = op + np.arange(n * ny)
    V = np.concatenate([np.arange(op), pidx[pk == n - 1]])
    Q = np.concatenate([pidx[pk < n - 1], np.arange(os_, os_ + ny)])
    rc = nu + nv + n * ny
    return (V, Q, np.arange(rc), np.arange(rc, size - 2), np.array([size - 2, size - 1]),
            np.array([size - 2, size - 1]))


def _fields_v(n):
    """Fields of the velocity block, in order: (kind, rows in sigma)."""
    return [("c", n), ("f", n), ("c", n)]  # u; v; w with p_top as its top row


def _fields_q(n):
    return [("c", n)]  # p below the top row, with s as its top row


def _layout(fields, ny, ng=0):
    """Column (xi index) of every entry of a field list; faces j+1/2 go to column j+1; the
    ``ng`` global entries at the end: -1."""
    out = [np.full(ng, -1)]
    for kind, nk in fields:
        if kind == "c":
            out.append(np.tile(np.arange(ny), nk))
        else:
            out.append(np.tile(np.arange(1, ny), nk))
    return np.concatenate(out[1:] + out[:1])


def _prolong(fields, nyc, ng=0):
    eye = sp.identity
    blocks = [sp.kron(eye(nk), interp_1d(nyc, kind == "f")) for kind, nk in fields]
    if ng:
        blocks.append(eye(ng))
    return sp.block_diag(blocks, format="csr")


# ---- semi-coarsening multigrid for one block ----------------------------------------------
class SemiMG(SemiCoarsening):
    """Multigrid for a block whose unknowns and rows are the fields ``fields`` (same layout
    for both): column-block smoothing (``colours`` groups, j mod colours, multiplicative)
    and Galerkin semi-coarsening in xi, R = P^T, down to ``min_ny`` columns (sparse LU).
    ``keep``: fields whose first row (k = 0, j = 0; the flux constraint) is restricted to
    itself only. ``ng`` global unknowns and rows at the end (the contact lines) are carried
    to every level unchanged (identity transfer) and smoothed as one more block, last."""

    def __init__(self, A, fields, ny, colours=4, pre=1, post=1, cycle="V", min_ny=4,
                 keep=(), ng=0):
        self.pre, self.post, self.gamma = pre, post, (2 if cycle == "W" else 1)
        self.levels = []
        A = sp.csr_matrix(A)
        while True:
            lev = Level(A, [])
            self.levels.append(lev)
            if ny % 2 or ny // 2 < min_ny:
                lev.lu = spla.splu(A.tocsc())
                break
            col = _layout(fields, ny, ng)
            coo = A.tocoo()
            same = col[coo.row] == col[coo.col]
            bd = sp.csr_matrix((coo.data[same], (coo.row[same], coo.col[same])), shape=A.shape)
            for c in range(colours):
                idx = np.nonzero((col % colours == c) & (col >= 0))[0]
                lev.groups.append((idx, idx, spla.splu(bd[idx][:, idx].tocsc()), A[idx]))
            if ng:
                idx = np.nonzero(col < 0)[0]
                lev.groups.append((idx, idx, spla.splu(bd[idx][:, idx].tocsc()), A[idx]))
            P = _prolong(fields, ny // 2, ng)
            R = P.T.tolil()
            for fi in keep:
                r = sum(nk * (ny if kind == "c" else ny - 1) for kind, nk in fields[:fi])
                rc = sum(nk * (ny // 2 if kind == "c" else ny // 2 - 1)
                         for kind, nk in fields[:fi])
                R[:, r] = 0.0
                R[rc, :] = 0.0
                R[rc, r] = 1.0
            lev.P, lev.R = P, R.tocsr()
            A = (lev.R @ A @ P).tocsr()
            ny //= 2


# ---- the preconditioner of the whole step matrix -------------------------------------------
class BlockPreconditioner:
    """An approximate inverse of the step matrix A (FullProblem ordering) of an n x ny grid.

    The contact lines and their rows are bordered off: with the permuted bulk A0 (unknowns
    V, Q; rows momentum, continuity), the border columns B = A[bulk, (y_l, y_r)], rows
    C = A[edges, bulk] and corner Dd, the step is the block LU
    x_b = Sb^-1 (r_b - C M0 r_0), x_0 = M0 r_0 - (M0 B) x_b, Sb = Dd - C (M0 B), with M0 ~ A0^-1
    (exact for the border when M0 is exact). ``kind``:

    - ``"coupled"`` (default): M0 = one V-cycle of :class:`SemiMG` on all of A0 (column
      blocks of every field of a column together: the local projection of the column).
    - ``"lsc"``: M0 = block upper-triangular [[F, G], [0, S]]^-1 with the scaled LSC Schur
      complement, F and P = D diag(F)^-1 G each by one V-cycle of :class:`SemiMG`.
    - ``"simple"``: the same with S ~ E - D diag(F)^-1 G (SIMPLE), one V-cycle.
    - ``"lsc-exact"``, ``"simple-exact"``: the same with F and P (or S) factorised (LU):
      the quality of the Schur approximation alone (diagnostics, not O(N)).
    """

    def __init__(self, A, n, ny, kind="coupled", colours=6, pre=1, post=1, coarse=None):
        A = sp.csr_matrix(A)
        self.kind = kind
        V, Q, Mr, Cr, bu, br = split(n, ny)
        if kind == "global":  # the contact lines inside the hierarchy, no border
            self.pc, self.pr = np.concatenate([V, Q, bu]), np.concatenate([Mr, Cr, br])
            self.m0 = SemiMG(A[self.pr][:, self.pc], _fields_v(n) + _fields_q(n), ny, keep=(3,),
                             ng=2, colours=colours, pre=pre, post=post)
            self.parts, self.Y, self.bu = [self.m0], np.zeros((0, 0)), np.zeros(0, dtype=int)
            return
        self.pc, self.pr = np.concatenate([V, Q]), np.concatenate([Mr, Cr])
        self.bu, self.br = bu, br
        self.nV = V.size
        A0 = A[self.pr][:, self.pc].tocsr()
        mg = dict(colours=colours, pre=pre, post=post)
        self.parts = []
        if kind == "exact":
            self.m0 = spla.splu(A0.tocsc()).solve
        elif kind == "coupled":
            m = SemiMG(A0, _fields_v(n) + _fields_q(n), ny, keep=(3,), **mg)
            self.parts.append(m)
            self.m0 = m
        else:
            nV = self.nV
            F, G = A0[:nV, :nV].tocsr(), A0[:nV, nV:].tocsr()
            D, E = A0[nV:, :nV].tocsr(), A0[nV:, nV:].tocsr()
            Qd = sp.diags(1.0 / F.diagonal())
            exact = kind.endswith("-exact")
            if exact:
                fsolve = spla.splu(F.tocsc()).solve
            else:
                fm = SemiMG(F, _fields_v(n), ny, **mg)
                self.parts.append(fm)
                fsolve = fm
            if kind.startswith("lsc"):
                P = (D @ Qd @ G).tocsr()
                mid = (D @ Qd @ F @ Qd @ G).tocsr()
                if exact:
                    psolve = spla.splu(P.tocsc()).solve
                else:
                    pm = SemiMG(P, _fields_q(n), ny, keep=(0,), **mg)
                    self.parts.append(pm)
                    psolve = pm

                def ssolve(rc):
                    return -psolve(mid @ psolve(rc))
            elif kind.startswith("simple"):
                S = (E - D @ Qd @ G).tocsr()
                if exact:
                    ssolve = spla.splu(S.tocsc()).solve
                else:
                    sm = SemiMG(S, _fields_q(n), ny, keep=(0,), **mg)
                    self.parts.append(sm)
                    ssolve = sm
            else:
                raise ValueError(f"unknown kind {kind!r}")

            def m0(r):
                dq = ssolve(r[nV:])
                du = fsolve(r[:nV] - G @ dq)
                return np.concatenate([du, dq])

            self.m0 = m0
        if coarse is not None:
            self.m0 = self._with_coarse(A0, n, ny, dict(coarse), mg)
        B = A[self.pr][:, bu].toarray()
        self.C = A[br][:, self.pc].tocsr()
        self.Y = np.column_stack([self.m0(B[:, i]) for i in range(B.shape[1])])
        self.Sb = A[br][:, bu].toarray() - self.C @ self.Y
        if not np.all(np.isfinite(self.Sb)) or np.linalg.cond(self.Sb) > 1e14:
            raise RuntimeError("singular contact-line block")

    def _with_coarse(self, A0, n, ny, opts, mg):
        """The surface coarse space of surface_coarse.py around m0. Its F-solves: LU
        (``response="exact"``) or ``cycles`` iterations of GMRES with a SemiMG V-cycle;
        ``prolong``: ``"exact"`` (the LU), ``"mg"`` (``prolong_cycles`` stationary SemiMG
        V-cycles on F, a fixed linear operator) or None (Phi stored)."""
        nV = self.nV
        F = A0[:nV, :nV].tocsr()
        response, cycles = opts.pop("response", "mg"), opts.pop("cycles", 20)
        prolong, pc = opts.pop("prolong", "mg"), opts.pop("prolong_cycles", 1)
        lu = spla.splu(F.tocsc()).solve if "exact" in (response, prolong) else None
        fm = SemiMG(F, _fields_v(n), ny, **mg) if "mg" in (response, prolong) else None
        if response == "exact":
            fsolve = lu
        else:
            op = spla.LinearOperator(F.shape, matvec=fm)

            def fsolve(b):
                x, _ = spla.gmres(F, b, M=op, rtol=1e-10, atol=0.0, restart=cycles,
                                  maxiter=1)
                return x

        def stationary(b):
            x = fm(b)
            for _ in range(pc - 1):
                x = x + fm(b - F @ x)
            return x

        opts["prolong"] = {"exact": lu, "mg": stationary, None: None}[prolong]
        sc = SurfaceCoarse(A0, nV, n, ny, self.m0, fsolve, **opts)
        self.parts.append(sc)
        return sc

    @property
    def nnz(self) -> int:
        """Stored entries of the hierarchies (matrices, transfer-free) and factors."""
        return sum(p.nnz for p in self.parts) + self.Y.size

    def __call__(self, r):
        r = np.asarray(r, dtype=float)
        if self.kind == "global":
            x = np.empty_like(r)
            x[self.pc] = self.m0(r[self.pr])
            return x
        z0 = self.m0(r[self.pr])
        xb = np.linalg.solve(self.Sb, r[self.br] - self.C @ z0)
        x = np.empty_like(r)
        x[self.pc] = z0 - self.Y @ xb
        x[self.bu] = xb
        return x


class BlockLinear(MultigridLinear):
    """Drop-in for ``fvsolver.solvers.full.linear.Linear`` (``refresh``, ``solve``, ``lu``,
    ``fresh``, counters): GMRES(``max_krylov``) on the exact (finite-difference) Jacobian
    action, preconditioned by :class:`BlockPreconditioner` of kind ``kind`` built from the
    coloured Jacobian; ``pseudo_time(..., linear=BlockLinear)``. The fixed point is the
    coupled one by construction: only the preconditioner differs from the LU path."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 60,
                 rtol: float = 1e-4, accept: float = 0.1, kind: str = "coupled",
                 colours: int = 6, pre: int = 1, post: int = 1, coarse: dict | None = None):
        super().__init__(prob, mass, max_krylov=max_krylov, rtol=rtol, accept=accept)
        self.block = dict(kind=kind, colours=colours, pre=pre, post=post, coarse=coarse)

    def _factor(self, dtau):
        a = (sp.diags(self.mass / dtau) - self.jac).tocsr()
        try:
            self.lu = BlockPreconditioner(a, self.prob.nsigma, self.prob.ny, **self.block)
            self.max_nnz = max(self.max_nnz, self.lu.nnz)
        except RuntimeError:  # a singular block or coarse matrix: the step is rejected
            self.lu = None
        self.dtau = dtau
        self.factorisations += 1


def solve_block(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                dtau0: float = 1.0, callback=None, linear_options: dict | None = None, **kw):
    """Steady state of ``prob`` from ``x0`` by ``pseudo_time`` with :class:`BlockLinear`.
    Returns (FullSolution, BlockLinear); raises SolverError as ``pseudo_time`` does."""
    made = []

    def factory(p, mass):
        lin = BlockLinear(p, mass, **(linear_options or {}))
        made.append(lin)
        return lin

    sol = pseudo_time(prob, x0, tol=tol, max_iter=max_iter, dtau0=dtau0, callback=callback,
                      linear=factory, **kw)
    return sol, made[0]


def krylov_iterations(A, b, M, tol=1e-8, maxit=300):
    """Right-preconditioned GMRES (no restart) on the matrix A with the preconditioner M:
    (iterations to |b - A x| <= tol |b| by the Arnoldi estimate, true relative residual of the
    returned x). The true residual is returned because an ill-conditioned preconditioner makes
    the estimate (and scipy's preconditioned-residual criterion) optimistic."""
    n, beta = b.size, float(np.linalg.norm(b))
    Vs = np.zeros((maxit + 1, n))
    H = np.zeros((maxit + 1, maxit))
    Vs[0] = b / beta
    for k in range(maxit):
        w = A @ M(Vs[k])
        for _ in range(2):  # Gram-Schmidt twice
            c = Vs[: k + 1] @ w
            H[: k + 1, k] += c
            w = w - Vs[: k + 1].T @ c
        H[k + 1, k] = np.linalg.norm(w)
        e = np.zeros(k + 2)
        e[0] = beta
        y = np.linalg.lstsq(H[: k + 2, : k + 1], e, rcond=None)[0]
        est = np.linalg.norm(H[: k + 2, : k + 1] @ y - e) / beta
        if est <= tol or H[k + 1, k] == 0.0 or k == maxit - 1:
            x = M(Vs[: k + 1].T @ y)
            return k + 1, float(np.linalg.norm(A @ x - b) / beta)
        Vs[k + 1] = w / H[k + 1, k]
