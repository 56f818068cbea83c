"""Atomic file writes: write a temporary file beside the target, then rename it.

A crash (or an exception) never leaves a half-written output, and an existing file is
replaced only by a complete one. On the error path too: a write that fails (a full disk,
a quota, a file-size limit, a read-only or vanished folder) removes its temporary file,
leaves the target as it was, and raises :class:`fvsolver.errors.WriteError` naming the file
and the system's reason (exit code 3 on the command line).

A netCDF file whose write fails is built again in memory and written as bytes by Python
(:func:`write_netcdf`), so that the error names the system's reason (``No space left on
device (ENOSPC)``), not the HDF5 library's ``NetCDF: HDF error``.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from fvsolver.errors import WriteError


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    An OSError of the block or of the rename becomes a WriteError for ``path``; the
    temporary file is removed in every case (other exceptions pass through unchanged).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(path, exc) from exc
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise WriteError(path, exc) from exc
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:  # the folder vanished or turned read-only: nothing left to clean
            pass


def atomic_write(path: str | Path, writer, binary: bool = False) -> Path:
    """Open a temporary file, call ``writer(fh)``, then rename it onto ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if binary:
            with tmp.open("wb") as fh:
                writer(fh)
        else:
            with tmp.open("w", encoding="utf-8", newline="") as fh:
                writer(fh)
    return path


def write_netcdf(path: str | Path, fill: Callable) -> Path:
    """Write a NETCDF4 file atomically, ``fill(ds)`` creating its contents.

    netCDF4 writes the temporary file; when that fails (the HDF5 library reports only
    ``NetCDF: HDF error``), the same contents are built in memory and written as bytes by
    Python, which either raises the system's error (``No space left on device``, a quota, a
    file-size limit), then a WriteError, or completes the file (a transient failure).
    """
    import netCDF4

    with atomic_path(path) as tmp:
        try:
            with netCDF4.Dataset(tmp, "w", format="NETCDF4") as ds:
                fill(ds)
        except (RuntimeError, OSError):
            image = netcdf_image(fill)
            with tmp.open("wb") as fh:  # raises the system's reason, if there is one
                fh.write(image)
    return Path(path)


def netcdf_image(fill: Callable) -> memoryview:
    """The bytes of the NETCDF4 file ``fill(ds)`` makes, built in memory (the variables'
    creation order is not kept there: readers list them alphabetically)."""
    import netCDF4

    ds = netCDF4.Dataset("image.nc", "w", format="NETCDF4", memory=1 << 16)
    try:
        fill(ds)
    except BaseException:
        ds.close()
        raise
    return hdf5_image(ds.close())


def hdf5_image(buf) -> memoryview:
    """An HDF5 file image cut at the end-of-file address its superblock records.

    HDF5's in-memory driver grows its image in blocks of 64 KiB; the superblock holds the
    file's true length (the end-of-file address), which is what a file written directly to
    disk has. Superblock versions 0 and 1 keep it after the base and free-space addresses,
    versions 2 and 3 after the base and extension addresses. An image that does not parse
    is returned whole (still a valid file, only longer).
    """
    view = memoryview(buf)
    if bytes(view[:8]) != b"\x89HDF\r\n\x1a\n" or len(view) < 16:
        return view
    version = view[8]
    if version in (0, 1):
        size = view[13]  # size of offsets
        start = 24 + (4 if version == 1 else 0)
        at = start + 2 * size  # base address, free-space info address, then end of file
    elif version in (2, 3):
        size = view[9]
        at = 12 + 2 * size  # base address, superblock-extension address, then end of file
    else:
        return view
    fmt = {4: "<I", 8: "<Q"}.get(size)
    if fmt is None or len(view) < at + size:
        return view
    end = struct.unpack_from(fmt, view, at)[0]
    return view[:end] if 0 < end <= len(view) else view
