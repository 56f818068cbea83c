"""Pseudo-arclength continuation of steady full solutions in one parameter (Keller 1977).

A branch of steady states R(x, lam) = 0 (R the residual of ``make(lam)``, a FullProblem or
HalfProblem or anything with ``residual(x)``, ``jacobian(x, r)``, ``mass()`` and ``size``) is
followed in the arclength s of the weighted norm

    |dX|^2 = (1/N) sum_i (dx_i / w_i)^2 + (dlam / lam_scale)^2,

w the fixed scales of the unknowns (per block, from the starting state). From a point X_k
with unit tangent t_k the predictor is X_p = X_k + ds t_k; the corrector is Newton's method
on the bordered system

    R(x, lam) = 0,   <t_k, X - X_p> = 0,   matrix [[J, R_lam], [W t_x^T, t_lam / lam_scale^2]],

J = dR/dx by the problem's coloured differences, R_lam by central differences in lam,
factorised by sparse LU (chord iterations, the matrix refreshed when the contraction is
slow). The tangent at the new point solves [[J, R_lam], [W t_k^T]] t = (0, 1), normalised and
oriented so that <t, t_k> > 0: it keeps its orientation through a fold, where its lam
component t_lam = dlam/ds changes sign. A fold is detected by that sign change and located
by regula falsi on t_lam(s) along the step (each trial a corrector from the point before the
fold); the sign of det of the bordered matrix, which stays fixed through a fold and changes
at a branch point, is recorded at every point.

The stability of the points is in :mod:`fvsolver.solvers.full.stability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from fvsolver.errors import SolverError
from fvsolver.solvers.direct import factorize
from fvsolver.solvers.full.diagnostics import singular_pair
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stability import lu_det_sign, whole
from fvsolver.solvers.full.stepping import pseudo_time


def state_weights(prob, x) -> np.ndarray:
    """Scales w of the unknowns for the arclength norm: per block, max |x| over the block,
    at least a floor (u, p, s, contact lines 1; v 0.01 eps; w 0.01 eps^2); ones for a
    problem that is not a FullProblem or HalfProblem."""
    full, xf = whole(prob, x) if isinstance(prob, (FullProblem, HalfProblem)) else (None, x)
    if full is None:
        return np.ones(prob.size)
    eps = full.epsilon
    floor = {"u": 1.0, "v": 1e-2 * eps, "w": 1e-2 * eps**2, "p": 1.0, "s": 1.0, "yl": 1.0,
             "yr": 1.0}
    w = np.empty(full.size)
    for name, (a, b) in full.offsets.items():
        w[a:b] = max(float(np.max(np.abs(xf[a:b]))), floor[name])
    return prob.restrict(w) if isinstance(prob, HalfProblem) else w


def admissible(prob, x) -> bool:
    """Finite; for the full problem also contact lines in order and every depth positive."""
    if not np.all(np.isfinite(x)):
        return False
    if not isinstance(prob, (FullProblem, HalfProblem)):
        return True
    f = prob.unpack(x)
    if not f["yr"] > f["yl"]:
        return False
    b = np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    return bool(np.all(f["s"] - b > 0))


# ---- the continuation ---------------------------------------------------------------------
@dataclass
class BranchPoint:
    """A converged point of the branch and its tangent (t_x, t_lam), unit in the norm."""

    lam: float
    x: np.ndarray
    tx: np.ndarray
    tl: float
    s: float  # arclength from the start
    newton: int = 0  # corrector iterations
    det_sign: int = 0  # sign of det of the bordered matrix at the point
    residual: float = 0.0  # max |R|
    fold: bool = False  # a located fold (t_lam = 0), not a step of the walk


@dataclass
class Branch:
    """The points walked, the folds located, and why the walk ended."""

    points: list = field(default_factory=list)
    folds: list = field(default_factory=list)
    reason: str = ""
    rejected: int = 0


class Arclength:
    """Keller pseudo-arclength continuation of make(lam) solutions (module docstring)."""

    def __init__(self, make, weights: np.ndarray, lam_scale: float = 1.0, tol: float = 1e-8,
                 max_newton: int = 10, lam_step: float = 1e-6):
        self.make, self.tol, self.max_newton = make, tol, max_newton
        self.lam_scale, self.lam_step = lam_scale, lam_step
        self.n = weights.size
        self.wx = 1.0 / (self.n * weights**2)  # <a, b> = sum a_i b_i wx_i + a_l b_l wl
        self.wl = 1.0 / lam_scale**2
        self.jacobians = self.factorisations = self.residuals = 0

    # ---- pieces ----
    def residual(self, x, lam):
        self.residuals += 1
        return self.make(lam).residual(x)

    def r_lam(self, x, lam):
        h = self.lam_step * max(1.0, abs(lam))
        return (self.residual(x, lam + h) - self.residual(x, lam - h)) / (2 * h)

    def jacobian(self, x, lam, r=None):
        self.jacobians += 1
        return self.make(lam).jacobian(x, r).tocsc()

    def dot(self, ax, al, bx, bl):
        return float(np.sum(ax * bx * self.wx) + al * bl * self.wl)

    def _bordered(self, jac, g, cx, cl):
        a = sp.bmat([[jac, sp.csc_matrix(g[:, None])],
                     [sp.csr_matrix(cx[None, :]), sp.csr_matrix(np.array([[cl]]))]],
                    format="csc")
        self.factorisations += 1
        return factorize(a, backend="superlu")  # SuperLU: the sign of det is read from it

    def tangent(self, x, lam, prev=None, direction: float = 1.0, jac=None):
        """(t_x, t_lam, det sign) at (x, lam); orientation from ``prev`` = (t_x, t_lam), or
        with sign(t_lam) = direction at a first point."""
        if jac is None:
            jac = self.jacobian(x, lam)
        g = self.r_lam(x, lam)
        if prev is None:
            cx, cl = np.zeros(self.n), 1.0
        else:
            cx, cl = prev[0] * self.wx, prev[1] * self.wl
        try:
            lu = self._bordered(jac, g, cx, cl)
        except RuntimeError as exc:  # SuperLU: singular or failed
            raise SolverError(f"the bordered matrix at lam = {lam:.6g} could not be "
                              f"factorised ({exc})") from None
        rhs = np.zeros(self.n + 1)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        tx, tl = t[:-1], float(t[-1])
        nrm = math.sqrt(self.dot(tx, tl, tx, tl))
        tx, tl = tx / nrm, tl / nrm
        if prev is None:
            sgn = 1.0 if tl * direction >= 0 else -1.0
        else:
            sgn = 1.0 if self.dot(tx, tl, *prev) >= 0 else -1.0
        return sgn * tx, sgn * tl, lu_det_sign(lu.superlu)

    def correct(self, xp, lp, tx, tl):
        """Newton on R(x, lam) = 0, <t, X - X_p> = 0 from the predictor; (x, lam, its) or
        None."""
        x, lam = xp.copy(), lp
        cx, cl = tx * self.wx, tl * self.wl
        lu = None
        fresh = False
        prev = math.inf
        for it in range(1, self.max_newton + 1):
            prob = self.make(lam)
            if not admissible(prob, x):
                return None
            r = self.residual(x, lam)
            if not np.all(np.isfinite(r)):
                return None
            norm = float(np.max(np.abs(r)))
            if norm <= self.tol and it > 1:
                return x, lam, it - 1, norm
            if norm > prev and fresh:  # a Newton step with a fresh matrix that diverges
                return None
            fresh = lu is None or norm > 0.3 * prev
            if fresh:  # chord steps until the contraction is slow
                try:
                    lu = self._bordered(self.jacobian(x, lam, r), self.r_lam(x, lam), cx, cl)
                except RuntimeError:  # SuperLU: singular or failed: this corrector fails
                    return None
            prev = norm
            arc = self.dot(tx, tl, x - xp, lam - lp)
            d = lu.solve(np.concatenate([-r, [-arc]]))
            if not np.all(np.isfinite(d)):
                return None
            x, lam = x + d[:-1], lam + float(d[-1])
        prob = self.make(lam)
        if admissible(prob, x):
            norm = float(np.max(np.abs(self.residual(x, lam))))
            if norm <= self.tol:
                return x, lam, self.max_newton, norm
        return None

    def point(self, x, lam, prev: BranchPoint | None, s: float, newton: int,
              direction: float = 1.0) -> BranchPoint:
        tx, tl, det = self.tangent(x, lam, None if prev is None else (prev.tx, prev.tl),
                                   direction)
        res = float(np.max(np.abs(self.residual(x, lam))))
        return BranchPoint(lam, x, tx, tl, s, newton, det, res)

    def step(self, p: BranchPoint, ds: float):
        """One predictor-corrector step of length ds from p: BranchPoint or None."""
        out = self.correct(p.x + ds * p.tx, p.lam + ds * p.tl, p.tx, p.tl)
        if out is None:
            return None
        x, lam, its, _ = out
        q = self.point(x, lam, p, p.s + ds, its)
        return q

    def locate_fold(self, a: BranchPoint, b: BranchPoint, tol: float = 1e-6,
                    max_iter: int = 12) -> BranchPoint | None:
        """The fold between a and b (t_lam of opposite signs): regula falsi (Illinois) on
        t_lam(s) along the steps from a; the point with |t_lam| <= tol, or the last one."""
        s0, f0 = 0.0, a.tl
        s1, f1 = b.s - a.s, b.tl
        best = b if abs(b.tl) < abs(a.tl) else a
        for _ in range(max_iter):
            sc = s1 - f1 * (s1 - s0) / (f1 - f0)
            q = self.step(a, sc)
            if q is None:
                return None
            if abs(q.tl) < abs(best.tl):
                best = q
            if abs(q.tl) <= tol:
                break
            if (q.tl > 0) != (f1 > 0):  # the root lies between sc and s1
                s0, f0 = s1, f1
            else:  # Illinois: halve the retained end's value
                f0 /= 2
            s1, f1 = sc, q.tl
        best.fold = True
        return best

    def follow(self, x0, lam0, ds: float = 0.05, direction: float = 1.0,
               max_steps: int = 100, ds_min: float = 1e-5, ds_max: float = 1.0,
               lam_bounds=(-math.inf, math.inf), stop=None, max_folds: int | None = None,
               on_point=None, min_cos: float = 0.9) -> Branch:
        """Walk the branch from the steady state (x0, lam0) towards sign(direction) in lam.

        ``stop(branch, point)`` may end the walk (True); ``max_folds`` folds end it too;
        ``on_point(point)`` hears each accepted point. A step is rejected (ds halved) when
        the corrector fails or the tangent turns by more than arccos(min_cos)."""
        br = Branch()
        p = self.point(x0, lam0, None, 0.0, 0, direction)
        br.points.append(p)
        if on_point is not None:
            on_point(p)
        steps = 0
        while steps < max_steps:
            q = self.step(p, ds)
            if q is None or self.dot(q.tx, q.tl, p.tx, p.tl) < min_cos:
                br.rejected += 1
                ds /= 2
                if ds < ds_min:
                    br.reason = (f"step below {ds_min:g} at lam = {p.lam:.6g}: the corrector "
                                 "does not converge (a branch point, or the end of the "
                                 "admissible states)")
                    return br
                continue
            steps += 1
            if (q.tl > 0) != (p.tl > 0):
                f = self.locate_fold(p, q)
                if f is not None:
                    br.folds.append(f)
            br.points.append(q)
            if on_point is not None:
                on_point(q)
            p = q
            if stop is not None and stop(br, q):
                br.reason = "stopped"
                return br
            if max_folds is not None and len(br.folds) >= max_folds:
                br.reason = f"{len(br.folds)} fold(s)"
                return br
            if not lam_bounds[0] <= q.lam <= lam_bounds[1]:
                br.reason = f"lam = {q.lam:.6g} left the bounds {lam_bounds}"
                return br
            ds = min(ds * (2.0 if q.newton <= 3 else 1.0 if q.newton <= 5 else 0.5), ds_max)
        br.reason = f"{max_steps} steps"
        return br


# ---- the driver's fallback ----------------------------------------------------------------
@dataclass
class ArclengthResult:
    """Outcome of :func:`continue_arclength`."""

    status: str  # "reached", "fold" or "failed"
    lam: float  # the parameter of ``x``
    x: np.ndarray  # the state at lam_target when reached, else the last branch point
    message: str
    fold_lam: float | None = None
    sigma_min: float | None = None
    branch: Branch | None = None
    #: at a fold: the whole-domain Jacobian's smallest singular vector (``singular_pair``)
    null_vector: np.ndarray | None = None
    before: BranchPoint | None = None  # at a fold: the last branch point walked before it

    @property
    def reached(self) -> bool:
        return self.status == "reached"


def continue_arclength(make, lam0: float, x0: np.ndarray, lam_target: float,
                       ds: float | None = None, max_steps: int = 60, tol: float = 1e-8,
                       lam_scale: float | None = None, weights: np.ndarray | None = None,
                       max_folds: int = 1, diagnose: bool = True) -> ArclengthResult:
    """Follow the branch through the steady state (x0, lam0) of make(lam0) towards
    lam_target by pseudo-arclength continuation.

    Returns status "reached" with the steady state at lam_target (Newton at fixed lam from
    the secant between the two points that bracket it), or "fold": the branch turned back
    (``max_folds`` folds) before reaching lam_target, with the fold's lam* and the smallest
    singular value of the whole-domain Jacobian there (``fvsolver.full.
    smallest_singular_value``), or "failed" (steps exhausted, or the corrector failed).
    """
    direction = 1.0 if lam_target >= lam0 else -1.0
    span = abs(lam_target - lam0)
    if lam_scale is None:
        lam_scale = max(span, 1e-3)
    if weights is None:
        weights = state_weights(make(lam0), x0)
    ac = Arclength(make, weights, lam_scale=lam_scale, tol=tol)
    if ds is None:
        ds = 0.1 * span / lam_scale
    reached = {}

    def stop(br, q):
        p = br.points[-2]
        return (q.lam - lam_target) * (p.lam - lam_target) <= 0

    br = ac.follow(x0, lam0, ds=ds, direction=direction, max_steps=max_steps, stop=stop,
                   max_folds=max_folds, ds_max=max(ds, 0.25 * span / lam_scale))
    last = br.points[-1]
    if br.reason == "stopped":
        p, q = br.points[-2], br.points[-1]
        a = (lam_target - p.lam) / (q.lam - p.lam) if q.lam != p.lam else 1.0
        xg = p.x + a * (q.x - p.x)
        prob = make(lam_target)
        x = newton(prob, xg, tol)
        if x is None:
            try:
                x = pseudo_time(prob, xg, tol=tol, max_iter=200, dtau0=1e3).x
            except SolverError:
                x = None
        if x is not None:
            reached["x"] = x
            return ArclengthResult("reached", lam_target, x,
                                   f"reached lam = {lam_target:.6g} along the branch "
                                   f"({len(br.points) - 1} arclength steps)", branch=br)
        return ArclengthResult("failed", q.lam, q.x, "the branch crosses lam_target but no "
                               "steady state was found there from the branch", branch=br)
    if br.folds:
        f = br.folds[0]
        smin = vec = None
        if diagnose:
            full, xf = whole(make(f.lam), f.x)
            smin, vec = singular_pair(full, xf)
        sm = "" if smin is None else f", smallest singular value of the Jacobian {smin:.3g}"
        return ArclengthResult("fold", f.lam, f.x,
                               f"the steady branch turns back at a fold lam* = {f.lam:.6g} "
                               f"before lam = {lam_target:.6g} (|dlam/ds| = {abs(f.tl):.1e}"
                               f"{sm}): no steady state on this branch beyond it",
                               fold_lam=f.lam, sigma_min=smin, branch=br, null_vector=vec,
                               before=max((p for p in br.points if p.s < f.s),
                                          key=lambda p: p.s, default=None))
    return ArclengthResult("failed", last.lam, last.x,
                           f"arclength continuation ended at lam = {last.lam:.6g}: "
                           f"{br.reason}", branch=br)


def newton(prob, x, tol: float, max_iter: int = 12):
    """Newton at fixed parameters (the Jacobian refreshed each step); None on failure."""
    for _ in range(max_iter):
        if not admissible(prob, x):
            return None
        r = prob.residual(x)
        if not np.all(np.isfinite(r)):
            return None
        if float(np.max(np.abs(r))) <= tol:
            return x
        try:
            x = x - factorize(prob.jacobian(x, r).tocsc()).solve(r)
        except RuntimeError:
            return None
    return None
