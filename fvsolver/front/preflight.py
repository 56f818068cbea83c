"""Every refusal a command makes before it solves, in one place (``check`` and ``run``).

``check`` passing means ``run`` starts: both call :func:`preflight`. Loading the case has
already refused bad keys and values, and grids beyond the memory (``io.case``); here:

- the asymptotic solution's closure: a channel the flow overflows (a cosine of wavelength
  1.2, a polynomial that never reaches the fill level on one side) is refused, exit 2;
- for the full solver (``[solver] method`` "full", "projection" or "auto"): laws the full
  problem cannot carry (``Case.require_admissible``), the solver settings, the linear
  solver's availability (an absent PARDISO) and the grid the full problem accepts.

Each raises :class:`fvsolver.errors.InputError` (exit 2) naming the file and the key.
"""

from __future__ import annotations

from fvsolver.asymptotic.solution import Asymptotic, solve_asymptotic
from fvsolver.io.case import Case


def preflight(case: Case, full: bool | None = None, warn=None) -> Asymptotic:
    """Raise every refusal a run of ``case`` would make before solving; return the
    asymptotic solution (computed to find an overflowing channel). ``full``: whether the
    full solver will run (default: the case's method); ``warn(msg)`` hears the warnings of
    laws run with ``admissibility = "warn"``."""
    from fvsolver.errors import InputError

    if full is None:
        full = case.method == "full"
    try:
        if full:
            case.require_admissible(warn=warn)
        asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon,
                                case.I_char)
        if full and case.channel.bounded:
            from fvsolver.solvers.full import FullProblem
            from fvsolver.solvers.full.driver import linear_solver

            settings = case.solver_settings()
            linear_solver(settings.linear)
            FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                        case.I_char, case.nsigma, case.ny, settings.delta, settings.control,
                        settings.area)
    except InputError as exc:
        if exc.file is None:
            exc.file = case.file
        raise
    return asym
