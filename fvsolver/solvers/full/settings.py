"""How the full solver drives a problem to its steady state: one frozen settings object
(:class:`SolverSettings`, defined in :mod:`fvsolver.options` so that the case reader builds it
without importing a solver)."""

from fvsolver.options import LINEAR_SOLVERS, SolverSettings

__all__ = ["LINEAR_SOLVERS", "SolverSettings"]
