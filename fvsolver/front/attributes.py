"""What the output files of a case say about it: the global attributes common to every file
(:func:`case_attributes`, with ``history`` the command that makes it), those of the asymptotic
and the full solution, the well-posedness diagnostic and the hint of a failed run; the
output folder and ``case.resolved.toml``."""

from __future__ import annotations

import logging
import os
import shlex
from pathlib import Path

import numpy as np

from fvsolver.asymptotic.solution import Asymptotic
from fvsolver.front.invocation import current as current_invocation
from fvsolver.io import netcdf
from fvsolver.io.atomic import atomic_write
from fvsolver.io.case import DICT_CASE, Case
from fvsolver.io.toml_writer import dump_toml
from fvsolver.model import columns

log = logging.getLogger(__name__)

#: the command line or API call being run (``history``); None: derived from the case


def output_dir(case: Case, out: str | Path | None) -> Path:
    """The output folder: ``out``, or ``CASE_DIR/output``."""
    return Path(out) if out else case.directory / "output"


def command_line(case: Case, command: str) -> list[str]:
    """The fvsolver command that makes an output of ``case``: the command, the case and its
    ``--set`` overrides (Case.overrides), whoever called (the CLI, a sweep, Python)."""
    if case.file == DICT_CASE:
        target = DICT_CASE  # a case given as a dict (Python): no file to name
    else:
        target = case.directory if Path(case.file).name == "case.toml" else Path(case.file)
    args = [command, str(target)]
    for text in case.overrides:
        args += ["--set", text]
    return args


def case_attributes(case: Case, command: str = "run") -> dict:
    """Global attributes common to every output of a case; ``history`` is the command or
    API call being run (:func:`invoked_as`), else the command that makes it
    (:func:`command_line`)."""
    invocation = current_invocation()
    if invocation is not None:
        history = netcdf.history_entry(invocation)
    else:
        history = netcdf.history_line([shlex.join(command_line(case, command))])
    attrs = {
        "title": case.title or case.directory.name,
        "history": history,
        "case_overrides": shlex.join(case.overrides) if case.overrides else "none",
        "case": case.directory.name,
        "epsilon": case.epsilon,
        "theta_deg": case.settings.flow.theta_deg,
        "froude": case.froude,
        "channel_shape": case.settings.channel.shape,
        "dimensional_case": int(case.dimensional),
        "column_clustering": case.clustering,
    }
    if case.scales is not None:
        sc = case.scales
        attrs.update(H_m=sc.H, W_m=sc.W, U_m_s=sc.U, P_Pa=sc.P, flux_kg_s=sc.flux,
                     grain_diameter_m=sc.grain_diameter,
                     particle_density_kg_m3=sc.particle_density,
                     volume_fraction=sc.volume_fraction, gravity_m_s2=sc.gravity)
    return attrs


def write_resolved(case: Case, out: Path) -> Path:
    """``case.resolved.toml``: every value used, defaults included (a table channel's file
    relative to ``out``)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "case.resolved.toml"
    resolved = case.resolved
    if case.settings.channel.file is not None:  # keep the table reachable from the output
        table = (case.directory / case.settings.channel.file).resolve()
        channel = dict(resolved["channel"], file=os.path.relpath(table, out.resolve()))
        resolved = dict(resolved, channel=channel)
    text = dump_toml(resolved, header=f"Every value used by fvsolver for {case.file}")
    atomic_write(path, lambda fh: fh.write(text))
    return path


def asymptotic_attributes(case: Case, sol: Asymptotic) -> dict:
    """The global attributes of ``asymptotic.nc``."""
    attrs = case_attributes(case, "asymptotic")
    attrs.update(sol.summary())
    attrs["inertial_number_roots"] = sol.steady.note
    attrs["I_char_definition"] = case.I_char_note
    if case.scales is not None:
        attrs["width_m"] = sol.width * case.scales.W
    return attrs


def full_attributes(case: Case, sol, grid, command: str = "run") -> dict:
    """The global attributes of ``solution.nc`` (the full solution ``sol`` on ``grid``)."""
    st = sol.state
    attrs = case_attributes(case, command)
    a = sol.asymptotic
    r_fit = columns.surface_ratio_fit(grid.xi, grid.b, grid.s)
    r_mid = columns.surface_ratio_fit(grid.xi, grid.b, grid.s, band=columns.CENTRAL_BAND)
    attrs.update(
        I_char=case.I_char, I0=case.steady.I0, C=float(case.rheology.C(case.steady.I0)),
        surface_ratio=float(case.rheology.surface_ratio(case.steady.I0)),
        surface_ratio_fit=r_fit, surface_ratio_fit_central=r_mid,
        width=float(st["yr"] - st["yl"]), y_left=float(st["yl"]),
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


def well_posedness_diagnostic(case: Case, fields: dict, attrs: dict) -> None:
    """Barker-Gray's first-order criterion per cell (``ill_posed``) and its summary."""
    from fvsolver.model.wellposed import ill_posed_flag

    flag = ill_posed_flag(case.rheology.mu1, fields["inertial_number"])
    fields["ill_posed"] = flag
    a = case.admissibility()
    attrs["ill_posed_fraction"] = float(np.mean(flag))
    attrs["mu1_well_posed_window"] = ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in a.window)
    attrs["surface_stress_reserve"] = a.ratio_min_tail - 1
    if flag.any():
        log.info(f"note: Barker-Gray's first-order criterion fails for mu1 in "
            f"{100 * float(np.mean(flag)):.3g} % of the cells (ill_posed in solution.nc; mu1 is "
            f"well-posed for I in {attrs['mu1_well_posed_window'] or 'no range'})")


def peak_hint(case: Case, prob, x) -> str:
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
