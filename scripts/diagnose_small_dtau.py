"""Why the Newton-multigrid cycle fails at small dtau (docs/projection.md, section 6): dense
linear algebra on the step matrix A = M/dtau - J of a small grid (16x4, 32x8).

PYTHONPATH=. python scripts/diagnose_small_dtau.py --grid 16x4 --start asymptotic

(1) condition numbers of the column blocks and of the coarsest matrix; (2) the restricted
fine mass R M P against the rediscretised coarse mass on smooth vectors; (3) the spectral
radius of one column-block Gauss-Seidel sweep (4 colours) and the eigenvalues of D^-1 A
(D: the column blocks, i.e. block Jacobi), as they are and with the continuity rows' direct
dependence on the geometry unknowns (s, yl, yr) removed from A (the flux/area constraint
row keeps its own); (4) the Schur complement on
the unknowns without mass (p, s, contact lines): its column blocks' smallest singular value
against the size of their coupling to the other columns.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fvsolver.solvers.full.newton_multigrid import NewtonMultigrid, columns_of


def block_jacobi(A, ucol, rcol):
    same = rcol[:, None] == ucol[None, :]
    return np.linalg.eigvals(np.linalg.solve(np.where(same, A, 0.0), A))


def gs_radius(A, ucol, rcol, colours=4):
    """Spectral radius of one forward sweep of the column-block Gauss-Seidel smoother."""
    same = rcol[:, None] == ucol[None, :]
    E = np.eye(A.shape[0])
    for c in range(colours):
        r, k = rcol % colours == c, ucol % colours == c
        B = np.where(same, A, 0.0)[np.ix_(r, k)]
        E[k] -= np.linalg.solve(B, A[r] @ E)
    return float(np.max(np.abs(np.linalg.eigvals(E))))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", default="16x4")
    ap.add_argument("--start", default="asymptotic", choices=["converged", "asymptotic"])
    ap.add_argument("--dtau", default="1,1e-2,1e-4,1e-6")
    a = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from study_newton_multigrid import converged

    ny, n = map(int, a.grid.split("x"))
    prob, x = converged(ny, n, start=a.start)
    J = prob.jacobian(x).toarray()
    m, N = prob.mass(), prob.size
    ucol, rcol = columns_of(n, ny)
    geo = np.zeros(N, bool)
    geo[prob.offsets["s"][0]:prob.offsets["yr"][1]] = True
    crow = np.zeros(N, bool)
    crow[prob.row_slices()["c"]] = True
    crow[prob.row_slices()["c"].start] = False  # the flux/area constraint keeps its d/ds
    vel = np.zeros(N, bool)
    vel[prob.offsets["u"][0]:prob.offsets["w"][1]] = True
    mom, ps = m > 0, ~vel
    Jng = np.where(crow[:, None] & geo[None, :], 0.0, J)
    print(f"{a.grid}, {a.start} state, N = {N}")
    for dt in map(float, a.dtau.split(",")):
        mg = NewtonMultigrid(prob, x, jac=J, levels=2, geometry=True).factor(dt)
        f, c = mg.grids
        A = f.A.toarray()
        cb = [np.linalg.cond(A[np.ix_(rcol == j, ucol == j)]) for j in range(ny)]
        print(f"dtau {dt:g}: (1) cond A {np.linalg.cond(A):.2e}, column blocks "
              f"{min(cb):.2e}..{max(cb):.2e}, coarsest ({c.prob.ny}x{c.prob.nsigma}) "
              f"{np.linalg.cond(c.A.toarray()):.2e}")
        P, R = f.P.toarray(), f.R.toarray()
        zc = c.x * (c.prob.mass() > 0)  # a smooth vector: the coarse state's velocities
        mc = c.prob.mass() * zc
        print(f"   (2) |R M_f P z - M_c z| / |M_c z| on the coarse velocities: "
              f"{np.linalg.norm(R @ (m * (P @ zc)) - mc) / np.linalg.norm(mc):.2e}")
        for label, Jx in (("as is", J), ("continuity rows without d/d(s, yl, yr)", Jng)):
            Ax = np.diag(m / dt) - Jx
            mu = block_jacobi(Ax, ucol, rcol)
            print(f"   (3) {label}: GS sweep radius {gs_radius(Ax, ucol, rcol):.3g}; "
                  f"eig(D^-1 A): min Re {mu.real.min():.3g}, {np.sum(mu.real < 0)} with "
                  f"Re < 0, max |mu| {np.abs(mu).max():.3g}")
        S = A[np.ix_(~mom, ps)] - A[np.ix_(~mom, vel)] @ np.linalg.solve(
            A[np.ix_(mom, vel)], A[np.ix_(mom, ps)])
        rc, uc = rcol[~mom], ucol[ps]
        smin = [np.linalg.svd(S[np.ix_(rc == j, uc == j)], compute_uv=False)[-1]
                for j in range(ny)]
        off = [np.linalg.norm(S[np.ix_(rc == j, uc != j)], 2) for j in range(ny)]
        print(f"   (4) Schur column blocks: smallest singular value {min(smin):.2e}.."
              f"{max(smin):.2e}; coupling to other columns {min(off):.2e}..{max(off):.2e}")


if __name__ == "__main__":
    main()
