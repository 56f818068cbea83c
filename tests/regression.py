"""The regression set: every shipped case and every method path on a small grid, held to
committed reference files (tests/data/regression/) with ``fvsolver diff``.

    python -m tests.regression                # run the set, diff against the references
    python -m tests.regression --regenerate   # rewrite every reference after an intended
                                              # change; prints what moved against the old ones

A reference is the file fvsolver writes (``solution.nc``, ``asymptotic.nc``, ``difference.nc``)
or, for ``infer``, the records of the synthetic profiles, named
``KIND-VERSION-RUN.nc``: ``KIND`` the file (full, multigrid, asymptotic, compare, infer),
``VERSION`` (:data:`VERSIONS`) the version of the discretisation that made it. Bump the
version when the discretisation changes on purpose, then regenerate: the old version's file
is diffed against the new one and removed, and CHANGES.md records the regeneration and why.
tests/test_regression.py runs the same set and compares only what a regression should: the
fields and the key scalar attributes (:data:`COMPARED`), never history, dates, versions or
wall times.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "regression"

#: the version of the discretisation behind each kind of reference (in the file names)
VERSIONS = {"full": "v2", "multigrid": "v2", "asymptotic": "v2", "compare": "v2", "infer": "v1",
            "transient": "v2", "dem": "v2"}

#: every full solve of the set is converged to this max |residual| (the case's own tolerance
#: is 1e-8): the references then hold the discrete solution to about 1e-10 (see TOLERANCES)
SOLVER_TOLERANCE = "solver.tolerance=1e-11"


@dataclass(frozen=True)
class Run:
    """One command of the set: ``name`` (in the reference names), the command, the shipped
    case, its ``--set`` overrides, the solver path its full solve must take, and the kinds of
    reference it makes."""

    name: str
    command: str  # run | compare | infer
    case: str
    sets: tuple = ()
    path: str = ""  # half | whole | reduced | column | multigrid | newton-multigrid |
    # projection ("" for infer)
    kinds: tuple = ("full", "asymptotic")


def _grid(ny: int, nsigma: int) -> tuple:
    return (f"grid.ny={ny}", f"grid.nsigma={nsigma}")


#: the set: every shipped case in cases/, and each path of the full solver at least once
RUNS = (
    # the paper's scene: the half domain (symmetric channel, even ny)
    Run("parabola-29deg-16x6", "run", "parabola-29deg", _grid(16, 6), "half"),
    # asymmetric: the whole domain; I-dependent N1, N2 and a Barker-Gray mu1
    Run("asymmetric-polynomial-16x6", "run", "asymmetric-polynomial", _grid(16, 6), "whole"),
    # dimensional; 32 x 8 also takes the grid sequence (16 x 4 first)
    Run("lab-parabola-dimensional-32x8", "run", "lab-parabola-dimensional", _grid(32, 8),
        "half"),
    # a smoothed table: asymmetric, whole domain, dimensional
    Run("measured-section-16x4", "run", "measured-section", _grid(16, 4), "whole"),
    # the flat bed: one exact column
    Run("flat-bagnold-1x16", "run", "flat-bagnold", ("grid.nsigma=16",), "column"),
    # the DEM scenes' continuum (their [dem] tables do not change the continuum problem)
    Run("dem-reduced-16x4", "run", "dem-reduced", _grid(16, 4), "half"),
    Run("dem-paper-16x4", "run", "dem-paper", _grid(16, 4), "half"),
    Run("dem-smoke-16x4", "run", "dem-smoke", _grid(16, 4), "half"),
    Run("validity-barker-gray-16x4", "run", "validity-barker-gray", _grid(16, 4), "half"),
    Run("validity-lab-like-16x4", "run", "validity-lab-like", _grid(16, 4), "half"),
    Run("validity-steep-linear-16x4", "run", "validity-steep-linear", _grid(16, 4), "half"),
    # no shipped case has N1 = N2 = 0: the reduced problem (u and the fill level) needs a variant
    Run("parabola-29deg-N1-0-N2-0-16x4", "run", "parabola-29deg",
        (*_grid(16, 4), "rheology.N1=0", "rheology.N2=0"), "reduced"),
    # linear = "multigrid": multigrid-preconditioned Krylov steps on the whole domain
    Run("parabola-29deg-multigrid-16x4", "run", "parabola-29deg",
        (*_grid(16, 4), "solver.linear='multigrid'"), "multigrid", ("multigrid",)),
    # method = "multigrid": Newton-Krylov with the rediscretised multigrid cycle, half domain
    Run("parabola-29deg-method-multigrid-16x4", "run", "parabola-29deg",
        (*_grid(16, 4), "solver.method='multigrid'"), "newton-multigrid", ("multigrid",)),
    # method = "projection": the pressure-correction sweep as preconditioner, whole domain
    Run("parabola-29deg-method-projection-16x4", "run", "parabola-29deg",
        (*_grid(16, 4), "solver.method='projection'"), "projection", ("multigrid",)),
    # method = "transient": physical time (BDF2) from the asymptotic state to the steady state
    # at Fr = 2 (area control), the final state as solution.nc
    Run("parabola-29deg-transient-Fr2-16x4", "run", "parabola-29deg",
        (*_grid(16, 4), "solver.method='transient'", "flow.froude=2"), "whole", ("transient",)),
    # the grain scale: `fvsolver dem --coarse-grain` on seeded synthetic dumps of the reduced
    # DEM scene (dem.nc: phi, velocities, stress, I, the laws' ratios, the surface), one
    # window a snapshot (independent frames), laws fitted although four windows of random
    # frames are no run the steadiness gate speaks for
    Run("dem-reduced-coarse-grain-16x4", "dem", "dem-reduced", _grid(16, 4), "dem", ("dem",)),
    # compare: difference.nc, of a channel and of the flat bed (compared file to file)
    Run("parabola-29deg-16x4", "compare", "parabola-29deg", _grid(16, 4), "half", ("compare",)),
    Run("flat-bagnold-compare-1x16", "compare", "flat-bagnold", ("grid.nsigma=16",), "column",
        ("compare",)),
    # infer on the synthetic profiles, linearised uncertainties (no random numbers)
    Run("synthetic-profiles", "infer", "synthetic-profiles", (), "", ("infer",)),
)

FIELDS = ("y", "z", "b", "s", "u", "v", "w", "p", "inertial_number")
SECONDARY = ("u0", "p0", "v1", "w2", "psi")
#: what each kind of reference is compared on (each name must be in both files: a renamed
#: or lost quantity fails the test, a new one is not compared)
COMPARED = {
    "full": (*FIELDS, "ill_posed", "width", "y_left", "y_right", "flux", "area",
             "surface_ratio", "surface_ratio_fit", "I_char", "I0", "C", "asymptotic_width",
             "asymptotic_fill_level", "ill_posed_fraction"),
    "asymptotic": (*FIELDS, *SECONDARY, "width", "y_left", "y_right", "flux", "I_char", "I0",
                   "C", "B", "surface_ratio", "fill_level"),
    "compare": ("u", "v", "w", "p", "s", "width", "rms_relative_difference_u",
                "rms_relative_difference_v", "rms_relative_difference_w",
                "rms_relative_difference_p", "surface_ratio_difference", "width_difference"),
    "infer": tuple(f"{stem}.{key}" for stem in (
        "synthetic_theta23.0_Q140gs", "synthetic_theta24.0_Q060gs", "synthetic_theta25.0_Q110gs",
        "synthetic_theta26.0_Q080gs", "synthetic_theta27.0_Q130gs", "synthetic_theta28.0_Q050gs")
        for key in ("inertial_number", "inertial_number_std", "mu1", "mu1_std", "N2", "N2_std",
                    "surface_ratio", "surface_ratio_std", "C", "C_std", "parabola_fit.r",
                    "parabola_fit.N2", "n_points_used", "wetted_region.width_m",
                    "noise.sigma_s_m")),
}
COMPARED["multigrid"] = COMPARED["full"]
#: the coarse-grained grains: the fields, their standard errors, the section the grains fill
COMPARED["dem"] = ("phi", "u", "v", "w", "s", "phi_se", "u_se", "v_se", "w_se", "width",
                   "y_left", "y_right", "phi_bulk", "surface_ratio_fit", "n_snapshots",
                   "n_windows", "sigma_kinetic_xx", "sigma_contact_xx")
#: the transient's final (steady) state: the fields, the section, the flux it carries
COMPARED["transient"] = (*FIELDS, "width", "y_left", "y_right", "flux", "area",
                         "surface_ratio_fit")
COMPARED["full-column"] = (*FIELDS, "flux", "I_char", "I0", "C")
#: the flat bed's difference: v and w are zero in both solutions (no relative measure)
COMPARED["compare-column"] = ("u", "v", "w", "p", "s", "width", "rms_relative_difference_u",
                              "rms_relative_difference_p")

#: (rtol, atol) of each kind: rtol relative to each field's own max |A| (fvsolver diff), atol
#: a floor for the quantities that vanish (v and w of the flat bed and of N1 = N2 = 0 are
#: zero; s is flat there and surface_ratio_fit a slope of rounding noise). Reasons (measured:
#: docs/regression.md):
#: - full, multigrid: the solves stop at max |residual| <= 1e-11 (SOLVER_TOLERANCE). Two
#:   solves of one grid differ by the residual times the conditioning: PARDISO instead of
#:   SuperLU moved the fields by at most 8e-13 of their scale, stopping at 1e-8 instead of
#:   1e-11 by at most 2.5e-7 (w of validity-steep-linear), so about 3e-10 at 1e-11; 1e-7
#:   leaves more than two decades. A change of the discretisation moves these grids' fields
#:   by 1e-3 ... 1e-1 (16 x 4 against 16 x 6: u 1.6 %, v 25 %, the width 0.1 %).
#: - ill_posed is a 0/1 flag: it must not change at all (atol 0.5 lets no flip through).
#: - asymptotic: closed forms, scipy quadratures (relative 1.5e-8) and brentq roots, no
#:   iteration to a tolerance of ours: only the quadratures can move with another scipy; 1e-7.
#: - dem: kernel sums over seeded synthetic grains, no iteration: rounding only; 1e-9.
#: - transient: BDF2 runs until the steady residual <= 1e-11, the steady solves' stop, so its
#:   final state carries the same noise as theirs: 1e-7.
#: - compare: differences of the two solutions, of relative size 1e-2 ... 1 of the fields:
#:   the full fields' noise (3e-10 of their scale) is below 1e-7 of the differences; 1e-5.
#: - infer: closed forms and linear least squares on 901 points, no iteration: rounding only.
TOLERANCES = {"full": (1e-7, 1e-12), "multigrid": (1e-7, 1e-12), "asymptotic": (1e-7, 1e-12),
              "compare": (1e-5, 1e-12), "infer": (1e-9, 0.0), "transient": (1e-7, 1e-12),
              "dem": (1e-9, 1e-12)}
SPECIAL = {"ill_posed": (0.0, 0.5), "ill_posed_fraction": (0.0, 1e-12),
           "surface_ratio_fit": (1e-7, 1e-10), "surface_ratio_difference": (1e-5, 1e-10)}


def reference_path(kind: str, run: Run) -> Path:
    ext = "json" if kind == "infer" else "nc"
    return DATA / f"{kind}-{VERSIONS[kind]}-{run.name}.{ext}"


def references() -> list[tuple[str, Run]]:
    return [(k, r) for r in RUNS for k in r.kinds]


def compared(kind: str, run: Run) -> tuple:
    column = f"{kind}-column"
    return COMPARED[column] if run.path == "column" and column in COMPARED else COMPARED[kind]


def tolerances(kind: str) -> dict:
    tol = TOLERANCES[kind]
    names = {n for key, names in COMPARED.items() if key.split("-")[0] == kind for n in names}
    return {n: SPECIAL.get(n, tol) for n in names}


# running the set ----------------------------------------------------------------------------
@contextlib.contextmanager
def solver_paths():
    """Records which path each full solve takes: ``half`` (HalfProblem built), ``reduced``
    (ReducedProblem built), ``multigrid`` (column multigrid linear solver),
    ``newton-multigrid`` (method = "multigrid"), ``projection`` (method = "projection"),
    ``column`` (flat bed); ``whole`` when none of them."""
    import fvsolver.front.run as front_run
    import fvsolver.solvers.full.column_multigrid as proj
    import fvsolver.solvers.full.continuation as cont
    import fvsolver.solvers.full.newton_multigrid as nmg
    import fvsolver.solvers.full.projection as pc

    seen: set[str] = set()
    saved = [(cont, "HalfProblem"), (cont, "ReducedProblem"), (proj, "MultigridLinear"),
             (front_run, "run_flat"), (nmg, "NewtonMultigridLinear"), (pc, "ProjectionLinear")]
    originals = [getattr(m, n) for m, n in saved]

    def spy(func, label):
        def wrapper(*a, **k):
            seen.add(label)
            return func(*a, **k)
        return wrapper

    labels = ("half", "reduced", "multigrid", "column", "newton-multigrid", "projection")
    for (m, n), f, label in zip(saved, originals, labels, strict=True):
        setattr(m, n, spy(f, label))
    try:
        yield seen
    finally:
        for (m, n), f in zip(saved, originals, strict=True):
            setattr(m, n, f)


def path_taken(seen: set[str]) -> str:
    for label in ("column", "multigrid", "newton-multigrid", "projection", "reduced", "half"):
        if label in seen:
            return label
    return "whole"


def run_one(run: Run, out: Path) -> dict[str, Path]:
    """Run ``run`` into ``out``; the files it makes, by kind (and "path": the solver path)."""
    out.mkdir(parents=True, exist_ok=True)
    if run.command == "infer":
        return {"infer": infer_records(out / "infer.json")}
    from fvsolver.front.cli import main

    if run.command == "dem":
        dumps = synthetic_dumps(run, out)
        args = ["dem", str(ROOT / "cases" / run.case), "--out", str(out), "--quiet",
                "--coarse-grain", *map(str, dumps), "--window", "1e-9", "--unsteady-ok"]
        for s in run.sets:
            args += ["--set", s]
        code = main(args)
        # exit 3 with the fits set aside is the synthetic grains' constant friction, which
        # has no uniform flow at theta (no law set for the full solver); dem.nc is written
        if code != 0 and not (code == 3 and (out / "rheology-dem.asymptotic-only.toml")
                              .is_file()):
            raise RuntimeError(f"fvsolver {' '.join(args)}: exit {code}")
        return {"dem": out / "dem.nc", "path": "dem"}

    args = [run.command, str(ROOT / "cases" / run.case), "--out", str(out), "--quiet",
            "--set", "output.figures=false", "--set", SOLVER_TOLERANCE]
    for s in run.sets:
        args += ["--set", s]
    with solver_paths() as seen:
        code = main(args)
    if code != 0:
        raise RuntimeError(f"fvsolver {' '.join(args)}: exit {code}")
    names = {"full": "solution.nc", "multigrid": "solution.nc", "asymptotic": "asymptotic.nc",
             "compare": "difference.nc", "transient": "solution.nc"}
    files = {k: out / names[k] for k in run.kinds}
    files["path"] = path_taken(seen)
    return files


def synthetic_dumps(run: Run, out: Path, snapshots: int = 4) -> list[Path]:
    """LAMMPS text dumps of known fields for ``run``'s case (fvsolver.dem.synthetic, seed 7):
    grains of volume fraction 0.5 below the flow level with a sheared downslope velocity."""
    import numpy as np

    from fvsolver.dem import fields, synthetic
    from fvsolver.dem.scene import build_scene
    from fvsolver.io.case import load_case

    case = load_case(ROOT / "cases" / run.case, list(run.sets))
    sc = build_scene(case)
    d, lx, W, U, level = sc.d, sc.length, sc.W, sc.U, sc.H
    ch = sc.asymptotic.channel
    yl, yr = ch.contact_lines(ch.b_bottom + 1.0)

    def velocity(y, z):
        return (U * (0.2 + 0.5 * z / level) * (1 + 0.3 * y / W), 0.05 * U * y / W,
                0.02 * U * (z / level - 0.5))

    rng = np.random.default_rng(7)
    paths = []
    for k in range(snapshots):
        cols = synthetic.draw(rng, lx, (yl * W, yr * W), level, lambda y: fields.bed(sc, y),
                              d, 0.5, velocity, 0.1 * U)
        paths.append(synthetic.write_dump(out / f"dump.{k}.txt", k, lx, (yl * W, yr * W),
                                          (-d, level + d), cols))
    return paths


def infer_records(path: Path) -> Path:
    """What ``fvsolver infer cases/synthetic-profiles --N1 0.1 --bootstrap 0`` finds for each
    file (the records of its JSON files, by file stem; the figures are not drawn)."""
    from fvsolver.inference.output import write_json
    from fvsolver.inference.profiles import read_profile
    from fvsolver.inference.record import infer_profile

    records = {}
    folder = ROOT / "cases" / "synthetic-profiles"
    for k, f in enumerate(sorted(folder.glob("*.csv"))):
        rec, _ = infer_profile(read_profile(f, {}), 0.1, 0, k)
        rec["file"] = f"cases/synthetic-profiles/{f.name}"
        records[f.stem] = rec
    write_json(path, records)
    return path


def run_all(out: Path) -> dict[str, dict]:
    return {r.name: run_one(r, out / r.name) for r in RUNS}


# comparing and regenerating -----------------------------------------------------------------
def compare(kind: str, run: Run, ref: Path, new: Path, missing_ok: bool = False):
    """``fvsolver diff ref new`` on what a regression compares; ``missing_ok`` (regenerating:
    an old reference may lack a quantity added since) notes a missing one instead of failing."""
    import fvsolver

    return fvsolver.diff(ref, new, variables=compared(kind, run), tolerances=tolerances(kind),
                         missing_ok=missing_ok)


def _clean_paths(path: Path, out: Path) -> None:
    """No machine paths in a committed file: the temporary folder and the checkout's root
    are cut out of every string attribute (history, case paths)."""
    if path.suffix == ".json":
        return
    import netCDF4

    def clean(v):
        if isinstance(v, str):
            return v.replace(str(out), "OUT").replace(str(ROOT) + "/", "").replace(
                str(ROOT), ".")
        return v

    # a copy, not an edit in place: HDF5 keeps an overwritten attribute's old bytes
    tmp = path.with_name(path.name + ".clean")
    with netCDF4.Dataset(path) as src, netCDF4.Dataset(tmp, "w", format="NETCDF4") as dst:
        dst.setncatts({k: clean(src.getncattr(k)) for k in src.ncattrs()})
        for name, dim in src.dimensions.items():
            dst.createDimension(name, None if dim.isunlimited() else len(dim))
        for name, var in src.variables.items():
            fill = var.getncattr("_FillValue") if "_FillValue" in var.ncattrs() else None
            new = dst.createVariable(name, var.datatype, var.dimensions, fill_value=fill)
            new.setncatts({k: clean(var.getncattr(k)) for k in var.ncattrs()
                           if k != "_FillValue"})
            new[...] = var[...]
    tmp.replace(path)


def _summary(res) -> str:
    worst = max(res.rows, key=lambda r: r.max_rel / max(r.rtol, 1e-300))
    state = "within the tolerances" if res.ok else f"MOVED ({len(res.exceeded)} quantities)"
    return (f"{state}; largest relative difference {worst.max_rel:.2g} ({worst.name}, rtol "
            f"{worst.rtol:g})" + (", interpolated: other grid" if res.interpolated else ""))


def _old_reference(kind: str, run: Run) -> Path | None:
    ext = "json" if kind == "infer" else "nc"
    found = sorted(DATA.glob(f"{kind}-v*-{run.name}.{ext}"))
    return found[-1] if found else None


def regenerate(verbose: bool = False) -> int:
    """Rewrite every reference; print, for each, its diff against the old one."""
    DATA.mkdir(parents=True, exist_ok=True)
    moved, same, new_refs, failed = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="fvsolver-regression-") as tmp:
        results = run_all(Path(tmp))
        keep = set()
        for kind, run in references():
            made = results[run.name]
            if run.path and made["path"] != run.path:
                print(f"!! {run.name}: the full solve took the {made['path']} path, not "
                      f"{run.path}: update RUNS (or the case) so that each path stays covered")
                failed.append(run.name)
            target = reference_path(kind, run)
            old = _old_reference(kind, run)
            _clean_paths(made[kind], Path(tmp))
            if old is not None:
                try:
                    res = compare(kind, run, old, made[kind], missing_ok=True)
                except Exception as exc:  # an old file of another layout: say so, go on
                    print(f"== {target.name}: cannot be compared with {old.name}: {exc}")
                    moved.append(target.name)
                else:
                    (same if res.ok else moved).append(target.name)
                    print(f"== {target.name} against {old.name}: {_summary(res)}")
                    if verbose or not res.ok:
                        print(f"{res}\n")
                if old != target:
                    old.unlink()
            else:
                new_refs.append(target.name)
            shutil.copyfile(made[kind], target)
            keep.add(target.name)
    for stale in sorted(DATA.iterdir()):
        if stale.name not in keep:
            print(f"removed {stale.name}: no run of the set makes it any more")
            stale.unlink()
    where = DATA.relative_to(ROOT) if DATA.is_relative_to(ROOT) else DATA
    print(f"regenerated {len(keep)} references in {where}: "
          f"{len(same)} within the test's tolerances, {len(moved)} moved"
          f"{': ' + ', '.join(moved) if moved else ''}; {len(new_refs)} new"
          f"{': ' + ', '.join(new_refs) if new_refs else ''}")
    if moved or new_refs:
        print("record this regeneration and its reason in CHANGES.md")
    return 1 if failed else 0


def check(verbose: bool = False) -> int:
    """Run the set and diff every reference (what tests/test_regression.py does)."""
    bad = 0
    with tempfile.TemporaryDirectory(prefix="fvsolver-regression-") as tmp:
        results = run_all(Path(tmp))
        for kind, run in references():
            res = compare(kind, run, reference_path(kind, run), results[run.name][kind])
            bad += not res.ok
            print(f"== {reference_path(kind, run).name}: {_summary(res)}")
            if verbose or not res.ok:
                print(f"{res}\n")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.regression", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--regenerate", action="store_true",
                   help="rewrite every reference and print its diff against the old one")
    p.add_argument("--verbose", action="store_true", help="print every diff in full")
    args = p.parse_args(argv)
    return regenerate(args.verbose) if args.regenerate else check(args.verbose)


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["RUNS", "VERSIONS", "COMPARED", "TOLERANCES", "main"]
