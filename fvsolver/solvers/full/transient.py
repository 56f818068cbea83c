"""Time-accurate integration of the full problem in physical time (docs/numerics.md
section 14): variable-step BDF2 on the DAE of :mod:`fvsolver.solvers.full.transient_model`,
a local error estimate on the differential unknowns (Milne's device against the quadratic
extrapolation of the last three states), adaptive steps, and a simplified Newton whose
matrix alpha M_eff - dR/dx is reused while it converges.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.solvers import direct
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.stepping import (
    SolverStopped,
    admissible,
    pseudo_time,
    worst_residual,
)
from fvsolver.solvers.full.transient_model import StepProblem, TransientModel, consistent_start

#: the largest step ratio h_new / h_old (variable-step BDF2 is zero-stable below 1 + sqrt(2))
MAX_RATIO = 2.0
#: the smallest step ratio after a rejection, and the safety factor of the step control
MIN_RATIO, SAFETY = 0.2, 0.9
#: Newton: at most this many iterations, converged below this weighted increment (in units
#: of the error tolerance), diverging above this contraction
NEWTON_MAX, NEWTON_TOL, NEWTON_DIVERGE = 12, 0.05, 0.9
#: a step whose error estimate is below this (in units of the tolerance) is slow: the next
#: one is solved to the steady tolerance
POLISH_ERR = 0.05
#: the first step tried once more at this size when the first one fails (docs/transient.md)
FIRST_RETRY = 0.1
#: refactor when alpha moved by more than this fraction since the factorisation
ALPHA_DRIFT = 0.3


@dataclass
class TransientSettings:
    """``t_end``: the final time (inf: until steady); ``rtol``: the local error tolerance
    (relative, weighted by the unknowns' scales); ``dt0``: the first step; ``fixed_dt``:
    constant steps, no error control (convergence studies); ``tol``: the steady residual at
    which the run ends as steady; ``max_steps``; ``max_wall_time_s``; ``backend``: the sparse
    direct back-end; ``error_norm``: "max" (the largest weighted error over the differential
    unknowns: the few thin edge columns cannot hide in the mean; the default, since with
    "rms", the weighted RMS, the clustered 64 x 16 edge at Fr = 4 ran away where the steady
    state is stable: docs/transient.md) or "rms" (about 2/3 of the steps at 32 x 8)."""

    t_end: float = math.inf
    rtol: float = 1e-4
    dt0: float = 1e-3
    dt_max: float = math.inf
    fixed_dt: float | None = None
    tol: float = 1e-8
    max_steps: int = 100000
    max_wall_time_s: float = math.inf
    backend: str = "auto"
    error_norm: str = "max"


@dataclass
class TransientResult:
    problem: FullProblem
    x: np.ndarray
    t: float
    steps: int
    status: str  # "steady" | "t_end"
    residual: float
    history: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    dt: float = 0.0


class _Newton:
    """The Newton matrix alpha M_eff - J and its factorisation, kept while they serve."""

    def __init__(self, model: TransientModel, backend: str):
        self.model, self.backend = model, backend
        self.jac = self.meff = self.lu = None
        self.alpha = None
        self.fresh = False
        self.jacobians = self.factorisations = 0

    def refresh(self, x, omega, alpha):
        self.jac = self.model.jacobian(x, omega)
        self.meff = self.model.effective_mass(x, omega)
        self.jacobians += 1
        self.fresh = True
        self.factor(alpha)

    def factor(self, alpha):
        a = (alpha * self.meff - self.jac).tocsc()
        try:
            self.lu = direct.factorize(a, self.backend)
        except direct.SingularMatrix:
            self.lu = None
        self.alpha = alpha
        self.factorisations += 1

    def ready(self, alpha):
        if self.lu is None or self.alpha is None:
            return False
        if abs(alpha / self.alpha - 1.0) > ALPHA_DRIFT:
            self.factor(alpha)
        return self.lu is not None


def bdf_coefficients(ts: list[float], t_new: float) -> tuple[float, np.ndarray]:
    """(alpha, c): x'(t_new) ~ alpha x_new + sum_i c_i x_i over the history times ``ts``
    (the last one or two: BDF1 or variable-step BDF2)."""
    h = t_new - ts[-1]
    if len(ts) == 1:
        return 1.0 / h, np.array([-1.0 / h])
    w = h / (ts[-1] - ts[-2])
    return (1 + 2 * w) / ((1 + w) * h), np.array([w * w / ((1 + w) * h), -(1 + w) / h])


def error_factor(ts: list[float], t_new: float) -> float:
    """C_c / (C_p - C_c): the local error of BDF2 is this times (corrector - predictor), the
    predictor the quadratic through the last three states (constants from x = (t - t_new)^3,
    for which BDF2 and the predictor are not exact)."""
    # in units of the step (the ratio is scale-free): no overflow when t reaches 1e100
    unit = t_new - ts[-1]
    cube = lambda t: ((t - t_new) / unit) ** 3  # noqa: E731
    alpha, c = bdf_coefficients(ts[-2:], t_new)
    xc = -float(np.dot(c, [cube(t) for t in ts[-2:]])) / alpha  # solves alpha x + c.x = x' = 0
    xp = _extrapolate(ts[-3:], [cube(t) for t in ts[-3:]], t_new)
    cc, cp = -xc, -xp
    return cc / (cp - cc)


def _extrapolate(ts, xs, t):
    """Lagrange polynomial through (ts, xs) at t (xs arrays or numbers)."""
    out = 0.0
    for i, ti in enumerate(ts):
        w = 1.0
        for j, tj in enumerate(ts):
            if j != i:
                w *= (t - tj) / (ti - tj)
        out = out + w * xs[i]
    return out


def integrate(prob: FullProblem, x0: np.ndarray, settings: TransientSettings | None = None,
              t0: float = 0.0, on_step=None, past: list | None = None,
              forcing=None) -> TransientResult:
    """Integrate M(x) x' = R(x, Omega x') from (t0, x0) until steady, t_end, or a limit.

    ``on_step(t, x, dt, info)`` hears every accepted step (info: steps, residual, rejected,
    status; returning a reason string stops the run with SolverStopped). ``past``: earlier
    (t, x) of a resumed run (the BDF2 history; the start is then not made consistent).
    Raises SolverError (steps exhausted, no step converges) or SolverStopped (wall time),
    with the last accepted state as ``solution``. ``forcing(t)``: time-dependent momentum
    sources {"x", "y", "z"} (manufactured solutions), set as ``prob.sources`` at each
    step's new time.
    """
    s = settings or TransientSettings()
    t_wall = time.perf_counter()
    model = TransientModel(prob)
    diff = model.differential()
    newton = _Newton(model, s.backend)
    x = np.array(x0, dtype=float)
    if not past:
        x = consistent_start(prob, x)
    if not admissible(prob, x):
        raise SolverError("the initial state of the transient is not admissible (non-finite "
                          "values, contact lines out of order, or a column of zero depth)")
    hist_t, hist_x = [t0], [x.copy()]
    if past:
        hist_t = [t for t, _ in past] + hist_t
        hist_x = [np.asarray(xx, dtype=float) for _, xx in past] + hist_x
    counts = {"rejected": 0, "newton_iterations": 0, "newton_failures": 0}
    history = []
    steps = 0
    status = None
    t = t0
    h = s.fixed_dt or s.dt0
    res = float(np.max(np.abs(prob.residual(x))))

    def result(st):
        counts.update(jacobians=newton.jacobians, factorisations=newton.factorisations)
        return TransientResult(prob, x.copy(), t, steps, st, res, history, dict(counts),
                               time.perf_counter() - t_wall, h)

    def fail(msg, cls=SolverError):
        worst = worst_residual(prob, x)
        return cls(f"{msg} at t = {t:.6g} after {steps} steps: worst steady residual "
                   f"{worst[0]} = {worst[1]:.3e}", solution=result("failed"))

    def step(ts, xs, t_new, polish):
        """x at t_new from the history (ts, xs), or None when Newton fails."""
        if forcing is not None:
            prob.sources = forcing(t_new)
        alpha, c = bdf_coefficients(ts, t_new)
        beta = sum(ci * xi for ci, xi in zip(c, xs[-len(c):]))
        xp = _extrapolate(ts[-3:], xs[-3:], t_new) if len(ts) >= 2 else xs[-1].copy()
        if not admissible(prob, xp):
            xp = xs[-1].copy()
        omega = model.omega_map(xp) @ (alpha * xp + beta)
        if not newton.ready(alpha):
            newton.refresh(xp, omega, alpha)
        for attempt in range(2):
            xn = xp.copy()
            prev = None
            ok = small = False
            for _ in range(NEWTON_MAX):
                g = model.residual(xn, alpha * xn + beta)
                counts["newton_iterations"] += 1
                if not np.all(np.isfinite(g)):
                    break
                if polish and prev is not None and prev <= NEWTON_TOL and \
                        float(np.max(np.abs(g))) <= 0.1 * s.tol:
                    ok = True
                    break
                dx = newton.lu.solve(-g) if newton.lu is not None else None
                if dx is None or not np.all(np.isfinite(dx)):
                    break
                xn = xn + dx
                nd = float(np.sqrt(np.mean((dx / (s.rtol * prob.scales(xn))) ** 2)))
                if prev is not None and prev > 0 and nd / prev > NEWTON_DIVERGE:
                    break
                rate = nd / prev if prev else 0.0
                prev = nd
                small = nd * (rate / (1 - rate) if rate else 1.0) <= NEWTON_TOL
                if small and not polish:
                    ok = True
                    break
            if (ok or small) and admissible(prob, xn):
                if ok or not polish or attempt == 1 or (newton.fresh and newton.alpha == alpha):
                    return xn, xp
                # polishing stalled on a stale matrix (the increments small, the residual
                # above the steady tolerance: at large dt the run would grow dt for ever at
                # that floor): once more with a fresh one
                counts["polish_refresh"] = counts.get("polish_refresh", 0) + 1
                newton.refresh(xp, omega, alpha)
                continue
            counts["newton_failures"] += 1
            if newton.fresh and attempt == 0 and newton.alpha == alpha:
                break
            newton.refresh(xp, omega, alpha)  # a stale matrix: once more with a fresh one
        return None, xp

    def first_step(xs, hh):
        """The first (implicit Euler) step by pseudo-time continuation, or None."""
        sp_ = StepProblem(model, 1.0 / hh, -xs / hh)
        try:
            sol = pseudo_time(sp_, xs, tol=1e-3 * s.tol, max_iter=400, krylov=False,
                              stage="first time step")
        except SolverError:
            return None
        newton.lu = None  # the next step refreshes
        return sol.x

    if forcing is not None:
        prob.sources = forcing(t0)
    res = float(np.max(np.abs(prob.residual(x))))
    while True:
        if res <= s.tol:
            status = "steady"
            break
        if t >= s.t_end * (1 - 1e-12):
            status = "t_end"
            break
        if steps >= s.max_steps:
            raise fail(f"no steady state within {s.max_steps} time steps")
        if time.perf_counter() - t_wall > s.max_wall_time_s:
            raise fail(f"stopped: wall-time limit {s.max_wall_time_s:g} s", SolverStopped)
        h = min(h, s.dt_max, s.t_end - t)
        # solve the step to the steady tolerance near a steady state, and whenever the
        # dynamics is slow against the error tolerance (the state no longer moves, but the
        # Newton tolerance would leave the algebraic rows at their floor)
        polish = res <= 1e3 * s.tol or (not s.fixed_dt and len(history) >= 3
                                        and history[-1][3] < POLISH_ERR)
        xn, xp = step(hist_t, hist_x, t + h, polish)
        if xn is None and steps == 0 and len(hist_t) == 1:
            xn, xp = first_step(hist_x[-1], t + h - hist_t[-1]), hist_x[-1]
        if xn is None and steps == 0 and len(hist_t) == 1 and not s.fixed_dt \
                and h < FIRST_RETRY and not counts.get("first_retry"):
            # an inconsistent start (the asymptotic state at large Fr): the first step
            # projects the velocities with a pressure impulse ~ Fr^2 (divergence) / h, which a
            # smaller step makes larger; try a larger first step once before shrinking
            counts["rejected"] += 1
            counts["first_retry"] = 1
            h = FIRST_RETRY
            continue
        if xn is None:
            if s.fixed_dt:
                raise fail(f"Newton did not converge at the fixed step {h:g}")
            counts["rejected"] += 1
            h *= 0.25
            if h < 1e-12 * max(1.0, abs(t)):
                raise fail("no time step converges (dt below 1e-12)")
            continue
        err = 0.0
        if len(hist_t) >= 3 and not s.fixed_dt:
            k = error_factor(hist_t, t + h)
            e = k * (xn - xp)
            sc = s.rtol * prob.scales(xn)
            we = np.abs(e[diff] / sc[diff])
            err = float(np.max(we) if s.error_norm == "max" else np.sqrt(np.mean(we**2)))
            if err > 1.0:
                counts["rejected"] += 1
                h *= max(MIN_RATIO, SAFETY * err ** (-1 / 3))
                continue
        newton.fresh = False
        t += h
        # the surface's algebraic rows to round-off (Newton leaves them at its tolerance):
        # the contact lines on the edge rows and, under area control, the area exactly
        x = consistent_start(prob, xn) if prob.control == "area" else xn
        steps += 1
        hist_t, hist_x = (hist_t + [t])[-3:], (hist_x + [x.copy()])[-3:]
        res = float(np.max(np.abs(prob.residual(x))))
        history.append((t, h, res, err))
        if on_step is not None:
            stop = on_step(t, x, h, {"steps": steps, "residual": res, "error": err,
                                     "rejected": counts["rejected"]})
            if stop:
                raise fail(f"stopped: {stop}", SolverStopped)
        if not s.fixed_dt:
            grow = MAX_RATIO if err == 0.0 else min(MAX_RATIO, SAFETY * err ** (-1 / 3))
            h = h * max(grow, MIN_RATIO) if len(hist_t) >= 3 else h
    out = result(status)
    out.counts["history_t"] = list(hist_t)
    out.past = list(zip(hist_t, hist_x))
    return out
