"""The resolved case as typed, frozen settings: one dataclass per table of ``case.toml``.

They are built by :func:`fvsolver.io.case.load_case` from the validated dict (every value
already checked against :data:`fvsolver.io.schema.SCHEMA`, defaults filled in, so building
them cannot fail on user input) and read as attributes: ``case.settings.solver.tolerance``
instead of ``case.resolved["solver"]["tolerance"]``. The field names are the TOML keys;
``None`` is a key the case does not use (``epsilon`` in a dimensional case, ``radius_m`` of a
cosine channel). :meth:`CaseSettings.to_dict` gives the resolved dict back (the content of
``case.resolved.toml``), and ``CaseSettings.from_resolved(d).to_dict() == d``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any


def _table(obj) -> dict[str, Any]:
    """The TOML table of one settings object: its fields that are set, lists as lists."""
    out = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        if isinstance(value, tuple):
            value = list(value)
        elif isinstance(value, Mapping):
            value = dict(value)
        out[f.name] = value
    return out


@dataclass(frozen=True)
class FlowTable:
    """``[flow]``: the slope, and either eps and Fr (dimensionless case) or the flux and the
    grains (dimensional case, whose eps and Fr follow from the scales: ``Case.epsilon``)."""

    theta_deg: float
    epsilon: float | None = None
    froude: float | None = None
    flux_kg_s: float | None = None
    grain_diameter_m: float | None = None
    particle_density_kg_m3: float | None = None
    volume_fraction: float | None = None
    gravity_m_s2: float | None = None
    t_end: float = 0.0

    @property
    def dimensional(self) -> bool:
        return self.flux_kg_s is not None


@dataclass(frozen=True)
class ChannelTable:
    """``[channel]``: the shape and that shape's parameters (``values``, read-only, in the
    case's order). A parameter reads as an attribute (``settings.channel.radius_m``); a
    parameter the shape does not use reads None."""

    shape: str
    values: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return self.values.get(name)

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> ChannelTable:
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()
                  if k != "shape"}
        return cls(table["shape"], MappingProxyType(values))

    def parameters(self) -> dict[str, Any]:
        """The shape's parameters as the channel builder takes them (``shape`` included)."""
        return {"shape": self.shape,
                **{k: list(v) if isinstance(v, tuple) else v for k, v in self.values.items()}}


@dataclass(frozen=True)
class RheologyTable:
    """``[rheology]``: each law as its resolved table, e.g. ``{"law": "jop", "mu_s": ...}``
    (read-only mappings)."""

    mu1: Mapping[str, Any]
    N1: Mapping[str, Any]
    N2: Mapping[str, Any]


@dataclass(frozen=True)
class GridTable:
    """``[grid]``: columns across the channel and cells through the depth."""

    ny: int
    nsigma: int
    clustering: float = 0.0


@dataclass(frozen=True)
class SolverTable:
    """``[solver]``: the method and the full solver's options (see
    :meth:`fvsolver.io.case.Case.solver_settings` for the solver's own settings object)."""

    method: str
    tolerance: float
    max_iterations: int
    max_wall_time_s: float
    regularisation: float
    admissibility: str
    control: str
    area: float | None = None
    linear: str = "auto"
    transient_start: str = "asymptotic"
    transient_error_norm: str = "max"


@dataclass(frozen=True)
class OutputTable:
    """``[output]``: what is written besides the netCDF files."""

    figures: bool
    transient_every: int = 10


@dataclass(frozen=True)
class DemTable:
    """``[dem]``: the grain-scale scene of ``fvsolver dem`` (the keys given; the defaults
    are filled in by :func:`fvsolver.dem.scene.dem_settings`)."""

    depth_grains: float | None = None
    grain_diameter_m: float | None = None
    particle_density_kg_m3: float | None = None
    volume_fraction: float | None = None
    stiffness_N_m: float | None = None
    rigidity: float | None = None
    restitution: float | None = None
    friction: float | None = None
    tangential_damping: float | None = None
    periodic_length: float | None = None
    duration_s: float | None = None
    output_interval_s: float | None = None
    seed: int | None = None
    window_s: float | None = None
    start: str | None = None


#: the settings class of each table, in the order of case.resolved.toml
TABLES: dict[str, type] = {"channel": ChannelTable, "flow": FlowTable, "grid": GridTable,
                           "solver": SolverTable, "output": OutputTable,
                           "rheology": RheologyTable, "dem": DemTable}


@dataclass(frozen=True)
class CaseSettings:
    """Every value a run uses, typed: the title and one frozen object per table."""

    title: str
    channel: ChannelTable
    flow: FlowTable
    grid: GridTable
    solver: SolverTable
    output: OutputTable
    rheology: RheologyTable
    dem: DemTable = DemTable()

    @classmethod
    def from_resolved(cls, resolved: Mapping[str, Any]) -> CaseSettings:
        """From the validated, resolved dict (:func:`fvsolver.io.case.load_case` makes it)."""
        tables = {}
        for name, kind in TABLES.items():
            table = dict(resolved.get(name, {}))
            if name == "channel":
                tables[name] = ChannelTable.from_table(table)
                continue
            if name == "rheology":
                table = {k: MappingProxyType(dict(v)) for k, v in table.items()}
            tables[name] = kind(**table)
        return cls(title=resolved.get("title", ""), **tables)

    def to_dict(self) -> dict[str, Any]:
        """The resolved dict: ``title`` and one table per section (unused keys left out)."""
        out: dict[str, Any] = {"title": self.title}
        for name in TABLES:
            obj = getattr(self, name)
            out[name] = obj.parameters() if name == "channel" else _table(obj)
        if not out["dem"]:  # a case without [dem]: its resolved dict is unchanged
            del out["dem"]
        return out
