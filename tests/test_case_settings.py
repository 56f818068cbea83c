"""The resolved case as typed settings (fvsolver.io.settings): the same keys as the schema,
the resolved dict round-trips, frozen, and what the runs read."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from fvsolver.io.case import load_case
from fvsolver.io.schema import SCHEMA
from fvsolver.io.settings import TABLES, CaseSettings
from fvsolver.io.toml_writer import dump_toml

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.parent for p in (ROOT / "cases").glob("*/case.toml"))


def test_every_schema_key_is_a_field_and_every_field_a_key():
    for section, specs in SCHEMA.items():
        if section == "channel":  # the shape and its parameters, whichever shapes registered
            table = TABLES["channel"].from_table({"shape": "flat"})
            assert table.shape == "flat" and all(getattr(table, k) is None
                                                  for k in specs if k != "shape")
            continue
        names = [f.name for f in dataclasses.fields(TABLES[section])]
        assert set(names) == set(specs), section
    assert set(TABLES) == {*SCHEMA, "rheology"}
    assert [f.name for f in dataclasses.fields(TABLES["rheology"])] == ["mu1", "N1", "N2"]


@pytest.mark.parametrize("case_dir", SHIPPED, ids=lambda p: p.name)
def test_the_resolved_dict_round_trips_through_the_settings(case_dir):
    case = load_case(case_dir, ["grid.ny=8", "grid.nsigma=4"])
    d = case.resolved
    assert CaseSettings.from_resolved(d) == case.settings
    assert CaseSettings.from_resolved(d).to_dict() == d
    # and through case.resolved.toml: what a run writes reads back to the same settings
    assert CaseSettings.from_resolved(tomllib.loads(dump_toml(d))) == case.settings


def test_the_settings_are_typed_and_frozen():
    case = load_case(ROOT / "cases" / "lab-parabola-dimensional", ["solver.tolerance=1e-9"])
    s = case.settings
    assert s.solver.tolerance == 1e-9 and isinstance(s.grid.ny, int)
    assert s.flow.dimensional and s.flow.epsilon is None and s.flow.flux_kg_s > 0
    assert case.solver_settings().tol == 1e-9
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.grid.ny = 4
    with pytest.raises(TypeError):
        s.rheology.mu1["law"] = "constant"  # read-only mapping
    flat = load_case(ROOT / "cases" / "parabola-29deg").settings
    assert not flat.flow.dimensional and flat.flow.epsilon == 0.09
    assert flat.channel.parameters() == {"shape": "parabola"}
