"""The full solver: steady flow, free surface and contact lines from (3.23)-(3.33).

The discrete steady equations of docs/numerics.md section 12 (staggered finite volumes on the
terrain-following (xi, sigma) grid, the full second-order stress) are evaluated by the numba
kernel :func:`fvsolver.kernels.full.residual`. They are driven to steady state by implicit
pseudo-time stepping (pseudo-transient continuation, Kelley & Keyes 1998): each step solves

    (M / dtau - dR/dx) dx = R(x),

M = 1 on the momentum rows (u, v, w) and 0 on continuity, the top pressure rows, the contact
lines and the flux constraint, so continuity and the kinematic condition hold exactly at
every pseudo-time step (the coupled solve is the projection). dtau grows by switched
evolution relaxation (dtau <- dtau max(|R_old| / |R_new|, 2), |R| the RMS residual) until
the step is a Newton step. The
Jacobian dR/dx is assembled by coloured finite differences of the kernel (one residual per
colour) and factorised by scipy's sparse LU. The fixed point does not depend on dtau.
"""

from fvsolver.solvers.full.continuation import Stage
from fvsolver.solvers.full.diagnostics import smallest_singular_value
from fvsolver.solvers.full.driver import solve_full
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.settings import SolverSettings
from fvsolver.solvers.full.starts import initial_state, prolong
from fvsolver.solvers.full.stepping import FullSolution, Monitor, SolverStopped, pseudo_time

__all__ = ["FullProblem", "FullSolution", "HalfProblem", "Monitor", "SolverSettings",
           "SolverStopped", "Stage", "initial_state", "prolong", "pseudo_time",
           "smallest_singular_value", "solve_full"]
