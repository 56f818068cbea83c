"""Regression: every shipped case and every method path on a small grid against the committed
references in tests/data/regression/, compared with ``fvsolver diff`` (fvsolver.diff).

The set, its tolerances and their reasons are in tests/regression.py; after an intended change
``python -m tests.regression --regenerate`` rewrites the references and prints what moved.
They complement the verification tests (test_full.py, test_asymptotic.py, ...): a change in
any path shows here even where no verification test looks.
"""

from pathlib import Path

import pytest

from fvsolver.errors import InputError

from . import regression as R

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = "python -m tests.regression --regenerate"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Every run of the set, once (about 15 s; the kernels compile once for all)."""
    return R.run_all(tmp_path_factory.mktemp("regression"))


@pytest.mark.parametrize(("kind", "run"), R.references(),
                         ids=[R.reference_path(k, r).name for k, r in R.references()])
def test_matches_the_committed_reference(made, kind, run):
    ref = R.reference_path(kind, run)
    assert ref.is_file(), f"missing {ref.relative_to(ROOT)}: run {REGENERATE}"
    try:
        res = R.compare(kind, run, ref, made[run.name][kind])
    except InputError as exc:  # a compared quantity renamed or lost
        pytest.fail(f"{ref.name}: {exc} (update COMPARED in tests/regression.py, {REGENERATE})")
    assert not res.interpolated, f"{ref.name}: the grid moved: {res.grid} ({REGENERATE})"
    assert res.ok, f"{ref.name} moved (if on purpose: {REGENERATE}):\n{res}"
    assert {r.name for r in res.rows} == set(R.compared(kind, run)), "a quantity was left out"


@pytest.mark.parametrize("run", [r for r in R.RUNS if r.path], ids=lambda r: r.name)
def test_each_run_takes_its_solver_path(made, run):
    assert made[run.name]["path"] == run.path


def test_the_set_covers_every_shipped_case_and_path():
    shipped = {d.name for d in (ROOT / "cases").iterdir() if d.is_dir()}
    assert shipped == {r.case for r in R.RUNS}, "a shipped case without a regression run"
    assert {r.path for r in R.RUNS} >= {"half", "whole", "reduced", "column", "multigrid", "dem"}
    assert {k for r in R.RUNS for k in r.kinds} == set(R.VERSIONS)


def test_no_stale_reference_and_no_machine_path():
    expected = {R.reference_path(k, r).name for k, r in R.references()}
    present = {p.name for p in R.DATA.iterdir()}
    assert present == expected, f"stale or missing references ({REGENERATE})"
    for p in R.DATA.iterdir():
        text = p.read_bytes()
        for marker in (str(ROOT).encode(), b"/tmp/"):
            assert marker not in text, f"{p.name} holds the machine path {marker!r}"


def test_a_moved_reference_is_caught(made, tmp_path):
    """The comparison can fail: the reference of the paper's scene with u moved by 1e-6 of
    its scale (ten times the tolerance) and the width by 1e-6 is reported, and nothing else."""
    import netCDF4
    import numpy as np

    run = R.RUNS[0]
    moved = tmp_path / "moved.nc"
    moved.write_bytes(R.reference_path("full", run).read_bytes())
    with netCDF4.Dataset(moved, "a") as ds:
        u = ds["u"][:]
        u[2, 3] += 1e-6 * np.max(np.abs(u))
        ds["u"][:] = u
        ds.width = ds.width * (1 + 1e-6)
    res = R.compare("full", run, moved, made[run.name]["full"])
    assert {r.name for r in res.exceeded} == {"u", "width"}
    assert res["u"].where["index"] == (2, 3)


def test_regenerating_diffs_against_the_old_references(made, tmp_path, monkeypatch, capsys):
    """The regeneration with the set's files already made: a bumped version replaces the old
    file (diffed against it), a moved reference is reported with its diff, a stale one goes."""
    import shutil

    import netCDF4

    data = tmp_path / "regression"
    shutil.copytree(R.DATA, data)
    monkeypatch.setattr(R, "DATA", data)
    monkeypatch.setattr(R, "run_all", lambda out: made)
    monkeypatch.setitem(R.VERSIONS, "infer", "v2")
    (data / "full-v1-a-case-no-run-makes-16x4.nc").write_bytes(b"")
    run = next(r for r in R.RUNS if r.command == "compare")
    with netCDF4.Dataset(R.reference_path("compare", run), "a") as ds:
        ds.width_difference = ds.width_difference * 1.01
    assert R.regenerate() == 0
    out = capsys.readouterr().out
    assert ("infer-v2-synthetic-profiles.json against infer-v1-synthetic-profiles.json: "
            "within the tolerances") in out
    assert not (data / "infer-v1-synthetic-profiles.json").exists()
    assert (data / "infer-v2-synthetic-profiles.json").is_file()
    name = R.reference_path("compare", run).name
    assert f"{name} against {name}: MOVED (1 quantities)" in out
    assert "width_difference" in out and "EXCEEDED" in out
    assert "removed full-v1-a-case-no-run-makes-16x4.nc" in out
    assert R.compare("compare", run, R.reference_path("compare", run),
                     made[run.name]["compare"]).ok  # rewritten
