"""The full solver's memory: estimates for a grid, and what the machine has (used by the
`check` and `run` refusal, :mod:`fvsolver.io.resources`, and by ``linear = "auto"``).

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
