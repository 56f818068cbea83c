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
from .case import Case, dump_toml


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
    text = dump_toml(case.resolved, header=f"Every value used by fvsolver for {case.file}")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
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


def format_numbers(case: Case) -> str:
    rows = []
    for key, value in case.numbers().items():
        rows.append(f"{key:>14} = {value:.8g}" if math.isfinite(value) else f"{key:>14} = {value}")
    rows.append(f"{'I0 roots':>14} : {case.steady.note}")
    rows.append(f"{'I_char':>14} : {case.I_char_note}")
    return "\n".join(rows)
