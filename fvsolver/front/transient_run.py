"""``method = "transient"``: the full problem integrated in physical time
(:mod:`fvsolver.solvers.full.transient`), ``transient.nc``, its figure and ``solution.nc``
when the run ends steady (docs/transient.md)."""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import netCDF4
import numpy as np

from fvsolver.errors import InputError, Interrupted, SolverError
from fvsolver.figures.transient import figure_transient
from fvsolver.front.attributes import case_attributes, full_attributes
from fvsolver.front.signals import wall_clock_limit
from fvsolver.io import netcdf
from fvsolver.io.atomic import atomic_path
from fvsolver.io.case import Case
from fvsolver.io.variables import describe

log = logging.getLogger(__name__)

#: the time series of transient.nc (name, long_name)
SERIES = (("width", "wetted width y_right - y_left, in units of W"),
          ("y_left", "left contact line, in units of W"),
          ("y_right", "right contact line, in units of W"),
          ("max_abs_v", "max |v| over the cross-stream velocity unknowns, in units of U"),
          ("kinetic_energy", "0.5 int (u^2 + v^2 + w^2) dA over the section, units U^2 H W"),
          ("residual", "max |R| of the steady residual (0 at a steady state)"),
          ("dt", "the last time step, in units of H/U"))


def diagnostics(prob, x) -> dict:
    f = prob.unpack(x)
    grid, flds = prob.fields(x)
    L = f["yr"] - f["yl"]
    h = grid.s - grid.b
    ke = 0.5 * L * float(np.sum((flds["u"]**2 + flds["v"]**2 + flds["w"]**2) * h[None, :])) / (
        prob.nsigma * prob.ny)
    return {"width": L, "y_left": f["yl"], "y_right": f["yr"],
            "max_abs_v": float(np.max(np.abs(f["v"]))), "kinetic_energy": ke,
            "residual": float(np.max(np.abs(prob.residual(x))))}


class TransientFile:
    """transient.nc: every record kept, the file rewritten atomically (a crash leaves the
    previous complete file)."""

    def __init__(self, path: Path, prob, attrs: dict):
        self.path, self.prob, self.attrs = path, prob, attrs
        self.records = []

    def add(self, t, x, dt):
        grid, flds = self.prob.fields(x)
        rec = (t, x.copy(), dt, grid, flds, diagnostics(self.prob, x))
        if self.records and self.records[-1][0] == t:  # the same instant: the newer state
            self.records[-1] = rec
        else:
            self.records.append(rec)

    def write(self):
        recs = self.records
        n, ny = self.prob.nsigma, self.prob.ny
        with atomic_path(self.path) as tmp, netCDF4.Dataset(tmp, "w", format="NETCDF4") as ds:
            ds.Conventions = "CF-1.11"
            ds.source = "fvsolver"
            for k, v in self.attrs.items():
                ds.setncattr(k, netcdf._attr(v))
            ds.createDimension("t", None)
            ds.createDimension("sigma", n)
            ds.createDimension("xi", ny)
            ds.createDimension("unknown", self.prob.size)
            # the unlimited time axis is "t", dimensionless (units of H/U): CF asks a coordinate
            # named "time" for a unit "<unit> since <epoch>"
            v = ds.createVariable("t", "f8", ("t",))
            v.long_name, v.units, v.cartesian_axis = "time t / (H/U)", "1", "T"
            v[:] = [r[0] for r in recs]
            v = ds.createVariable("xi", "f8", ("xi",))
            # cartesian_axis, not axis: the CF checker reads an axis-X variable as a longitude
            v.long_name, v.units, v.cartesian_axis = "wetted-width coordinate xi", "1", "X"
            v[:] = self.prob.xi_centres
            v = ds.createVariable("sigma", "f8", ("sigma",))
            # no "positive": with it the CF checker reads sigma as Z and then wants xi, a
            # dimension it cannot place, left of it (the one warning it gave); solution.nc's
            # sigma is written the same way
            v.long_name, v.units, v.cartesian_axis = (
                "terrain-following coordinate sigma = (z - b)/(s - b)", "1", "Z")
            v.comment = "0 on the base, 1 on the free surface (upward)"
            v[:] = (np.arange(n) + 0.5) / n
            for name, long_name in (("y", "cross-stream position of the column centres, in "
                                     "units of W"), ("s", "free-surface height, in units of H"),
                                    ("b", "channel base height, in units of H")):
                v = ds.createVariable(name, "f8", ("t", "xi"))
                v.long_name, v.units = long_name, "1"
                v[:] = np.array([getattr(r[3], name) for r in recs])
            for name in ("u", "v", "w", "p"):
                v = ds.createVariable(name, "f8", ("t", "sigma", "xi"), zlib=True)
                v.long_name, v.units = describe(name).long_name, "1"
                v.coordinates = "y"
                v[:] = np.array([r[4][name] for r in recs])
            for name, long_name in SERIES:
                v = ds.createVariable(name, "f8", ("t",))
                v.long_name, v.units = long_name, "1"
                v[:] = [r[2] if name == "dt" else r[5][name] for r in recs]
            v = ds.createVariable("state", "f8", ("t", "unknown"), zlib=True)
            v.long_name = "the solver's state vector (u, v, w, p, s, y_l, y_r), for --resume"
            v.units = "1"
            v[:] = np.array([r[1] for r in recs])
        return self.path


def read_records(path: Path, prob) -> list:
    """[(t, x, dt)] of every record of transient.nc; exit 2 when it does not fit."""
    if not path.exists():
        raise InputError(f"--resume: no {path} to resume from", key="--resume")
    with netCDF4.Dataset(path) as ds:
        if "state" not in ds.variables or ds.dimensions["unknown"].size != prob.size:
            raise InputError(f"--resume: {path} holds no state of this grid's {prob.size} "
                             "unknowns", key="grid")
        if ds.dimensions["t"].size == 0:
            raise InputError(f"--resume: {path} holds no record", key="--resume")
        return [(float(t), np.array(x, dtype=float), float(d))
                for t, x, d in zip(ds["t"][:], ds["state"][:], ds["dt"][:])]


def rest_state(prob, x):
    """Rest: u = v = w = 0, a flat surface holding the same area, p = h (1 - sigma)."""
    from fvsolver.solvers.full.transient_model import consistent_start

    f = prob.unpack(x.copy())
    level = float(np.mean(f["s"]))
    x = prob.pack(0 * f["u"], 0 * f["v"], 0 * f["w"], f["p"], np.full_like(f["s"], level),
                  f["yl"], f["yr"])
    x = consistent_start(prob, x)
    f = prob.unpack(x)
    h = f["s"] - np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    sig = (np.arange(prob.nsigma) + 0.5) / prob.nsigma
    a, b = prob.offsets["p"]
    x[a:b] = ((1 - sig)[:, None] * h[None, :]).ravel()
    return x


def ill_posed_in_time(case: Case, prob, x, which: str) -> float:
    """Warn, in one line, where Barker-Gray's first-order criterion fails in ``x``: there
    the equations in time are ill-posed (short waves grow the faster the shorter, so the
    integration depends on the grid and blows up as it is refined); the share of cells."""
    from fvsolver.model.wellposed import ill_posed_flag

    i = prob.fields(x)[1]["inertial_number"]
    flag = ill_posed_flag(case.rheology.mu1, i).astype(bool)
    share = float(np.mean(flag))
    if share > 0:
        window = ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in case.admissibility().window)
        log.warning(f"warning: the time integration is ill-posed in {100 * share:.3g} % of the "
                    f"cells of the {which} state (I {float(i[flag].min()):.3g}-"
                    f"{float(i[flag].max()):.3g}; mu1 is well-posed for I in "
                    f"{window or 'no range'}): perturbations there grow the faster the finer "
                    "the grid, so no result of this transient is grid-independent; a "
                    "regularised mu1 (law = \"barker-gray\", docs/guide.md) is well-posed")
    return share


def run_transient(case: Case, out: Path, resume: bool = False):
    """Integrate from the asymptotic state (``[solver] transient_start``: or from rest, or
    from transient.nc with --resume) until steady, ``[flow] t_end`` or the wall-time limit."""
    if not case.channel.bounded:
        raise InputError("method = 'transient' needs a bounded channel (contact lines); the "
                         "flat bed's steady state is one column (method = 'full')",
                         key="solver.method")
    case.require_admissible(warn=log.warning)
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.solvers.full import FullProblem, FullSolution
    from fvsolver.solvers.full.starts import initial_state
    from fvsolver.solvers.full.transient import TransientSettings, integrate

    st = case.settings.solver
    area = st.area
    start = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                        case.I_char, case.nsigma, case.ny, st.regularisation,
                        clustering=case.clustering)
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    x0 = initial_state(start, asym)
    if st.control == "flux":
        area = start.area_of(x0)
        log.info(f"transient: an x-invariant flow conserves its cross-section, so the flux is "
                 f"an outcome: the area is held at the asymptotic state's, {area:.12g}")
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, case.nsigma, case.ny, st.regularisation, "area", area,
                       clustering=case.clustering)
    t0 = 0.0
    path = out / "transient.nc"
    attrs = {**case_attributes(case), "area": area}
    tf = TransientFile(path, prob, attrs)
    if resume:
        for t, x, d in read_records(path, prob):
            tf.add(t, x, d)
        t0, x0 = tf.records[-1][0], tf.records[-1][1]
        log.info(f"resuming from {path} at t = {t0:.6g} ({len(tf.records)} records)")
    elif st.transient_start == "rest":
        x0 = rest_state(prob, x0)
    ill_posed_in_time(case, prob, x0, "start")
    t_end = case.settings.flow.t_end or math.inf
    every = case.settings.output.transient_every
    stale = out / "solution.nc"
    if stale.exists():
        stale.unlink()
    settings = TransientSettings(t_end=t_end, tol=st.tolerance, max_steps=st.max_iterations,
                                 max_wall_time_s=st.max_wall_time_s,
                                 error_norm=st.transient_error_norm)
    if not resume:
        tf.add(t0, x0, 0.0)
    tf.write()
    series = [(r[0], r[5]) for r in tf.records]  # every step, for the figure
    wall0 = time.perf_counter()

    last = [None]

    def on_step(t, x, dt, info):
        k = info["steps"]
        last[0] = (t, x.copy(), dt)
        series.append((t, diagnostics(prob, x)))
        if k % every == 0:
            tf.add(t, x, dt)
            tf.write()
            el = time.perf_counter() - wall0
            eta = ""
            if math.isfinite(t_end) and t > t0:
                eta = f", ETA {el * (t_end - t) / (t - t0):.0f} s"
            log.info(f"transient step {k}: t = {t:.6g}, dt = {dt:.3g}, steady residual "
                     f"{info['residual']:.3e}, {info['rejected']} rejected, {el:.1f} s{eta}")

    try:
        with wall_clock_limit(st.max_wall_time_s, wall0):  # wherever a step is
            res = integrate(prob, x0, settings, t0=t0, on_step=on_step)
    except Interrupted as exc:  # SIGINT / SIGTERM / the wall time: the last accepted state
        if last[0] is not None and (not tf.records or tf.records[-1][0] < last[0][0]):
            tf.add(*last[0])
            tf.write()
        exc.message = (f"interrupted by {exc.name} at t = {tf.records[-1][0]:.6g}; the state "
                       f"is in {path} (resume with --resume)")
        log.info(exc.message)
        raise
    except SolverError as exc:
        if exc.solution is not None:
            tf.add(exc.solution.t, exc.solution.x, exc.solution.dt)
            tf.write()
        raise type(exc)(f"{exc}; the last state is in {path} (resume with --resume)",
                        solution=None) from exc
    tf.add(res.t, res.x, res.dt)
    log.info(f"wrote {tf.write()}")
    log.info(f"transient: {res.status} at t = {res.t:.6g} after {res.steps} steps "
             f"({res.counts['rejected']} rejected, {res.counts['jacobians']} Jacobians, "
             f"{res.counts['factorisations']} factorisations), steady residual "
             f"{res.residual:.3e}, {res.wall_time_s:.2f} s")
    if case.settings.output.figures:
        p = figure_transient(out / "figures" / "transient.png", series,
                   case.title or case.directory.name)
        log.info(f"wrote {p}")
    if res.status == "steady":
        sol = FullSolution(prob, res.x, res.steps, res.residual, prob.residual_norms(res.x),
                           [], res.wall_time_s, asymptotic=asym)
        grid, fields = sol.fields()
        fattrs = full_attributes(case, sol, grid)
        fattrs.update(solver="transient (BDF2 in physical time) to a steady state",
                      transient_time=res.t)
        p = netcdf.write_fields(out / "solution.nc", grid.y, grid.sigma, grid.b, grid.s,
                                fields, fattrs)
        log.info(f"wrote {p}")
    return res
