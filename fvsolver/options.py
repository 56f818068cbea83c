"""Plain option objects shared by the case reader and the solvers, below both (so that
:mod:`fvsolver.io.case` builds the solver's settings without importing a solver): the full
solver's :class:`SolverSettings` and the size from which ``linear = "auto"`` takes PARDISO."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fvsolver.errors import InputError

#: ``linear = "auto"`` takes SuperLU below this many rows (docs/linear-backends.md)
AUTO_PARDISO_MIN_SIZE = 6000
#: the linear solvers of the implicit steps
LINEAR_SOLVERS = ("auto", "superlu", "pardiso", "multigrid", "projection", "newton-multigrid")
#: the back-ends that solve the whole domain (no mirror half): the column multigrid and the
#: pressure-correction sweep
WHOLE_DOMAIN_LINEAR = ("multigrid", "projection")


@dataclass(frozen=True)
class SolverSettings:
    """The full solver's options (not the physics: channel, laws, angle, eps, Fr, grid).

    ``tol``: max |R| at the steady state; ``max_iter``: tries (accepted and rejected
    pseudo-time steps) per solve; ``delta``: the regularisation of |D| in the stress;
    ``control``: "flux" (the flux constraint (3.32)) or "area" (a fixed cross-section
    ``area``); ``dtau0``: the first pseudo-time step; ``sequence``: solve coarser grids first;
    ``krylov``: GMRES on the Jacobian action, preconditioned by the last LU, between fresh
    Jacobians; ``symmetry``: solve the left half of a symmetric problem (None: whenever the
    channel is symmetric and ny even); ``ladder``: the regularisation ladder (None: when static
    zones are expected); ``continuation``: natural continuation from an easy point when a
    direct solve fails; ``arclength``: a natural continuation that stalls on the final grid
    goes on by pseudo-arclength continuation (round turning points, or a statement of where the
    branch folds); ``linear``: how each implicit step is solved: a sparse LU by a back-end of
    :mod:`fvsolver.solvers.direct` ("auto": SuperLU below AUTO_PARDISO_MIN_SIZE unknowns,
    PARDISO where the optional pypardiso is installed, else SuperLU, and the Newton-multigrid
    where the LU's estimated memory does not fit; "superlu"; "pardiso"), or "multigrid" (GMRES
    preconditioned by a column-block multigrid, :mod:`fvsolver.solvers.full.column_multigrid`;
    the whole domain),
    "projection" (``[solver] method = "projection"``: GMRES preconditioned by the
    pressure-correction sweep, :mod:`fvsolver.solvers.full.projection`; the whole domain), or
    "newton-multigrid" (``[solver] method = "multigrid"``: GMRES preconditioned by a cycle over
    rediscretised coarse grids, :mod:`fvsolver.solvers.full.newton_multigrid`; the half domain
    where symmetric); ``clustering``:
    the strength of the columns' clustering toward the contact lines on every grid of the
    sequence (:mod:`fvsolver.model.columns`; 0 uniform).
    """

    tol: float = 1e-8
    max_iter: int = 100
    delta: float = 1e-6
    control: str = "flux"
    area: float | None = None
    dtau0: float = 1.0
    sequence: bool = True
    krylov: bool = True
    symmetry: bool | None = None
    ladder: bool | None = None
    continuation: bool = True
    arclength: bool = True
    linear: str = "auto"
    clustering: float = 0.0

    def __post_init__(self):
        if self.control not in ("flux", "area"):
            raise InputError(f"control {self.control!r}; allowed: 'flux', 'area'",
                             key="solver.control")
        if self.linear not in LINEAR_SOLVERS:
            raise InputError(f"linear solver {self.linear!r}; allowed: "
                             f"{', '.join(LINEAR_SOLVERS)}", key="solver.linear")
        if not (self.tol > 0 and self.max_iter >= 1 and self.dtau0 > 0 and self.delta >= 0):
            raise InputError(f"solver settings out of range: tol {self.tol!r} (> 0), max_iter "
                             f"{self.max_iter!r} (>= 1), dtau0 {self.dtau0!r} (> 0), delta "
                             f"{self.delta!r} (>= 0)", key="solver")

    def replace(self, **changes) -> SolverSettings:
        """A copy with ``changes``; an unknown name is an error that lists the allowed ones."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise TypeError(f"unknown solver setting(s) {unknown}; allowed: {sorted(names)}")
        return dataclasses.replace(self, **changes) if changes else self
