"""Why a pseudo-time step can get worse as it shrinks (docs/robustness-notes.md, "Steps that get
worse as they shrink: the cause"): the step (M/dtau - J) dx = R of one state for dtau from 1 down to
1e-10, with the largest update of each block and the RMS residual after the step.

    python scripts/step_collapse.py [CASE_DIR] [--grid 16x4] [--algebraic-mass EPS]

M is 1 on the momentum rows paired with a velocity and 0 on every other row (continuity,
the surface, the contact lines, the top w row, the flux): those are algebraic, and the
continuity row does not contain p (an index-2 pair with the momentum's pressure gradient),
so as dtau -> 0 the velocity update vanishes like dtau while the pressure update grows like
R_continuity / dtau, and the surface and contact-line updates stay finite: the residual
after the step grows without bound instead of returning to the present one. With
``--algebraic-mass EPS`` those rows get a mass of -EPS (the step then tends to zero).
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.io.case import load_case
from fvsolver.solvers.full import FullProblem, initial_state


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case_dir", nargs="?", default="cases/parabola-29deg")
    ap.add_argument("--grid", default="16x4", help="NYxNSIGMA")
    ap.add_argument("--algebraic-mass", type=float, default=0.0, metavar="EPS")
    args = ap.parse_args(argv)
    ny, ns = (int(v) for v in args.grid.split("x"))
    case = load_case(args.case_dir, [f"grid.ny={ny}", f"grid.nsigma={ns}"])
    st = case.settings.solver
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, ns, ny, st.regularisation, clustering=case.clustering)
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon,
                            case.I_char)
    x = initial_state(prob, asym)  # the asymptotic start: every residual block non-zero
    r = prob.residual(x)
    jac = prob.jacobian(x, r)
    mass = prob.mass()
    mass[mass == 0] = -args.algebraic_mass
    print(f"{args.case_dir} on {ny} x {ns}: RMS residual now {np.sqrt(np.mean(r**2)):.3e}")
    for dtau in (1e0, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10):
        dx = spla.spsolve((sp.diags(mass / dtau) - jac).tocsc(), r)
        blocks = " ".join(f"|d{k}| {np.max(np.abs(v)):.2e}" for k, v in prob.unpack(dx).items())
        after = float(np.sqrt(np.mean(prob.residual(x + dx) ** 2)))
        print(f"dtau {dtau:.0e}: {blocks}; RMS residual after {after:.3e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
