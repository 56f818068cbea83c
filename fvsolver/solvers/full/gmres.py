"""The Newton-multigrid's Krylov pieces (:mod:`fvsolver.solvers.full.newton_multigrid`):
right-preconditioned GMRES stopped on its true residual, and the step matrix's action by a
central difference of residuals."""

from __future__ import annotations

import numpy as np


def step_action(prob, mass: np.ndarray, x: np.ndarray, dtau: float, central: bool = True):
    """v -> (M/dtau - dR/dx) v at x: the Jacobian action by a difference of residuals along v
    whose step moves no unknown by more than ``1e-6`` (central) or ``1e-7`` (forward) of its
    scale (``prob.scales``, as the coloured Jacobian's steps). Scaled: a step
    1e-7 (1 + |x|) / |v| moved the contact lines and the thin edge columns so far at 256x64
    that GMRES converged on a wrong operator (assembled residual 39). Central (the default,
    two residuals per product): the forward difference is wrong by ~5e-5 relative in the edge
    columns, where the regularised stress is strongly nonlinear, and GMRES's steps then missed
    their 1e-4 by 2e-3 to 6e-3, which cost extra pseudo-time steps (10 against 5 at 512x128;
    docs/projection.md section 6)."""
    scale = prob.scales(x)
    r0 = None if central else prob.residual(x)

    def matvec(v):
        big = max(float(np.max(np.abs(v) / scale)), 1e-300)
        if central:
            h = 1e-6 / big
            return mass * v / dtau - (prob.residual(x + h * v) - prob.residual(x - h * v)) / (
                2 * h)
        h = 1e-7 / big
        return mass * v / dtau - (prob.residual(x + h * v) - r0) / h

    return matvec


def right_gmres(matvec, precondition, b, rtol: float, maxit: int):
    """(x, relative residual, iterations): right-preconditioned GMRES without restart for
    matvec(x) = b from x = 0, stopped when the residual, which right preconditioning
    minimises (not a preconditioned estimate: scipy's gmres stops on the latter, which a
    badly scaled cycle makes small while the true residual is not), is below rtol |b|;
    x is None when the iteration produced non-finite values."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros_like(b), 0.0, 0
    V, Z = [b / beta], []
    H = np.zeros((maxit + 1, maxit))
    res, y, k = 1.0, None, 0
    for k in range(maxit):
        z = precondition(V[k])
        w = matvec(z)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(w))):
            return None, np.inf, k + 1
        Z.append(z)
        for _ in range(2):  # modified Gram-Schmidt, twice
            for i in range(k + 1):
                c = V[i] @ w
                H[i, k] += c
                w = w - c * V[i]
        H[k + 1, k] = np.linalg.norm(w)
        e1 = np.zeros(k + 2)
        e1[0] = beta
        y = np.linalg.lstsq(H[: k + 2, : k + 1], e1, rcond=None)[0]
        res = float(np.linalg.norm(H[: k + 2, : k + 1] @ y - e1)) / beta
        if res <= rtol or H[k + 1, k] <= 1e-14 * beta:
            break
        V.append(w / H[k + 1, k])
    return np.array(Z).T @ y, res, k + 1
