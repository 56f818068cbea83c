"""Linear solves of the implicit pseudo-time steps: sparse LU (a back-end of
:mod:`fvsolver.solvers.direct`) and GMRES preconditioned by it."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers import direct
from fvsolver.solvers.full.problem import FullProblem


class Linear:
    """Linear solves for the implicit steps: a fresh Jacobian and its sparse LU (direct), or
    GMRES on the exact (finite-difference) Jacobian action, preconditioned by the last LU
    (Jacobian-free Newton-Krylov, Knoll & Keyes 2004). The LU is rebuilt only when GMRES
    ends above the relative residual ``accept`` after ``max_krylov`` iterations, or a step
    is rejected. ``backend``: the sparse direct back-end (:mod:`fvsolver.solvers.direct`:
    "auto", "superlu", "pardiso")."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 30,
                 rtol: float = 1e-4, accept: float = 0.1, backend: str = "auto"):
        self.prob, self.mass, self.backend = prob, mass, backend
        self.max_krylov, self.rtol, self.accept = max_krylov, rtol, accept
        self.jac = self.lu = None
        self.dtau = None
        self.fresh = False
        self.factorisations = self.jacobians = self.krylov_iterations = 0

    def refresh(self, x, r, dtau):
        self.jac = self.prob.jacobian(x, r)
        self.jacobians += 1
        self.fresh = True
        self._factor(dtau)

    def _factor(self, dtau):
        a = (sp.diags(self.mass / dtau) - self.jac).tocsc()
        try:
            # PARDISO keeps the previous analysis for a matrix of the same pattern
            self.lu = direct.factorize(a, self.backend, reuse=self.lu)
        except direct.SingularMatrix:  # exactly singular at this dtau: the step is rejected
            self.lu = None
        self.dtau = dtau
        self.factorisations += 1

    def solve(self, x, r, dtau):
        """The step dx of (M/dtau - dR/dx) dx = R; None when GMRES does not converge."""
        if self.fresh:
            if dtau != self.dtau:
                self._factor(dtau)
            return None if self.lu is None else self.lu.solve(r)
        if self.lu is None:
            return None
        lu = self.lu
        dx, its = jfnk_step(self.prob, self.mass, x, r, dtau,
                            lambda v: lu.solve(v, check=False), self.rtol, self.max_krylov,
                            self.accept)
        self.krylov_iterations += its
        return dx


def jfnk_step(prob, mass, x, r, dtau, precondition, rtol: float, restart: int,
              accept: float):
    """(dx, GMRES iterations): one GMRES(``restart``) cycle for (M/dtau - dR/dx) dx = R on
    the exact Jacobian action (a finite difference of R along the vector), preconditioned by
    ``precondition(v)``; dx is None when it is not finite, or when GMRES ends above the
    relative residual ``accept`` (checked with the true residual)."""
    scale = prob.scales(x)

    def matvec(v):
        # a forward difference along v whose step moves no unknown by more than 1e-7 of its
        # scale, as the coloured Jacobian's steps (FullProblem.scales): the global step
        # 1e-7 (1 + |x|) / |v| moved the thin clustered edge columns so far that the action
        # was wrong there (docs/robustness.md)
        big = float(np.max(np.abs(v) / scale))
        if big == 0.0:
            return np.zeros_like(v)
        h = 1e-7 / big
        return mass * v / dtau - (prob.residual(x + h * v) - r) / h

    count = [0]

    def counter(_):
        count[0] += 1

    op = spla.LinearOperator((prob.size, prob.size), matvec=matvec)
    pre = spla.LinearOperator((prob.size, prob.size), matvec=precondition)
    dx, info = spla.gmres(op, r, M=pre, rtol=rtol, atol=0.0, restart=restart, maxiter=1,
                          callback=counter, callback_type="pr_norm")
    if not np.all(np.isfinite(dx)):
        return None, count[0]
    if info != 0:  # not converged: still a usable inexact Newton step if it got close
        res = np.linalg.norm(op.matvec(dx) - r) / max(np.linalg.norm(r), 1e-300)
        if not res <= accept:
            return None, count[0]
    return dx, count[0]


class PreconditionedKrylov(Linear):
    """A :class:`Linear` whose every implicit step is GMRES on the exact Jacobian action
    (:func:`jfnk_step`), preconditioned by ``self.lu``, the callable that the subclass's
    ``build(a)`` makes from the step matrix a = M/dtau - J (a RuntimeError there: singular,
    the step is rejected); used by the column multigrid and the pressure-correction sweep."""

    def build(self, a: sp.csr_matrix):
        raise NotImplementedError

    def _factor(self, dtau):
        a = (sp.diags(self.mass / dtau) - self.jac).tocsr()
        try:
            self.lu = self.build(a)
        except RuntimeError:  # a singular block, line or coarse matrix: the step is rejected
            self.lu = None
        self.dtau = dtau
        self.factorisations += 1

    def solve(self, x, r, dtau):
        if self.fresh and dtau != self.dtau:
            self._factor(dtau)
        if self.lu is None:
            return None
        dx, its = jfnk_step(self.prob, self.mass, x, r, dtau, self.lu, self.rtol,
                            self.max_krylov, self.accept)
        self.krylov_iterations += its
        self.solves += 1
        return dx
