"""One-parameter families of full problems: Fr, eps or the normal-stress strength."""

from __future__ import annotations

import copy
from dataclasses import replace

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
