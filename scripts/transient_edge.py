"""The edge columns of a transient's final state (an .npz of scripts/transient_fold.py):
u, the largest inertial number and mu1/mu_2 there, per column (docs/transient.md).

    python scripts/transient_edge.py 64x16 10 OUT/fr10-64x16.npz [...]
"""

from __future__ import annotations

import sys

import numpy as np

from fvsolver.api import load_case
from fvsolver.solvers.full import FullProblem


def main():
    grid, fr, files = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
    ny, n = (int(v) for v in grid.split("x"))
    c = load_case("cases/parabola-29deg", {"grid.ny": ny, "grid.nsigma": n, "flow.froude": fr})
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, fr, c.I_char, n, ny,
                       control="area", area=1.0, clustering=c.clustering)
    mu1, mu2 = c.rheology.mu1, c.rheology.mu1(1e9)
    for f in files:
        x = np.load(f)["x"]
        g, fl = prob.fields(x)
        u, inertial = fl["u"], fl["inertial_number"]
        jmax = int(np.unravel_index(np.argmax(u), u.shape)[1])
        print(f"{f.split('/')[-1]}: fastest column {jmax}")
        for j in sorted({0, 1, 2, ny // 2, jmax, ny - 3, ny - 2, ny - 1}):
            im = float(inertial[:, j].max())
            print(f"  col {j:3d} xi {g.xi[j]:.4f} h {g.s[j] - g.b[j]:.4f} "
                  f"u_max {u[:, j].max():8.3f} I_max {im:10.3f} mu1/mu_2 {mu1(im) / mu2:.5f}")


if __name__ == "__main__":
    main()
