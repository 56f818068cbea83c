"""Plausibility of ``fvsolver infer``'s inputs, judged by what they imply.

A profile in mm read as metres, or a flux in g/s typed as kg/s, still gives numbers; they
are physically impossible. Each check below compares one quantity with a range: outside the
*refuse* range the file is an input error (exit 2) whose message names the quantity, its
value, the range and the likely cause; outside the narrower *warn* range the inference goes
on with a warning (on the terminal, in the JSON ``warnings`` list and the table's
``warnings`` column).

========================================  =================  ==================
quantity                                  refused outside    warned outside
========================================  =================  ==================
profile span y_last - y_first             <= 10 m            <= 2 m
wetted width / grain diameter             >= 3               >= 20
max depth / grain diameter                (none)             >= 3
max depth / wetted width                  <= 1               <= 0.25
inertial number I                         1e-4 ... 10        1e-3 ... 1
========================================  =================  ==================

The span is checked before the estimation (:func:`check_profile`), the rest after it
(:func:`check_estimate`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fvsolver.errors import InputError
from fvsolver.inference.profiles import OPTION, Profile

if TYPE_CHECKING:
    from fvsolver.inference.estimate import Estimate

#: (refuse above, warn above), metres: a laboratory laser profile spans centimetres to ~1 m
SPAN_M = (10.0, 2.0)
#: (refuse below, warn below): the wetted width in grain diameters
WIDTH_GRAINS = (3.0, 20.0)
#: warn below: the maximum depth in grain diameters
DEPTH_GRAINS = 3.0
#: (refuse above, warn above): max depth / wetted width (the theory needs it small)
ASPECT = (1.0, 0.25)
#: (refuse outside, warn outside): the inferred inertial number
I_REFUSE = (1e-4, 10.0)
I_WARN = (1e-3, 1.0)


def _source(profile: Profile, key: str) -> str:
    src = profile.sources.get(key)
    if src == "file":
        return f"'# {key} = ...' in the file"
    if src == "command line":
        return OPTION[key]
    return "the default"


def _units_too_large(profile: Profile) -> str:
    if profile.params["units"] == "m":
        return ("Is the file in mm? use --units mm (or a line '# units = mm' in the file); "
                "y, s and b are read in metres by default")
    return f"y, s and b are read in mm ({_source(profile, 'units')}): are they in µm?"


def _units_too_small(profile: Profile) -> str:
    d = profile.params["grain_diameter_m"]
    hint = (f"grain_diameter_m = {d:g} ({_source(profile, 'grain_diameter_m')}) in metres "
            "(150 µm is 1.5e-4)?")
    if profile.params["units"] == "mm":
        return (f"Is the file in metres? y, s and b are read in mm "
                f"({_source(profile, 'units')}). Or is {hint}")
    return f"Is {hint} Are y, s and b in metres (--units mm reads millimetres)?"


def check_profile(profile: Profile) -> list[str]:
    """The span of the profile: refuse (InputError) or return warnings."""
    y = profile.y
    span = float(y[-1] - y[0])
    refuse, warn = SPAN_M
    where = (f"the profile spans {span:.4g} m (y = {y[0]:.4g} ... {y[-1]:.4g} m after "
             f"units = {profile.params['units']})")
    if span > refuse:
        raise InputError(f"{where}: implausible for a channel cross-section; plausible: at "
                         f"most {refuse:g} m. {_units_too_large(profile)}",
                         file=profile.path, key="profile width")
    if span > warn:
        return [f"profile width: {where}, unusually wide (more than {warn:g} m); "
                f"{_units_too_large(profile)}"]
    return []


def check_estimate(profile: Profile, est: Estimate) -> list[str]:
    """Width, depth and I implied by the estimate: refuse (InputError) or return warnings."""
    p = profile.params
    d = p["grain_diameter_m"]
    width = est.y_right - est.y_left
    warnings: list[str] = []
    name = profile.path

    grains = width / d
    refuse, warn = WIDTH_GRAINS
    what = (f"the flow is {width:.4g} m wide, {grains:.3g} grain diameters "
            f"(grain_diameter_m = {d:g})")
    if grains < refuse:
        raise InputError(f"{what}: too narrow for a granular flow; plausible: at least "
                         f"{refuse:g} grain diameters. {_units_too_small(profile)}",
                         file=name, key="wetted width")
    if grains < warn:
        warnings.append(f"wetted width: {what}: fewer than {warn:g}, so a continuum "
                        f"rheology is doubtful. {_units_too_small(profile)}")

    depth_grains = est.max_depth / d
    if depth_grains < DEPTH_GRAINS:
        warnings.append(f"max depth: the flow is {est.max_depth:.3g} m deep, "
                        f"{depth_grains:.3g} grain diameters: fewer than {DEPTH_GRAINS:g}, so "
                        f"a continuum rheology is doubtful. {_units_too_small(profile)}")

    aspect = est.max_depth / width
    refuse, warn = ASPECT
    what = (f"max depth / wetted width = {est.max_depth:.4g} m / {width:.4g} m = "
            f"{aspect:.3g}")
    if aspect > refuse:
        raise InputError(f"{what}: deeper than wide, where the shallow-layer theory (4.33) "
                         f"behind the inference does not hold; plausible: at most {refuse:g} "
                         "(usually < 0.2). Are the columns y, s, b in that order, and s and b "
                         "in the same units as y?", file=name, key="depth/width")
    if aspect > warn:
        warnings.append(f"depth/width: {what} > {warn:g}: the shallow-layer theory "
                        "(eps = H/W << 1) is stretched; expect a bias in N2 "
                        "(see --full-model)")

    inertial = est.I
    lo, hi = I_REFUSE
    wlo, whi = I_WARN
    if not lo <= inertial <= hi or not wlo <= inertial <= whi:
        q, rho = p["flux_kg_s"], p["particle_density_kg_m3"]
        inputs = (f"I is proportional to d Q / (rho_p S): flux_kg_s = {q:g} "
                  f"({_source(profile, 'flux_kg_s')}), grain_diameter_m = {d:g} "
                  f"({_source(profile, 'grain_diameter_m')}), particle_density_kg_m3 = "
                  f"{rho:g} ({_source(profile, 'particle_density_kg_m3')})")
        if inertial > whi:
            causes = [f"Is the flux in g/s ({q:g} g/s is --flux-kg-s {q / 1e3:g})?"]
            if d > 5e-3:
                causes.append(f"Is the grain diameter in mm ({d:g} mm is {d / 1e3:g} m)?")
            if rho < 100:
                causes.append(f"Is the density in g/cm^3 ({rho:g} g/cm^3 is "
                              f"{rho * 1e3:g} kg/m^3)?")
            if p["units"] == "mm":
                causes.append(f"Are y, s, b in metres, read as mm "
                              f"({_source(profile, 'units')})?")
        else:
            causes = ["Is the file in mm? use --units mm (or a line '# units = mm' in the "
                      "file)." if p["units"] == "m" else
                      f"Are y, s, b really in mm ({_source(profile, 'units')})?",
                      "Is the flux in kg/s (not kg/min or kg/h)?"]
            if d < 1e-5:
                causes.append(f"Is the grain diameter {d:g} m right?")
        why = f"{inputs}. {' '.join(causes)}"
        if not lo <= inertial <= hi:
            raise InputError(f"I = {inertial:.3g} is physically implausible; plausible: "
                             f"{lo:g} <= I <= {hi:g} (dense flows: {wlo:g} ... {whi:g}). "
                             f"{why}", file=name, key="inertial number")
        warnings.append(f"inertial number: I = {inertial:.3g} is unusual for a dense flow "
                        f"(usually {wlo:g} ... {whi:g}). {why}")
    return warnings
