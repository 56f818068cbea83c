"""The LAMMPS input of a case's channel: ``data.dem`` (grains), ``in.setup`` (the atoms and
``include in.model``), ``in.model`` (contacts, walls, fixes, load balance, dumps: what a
resumed run reads after ``read_restart``), ``in.dem`` (``include in.setup`` + ``run``) and
``run_dem.sh`` (``mpirun -n N``, continuing from the newest restart when there is one).

Frame (the layout :mod:`fvsolver.dem.coarse` reads): x downslope and periodic, y across with
0 on the channel's centre line (the case's y = 0), z normal to the slope with 0 at the bed's
lowest point; SI units. Grains of type 1 flow, type 2 are the frozen rough base.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fvsolver.dem.scene import Scene, base_grains
from fvsolver.errors import InputError
from fvsolver.io.atomic import atomic_path

DUMP_DIR = "dump"
DUMP_COLUMNS = ("id type radius x y z vx vy vz "
                "c_s[1] c_s[2] c_s[3] c_s[4] c_s[5] c_s[6]")
#: initial lattice spacing of the flowing grains, in d (no overlap up to 1.2 d)
LATTICE = 1.25


def wall_extent(scene: Scene) -> tuple[float, float, float]:
    """(y_left, y_right, height) in metres of the base: up to twice the deepest flow plus
    3 d above the bed's lowest point (the loose initial lattice stands about 1.6 times as
    high as the settled flow), or the channel's rim if lower."""
    ch = scene.asymptotic.channel
    b0 = ch.b_bottom
    top = min(b0 + (2.0 * scene.h_max + 3 * scene.d) / scene.H, ch.max_level())
    yl, yr = ch.contact_lines(top)
    return yl * scene.W, yr * scene.W, (top - b0) * scene.H


def flow_grains(scene: Scene, walls, rng: np.random.Generator):
    """The flowing grains on a loose lattice (spacing 1.25 d) filling the channel from its
    lowest point, ``scene.n_flow`` of them; diameters U(0.8, 1.2) d; velocities the case's
    asymptotic u (so the flow starts near its steady state)."""
    d, H, W = scene.d, scene.H, scene.W
    asym = scene.asymptotic
    ch = asym.channel
    b0 = ch.b_bottom
    a = LATTICE * d
    nx = max(1, int(scene.length // a))
    xs = (np.arange(nx) + 0.5) * scene.length / nx
    ys = np.arange(walls[0] + a, walls[1] - a + 1e-12, a)
    zs = np.arange(0.5 * d, walls[2], a)
    yy, zz = np.meshgrid(ys, zs, indexing="xy")
    yy, zz = yy.ravel(), zz.ravel()
    bed = (np.asarray(ch.b(yy / W)) - b0) * H
    slope = np.asarray(ch.b_y(yy / W)) * H / W
    ok = zz - bed >= 1.1 * d * np.hypot(1.0, slope)
    yy, zz = yy[ok], zz[ok]
    order = np.argsort(zz, kind="stable")
    yy, zz = yy[order], zz[order]
    need = -(-scene.n_flow // nx)
    if need > yy.size:
        raise InputError(f"the channel holds {yy.size * nx} lattice sites below its rim, the "
                         f"flow needs {scene.n_flow} grains: the case overflows the channel",
                         key="channel.shape")
    y = np.tile(yy[:need], nx)[: scene.n_flow]
    z = np.tile(zz[:need], nx)[: scene.n_flow]
    x = np.repeat(xs, need)[: scene.n_flow]
    diam = rng.uniform(0.8 * d, 1.2 * d, size=x.size)
    ys_, zs_ = y / W, z / H + b0
    s = asym.s(ys_)
    b = np.asarray(ch.b(ys_))
    inside = (ys_ > asym.y_left) & (ys_ < asym.y_right)
    zc = np.clip(zs_, b, s)
    with np.errstate(invalid="ignore"):
        u = np.where(inside, asym.u0(ys_, zc), 0.0)
    vx = scene.U * np.nan_to_num(np.maximum(u, 0.0))
    return x, y, z, diam, vx


def write_inputs(scene: Scene, out: Path, ranks: int, title: str, case_file: str,
                 start: Path | None = None) -> dict:
    """Write the four files into ``out``; return their paths and the grain counts. With
    ``start`` (a LAMMPS data file of the same scene: ``[dem] start``), data.dem is that
    state, not the packing."""
    out.mkdir(parents=True, exist_ok=True)
    (out / DUMP_DIR).mkdir(exist_ok=True)
    rng = np.random.default_rng(scene.seed)
    walls = wall_extent(scene)
    bx, by, bz, bd = base_grains(scene, walls[:2], rng)
    fx, fy, fz, fd, fvx = flow_grains(scene, walls, rng)
    data = _data_file(scene, walls, (bx, by, bz, bd), (fx, fy, fz, fd, fvx))
    if start is not None:
        data = start_state(start, fx.size, bx.size, scene.length, case_file)
    with atomic_path(out / "data.dem") as tmp:
        tmp.write_text(data)
    with atomic_path(out / "in.setup") as tmp:
        tmp.write_text(setup_script(scene, title, case_file, n_base=bx.size, ranks=ranks))
    with atomic_path(out / "in.model") as tmp:  # what in.resume reads after read_restart
        tmp.write_text(model_commands(scene))
    with atomic_path(out / "in.dem") as tmp:
        tmp.write_text(f"# {title}: the whole run (fvsolver dem)\ninclude in.setup\n"
                       f"run {scene.steps}\n")
    command = f"mpirun -n {ranks} lmp -in in.dem -log log.lammps"
    with atomic_path(out / "run_dem.sh") as tmp:
        tmp.write_text(cluster_script(case_file, ranks, scene.steps))
    (out / "run_dem.sh").chmod(0o755)
    grid = rank_grid(scene, ranks)
    ally, allx = np.concatenate([fy, by]), np.concatenate([fx, bx])
    return {"n_base": int(bx.size), "n_flow": int(fx.size), "command": command,
            "processors": list(grid),
            "balance_efficiency": balance_efficiency(ally, allx, scene.length, grid)}


def _counts(text: str) -> tuple[int, int, float | None]:
    """(flowing, base) atoms of a data file's Atoms section, and its periodic length."""
    lines = text.splitlines()
    xline = next((ln.split() for ln in lines if ln.endswith("xlo xhi")), None)
    length = float(xline[1]) - float(xline[0]) if xline else None
    try:
        k = next(i for i, ln in enumerate(lines) if ln.startswith("Atoms"))
    except StopIteration:
        return 0, 0, length
    types = []
    for ln in lines[k + 2:]:
        if not ln.strip():
            break
        types.append(ln.split()[1])
    return types.count("1"), types.count("2"), length


def start_state(path: Path, n_flow: int, n_base: int, length: float, case_file: str) -> str:
    """The text of ``path`` where it holds this scene's grains (``n_flow`` flowing and
    ``n_base`` base grains, the periodic ``length`` in m); else exit 2."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise InputError(f"{path}: {exc.strerror}", key="dem.start", file=case_file) from None
    flow, base, got = _counts(text)
    if (flow, base) != (n_flow, n_base) or got is None or not math.isclose(got, length,
                                                                            rel_tol=1e-9):
        raise InputError(f"{path} holds {flow} flowing and {base} base grains over a periodic "
                         f"length of {got!r} m; this scene has {n_flow} and {n_base} over "
                         f"{length!r} m: allowed is the state of a run of the same scene "
                         "(its OUT/dem/state.data)", key="dem.start", file=case_file)
    return text


def cluster_script(case_file: str, ranks: int, steps: int) -> str:
    """run_dem.sh: the run from the start, or, where a restart exists, from the newest
    one (a resubmission after a wall-time limit continues; nothing is overwritten but
    the older of restart.a and restart.b)."""
    return f"""#!/bin/sh
# the grain-scale run of {case_file} (fvsolver dem)
# needs lmp and mpirun on PATH (pip install 'fvsolver[dem]' brings both); on a cluster,
# submit this script with the scheduler's header and as many ranks as cores (about 1000
# grains a rank). Submitted again, it continues from the newest restart file.
cd "$(dirname "$0")" || exit 1
latest=$(ls -t restart.a restart.b restart.stop 2>/dev/null | head -n 1)
if [ -n "$latest" ]; then
  printf '# resumed (run_dem.sh)\\nread_restart %s\\ninclude in.model\\nrun %s upto\\n' \\
    "$latest" {steps} > in.resume
  exec "${{MPIRUN:-mpirun}}" -n {ranks} "${{LMP:-lmp}}" -in in.resume -log log.resume.lammps
fi
exec "${{MPIRUN:-mpirun}}" -n {ranks} "${{LMP:-lmp}}" -in in.dem -log log.lammps
"""


def _data_file(scene: Scene, walls, base, flow) -> str:
    d = scene.d
    bx, by, bz, bd = base
    fx, fy, fz, fd, fvx = flow
    n = bx.size + fx.size
    zlo = float(min(bz.min(), 0.0)) - 2 * d
    zhi = float(max(fz.max(), walls[2])) + 2 * d
    lines = ["LAMMPS data file of fvsolver dem (x downslope, y across, z normal; SI)", "",
             f"{n} atoms", "2 atom types", "",
             f"0.0 {scene.length!r} xlo xhi",
             f"{walls[0] - 2 * d!r} {walls[1] + 2 * d!r} ylo yhi",
             f"{zlo!r} {zhi!r} zlo zhi", "", "Atoms # sphere", ""]
    rho = scene.rho_p
    i = 0
    for kind, (x, y, z, dd) in ((1, (fx, fy, fz, fd)), (2, (bx, by, bz, bd))):
        for k in range(x.size):
            i += 1
            lines.append(f"{i} {kind} {dd[k]:.9g} {rho:.9g} {x[k]:.9g} {y[k]:.9g} {z[k]:.9g}")
    lines += ["", "Velocities", ""]
    for k in range(n):  # every atom (LAMMPS reads as many lines as atoms)
        lines.append(f"{k + 1} {fvx[k]:.9g} 0 0 0 0 0" if k < fx.size else f"{k + 1} 0 0 0 0 0 0")
    return "\n".join(lines) + "\n"


#: the narrowest slab a rank may hold, in d (above the ghost cut-off 1.2 d + 0.3 d skin)
MIN_SLAB = 2.0


def rank_grid(scene: Scene, ranks: int) -> tuple[int, int]:
    """(P_x, P_y) with P_x P_y = ranks: the fewest cuts along the short periodic x, so the
    y slabs stay at least MIN_SLAB d wide across the wetted width."""
    width = (scene.asymptotic.width * scene.W) if scene.asymptotic is not None else 0.0
    for px in range(1, ranks + 1):
        if ranks % px:
            continue
        py = ranks // px
        if width / py >= MIN_SLAB * scene.d or px * MIN_SLAB * scene.d > scene.length:
            return px, py
    return ranks, 1


def balance_efficiency(y: np.ndarray, x: np.ndarray, length: float, grid) -> float:
    """Mean over max grains per rank when the x cuts are even and the y cuts sit at equal
    counts (what ``balance shift y`` converges to): the load-balance efficiency."""
    px, py = grid
    counts = []
    edges = np.quantile(y, np.linspace(0, 1, py + 1))
    edges[0], edges[-1] = -np.inf, np.inf
    for j in range(py):
        in_y = (y >= edges[j]) & (y < edges[j + 1])
        xs = x[in_y]
        counts.extend(np.histogram(xs, bins=px, range=(0.0, length))[0])
    counts = np.asarray(counts, float)
    return float(counts.mean() / counts.max())


def header(scene: Scene, title: str, case_file: str, n_base: int) -> str:
    """The comment block of in.setup and in.resume: what the scene is, in numbers."""
    kt = 2.0 / 7.0 * scene.k_n
    m = scene.mass
    spread = ", ".join(f"{k} {v:.4f}" for k, v in scene.restitution_spread().items())
    return f"""# {title}
# fvsolver dem: the grain-scale scene of {case_file} (the paper's Appendix A)
# {scene.n_flow} flowing grains (type 1), {n_base} frozen base grains (type 2)
# d = {scene.d!r} m, rho_p = {scene.rho_p!r} kg/m^3, diameters uniform in [0.8 d, 1.2 d]
# theta = {math.degrees(scene.theta):.6g} deg, H = {scene.H!r} m, W = {scene.W!r} m, \
U = {scene.U!r} m/s
# k_n = {scene.k_n!r} N/m: {scene.rigid_statement()}
# k_t = 2/7 k_n = {kt!r} N/m, e = {scene.restitution!r}, mu_p = {scene.friction!r},
#   gamma_n from e per pair (A 3) (mean pair: {scene.gamma_n(m / 2)!r} kg/s),
#   gamma_t = {scene.tangential_damping!r} gamma_n
# t_R = pi sqrt(m_eff/k_n (1 + (ln e/pi)^2)) = {scene.t_R!r} s (the damped contact duration
#   of two mean grains, m_eff = m(d)/2 = {m / 2!r} kg); dt = 0.05 t_R = {scene.dt!r} s
# coeff_restitution {scene.restitution_coeff:.6f}: calibrated so that velocity Verlet at this dt
#   returns e = {scene.restitution!r} for the mean pair (averaged over the contact's onset
#   phase; fvsolver.dem.contact); the pairs of the size range: {spread}
# {scene.steps} steps = {scene.steps * scene.dt:.6g} s; a dump every {scene.dump_every} steps
"""


def processors_line(scene: Scene, ranks: int) -> str:
    """Slabs across the channel (and along x); no cut in z, where the flow's depth varies
    across (granular contact history needs comm_style brick, so no tiled rcb)."""
    px, py = rank_grid(scene, ranks)
    return f"processors {px} {py} 1\n"


def model_commands(scene: Scene) -> str:
    """Everything after the atoms exist (read_data or read_restart): contacts, walls, fixes,
    load balance, output. Shared by in.setup and in.resume so that a resumed run is the
    same model."""
    th = scene.theta
    kt = 2.0 / 7.0 * scene.k_n
    pair_coeff = (f"pair_coeff * * hooke {scene.k_n!r} {scene.restitution_coeff:.9g} "
                  f"tangential linear_history {kt!r} {scene.tangential_damping!r} "
                  f"{scene.friction!r} damping coeff_restitution")
    return f"""comm_modify vel yes
pair_style granular
{pair_coeff}
neighbor {0.3 * scene.d!r} bin
neigh_modify delay 0 every 1 check yes exclude type 2 2
# ranks (processors, before the atoms): y cuts moved to equal grain counts
balance 1.05 shift y 20 1.01
fix rebalance all balance {max(1, 20 * scene.dump_every)} 1.05 shift y 20 1.01
fix frozen base freeze
fix move flow nve/sphere
fix weight flow gravity {scene.g!r} vector {math.sin(th)!r} 0.0 {-math.cos(th)!r}
# grains thrown over the rim are reflected at the box's y faces, never lost
fix ywalls flow wall/reflect ylo EDGE yhi EDGE
timestep {scene.dt!r}
compute s all stress/atom NULL virial
compute ke flow ke
thermo_style custom step atoms c_ke
thermo {max(1, scene.dump_every)}
thermo_modify lost error
dump grains all custom {scene.dump_every} {DUMP_DIR}/dump.*.txt {DUMP_COLUMNS}
dump_modify grains sort id
restart {scene.dump_every} restart.a restart.b
"""


def setup_script(scene: Scene, title: str, case_file: str, n_base: int, ranks: int = 1) -> str:
    return header(scene, title, case_file, n_base) + processors_line(scene, ranks) + """units si
atom_style sphere
atom_modify map array
boundary p f m
read_data data.dem
group flow type 1
group base type 2
include in.model
"""
