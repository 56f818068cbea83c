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


def memory_problem(ny: int, nsigma: int, full: bool) -> str | None:
    """Why the grid cannot run on this machine (a message), or None."""
    need = full_memory_bytes(ny, nsigma) if full else asymptotic_memory_bytes(ny, nsigma)
    if full:
        need = max(need, asymptotic_memory_bytes(ny, nsigma))
    have = available_memory_bytes()
    if have is None or need <= have:
        return None
    what = "the full solver" if full else "the asymptotic fields"
    return (f"grid.ny = {ny}, grid.nsigma = {nsigma}: {what} would need about "
            f"{_gb(need)} of memory (estimate), more than the {_gb(have)} available on this "
            "machine; allowed: a coarser grid (each halving of ny and nsigma divides the "
            "full solver's memory by about 6.5)")


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB" if b >= 1e9 else f"{b / 1e6:.0f} MB"
