"""What the commands do, apart from argument parsing: solve a case and write its outputs."""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic, solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.io import figures as plotting
from fvsolver.io import netcdf
from fvsolver.io.atomic import atomic_write
from fvsolver.io.case import Case, dump_toml
from fvsolver.solvers.column import solve_column


class Log:
    """Messages to ``log.txt`` (always) and to stderr (unless quiet)."""

    def __init__(self, path: Path | None, quiet: bool = False):
        self.quiet = quiet
        self.fh = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = path.open("a", encoding="utf-8")

    def __call__(self, msg: str, terminal: bool = True) -> None:
        """Write ``msg`` to log.txt, and to the terminal unless quiet or not ``terminal``."""
        if self.fh:
            self.fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {msg}\n")
            self.fh.flush()
        if terminal and not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def close(self):
        if self.fh:
            self.fh.close()
            self.fh = None


def output_dir(case: Case, out: str | None) -> Path:
    return Path(out) if out else case.directory / "output"


def command_line(case: Case, command: str) -> list[str]:
    """The fvsolver command that makes an output of ``case``: the command, the case and its
    ``--set`` overrides (Case.overrides), whoever called (the CLI, a sweep, Python)."""
    target = case.directory if Path(case.file).name == "case.toml" else Path(case.file)
    args = [command, str(target)]
    for text in case.overrides:
        args += ["--set", text]
    return args


def case_attributes(case: Case, command: str = "run") -> dict:
    """Global attributes common to every output of a case; ``history`` is the command that
    makes it (:func:`command_line`)."""
    import shlex

    flow = case.resolved["flow"]
    attrs = {
        "title": case.title or case.directory.name,
        "history": netcdf.history_line([shlex.join(command_line(case, command))]),
        "case_overrides": shlex.join(case.overrides) if case.overrides else "none",
        "case": case.directory.name,
        "epsilon": case.epsilon,
        "theta_deg": flow["theta_deg"],
        "froude": case.froude,
        "channel_shape": case.resolved["channel"]["shape"],
        "dimensional_case": int(case.dimensional),
    }
    if case.scales is not None:
        sc = case.scales
        attrs.update(H_m=sc.H, W_m=sc.W, U_m_s=sc.U, P_Pa=sc.P, flux_kg_s=sc.flux,
                     grain_diameter_m=sc.grain_diameter,
                     particle_density_kg_m3=sc.particle_density,
                     volume_fraction=sc.volume_fraction, gravity_m_s2=sc.gravity)
    return attrs


def write_resolved(case: Case, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "case.resolved.toml"
    resolved = case.resolved
    if "file" in resolved["channel"]:  # keep the table reachable from the output folder
        table = (case.directory / resolved["channel"]["file"]).resolve()
        channel = dict(resolved["channel"], file=os.path.relpath(table, out.resolve()))
        resolved = dict(resolved, channel=channel)
    text = dump_toml(resolved, header=f"Every value used by fvsolver for {case.file}")
    atomic_write(path, lambda fh: fh.write(text))
    return path


def asymptotic_attributes(case: Case, sol: Asymptotic) -> dict:
    attrs = case_attributes(case, "asymptotic")
    attrs.update(sol.summary())
    attrs["inertial_number_roots"] = sol.steady.note
    attrs["I_char_definition"] = case.I_char_note
    if case.scales is not None:
        attrs["width_m"] = sol.width * case.scales.W
    return attrs


def run_asymptotic(case: Case, out: Path, log: Log, figures: bool | None = None) -> Asymptotic:
    """Solve section 4 for ``case``; write ``asymptotic.nc`` and its figures into ``out``."""
    t0 = time.perf_counter()
    sol = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    grid, fields = sol.fields(case.ny, case.nsigma)
    attrs = asymptotic_attributes(case, sol)
    path = netcdf.write_fields(out / "asymptotic.nc", grid.y, grid.sigma, grid.b, grid.s,
                               fields, attrs)
    log(f"asymptotic: I0 = {sol.I0:.6g}, C = {sol.C:.6g}, r = {sol.r:.6g}, "
        f"width = {sol.width:.6g}, contact lines [{sol.y_left:.6g}, {sol.y_right:.6g}], "
        f"flux = {sol.flux:.12g}")
    log(f"wrote {path} ({time.perf_counter() - t0:.2f} s)")
    if figures is None:
        figures = case.resolved["output"]["figures"]
    if figures:
        title = case.title or case.directory.name
        # figures on a finer grid reaching the base, the surface and the contact lines
        fine, fine_fields = sol.fields_at(sol.grid_at(np.linspace(sol.y_left, sol.y_right, 241),
                                                      np.linspace(0.0, 1.0, 61)))
        for p in plotting.asymptotic_figures(out / "figures", fine.y, fine.z, fine.b, fine.s,
                                             fine_fields, title):
            log(f"wrote {p}")
    return sol


#: a stage that has run this long shows its steps on the terminal too (log.txt has them all)
LOUD_AFTER_S = 2.0


def _whole(prob, x):
    """(FullProblem, whole state) of a solve that may run on a HalfProblem."""
    return getattr(prob, "full", prob), prob.expand(x)


class Progress:
    """What the full solver is doing, stage by stage (fvsolver.solvers.full.Monitor): one
    line per stage (each grid of the sequence, each continuation point), every pseudo-time step and
    rejected try in log.txt, and on the terminal for the final stage and for any stage that
    runs longer than LOUD_AFTER_S; an ETA only while the residual falls at a useful rate
    ("stalled" otherwise). It enforces ``max_wall_time_s`` and keeps the current state (for
    a checkpoint on SIGINT or SIGTERM). ``on_done(stage, prob, x)`` hears every converged
    stage with the whole state."""

    def __init__(self, log: Log, tol: float, max_wall_time_s: float | None = None,
                 on_done=None):
        self.log, self.tol = log, tol
        self.max_wall_time_s = max_wall_time_s
        self.on_done = on_done
        self.t_run = time.perf_counter()
        self.points = []
        self.current = None  # (stage, prob, x, step): the latest accepted state
        self.label = None
        self.loud = False
        self.t_stage = self.t_run

    # ---- the Monitor interface ---------------------------------------------------------
    def stage(self, label, prob, x) -> None:
        self.label, self.points = label, []
        self.t_stage = time.perf_counter()
        self.loud = getattr(label, "kind", "final") == "final"
        self.current = (label, prob, x, 0)
        worst = max(prob.residual_norms(x).values())
        self.log(f"{label}: solving from max residual {worst:.2e}", terminal=self.loud)

    def _say(self, msg: str) -> None:
        if not self.loud and time.perf_counter() - self.t_stage > LOUD_AFTER_S:
            self.loud = True  # a slow stage: from now on its steps show on the terminal
            if not self.log.quiet:
                print(f"{self.label}: still solving ({time.perf_counter() - self.t_stage:.1f} s)",
                      file=sys.stderr, flush=True)
        self.log(msg, terminal=self.loud)

    def step(self, label, prob, x, rep) -> None:
        self.current = (label, prob, x, rep.iteration)
        worst = max(rep.norms.values())
        self.points.append((rep.wall_s, math.log10(max(worst, 1e-300))))
        norms = " ".join(f"{k}={v:.2e}" for k, v in rep.norms.items())
        self._say(f"  step {rep.iteration:3d}  dtau={rep.dtau:.2e}  {norms}  "
                  f"({rep.wall_s:.2f} s{self._eta(worst)})")

    def rejected(self, label, it, dtau, why) -> None:
        self._say(f"  step {it:3d}  rejected at dtau={dtau:.2e} ({why}); retrying")

    def done(self, label, sol) -> None:
        c = sol.counts
        self.log(f"{label}: converged in {sol.iterations} steps ({c.get('rejected', 0)} "
                 f"rejected), max residual {sol.residual:.2e}, {sol.wall_time_s:.2f} s",
                 terminal=getattr(label, "kind", "final") != "final" or self.loud)
        if self.on_done is not None and label:
            self.on_done(label, *_whole(sol.problem, sol.x))

    def failed(self, label, exc) -> None:
        self.log(f"{label}: no steady state: {exc}")

    def expired(self):
        if self.max_wall_time_s is None:
            return None
        elapsed = time.perf_counter() - self.t_run
        if elapsed <= self.max_wall_time_s:
            return None
        return (f"solver.max_wall_time_s = {self.max_wall_time_s:g} s reached "
                f"({elapsed:.1f} s)")

    # ---- the ETA -----------------------------------------------------------------------
    def _eta(self, worst: float) -> str:
        """An ETA from the last few steps when the max residual falls by at least 0.05 decades
        a step there, 'stalled' when it does not fall, nothing when it falls slowly."""
        if worst <= self.tol or len(self.points) < 2:
            return ""
        pts = self.points[-4:]
        drop = pts[0][1] - pts[-1][1]  # decades over the window
        steps = len(pts) - 1
        if drop <= 0.0:
            return ", stalled"
        if drop / steps < 0.05:
            return ", slow"
        rate = drop / max(pts[-1][0] - pts[0][0], 1e-9)  # decades per second
        return f", ETA {max(pts[-1][1] - math.log10(self.tol), 0.0) / rate:.1f} s"


def full_attributes(case: Case, sol, grid, command: str = "run") -> dict:
    st = sol.state
    attrs = case_attributes(case, command)
    a = sol.asymptotic
    r_fit = float(np.polyfit(grid.b, grid.s, 1)[0])
    attrs.update(
        I_char=case.I_char, I0=case.steady.I0, C=float(case.rheology.C(case.steady.I0)),
        surface_ratio=float(case.rheology.surface_ratio(case.steady.I0)),
        surface_ratio_fit=r_fit, width=float(st["yr"] - st["yl"]), y_left=float(st["yl"]),
        y_right=float(st["yr"]), flux=sol.problem.flux(sol.x),
        area=sol.problem.area_of(sol.x), iterations=sol.iterations, residual=sol.residual,
        wall_time_s=sol.wall_time_s,
        asymptotic_width=a.width, asymptotic_fill_level=a.fill_level,
        solver=("full: staggered finite volumes on the terrain-following (xi, sigma) grid, "
                "implicit pseudo-time stepping (JFNK, LU-preconditioned), grid sequencing"),
        coarse_grids=str(sol.counts.get("coarse_grids", [])))
    for k, v in sol.norms.items():
        attrs[f"residual_{k.replace(' ', '_').replace('-', '_')}"] = v
    if case.scales is not None:
        attrs["width_m"] = attrs["width"] * case.scales.W
    return attrs


def run_full(case: Case, out: Path, log: Log, resume: bool = False):
    """The full solver; ``solution.nc``, ``restart.nc`` checkpoints and figure 6 in ``out``.

    Every stage reports to ``log`` (Progress). ``restart.nc`` always names the case and the
    stage of the state it holds: written at the start (stage "initial"), after every
    converged coarse grid or continuation point, at every accepted step of the final solve,
    on exit 3 and on SIGINT/SIGTERM (:class:`fvsolver.errors.Interrupted`, with a ``note``).
    """
    if not case.channel.bounded:
        if resume:
            log("--resume: the flat bed is one column, solved directly (no checkpoint used)")
        return _run_flat(case, out, log)
    case.require_admissible(warn=log)  # laws mu1/C cannot carry at the surface: exit 2
    from fvsolver.errors import Interrupted
    from fvsolver.io.restart import (
        STAGES,
        case_identity,
        check_identity,
        read_restart,
        write_restart,
    )
    from fvsolver.solvers.full import FullProblem, SolverStopped, prolong, solve_full

    solver = case.resolved["solver"]
    settings = case.solver_settings()
    tol = settings.tol
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, case.nsigma, case.ny, settings.delta, settings.control,
                       settings.area)
    restart_path = out / "restart.nc"
    identity = case_identity(case)
    history = case_attributes(case)["history"]
    x0 = None
    if resume:
        x0, rattrs = read_restart(restart_path, prob)
        differs = check_identity(rattrs, identity, restart_path)
        kind = rattrs.get("stage", "")
        note = f"; {rattrs['note']}" if "note" in rattrs else ""
        log(f"resuming from {restart_path} (stage {kind or 'unknown'}: "
            f"{rattrs.get('stage_detail', STAGES.get(kind, 'not recorded'))}; step "
            f"{rattrs.get('iteration', '?')}, residual "
            f"{float(rattrs.get('residual', float('nan'))):.3e}{note})")
        for d in differs:
            log(f"--resume: {d}")
        if differs and "case_path" in rattrs:
            log("--resume: the checkpoint is used as the starting state for these values "
                "(continuation)")
        if kind == "initial":
            log("--resume: the checkpoint holds only the starting state of a run stopped "
                "before its first solve ended; starting afresh (grid sequence)")
            x0 = None
    stale = out / "solution.nc"
    if stale.exists():  # a failed run must not leave an earlier solution beside it
        stale.unlink()
        log(f"removed the previous {stale}")
    log(f"full: {case.nsigma} x {case.ny} (nsigma x ny), tolerance {tol:g}, wall-time limit "
        f"{solver['max_wall_time_s']:g} s")

    def save(x, it, stage, kind, note=None, converged=False):
        r = float(np.max(np.abs(prob.residual(x))))
        attrs = {"history": history, "iteration": it, "residual": r,
                 "case": case.directory.name, **identity,
                 "stage": kind, "stage_detail": str(stage) if stage else STAGES[kind],
                 "converged": int(converged)}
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
                fp, xf = _whole(p, x)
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

    progress = _Progress(log, tol, solver["max_wall_time_s"], on_done=stage_done)

    def checkpoint(x, it):
        save(x, it, progress.current[0] if progress.current else None, "final")

    def save_current(note):
        """The latest accepted state of whatever stage is running, on the requested grid."""
        if progress.current is None:
            return ""
        stage, p, x, it = progress.current
        fp, xf = _whole(p, x)
        xf = on_final_grid(fp, xf)
        if not np.all(np.isfinite(xf)):
            return ""
        kind = getattr(stage, "kind", "final")
        save(xf, it, stage, kind, note=f"{note} at step {it} of the {stage}")
        return f"; the current state is saved in {restart_path} (resume with --resume)"

    try:
        sol = solve_full(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                         ny=case.ny, nsigma=case.nsigma, I_char=case.I_char,
                         settings=settings, x0=x0, monitor=progress, on_good_state=checkpoint)
    except Interrupted as exc:
        import signal

        for sig in (signal.SIGINT, signal.SIGTERM):  # no second interrupt while saving
            signal.signal(sig, signal.SIG_IGN)
        where = ""
        if progress.current is not None:
            where = f" at step {progress.current[3]} of the {progress.current[0]}"
        saved = save_current(f"not a steady state: interrupted by {exc.name}")
        exc.message = f"interrupted by {exc.name}{where}{saved or '; nothing was saved'}"
        log(exc.message)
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
            save(exc.solution.x, exc.solution.iterations, stage, kind, note=note)
            saved = f"; the last good state is saved in {restart_path} (resume with --resume)"
            saved = _peak_hint(case, prob, exc.solution.x) + saved
        cls = SolverStopped if isinstance(exc, SolverStopped) else SolverError
        raise cls(f"{exc}{saved}", solution=exc.solution) from exc
    save(sol.x, sol.iterations, None, "final", converged=True)
    for nyy, nn in sol.counts.get("coarse_grids_failed", []):
        log(f"full: the coarse grid {nn} x {nyy} (nsigma x ny) had no steady state; the finer "
            "grids went on from the best state it reached")
    grid, fields = sol.fields()
    attrs = full_attributes(case, sol, grid)
    _well_posedness_diagnostic(case, fields, attrs, log)
    if "fresh_start_after" in sol.counts:
        log(f"note: the given start led nowhere ({sol.counts['fresh_start_after'][:300]}); "
            "the solution comes from a fresh start (the asymptotic solution)")
    path = netcdf.write_fields(out / "solution.nc", grid.y, grid.sigma, grid.b, grid.s, fields,
                               attrs)
    log(f"full: {sol.iterations} steps on the final grid, max residual {sol.residual:.3e}, "
        f"{sol.wall_time_s:.2f} s; contact lines [{attrs['y_left']:.6g}, "
        f"{attrs['y_right']:.6g}], s_y/b_y fit {attrs['surface_ratio_fit']:.4f} "
        f"(asymptotic r = {attrs['surface_ratio']:.4f}), flux {attrs['flux']:.12g}")
    log(f"wrote {path}")
    if case.resolved["output"]["figures"]:
        p = figure6(case, sol, grid, fields, out / "figures" / "full_vs_asymptotic.png")
        log(f"wrote {p}")
    return sol


def _well_posedness_diagnostic(case: Case, fields: dict, attrs: dict, log) -> None:
    """Barker-Gray's first-order criterion per cell (``ill_posed``) and its summary."""
    from fvsolver.model.wellposed import ill_posed_flag

    flag = ill_posed_flag(case.rheology.mu1, fields["inertial_number"])
    fields["ill_posed"] = flag
    a = case.admissibility()
    attrs["ill_posed_fraction"] = float(np.mean(flag))
    attrs["mu1_well_posed_window"] = ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in a.window)
    attrs["surface_stress_reserve"] = a.ratio_min_tail - 1
    if flag.any():
        log(f"note: Barker-Gray's first-order criterion fails for mu1 in "
            f"{100 * float(np.mean(flag)):.3g} % of the cells (ill_posed in solution.nc; mu1 is "
            f"well-posed for I in {attrs['mu1_well_posed_window'] or 'no range'})")


def _peak_hint(case: Case, prob, x) -> str:
    """Why a run may have no steady state: the local I beyond the peak of mu1/C (only for
    laws run with ``admissibility = "warn"``; admissible laws have no such cause)."""
    a = case.admissibility()
    if a.well_posed:
        return ""
    peak = a.I_peak
    try:
        i_max = float(np.max(prob.fields(x)[1]["inertial_number"]))
    except (ValueError, FloatingPointError):
        return ""
    if i_max <= peak:
        return ""
    return (f"; the local inertial number reaches {i_max:.3g}, beyond I = {peak:.3g} where "
            "mu1/C peaks (it grows without bound towards the free surface wherever u_y != 0), "
            "so a steady state may not exist for these laws")


def _to_the_boundaries(case: Case, sol, grid, fields):
    """Cell-centre fields extended to the base, the surface and the contact lines (for the
    figure): no slip and p = 0 at the contact lines and on the surface, u, v, w = 0 and p
    extrapolated on the base, u, v, w extrapolated to the surface."""
    st = sol.state
    ch = case.channel
    y = np.concatenate([[st["yl"]], grid.y, [st["yr"]]])
    b = np.concatenate([[ch.b(st["yl"])], grid.b, [ch.b(st["yr"])]])
    s = np.concatenate([[b[0]], grid.s, [b[-1]]])
    sigma = np.concatenate([[0.0], grid.sigma, [1.0]])
    out = {}
    for k, f in fields.items():
        top = 1.5 * f[-1] - 0.5 * f[-2]
        base = 1.5 * f[0] - 0.5 * f[1] if k == "p" else np.zeros_like(f[0])
        if k == "p":
            top = np.zeros_like(f[-1])
        g = np.vstack([base, f, top])
        out[k] = np.hstack([np.zeros((g.shape[0], 1)), g, np.zeros((g.shape[0], 1))])
    z = b[None, :] + sigma[:, None] * (s - b)[None, :]
    return y, z, b, s, out


def figure6(case: Case, sol, grid, fields, path: Path) -> Path:
    a = sol.asymptotic
    ag, af = a.fields_at(a.grid_at(np.linspace(a.y_left, a.y_right, 241),
                                   np.linspace(0.0, 1.0, 61)))
    title = case.title or case.directory.name
    full = _to_the_boundaries(case, sol, grid, {k: fields[k] for k in ("u", "v", "w", "p")})
    # psi from the cell centres (zero on the base, the surface and the contact lines)
    psi = np.zeros_like(full[4]["u"])
    psi[1:-1, 1:-1] = plotting.streamfunction(grid.z, fields["v"])
    full[4]["psi"] = psi
    # the asymptotic psi is int v1 dz; the figure's psi is int v dz = eps * that, as the full's
    af = dict(af, psi=case.epsilon * af["psi"])
    return plotting.figure_full_vs_asymptotic(path, full, (ag.y, ag.z, ag.b, ag.s, af),
                                              case.epsilon, title)


def differences(sol_grid, full_fields, asym: Asymptotic) -> tuple[dict, dict]:
    """Full minus asymptotic at equal (xi, sigma): the same relative position in each
    solution's own wetted section. Returns the difference fields and scalar measures."""
    ny = sol_grid.y.size
    xi = (np.arange(ny) + 0.5) / ny
    ga = asym.grid_at(asym.y_left + asym.width * xi, sol_grid.sigma)
    _, fa = asym.fields_at(ga)
    diff = {k: full_fields[k] - fa[k] for k in ("u", "v", "w", "p")}
    scalars = {}
    for k in ("u", "v", "w", "p"):
        ref = float(np.sqrt(np.mean(fa[k] ** 2)))
        if ref > 0:  # (v and w of the flat bed are zero in both: nothing to compare)
            scalars[f"rms_relative_difference_{k}"] = float(np.sqrt(np.mean(diff[k] ** 2))) / ref
    return diff, scalars


def run_compare(case: Case, out: Path, log: Log) -> None:
    """Both solvers, then ``difference.nc`` (full - asymptotic at equal xi, sigma)."""
    case.require_admissible()  # refused before any output (run_full warns in "warn" mode)
    asym = run_asymptotic(case, out, log)
    sol = run_full(case, out, log)
    if sol is None:  # the flat bed: compare the files directly
        full, _ = netcdf.read(out / "solution.nc")
        grid_fields = {k: full[k] for k in ("u", "v", "w", "p")}
        from fvsolver.asymptotic.solution import Grid

        grid = Grid(y=full["y"], sigma=full["sigma"], b=full["b"], s=full["s"])
        attrs = case_attributes(case, "compare")
        attrs.update(y_left=-0.5, y_right=0.5, width=1.0)
    else:
        grid, grid_fields = sol.fields()
        attrs = full_attributes(case, sol, grid, "compare")
    diff, scalars = differences(grid, grid_fields, asym)
    attrs.update(scalars)
    attrs["comment"] = ("full minus asymptotic at equal (xi, sigma), i.e. the same relative "
                        "position in each solution's own wetted cross-section")
    if sol is not None:
        attrs["surface_ratio_difference"] = attrs["surface_ratio_fit"] - attrs["surface_ratio"]
        attrs["width_difference"] = attrs["width"] - asym.width
    path = netcdf.write_fields(out / "difference.nc", grid.y, grid.sigma, grid.b, grid.s,
                               diff, attrs)
    for k, v in scalars.items():
        log(f"compare: {k} = {v:.4g}")
    if sol is not None:
        log(f"compare: s_y/b_y {attrs['surface_ratio_fit']:.4f} (full) vs "
            f"{attrs['surface_ratio']:.4f} (asymptotic); width {attrs['width']:.5f} vs "
            f"{asym.width:.5f}")
    log(f"wrote {path}")


def _run_flat(case: Case, out: Path, log: Log) -> None:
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
    path = netcdf.write_fields(out / "solution.nc", y, sigma, b, s, fields, attrs)
    log(f"full (flat bed): {col.iterations} Newton iterations, residual {col.residual:.3e}, "
        f"{wall:.3f} s")
    log(f"wrote {path}")


def format_numbers(case: Case) -> str:
    rows = []
    for key, value in case.numbers().items():
        rows.append(f"{key:>14} = {value:.8g}" if math.isfinite(value) else f"{key:>14} = {value}")
    rows.append(f"{'I0 roots':>14} : {case.steady.note}")
    rows.append(f"{'I_char':>14} : {case.I_char_note}")
    return "\n".join(rows)
