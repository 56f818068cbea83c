"""Synthetic LAMMPS dumps with known fields, to verify the coarse-graining: grain centres
between the bed and a flat surface, drawn as a Poisson process of volume fraction ``phi``
or (``lattice``) one grain uniformly in each cell of a cubic lattice (stratified: the same
mean density, far less count noise, like a real packing), radii U(0.4, 0.6) d,
velocities a prescribed field plus Gaussian noise, and a per-atom stress s_i = V_i T(r_i) /
phi for a prescribed contact stress field T (or -p0 V_i: an isotropic contact pressure
phi p0). The coarse-grained contact stress is then T wherever T is linear across the
kernel, and the kinetic stress -phi rho_p noise^2 times the identity."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fvsolver.dem.writer import DUMP_COLUMNS
from fvsolver.io.atomic import atomic_path

#: mean of r^3 for r uniform in [0.4 d, 0.6 d], in d^3
MEAN_R3 = (0.6**4 - 0.4**4) / (4 * 0.2)


def _centres(rng, lx, y_range, zlo, level, n_density, lattice: bool):
    if not lattice:
        box = lx * (y_range[1] - y_range[0]) * (level - zlo)
        n = rng.poisson(n_density * box)
        return rng.uniform(0, lx, n), rng.uniform(*y_range, n), rng.uniform(zlo, level, n)
    a = n_density ** (-1.0 / 3.0)
    nx = max(1, int(round(lx / a)))
    ax = lx / nx  # the cells fill the periodic length; a in y and z keeps the density
    ay = az = math.sqrt(1.0 / (n_density * ax))
    off = rng.uniform(0, 1, 2)  # the lattice's origin, so no cell face is fixed in space
    gx = np.arange(nx) * ax
    gy = y_range[0] + (np.arange(int((y_range[1] - y_range[0]) / ay) + 2) - off[0]) * ay
    gz = zlo + (np.arange(int((level - zlo) / az) + 2) - off[1]) * az
    cx, cy, cz = (g.ravel() for g in np.meshgrid(gx, gy, gz, indexing="ij"))
    x = cx + rng.uniform(0, ax, cx.size)
    y = cy + rng.uniform(0, ay, cx.size)
    z = cz + rng.uniform(0, az, cx.size)
    inside = (y >= y_range[0]) & (y <= y_range[1]) & (z >= zlo) & (z <= level)
    return x[inside], y[inside], z[inside]


def draw(rng, lx: float, y_range, level: float, bed, d: float, phi: float, velocity,
         noise: float, p0: float = 0.0, stress=None, lattice: bool = False
         ) -> dict[str, np.ndarray]:
    """One snapshot's columns: grains with centres where bed(y) < z < level; ``stress(y,
    z)`` gives the contact stress T as six arrays xx yy zz xy xz yz (Pa, tension
    positive)."""
    zlo = float(np.min(bed(np.linspace(*y_range, 1001))))
    n_density = phi / (4.0 / 3.0 * math.pi * MEAN_R3 * d**3)
    x, y, z = _centres(rng, lx, y_range, zlo, level, n_density, lattice)
    keep = z > bed(y)
    x, y, z = x[keep], y[keep], z[keep]
    r = rng.uniform(0.4 * d, 0.6 * d, x.size)
    u, v, w = velocity(y, z)
    vol = 4.0 / 3.0 * math.pi * r**3
    cols = {"id": np.arange(1, x.size + 1), "type": np.ones(x.size), "radius": r, "x": x,
            "y": y, "z": z, "vx": u + noise * rng.standard_normal(x.size),
            "vy": v + noise * rng.standard_normal(x.size),
            "vz": w + noise * rng.standard_normal(x.size)}
    if stress is None:
        for k in range(1, 7):
            cols[f"c_s[{k}]"] = -p0 * vol if k <= 3 else np.zeros(x.size)
    else:
        for k, t in enumerate(stress(y, z), start=1):
            cols[f"c_s[{k}]"] = vol * np.asarray(t) / phi
    return cols


def write_dump(path: Path, step: int, lx: float, y_range, z_range, cols: dict) -> Path:
    names = DUMP_COLUMNS.split()
    n = cols["x"].size
    head = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n"
            f"ITEM: BOX BOUNDS pp ff mm\n0 {lx!r}\n{y_range[0]!r} {y_range[1]!r}\n"
            f"{z_range[0]!r} {z_range[1]!r}\nITEM: ATOMS {' '.join(names)}\n")
    data = np.column_stack([cols[k] for k in names])
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(head)
            np.savetxt(fh, data, fmt="%.10g")
    return path
