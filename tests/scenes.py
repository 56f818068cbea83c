"""The three scenes on which every linear solver of the full solver is held to the coupled
solution (issue: the reference, an asymmetric polynomial with I-dependent laws, Fr > 0)."""

from pathlib import Path

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.io.case import load_case
from fvsolver.solvers.full import FullProblem, initial_state

CASES = Path(__file__).resolve().parents[1] / "cases"
SCENES = {"reference": ("parabola-29deg", None), "asymmetric, I-dependent laws":
          ("asymmetric-polynomial", None), "reference, Fr = 1": ("parabola-29deg", 1.0)}


def scene_problem(name, ny, n):
    """(FullProblem, the asymptotic start) of scene ``name`` on ny x n."""
    case = load_case(CASES / SCENES[name][0])
    fr = case.froude if SCENES[name][1] is None else SCENES[name][1]
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, fr, case.I_char,
                       n, ny)
    return prob, initial_state(prob, asym)
