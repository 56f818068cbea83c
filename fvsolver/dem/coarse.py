"""Coarse-graining of LAMMPS text dumps into continuum fields (docs/dem.md).

Each snapshot is averaged over the periodic length Lx and smoothed in (y, z) with a
Gaussian kernel of width w, truncated at 3 w and normalised on that disc
(Goldhirsch-type coarse-graining, as Kim & Kamrin 2023):

    W(y, z) = exp(-r^2 / (2 w^2)) / (2 pi w^2 (1 - exp(-9/2)) Lx),  r < 3 w,

    phi = sum_i V_i W_i,   rho = sum_i m_i W_i,   rho u = sum_i m_i v_i W_i,
    sigma = sum_i s_i W_i - sum_i m_i (v_i - u)(v_i - u) W_i,

with s_i LAMMPS's per-atom virial stress (compute stress/atom NULL virial; pressure * volume,
tension positive: each contact's stress shared by its two grains, placed at their centres,
a good approximation for w >= d) and the kinetic stress from the fluctuations about the
coarse-grained velocity at the point. Flowing grains (type 1) give phi, rho and u; every
grain gives the contact stress (the base grains carry their half of the base contacts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fvsolver.errors import InputError

REQUIRED_COLUMNS = ("id", "radius", "x", "y", "z", "vx", "vy", "vz")
STRESS_COLUMNS = tuple(f"c_s[{k}]" for k in range(1, 7))  # xx yy zz xy xz yz
#: the kernel's cut-off radius, in widths
CUTOFF = 3.0


@dataclass
class Snapshot:
    step: int
    lx: float
    columns: dict[str, np.ndarray]


def read_dumps(paths) -> list[Snapshot]:
    """Every snapshot of the LAMMPS text dumps ``paths`` (``dump custom``, one or more
    snapshots a file), ordered by step."""
    snaps = []
    for path in paths:
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"cannot read the dump ({exc.strerror})", file=str(path)) from None
        snaps.extend(_parse(text, path))
    if not snaps:
        raise InputError("no snapshot in the dumps given", key="--coarse-grain")
    snaps.sort(key=lambda s: s.step)
    return snaps


def _parse(text: str, path: Path) -> list[Snapshot]:
    lines = text.splitlines()
    out, k = [], 0
    try:
        while k < len(lines):
            if not lines[k].startswith("ITEM: TIMESTEP"):
                k += 1
                continue
            step = int(lines[k + 1])
            n = int(lines[k + 3])
            bounds = lines[k + 5].split()
            names = lines[k + 8].split()[2:]
            if lines[k + 8].split()[:2] != ["ITEM:", "ATOMS"]:
                raise ValueError("no ITEM: ATOMS line")
            rows = np.loadtxt(lines[k + 9: k + 9 + n], ndmin=2)
            if rows.shape != (n, len(names)):
                raise ValueError(f"{rows.shape[0]} rows of {rows.shape[1]} values, expected "
                                 f"{n} of {len(names)}")
            out.append(Snapshot(step, float(bounds[1]) - float(bounds[0]),
                                {nm: rows[:, j] for j, nm in enumerate(names)}))
            k += 9 + n
    except (IndexError, ValueError) as exc:
        raise InputError(f"not a LAMMPS text dump (dump custom) near line {k + 1}: {exc}",
                         file=str(path)) from None
    for s in out:
        missing = [c for c in REQUIRED_COLUMNS if c not in s.columns]
        if missing:
            raise InputError(f"the dump lacks the columns {', '.join(missing)}; needed: "
                             f"{' '.join(REQUIRED_COLUMNS)} (and {' '.join(STRESS_COLUMNS)} "
                             "for the stress)", file=str(path))
    return out


def kernel_weights(points: np.ndarray, centres: np.ndarray, width: float, lx: float):
    """(point index, grain index, weight) of the truncated Gaussian kernel, per unit
    volume (1/m^3), for (n, 2) ``points`` and (m, 2) ``centres`` in (y, z)."""
    tree_p, tree_c = cKDTree(points), cKDTree(centres)
    coo = tree_p.sparse_distance_matrix(tree_c, CUTOFF * width, output_type="coo_matrix")
    norm = 2 * math.pi * width**2 * (1 - math.exp(-0.5 * CUTOFF**2)) * lx
    return coo.row, coo.col, np.exp(-0.5 * (coo.data / width) ** 2) / norm


def snapshot_fields(snap: Snapshot, points: np.ndarray, width: float, rho_p: float) -> dict:
    """phi, rho, u, v, w, their y- and z-gradients (``u_y``, ``u_z``, ...: the exact
    derivatives of the coarse-grained fields) and the stress (``sxx`` ... ``syz``, Pa,
    tension positive) at ``points`` (y, z), for one snapshot."""
    c = snap.columns
    flow = c["type"] == 1 if "type" in c else np.ones(c["x"].size, bool)
    centres = np.column_stack([c["y"], c["z"]])
    n = points.shape[0]
    row, col, wgt = kernel_weights(points, centres, width, snap.lx)
    volume = 4.0 / 3.0 * math.pi * c["radius"] ** 3
    mass = rho_p * volume
    f = flow[col]
    rf, cf, wf = row[f], col[f], wgt[f]
    # dW/dy = -(y - y_i) / w^2 W (and the same in z)
    gy = -(points[rf, 0] - centres[cf, 0]) / width**2 * wf
    gz = -(points[rf, 1] - centres[cf, 1]) / width**2 * wf
    phi = np.bincount(rf, volume[cf] * wf, n)
    rho = np.bincount(rf, mass[cf] * wf, n)
    rho_y, rho_z = np.bincount(rf, mass[cf] * gy, n), np.bincount(rf, mass[cf] * gz, n)
    vel = np.column_stack([c["vx"], c["vy"], c["vz"]])
    out = {"phi": phi, "rho": rho}
    safe = np.where(rho > 0, rho, np.inf)
    for a, name in enumerate("uvw"):
        m = np.bincount(rf, mass[cf] * vel[cf, a] * wf, n)
        ua = m / safe
        out[name] = ua
        out[name + "_y"] = (np.bincount(rf, mass[cf] * vel[cf, a] * gy, n) - ua * rho_y) / safe
        out[name + "_z"] = (np.bincount(rf, mass[cf] * vel[cf, a] * gz, n) - ua * rho_z) / safe
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    have_stress = all(s in c for s in STRESS_COLUMNS)
    for k, (a, b) in enumerate(pairs):
        fa = vel[cf, a] - out["uvw"[a]][rf]
        fb = vel[cf, b] - out["uvw"[b]][rf]
        kinetic = -np.bincount(rf, mass[cf] * fa * fb * wf, n)
        contact = np.bincount(row, c[STRESS_COLUMNS[k]][col] * wgt, n) if have_stress else 0.0
        out["s" + "xyz"[a] + "xyz"[b]] = contact + kinetic
    out["has_stress"] = have_stress
    return out


def equivalent_depth(snap: Snapshot, y: np.ndarray, width: float, phi_bulk: float):
    """h(y) = (flow-grain volume per unit area of the column at y) / phi_bulk, smoothed in
    y with the 1-D Gaussian of the same width (metres)."""
    c = snap.columns
    flow = c["type"] == 1 if "type" in c else np.ones(c["x"].size, bool)
    yi = c["y"][flow]
    vol = 4.0 / 3.0 * math.pi * c["radius"][flow] ** 3
    tree_p, tree_c = cKDTree(y[:, None]), cKDTree(yi[:, None])
    coo = tree_p.sparse_distance_matrix(tree_c, CUTOFF * width, output_type="coo_matrix")
    norm = math.sqrt(2 * math.pi) * width * math.erf(CUTOFF / math.sqrt(2)) * snap.lx
    wgt = np.exp(-0.5 * (coo.data / width) ** 2) / norm
    return np.bincount(coo.row, vol[coo.col] * wgt, y.size) / phi_bulk
