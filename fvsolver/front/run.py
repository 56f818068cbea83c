"""Solving a case and writing its files: the asymptotic solution (:func:`run_asymptotic`),
the full solver with its checkpoints (:func:`run_full`) and the flat bed as one exact column
(:func:`run_flat`). Messages go to the ``fvsolver`` logger (:mod:`fvsolver.front.logs`)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic, solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.figures import plots as plotting
from fvsolver.figures.full import figure6
from fvsolver.front.attributes import (
    asymptotic_attributes,
    case_attributes,
    full_attributes,
    peak_hint,
    well_posedness_diagnostic,
)
from fvsolver.front.eta import heartbeat
from fvsolver.front.progress import Progress, whole_state
from fvsolver.front.signals import wall_clock_limit
from fvsolver.io import netcdf
from fvsolver.io.case import Case
from fvsolver.io.variables import add_derived
from fvsolver.solvers.column import solve_column

log = logging.getLogger(__name__)


def run_asymptotic(case: Case, out: Path, figures: bool | None = None) -> Asymptotic:
    """Solve section 4 for ``case``; write ``asymptotic.nc`` and its figures into ``out``
    (``figures``: default ``[output] figures``)."""
    t0 = time.perf_counter()
    sol = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    grid, fields = sol.fields(case.ny, case.nsigma, case.clustering)
    attrs = asymptotic_attributes(case, sol)
    path = netcdf.write_fields(out / "asymptotic.nc", grid.y, grid.sigma, grid.b, grid.s,
                               fields, attrs, xi=grid.xi)
    log.info(f"asymptotic: I0 = {sol.I0:.6g}, C = {sol.C:.6g}, r = {sol.r:.6g}, "
             f"width = {sol.width:.6g}, contact lines [{sol.y_left:.6g}, {sol.y_right:.6g}], "
             f"flux = {sol.flux:.12g}")
    log.info(f"wrote {path} ({time.perf_counter() - t0:.2f} s)")
    if figures is None:
        figures = case.settings.output.figures
    if figures:
        title = case.title or case.directory.name
        # figures on a finer grid reaching the base, the surface and the contact lines
        fine, fine_fields = sol.fields_at(sol.grid_at(np.linspace(sol.y_left, sol.y_right, 241),
                                                      np.linspace(0.0, 1.0, 61)))
        for p in plotting.asymptotic_figures(out / "figures", fine.y, fine.z, fine.b, fine.s,
                                             fine_fields, title):
            log.info(f"wrote {p}")
    return sol


def run_full(case: Case, out: Path, resume: bool = False, figures: bool | None = None):
    """The full solver; ``solution.nc``, ``restart.nc`` checkpoints and figure 6 in ``out``.

    Every stage reports to the log (:class:`~fvsolver.front.progress.Progress`).
    ``restart.nc`` always names the case and the stage of the state it holds: written at the
    start (stage "initial"), after every converged coarse grid or continuation point, at
    every accepted step of the final solve, on exit 3 and on SIGINT/SIGTERM
    (:class:`fvsolver.errors.Interrupted`, with a ``note``).
    """
    if not case.channel.bounded:
        if resume:
            log.info("--resume: the flat bed is one column, solved directly (no checkpoint "
                     "used)")
        return run_flat(case, out)
    case.require_admissible(warn=log.warning)  # laws mu1/C cannot carry at the surface: exit 2
    from fvsolver.errors import Interrupted
    from fvsolver.io.restart import (
        STAGES,
        case_identity,
        check_identity,
        read_restart,
        write_restart,
    )
    from fvsolver.solvers.full import FullProblem, SolverStopped, prolong, solve_full

    settings = case.solver_settings()
    tol = settings.tol
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, case.nsigma, case.ny, settings.delta, settings.control,
                       settings.area, clustering=settings.clustering)
    restart_path = out / "restart.nc"
    identity = case_identity(case)
    history = case_attributes(case)["history"]
    x0 = x0_point = None
    if resume:
        checked = []
        x0, rattrs = read_restart(restart_path, prob, check=lambda a: checked.extend(
            check_identity(a, identity, restart_path)))  # the case first, then the state
        differs = checked
        kind = rattrs.get("stage", "")
        note = f"; {rattrs['note']}" if "note" in rattrs else ""
        log.info(f"resuming from {restart_path} (stage {kind or 'unknown'}: "
                 f"{rattrs.get('stage_detail', STAGES.get(kind, 'not recorded'))}; step "
                 f"{rattrs.get('iteration', '?')}, residual "
                 f"{float(rattrs.get('residual', float('nan'))):.3e}{note})")
        for d in differs:
            log.info(f"--resume: {d}")
        x0_point = state_point(rattrs)
        if differs and "case_path" in rattrs and kind != "initial":
            here = (case.epsilon, case.froude,
                    settings.area if settings.control == "area" else None)
            if x0_point is None or tuple(x0_point) == here:
                how = "a direct solve from it"
            else:
                how = ("natural continuation in what differs, then pseudo-arclength "
                       "continuation")
            where = ("" if x0_point is None else
                     f" from its state at (eps, Fr) = ({x0_point[0]:.6g}, {x0_point[1]:.6g})")
            log.info(f"--resume: continuing{where} to the case's (eps, Fr) = "
                     f"({case.epsilon:.6g}, {case.froude:.6g}): {how}")
        if kind == "initial":
            log.info("--resume: the checkpoint holds only the starting state of a run stopped "
                     "before its first solve ended; starting afresh (grid sequence)")
            x0 = None
    stale = out / "solution.nc"
    if stale.exists():  # a failed run must not leave an earlier solution beside it
        stale.unlink()
        log.info(f"removed the previous {stale}")
    log.info(f"full: {case.ny} x {case.nsigma} (ny x nsigma), tolerance {tol:g}, wall-time limit "
             f"{case.settings.solver.max_wall_time_s:g} s")

    def save(x, it, stage, kind, note=None, converged=False, point=None):
        r = float(np.max(np.abs(prob.residual(x))))
        attrs = {"history": history, "iteration": it, "residual": r,
                 "case": case.directory.name, **identity,
                 "stage": kind, "stage_detail": str(stage) if stage else STAGES[kind],
                 "converged": int(converged)}
        attrs.update(point_attributes(point, stage, case, settings))
        if note:
            attrs["note"] = note
        write_restart(restart_path, prob, x, attrs)

    def on_final_grid(fp, x):
        """x (of the problem fp) on the requested grid."""
        if (fp.nsigma, fp.ny) == (prob.nsigma, prob.ny):
            return x
        return prolong(fp, x, prob)

    wrote_initial = [resume and x0 is not None]

    class _Progress(Progress):
        def stage(self, label, p, x):
            if not wrote_initial[0]:  # this run's checkpoint replaces any earlier one at once
                wrote_initial[0] = True
                fp, xf = whole_state(p, x)
                save(on_final_grid(fp, xf), 0, None, "initial",
                     note="not a steady state: the starting state of this run")
            super().stage(label, p, x)

    def stage_done(stage, fp, x):
        if stage.kind == "coarse":
            save(on_final_grid(fp, x), 0, stage, "coarse",
                 note=f"not a steady state on this grid: the converged state of the {stage}, "
                      "interpolated")
        elif stage.kind == "continuation":
            save(x, 0, stage, "continuation",
                 note=f"steady state of the continuation at {stage.point}, not of the case")

    progress = _Progress(tol, case.settings.solver.max_wall_time_s, on_done=stage_done)

    def checkpoint(x, it):
        save(x, it, progress.current[0] if progress.current else None, "final")

    def save_current(note):
        """The latest accepted state of whatever stage is running, on the requested grid."""
        if progress.current is None:
            return ""
        stage, p, x, it = progress.current
        fp, xf = whole_state(p, x)
        xf = on_final_grid(fp, xf)
        if not np.all(np.isfinite(xf)):
            return ""
        kind = getattr(stage, "kind", "final")
        save(xf, it, stage, kind, note=f"{note} at step {it} of the {stage}")
        return f"; the current state is saved in {restart_path} (resume with --resume)"

    try:
        with heartbeat(progress.describe), wall_clock_limit(  # no silence over 2 s
                case.settings.solver.max_wall_time_s, progress.t_run):
            sol = solve_full(case.channel, case.rheology, case.theta, case.epsilon,
                             case.froude, ny=case.ny, nsigma=case.nsigma, I_char=case.I_char,
                             settings=settings, x0=x0, monitor=progress,
                             on_good_state=checkpoint, x0_point=x0_point,
                             x0_name="the checkpoint's state", warn=log.warning)
    except Interrupted as exc:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGALRM):  # none while saving
            signal.signal(sig, signal.SIG_IGN)
        where = ""
        if progress.current is not None:
            where = f" at step {progress.current[3]} of the {progress.current[0]}"
        saved = save_current(f"not a steady state: interrupted by {exc.name}")
        exc.message = f"interrupted by {exc.name}{where}{saved or '; nothing was saved'}"
        log.info(exc.message)
        raise
    except SolverError as exc:
        saved = ""
        if exc.solution is not None and np.all(np.isfinite(exc.solution.x)):
            st = exc.solution.note or ""
            stage = progress.current[0] if progress.current else None  # where it ended
            kind = getattr(stage, "kind", "final")
            if "continuation" in st and kind == "final":
                kind = "continuation"  # the last point of a path that went no further
            note = st or f"not a steady state: the last good state when the run ended ({exc})"
            save(exc.solution.x, exc.solution.iterations, stage, kind, note=note,
                 point=exc.solution.counts.get("point"))
            hint = peak_hint(case, prob, exc.solution.x)
            if "\n" in str(exc):  # a message in lines: the path on a line of its own
                import textwrap

                hint = "".join("\n  " + t for t in textwrap.wrap(hint.lstrip("; "), 110))
                saved = (f"{hint}\n  the last good state is saved in (resume with --resume)"
                         f"\n  {restart_path}")
            else:
                saved = (f"{hint}; the last good state is saved in {restart_path} (resume "
                         "with --resume)")
        cls = SolverStopped if isinstance(exc, SolverStopped) else SolverError
        raise cls(f"{exc}{saved}", solution=exc.solution) from exc
    save(sol.x, sol.iterations, None, "final", converged=True)
    for nyy, nn in sol.counts.get("coarse_grids_failed", []):
        log.info(f"full: the coarse grid {nyy} x {nn} (ny x nsigma) had no steady state; the finer "
                 "grids went on from the best state it reached")
    grid, fields = sol.fields()
    attrs = full_attributes(case, sol, grid)
    well_posedness_diagnostic(case, fields, attrs)
    add_derived(fields)
    if "fresh_start_after" in sol.counts:
        log.info("note: the solution comes from a fresh start (the asymptotic solution): the "
                 "checkpoint's state led nowhere (see the warning above)")
    path = netcdf.write_fields(out / "solution.nc", grid.y, grid.sigma, grid.b, grid.s, fields,
                               attrs, xi=grid.xi)
    log.info(f"full: {sol.iterations} steps on the final grid, max residual {sol.residual:.3e}, "
             f"{sol.wall_time_s:.2f} s; contact lines [{attrs['y_left']:.6g}, "
             f"{attrs['y_right']:.6g}], s_y/b_y fit {attrs['surface_ratio_fit']:.4f} "
             f"(asymptotic r = {attrs['surface_ratio']:.4f}), flux {attrs['flux']:.12g}")
    log.info(f"wrote {path}")
    if figures is None:
        figures = case.settings.output.figures
    if figures:
        p = figure6(case, sol, grid, fields, out / "figures" / "full_vs_asymptotic.png")
        log.info(f"wrote {p}")
    return sol


def point_attributes(point, stage, case, settings) -> dict:
    """``state_epsilon``, ``state_froude`` (and ``state_area`` under area control) of a
    checkpoint: the parameters at which its state is (or is on its way to) a steady state:
    ``point`` when given, else the stage's (a continuation point), else the case's."""
    if point is None:
        if getattr(stage, "kind", "final") == "continuation" and stage.continuation:
            point = (stage.epsilon, stage.froude, stage.area)
        else:
            point = (case.epsilon, case.froude,
                     settings.area if settings.control == "area" else None)
    out = {"state_epsilon": float(point[0]), "state_froude": float(point[1])}
    if point[2] is not None:
        out["state_area"] = float(point[2])
    return out


def state_point(attrs: dict):
    """(eps, Fr, area) of a checkpoint's state (:func:`point_attributes`), None for a
    checkpoint that does not record it (an older fvsolver)."""
    if "state_epsilon" not in attrs or "state_froude" not in attrs:
        return None
    area = attrs.get("state_area")
    return (float(attrs["state_epsilon"]), float(attrs["state_froude"]),
            None if area is None else float(area))


def run_flat(case: Case, out: Path) -> None:
    """The full solver on the flat bed, where the full problem is one column exactly.

    On a flat, laterally periodic bed every y-derivative vanishes, so continuity and no slip
    give w = 0, the cross-stream balance gives v = 0, and the steady state is the column
    problem of :mod:`fvsolver.solvers.column` for any rheology and Froude number.
    """
    t0 = time.perf_counter()
    settings = case.solver_settings()
    n = case.nsigma
    col = solve_column(case.rheology, case.theta, case.I_char, n, delta=settings.delta,
                       tol=settings.tol, max_iter=settings.max_iter)
    wall = time.perf_counter() - t0
    ny = case.ny
    sigma = col.z.copy()
    y = -0.5 + (np.arange(ny) + 0.5) / ny
    b, s = np.zeros(ny), np.ones(ny)
    p_faces = np.append(col.p_faces, 0.0)
    p_c = 0.5 * (p_faces[:-1] + p_faces[1:])  # mean of the face pressures around each cell
    g = np.append(col.u[0] / (0.5 / n), np.diff(col.u) * n)  # face gradients below each cell
    # I where the solver evaluates it (faces below each cell), averaged to the centres; the
    # surface face has p = 0, so the top cell takes the face below it
    i_faces = case.I_char * np.sqrt(g**2 + 4 * settings.delta ** 2) / np.sqrt(
        col.p_faces)
    inertial = np.append(0.5 * (i_faces[:-1] + i_faces[1:]), i_faces[-1])
    column = lambda a: np.repeat(a[:, None], ny, axis=1)  # noqa: E731
    fields = {"u": column(col.u), "v": np.zeros((n, ny)), "w": np.zeros((n, ny)),
              "p": column(p_c), "inertial_number": column(inertial)}
    attrs = case_attributes(case)
    flux = float(np.sum(col.u) / n)  # per unit width of the periodic cell
    attrs.update(I_char=case.I_char, I0=case.steady.I0, C=float(case.rheology.C(case.steady.I0)),
                 surface_ratio=float(case.rheology.surface_ratio(case.steady.I0)),
                 width=1.0, y_left=-0.5, y_right=0.5, flux=flux, iterations=col.iterations,
                 residual=col.residual, wall_time_s=wall,
                 solver="flat-bed column: finite volumes in sigma, Newton (tridiagonal)")
    path = netcdf.write_fields(out / "solution.nc", y, sigma, b, s, add_derived(fields), attrs)
    log.info(f"full (flat bed): {col.iterations} Newton iterations, residual {col.residual:.3e}, "
             f"{wall:.3f} s")
    log.info(f"wrote {path}")
