"""``fvsolver dem`` (fvsolver.dem): write (and run) a case's LAMMPS scene, or coarse-grain
its dumps into ``dem.nc`` and fit laws to them (docs/dem.md)."""

from __future__ import annotations

import json
import logging
import shlex
import sys
from pathlib import Path

from fvsolver.errors import InputError
from fvsolver.front.attributes import case_attributes, output_dir
from fvsolver.front.logs import log_file
from fvsolver.io.atomic import atomic_path
from fvsolver.io.case import load_case
from fvsolver.version import __version__

log = logging.getLogger("fvsolver")
SCENE_DIR = "dem"


def add_arguments(p) -> None:
    p.add_argument("case_dir", metavar="CASE_DIR", help="directory holding case.toml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case value, e.g. --set dem.duration_s=1.0")
    p.add_argument("--out", metavar="DIR", help="output folder (default CASE_DIR/output); "
                   "the scene goes to DIR/dem, dem.nc and rheology-dem.toml to DIR")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--run", action="store_true", help="write the scene and run it "
                   "(lammps Python module; pip install 'fvsolver[dem]')")
    g.add_argument("--script-only", action="store_true",
                   help="write the scene and an mpirun script only (the default)")
    g.add_argument("--coarse-grain", nargs="+", metavar="DUMP",
                   help="coarse-grain these LAMMPS text dumps into dem.nc and fit laws")
    p.add_argument("--ranks", type=int, default=1, metavar="N",
                   help="MPI ranks of the run and of the script (default 1)")
    p.add_argument("--width", type=float, metavar="D",
                   help="coarse-graining kernel width in grain diameters (default 1)")


def main_dem(args) -> int:
    if args.ranks < 1:
        raise InputError(f"--ranks {args.ranks}: must be >= 1", key="--ranks")
    if args.width is not None and not args.width > 0:
        raise InputError(f"--width {args.width}: must be > 0", key="--width")
    from fvsolver.dem.scene import build_scene

    case = load_case(args.case_dir, args.overrides)
    scene = build_scene(case)
    out = output_dir(case, args.out)
    out.mkdir(parents=True, exist_ok=True)
    with log_file(out / "log.txt"):
        log.info("fvsolver %s dem %s", __version__, case.file)
        if args.coarse_grain:
            return _coarse(case, scene, out, args)
        return _scene(case, scene, out / SCENE_DIR, args)


def _scene(case, scene, folder: Path, args) -> int:
    from fvsolver.dem.runner import lammps_version, run_scene
    from fvsolver.dem.writer import write_inputs

    if args.run:  # refuse before writing anything if lammps cannot load (exit 2)
        from fvsolver.dem.runner import load_lammps

        load_lammps()
    info = write_inputs(scene, folder, args.ranks, case.title or case.directory.name,
                        case.file)
    log.info(f"dem: {info['n_flow']} flowing grains, {info['n_base']} base grains, "
             f"d = {scene.d:.4g} m, H = {scene.H / scene.d:.4g} d, length "
             f"{scene.length / scene.d:.4g} d")
    log.info(f"dem: {scene.rigid_statement()}")
    log.info(f"dem: t_R = {scene.t_R:.4g} s (damped contact of two mean grains), dt = "
             f"{scene.dt:.4g} s, {scene.steps} steps ({scene.steps * scene.dt:.4g} s), "
             f"a dump every {scene.dump_every} steps")
    log.info(f"wrote {folder}/in.dem, in.setup, data.dem, run_dem.sh ({info['command']})")
    record = {"fvsolver_version": __version__, "lammps_version": lammps_version(),
              "invocation": shlex.join(["fvsolver", *sys.argv[1:]]),
              "script_command": info["command"], "n_flow": info["n_flow"],
              "n_base": info["n_base"], "dt_s": scene.dt, "t_R_s": scene.t_R,
              "steps": scene.steps, "dump_every": scene.dump_every, "k_n_N_m": scene.k_n,
              "rigidity": scene.rigid_statement(), "ran": False}
    with atomic_path(folder / "dem_run.json") as tmp:  # a run stopped early leaves this one
        tmp.write_text(json.dumps(dict(record, ran="started" if args.run else False),
                                  indent=1) + "\n")
    if args.run:
        run = run_scene(folder, scene.steps, args.ranks)
        record.update(ran=True, run_command=run["command"], ranks=run["ranks"],
                      steps_per_s=run["steps_per_s"],
                      rate_includes_start_up=run["rate_includes_start_up"],
                      grain_steps_per_s=run["steps_per_s"] * (info["n_flow"] + info["n_base"]))
        log.info(f"dem: ran {scene.steps} steps at {run['steps_per_s']:.4g} steps/s "
                 f"({run['command']}); dumps in {folder}/dump")
    with atomic_path(folder / "dem_run.json") as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")
    log.info(f"wrote {folder / 'dem_run.json'} (LAMMPS {record['lammps_version']})")
    return 0


def _coarse(case, scene, out: Path, args) -> int:
    from fvsolver.dem.coarse import read_dumps
    from fvsolver.dem.compare import against_asymptotic
    from fvsolver.dem.fields import coarse_grain, valid_cells, write_dem_nc
    from fvsolver.dem.laws import fit_laws, write_rheology

    snaps = read_dumps(args.coarse_grain)
    width = (args.width or 1.0) * scene.d
    log.info(f"dem: coarse-graining {len(snaps)} snapshots (steps {snaps[0].step} to "
             f"{snaps[-1].step}), Gaussian kernel of width {width / scene.d:.3g} d")
    result, attrs = coarse_grain(snaps, scene, case.ny, case.nsigma, width)
    base = case_attributes(case, "dem")
    base["history"] += f" --coarse-grain ({len(args.coarse_grain)} dump files)"
    base.update(attrs)
    arrays = {**result["fields"], "b": result["grid"]["b"], "s": result["grid"]["s"]}
    cmp = against_asymptotic(case, arrays)
    base.update({f"case_laws_{k}": v for k, v in cmp.items()})
    log.info(f"dem: against the case's asymptotic solution: surface ratio DEM "
             f"{cmp['dem_surface_ratio']:.4g}, model {cmp['model_surface_ratio']:.4g}; RMS "
             + ", ".join(f"{n} {cmp['rms_' + n]:.3g} (of {cmp['rms_' + n + '_model']:.3g})"
                         for n in "uvwp"))
    path = write_dem_nc(out / "dem.nc", result, base)
    log.info(f"wrote {path} (surface ratio fit {attrs['surface_ratio_fit']:.4g}, "
             f"phi_bulk {attrs['phi_bulk']:.4g})")
    cells = valid_cells(result, scene, width)
    try:
        fits = fit_laws(result["fields"], cells)
    except InputError as exc:
        log.warning(f"warning: no laws fitted: {exc}")
        return 0
    law_path = write_rheology(out / "rheology-dem.toml", fits, str(path))
    for name, rows in fits.items():
        log.info(f"dem: {name} = {rows[0]['law']} {rows[0]['params']}")
    log.info(f"wrote {law_path}")
    return 0
