"""Regenerates the committed regression references of the full solver.

    python -m tests.regression_full          # rewrites tests/data/full-v1-*.nc

A reference is the solution.nc that `fvsolver run` writes for a small grid of a shipped case.
The version in the file name changes whenever the discretisation changes on purpose (then the
references are regenerated and the change is said in CHANGES.md); the test
(tests/test_regression.py) compares a fresh run against the file of the current version.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VERSION = "v1"
#: (reference name, shipped case, overrides)
CASES = {
    "parabola-29deg-16x6": ("parabola-29deg", ["grid.ny=16", "grid.nsigma=6"]),
    "asymmetric-polynomial-16x6": ("asymmetric-polynomial", ["grid.ny=16", "grid.nsigma=6"]),
}


def reference_path(name: str) -> Path:
    return ROOT / "tests" / "data" / f"full-{VERSION}-{name}.nc"


def run_case(name: str, out: Path) -> Path:
    from fvsolver.front.cli import main

    case, overrides = CASES[name]
    args = ["run", str(ROOT / "cases" / case), "--out", str(out), "--quiet",
            "--set", "output.figures=false", "--set", "solver.tolerance=1e-11"]
    for o in overrides:
        args += ["--set", o]
    if main(args) != 0:
        raise RuntimeError(f"fvsolver run failed for {name}")
    return out / "solution.nc"


def regenerate() -> None:
    for name in CASES:
        tmp = Path(tempfile.mkdtemp())
        path = run_case(name, tmp)
        reference_path(name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, reference_path(name))
        print(f"wrote {reference_path(name)}")


if __name__ == "__main__":
    regenerate()
