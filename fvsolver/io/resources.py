"""What a run needs before it starts: the full solver's memory estimate
(:mod:`fvsolver.solvers.memory`, with its calibration) against what the machine has, and the
refusal of a grid that does not fit."""

from __future__ import annotations

from fvsolver.errors import InputError
from fvsolver.solvers.memory import (  # noqa: F401 (the estimates, re-exported)
    ASYMPTOTIC_BYTES_PER_CELL,
    BASE_BYTES,
    BYTES_PER_ENTRY,
    FILL_COEFF,
    FILL_EXPONENT,
    MULTIGRID_BYTES_PER_UNKNOWN,
    PARDISO_BYTES_PER_UNKNOWN,
    PARDISO_GROWTH,
    asymptotic_memory_bytes,
    available_memory_bytes,
    full_memory_bytes,
    full_memory_bytes_for,
    full_unknowns,
    lu_fits,
    multigrid_coarsens,
)


def memory_problem(ny: int, nsigma: int, full: bool, half: bool = False,
                   pardiso: bool = False, multigrid: bool = False) -> str | None:
    """Why the grid cannot run on this machine (a message), or None; ``half``, ``pardiso``
    and ``multigrid`` as in :func:`full_memory_bytes_for`."""
    need = (full_memory_bytes_for(ny, nsigma, half, pardiso, multigrid) if full
            else asymptotic_memory_bytes(ny, nsigma))
    if full:
        need = max(need, asymptotic_memory_bytes(ny, nsigma))
    have = available_memory_bytes()
    if have is None or need <= have:
        return None
    what = "the full solver" if full else "the asymptotic fields"
    return (f"grid.ny = {ny}, grid.nsigma = {nsigma}: {what} would need about "
            f"{_gb(need)} of memory (estimate), more than the {_gb(have)} available on this "
            "machine; allowed: a coarser grid (each halving of ny and nsigma divides the "
            "full solver's memory by about 4 with PARDISO or the multigrid, 6.5 with SuperLU)")


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB" if b >= 1e9 else f"{b / 1e6:.0f} MB"


def refuse_oversized(ny: int, nsigma: int, *, full: bool, transient: bool, linear: str,
                     symmetric: bool) -> None:
    """Refuse (InputError on ``grid.ny``) a grid whose estimated memory exceeds what this
    machine has, before solving, for the domain and the factorisation the solver will use:
    ``full`` for the full solver (else the asymptotic fields), ``transient`` for the physical-
    time solver (the whole domain, a direct solver), ``linear`` the linear solver the method
    uses (the [solver] linear key, or the method's own: "projection", "newton-multigrid")."""
    # the half domain where the solver takes it (a symmetric channel, even ny, a direct solver)
    from fvsolver.options import WHOLE_DOMAIN_LINEAR

    half = ny % 2 == 0 and linear not in WHOLE_DOMAIN_LINEAR and symmetric and not transient
    pardiso = False
    rows = full_unknowns(ny, nsigma) / (2 if half else 1)
    if full and linear in ("auto", "pardiso"):
        import importlib.util

        from fvsolver.options import AUTO_PARDISO_MIN_SIZE

        # installed (whether MKL loads is known only to the solver): the larger estimate
        pardiso = rows >= AUTO_PARDISO_MIN_SIZE and importlib.util.find_spec(
            "pypardiso") is not None
    why = memory_problem(ny, nsigma, full, half=half, pardiso=pardiso,
                         multigrid=full and linear == "newton-multigrid")
    if why and full and linear == "auto" and not transient and multigrid_coarsens(ny, half):
        # auto takes the Newton-multigrid where the LU does not fit (fvsolver.solvers.full
        # .newton_multigrid.auto_linear): refused only when that does not fit either
        why = memory_problem(ny, nsigma, full, half=half, multigrid=True)
    if why:
        raise InputError(why, key="grid.ny")
