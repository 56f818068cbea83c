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
    """Estimate of the smallest singular value of the scaled whole-domain Jacobian at ``x``
    (:func:`singular_pair`). Used to tell a turning point (the value falls towards 0 along a
    path) from a solver failure."""
    return singular_pair(prob, x, iterations)[0]


def singular_pair(prob: FullProblem, x: np.ndarray, iterations: int = 40):
    """(sigma_min, dx): the smallest singular value of the scaled whole-domain Jacobian at
    ``x`` and its right singular vector as a change of the unknowns (None when J is exactly
    singular, sigma_min = 0).

    J is scaled to D_r J D_c (D_c: the unknowns' scales of the Jacobian's differences, D_r:
    1/max|row|), factorised once, and (J^T J)^-1 is applied by inverse iteration (two sparse
    solves a step) from a fixed start; dx = D_c v for the converged v. At a fold dx spans the
    null space of J: the direction in which the steady states of the branch turn.
    """
    jac = prob.jacobian(x).tocsc()
    scale = prob.scales(x)
    dc = sp.diags(scale)
    rmax = np.asarray(abs(jac).max(axis=1).todense()).ravel()
    dr = sp.diags(1.0 / np.where(rmax > 0, rmax, 1.0))
    js = (dr @ jac @ dc).tocsc()
    try:
        lu = factorize(js)
    except RuntimeError:  # exactly singular
        return 0.0, None
    v = np.random.default_rng(0).standard_normal(js.shape[0])
    v /= np.linalg.norm(v)
    lam = 0.0
    for _ in range(iterations):
        w = lu.solve(lu.solve(v, transpose=True))
        nw = float(np.linalg.norm(w))
        if not np.isfinite(nw) or nw == 0.0:
            return 0.0, None
        lam, v = nw, w / nw
    return 1.0 / math.sqrt(lam), scale * v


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


# ---- where a fold's mode lives ------------------------------------------------------------
#: floors of the block scales (u, p, s, contact lines O(1); v O(eps), w O(eps^2))
_FLOORS = {"u": 1.0, "v": 1e-2, "w": 1e-2, "p": 1.0, "s": 1.0, "yl": 1.0, "yr": 1.0}
_POWERS = {"v": 1, "w": 2}  # the floors of v and w scale with eps, eps^2


def block_scales(prob: FullProblem, x: np.ndarray) -> dict:
    """The size of each block of unknowns: max |x| over the block, at least a floor (u, p, s
    and the contact lines 1, v 0.01 eps, w 0.01 eps^2)."""
    return {name: max(float(np.max(np.abs(x[a:b]))),
                      _FLOORS[name] * prob.epsilon ** _POWERS.get(name, 0))
            for name, (a, b) in prob.offsets.items()}


def column_bands(ny: int) -> tuple[np.ndarray, int]:
    """(band of each column: 0 the two next to each contact line, 1 the next few, 2 the
    centre; how many the next few are on each side)."""
    few = max(1, min(6, ny // 4 - 2))
    j = np.arange(ny)
    d = np.minimum(j, ny - 1 - j)
    return np.where(d < 2, 0, np.where(d < 2 + few, 1, 2)), few


def mode_shares(prob: FullProblem, x: np.ndarray, dx: np.ndarray) -> dict:
    """Where the change ``dx`` of the unknowns lives: the shares of its squared norm (each
    unknown in units of its block's size, :func:`block_scales`) per column band
    (:func:`column_bands`; a v-face counts half to each neighbour, a contact line to the
    column next to it), the same for u alone, the shares per block, and the cells where it
    peaks (``peak``: u, p, half of each neighbouring v- and w-face, and s in the top cell;
    ``peak_u``: u alone)."""
    ny = prob.ny
    sc = block_scales(prob, x)
    e = {k: (np.asarray(v) / sc[k]) ** 2 for k, v in prob.unpack(dx).items()}
    total = sum(float(np.sum(v)) for v in e.values()) or 1.0
    col = e["u"].sum(axis=0) + e["p"].sum(axis=0) + e["w"].sum(axis=0) + e["s"]
    vf = e["v"].sum(axis=0)
    col[:-1] += 0.5 * vf
    col[1:] += 0.5 * vf
    col[0] += e["yl"]
    col[-1] += e["yr"]
    band, few = column_bands(ny)
    u_col = e["u"].sum(axis=0)
    u_tot = float(np.sum(u_col)) or 1.0
    bands = [float(np.sum(col[band == k])) / total for k in range(3)]
    bands_u = [float(np.sum(u_col[band == k])) / u_tot for k in range(3)]
    blocks = {k: float(np.sum(e[k])) / total for k in ("u", "v", "w", "p", "s")}
    blocks["contact lines"] = float(e["yl"] + e["yr"]) / total
    cell = e["u"] + e["p"]
    cell[:, :-1] += 0.5 * e["v"]
    cell[:, 1:] += 0.5 * e["v"]
    cell[:-1] += 0.5 * e["w"]
    cell[1:] += 0.5 * e["w"]
    cell[-1] += e["s"]
    peak = tuple(int(k) for k in np.unravel_index(int(np.argmax(cell)), cell.shape))
    peak_u = tuple(int(k) for k in np.unravel_index(int(np.argmax(e["u"])), e["u"].shape))
    return {"bands": bands, "bands_u": bands_u, "few": few,
            "centre_columns": int(np.sum(band == 2)), "blocks": blocks, "peak": peak,
            "peak_u": peak_u}


def _cell_text(prob, inert, cell, what) -> tuple[str, float | None]:
    i, j = cell
    rh = prob.rheology
    local = float(inert[i, j])
    mu1 = float(rh.mu1(local))
    mu2 = rh.mu1.params.get("mu_2")
    ratio = mu1 / mu2 if mu2 else None
    ceiling = "" if ratio is None else f" = {ratio:.4f} mu_2"
    return (f"  {what} peaks in the cell at row {i + 1} of {prob.nsigma} (from the base), "
            f"column {j + 1} of {prob.ny}: I = {local:.4g}, mu1 = {mu1:.4g}{ceiling}"), ratio


def fold_lines(prob: FullProblem, x: np.ndarray, dx: np.ndarray | None) -> list[str]:
    """What an exit-3 message says about a fold at the steady state ``x`` with null vector
    ``dx``: where the mode lives, the local I and mu1 where it peaks, and what may move the
    fold (each line under 120 characters)."""
    n, ny = prob.nsigma, prob.ny
    rh = prob.rheology
    lines = []
    ratios = []
    if dx is not None and np.all(np.isfinite(dx)):
        m = mode_shares(prob, x, dx)
        few, cc = m["few"], m["centre_columns"]
        lines.append("the fold's null vector (shares of its squared norm, each unknown in units "
                     "of its block's size):")
        for what, b in (("all unknowns", m["bands"]), ("u alone", m["bands_u"])):
            lines.append(f"  by column, {what}: the 2 next to each contact line "
                         f"{100 * b[0]:.1f} %, the next {few} {100 * b[1]:.1f} %, "
                         f"the centre ({cc}) {100 * b[2]:.1f} %")
        lines.append("  by unknown: " + ", ".join(f"{k} {100 * v:.1f} %"
                                                  for k, v in m["blocks"].items()))
        inert = prob.fields(x)[1]["inertial_number"]
        text, r = _cell_text(prob, inert, m["peak"], "it")
        lines.append(text)
        ratios.append(r)
        if m["peak_u"] != m["peak"]:
            text, r = _cell_text(prob, inert, m["peak_u"], "u alone")
            lines.append(text)
            ratios.append(r)
    lines.append(f"what may move the fold: the grid ({n} x {ny}, nsigma x ny: refine it, or "
                 "resolve the contact lines),")
    top = max((r for r in ratios if r is not None), default=None)
    if top is not None and top > 0.95:
        lines.append(f"  the law (mu1 = {rh.mu1.name} is within {100 * (1 - top):.2g} % of its "
                     "ceiling mu_2 where the mode peaks:")
        lines.append("  a mu1 that keeps growing at large I), the regularisation "
                     f"([solver] regularisation = {prob.delta:.3g})")
    else:
        lines.append(f"  the law (mu1 = {rh.mu1.name}, N1 = {rh.N1.name}, N2 = {rh.N2.name}), "
                     f"the regularisation ([solver] regularisation = {prob.delta:.3g})")
    return lines
