"""One run per output folder: ``OUT/.fvsolver.lock`` names the run that writes there.

The lock file is created with ``O_CREAT | O_EXCL`` (atomic on local file systems and on
NFS v3 and later) and holds one JSON line: the owner's ``pid``, ``host``, the start time
of that process (``proc_start``, from ``/proc/PID/stat`` where there is one, so that a
recycled pid is recognised), the command and the time it started. A second run into the
same folder is refused (InputError, exit 2) naming the owner. A lock whose owner is gone
(same host, the pid not running or running another process) is stale: it is taken over
with a warning. A lock from another host cannot be checked and is refused; the message
says which file to remove if that run is gone. The lock is removed when the run ends,
whatever the outcome, only if it is still this process's.
"""

from __future__ import annotations

import json
import logging
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from fvsolver.errors import InputError

log = logging.getLogger(__name__)

LOCK_NAME = ".fvsolver.lock"


def process_start(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux), else None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) is in parentheses and may hold spaces: split after it
    fields = text.rsplit(")", 1)[-1].split()
    return fields[19] if len(fields) > 19 else None  # field 22 of the whole line


def owner_alive(owner: dict) -> bool | None:
    """Whether the lock's owner still runs: True, False, or None (another host: unknown)."""
    if owner.get("host") != socket.gethostname():
        return None
    try:
        pid = int(owner["pid"])
    except (KeyError, TypeError, ValueError):
        return False
    if pid == os.getpid():
        return owner.get("proc_start") == process_start(pid)
    if os.name != "posix":  # (os.kill(pid, 0) would end the process on Windows)
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user holds the pid
        pass
    started = owner.get("proc_start")
    now = process_start(pid)
    return not (started and now and started != now)  # the pid was recycled


def _describe(owner: dict) -> str:
    return (f"pid {owner.get('pid', '?')} on host {owner.get('host', '?')}, started "
            f"{owner.get('started', '?')}: {owner.get('command', '?')}")


def _read(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _create(path: Path, owner: dict) -> bool:
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(owner) + "\n")
    return True


@contextmanager
def output_lock(out: str | Path, command: str = "fvsolver") -> Iterator[Path]:
    """Hold ``OUT/.fvsolver.lock`` while the block runs (the folder is created)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    pid = os.getpid()
    owner = {"pid": pid, "host": socket.gethostname(), "proc_start": process_start(pid),
             "command": command,
             "started": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}
    for _ in range(3):
        if _create(path, owner):
            break
        other = _read(path)
        alive = owner_alive(other) if other else False
        if alive is None or alive:
            where = "another host's" if alive is None else "a running"
            raise InputError(
                f"this output folder is in use by {where} fvsolver run ({_describe(other)}); "
                f"allowed: another --out, or the same one once that run has ended (if it "
                f"is gone, remove {path})", file=str(out), key="--out")
        # stale: move it aside under a name of our own (atomic), then create ours
        aside = path.with_name(f"{LOCK_NAME}.stale.{pid}")
        try:
            os.replace(path, aside)
        except FileNotFoundError:  # another run took it over first: try again
            continue
        if _read(aside) != other:  # a new owner's lock, created since we read: restore it
            try:
                os.link(aside, path)
            except OSError:
                pass
            aside.unlink(missing_ok=True)
            continue
        aside.unlink(missing_ok=True)
        who = _describe(other) if other else "unreadable"
        log.warning(f"warning: took over the stale lock of {out} ({who}; that run is no "
                    "longer running)")
    else:
        raise InputError(f"could not take the lock {path}; allowed: one run at a time per "
                         "output folder", file=str(out), key="--out")
    try:
        yield path
    finally:
        if _read(path).get("pid") == pid:
            path.unlink(missing_ok=True)
