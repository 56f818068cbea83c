"""What the commands do, apart from argument parsing: solve a case and write its outputs."""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import netcdf, plotting
from .asymptotic import Asymptotic, solve_asymptotic
from .atomic import atomic_write
from .case import Case, dump_toml
from .column import solve_column
from .errors import InputError


class Log:
    """Messages to ``log.txt`` (always) and to stderr (unless quiet)."""

    def __init__(self, path: Path | None, quiet: bool = False):
        self.quiet = quiet
        self.fh = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = path.open("a", encoding="utf-8")

    def __call__(self, msg: str) -> None:
        if self.fh:
            self.fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {msg}\n")
            self.fh.flush()
        if not self.quiet:
            print(msg, file=sys.stderr)

    def close(self):
        if self.fh:
            self.fh.close()
            self.fh = None


def output_dir(case: Case, out: str | None) -> Path:
    return Path(out) if out else case.directory / "output"


def case_attributes(case: Case) -> dict:
    """Global attributes common to every output of a case."""
    flow = case.resolved["flow"]
    attrs = {
        "title": case.title or case.directory.name,
        "history": netcdf.history_line(),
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
    attrs = case_attributes(case)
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


def run_full(case: Case, out: Path, log: Log) -> None:
    """The full solver. Today: the flat bed, where the full problem is one column exactly.

    On a flat, laterally periodic bed every y-derivative vanishes, so continuity and no slip
    give w = 0, the cross-stream balance gives v = 0, and the steady state is the column
    problem of :mod:`fvsolver.column` for any rheology and Froude number.
    """
    if case.channel.bounded:
        raise InputError(
            f"method 'full' is available for the 'flat' channel only in this version (the "
            f"two-dimensional solver is being built); got shape "
            f"'{case.resolved['channel']['shape']}'; allowed: 'asymptotic', or shape 'flat'",
            key="solver.method", file=case.file)
    t0 = time.perf_counter()
    solver = case.resolved["solver"]
    n = case.nsigma
    col = solve_column(case.rheology, case.theta, case.I_char, n,
                       delta=solver["regularisation"], tol=solver["tolerance"],
                       max_iter=solver["max_iterations"])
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
    i_faces = case.I_char * np.sqrt(g**2 + 4 * solver["regularisation"] ** 2) / np.sqrt(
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
