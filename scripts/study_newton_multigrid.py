"""Two-grid (and multigrid) contraction factors of the rediscretised Newton-multigrid cycle on
the pseudo-time step matrix of the reference scene (docs/projection.md, section 6).

PYTHONPATH=. python scripts/study_newton_multigrid.py --grids 16x4,32x8,64x16,128x32
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.io.case import load_case
from fvsolver.solvers.full import FullProblem, initial_state, pseudo_time
from fvsolver.solvers.full.newton_multigrid import NewtonMultigrid, contraction

CASE = Path(__file__).resolve().parents[1] / "cases" / "parabola-29deg"


def converged(ny, n, case="parabola-29deg", start="converged"):
    c = load_case(CASE.parent / case)
    asym = solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon, c.I_char)
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, c.froude, c.I_char, n, ny)
    x0 = initial_state(prob, asym)
    if start == "asymptotic":
        return prob, x0
    return prob, pseudo_time(prob, x0, tol=1e-10, max_iter=100).x


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grids", default="16x4,32x8,64x16")
    ap.add_argument("--dtau", default="1,1e12")
    ap.add_argument("--variants", default="two-full,two-y,two-galerkin-full")
    ap.add_argument("--cycles", type=int, default=40)
    ap.add_argument("--case", default="parabola-29deg")
    ap.add_argument("--start", default="converged", choices=["converged", "asymptotic"],
                    help="the state the step matrices are linearised at")
    ap.add_argument("--krylov", action="store_true",
                    help="GMRES iterations (right-preconditioned, to 1e-8) instead of factors")
    a = ap.parse_args()
    variants = {
        "two-full": dict(levels=2, coarsening="full"),
        "two-y": dict(levels=2, coarsening="y"),
        "two-galerkin-full": dict(levels=2, coarsening="full", coarse="galerkin"),
        "two-galerkin-y": dict(levels=2, coarsening="y", coarse="galerkin"),
        "two-full-2sweeps": dict(levels=2, coarsening="full", pre=2, post=2),
        "two-full-8col": dict(levels=2, coarsening="full", colours=8),
        "V-full": dict(coarsening="full"),
        "W-full": dict(coarsening="full", gamma=2),
        "smoother": dict(levels=2),
        "two-full-vanka": dict(levels=2, coarsening="full", smoother="vanka"),
        "V-full-vanka": dict(coarsening="full", smoother="vanka"),
        "V-full-geo": dict(coarsening="full", geometry=True),
        "two-full-geo": dict(levels=2, coarsening="full", geometry=True),
    }
    print("| grid | dtau | variant | factors (cycles 1-3) | geometric mean factor, second "
          "half of the cycles |")
    print("| --- | --- | --- | --- | --- |")
    for gtxt in a.grids.split(","):
        ny, n = map(int, gtxt.split("x"))
        prob, x = converged(ny, n, a.case, a.start)
        jac = prob.jacobian(x)
        for dt in map(float, a.dtau.split(",")):
            for v in a.variants.split(","):
                mg = NewtonMultigrid(prob, x, jac=jac, **variants[v]).factor(dt)
                if v == "smoother":  # no coarse correction: the column-block sweeps alone
                    mg.grids[0].P = 0.0 * mg.grids[0].P
                if a.krylov:
                    its, res = gmres_count(A_true(prob, jac, dt), mg)
                    print(f"| {gtxt} | {dt:g} | {v} | {its} | {res:.1e} |", flush=True)
                    continue
                f = contraction(mg, cycles=a.cycles)
                tail = float(np.exp(np.mean(np.log(f[len(f) // 2:]))))
                print(f"| {gtxt} | {dt:g} | {v} | {', '.join(f'{q:.3g}' for q in f[:3])} | "
                      f"{tail:.3g} |", flush=True)


def A_true(prob, jac, dt):
    """The finest step matrix with the whole Jacobian (the cycle's own may leave terms out)."""
    import scipy.sparse as sp

    return (sp.diags(prob.mass() / dt) - jac).tocsr()


def gmres_count(A, pre, tol=1e-8, maxit=150, seed=1):
    """Right-preconditioned GMRES without restart on A z = b (random b): iterations until
    the Arnoldi residual is below tol |b|, and the true relative residual then."""
    b = np.random.default_rng(seed).standard_normal(A.shape[0])
    beta = np.linalg.norm(b)
    V = [b / beta]
    Z = []
    H = np.zeros((maxit + 1, maxit))
    for k in range(maxit):
        z = pre(V[k])
        Z.append(z)
        w = A @ z
        for i in range(k + 1):  # modified Gram-Schmidt, twice
            H[i, k] = V[i] @ w
            w = w - H[i, k] * V[i]
        for i in range(k + 1):
            c = V[i] @ w
            H[i, k] += c
            w = w - c * V[i]
        H[k + 1, k] = np.linalg.norm(w)
        V.append(w / H[k + 1, k])
        e1 = np.zeros(k + 2)
        e1[0] = beta
        y = np.linalg.lstsq(H[: k + 2, : k + 1], e1, rcond=None)[0]
        est = np.linalg.norm(H[: k + 2, : k + 1] @ y - e1) / beta
        if est < tol:
            break
    x = np.array(Z).T @ y
    return k + 1, float(np.linalg.norm(A @ x - b) / beta)


if __name__ == "__main__":
    main()
