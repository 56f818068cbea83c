"""numba's disk cache, keyed by the sources of every kernel (no stale kernels).

numba's ``cache=True`` keys a compiled function on its own file only: a kernel that calls a
function of another module (the stress kernel calls the laws) is served from the cache after
that module changed, with the old code inlined. Here the cache folder itself is named by a
hash of every source a kernel can depend on, so any edit of them gives a new, empty folder
and the kernels compile afresh on the next run; an unchanged tree finds its folder warm.

The hashed sources (:func:`kernel_sources`): every package module that imports numba, every
module of :mod:`fvsolver.kernels` and :mod:`fvsolver.laws`, and the files of laws registered
from outside the package (by name and content, not path). Such laws register before the
kernels are built: :func:`install` loads the plugins, then freezes the law registry.
``tests/test_architecture.py`` checks that kernels use only names from hashed modules.

The folder: ``$NUMBA_CACHE_DIR/fvsolver-<hash>`` when the user set ``NUMBA_CACHE_DIR``,
else ``fvsolver/__pycache__/numba-<hash>`` (next to the sources, as numba's own default),
else, where the package is read-only, ``$XDG_CACHE_HOME/fvsolver/numba-<hash>``. The
``KEEP`` most recently used sibling folders are kept, older ones removed. The folder is set
in ``numba.config.CACHE_DIR`` when :mod:`fvsolver.kernels` is first imported, before any
kernel is decorated (numba picks the cache location at decoration), and stays set for the
process.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
#: sub-packages hashed whole (the kernels and the laws they are compiled against)
HASHED_PACKAGES = ("kernels", "laws")
_STATE: dict[str, str] = {}


def _uses_numba(text: str) -> bool:
    return "from numba" in text or "import numba" in text


def kernel_sources() -> list[Path]:
    """The files whose content keys the cache: the package's (in a fixed order), then the
    files of laws registered from outside the package (in registration order)."""
    from fvsolver.laws import REGISTRY

    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).parts
        if "__pycache__" in rel:
            continue  # the cache itself (the written law dispatch)
        if rel[0] in HASHED_PACKAGES or _uses_numba(path.read_text(encoding="utf-8")):
            out.append(path)
    for law in REGISTRY.values():
        path = law.source_file()
        if PACKAGE not in path.parents and path not in out:
            out.append(path)
    return out


def source_hash() -> str:
    """sha256 over the hashed files' paths (relative) and contents, and numba's version."""
    import numba

    h = hashlib.sha256(f"numba {numba.__version__} python {sys.version}".encode())
    for path in kernel_sources():
        name = (path.relative_to(PACKAGE).as_posix() if PACKAGE in path.parents
                else path.name)
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_folder(digest: str) -> Path:
    """Where the kernels of sources with hash ``digest`` are cached (see the module text)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return Path(user) / f"fvsolver-{digest}"
    local = PACKAGE / "__pycache__" / f"numba-{digest}"
    if _writable(local.parent):
        return local
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "fvsolver" / f"numba-{digest}"


#: the folders of this many recent source trees are kept (switching branches stays warm)
KEEP = 4


def _prune(folder: Path) -> None:
    """Remove all but the KEEP most recently used sibling folders (best effort: another
    process may hold one)."""
    prefix = folder.name.rsplit("-", 1)[0] + "-"
    try:
        os.utime(folder)
        siblings = sorted((p for p in folder.parent.iterdir()
                           if p.is_dir() and p.name.startswith(prefix)),
                          key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for p in siblings[KEEP:]:
        if p != folder:
            shutil.rmtree(p, ignore_errors=True)


def install() -> Path:
    """Point numba's cache at the folder of the current sources (once per process)."""
    if "folder" in _STATE:
        return Path(_STATE["folder"])
    from numba.core import config

    from fvsolver.errors import InputError
    from fvsolver.laws import freeze, load_plugins

    try:
        load_plugins()
    except InputError:  # kept in plugin_error(): the command line and load_case say it
        pass
    freeze()
    folder = cache_folder(source_hash())
    folder.mkdir(parents=True, exist_ok=True)
    _prune(folder)
    config.CACHE_DIR = str(folder)
    _STATE["folder"] = str(folder)
    return folder


def needs_compiling() -> bool:
    """True when a main kernel of the full solver has neither been compiled in this process
    nor a numba cache index on disk (in the hashed folder above), so that a run can say so
    before numba's silent seconds. Unknown (numba's cache layout changed): False."""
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
