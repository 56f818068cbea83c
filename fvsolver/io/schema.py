"""The case-file schema: every key of ``case.toml``, its kind, default and allowed range
(:data:`SCHEMA`), the check of one value against it (:func:`check_value`), and ``--set``
overrides (:func:`parse_override`, :func:`apply_overrides`, :func:`override_texts`).

Errors are :class:`~fvsolver.errors.InputError` naming the key, the value and what is allowed.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from fvsolver.errors import InputError
from fvsolver.io.toml_writer import toml_value
from fvsolver.model.shapes import channel_specs
from fvsolver.spec import REQUIRED, Spec  # noqa: F401  (REQUIRED: re-exported)

#: absurd grids are refused by the schema itself (the memory estimate refuses the rest)
MAX_NY = 100_000
MAX_NSIGMA = 10_000

#: The case-file schema. Channel parameters and rheology laws are declared by the shapes and laws
#: and checked by their builders.
SCHEMA: dict[str, dict[str, Spec]] = {
    "channel": channel_specs(),  # the registered shapes' parameters (model/channel.py)
    "flow": {
        "theta_deg": Spec("float", lo=0.0, hi=90.0),
        "epsilon": Spec("float", lo=0.0, hi=10.0, hi_open=False),
        "froude": Spec("float", 0.0, lo=0.0, lo_open=False),
        "flux_kg_s": Spec("float", lo=0.0),
        "grain_diameter_m": Spec("float", lo=0.0),
        "particle_density_kg_m3": Spec("float", lo=0.0),
        "volume_fraction": Spec("float", lo=0.0, hi=1.0),
        "gravity_m_s2": Spec("float", 9.81, lo=0.0),
        "t_end": Spec("float", 0.0, lo=0.0, lo_open=False,
                      doc="method = transient: the final time, in units of H/U (0: until "
                          "steady)"),
    },
    "grid": {
        "ny": Spec("int", 128, lo=1, lo_open=False, hi=MAX_NY, hi_open=False),
        "nsigma": Spec("int", 32, lo=2, lo_open=False, hi=MAX_NSIGMA, hi_open=False),
        "clustering": Spec("float", 0.7, lo=0.0, hi=0.95, lo_open=False, hi_open=False,
                           doc="strength a of the columns' clustering toward the contact "
                               "lines, xi = zeta - a sin(2 pi zeta)/(2 pi): the edge columns "
                               "are (1 - a)/(1 + a) as wide as the central ones; 0 uniform; "
                               "0.7 chosen by measurement (docs/edge.md section 5)"),
    },
    "solver": {
        "method": Spec("str", "full", choices=("full", "projection", "auto", "asymptotic",
                                             "transient", "multigrid"),
                       doc="full: the coupled full solver; projection: the same equations, "
                           "each step by GMRES with the pressure-correction sweep as "
                           "preconditioner (docs/projection.md); auto: "
                           "full with the benchmarked defaults; multigrid: the full solver "
                           "with GMRES preconditioned by rediscretised coarse grids (whole "
                           "domain; docs/projection.md); transient: integrated in "
                           "physical time (docs/transient.md)"),
        "transient_start": Spec("str", "asymptotic", choices=("asymptotic", "rest"),
                                doc="method = transient: the initial state"),
        "transient_error_norm": Spec("str", "max", choices=("max", "rms"),
                                     doc="method = transient: the local error's norm over "
                                         "the unknowns: rms, or max (the thin edge columns "
                                         "cannot hide in the mean; docs/transient.md)"),
        "tolerance": Spec("float", 1e-8, lo=0.0),
        "max_iterations": Spec("int", 200000, lo=1, lo_open=False),
        "max_wall_time_s": Spec("float", 86400.0, lo=0.0,
                                doc="wall-clock limit of the full solver (seconds)"),
        "regularisation": Spec("float", 1e-6, lo=0.0, hi=1e-2, lo_open=False, hi_open=False,
                               doc="delta in |D| -> sqrt(|D|^2 + delta^2); |D| is O(1), so "
                                   "delta > 1e-2 changes the solution itself"),
        "admissibility": Spec("str", "refuse", choices=("refuse", "warn"),
                              doc="laws whose mu1/C falls below tan(theta) at large I: refuse "
                                  "(exit 2) or only warn (full solver)"),
        "control": Spec("str", "flux", choices=("flux", "area")),
        "area": Spec("float", lo=0.0),
        "linear": Spec("str", "auto", choices=("auto", "superlu", "pardiso", "multigrid"),
                       doc="the implicit steps' linear solver: sparse LU (auto: PARDISO if "
                           "pypardiso is installed, else SuperLU) or multigrid: Newton-Krylov, "
                           "GMRES preconditioned by the column-block multigrid"),
    },
    "output": {
        "figures": Spec("bool", True),
        "transient_every": Spec("int", 10, lo=1, lo_open=False,
                                doc="method = transient: a record of transient.nc every so "
                                    "many steps (and at the end)"),
    },
    # the grain-scale scene of `fvsolver dem` (fvsolver.dem; docs/dem.md); read only by it
    "dem": {
        "depth_grains": Spec("float", lo=1.0, doc="H/d (dimensionless cases only: a "
                                                  "dimensional case has H and d)"),
        "grain_diameter_m": Spec("float", 0.8e-3, lo=0.0, doc="d (dimensionless cases)"),
        "particle_density_kg_m3": Spec("float", 2650.0, lo=0.0,
                                       doc="rho_p (dimensionless cases)"),
        "volume_fraction": Spec("float", 0.55, lo=0.0, hi=0.74,
                                doc="phi of the fill and of the scales (dimensionless cases)"),
        "stiffness_N_m": Spec("float", lo=0.0, doc="k_n; default: rigidity * P d"),
        "rigidity": Spec("float", 1e4, lo=1e4, lo_open=False,
                         doc="k_n / (P d), P = phi rho_p g h_max cos(theta); >= 1e4 (rigid "
                             "grains)"),
        "restitution": Spec("float", 0.24, lo=0.0, hi=1.0),
        "friction": Spec("float", 0.4, lo=0.0, lo_open=False, doc="mu_p"),
        "tangential_damping": Spec("float", 0.5, lo=0.0, lo_open=False,
                                   doc="gamma_t / gamma_n"),
        "periodic_length": Spec("float", 20.0, lo=2.0, lo_open=False, doc="in d"),
        "duration_s": Spec("float", 25.0, lo=0.0),
        "output_interval_s": Spec("float", 0.012, lo=0.0),
        "window_s": Spec("float", lo=0.0, lo_open=False,
                         doc="time window of the coarse-graining's block averages; default: "
                             "four autocorrelation times; 0: one window"),
        "seed": Spec("int", 2024, lo=1, lo_open=False, hi=2**31 - 1, hi_open=False),
        "start": Spec("str", "", doc="a LAMMPS data file of this scene's grains to start "
                                     "from instead of the packing (relative to the case "
                                     "directory; an earlier run's OUT/dem/state.data)"),
    },
}
TOP_LEVEL = {"title": Spec("str", "")}
SECTIONS = (*SCHEMA, "rheology")
RHEOLOGY_KEYS = ("mu1", "N1", "N2")
DIMENSIONAL_KEYS = ("flux_kg_s", "grain_diameter_m", "particle_density_kg_m3", "volume_fraction")

def suggest(word: str, options) -> str:
    match = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    return f" (did you mean '{match[0]}'?)" if match else ""


def check_value(key: str, spec: Spec, value: Any) -> Any:
    """Type- and range-check one value; return it normalised (ints to floats for floats)."""

    def bad(why: str):
        raise InputError(f"{value!r} is not allowed ({why}); allowed: {spec.allowed()}", key=key)

    if spec.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            bad("not a number")
        value = float(value)
        if not math.isfinite(value):
            bad("not finite")
    elif spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            bad("not an integer")
    elif spec.kind == "str":
        if not isinstance(value, str):
            bad("not a string")
        if spec.choices and value not in spec.choices:
            bad("unknown" + suggest(value, spec.choices))
        return value
    elif spec.kind == "bool":
        if not isinstance(value, bool):
            bad("not a boolean")
        return value
    elif spec.kind == "list":
        if not isinstance(value, list) or not value or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        ):
            bad("not a non-empty list of finite numbers")
        return [float(v) for v in value]
    if spec.lo is not None and (value <= spec.lo if spec.lo_open else value < spec.lo):
        bad("too small")
    if spec.hi is not None and (value >= spec.hi if spec.hi_open else value > spec.hi):
        bad("too large")
    return value


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` -> (["section", "key"], value); the value is parsed as TOML."""
    if "=" not in text:
        raise InputError(f"--set {text!r}: expected KEY=VALUE, e.g. --set grid.ny=64", key="--set")
    key, raw = text.split("=", 1)
    path = [p.strip() for p in key.strip().split(".")]
    if not all(path):
        raise InputError(f"--set {text!r}: empty key component", key="--set")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word: take it as a string
    return path, value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    for text in overrides or []:
        path, value = parse_override(text)
        node = data
        for part in path[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise InputError(f"--set {text!r}: {part!r} is a value, not a table", key="--set")
            node = child
        node[path[-1]] = value
    return data


def override_texts(overrides: Mapping[str, Any] | Iterable[str] | None) -> list[str]:
    """Overrides as ``KEY=VALUE`` texts: a list of texts as given, or a mapping
    ``{"grid.ny": 64}`` whose values are written as TOML (so they parse back to themselves)."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        return [overrides]
    if isinstance(overrides, Mapping):
        return [f"{key}={toml_value(value)}" for key, value in overrides.items()]
    return list(overrides)
