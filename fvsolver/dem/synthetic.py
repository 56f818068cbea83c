"""Synthetic LAMMPS dumps with known fields, to verify the coarse-graining: grain centres
drawn as a Poisson process of volume fraction ``phi`` between the bed and a flat surface,
radii U(0.4, 0.6) d, velocities a prescribed field plus Gaussian noise, and a per-atom
stress s_i = -p0 V_i (isotropic, so that the contact pressure is phi p0)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fvsolver.dem.writer import DUMP_COLUMNS
from fvsolver.io.atomic import atomic_path

#: mean of r^3 for r uniform in [0.4 d, 0.6 d], in d^3
MEAN_R3 = (0.6**4 - 0.4**4) / (4 * 0.2)


def draw(rng, lx: float, y_range, level: float, bed, d: float, phi: float, velocity,
         noise: float, p0: float = 0.0) -> dict[str, np.ndarray]:
    """One snapshot's columns: grains with centres where bed(y) < z < level."""
    zlo = float(np.min(bed(np.linspace(*y_range, 1001))))
    box = lx * (y_range[1] - y_range[0]) * (level - zlo)
    n = rng.poisson(phi * box / (4.0 / 3.0 * math.pi * MEAN_R3 * d**3))
    x = rng.uniform(0, lx, n)
    y = rng.uniform(*y_range, n)
    z = rng.uniform(zlo, level, n)
    keep = z > bed(y)
    x, y, z = x[keep], y[keep], z[keep]
    r = rng.uniform(0.4 * d, 0.6 * d, x.size)
    u, v, w = velocity(y, z)
    vol = 4.0 / 3.0 * math.pi * r**3
    cols = {"id": np.arange(1, x.size + 1), "type": np.ones(x.size), "radius": r, "x": x,
            "y": y, "z": z, "vx": u + noise * rng.standard_normal(x.size),
            "vy": v + noise * rng.standard_normal(x.size),
            "vz": w + noise * rng.standard_normal(x.size)}
    for k in range(1, 7):
        cols[f"c_s[{k}]"] = -p0 * vol if k <= 3 else np.zeros(x.size)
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
