"""Case directories: read ``case.toml``, apply ``--set`` overrides, validate, resolve.

Everything a run uses is resolved here, before any computation: defaults filled in, every
value checked, the channel, rheology and scales built. Errors are :class:`InputError` naming
the file, the key, the value and what is allowed (exit code 2).
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fvsolver.errors import InputError, PhysicsError
from fvsolver.io.resources import refuse_oversized
from fvsolver.io.schema import (
    DIMENSIONAL_KEYS,
    REQUIRED,
    RHEOLOGY_KEYS,
    SCHEMA,
    SECTIONS,
    TOP_LEVEL,
    apply_overrides,
    check_value,
    override_texts,
    suggest,
)
from fvsolver.io.settings import CaseSettings
from fvsolver.model.channel import Channel, make_channel
from fvsolver.model.rheology import Rheology, SteadyState, make_rheology
from fvsolver.model.scales import Scales, dimensional_scales, nondimensionalise
from fvsolver.model.shapes import SHAPES

CASE_FILE = "case.toml"
#: the name a case given as a dict goes by in messages and in ``history``
DICT_CASE = "<dict>"


#: the [solver] methods that run the full solver
FULL_METHODS = ("full", "auto", "projection", "multigrid")


@dataclass
class Case:
    """A validated case, with everything derived that a solver needs."""

    directory: Path
    file: str
    #: every value used, typed (one frozen dataclass per table of case.toml)
    settings: CaseSettings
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
    #: the case's TOML data as read, before the overrides (for :meth:`with_overrides`)
    source: dict = field(default_factory=dict, repr=False, compare=False)
    _admissibility: object = field(default=None, repr=False, compare=False)

    @property
    def resolved(self) -> dict:
        """The resolved case as a dict of TOML tables (what ``case.resolved.toml`` holds)."""
        return self.settings.to_dict()

    @property
    def title(self) -> str:
        return self.settings.title

    @property
    def method(self) -> str:
        """"full" (the full solver, whichever linear solver: [solver] method = "full",
        "projection" or "auto") or "asymptotic"."""
        m = self.settings.solver.method
        return "full" if m in FULL_METHODS else m

    @property
    def ny(self) -> int:
        return self.settings.grid.ny

    @property
    def nsigma(self) -> int:
        return self.settings.grid.nsigma

    @property
    def clustering(self) -> float:
        return self.settings.grid.clustering

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str]) -> Case:
        """The same case with more overrides (``{"grid.ny": 64}`` or ``["grid.ny=64"]``),
        validated afresh; they come after the case's own, and ``history`` records them all."""
        return _load(self.source, self.directory, self.file,
                     [*self.overrides, *override_texts(overrides)])

    def solver_settings(self):
        """The full solver's settings of the case's ``[solver]`` table: plain options
        (:class:`fvsolver.options.SolverSettings`), built without importing a solver."""
        from fvsolver.options import SolverSettings

        s = self.settings.solver
        return SolverSettings(tol=s.tolerance, max_iter=s.max_iterations,
                              delta=s.regularisation, control=s.control, area=s.area,
                              linear={"projection": "projection", "multigrid": "newton-multigrid"}
                              .get(s.method, s.linear),
                              clustering=self.clustering)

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
        if self.settings.solver.admissibility == "warn":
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


def load_case(case: str | Path | Mapping[str, Any],
              overrides: Mapping[str, Any] | Iterable[str] | None = None) -> Case:
    """Read, override, validate and resolve a case.

    ``case`` is a case directory holding ``case.toml``, a ``.toml`` file, or the case's
    tables as a dict (``{"flow": {"theta_deg": 29.0, ...}, ...}``; a ``table`` channel's
    file is then relative to the working directory). ``overrides`` are ``--set`` texts
    (``["grid.ny=64"]``) or a mapping (``{"grid.ny": 64}``).
    """
    from fvsolver.laws import plugin_error

    if plugin_error() is not None:  # FVSOLVER_PLUGINS names a module that does not import
        raise plugin_error()
    texts = override_texts(overrides)
    if isinstance(case, Mapping):
        return _load(copy.deepcopy(dict(case)), Path.cwd(), DICT_CASE, texts)
    directory = Path(case)
    path = directory / CASE_FILE
    file = str(path)
    if directory.is_file() and directory.name.endswith(".toml"):
        path, directory, file = directory, directory.parent, str(directory)
    if not path.is_file():
        raise InputError(f"no {CASE_FILE} in this directory (a case is a directory holding "
                         f"{CASE_FILE})", file=str(directory))
    try:
        data = tomllib.loads(_case_text(path.read_bytes(), file))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=file) from None
    return _load(data, directory, file, texts)


def _case_text(raw: bytes, file: str) -> str:
    """The text of a case file. A UTF-8 byte-order mark (BOM) at the start is accepted and
    dropped with a note: TOML asks for a UTF-8 document, of which a leading BOM is a valid
    signature (RFC 3629; cargo and the toml-test suite accept it), and editors on Windows
    write one; tomllib alone would report "Invalid statement (at line 1, column 1)". A
    UTF-16 file is refused as such."""
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise InputError("not UTF-8 text: it starts with a UTF-16 byte-order mark (saved as "
                         "UTF-16); allowed: UTF-8, so save it as UTF-8", file=file)
    if raw.startswith(b"\xef\xbb\xbf"):
        import logging

        logging.getLogger(__name__).info(
            f"note: {file} starts with a UTF-8 byte-order mark (BOM); it was ignored")
        raw = raw[3:]
    return raw.decode("utf-8")


def _load(source: dict, directory: Path, file: str, overrides: list[str]) -> Case:
    """Apply ``overrides`` to a copy of ``source`` and resolve it (errors name ``file``)."""
    try:
        data = apply_overrides(copy.deepcopy(source), overrides)
        case = _resolve(data, directory, file)
    except InputError as exc:
        if exc.file is None:
            exc.file = file
        raise
    case.overrides = tuple(overrides)
    case.source = source
    return case


def _resolve(data: dict, directory: Path, file: str) -> Case:
    for top, value in data.items():
        if top in SECTIONS:
            if not isinstance(value, dict):
                raise InputError(f"{value!r} must be a table [{top}]", key=top)
        elif top not in TOP_LEVEL:
            raise InputError(
                f"unknown section or key{suggest(top, [*SECTIONS, *TOP_LEVEL])}; "
                f"allowed: {', '.join([*TOP_LEVEL, *SECTIONS])}", key=top)
    resolved: dict[str, Any] = {"title": check_value("title", TOP_LEVEL["title"],
                                                      data.get("title", ""))}
    for section, specs in SCHEMA.items():
        table = data.get(section, {})
        out = {}
        for key, value in table.items():
            if key not in specs:
                raise InputError(
                    f"unknown key{suggest(key, specs)}; allowed in [{section}]: "
                    f"{', '.join(specs)}", key=f"{section}.{key}")
            out[key] = check_value(f"{section}.{key}", specs[key], value)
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
    if solver["method"] == "projection" and solver["linear"] not in ("auto", "projection"):
        raise InputError(f"linear = {solver['linear']!r} with method = 'projection' (which "
                         "solves its steps by GMRES with the pressure-correction sweep); "
                         "allowed: 'auto'", key="solver.linear")
    if solver["method"] == "multigrid" and solver["linear"] != "auto":
        raise InputError(f"linear = {solver['linear']!r} with method = 'multigrid', whose "
                         "linear solver is its own (GMRES preconditioned by the rediscretised "
                         "multigrid cycle); allowed: linear = 'auto' (or leave it out)",
                         key="solver.linear")
    if channel_table["shape"] != "flat" and resolved["grid"]["ny"] < 4:
        raise InputError(f"{resolved['grid']['ny']} is not allowed; allowed: ny >= 4 "
                         "(ny = 1 only for the flat bed)", key="grid.ny")


    rheo_table = data.get("rheology", {})
    for key in rheo_table:
        if key not in RHEOLOGY_KEYS:
            raise InputError(f"unknown key{suggest(key, RHEOLOGY_KEYS)}; allowed: "
                             f"{', '.join(RHEOLOGY_KEYS)}", key=f"rheology.{key}")
    if "mu1" not in rheo_table:
        raise InputError("missing: the friction law, e.g. mu1 = { law = \"jop\", mu_s = 0.382, "
                         "mu_2 = 0.643, I_0 = 0.279 }", key="rheology.mu1")
    rheology = make_rheology(rheo_table)
    resolved["rheology"] = {k: getattr(rheology, k).to_dict() for k in RHEOLOGY_KEYS}
    settings = CaseSettings.from_resolved(resolved)  # from here on: typed
    return _derive(settings, rheology, directory, file)


def _derive(settings: CaseSettings, rheology: Rheology, directory: Path, file: str) -> Case:
    """The validated case's channel, scales and inertial numbers."""
    flow = settings.flow
    dimensional = flow.dimensional
    theta = math.radians(flow.theta_deg)
    steady = rheology.steady_inertial_number(theta)
    try:
        i_char = rheology.characteristic_inertial_number(theta)
        i_char_note = "mu1^-1(tan theta), eq. (3.15)"
    except PhysicsError:
        # a steady flow exists (C != 1 moves I0) although mu1 never equals tan(theta)
        i_char = steady.I0
        i_char_note = ("I0 of (4.13): mu1(I) = tan(theta) has no root, so (3.15) cannot "
                       "define the scale")
    channel_input = make_channel(settings.channel.parameters(), dimensional, directory)
    solver = settings.solver
    transient = solver.method == "transient"  # the whole domain, a direct solver
    refuse_oversized(settings.grid.ny, settings.grid.nsigma, transient=transient,
                     full=(solver.method in FULL_METHODS or transient)
                     and settings.channel.shape != "flat",
                     linear={"projection": "projection", "multigrid": "newton-multigrid"}
                     .get(solver.method, solver.linear), symmetric=channel_input.symmetric)
    if dimensional:
        if settings.channel.shape == "flat":
            raise InputError("'flat' has no width scale; use it in a dimensionless case",
                             key="channel.shape")
        scales = dimensional_scales(
            channel_input, theta, i_char, flow.flux_kg_s, flow.grain_diameter_m,
            flow.particle_density_kg_m3, flow.volume_fraction, flow.gravity_m_s2)
        channel = nondimensionalise(channel_input, scales)
        epsilon, froude = scales.epsilon, scales.froude
    else:
        scales = None
        channel = channel_input
        epsilon, froude = flow.epsilon, flow.froude
    return Case(directory=directory, file=file, settings=settings, dimensional=dimensional,
                channel=channel, channel_input=channel_input, rheology=rheology, theta=theta,
                epsilon=epsilon, froude=froude, I_char=i_char, steady=steady, scales=scales,
                I_char_note=i_char_note)


def _resolve_channel(table: dict, dimensional: bool) -> dict:
    shape = table.get("shape", "parabola")
    kind = SHAPES[shape]
    specs = kind.parameters[1 if dimensional else 0]
    mode = "dimensional" if dimensional else "dimensionless"
    out = {"shape": shape}
    for key, value in table.items():
        if key == "shape":
            continue
        if key not in specs:
            allowed = ", ".join(specs) if specs else "no parameters"
            raise InputError(f"{value!r}: not a parameter of shape {shape!r} in a {mode} case; "
                             f"allowed: {allowed}", key=f"channel.{key}")
        out[key] = check_value(f"channel.{key}", specs[key], value)
    for key, spec in specs.items():
        if key not in out:
            if spec.default is REQUIRED:
                raise InputError(f"missing: shape {shape!r} ({mode}) needs "
                                 f"{spec.doc or key}", key=f"channel.{key}")
            if spec.default is not None:  # None: optional, left out
                out[key] = spec.default
    why = kind.validate(out)
    if why:
        raise InputError(why[1], key=f"channel.{why[0]}")
    return out
