"""``fvsolver dem`` (fvsolver.dem): write (and run) a case's LAMMPS scene, or coarse-grain
its dumps into ``dem.nc`` and fit laws to them (docs/dem.md)."""

from __future__ import annotations

import json
import logging
import math
import shlex
import shutil
import sys
from pathlib import Path

from fvsolver.errors import InputError
from fvsolver.front.attributes import case_attributes, output_dir
from fvsolver.front.logs import log_file
from fvsolver.front.signals import signals_raise
from fvsolver.io.atomic import atomic_path
from fvsolver.io.case import load_case
from fvsolver.version import __version__

log = logging.getLogger("fvsolver")
SCENE_DIR = "dem"


def main_dem(args) -> int:
    if args.ranks < 1:
        raise InputError(f"--ranks {args.ranks}: must be >= 1", key="--ranks")
    if args.width is not None and not args.width > 0:
        raise InputError(f"--width {args.width}: must be > 0", key="--width")
    if args.window is not None and not args.window >= 0:
        raise InputError(f"--window {args.window}: must be >= 0 (seconds; 0: one window)",
                         key="--window")
    from fvsolver.dem.scene import build_scene

    case = load_case(args.case_dir, args.overrides)
    scene = build_scene(case)
    out = output_dir(case, args.out)
    out.mkdir(parents=True, exist_ok=True)
    with log_file(out / "log.txt"):
        log.info("fvsolver %s dem %s", __version__, case.file)
        if args.coarse_grain:
            return _coarse(case, scene, out, args)
        if args.compare:
            return _compare(case, scene, out, args)
        return _scene(case, scene, out / SCENE_DIR, args)


def _write_record(folder: Path, record: dict) -> None:
    with atomic_path(folder / "dem_run.json") as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")


def _resumed_record(case, scene, folder: Path) -> dict:
    """dem_run.json of the run to resume, its last step the case's (exit 2 if the folder
    holds no scene or the case's time step is not the run's)."""
    from fvsolver.dem.runner import latest_restart

    record_path = folder / "dem_run.json"
    if not (folder / "in.model").is_file() or not record_path.is_file():
        raise InputError(f"{folder} holds no scene written by fvsolver dem (in.model, "
                         "dem_run.json): nothing to resume; run with --run", key="--resume")
    record = json.loads(record_path.read_text())
    if abs(float(record["dt_s"]) - scene.dt) > 1e-9 * scene.dt:
        raise InputError(f"the case's time step {scene.dt:.6g} s is not the run's "
                         f"{float(record['dt_s']):.6g} s: the scene changed since it ran; "
                         "resume with the case it ran with", key="--resume", file=case.file)
    if scene.steps != int(record["steps"]):  # the case's duration: the run's new end
        log.info(f"dem: the case asks {scene.steps} steps ({scene.steps * scene.dt:.4g} "
                 f"s), the run {record['steps']}: running to step {scene.steps}")
        record["steps"] = scene.steps
    last = latest_restart(folder)
    log.info(f"dem: resuming {folder} from {last.name if last else 'nothing'}")
    return record


def _new_record(case, scene, folder: Path, args) -> dict:
    """Write the scene's files; return its dem_run.json record."""
    from fvsolver.dem.runner import lammps_version
    from fvsolver.dem.writer import write_inputs

    start = case.settings.dem.start
    info = write_inputs(scene, folder, args.ranks, case.title or case.directory.name,
                        case.file, start=case.directory / start if start else None)
    if start:
        log.info(f"dem: starting from {start} (positions and velocities; no contact history)")
    log.info(f"dem: {info['n_flow']} flowing grains, {info['n_base']} base grains, "
             f"d = {scene.d:.4g} m, H = {scene.H / scene.d:.4g} d, length "
             f"{scene.length / scene.d:.4g} d")
    log.info(f"dem: {scene.rigid_statement()}")
    log.info(f"dem: t_R = {scene.t_R:.4g} s (damped contact of two mean grains), dt = "
             f"{scene.dt:.4g} s, {scene.steps} steps ({scene.steps * scene.dt:.4g} s), "
             f"a dump every {scene.dump_every} steps; coeff_restitution "
             f"{scene.restitution_coeff:.4f} gives e = {scene.restitution:g}")
    log.info(f"dem: {args.ranks} rank(s) as processors {info['processors'][0]} "
             f"{info['processors'][1]} 1, load-balance efficiency "
             f"{info['balance_efficiency']:.3f} (grains per rank, mean / max)")
    log.info(f"wrote {folder}/in.dem, in.setup, in.model, data.dem, run_dem.sh "
             f"({info['command']})")
    return {"fvsolver_version": __version__, "lammps_version": lammps_version(),
            "invocation": shlex.join(["fvsolver", *sys.argv[1:]]),
            "script_command": info["command"], "n_flow": info["n_flow"],
            "n_base": info["n_base"], "dt_s": scene.dt, "t_R_s": scene.t_R,
            "steps": scene.steps, "dump_every": scene.dump_every, "k_n_N_m": scene.k_n,
            "rigidity": scene.rigid_statement(), "restitution": scene.restitution,
            "coeff_restitution": scene.restitution_coeff,
            "restitution_of_pairs": scene.restitution_spread(),
            "processors": info["processors"],
            "balance_efficiency": info["balance_efficiency"], "ran": False}


def _scene(case, scene, folder: Path, args) -> int:
    if args.run or args.resume:  # refuse before writing anything if lammps cannot load
        from fvsolver.dem.runner import load_lammps

        load_lammps()
    if args.resume:
        record = _resumed_record(case, scene, folder)
    else:
        record = _new_record(case, scene, folder, args)
    if not (args.run or args.resume):
        _write_record(folder, record)
        log.info(f"wrote {folder / 'dem_run.json'} (LAMMPS {record['lammps_version']})")
        return 0
    return _run(folder, record, args)


def _run(folder: Path, record: dict, args) -> int:
    """Run (or resume) the scene to ``record["steps"]``, the record kept up to date."""
    from fvsolver.dem.runner import DemRunError, latest_restart, run_scene

    steps, dt = int(record["steps"]), float(record["dt_s"])
    n_atoms = int(record["n_flow"]) + int(record["n_base"])

    def progress(step: int) -> None:
        last = latest_restart(folder)
        _write_record(folder, dict(record, ran="running", step=step, t_s=step * dt,
                                   last_restart=last.name if last else None))

    record["ran"] = "running"
    _write_record(folder, record)
    try:
        with signals_raise():
            run = run_scene(folder, steps, args.ranks, resume=args.resume,
                            progress=progress, dump_bytes=220 * n_atoms)
    except DemRunError as exc:
        _write_record(folder, dict(record, ran="stopped", step=exc.step,
                                   t_s=exc.step * dt if exc.step >= 0 else None,
                                   last_restart=exc.restart, stopped_because=str(exc)))
        raise
    last = latest_restart(folder)
    record.update(ran=True, step=steps, t_s=steps * dt, runs=record.get("runs", []) + [run],
                  last_restart=last.name if last else None, run_command=run["command"],
                  ranks=run["ranks"], steps_per_s=run["steps_per_s"],
                  rate_includes_start_up=run["rate_includes_start_up"],
                  grain_steps_per_s=run["steps_per_s"] * n_atoms)
    record.pop("stopped_because", None)
    _write_record(folder, record)
    log.info(f"dem: ran to step {steps} at {run['steps_per_s']:.4g} steps/s "
             f"({run['command']}); dumps in {folder}/dump")
    log.info(f"wrote {folder / 'dem_run.json'} (LAMMPS {record['lammps_version']})")
    return 0


#: the fitted laws (always admissible for the full solver), and the fits where none is
TABLE, TABLE_ASYMPTOTIC = "rheology-dem.toml", "rheology-dem.asymptotic-only.toml"


def _coarse(case, scene, out: Path, args) -> int:
    from fvsolver.dem.coarse import Dumps
    from fvsolver.dem.compare import against_asymptotic
    from fvsolver.dem.fields import cell_positions, coarse_grain, valid_cells, write_dem_nc
    from fvsolver.dem.laws import fit_laws, write_rheology
    from fvsolver.dem.runner import DemRunError

    source = Dumps(args.coarse_grain, t_from=args.t_from, dt=scene.dt)
    width = (args.width or 1.0) * scene.d
    window = args.window if args.window is not None else case.settings.dem.window_s
    log.info(f"dem: coarse-graining {len(source.paths)} dump files, Lucy kernel of width "
             f"{width / scene.d:.3g} d, windows of "
             + (f"{window:g} s" if window is not None else "four autocorrelation times"))
    result, attrs = coarse_grain(source, scene, case.ny, case.nsigma, width, window)
    log.info(f"dem: {attrs['n_snapshots']} snapshots (steps {attrs['first_step']} to "
             f"{attrs['last_step']}, t = {attrs['t_first_s']:.4g}-{attrs['t_last_s']:.4g} s) "
             f"in {attrs['n_windows']} windows of {attrs['window_s']:.3g} s; autocorrelation "
             f"times: kinetic energy {attrs['autocorrelation_time_s_kinetic_energy']:.3g} s, "
             f"flux {attrs['autocorrelation_time_s_flux']:.3g} s")
    base = case_attributes(case, "dem")
    base["history"] += f" --coarse-grain ({len(source.paths)} dump files)"
    base.update(attrs)
    arrays = {**result["fields"], "b": result["grid"]["b"], "s": result["grid"]["s"]}
    cmp = against_asymptotic(case, arrays)
    base.update({f"case_laws_{k}": v for k, v in cmp.items()})
    log.info(f"dem: against the case's asymptotic solution: surface ratio DEM "
             f"{cmp['dem_surface_ratio']:.4g}, model {cmp['model_surface_ratio']:.4g}; RMS "
             + ", ".join(f"{n} {cmp['rms_' + n]:.3g} (of {cmp['rms_' + n + '_model']:.3g})"
                         for n in "uvwp"))
    for stale in (TABLE, TABLE_ASYMPTOTIC):  # the laws of a former dem.nc
        (out / stale).unlink(missing_ok=True)
    path = write_dem_nc(out / "dem.nc", result, base)
    log.info(f"wrote {path} (surface ratio fit {attrs['surface_ratio_fit']:.4g}, "
             f"phi_bulk {attrs['phi_bulk']:.4g})")
    verdict = result["gate"]
    for row in verdict.rows:
        log.info(f"dem: steadiness: {row.name} {row.mean:.4g}, drift {row.drift:+.3g} +- "
                 f"{row.error:.2g} ({row.sigmas:.1f} se)")
    if not verdict.steady:
        if not args.unsteady_ok:
            raise DemRunError(f"not steady: {verdict.reason}; no laws fitted (dem.nc written; "
                              "--unsteady-ok fits them anyway)", -1, None)
        log.warning(f"warning: not steady ({verdict.reason}); laws fitted as asked "
                    "(--unsteady-ok)")
    cells = valid_cells(result, scene, width)
    try:
        fits = fit_laws(result["fields"], cells, cell_positions(result, scene), width,
                        result["replicates"])
    except InputError as exc:
        log.warning(f"warning: no laws fitted: {exc}")
        return 0
    i_used = result["fields"]["inertial_number"][cells]
    law_path, choice = write_rheology(out / TABLE, fits, str(path),
                                      steady=verdict.steady, theta=case.theta,
                                      i_range=(float(i_used.min()), float(i_used.max())))
    for name, row in choice["rows"].items():
        log.info(f"dem: {name} = {row['law']} {row['params']}")
    if choice["admissible"] is False:  # rheology-dem.toml is only ever a table `run` accepts
        law_path.replace(out / TABLE_ASYMPTOTIC)
        raise DemRunError("no combination of the fitted forms is admissible for method = "
                          "\"full\" (mu1/C must reach tan(theta) and stay above it over "
                          f"every I): no {TABLE} written; the fits, for the asymptotic "
                          f"method only, are in {out / TABLE_ASYMPTOTIC}", -1, None)
    if choice["delta_aic"] > 0:
        log.info(f"dem: the admissible set costs {choice['delta_aic']:+.3g} AIC against the "
                 "unconstrained best")
    log.info(f"wrote {law_path}")
    return 0


def model_settings(case, scene, dem: dict, dem_attrs: dict, table: dict) -> tuple[list, float]:
    """The ``--set`` overrides that put the case at the grains' state (their laws, the
    cross-section area of dem.nc, the Froude number Fr = I_char (H/d) sqrt(phi) that the
    fitted law's I_char gives, dem.nc's grid on uniform columns) and the factor that turns
    dem.nc's velocities (units of the case's U) into the model's."""
    import numpy as np

    from fvsolver.io.toml_writer import toml_value
    from fvsolver.model.rheology import make_rheology

    fitted = make_rheology(table)
    i_fit = fitted.characteristic_inertial_number(case.theta)
    froude = i_fit * scene.H / scene.d * math.sqrt(scene.phi)
    ns, ny = dem["u"].shape
    area = float(np.sum(dem["s"] - dem["b"]) * float(dem_attrs["width"]) / ny)
    sets = [f"rheology.{k}={toml_value(v)}" for k, v in table.items()]
    sets += ["solver.control='area'", f"solver.area={area!r}", f"flow.froude={froude!r}",
             f"grid.ny={ny}", f"grid.nsigma={ns}", "grid.clustering=0"]
    return sets, case.I_char / i_fit


def _compare(case, scene, out: Path, args) -> int:
    import tomllib

    from fvsolver.front.compare import run_compare
    from fvsolver.io import netcdf

    paths = {"dem.nc": out / "dem.nc", "rheology-dem.toml": out / "rheology-dem.toml"}
    for name, path in paths.items():
        if not path.is_file():
            raise InputError(f"no {name} in {out}: run fvsolver dem --coarse-grain first",
                             key="--compare", file=str(path))
    try:
        table = tomllib.loads(paths["rheology-dem.toml"].read_text())["rheology"]
    except (tomllib.TOMLDecodeError, KeyError) as exc:
        raise InputError(f"not a [rheology] table ({exc})", key="--compare",
                         file=str(paths["rheology-dem.toml"])) from None
    dem, dem_attrs = netcdf.read(paths["dem.nc"])
    sets, scale = model_settings(case, scene, dem, dem_attrs, table)
    model = load_case(args.case_dir, [*args.overrides, *sets])
    folder = out / "dem-compare"
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(paths["dem.nc"], folder / "dem.nc")
    log.info("dem: the model at the grains' state: " + " ".join(f"--set {s}" for s in sets))
    run_compare(model, folder, dem_velocity_scale=scale)
    _, attrs = netcdf.read(folder / "dem_difference.nc")
    if model.settings.output.figures:
        from fvsolver.figures.dem import comparison

        for k in ("u", "v", "w"):  # into the model's units
            dem[k] = dem[k] * scale
            if k + "_se" in dem:
                dem[k + "_se"] = dem[k + "_se"] * scale
        full, _ = netcdf.read(folder / "solution.nc")
        asym, _ = netcdf.read(folder / "asymptotic.nc")
        path = comparison([("DEM", dem, True), ("full, the grains' laws", full, True),
                           ("asymptotic (flux 1: its own fill)", asym, False)],
                          folder / "figures" / "dem_comparison.png",
                          f"{case.title or case.directory.name}"
                          + (f" [--set {' '.join(args.overrides)}]" if args.overrides else "")
                          + ":\nthe grains and the model with their laws (velocities in the "
                          "model's U)")
        log.info(f"wrote {path}")
    for name in ("dem", "full", "asymptotic"):
        log.info(f"dem: secondary flow, {name}: " + ", ".join(
            f"{k} {attrs[f'{k}_{name}']:+.3g}" for k in ("centre_w", "v_odd_bed",
                                                          "v_odd_surface"))
            + f" ({attrs[f'secondary_sense_{name}']})")
    return 0
