"""Why a path ends: the Jacobian's smallest singular value (turning points) and the
channel's rim (overflow)."""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from fvsolver.solvers.direct import factorize
from fvsolver.solvers.full.problem import FullProblem

#: a path end where the smallest singular value fell by more than this is a turning point
TURNING_RATIO = 0.1


def smallest_singular_value(prob: FullProblem, x: np.ndarray, iterations: int = 40) -> float:
    """Estimate of the smallest singular value of the scaled whole-domain Jacobian at ``x``.

    J is scaled to D_r J D_c (D_c: the unknowns' scales of the Jacobian's differences, D_r:
    1/max|row|), factorised once, and (J^T J)^-1 is applied by inverse iteration (two sparse
    solves a step) from a fixed start; 0 when the factorisation finds J singular. Used to tell
    a turning point (the value falls towards 0 along a path) from a solver failure.
    """
    jac = prob.jacobian(x).tocsc()
    dc = sp.diags(prob.scales(x))
    rmax = np.asarray(abs(jac).max(axis=1).todense()).ravel()
    dr = sp.diags(1.0 / np.where(rmax > 0, rmax, 1.0))
    js = (dr @ jac @ dc).tocsc()
    try:
        lu = factorize(js)
    except RuntimeError:  # exactly singular
        return 0.0
    v = np.random.default_rng(0).standard_normal(js.shape[0])
    v /= np.linalg.norm(v)
    lam = 0.0
    for _ in range(iterations):
        w = lu.solve(lu.solve(v, transpose=True))
        nw = float(np.linalg.norm(w))
        if not np.isfinite(nw) or nw == 0.0:
            return 0.0
        lam, v = nw, w / nw
    return 1.0 / math.sqrt(lam)


def path_diagnosis(p0: FullProblem, x0: np.ndarray, p1: FullProblem, x1: np.ndarray):
    """(ratio, text): the smallest singular value at the path's end against its start."""
    if p1.size > 300_000:
        return None, ""
    try:
        s0, s1 = smallest_singular_value(p0, x0), smallest_singular_value(p1, x1)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError):
        return None, ""
    ratio = s1 / s0 if s0 > 0 else float("nan")
    if ratio < TURNING_RATIO:
        return ratio, (f"; the Jacobian's smallest singular value fell by a factor "
                       f"{1 / ratio:.3g} along the path ({s0:.3g} to {s1:.3g}): the steady "
                       "branch turns or bifurcates there (a turning point: no steady state "
                       "nearby on this branch)")
    return ratio, (f"; the Jacobian stayed regular along the path (smallest singular value "
                   f"{s0:.3g} to {s1:.3g}): the path stalled, not the branch")


def rim_diagnosis(prob: FullProblem, x: np.ndarray) -> str:
    """A path that ends with its contact lines near the rim of a channel of finite extent
    (a cosine's crests): the flow is about to overflow."""
    lo, hi = prob.channel.domain
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    st, yb = prob.unpack(x), prob.channel.y_bottom
    frac = max((st["yr"] - yb) / (hi - yb), (yb - st["yl"]) / (yb - lo))
    if frac < 0.95:
        return ""
    return (f"; the contact lines are {100 * frac:.3g} % of the way from the bottom to the "
            f"channel's rim at y = {lo:.4g}, {hi:.4g}: the full solution fills higher than "
            "the asymptotic one and overflows the channel beyond this point")
