"""Issue 21, faults: a full disk, a busy output folder, `check` that refuses what `run`
refuses, and a byte-order mark in case.toml."""

import errno
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import netCDF4
import pytest

from fvsolver.errors import WriteError
from fvsolver.front.cli import main
from fvsolver.front.logs import log_file
from fvsolver.io import lock as outlock
from fvsolver.io import netcdf
from fvsolver.io.atomic import atomic_write, hdf5_image, netcdf_image

from .test_cli import GOOD, make_case
from .test_faults import FULL

ROOT = Path(__file__).resolve().parents[1]


def _failing(real, name: str, after: int = 0, code: int = errno.ENOSPC):
    """``real`` (a write_netcdf) that fails for the file ``name`` after its first ``after``
    writes, midway: the variables are written, then OSError(code) before the file is
    closed (as a full disk fails a write)."""
    calls = {"n": 0}

    def write(path, fill):
        if Path(path).name != name:
            return real(path, fill)
        calls["n"] += 1
        if calls["n"] <= after:
            return real(path, fill)

        def half_then_fail(ds):
            fill(ds)
            raise OSError(code, os.strerror(code))

        return real(path, half_then_fail)

    return write, calls


def _one_error_line(err: str) -> str:
    assert "Traceback" not in err and "Logging error" not in err, err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1, err
    return lines[0]


def _readable(path: Path) -> dict:
    with netCDF4.Dataset(path) as ds:
        return {k: ds.getncattr(k) for k in ds.ncattrs()}


def _no_temporary_files(out: Path):
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_full_disk_at_the_solution_exits_3_and_keeps_every_earlier_file(tmp_path, capsys,
                                                                         monkeypatch):
    d = make_case(tmp_path, FULL)
    out = d / "output"
    write, calls = _failing(netcdf.write_netcdf, "solution.nc")
    monkeypatch.setattr(netcdf, "write_netcdf", write)
    assert main(["run", str(d)]) == 3
    line = _one_error_line(capsys.readouterr().err)
    assert calls["n"] == 1
    assert f"could not write {out / 'solution.nc'}: No space left on device (ENOSPC)" in line
    assert "resume with --resume" in line
    assert not (out / "solution.nc").exists()
    _no_temporary_files(out)
    assert _readable(out / "asymptotic.nc")["Conventions"] == "CF-1.11"
    attrs = _readable(out / "restart.nc")
    assert attrs["stage"] == "final" and attrs["converged"] == 1  # the converged state
    assert (out / "case.resolved.toml").is_file()
    assert "No space left on device" in (out / "log.txt").read_text()


def test_a_full_disk_at_a_checkpoint_keeps_the_previous_one(tmp_path, capsys, monkeypatch):
    d = make_case(tmp_path, FULL)
    out = d / "output"
    write, calls = _failing(netcdf.write_netcdf, "restart.nc", after=2)
    monkeypatch.setattr(netcdf, "write_netcdf", write)  # (restart.nc: netcdf.write_fields)
    assert main(["run", str(d)]) == 3
    line = _one_error_line(capsys.readouterr().err)
    assert calls["n"] == 3
    assert "could not write" in line and "restart.nc: No space left on device" in line
    assert "holds the previous checkpoint" in line
    attrs = _readable(out / "restart.nc")  # the second checkpoint, whole
    assert attrs["converged"] == 0
    assert _readable(out / "asymptotic.nc")["title"] == "test case"
    assert attrs["stage"] == "coarse"  # (initial, coarse, then the final grid's first step)
    _no_temporary_files(out)
    monkeypatch.undo()  # space again: the run resumes from it
    assert main(["run", str(d), "--resume", "--quiet"]) == 0


@pytest.mark.parametrize("code, text", [(errno.EDQUOT, "EDQUOT"), (errno.EACCES, "EACCES"),
                                        (errno.EFBIG, "EFBIG")])
def test_every_write_reason_is_named(tmp_path, monkeypatch, code, text):
    path = tmp_path / "x.txt"
    path.write_text("old")

    def fail(fh):
        fh.write("new, half")
        raise OSError(code, os.strerror(code))

    with pytest.raises(WriteError, match=f"could not write .*x.txt: .*\\({text}\\)"):
        atomic_write(path, fail)
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["x.txt"]


def test_a_log_file_that_cannot_be_written_fails_the_block_without_a_logging_traceback(
        tmp_path, capsys):
    import logging

    class Full:
        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def flush(self):
            pass

        def close(self):
            pass

    with pytest.raises(WriteError, match="log.txt: No space left on device"):
        with log_file(tmp_path / "log.txt") as handler:
            handler.stream = Full()
            for _ in range(3):
                logging.getLogger("fvsolver.test").info("a message")
    assert "Logging error" not in capsys.readouterr().err


def _mount_tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    if os.geteuid() != 0:
        return False
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True)
    return done.returncode == 0


def test_a_real_full_disk_exits_3_with_one_line(tmp_path, capsys):
    """On a 150 KiB tmpfs (where mounting works: root): asymptotic.nc fits, the full
    solver's files do not all fit."""
    full = tmp_path / "full"
    if not _mount_tmpfs(full, "150k"):
        pytest.skip("cannot mount a tmpfs here (needs root); the monkeypatched tests cover it")
    try:
        d = make_case(tmp_path, FULL)
        assert main(["run", str(d), "--out", str(full / "x")]) == 3
        line = _one_error_line(capsys.readouterr().err)
        assert "No space left on device (ENOSPC)" in line
        _no_temporary_files(full / "x")
        for p in (full / "x").glob("*.nc"):  # every file there is whole
            assert _readable(p)["Conventions"] == "CF-1.11", p
        assert (full / "x" / "asymptotic.nc").is_file()
    finally:
        subprocess.run(["umount", "-l", str(full)], check=False)  # (lazy: HDF5 may
        # keep the file of a failed write open until the process ends)


def test_the_in_memory_image_is_cut_to_the_length_of_the_file_on_disk(tmp_path):
    import numpy as np

    def fill(ds):
        ds.createDimension("x", 1000)
        v = ds.createVariable("u", "f8", ("x",), zlib=True)
        v[:] = np.arange(1000.0)

    with netCDF4.Dataset(tmp_path / "disk.nc", "w", format="NETCDF4") as ds:
        fill(ds)
    image = netcdf_image(fill)
    assert len(image) == (tmp_path / "disk.nc").stat().st_size < 65536
    (tmp_path / "mem.nc").write_bytes(image)
    with netCDF4.Dataset(tmp_path / "mem.nc") as ds:
        assert ds["u"][999] == 999.0
    assert len(hdf5_image(b"not hdf5" * 10)) == 80  # not HDF5: left whole


# ---- one run per output folder ---------------------------------------------------------
ASYM = GOOD  # the asymptotic method: a run of a second


def _lock(out: Path, **owner):
    out.mkdir(parents=True, exist_ok=True)
    (out / outlock.LOCK_NAME).write_text(json.dumps(owner))


def test_an_output_folder_in_use_is_refused(tmp_path, capsys):
    d = make_case(tmp_path, ASYM)
    out = tmp_path / "out"
    with outlock.output_lock(out, "fvsolver run elsewhere"):  # this process holds it
        assert main(["run", str(d), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "in use by a running fvsolver run" in err and f"pid {os.getpid()}" in err
        assert "fvsolver run elsewhere" in err
        assert not (out / "log.txt").exists()  # nothing of the refused run written
    assert not (out / outlock.LOCK_NAME).exists()  # released at the end
    assert main(["run", str(d), "--out", str(out), "--quiet"]) == 0
    assert not (out / outlock.LOCK_NAME).exists()


def test_a_lock_of_another_live_process_and_of_another_host_is_refused(tmp_path, capsys):
    d = make_case(tmp_path, ASYM)
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        _lock(out, pid=child.pid, host=socket.gethostname(),
              proc_start=outlock.process_start(child.pid), command="fvsolver run other")
        assert main(["run", str(d), "--out", str(out)]) == 2
        assert f"pid {child.pid}" in capsys.readouterr().err
    finally:
        child.kill()
        child.wait()
    _lock(out, pid=1, host="another-host.example", command="fvsolver run there")
    assert main(["run", str(d), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "another host's" in err and f"remove {out / outlock.LOCK_NAME}" in err


def test_a_stale_lock_is_taken_over_with_a_warning(tmp_path, capsys):
    d = make_case(tmp_path, ASYM)
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # a pid that ran and is gone
    _lock(out, pid=child.pid, host=socket.gethostname(), command="fvsolver run dead")
    assert main(["run", str(d), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "took over the stale lock" in err and f"pid {child.pid}" in err
    assert not (out / outlock.LOCK_NAME).exists()
    # a pid that runs, but another process than the lock's owner (a recycled pid)
    _lock(out, pid=os.getppid(), host=socket.gethostname(), proc_start="1",
          command="fvsolver run long ago")
    if outlock.process_start(os.getppid()) is None:
        pytest.skip("no /proc: a recycled pid cannot be told apart here")
    assert main(["run", str(d), "--out", str(out)]) == 0
    assert "took over the stale lock" in capsys.readouterr().err


# ---- check refuses what run refuses (laws: tests/test_wellposed.py; memory: test_faults) ---
REFUSED = [
    ("cosine-overflow", "parabola-29deg",
     ['channel.shape="cosine"', "channel.wavelength=1.2"], "the cosine channel overflows"),
    ("polynomial-one-sided", "asymmetric-polynomial", ["channel.coefficients=[0, 0, 4, -9]"],
     "never reaches the fill level"),
]


@pytest.mark.parametrize("label, case, sets, fragment", REFUSED, ids=[r[0] for r in REFUSED])
def test_check_refuses_what_run_refuses_before_solving(tmp_path, capsys, label, case, sets,
                                                       fragment):
    args = [x for s in sets for x in ("--set", s)] + ["--set", "output.figures=false"]
    assert main(["check", str(ROOT / "cases" / case), *args]) == 2
    check_err = capsys.readouterr().err.strip().splitlines()[-1]
    assert fragment in check_err
    assert main(["run", str(ROOT / "cases" / case), *args, "--out", str(tmp_path / "o")]) == 2
    run_err = capsys.readouterr().err.strip().splitlines()[-1]
    assert run_err == check_err  # the same refusal, word for word
    assert not (tmp_path / "o" / "asymptotic.nc").exists()


def test_check_passing_means_run_starts(tmp_path, capsys):
    d = make_case(tmp_path, FULL)
    assert main(["check", str(d)]) == 0
    assert main(["run", str(d), "--quiet", "--set", "solver.max_iterations=1"]) == 3  # it ran
    assert "solver error: no steady state after 1 pseudo-time steps" in capsys.readouterr().err


# ---- a byte-order mark ---------------------------------------------------------------------
def test_a_utf8_bom_is_accepted_with_a_note_and_utf16_is_named(tmp_path, capsys):
    from fvsolver.io.case import load_case

    plain = make_case(tmp_path, GOOD, name="plain")
    bom = tmp_path / "bom"
    bom.mkdir()
    (bom / "case.toml").write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert main(["check", str(bom)]) == 0
    err = " ".join(capsys.readouterr().err.split())  # (a long note wraps on the terminal)
    assert "starts with a UTF-8 byte-order mark (BOM); it was ignored" in err
    assert load_case(bom).resolved == load_case(plain).resolved
    (bom / "case.toml").write_bytes(GOOD.encode("utf-16"))
    assert main(["check", str(bom)]) == 2
    assert "UTF-16 byte-order mark" in capsys.readouterr().err
