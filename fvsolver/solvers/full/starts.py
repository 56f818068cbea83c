"""Starting states: the asymptotic solution sampled on the grid, coarse-to-fine
interpolation, and the grid sequence."""

from __future__ import annotations

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic
from fvsolver.solvers.full.problem import FullProblem


def initial_state(prob: FullProblem, asym: Asymptotic) -> np.ndarray:
    """The asymptotic solution at the same eps, sampled where each unknown lives."""
    n = prob.nsigma
    eps = prob.epsilon
    yl, yr = asym.y_left, asym.y_right
    L = yr - yl
    xi_c = prob.xi_centres
    xi_f = prob.xi_lattice[2:-1:2]
    sg_c = (np.arange(n) + 0.5) / n
    sg_f = np.arange(1, n) / n

    def at(xi, sg):
        y = np.broadcast_to(yl + L * xi[None, :], (sg.size, xi.size))
        b = asym.channel.b(y)
        s = asym.s(y)
        return y, b + sg[:, None] * (s - b)

    y, z = at(xi_c, sg_c)
    u = asym.u0(y, z)
    p = asym.p0(y, z)
    y, z = at(xi_f, sg_c)
    v = eps * asym.v1(y, z)
    y, z = at(xi_c, sg_f)
    w = eps**2 * asym.w2(y, z)
    s = asym.s(yl + L * xi_c)
    return prob.pack(u, v, w, p, s, yl, yr)


def prolong(coarse: FullProblem, xc: np.ndarray, fine: FullProblem) -> np.ndarray:
    """A coarse-grid state interpolated (bilinear in xi, sigma) onto a finer grid's unknowns.

    Known boundary values (no slip at the base, zero velocity at the contact lines, zero
    pressure at the surface) are added as points before interpolating; beyond them the
    interpolation extrapolates linearly.
    """
    from scipy.interpolate import RegularGridInterpolator

    f = coarse.unpack(xc)
    nc = coarse.nsigma
    n = fine.nsigma
    sc = (np.arange(nc) + 0.5) / nc
    xc_ = coarse.xi_centres
    sf = np.arange(1, nc) / nc
    xf = coarse.xi_lattice[2:-1:2]

    def interp(values, sig, xi, targets, base=None, top=None, edges=None):
        if base is not None:
            sig = np.concatenate([[0.0], sig])
            values = np.vstack([np.full(values.shape[1], base), values])
        if top is not None:
            sig = np.concatenate([sig, [1.0]])
            values = np.vstack([values, np.full(values.shape[1], top)])
        if edges is not None:
            xi = np.concatenate([[0.0], xi, [1.0]])
            values = np.hstack([np.full((values.shape[0], 1), edges), values,
                                np.full((values.shape[0], 1), edges)])
        it = RegularGridInterpolator((sig, xi), values, bounds_error=False, fill_value=None)
        ts, tx = targets
        pts = np.stack(np.meshgrid(ts, tx, indexing="ij"), axis=-1)
        return it(pts)

    tsc = (np.arange(n) + 0.5) / n
    txc = fine.xi_centres
    tsf = np.arange(1, n) / n
    txf = fine.xi_lattice[2:-1:2]
    u = interp(f["u"], sc, xc_, (tsc, txc), base=0.0, edges=0.0)
    p = interp(f["p"], sc, xc_, (tsc, txc), top=0.0)
    v = interp(f["v"], sc, xf, (tsc, txf), base=0.0, edges=0.0)
    w = interp(f["w"], sf, xc_, (tsf, txc), base=0.0, edges=0.0)
    s = np.interp(txc, xc_, f["s"])
    # linear extrapolation of s beyond the outermost coarse centres
    lo, hi = txc < xc_[0], txc > xc_[-1]
    s[lo] = f["s"][0] + (txc[lo] - xc_[0]) * (f["s"][1] - f["s"][0]) / (xc_[1] - xc_[0])
    s[hi] = f["s"][-1] + (txc[hi] - xc_[-1]) * (f["s"][-1] - f["s"][-2]) / (xc_[-1] - xc_[-2])
    return fine.pack(u, v, w, p, s, f["yl"], f["yr"])


def next_dtau(sol, dtau0: float) -> float:
    """The first pseudo-time step on the next (twice finer) grid of the sequence."""
    return max(dtau0, 1e3)


def grid_sequence(ny: int, nsigma: int, min_ny: int = 16, min_nsigma: int = 4) -> list:
    """Grids (ny, nsigma) from coarse to the requested one, halving while both stay above
    the minimum sizes (and stay integers)."""
    levels = [(ny, nsigma)]
    while (levels[-1][0] % 2 == 0 and levels[-1][1] % 2 == 0
           and levels[-1][0] // 2 >= min_ny and levels[-1][1] // 2 >= min_nsigma):
        levels.append((levels[-1][0] // 2, levels[-1][1] // 2))
    return levels[::-1]
