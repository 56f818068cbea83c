"""Calibration of fvsolver/resources.py: LU fill and peak RSS of the full solver on one grid.

Usage: PYTHONPATH=. python scripts/memory_calibration.py NY NSIGMA (one grid per process, so
that the peak RSS is that grid's). The case is cases/asymmetric-polynomial (the whole domain,
no mirror symmetry).
"""

import sys
import time

import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.io.case import load_case
from fvsolver.solvers.full import FullProblem, initial_state, pseudo_time


def peak_rss() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) * 1024
    return 0


def main(ny: int, n: int) -> None:
    case = load_case("cases/asymmetric-polynomial", [f"grid.ny={ny}", f"grid.nsigma={n}"])

    def problem(nn, nyy):
        return FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                           case.I_char, nn, nyy)

    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    p0 = problem(4, 16)  # compile the kernels first
    try:
        pseudo_time(p0, initial_state(p0, asym), max_iter=2, tol=1e-30)
    except SolverError:
        pass
    base = peak_rss()
    t = time.perf_counter()
    prob = problem(n, ny)
    x = initial_state(prob, asym)
    jac = prob.jacobian(x)
    lu = spla.splu((sp.diags(prob.mass()) - jac).tocsc())
    fill = lu.L.nnz + lu.U.nnz
    del lu
    try:
        pseudo_time(prob, x, max_iter=3, tol=1e-30)
    except SolverError:
        pass
    peak = peak_rss()
    print(f"{ny} x {n}: N = {prob.size}, nnz(J) = {jac.nnz}, nnz(L+U) = {fill}, peak RSS "
          f"{peak / 1e6:.0f} MB ({(peak - base) / 1e6:.1f} MB above the imports), "
          f"{time.perf_counter() - t:.1f} s", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]))
