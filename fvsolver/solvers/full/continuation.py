"""Stages of a run and natural continuation in (eps, Fr, area) from an easy point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.solvers.full.diagnostics import path_diagnosis, rim_diagnosis
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.reduced import ReducedProblem, reducible
from fvsolver.solvers.full.stepping import FullSolution, SolverStopped, pseudo_time


@dataclass(frozen=True)
class Stage:
    """One solve of a run: a grid of the sequence (level of levels) at (eps, Fr, area);
    ``continuation`` when those are an intermediate point of a continuation path rather
    than the target."""

    nsigma: int
    ny: int
    level: int
    levels: int
    epsilon: float
    froude: float
    area: float | None = None
    continuation: bool = False
    #: a rung of the regularisation ladder above the case's delta (None: the case's delta)
    regularisation: float | None = None

    @property
    def final_grid(self) -> bool:
        return self.level == self.levels

    @property
    def kind(self) -> str:
        """'coarse', 'continuation' (a point on the final grid) or 'final'."""
        if not self.final_grid:
            return "coarse"
        return ("continuation" if (self.continuation or self.regularisation is not None)
                else "final")

    @property
    def point(self) -> str:
        a = "" if self.area is None else f", area {self.area:.4g}"
        d = "" if self.regularisation is None else f", regularisation {self.regularisation:.0e}"
        return f"(eps, Fr) = ({self.epsilon:.4g}, {self.froude:.4g}){a}{d}"

    def __str__(self) -> str:
        g = (f"{'final' if self.final_grid else 'coarse'} grid {self.ny} x {self.nsigma} "
             f"(ny x nsigma, {self.level} of {self.levels})")
        if self.continuation:
            return g + f", continuation point {self.point}"
        if self.regularisation is not None:
            return g + f", regularisation ladder at delta = {self.regularisation:.0e}"
        return g


def solve_level(prob: FullProblem, x0: np.ndarray, half: bool, on_good_state=None,
                 **kw) -> FullSolution:
    """pseudo_time on ``prob``: reduced to u and the fill level when it has no normal
    stresses (:mod:`fvsolver.solvers.full.reduced`; the full rows are checked at the end),
    else on its left half (exact mirror symmetry) when ``half``; the solution (and every
    state passed on) is always the full one."""
    if reducible(prob) and (kw.get("linear") is None or _direct(kw["linear"])):
        sol = _on_subproblem(ReducedProblem(prob), prob, x0, on_good_state, **kw)
        if max(sol.norms.values()) <= kw.get("tol", 1e-8):  # every full row holds
            sol.residual = max(sol.norms.values())
            sol.counts["reduced"] = True
            return sol
    if not half:
        return pseudo_time(prob, x0, on_good_state=on_good_state, **kw)
    sol = _on_subproblem(HalfProblem(prob), prob, x0, on_good_state, **kw)
    sol.counts["half_domain"] = True
    return sol


def _direct(linear) -> bool:
    """Whether the linear solver factory is the LU-based one (the reduced problem is small
    and not a FullProblem: the multigrid preconditioners do not apply to it)."""
    from fvsolver.solvers.full.linear import Linear

    return linear is Linear or getattr(linear, "func", None) is Linear


def _on_subproblem(sub, prob: FullProblem, x0: np.ndarray, on_good_state, **kw):
    """pseudo_time on ``sub`` (a HalfProblem or ReducedProblem of ``prob``: ``restrict`` and
    ``expand`` map the states), as a solution of ``prob`` with the full residual norms;
    every state passed on and the state of a failure are full ones."""
    good = None
    if on_good_state is not None:
        def good(xs, it):
            on_good_state(sub.expand(xs), it)
    try:
        sol = pseudo_time(sub, sub.restrict(x0), on_good_state=good, **kw)
    except SolverError as exc:
        if exc.solution is not None:
            s = exc.solution
            exc.solution = FullSolution(prob, sub.expand(s.x), s.iterations, s.residual,
                                        s.norms, s.history, s.wall_time_s, counts=s.counts)
        raise
    x = sub.expand(sol.x)
    return FullSolution(prob, x, sol.iterations, sol.residual, prob.residual_norms(x),
                        sol.history, sol.wall_time_s, counts=dict(sol.counts))


#: the easy end of a continuation path: eps at most this, Fr = 0
CONTINUATION_EPS = 0.02


def solve_continued(make, target: tuple, x0, half, easy_start, record, stage=None,
                     start=None, continuation: bool = True, arclength: bool = False,
                     **kw) -> FullSolution:
    """Solve make(eps, Fr, area) at ``target`` from x0 (area None: flux control); if that
    fails, by natural continuation from (min(eps, CONTINUATION_EPS), 0, flux control),
    started from the asymptotic solution there, along a straight path to the target (the
    area, if controlled, from the area of that first solution), the step halved on failure
    and doubled on success. ``record`` receives the (eps, Fr) points passed; ``stage`` (a
    Stage at the target) labels each solve. A path that stalls raises SolverError saying
    where; its solution is the last state reached, with its parameters in ``note``.
    ``start = (x, (eps, Fr, area))``, a state near the steady state at another point (from
    a coarser grid), makes the path start there first, and from the easy end only if that
    fails. SolverStopped (the wall-time limit) is never retried."""
    final = {k: v for k, v in kw.items() if k in ("on_good_state", "callback")}
    base = {k: v for k, v in kw.items() if k not in final}
    eps, fr, area = target

    def label(e, f, a, cont=True):
        if stage is None:
            return ""
        return Stage(stage.nsigma, stage.ny, stage.level, stage.levels, e, f, a, cont,
                     stage.regularisation)

    try:
        return solve_level(make(eps, fr, area), x0, half, stage=label(eps, fr, area, False),
                            **base, **final)
    except SolverStopped:
        raise
    except SolverError as first:
        if not continuation:  # a close start that failed: no path from the easy end
            raise
        eps0, fr0 = min(eps, CONTINUATION_EPS), 0.0
        sol = None
        if start is not None:
            xs, (e_s, f_s, a_s) = start
            try:
                sol = solve_level(make(e_s, f_s, a_s), xs, half, stage=label(e_s, f_s, a_s),
                                   **base)
                eps0, fr0 = e_s, f_s
            except SolverStopped:
                raise
            except SolverError:
                sol = None
        if sol is None:
            if eps0 == eps and fr == 0.0 and area is None:
                raise
            try:
                sol = solve_level(make(eps0, 0.0, None), easy_start(eps0), half,
                                   stage=label(eps0, 0.0, None), **base)
            except SolverStopped:
                raise
            except SolverError:
                raise first from None
        a0 = sol.problem.area_of(sol.x) if area is not None else None

        def at(lam):
            a = None if area is None else a0 + lam * (area - a0)
            return eps0 + lam * (eps - eps0), fr0 + lam * (fr - fr0), a

        lam, dl, x = 0.0, 0.25, sol.x
        start_state = (sol.problem, sol.x)
        record.append((eps0, fr0))
        while lam < 1.0:
            step = min(dl, 1.0 - lam)
            l2 = lam + step
            try:
                sol = solve_level(make(*at(l2)), x, half, stage=label(*at(l2), l2 < 1.0),
                                   **base, **(final if l2 == 1.0 else {}))
            except SolverStopped as exc:
                if exc.solution is not None:
                    exc.solution.note = (f"not a steady state: stopped during the solve at "
                                         f"{label(*at(l2), True).point} from the steady state "
                                         f"of the continuation at {label(*at(lam)).point}")
                raise
            except SolverError:
                dl = step / 2
                if dl < 1.0 / 256:
                    e1, f1, a1 = at(lam)
                    p1 = make(e1, f1, a1)
                    where = f"(eps, Fr) = ({e1:.4g}, {f1:.4g})" + (
                        "" if a1 is None else f", area {a1:.4g}")
                    last = FullSolution(p1, x, 0, float(np.max(np.abs(p1.residual(x)))),
                                        p1.residual_norms(x), [], 0.0,
                                        note=f"steady state of the continuation at {where}")
                    last.counts["point"] = (e1, f1, a1)
                    p0 = start_state[0]
                    p0 = p0.full if isinstance(p0, HalfProblem) else p0
                    ratio, diag = path_diagnosis(p0, start_state[1], p1, x)
                    rim = rim_diagnosis(p1, x)
                    diag += rim
                    if arclength and (stage is None or stage.final_grid):
                        from fvsolver.solvers.full.arclength import path_fallback

                        try:
                            xa, text = path_fallback(make, at, lam, x, half,
                                                     base.get("tol", 1e-8))
                        except SolverStopped:
                            raise
                        except (SolverError, RuntimeError, ValueError,
                                np.linalg.LinAlgError) as exc:
                            xa, text = None, f"; pseudo-arclength continuation failed: {exc}"
                        if xa is not None:
                            sol = solve_level(make(*at(1.0)), xa, half,
                                              stage=label(*at(1.0), False), **base, **final)
                            sol.counts["arclength"] = text
                            record.append(at(1.0)[:2])
                            return sol
                        if "finds a fold" in text:  # the fold, not the path's end, says it
                            diag = rim + text
                        else:
                            diag += text
                    last.counts["sigma_min_ratio"] = ratio
                    raise SolverError(
                        f"{first}; continuation from (eps, Fr) = ({eps0:.4g}, {fr0:.4g}) reached "
                        f"{where} but no further"
                        f"{diag or ': the steady branch may turn back there'}",
                        solution=last) from None
                continue
            lam, x = l2, sol.x
            record.append(at(l2)[:2])
            dl = 2 * step
        return sol
