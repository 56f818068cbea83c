"""Stages of a run and natural continuation in (eps, Fr, area) from an easy point."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.solvers.full.diagnostics import fold_lines, path_diagnosis, rim_diagnosis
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
    from fvsolver.solvers.full.newton_multigrid import auto_linear

    # auto: a small (reduced) problem gets the LU
    return linear is Linear or linear is auto_linear or getattr(linear, "func", None) is Linear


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
#: a leg's natural continuation gives up below this fraction of the leg
MIN_STEP = 1.0 / 256


def _pt(p) -> str:
    a = "" if p[2] is None else f", area {p[2]:.4g}"
    return f"(eps, Fr) = ({p[0]:.4g}, {p[1]:.6g}){a}"


class _NoDirectTry(Exception):
    """No direct solve at the target: the path starts at once."""


def path_legs(origin: tuple, target: tuple) -> list[tuple]:
    """The straight legs (from, to) of the path from ``origin`` to ``target``, points (eps,
    Fr, area): first eps (and the area) at the origin's Fr, then Fr at the target's eps and
    area, so that the path reaches the target's Fr at the target's eps; a leg of zero length
    is left out."""
    (e0, f0, a0), (e1, f1, a1) = origin, target
    corner = (e1, f0, a1)
    legs = [(origin, corner)] if (e0, a0) != (e1, a1) else []
    return legs + ([(corner, target)] if f0 != f1 else [])


def leg_text(p, q) -> str:
    """'in Fr at eps = 0.09', 'in eps at Fr = 0', ...: what a leg moves and keeps."""
    names = ("eps", "Fr", "area")
    moves = [n for n, a, b in zip(names, p, q) if a != b]
    kept = [f"{n} = {a:.4g}" for n, a, b in zip(names[:2], p, q) if a == b]
    return f"in {' and '.join(moves)}" + (f" at {', '.join(kept)}" if kept else "")


def solve_continued(make, target: tuple, x0, half, easy_start, record, stage=None,
                     start=None, continuation: bool = True, arclength: bool = False,
                     from_scratch: bool = True, **kw) -> FullSolution:
    """Solve make(eps, Fr, area) at ``target`` from x0 (area None: flux control); if that
    fails, by natural continuation from an origin along :func:`path_legs` (eps first, then
    Fr at the target's eps), the step halved on failure and doubled on success.

    The origin is ``start = (x, (eps, Fr, area), name)``, a state near the steady state at
    another point (a coarser grid's, a checkpoint's), solved there first; when there is none
    or it fails, and ``from_scratch``, the easy end (min(eps, CONTINUATION_EPS), 0, flux
    control), started from the asymptotic solution there (the area, if controlled, from the
    area of that first solution); without ``from_scratch`` (a checkpoint) a start at another
    point is continued at once, with no direct try at the target, and a start that fails
    raises. ``record`` receives the (eps, Fr) points passed; ``stage`` (a Stage at the
    target) labels each solve. With ``arclength`` (on the final grid) the first failed step
    of a leg hands over to pseudo-arclength continuation (:func:`_walk`): on the last leg,
    in Fr at the target's eps, so a fold it locates is the fold of the case's eps. A path
    that ends raises SolverError saying where and why (:func:`_failure`); its solution is
    the last state reached, with its parameters in ``note`` and ``counts["point"]``, and a
    located fold in ``counts["fold"]``. SolverStopped (the wall-time limit) is never
    retried."""
    final = {k: v for k, v in kw.items() if k in ("on_good_state", "callback")}
    base = {k: v for k, v in kw.items() if k not in final}
    target = tuple(target)
    eps, fr, area = target

    def label(e, f, a, cont=True):
        if stage is None:
            return ""
        return Stage(stage.nsigma, stage.ny, stage.level, stage.levels, e, f, a, cont,
                     stage.regularisation)

    # from a state at another point of its own (a checkpoint), the path is the way there
    direct = not (continuation and start is not None and not from_scratch
                  and tuple(start[1]) != target)
    try:
        if not direct:
            raise _NoDirectTry
        return solve_level(make(*target), x0, half, stage=label(*target, False), **base,
                           **final)
    except SolverStopped:
        raise
    except (SolverError, _NoDirectTry) as exc:
        first = exc if direct else None
        if not continuation:  # a close start that failed: no path from the easy end
            raise
        sol = origin = None
        if start is not None:
            xs, point, name = start
            point = tuple(point)
            why = first
            if point != target:  # else the direct try was that solve
                try:
                    sol = solve_level(make(*point), xs, half, stage=label(*point), **base)
                    origin = (point, name)
                except SolverStopped:
                    raise
                except SolverError as err:
                    why = err
            if sol is None and not from_scratch:
                raise SolverError(f"{name} does not converge at its own {_pt(point)} with "
                                  f"these values ({why})") from None
        if sol is None and not from_scratch:
            raise
        if sol is None:
            easy = (min(eps, CONTINUATION_EPS), 0.0, None)
            if easy == target:
                raise
            try:
                sol = solve_level(make(*easy), easy_start(easy[0]), half, stage=label(*easy),
                                  **base)
            except SolverStopped:
                raise
            except SolverError:
                raise first from None
            origin = (easy, "the asymptotic solution")
        p0 = origin[0]
        if area is not None and p0[2] is None:
            p0 = (p0[0], p0[1], sol.problem.area_of(sol.x))
        legs = path_legs(p0, target)
        if not legs:  # the origin is the target (a direct try failed there)
            raise SolverError(str(first)) from None
        path = (first, p0, origin[1], legs)
        record.append(p0[:2])
        x, start_state = sol.x, (sol.problem, sol.x)
        for k, leg in enumerate(legs):
            last_leg = k == len(legs) - 1
            sol = _walk(make, leg, x, half, label, record, base, final if last_leg else {},
                        arclength and (stage is None or stage.final_grid), path, start_state,
                        target)
            x = sol.x
        return sol


def _walk(make, leg, x, half, label, record, base, final, arclength, path, start_state,
          target) -> FullSolution:
    """Natural continuation along one straight leg from its steady state x; the solution at
    the leg's end. With ``arclength``, the first failed step hands over to pseudo-arclength
    continuation from the last steady state (:func:`_arclength`: it reaches the leg's end,
    or locates a fold, which ends the path); if it does neither, natural continuation goes
    on, the step halved down to MIN_STEP of the leg."""
    (pa, pb) = leg

    def at(lam):
        a = None if pb[2] is None else pa[2] + lam * (pb[2] - pa[2])
        return pa[0] + lam * (pb[0] - pa[0]), pa[1] + lam * (pb[1] - pa[1]), a

    lam, dl, arc_text = 0.0, 0.25, None
    while lam < 1.0:
        step = min(dl, 1.0 - lam)
        l2 = lam + step
        try:
            sol = solve_level(make(*at(l2)), x, half,
                              stage=label(*at(l2), l2 < 1.0 or pb != target),
                              **base, **(final if l2 == 1.0 else {}))
        except SolverStopped as exc:
            if exc.solution is not None:
                exc.solution.note = (f"not a steady state: stopped during the solve at "
                                     f"{_pt(at(l2))} from the steady state of the "
                                     f"continuation at {_pt(at(lam))}")
            raise
        except SolverError:
            dl = step / 2
            if arclength and arc_text is None:
                sol, arc_text = _arclength(make, leg, at, lam, x, half, label, record, base,
                                           final, path, start_state, target)
                if sol is not None:
                    return sol
            elif dl < MIN_STEP:
                _ended(make, leg, at(lam), x, path, start_state, arc_text or "", None)
            continue
        lam, x = l2, sol.x
        record.append(at(l2)[:2])
        dl = 2 * step
    return sol


def _arclength(make, leg, at, lam, x, half, label, record, base, final, path, start_state,
               target):
    """Pseudo-arclength continuation along the leg from its steady state (lam, x): (the
    solution at the leg's end, text) when the branch reaches it; a located fold raises the
    path's SolverError (:func:`_ended`); otherwise (None, text saying why it ended)."""
    from fvsolver.solvers.full.fold_fallback import path_fallback

    try:
        xa, text, fold = path_fallback(make, at, lam, x, half, base.get("tol", 1e-8))
    except SolverStopped:
        raise
    except (SolverError, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        return None, f"; pseudo-arclength continuation failed: {exc}"
    if fold is not None:  # the path ends; its last state is the branch's nearest the fold
        reached = at(lam)
        if fold.before is not None and fold.before[0] > lam:
            lam, x = fold.before
        _ended(make, leg, at(lam), x, path, start_state, "", fold, reached=reached)
    if xa is None:
        return None, text
    pb = leg[1]
    sol = solve_level(make(*pb), xa, half, stage=label(*pb, pb != target), **base, **final)
    sol.counts["arclength"] = text
    record.append(pb[:2])
    return sol, text


def _ended(make, leg, point, x, path, start_state, extra, fold, reached=None):
    """Raise the SolverError of a path that ends at ``point`` (its steady state x): its
    solution is that state (``counts["point"]``; ``counts["fold"]`` at a located fold);
    ``reached``: where natural continuation stopped (default ``point``)."""
    p1 = make(*point)
    last = FullSolution(p1, x, 0, float(np.max(np.abs(p1.residual(x)))),
                        p1.residual_norms(x), [], 0.0,
                        note=f"steady state of the continuation at {_pt(point)}")
    last.counts["point"] = point
    p0 = start_state[0]
    p0 = p0.full if isinstance(p0, HalfProblem) else p0
    ratio, diag = path_diagnosis(p0, start_state[1], p1, x)
    rim = rim_diagnosis(p1, x)
    last.counts["sigma_min_ratio"] = ratio
    if fold is not None:
        last.counts["fold"] = tuple(fold.point)
    raise SolverError(_failure(path, leg, reached or point, diag + rim + extra, rim, fold),
                      solution=last) from None


def _failure(path, leg, reached, diag, rim, fold) -> str:
    """The message of a path that ends: the direct try's failure, the path, and where and
    why it ended (at a fold: the fold, where its mode lives, what may move it), as lines
    under 120 characters."""
    first, p0, name, legs = path
    route = ", then ".join(leg_text(p, q) for p, q in legs)
    if first is None:  # no direct try (a path from a checkpoint's own point)
        first = f"no steady state reached at the target {_pt(legs[-1][1])}"
    lines = textwrap.wrap(str(first), 110, initial_indent=" " * 24)  # after "fvsolver: ..."
    lines[0] = lines[0].lstrip()
    lines += textwrap.wrap(f"natural continuation from {name} at {_pt(p0)}, {route}, reached "
                           f"{_pt(reached)} but no further", 110)
    if fold is None:
        lines += textwrap.wrap((diag or ": the steady branch may turn back there").lstrip(
            "; :"), 110)
        return "\n  ".join(lines)
    moving = leg_text(*leg)
    sm = "" if fold.sigma_min is None else f"; smallest singular value {fold.sigma_min:.3g}"
    lines.append(f"pseudo-arclength continuation from there finds a fold of the steady branch at "
                 f"{_pt(fold.point)}")
    lines += textwrap.wrap(f"(continued {moving}{sm}): no steady state beyond it on this "
                           "branch", 110)
    if rim:
        lines += textwrap.wrap(rim.lstrip("; "), 110)
    lines += fold_lines(fold.problem, fold.x, fold.null_vector)
    return "\n  ".join(lines)
