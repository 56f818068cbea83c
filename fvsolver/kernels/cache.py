"""Whether the full solver's kernels still need compiling (the first run after an install or
an upgrade), so that the run can say so before numba's silent seconds."""

from __future__ import annotations

import os


def needs_compiling() -> bool:
    """True when a main kernel of the full solver has neither been compiled in this process
    nor a numba cache index on disk (``cache=True`` writes one beside the module, or in
    ``NUMBA_CACHE_DIR``). Unknown (numba's cache layout changed): False."""
    from fvsolver.kernels import assemble, full

    try:
        for kernel in (full.residual_into, full.lattice_stress, assemble.assemble_csc):
            if kernel.signatures:
                continue
            if not os.path.exists(kernel._cache._cache_file._index_path):
                return True
    except AttributeError:
        return False
    return False
