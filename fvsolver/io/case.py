"""Case directories: read ``case.toml``, apply ``--set`` overrides, validate, resolve.

Everything a run uses is resolved here, before any computation: defaults filled in, every
value checked, the channel, rheology and scales built. Errors are :class:`InputError` naming
the file, the key, the value and what is allowed (exit code 2).
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fvsolver.errors import InputError, PhysicsError
from fvsolver.model.channel import SHAPE_PARAMETERS, Channel, make_channel
from fvsolver.model.rheology import Rheology, SteadyState, make_rheology
from fvsolver.model.scales import Scales, dimensional_scales, nondimensionalise

CASE_FILE = "case.toml"
REQUIRED = object()
#: absurd grids are refused by the schema itself (the memory estimate refuses the rest)
MAX_NY = 100_000
MAX_NSIGMA = 10_000


@dataclass(frozen=True)
class Spec:
    """One scalar key: its kind, default and allowed range."""

    kind: str  # "float" | "int" | "str" | "bool" | "list"
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = True
    choices: tuple[str, ...] | None = None
    doc: str = ""

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.lo is not None and self.hi is not None:
            return (f"a number in {'(' if self.lo_open else '['}{self.lo:g}, "
                    f"{self.hi:g}{')' if self.hi_open else ']'}")
        if self.lo is not None:
            return f"a number {'>' if self.lo_open else '>='} {self.lo:g}"
        return {"str": "a string", "bool": "true or false", "list": "a list of numbers"}.get(
            self.kind, "a number")


#: The case-file schema. Channel parameters and rheology laws are checked by their builders.
SCHEMA: dict[str, dict[str, Spec]] = {
    "channel": {
        "shape": Spec("str", "parabola", choices=tuple(SHAPE_PARAMETERS)),
        "radius_m": Spec("float", lo=0.0, doc="parabola, dimensional: b = y^2/(2R)"),
        "coefficients": Spec("list", doc="polynomial: b = sum c_k y^k"),
        "wavelength": Spec("float", 2.0, lo=1.0, doc="cosine, dimensionless"),
        "amplitude_m": Spec("float", lo=0.0, doc="cosine, dimensional"),
        "wavelength_m": Spec("float", lo=0.0, doc="cosine, dimensional"),
        "exponent": Spec("float", 2.0, lo=2.0, lo_open=False, doc="power: b = |2y|^n"),
        "depth_m": Spec("float", lo=0.0, doc="power, dimensional"),
        "half_width_m": Spec("float", lo=0.0, doc="power, dimensional"),
        "file": Spec("str", doc="table: CSV with columns y,b"),
        "smoothing": Spec("float", lo=0.0, lo_open=False, doc="table: spline penalty"),
    },
    "flow": {
        "theta_deg": Spec("float", lo=0.0, hi=90.0),
        "epsilon": Spec("float", lo=0.0, hi=10.0, hi_open=False),
        "froude": Spec("float", 0.0, lo=0.0, lo_open=False),
        "flux_kg_s": Spec("float", lo=0.0),
        "grain_diameter_m": Spec("float", lo=0.0),
        "particle_density_kg_m3": Spec("float", lo=0.0),
        "volume_fraction": Spec("float", lo=0.0, hi=1.0),
        "gravity_m_s2": Spec("float", 9.81, lo=0.0),
    },
    "grid": {
        "ny": Spec("int", 128, lo=1, lo_open=False, hi=MAX_NY, hi_open=False),
        "nsigma": Spec("int", 32, lo=2, lo_open=False, hi=MAX_NSIGMA, hi_open=False),
    },
    "solver": {
        "method": Spec("str", "full", choices=("full", "asymptotic")),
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
    },
    "output": {
        "figures": Spec("bool", True),
    },
}
TOP_LEVEL = {"title": Spec("str", "")}
SECTIONS = (*SCHEMA, "rheology")
RHEOLOGY_KEYS = ("mu1", "N1", "N2")
DIMENSIONAL_KEYS = ("flux_kg_s", "grain_diameter_m", "particle_density_kg_m3", "volume_fraction")


def _suggest(word: str, options) -> str:
    match = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    return f" (did you mean '{match[0]}'?)" if match else ""


def _check_value(key: str, spec: Spec, value: Any) -> Any:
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
            bad("unknown" + _suggest(value, spec.choices))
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


@dataclass
class Case:
    """A validated case, with everything derived that a solver needs."""

    directory: Path
    file: str
    resolved: dict
    dimensional: bool
    channel: Channel  # dimensionless (units of W and H)
    channel_input: Channel  # as given (metres in a dimensional case)
    rheology: Rheology
    theta: float  # radians
    epsilon: float
    froude: float
    I_char: float
    steady: SteadyState
    scales: Scales | None
    I_char_note: str = "mu1^-1(tan theta), eq. (3.15)"
    #: the ``--set`` overrides load_case applied, in order (recorded in every output's history)
    overrides: tuple[str, ...] = ()
    _admissibility: object = field(default=None, repr=False, compare=False)

    @property
    def title(self) -> str:
        return self.resolved.get("title", "")

    @property
    def method(self) -> str:
        return self.resolved["solver"]["method"]

    @property
    def ny(self) -> int:
        return self.resolved["grid"]["ny"]

    @property
    def nsigma(self) -> int:
        return self.resolved["grid"]["nsigma"]

    def solver_settings(self):
        """The full solver's settings (:class:`fvsolver.solvers.full.SolverSettings`) of the
        case's ``[solver]`` table."""
        from fvsolver.solvers.full.settings import SolverSettings

        s = self.resolved["solver"]
        return SolverSettings(tol=s["tolerance"], max_iter=s["max_iterations"],
                              delta=s["regularisation"], control=s["control"],
                              area=s.get("area"))

    def admissibility(self):
        """The laws' admissibility for the full problem (:mod:`fvsolver.model.wellposed`),
        cached."""
        if self._admissibility is None:
            from fvsolver.model.wellposed import analyse

            self._admissibility = analyse(self.rheology, self.theta, self.steady.I0)
        return self._admissibility

    def require_admissible(self, warn=None) -> None:
        """Refuse (PhysicsError, exit 2) laws the full problem cannot carry at the surface.

        The flat bed is exempt: u_y = 0 there, so I stays at I0 up to the surface. With
        ``[solver] admissibility = "warn"`` (or for the asymptotic method) ``warn(msg)`` is
        called instead.
        """
        if not self.channel.bounded:
            return
        a = self.admissibility()
        if a.well_posed:
            if a.fragile and warn is not None:
                warn(f"warning: {a.summary().splitlines()[0]}")
            return
        if self.resolved["solver"]["admissibility"] == "warn":
            if warn is not None:
                warn(f"warning ([solver] admissibility = \"warn\"): {a.refusal()}; the "
                     "result depends on the grid near the free surface")
            return
        raise PhysicsError(a.refusal() + '; or set [solver] admissibility = "warn" to run '
                           "the full solver anyway", key="rheology", file=self.file)

    def numbers(self) -> dict[str, float]:
        """The dimensionless numbers ``check`` prints (eps, Fr, I_char, I0, C, r)."""
        i0 = self.steady.I0
        out = {
            "epsilon": self.epsilon,
            "froude": self.froude,
            "I_char": self.I_char,
            "I0": i0,
            "C": float(self.rheology.C(i0)),
            "B": float(self.rheology.B(i0)),
            "mu1_I0": float(self.rheology.mu1(i0)),
            "N1_I0": float(self.rheology.N1(i0)),
            "N2_I0": float(self.rheology.N2(i0)),
            "surface_ratio": float(self.rheology.surface_ratio(i0)),
        }
        if self.scales is not None:
            out.update(H_m=self.scales.H, W_m=self.scales.W, U_m_s=self.scales.U)
        return out


def load_case(directory: str | Path, overrides: list[str] | None = None) -> Case:
    """Read, override, validate and resolve ``DIRECTORY/case.toml``."""
    directory = Path(directory)
    path = directory / CASE_FILE
    file = str(path)
    if directory.is_file() and directory.name.endswith(".toml"):
        path, directory, file = directory, directory.parent, str(directory)
    if not path.is_file():
        raise InputError(f"no {CASE_FILE} in this directory (a case is a directory holding "
                         f"{CASE_FILE})", file=str(directory))
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=file) from None
    try:
        data = apply_overrides(data, overrides or [])
        case = _resolve(data, directory, file)
        case.overrides = tuple(overrides or ())
        return case
    except InputError as exc:
        if exc.file is None:
            exc.file = file
        raise


def _resolve(data: dict, directory: Path, file: str) -> Case:
    for top, value in data.items():
        if top in SECTIONS:
            if not isinstance(value, dict):
                raise InputError(f"{value!r} must be a table [{top}]", key=top)
        elif top not in TOP_LEVEL:
            raise InputError(
                f"unknown section or key{_suggest(top, [*SECTIONS, *TOP_LEVEL])}; "
                f"allowed: {', '.join([*TOP_LEVEL, *SECTIONS])}", key=top)
    resolved: dict[str, Any] = {"title": _check_value("title", TOP_LEVEL["title"],
                                                      data.get("title", ""))}
    given: dict[str, set[str]] = {}
    for section, specs in SCHEMA.items():
        table = data.get(section, {})
        given[section] = set(table)
        out = {}
        for key, value in table.items():
            if key not in specs:
                raise InputError(
                    f"unknown key{_suggest(key, specs)}; allowed in [{section}]: "
                    f"{', '.join(specs)}", key=f"{section}.{key}")
            out[key] = _check_value(f"{section}.{key}", specs[key], value)
        resolved[section] = out

    flow = resolved["flow"]
    if "theta_deg" not in flow:
        raise InputError("missing: the slope angle in degrees, 0 < theta_deg < 90",
                         key="flow.theta_deg")
    dim_given = [k for k in DIMENSIONAL_KEYS + ("gravity_m_s2",) if k in flow]
    dimensional = bool(dim_given)
    if dimensional and "epsilon" in flow:
        raise InputError(
            f"epsilon = {flow['epsilon']!r} together with {', '.join(dim_given)}: give either "
            "epsilon (dimensionless case) or flux_kg_s, grain_diameter_m, "
            "particle_density_kg_m3, volume_fraction (dimensional case), not both",
            key="flow.epsilon")
    if dimensional:
        missing = [k for k in DIMENSIONAL_KEYS if k not in flow]
        if missing:
            raise InputError(f"a dimensional case needs {', '.join(missing)} too",
                             key="flow." + missing[0])
        if "froude" in flow:
            raise InputError(
                f"froude = {flow['froude']!r}: in a dimensional case Fr follows from the scales "
                "(Fr = I_char (H/d) sqrt(phi)); remove it", key="flow.froude")
        flow.setdefault("gravity_m_s2", SCHEMA["flow"]["gravity_m_s2"].default)
    else:
        if "epsilon" not in flow:
            raise InputError(
                "missing: give epsilon (dimensionless case) or flux_kg_s, grain_diameter_m, "
                "particle_density_kg_m3, volume_fraction (dimensional case)",
                key="flow.epsilon")
        flow.setdefault("froude", 0.0)

    channel_table = _resolve_channel(resolved["channel"], dimensional)
    resolved["channel"] = channel_table
    for section in ("grid", "solver", "output"):
        for key, spec in SCHEMA[section].items():
            if key not in resolved[section] and spec.default is not REQUIRED:
                resolved[section][key] = spec.default
    solver = resolved["solver"]
    if solver["control"] == "area" and "area" not in solver:
        raise InputError("control = 'area' needs the cross-section area: area = ... (> 0)",
                         key="solver.area")
    if solver["control"] == "area" and channel_table["shape"] == "flat":
        raise InputError("control = 'area' needs a bounded channel (the flat bed has depth 1); "
                         "allowed: 'flux'", key="solver.control")
    if solver["control"] == "flux" and "area" in solver:
        raise InputError(f"area = {solver['area']!r} is only used with control = 'area'",
                         key="solver.area")
    if channel_table["shape"] != "flat" and resolved["grid"]["ny"] < 4:
        raise InputError(f"{resolved['grid']['ny']} is not allowed; allowed: ny >= 4 "
                         "(ny = 1 only for the flat bed)", key="grid.ny")

    _check_resources(resolved)

    rheo_table = data.get("rheology", {})
    for key in rheo_table:
        if key not in RHEOLOGY_KEYS:
            raise InputError(f"unknown key{_suggest(key, RHEOLOGY_KEYS)}; allowed: "
                             f"{', '.join(RHEOLOGY_KEYS)}", key=f"rheology.{key}")
    if "mu1" not in rheo_table:
        raise InputError("missing: the friction law, e.g. mu1 = { law = \"jop\", mu_s = 0.382, "
                         "mu_2 = 0.643, I_0 = 0.279 }", key="rheology.mu1")
    rheology = make_rheology(rheo_table)
    resolved["rheology"] = {k: getattr(rheology, k).to_dict() for k in RHEOLOGY_KEYS}

    theta = math.radians(flow["theta_deg"])
    steady = rheology.steady_inertial_number(theta)
    try:
        i_char = rheology.characteristic_inertial_number(theta)
        i_char_note = "mu1^-1(tan theta), eq. (3.15)"
    except PhysicsError:
        # a steady flow exists (C != 1 moves I0) although mu1 never equals tan(theta)
        i_char = steady.I0
        i_char_note = ("I0 of (4.13): mu1(I) = tan(theta) has no root, so (3.15) cannot "
                       "define the scale")
    channel_input = make_channel(channel_table, dimensional, directory)
    if dimensional:
        if channel_table["shape"] == "flat":
            raise InputError("'flat' has no width scale; use it in a dimensionless case",
                             key="channel.shape")
        scales = dimensional_scales(
            channel_input, theta, i_char, flow["flux_kg_s"], flow["grain_diameter_m"],
            flow["particle_density_kg_m3"], flow["volume_fraction"], flow["gravity_m_s2"])
        channel = nondimensionalise(channel_input, scales)
        epsilon, froude = scales.epsilon, scales.froude
    else:
        scales = None
        channel = channel_input
        epsilon, froude = flow["epsilon"], flow["froude"]
    return Case(directory=directory, file=file, resolved=resolved, dimensional=dimensional,
                channel=channel, channel_input=channel_input, rheology=rheology, theta=theta,
                epsilon=epsilon, froude=froude, I_char=i_char, steady=steady, scales=scales,
                I_char_note=i_char_note)


def _check_resources(resolved: dict) -> None:
    """Refuse a grid whose estimated memory exceeds what this machine has (before solving)."""
    from fvsolver.io.resources import memory_problem

    ny, nsigma = resolved["grid"]["ny"], resolved["grid"]["nsigma"]
    full = (resolved["solver"]["method"] == "full"
            and resolved["channel"]["shape"] != "flat")
    why = memory_problem(ny, nsigma, full)
    if why:
        raise InputError(why, key="grid.ny")


def _resolve_channel(table: dict, dimensional: bool) -> dict:
    shape = table.get("shape", "parabola")
    names = SHAPE_PARAMETERS[shape][1 if dimensional else 0]
    mode = "dimensional" if dimensional else "dimensionless"
    out = {"shape": shape}
    for key, value in table.items():
        if key == "shape":
            continue
        if key not in names:
            allowed = ", ".join(names) if names else "no parameters"
            raise InputError(f"{value!r}: not a parameter of shape {shape!r} in a {mode} case; "
                             f"allowed: {allowed}", key=f"channel.{key}")
        out[key] = value
    for key in names:
        if key not in out:
            default = SCHEMA["channel"][key].default
            if default is REQUIRED:
                if key == "smoothing":
                    continue
                raise InputError(f"missing: shape {shape!r} ({mode}) needs "
                                 f"{SCHEMA['channel'][key].doc or key}", key=f"channel.{key}")
            out[key] = default
    if shape == "polynomial" and len(out["coefficients"]) < 3:
        raise InputError(f"{out['coefficients']!r} is not allowed; allowed: at least 3 "
                         "coefficients [c0, c1, c2, ...] (degree >= 2)",
                         key="channel.coefficients")
    return out


# ---- writing the resolved case ------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else
                                                 ("inf" if v > 0 else "-inf"))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict, header: str = "") -> str:
    """A small TOML writer for the resolved case (tables of scalars and inline tables)."""
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for key, value in data.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"\n[{key}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in value.items())
    return "\n".join(lines) + "\n"
