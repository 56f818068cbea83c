"""Figure 6 of a full run: the full solution beside the asymptotic one."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fvsolver.figures import plots as plotting
from fvsolver.io.case import Case


def to_the_boundaries(case: Case, sol, grid, fields):
    """Cell-centre fields extended to the base, the surface and the contact lines (for the
    figure): no slip and p = 0 at the contact lines and on the surface, u, v, w = 0 and p
    extrapolated on the base, u, v, w extrapolated to the surface."""
    st = sol.state
    ch = case.channel
    y = np.concatenate([[st["yl"]], grid.y, [st["yr"]]])
    b = np.concatenate([[ch.b(st["yl"])], grid.b, [ch.b(st["yr"])]])
    s = np.concatenate([[b[0]], grid.s, [b[-1]]])
    sigma = np.concatenate([[0.0], grid.sigma, [1.0]])
    out = {}
    for k, f in fields.items():
        top = 1.5 * f[-1] - 0.5 * f[-2]
        base = 1.5 * f[0] - 0.5 * f[1] if k == "p" else np.zeros_like(f[0])
        if k == "p":
            top = np.zeros_like(f[-1])
        g = np.vstack([base, f, top])
        out[k] = np.hstack([np.zeros((g.shape[0], 1)), g, np.zeros((g.shape[0], 1))])
    z = b[None, :] + sigma[:, None] * (s - b)[None, :]
    return y, z, b, s, out


def figure6(case: Case, sol, grid, fields, path: Path) -> Path:
    """Write figure 6 (:func:`fvsolver.figures.plots.figure_full_vs_asymptotic`) to ``path``."""
    a = sol.asymptotic
    ag, af = a.fields_at(a.grid_at(np.linspace(a.y_left, a.y_right, 241),
                                   np.linspace(0.0, 1.0, 61)))
    title = case.title or case.directory.name
    full = to_the_boundaries(case, sol, grid, {k: fields[k] for k in ("u", "v", "w", "p")})
    # psi from the cell centres (zero on the base, the surface and the contact lines)
    psi = np.zeros_like(full[4]["u"])
    psi[1:-1, 1:-1] = plotting.streamfunction(grid.z, fields["v"])
    full[4]["psi"] = psi
    # the asymptotic psi is int v1 dz; the figure's psi is int v dz = eps * that, as the full's
    af = dict(af, psi=case.epsilon * af["psi"])
    return plotting.figure_full_vs_asymptotic(path, full, (ag.y, ag.z, ag.b, ag.s, af),
                                              case.epsilon, title)
