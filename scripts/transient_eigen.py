"""The eigenvalues nearest zero of J v = mu M_eff v (M_eff the transient's physical mass) at
the reference scene's Fr = 4 steady state under area control (the asymptotic state's area),
three ways (docs/transient.md, "The eigenvalues at Fr = 4"):

- old: ARPACK's generalized shift-invert mode, eigs(J, M=M_eff, sigma=0), which assumes M
  symmetric positive semi-definite (what stability() did before);
- new: stability(..., mass=physical_mass), the standard problem of (J - sigma M)^-1 M, and
  the residuals |J v - mu M v| / |J v| of its eigenpairs;
- dense QZ (``dense``; 32 x 8 takes about a minute).

    PYTHONPATH=. python scripts/transient_eigen.py NY NSIGMA CLUSTERING dense|no
"""

import sys
import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from fvsolver.api import load_case
from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.solvers.full import FullProblem, solve_full
from fvsolver.solvers.full.stability import stability
from fvsolver.solvers.full.starts import initial_state
from fvsolver.solvers.full.transient_model import physical_mass

FR = 4.0


def show(mu, k=4):
    return np.array2string(np.asarray(mu)[:k], precision=5)


def main():
    ny, n, a = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    dense = sys.argv[4] == "dense"
    c = load_case("cases/parabola-29deg", {"grid.ny": ny, "grid.nsigma": n, "flow.froude": FR,
                                           "grid.clustering": a})
    args = (c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, n, ny)
    start = FullProblem(*args, clustering=a)
    x0 = initial_state(start, solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon,
                                               c.I_char))
    prob = FullProblem(*args, control="area", area=start.area_of(x0), clustering=a)
    t0 = time.time()
    xs = solve_full(c.channel, c.rheology, c.theta, c.epsilon, FR, ny=ny, nsigma=n,
                    I_char=c.I_char, control="area", area=prob.area, symmetry=False, tol=1e-11,
                    clustering=a).x
    f = prob.unpack(xs)
    print(f"steady ({time.time() - t0:.0f} s): width {f['yr'] - f['yl']:.7f}, flux "
          f"{prob.flux(xs):.5f}", flush=True)
    mass = physical_mass(prob, xs).tocsc()
    jac = prob.jacobian(xs).tocsc()
    old = spla.eigs(jac, k=6, M=mass, sigma=0.0, which="LM", return_eigenvectors=False,
                    tol=1e-10, maxiter=5000)
    print("old, generalized mode:", show(np.sort_complex(old)[::-1]), flush=True)
    lu = spla.splu(jac)
    op = spla.LinearOperator(jac.shape, matvec=lambda v: lu.solve(np.asarray(mass @ v)),
                             dtype=float)
    nu, vecs = spla.eigs(op, k=6, which="LM", tol=1e-12, maxiter=20000)
    mu = 1.0 / nu
    order = np.argsort(-mu.real)
    res = [np.linalg.norm(jac @ vecs[:, i] - mu[i] * (mass @ vecs[:, i]))
           / np.linalg.norm(jac @ vecs[:, i]) for i in order[:3]]
    print("new, stability():", show(stability(prob, xs, mass=mass)), "residuals",
          [f"{r:.1e}" for r in res], flush=True)
    if dense:
        t0 = time.time()
        w = sla.eigvals(jac.toarray(), mass.toarray())
        w = w[np.isfinite(w)]
        w = w[np.argsort(np.abs(w))][:12]
        print(f"dense QZ ({time.time() - t0:.0f} s):", show(w[np.argsort(-w.real)], 8))


if __name__ == "__main__":
    main()
