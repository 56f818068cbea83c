"""Stability of steady states and the sign of a determinant.

Stability (:func:`stability`) is that of the pseudo-time dynamics M x_tau = R(x) that
:func:`fvsolver.full.pseudo_time` integrates (implicit Euler: (M/dtau - J) dx = R): a
perturbation grows like exp(mu tau) with J v = mu M v, M = 1 on the momentum rows and 0 on
the constraint rows (continuity, top pressure rows, contact lines, flux), so infinite mu
belong to the constraints. Sign convention: a state is stable when every finite mu has
negative real part. The eigenvalues nearest zero are found by shift-invert (ARPACK on the
standard problem of (J - sigma M)^-1 M, sigma = 0) on the sparse whole-domain J, so
asymmetric modes count even when the branch is followed on the symmetric half. "Stable"
here means: the slow modes, the k eigenvalues nearest zero (those that cross zero at a
fold), all have Re mu < 0. The pencil is of index 2 (incompressibility): besides the
infinite eigenvalues its dense spectrum holds, at every Fr (0 included), a few large
eigenvalues |mu| ~ 1e4 with Re mu > 0 whose eigenvectors lie almost wholly in p, s and the
contact lines (|M v| ~ 1e-4 |v|), artefacts of the algebraic treatment of the surface
(docs/fold-study.md); implicit steps with large dtau damp them, and they are not counted.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.errors import SolverError
from fvsolver.solvers import direct
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem


def whole(prob, x):
    """(FullProblem, whole-domain state) of a FullProblem or HalfProblem state."""
    if isinstance(prob, HalfProblem):
        return prob.full, prob.expand(x)
    return prob, x


def lu_det_sign(lu) -> int:
    """Sign of det A from scipy's SuperLU of A (Pr A Pc = L U, L unit lower triangular)."""
    d = lu.U.diagonal()
    sign = int(np.prod(np.sign(d)))
    return sign * _parity(lu.perm_r) * _parity(lu.perm_c)


def _parity(perm: np.ndarray) -> int:
    seen = np.zeros(perm.size, dtype=bool)
    swaps = 0
    for i in range(perm.size):
        if seen[i]:
            continue
        j, length = i, 0
        while not seen[j]:
            seen[j] = True
            j = perm[j]
            length += 1
        swaps += length - 1
    return -1 if swaps % 2 else 1


def stability(prob, x, k: int = 6, sigma: float = 0.0, dense: bool = False,
              mass=None) -> np.ndarray:
    """Finite eigenvalues of J v = mu M v (J, M of the whole domain; M the pseudo-time mass
    matrix, or ``mass``, a sparse matrix: the physical one of the transient,
    :func:`fvsolver.solvers.full.transient_model.physical_mass`) by shift-invert Arnoldi:
    the k nearest ``sigma``, and the k nearest sigma + R to the right (R the radius of the
    first set), so that a growing mode beyond the k nearest decaying ones is seen; or all
    finite ones by dense QZ when ``dense``. Sorted by decreasing real part. Stable: all
    Re mu < 0."""
    full, xf = whole(prob, x) if isinstance(prob, (FullProblem, HalfProblem)) else (prob, x)
    jac = full.jacobian(xf).tocsc()
    given = mass is not None
    mass = full.mass() if mass is None else mass
    if dense:
        mu = sla.eigvals(jac.toarray(), mass.toarray() if given else np.diag(mass))
        mu = mu[np.isfinite(mu)]
    else:
        m = sp.csc_matrix(mass) if given else sp.diags(mass).tocsc()
        near = _shift_invert(jac, m, k, sigma)
        # a growing mode can sit further from zero than the k nearest decaying ones: look
        # again to the right, centred at the radius of the first search
        radius = float(np.max(np.abs(near - sigma)))
        right = _shift_invert(jac, m, k, sigma + radius)
        mu = np.concatenate([near, right[np.min(np.abs(right[:, None] - near[None, :]),
                                                axis=1) > 1e-8 * (1 + radius)]])
    return mu[np.argsort(-mu.real)]


def _shift_invert(jac, m, k, sigma):
    """The k eigenvalues of J v = mu M v nearest sigma: the standard eigenproblem of
    OP = (J - sigma M)^-1 M (eigenvalues 1/(mu - sigma)) by ARPACK, mu = sigma + 1/nu.

    Not ARPACK's generalized shift-invert mode (``eigs(J, M=M, sigma=...)``): that mode
    orthogonalises in the M inner product and needs M symmetric positive semi-definite. The
    pseudo-time mass is (diagonal, 0 or 1); the transient's physical mass is not symmetric
    (the grid-velocity terms and dR/domega Omega), and with it the generalized mode returned
    spurious eigenvalues (+1.2e-4 on 32 x 8 at Fr = 4 where dense QZ and this operator give
    -2.17e-3 +- 9.3e-4 i; docs/transient.md)."""
    shift = sigma
    for _ in range(3):  # exactly singular at the shift (a fold): move it slightly
        try:
            lu = direct.factorize(jac - shift * m, "superlu")
        except direct.SingularMatrix:
            shift = shift + 1e-6 * (1.0 + abs(shift))
            continue
        op = spla.LinearOperator(jac.shape, matvec=lambda v, lu=lu: lu.solve(np.asarray(m @ v)),
                                 dtype=float)
        nu = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-10,
                       maxiter=5000)
        return shift + 1.0 / nu
    raise SolverError("shift-invert eigensolver failed")
