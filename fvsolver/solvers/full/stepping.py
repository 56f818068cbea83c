"""Implicit pseudo-time stepping to a steady state (pseudo-transient continuation), and
what a solve reports."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic
from fvsolver.errors import SolverError
from fvsolver.solvers.full.linear import Linear
from fvsolver.solvers.full.problem import FullProblem


@dataclass
class StepReport:
    iteration: int
    dtau: float
    norms: dict
    wall_s: float


@dataclass
class FullSolution:
    problem: FullProblem
    x: np.ndarray
    iterations: int
    residual: float
    norms: dict
    history: list
    wall_time_s: float
    asymptotic: Asymptotic | None = None
    counts: dict = field(default_factory=dict)
    #: what the state is when it is not the steady state of ``problem`` (a failed run)
    note: str = ""

    @property
    def state(self) -> dict:
        return self.problem.unpack(self.x)

    def fields(self):
        return self.problem.fields(self.x)

    @property
    def y_left(self) -> float:
        return float(self.state["yl"])

    @property
    def y_right(self) -> float:
        return float(self.state["yr"])


#: a solve stalls when STALL_TRIES tries (accepted or rejected steps) pass without the RMS
#: residual falling below STALL_FACTOR times its value at the start of the window (slow
#: pseudo-transient phases of hard continuation points still fall by ~50 % in 50 tries)
STALL_TRIES = 100
STALL_FACTOR = 0.9


class Monitor:
    """What a solve reports, and when it must stop; this base does nothing.

    ``stage`` is called when a solve (one grid of the sequence, one continuation point)
    starts, ``step`` after each accepted step, ``rejected`` after each rejected try, ``done``
    when the solve converged and ``failed`` when it did not; ``expired`` returns a reason to
    stop the whole run now (the wall-time limit), or None. ``prob`` may be a HalfProblem:
    ``prob.expand(x)`` is then the whole state.
    """

    def stage(self, label, prob, x):
        pass

    def step(self, label, prob, x, report):
        pass

    def rejected(self, label, it, dtau, why):
        pass

    def done(self, label, sol):
        pass

    def failed(self, label, exc):
        pass

    def expired(self):
        return None


class SolverStopped(SolverError):
    """The run must end now (wall-time limit): no continuation may retry."""


#: the damping factors tried along a rejected step of a fresh Jacobian, before dtau is cut
LINE_SEARCH = (0.5, 0.25, 0.125)


def pseudo_time(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                dtau0: float = 1.0, dtau_max: float = 1e12, callback=None,
                on_good_state=None, krylov: bool = True, monitor: Monitor | None = None,
                stage: str = "", linear=None) -> FullSolution:
    """Implicit pseudo-time steps with SER growth of dtau until max|R| <= tol.

    ``callback(StepReport)`` is called after every step; ``on_good_state(x, it)`` with every
    accepted state (for checkpoints). ``krylov = False`` makes every step a direct solve with
    a fresh Jacobian; ``linear(prob, mass)`` makes the linear solver (default
    :class:`~fvsolver.solvers.full.linear.Linear`; same interface:
    :class:`~fvsolver.solvers.full.column_multigrid.MultigridLinear`). At most ``max_iter``
    tries (accepted and rejected steps together), so the work is bounded; ``STALL_TRIES``
    tries without a decrease of the RMS residual by ``1 - STALL_FACTOR`` end the solve as
    stalled. Raises SolverError naming the worst residual block, the step and ``stage``.
    """
    t0 = time.perf_counter()
    mon = monitor if monitor is not None else Monitor()
    where = f" ({stage})" if stage else ""
    x = x0.copy()
    mass = prob.mass()
    if not admissible(prob, x):
        raise SolverError(f"the initial state{where} is not admissible (non-finite values, "
                          "contact lines out of order, or a column of zero or negative depth)")
    r = prob.residual(x)
    if not np.all(np.isfinite(r)):
        raise SolverError(f"the initial state{where} gives a non-finite residual")
    mon.stage(stage, prob, x)
    norm = float(np.max(np.abs(r)))
    dtau = dtau0
    history = []
    it = tries = rejections = damped = 0
    merit = float(np.sqrt(np.mean(r**2)))
    mark, mark_try = merit, 0  # stall window: the RMS residual must fall within it
    first_dtau = None
    lin = (linear or Linear)(prob, mass)

    def fail(msg, cls=SolverError):
        worst = worst_residual(prob, x)
        sol = FullSolution(prob, x, it, norm, prob.residual_norms(x), history,
                           time.perf_counter() - t0,
                           counts={"tries": tries, "rejected": rejections})
        exc = cls(f"{msg}{where}: worst residual {worst[0]} = {worst[1]:.3e} at pseudo-time "
                  f"step {it}", solution=sol)
        mon.failed(stage, exc)
        return exc

    while norm > tol and tries < max_iter:
        it += 1
        if lin.lu is None or not krylov:
            lin.refresh(x, r, dtau)
        # an implicit step; rejected unless the RMS residual decreases: first with a fresh
        # Jacobian, then with dtau cut
        rejected = False
        accepted = False
        for _ in range(20):
            reason = mon.expired()
            if reason:
                raise fail(f"stopped: {reason}", SolverStopped)
            dx = lin.solve(x, r, dtau)  # None: singular, or GMRES did not converge
            if dx is None and not lin.fresh:  # GMRES did not converge: a fresh Jacobian
                lin.refresh(x, r, dtau)
                continue
            tries += 1
            xn = x + dx if dx is not None else None
            why = "singular"
            if xn is not None:
                why = "inadmissible state"
                if admissible(prob, xn):
                    rn = prob.residual(xn)
                    why = "non-finite residual"
                    if np.all(np.isfinite(rn)):
                        mn = float(np.sqrt(np.mean(rn**2)))
                        if mn < merit:
                            accepted = True
                            break
                        why = f"RMS residual {mn:.3e} >= {merit:.3e}"
            if dx is not None and lin.fresh:
                # a fresh Jacobian's step that overshoots: backtrack along it before cutting
                # dtau (a damped step keeps the fixed point; a run whose steps are all
                # accepted is unchanged)
                for alpha in LINE_SEARCH:
                    xa = x + alpha * dx
                    if not admissible(prob, xa):
                        continue
                    ra = prob.residual(xa)
                    if not np.all(np.isfinite(ra)):
                        continue
                    ma = float(np.sqrt(np.mean(ra**2)))
                    if ma < merit:
                        xn, rn, mn, accepted, rejected = xa, ra, ma, True, True
                        damped += 1
                        break
                if accepted:
                    break
            rejections += 1
            mon.rejected(stage, it, dtau, why)
            if tries >= max_iter:
                break
            if not lin.fresh:
                lin.refresh(x, r, dtau)
                continue
            dtau = min(dtau, 1e3) / 4.0
            rejected = True
        if not accepted:
            if tries >= max_iter:
                it -= 1
                break
            raise fail(f"pseudo-time step {it}: no step reduces the residual (dtau down to "
                       f"{dtau:.3g}, {rejections} rejected tries)")
        lin.fresh = False
        if first_dtau is None:
            first_dtau = dtau
        nn = float(np.max(np.abs(rn)))
        # switched evolution relaxation, growing at least twofold after a clean step
        if not rejected:
            dtau = min(dtau * max(merit / mn, 2.0), dtau_max)
        merit = mn
        x, r, norm = xn, rn, nn
        history.append((it, dtau, norm))
        if on_good_state is not None:
            on_good_state(x, it)
        report = StepReport(it, dtau, prob.residual_norms(x), time.perf_counter() - t0)
        mon.step(stage, prob, x, report)
        if callback is not None:
            callback(report)
        if merit <= STALL_FACTOR * mark:
            mark, mark_try = merit, tries
        elif tries - mark_try >= STALL_TRIES and norm > tol:
            raise fail(f"stalled: the RMS residual fell by less than "
                       f"{100 * (1 - STALL_FACTOR):.0f} % in {tries - mark_try} tries (steps "
                       f"and rejected steps; {merit:.3e} against {mark:.3e})")
    norms = prob.residual_norms(x)
    sol = FullSolution(prob, x, it, norm, norms, history, time.perf_counter() - t0)
    sol.counts = {"jacobians": lin.jacobians, "factorisations": lin.factorisations,
                  "krylov_iterations": lin.krylov_iterations, "tries": tries,
                  "rejected": rejections, "damped": damped, "first_dtau": first_dtau,
                  "last_dtau": dtau}
    if norm > tol:
        worst = worst_residual(prob, x)
        exc = SolverError(f"no steady state after {it} pseudo-time steps{where} ({tries} tries "
                          f"of at most {max_iter}, {rejections} rejected): {worst[0]} residual "
                          f"{worst[1]:.3e} > tolerance {tol:g}", solution=sol)
        mon.failed(stage, exc)
        raise exc
    mon.done(stage, sol)
    return sol


def admissible(prob: FullProblem, x: np.ndarray) -> bool:
    """Contact lines ordered and inside the channel, depth positive at every centre."""
    f = prob.unpack(x)
    if not (np.all(np.isfinite(x)) and f["yr"] > f["yl"]):
        return False
    b = np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    return bool(np.all(f["s"] - b > 0))


def worst_residual(prob: FullProblem, x: np.ndarray) -> tuple[str, float]:
    norms = prob.residual_norms(x)
    name = max(norms, key=norms.get)
    return name, norms[name]


def pseudo_time_with(linear_cls, options: dict | None, prob, x0: np.ndarray, **kw):
    """(FullSolution, the back-end): :func:`pseudo_time` with ``linear_cls(prob, mass,
    **options)`` as its linear solver (the iterative back-ends' ``solve_*`` entry points);
    ``kw`` as for :func:`pseudo_time`."""
    made = []

    def factory(p, mass):
        lin = linear_cls(p, mass, **(options or {}))
        made.append(lin)
        return lin

    return pseudo_time(prob, x0, linear=factory, **kw), made[0]

