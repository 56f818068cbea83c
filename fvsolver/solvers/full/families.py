"""One-parameter families of full problems: Fr, eps or the normal-stress strength."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np

from fvsolver.model.rheology import Law, Rheology
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem


# ---- one-parameter families ---------------------------------------------------------------
def scaled_law(law: Law, s: float) -> Law:
    """The law s N(I) (laws linear in their ``scaled_parameters``: constant, linear and
    saturating in a, b)."""
    return law.scaled(s)


def family(prob: FullProblem, parameter: str, half: bool = False):
    """``make(lam)``: ``prob`` with Fr (``"froude"``), eps (``"epsilon"``) or the normal-stress
    strength s (``"normal_stress"``: N1 and N2 of prob's rheology times s) set to lam; the
    left half (HalfProblem) when ``half``. I_char is kept (it depends on mu1 alone)."""
    if parameter not in ("froude", "epsilon", "normal_stress"):
        raise ValueError(f"parameter {parameter!r}; allowed: froude, epsilon, normal_stress")
    template = HalfProblem(prob) if half else None

    def make(lam):
        lam = float(lam)
        if parameter == "froude":
            p = replace(prob, froude=lam)
        elif parameter == "epsilon":
            p = replace(prob, epsilon=lam)
        else:
            rh = prob.rheology
            p = replace(prob, rheology=Rheology(rh.mu1, scaled_law(rh.N1, lam),
                                                scaled_law(rh.N2, lam)))
        if template is None:
            return p
        hp = copy.copy(template)  # the mirror maps depend on the grid only
        hp.full = p
        return hp

    return make


def natural_limit(make, lam0: float, x0: np.ndarray, lam_max: float, step: float,
                  resolution: float = 1e-4, solve=None) -> tuple[float, float | None, np.ndarray]:
    """How far natural continuation in one parameter gets: from the steady state x0 of
    make(lam0), steps of ``step`` towards lam_max, each solved from the previous state; after
    the first failure the step is halved (from the last converged state) until it is below
    ``resolution``. Returns (the last lam that converged, the nearest lam above it that did
    not (None if lam_max was reached), the state at the last converged lam).

    ``solve(prob, x)`` solves one point, raising SolverError when it fails (default:
    Newton's method on the whole domain, the Jacobian refreshed each step, max |R| <= 1e-8
    in at most 12 steps). A reference for the fold that pseudo-arclength continuation
    locates: the fold lies between the two values returned (at fixed eps when ``make`` is
    the Fr family). (Pseudo-time solves stall short of a fold, where the Jacobian is nearly
    singular: on 16x4 from Fr = 3.4525, 7e-4 below it; Newton gets within 1e-5.)"""
    from fvsolver.errors import SolverError
    from fvsolver.solvers.full.arclength import newton

    if solve is None:
        def solve(prob, x):
            y = newton(prob, x, 1e-8)
            if y is None:
                raise SolverError(f"Newton's method did not converge at {prob.froude:.6g}")
            return y
    lam, x, failed, h = lam0, x0, None, step
    while h >= resolution:
        nxt = min(lam + h, lam_max)
        if failed is not None and nxt >= failed:
            h /= 2
            continue
        try:
            x = solve(make(nxt), x)
            lam = nxt
            if lam >= lam_max:
                return lam, None, x
        except SolverError:
            failed = nxt
            h /= 2
    return lam, failed, x
