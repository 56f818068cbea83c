"""The full solver's driver: regularisation ladder, grid sequence and continuation."""

from __future__ import annotations

import functools
import textwrap
import time

import numpy as np

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import InputError, SolverError
from fvsolver.model.channel import Channel
from fvsolver.model.rheology import Rheology
from fvsolver.model.wellposed import static_zones_expected, threshold_margin
from fvsolver.options import WHOLE_DOMAIN_LINEAR
from fvsolver.solvers import direct
from fvsolver.solvers.full.continuation import Stage, solve_continued, solve_level
from fvsolver.solvers.full.linear import Linear
from fvsolver.solvers.full.problem import FullProblem
from fvsolver.solvers.full.settings import SolverSettings
from fvsolver.solvers.full.starts import grid_sequence, initial_state, next_dtau, prolong
from fvsolver.solvers.full.stepping import FullSolution, Monitor, SolverStopped, admissible

#: the regularisation ladder starts here (decades down to the case's delta)
LADDER_START = 1e-3
#: after a failure, the ladder is tried for yield laws at most this far above the threshold
LADDER_RETRY_MARGIN = 0.25


def linear_solver(name: str):
    """The factory ``linear(prob, mass)`` of the implicit steps' linear solver ``name`` (a
    SolverSettings.linear); an unavailable back-end is an InputError that says how to get it."""
    if name == "multigrid":
        from fvsolver.solvers.full.column_multigrid import MultigridLinear

        return MultigridLinear
    if name == "projection":  # method = "projection" (docs/projection.md)
        from fvsolver.solvers.full.projection import ProjectionLinear

        return ProjectionLinear
    if name == "newton-multigrid":
        from fvsolver.solvers.full.newton_multigrid import NewtonMultigridLinear

        return NewtonMultigridLinear
    if name == "auto":
        from fvsolver.solvers.full.newton_multigrid import auto_linear

        return auto_linear
    try:
        backend = direct.resolve(name)
    except ValueError as exc:
        raise InputError(str(exc), key="solver.linear") from None
    return functools.partial(Linear, backend=backend)


def regularisation_ladder(delta: float) -> list[float]:
    """LADDER_START, then decades down to (and ending at) ``delta``."""
    out, d = [], LADDER_START
    while d > delta * (1 + 1e-9) and d > 1e-9:  # delta = 0 ends the decades at 1e-9
        out.append(d)
        d /= 10.0
    return out + [delta]


def solve_full(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
               froude: float = 0.0, ny: int = 32, nsigma: int = 16, I_char: float | None = None,
               settings: SolverSettings | None = None, *, x0: np.ndarray | None = None,
               callback=None, on_good_state=None, monitor: Monitor | None = None,
               x0_point: tuple | None = None, x0_name: str = "the given starting state",
               warn=None, **options) -> FullSolution:
    """Steady full solution; :func:`_solve_full_at` at ``delta``, or by the regularisation
    ladder.

    A law with a yield stress ratio (mu1(0) > 0: Jop, constant, linear) on a slope just above
    its flow threshold has static zones (at the base of a deep centre), where |D| -> 0 and the
    regularised stress mu1 p D/sqrt(|D|^2 + delta^2) is a viscous fluid of viscosity
    mu1 p/delta: at delta = 1e-6 no step from the asymptotic start converges. The ladder
    solves at delta = 1e-3 first (with the grid sequence), then at each decade down to
    ``delta`` from the previous state (measured: theta = 20 deg on the reference laws, 64x16,
    converges at every rung; the width 1.7615, 1.7736, 1.7741, 1.7741 at delta = 1e-3 ... 1e-6).
    ``ladder``: True always, False never, None (default) when static zones are expected
    (:func:`static_zones_expected`), and as a second try after a failure for a law with a
    yield stress ratio at most LADDER_RETRY_MARGIN above its threshold. A rung that fails
    raises SolverError whose solution is the steady state of the last rung reached.

    A given ``x0`` (a checkpoint) with ``x0_point = (eps, Fr, area)``, where x0 is (near)
    a steady state, other than the target is continued from there (``x0_name`` names it in
    messages; :func:`solve_continued`): solved at its own point, then natural continuation
    in the parameters that differ, then pseudo-arclength continuation; without a point, or
    at the target's, it is solved at the target directly. A fold located on that path ends
    the run (SolverError). Any other failure is followed by a fresh start (grid sequence
    from the asymptotic solution), announced through ``warn(text)`` with the reason
    (``counts["fresh_start_after"]`` records it).

    ``settings`` (a :class:`SolverSettings`; default, the defaults) says how; ``options`` are
    changes to it by name (``tol=1e-10``, ``sequence=False``). ``callback(StepReport)`` hears
    every step of the final solve, ``on_good_state(x, it)`` every accepted state (checkpoints),
    ``monitor`` (a Monitor) every stage and step, and may stop the run.
    """
    settings = (settings or SolverSettings()).replace(**options)
    delta, ladder = settings.delta, settings.ladder
    args = dict(froude=froude, ny=ny, nsigma=nsigma, I_char=I_char, callback=callback,
                on_good_state=on_good_state, monitor=monitor)
    given = dict(x0_point=None if x0_point is None else tuple(x0_point), x0_name=x0_name)
    rungs = regularisation_ladder(delta)
    use = ladder if ladder is not None else static_zones_expected(rheology, theta)
    if x0 is not None and not use:
        # a given start (a checkpoint, perhaps of a very different scene): if it leads
        # nowhere, start afresh from the asymptotic solution (with the grid sequence)
        try:
            return _solve_full_at(channel, rheology, theta, epsilon, settings, x0=x0, **args,
                                  **given)
        except SolverStopped:
            raise
        except SolverError as exc:
            if exc.solution is not None and "fold" in exc.solution.counts:
                raise  # the branch from the given start turns back: a fresh start finds that
            why = " ".join(str(exc).split())[:300]
            if warn is not None:
                warn("\n  ".join(textwrap.wrap(
                    f"warning: {x0_name} led nowhere ({why}); starting afresh from the "
                    "asymptotic solution (grid sequence)", 110)))
            sol = solve_full(channel, rheology, theta, epsilon, settings=settings, x0=None,
                             **args)
            sol.counts["fresh_start_after"] = str(exc)
            return sol
    if len(rungs) == 1 or ladder is False:
        return _solve_full_at(channel, rheology, theta, epsilon, settings, x0=x0, **args)
    if not use:
        try:
            return _solve_full_at(channel, rheology, theta, epsilon, settings, x0=x0, **args)
        except SolverStopped:
            raise
        except SolverError as exc:
            m = threshold_margin(rheology, theta)
            if m is None or m > LADDER_RETRY_MARGIN:  # far above the threshold: not the yield
                raise
            first = exc
    else:
        first = None
    t0 = time.perf_counter()
    sol, x = None, x0
    for k, d in enumerate(rungs):
        rung = None if d == delta else d
        try:
            rung_settings = settings.replace(delta=d, sequence=settings.sequence and x is None,
                                             continuation=x is None)
            sol = _solve_full_at(channel, rheology, theta, epsilon, rung_settings, x0=x,
                                 rung=rung, **{**args,
                                               "callback": callback if rung is None else None,
                                               "on_good_state": (on_good_state if rung is None
                                                                 else None)})
        except SolverStopped:
            raise
        except SolverError as exc:
            m = threshold_margin(rheology, theta)
            why = (f"the slope is {100 * m:.3g} % above the flow threshold mu1(0)/C(0) = "
                   f"{float(rheology.mu1(0.0) / rheology.C(0.0)):.4g} of these laws, so "
                   "static zones are expected where lateral shear lowers the basal stress "
                   "ratio below it; there the regularised stress is a fluid of viscosity "
                   "mu1 p/delta" if m is not None else
                   "the regularisation ladder")
            if sol is None:  # not even the first rung: the first error says most
                raise (exc if first is None else first) from None
            raise SolverError(
                f"{exc} (regularisation ladder: {why}; converged at delta = "
                f"{rungs[k - 1]:.0e}, not at {d:.0e}: the state at {rungs[k - 1]:.0e} is kept; "
                "use a larger [solver] regularisation, or mu1 = barker-gray, regularised at "
                "low I)", solution=FullSolution(sol.problem, sol.x, sol.iterations,
                                                sol.residual, sol.norms, sol.history,
                                                sol.wall_time_s, counts=dict(sol.counts),
                                                note=f"not a steady state of the case: the "
                                                     f"steady state at regularisation "
                                                     f"{rungs[k - 1]:.0e}")) from exc
        x = sol.x
    sol.counts["regularisation_ladder"] = rungs
    sol.wall_time_s = time.perf_counter() - t0
    return sol


def _solve_full_at(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
                   settings: SolverSettings, froude: float = 0.0, ny: int = 32,
                   nsigma: int = 16, I_char: float | None = None,
                   x0: np.ndarray | None = None, callback=None, on_good_state=None,
                   monitor: Monitor | None = None, rung: float | None = None,
                   x0_point: tuple | None = None,
                   x0_name: str = "the given starting state") -> FullSolution:
    """Steady full solution, started from the asymptotic one (or from ``x0``).

    With ``sequence`` (and no ``x0``), coarser grids (halving ny and nsigma, down to 16 x 4)
    are solved first and each solution, interpolated, starts the next grid. ``symmetry``
    (default: whenever the channel is symmetric and ny is even) solves the left half with
    exact mirror conditions. ``monitor`` (a Monitor) hears every stage and step, and may stop
    the run (SolverStopped). A coarse grid without a steady state does not end the run: the
    best state it reached starts the next grid. A given ``x0`` is continued from its own
    point ``x0_point`` (when given) and never replaced by a start from the easy end here
    (:func:`solve_full` decides on a fresh start).
    """
    t0 = time.perf_counter()
    s = settings
    delta, control, area, dtau0, continuation = (s.delta, s.control, s.area, s.dtau0,
                                                 s.continuation)
    symmetry, sequence = s.symmetry, s.sequence
    if not channel.bounded:
        raise InputError("the two-dimensional full solver needs a bounded channel (contact "
                         "lines); the flat bed is solved by the column solver",
                         key="channel.shape")
    if I_char is None:
        I_char = rheology.characteristic_inertial_number(theta)
    asym = solve_asymptotic(channel, rheology, theta, epsilon, I_char)
    if symmetry is None:
        symmetry = bool(channel.symmetric) and s.linear not in WHOLE_DOMAIN_LINEAR
    elif symmetry and s.linear in WHOLE_DOMAIN_LINEAR:
        raise InputError(f"linear = {s.linear!r} solves the whole domain: it cannot be "
                         "combined with symmetry = True", key="solver.linear")

    def problem(nyy, nn, eps=epsilon, fr=froude, a="target"):
        if a == "target":
            ctrl, a = control, area
        else:
            ctrl = "flux" if a is None else "area"
        return FullProblem(channel, rheology, theta, eps, fr, I_char, nn, nyy, delta, ctrl, a,
                           clustering=s.clustering)

    def half(nyy):
        return symmetry and nyy % 2 == 0

    def easy_start(nyy, nn, eps):
        a = asym if eps == epsilon else solve_asymptotic(channel, rheology, theta, eps, I_char)
        return initial_state(problem(nyy, nn, eps, 0.0), a)

    prob = problem(ny, nsigma)
    levels = grid_sequence(ny, nsigma) if (sequence and x0 is None) else [(ny, nsigma)]
    coarse_steps = []
    coarse_failed = []
    kw = dict(tol=s.tol, max_iter=s.max_iter, krylov=s.krylov, monitor=monitor,
              linear=linear_solver(s.linear))
    arc = dict(arclength=s.arclength)
    continued = []
    target = (epsilon, froude, area if control == "area" else None)

    def stage(i, nyy, nn):
        return Stage(nn, nyy, i + 1, len(levels), *target, regularisation=rung)

    best_point = None  # where a failed coarse grid's continuation got to
    given = x0 is not None
    if given and x0_point is not None:
        best_point = tuple(x0_point)

    if x0 is None:
        x0 = initial_state(problem(*levels[0]), asym)
        for i, (nyy, nn) in enumerate(levels[:-1]):
            pc = problem(nyy, nn)
            nxt = problem(*levels[i + 1])
            try:
                if coarse_failed:  # one direct try from the best state so far, no path
                    sc = solve_level(pc, x0, half(nyy), stage=stage(i, nyy, nn),
                                      dtau0=dtau0, **kw)
                else:
                    sc = solve_continued(lambda e, f, ar, a=nyy, b=nn: problem(a, b, e, f, ar),
                                          target, x0, half(nyy),
                                          lambda e, a=nyy, b=nn: easy_start(a, b, e), continued,
                                          stage=stage(i, nyy, nn), dtau0=dtau0, **kw)
            except SolverStopped as exc:  # keep the last good state, on the requested grid
                last = None
                if exc.solution is not None:
                    last = FullSolution(prob, prolong(pc, exc.solution.x, prob),
                                        exc.solution.iterations, exc.solution.residual,
                                        exc.solution.norms, [], time.perf_counter() - t0,
                                        note=exc.solution.note or (
                                            f"not a steady state: the state of the coarse grid "
                                            f"{nyy} x {nn} (ny x nsigma) when the run stopped, "
                                            "interpolated"))
                raise SolverStopped(f"on the coarse grid {nyy} x {nn} (ny x nsigma) of the "
                                    f"grid sequence: {exc}", solution=last) from exc
            except SolverError as exc:
                # a coarse grid may have no steady state where the finer ones have one (a
                # turning point moves with the grid): go on with the best state reached (the
                # last continuation point, else the start of this grid); the next coarse
                # grids try the target once from it, the final grid with continuation
                best = exc.solution.x if exc.solution is not None else x0
                point = exc.solution.counts.get("point") if exc.solution is not None else None
                if not (np.all(np.isfinite(best)) and admissible(pc, best)):
                    best, point = x0, None
                coarse_failed.append((nyy, nn, str(exc)))
                x0 = prolong(pc, best, nxt)
                if point is not None:
                    best_point = point
                continue
            coarse_steps.append((nyy, nn, sc.iterations))
            x0 = prolong(pc, sc.x, nxt)
            # a close start: (nearly) Newton steps from the outset, but no larger than the
            # finer grid can take (its stiffness grows like 1/h^2): the previous grid's first
            # accepted step, scaled by the ratio of the grid spacings squared
            dtau0 = next_dtau(sc, dtau0)
    try:
        sol = solve_continued(lambda e, f, ar: problem(ny, nsigma, e, f, ar), target, x0,
                               half(ny), lambda e: easy_start(ny, nsigma, e), continued,
                               stage=stage(len(levels) - 1, ny, nsigma),
                               on_good_state=on_good_state, dtau0=dtau0, callback=callback,
                               start=None if best_point is None else (
                                   x0, best_point, x0_name if given else
                                   "the best state of the coarser grids"),
                               continuation=continuation, from_scratch=not given, **arc, **kw)
    except SolverError as exc:
        if coarse_failed and not isinstance(exc, SolverStopped):
            nyy, nn, _ = coarse_failed[0]
            sep = "\n  " if "\n" in str(exc) else " "
            raise type(exc)(f"{exc}{sep}(the coarse grid {nyy} x {nn} (ny x nsigma) had no "
                            "steady state either)", solution=exc.solution) from exc
        raise
    if continued:
        sol.counts["continuation"] = continued
    sol.asymptotic = asym
    sol.counts["coarse_grids"] = coarse_steps
    if coarse_failed:
        sol.counts["coarse_grids_failed"] = [(a, b) for a, b, _ in coarse_failed]
    sol.wall_time_s = time.perf_counter() - t0
    return sol
