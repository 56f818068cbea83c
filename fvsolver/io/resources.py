"""What a run needs before it starts: memory estimates against what the machine has.

The full solver's memory is dominated by the sparse LU factors of the pseudo-time Jacobian
(SuperLU, COLAMD ordering). Their fill grows like N^1.35 in the number of unknowns
N = 4 nsigma ny - nsigma + 2; measured on the whole (asymmetric) domain of
cases/asymmetric-polynomial (`scripts/memory_calibration.py`):

| grid (ny x nsigma) | N | nnz(L + U) | peak RSS above the imports |
| --- | --- | --- | --- |
| 32 x 8 | 1018 | 2.74e5 | 5 MB |
| 64 x 16 | 4082 | 1.72e6 | 52 MB |
| 128 x 32 | 16354 | 1.04e7 | 291 MB |
| 256 x 64 | 65474 | 6.82e7 | 1827 MB |

i.e. about 27 bytes per LU entry (values, indices, SuperLU's work space, the Jacobian and
the Krylov vectors beside them). The estimate uses 32 bytes per entry of the fit
nnz = FILL_COEFF N^FILL_EXPONENT (exact at 256 x 64, slightly above the smaller grids),
plus the interpreter and its libraries.

With PARDISO (nested dissection) the factors grow almost linearly; measured peaks of whole
`fvsolver run` processes on 2026-12-15 (docs/performance.md), minus the interpreter:

| grid | domain | factorised unknowns | peak above the imports |
| --- | --- | --- | --- |
| 256 x 64 | half (reference) | 32737 | 704 MB |
| 512 x 128 | half (reference) | 131 000 | 2.69 GB |
| 1024 x 256 | half (reference) | 524 000 | 11.5 GB |
| 256 x 64 | whole (asymmetric polynomial) | 65474 | 1.69 GB |

The estimate PARDISO_BYTES_PER_UNKNOWN N (N / 65474)^0.1 is exact at the last row and 1.3-1.5x
above the others. A symmetric channel with an even ny factorises the half domain (N / 2).
"""

from __future__ import annotations

import os

from fvsolver.errors import InputError

FILL_EXPONENT = 1.35
FILL_COEFF = 6.82e7 / 65474**FILL_EXPONENT
BYTES_PER_ENTRY = 32.0
BASE_BYTES = 300e6  # Python, numpy, scipy, numba and the compiled kernels
#: bytes per cell of the asymptotic fields (about 30 double arrays on (sigma, y))
ASYMPTOTIC_BYTES_PER_CELL = 240.0


def full_unknowns(ny: int, nsigma: int) -> int:
    return 4 * nsigma * ny - nsigma + 2


def full_memory_bytes(ny: int, nsigma: int) -> float:
    """Estimated peak memory of the full solver on an (ny, nsigma) grid, in bytes."""
    n = full_unknowns(ny, nsigma)
    return BASE_BYTES + BYTES_PER_ENTRY * FILL_COEFF * float(n) ** FILL_EXPONENT


def asymptotic_memory_bytes(ny: int, nsigma: int) -> float:
    return BASE_BYTES + ASYMPTOTIC_BYTES_PER_CELL * float(ny) * float(nsigma)


def available_memory_bytes() -> float | None:
    """Memory this process may still use: MemAvailable (/proc/meminfo), else free physical
    pages (os.sysconf), capped by a cgroup limit when one is set; None when unknown."""
    avail = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = float(line.split()[1]) * 1024.0
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            avail = None
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path, encoding="ascii") as fh:
                text = fh.read().strip()
        except OSError:
            continue
        if text.isdigit():
            limit = float(text)
            try:
                cur = path.replace("memory.max", "memory.current").replace(
                    "limit_in_bytes", "usage_in_bytes")
                with open(cur, encoding="ascii") as fh:
                    limit -= float(fh.read().strip())
            except (OSError, ValueError):
                pass
            if limit < 2**60:
                avail = limit if avail is None else min(avail, limit)
        break
    return avail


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


#: PARDISO's bytes per factorised unknown at 65474 unknowns, and the slow growth beyond
PARDISO_BYTES_PER_UNKNOWN = 1.69e9 / 65474
PARDISO_GROWTH = 0.1
#: the Newton-multigrid's bytes per unknown of the whole domain (its half-domain residuals
#: and Jacobians are whole-domain ones): 1.65, 6.05 GB whole process at 512x128, 1024x256
#: (reference, half domain), 1.77 GB at 512x128 (asymmetric, whole; docs/performance.md)
MULTIGRID_BYTES_PER_UNKNOWN = 5.8e3


def full_memory_bytes_for(ny: int, nsigma: int, half: bool, pardiso: bool,
                          multigrid: bool = False) -> float:
    """The estimate for the domain and the back-end the solver will use: ``half`` (a
    symmetric channel, even ny), ``pardiso`` (the factorisation by PARDISO), ``multigrid``
    (the Newton-multigrid, O(N))."""
    if multigrid:
        return BASE_BYTES + MULTIGRID_BYTES_PER_UNKNOWN * full_unknowns(ny, nsigma)
    n = full_unknowns(ny, nsigma) / (2.0 if half else 1.0)
    if pardiso:
        return BASE_BYTES + PARDISO_BYTES_PER_UNKNOWN * n * (n / 65474.0) ** PARDISO_GROWTH
    return BASE_BYTES + BYTES_PER_ENTRY * FILL_COEFF * n ** FILL_EXPONENT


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
        # .driver.auto_linear): refused only when that does not fit either
        why = memory_problem(ny, nsigma, full, half=half, multigrid=True)
    if why:
        raise InputError(why, key="grid.ny")


def multigrid_coarsens(ny: int, half: bool) -> bool:
    """Whether the Newton-multigrid's grid of ny columns (its left half where ``half``)
    coarsens at least twice (fvsolver.solvers.full.newton_multigrid.coarsens)."""
    cols = ny // 2 if half else ny
    return ny % 4 == 0 and ny // 4 >= 4 and cols % 4 == 0


def lu_fits(ny: int, nsigma: int, half: bool) -> bool:
    """Whether the LU path's estimated peak memory (PARDISO where it is installed and the
    matrix is large) fits in the memory available now (True when that is unknown)."""
    import importlib.util

    from fvsolver.options import AUTO_PARDISO_MIN_SIZE

    rows = full_unknowns(ny, nsigma) / (2 if half else 1)
    pardiso = rows >= AUTO_PARDISO_MIN_SIZE and importlib.util.find_spec("pypardiso") is not None
    have = available_memory_bytes()
    return have is None or full_memory_bytes_for(ny, nsigma, half, pardiso) <= have
