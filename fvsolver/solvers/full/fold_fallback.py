"""The driver's fallback when natural continuation along a straight leg of the path stalls:
pseudo-arclength continuation (:mod:`fvsolver.solvers.full.arclength`) along the leg, to its
end or to the fold where the branch turns back (:class:`Fold`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fvsolver.solvers.full.arclength import continue_arclength
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stability import whole


@dataclass
class Fold:
    """A fold located by :func:`path_fallback`: path point ``lam``, (eps, Fr, area) there,
    the whole problem and state, the smallest singular value and its vector (or None), and
    the last branch point before it, (lam, whole state) or None."""

    lam: float
    point: tuple
    problem: FullProblem
    x: np.ndarray
    sigma_min: float | None
    null_vector: np.ndarray | None
    before: tuple | None = None


def path_fallback(make, at, lam: float, x: np.ndarray, half: bool, tol: float = 1e-8,
                  max_steps: int = 40):
    """The driver's fallback when natural continuation along a straight leg stalls.

    ``make(eps, Fr, area)`` builds the FullProblem, ``at(l)`` the leg's point at l in [0, 1],
    (lam, x) the last steady state of the leg (whole domain). Returns (whole-domain steady
    state at l = 1, text, None) if the arclength branch reaches the leg's end; else (None,
    text, fold): ``fold`` a :class:`Fold` where the branch turns back, or None with ``text``
    saying why the walk ended."""
    template = HalfProblem(make(*at(lam))) if half else None

    def make_l(lv):
        p = make(*at(lv))
        return p if template is None else template.with_full(p)

    p0 = make_l(lam)
    x0 = p0.restrict(x) if half else x
    res = continue_arclength(make_l, lam, x0, 1.0, tol=tol, max_steps=max_steps,
                             lam_scale=1.0)
    if res.reached:
        xf = make_l(1.0).expand(res.x) if half else res.x
        return xf, f"pseudo-arclength continuation from leg point {lam:.4g}: {res.message}", None
    if res.status == "fold":
        full, xf = whole(make_l(res.fold_lam), res.x)
        b = res.before
        before = None if b is None else (b.lam, whole(make_l(b.lam), b.x)[1])
        return None, "", Fold(res.fold_lam, at(res.fold_lam), full, xf, res.sigma_min,
                              res.null_vector, before)
    return None, f"; pseudo-arclength continuation: {res.message}", None
