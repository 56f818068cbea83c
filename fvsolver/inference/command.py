"""``fvsolver infer``: its arguments and the batch over profile files (one JSON record and
figure 9 per file, the table and figure 10 for several, the failures listed)."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from fvsolver.errors import EXIT_INPUT, EXIT_SOLVER, InputError, SolverError
from fvsolver.figures.inference import figure_profile, figure_summary
from fvsolver.inference.estimate import pointwise_gradients
from fvsolver.inference.output import write_json, write_table
from fvsolver.inference.profiles import FILE_KEYS, collect_files, read_profile
from fvsolver.inference.record import infer_profile
from fvsolver.io.atomic import atomic_write

log = logging.getLogger(__name__)


#: the table of the files a batch could not use (file, exit code, error)
FAILED_TABLE = "inference_failed.csv"


def full_grid(text: str) -> tuple[int, int]:
    """``--full-grid NYxNSIGMA`` as (ny, nsigma): ny even >= 8, nsigma >= 4."""
    try:
        ny, ns = (int(v) for v in text.lower().split("x"))
    except ValueError:
        ny = ns = -1
    if ny < 8 or ny % 2 or ns < 4:
        raise InputError(f"--full-grid {text!r} is not allowed; allowed: NYxNSIGMA with ny an "
                         "even number >= 8 and nsigma >= 4 (e.g. 48x12)", key="--full-grid")
    return ny, ns


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _report(exc: Exception) -> None:
    kind = "solver error" if isinstance(exc, SolverError) else "error"
    log.error("fvsolver: %s: %s", kind, _one_line(exc))


def write_failures(path: Path, failures: list[tuple[str, Exception]]) -> Path:
    import csv

    def writer(fh):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["file", "exit_code", "error"])
        for f, exc in failures:
            w.writerow([f, getattr(exc, "exit_code", EXIT_INPUT), _one_line(exc)])

    return atomic_write(path, writer)


def _infer_one(path: Path, cli: dict, args, n1, rheology, k: int, out: Path,
               stem: str) -> dict:
    """Read, infer, write ``stem.json`` and ``stem.png`` for one file; print its result line
    (standard output: the command's result; warnings go to the log)."""
    prof = read_profile(path, cli)
    rec, est = infer_profile(prof, n1, args.bootstrap, args.seed + k)
    if rheology is not None:
        from fvsolver.inference.full_fit import full_model_fit

        try:
            rec["full_model"] = full_model_fit(prof.y, prof.s, prof.b, prof.params,
                                               rheology, est, n1, fit_area=args.fit_area,
                                               grid=args.full_grid_pair)
        except InputError as exc:  # e.g. mu1 of the rheology file never reaches tan(theta)
            raise InputError(f"{prof.path}: the full-model fit with this rheology: "
                             f"{exc.message}", file=args.full_model,
                             key="rheology.mu1") from exc
        rec["N2_full_model"] = rec["full_model"]["N2"]
        rec["N2_full_model_std"] = rec["full_model"]["N2_std"]
    rec["outputs"] = {"json": f"{stem}.json", "figure": f"{stem}.png"}
    write_json(out / f"{stem}.json", rec)
    figure_profile(out / f"{stem}.png", prof, est, rec,
                   pointwise_gradients(prof.y, prof.s, prof.b, est))
    for w in rec["warnings"]:
        log.warning("fvsolver: warning: %s: %s", prof.path, w)
    sd = rec["N2_std"] or 0.0
    si = rec["inertial_number_std"] or 0.0
    print(f"{Path(prof.path).name}: I = {rec['inertial_number']:.4g} ± {si:.2g}, "
          f"mu1 = {rec['mu1']:.4g}, N2 = {rec['N2']:.4g} ± {sd:.2g}, "
          f"r = {rec['surface_ratio']:.4g}, {est.n_wetted} wetted points "
          f"-> {out / (stem + '.json')}")
    if rheology is not None:
        fm = rec["full_model"]
        print(f"  full model (eps = {fm['epsilon']:.3g}, Fr = {fm['froude']:.3g}): "
              f"N2 = {fm['N2']:.4g} ± {fm['N2_std']:.2g} (shallow {fm['N2_shallow']:.4g}, "
              f"difference {fm['N2_difference']:+.3g}), rms misfit "
              f"{fm['rms_residual_m']:.2g} m, {fm['full_solves']} full solves")
        if not fm["converged"]:
            log.warning("  warning: the full-model fit stopped before its step criterion (the "
                        "line search found no lower misfit; usually the noise floor): "
                        "\"converged\": false in the JSON")
    return rec


def main_infer(args) -> int:
    if args.seed < 0:
        raise InputError(f"--seed {args.seed} is not allowed; allowed: an integer >= 0",
                         key="--seed")
    if args.bootstrap < 0:
        raise InputError(f"--bootstrap {args.bootstrap} is not allowed; allowed: an integer "
                         ">= 0 (0: linearised uncertainties)", key="--bootstrap")
    if args.bootstrap == 1:
        raise InputError("--bootstrap 1 is not allowed (a standard deviation needs at least 2 "
                         "samples); allowed: 0 or >= 2", key="--bootstrap")
    n1 = args.N1
    if n1 is not None and not math.isfinite(n1):
        raise InputError(f"--N1 {n1!r} is not allowed; allowed: a finite number", key="--N1")
    rheology = None
    if getattr(args, "full_model", None):
        from fvsolver.inference.full_fit import read_rheology

        rheology = read_rheology(args.full_model)
        try:
            from fvsolver.model.rheology import make_rheology

            make_rheology({**rheology, "N2": 0.0})
        except InputError as exc:
            exc.file = exc.file or args.full_model
            raise
    elif getattr(args, "fit_area", False):
        raise InputError("--fit-area needs --full-model", key="--fit-area")
    args.full_grid_pair = full_grid(getattr(args, "full_grid", "48x12"))
    failures: list[tuple[str, Exception]] = []
    if len(args.profiles) == 1:
        files = collect_files(args.profiles)
    else:  # several arguments: a missing one is reported with the others' results
        files = []
        for arg in args.profiles:
            try:
                files += collect_files([arg])
            except InputError as exc:
                _report(exc)
                failures.append((arg, exc))
    n_missing = len(failures)
    cli = {k: getattr(args, k, None) for k in FILE_KEYS}
    # the current folder's inference/ (never the data's folder, which may be a source tree)
    out = Path(args.out) if args.out else Path.cwd() / "inference"
    single = len(files) == 1 and not failures
    records = []
    names: set[str] = set()
    for k, path in enumerate(files):
        if single:  # one file: its error is the command's (exit 2 or 3)
            records.append(_infer_one(path, cli, args, n1, rheology, k, out, "inference"))
            continue
        stem = path.stem
        while stem in names:
            stem += "_"
        try:
            rec = _infer_one(path, cli, args, n1, rheology, k, out, stem)
        except (InputError, SolverError) as exc:  # reported; the other files go on
            _report(exc)
            failures.append((str(path), exc))
            for suffix in (".json", ".png"):  # no stale result of an earlier run
                (out / f"{stem}{suffix}").unlink(missing_ok=True)
            continue
        names.add(stem)
        records.append(rec)
    if single:
        return 0
    if records:
        write_table(out / "inference_table.csv", records)
        figure_summary(out / "inference_summary.png", records)
        print(f"{len(records)} profiles -> {out / 'inference_table.csv'}, "
              f"{out / 'inference_summary.png'}")
    failed_table = out / FAILED_TABLE
    if not failures:
        failed_table.unlink(missing_ok=True)  # from an earlier run of the same folder
        return 0
    write_failures(failed_table, failures)
    listed = "; ".join(f"{Path(f).name}: {_one_line(e)}" for f, e in failures)
    total = len(files) + n_missing
    log.error(f"fvsolver: error: {len(failures)} of {total} profiles failed (listed in "
              f"{failed_table}; the {len(records)} others are written): {listed}")
    return EXIT_INPUT if any(isinstance(e, InputError) for _, e in failures) else EXIT_SOLVER
