"""Reading measured profiles for ``fvsolver infer``: CSV columns ``y,s,b``, per-file
``# key = value`` parameters, checks with clear errors (exit code 2)."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fvsolver.errors import InputError
from fvsolver.inference.keys import FILE_KEYS, UNITS

# ---- parameters ---------------------------------------------------------------------------
#: Keys a profile may set in a ``# key = value`` comment line (they override the command line).
BUILTIN_DEFAULTS = {"gravity_m_s2": 9.81, "units": "m"}
OPTION = {k: "--" + k.replace("_", "-") for k in FILE_KEYS}

#: Minimum number of wetted points for the fits.
MIN_WETTED = 10
def _allowed(key: str) -> str:
    return {
        "theta_deg": "a number in (0, 90)",
        "flux_kg_s": "a number > 0",
        "grain_diameter_m": "a number > 0",
        "particle_density_kg_m3": "a number > 0",
        "volume_fraction": "a number in (0, 1]",
        "gravity_m_s2": "a number > 0",
        "units": "'m' or 'mm'",
    }[key]


def _valid(key: str, value) -> bool:
    if key == "units":
        return value in UNITS
    if not isinstance(value, float) or not math.isfinite(value):
        return False
    if key == "theta_deg":
        return 0.0 < value < 90.0
    if key == "volume_fraction":
        return 0.0 < value <= 1.0
    return value > 0.0


def resolve_parameters(path: str, header: dict[str, str], cli: dict) -> tuple[dict, dict]:
    """Merge per-file header values (win), command-line values, and built-in defaults.

    Returns ``(values, sources)``; ``sources[key]`` is ``"file"``, ``"command line"`` or
    ``"default"``. Raises :class:`InputError` naming the key if a value is missing or invalid.
    """
    values, sources = {}, {}
    for key in FILE_KEYS:
        if key in header:
            raw = header[key]
            if key == "units":
                value = raw.strip().strip("'\"")
            else:
                try:
                    value = float(raw)
                except ValueError:
                    value = None
            if value is None or not _valid(key, value):
                raise InputError(f"'# {key} = {raw}' in the file header is not allowed; "
                                 f"allowed: {_allowed(key)}", file=path, key=key)
            values[key], sources[key] = value, "file"
        elif cli.get(key) is not None:
            value = cli[key]
            if key != "units":
                value = float(value)
            if not _valid(key, value):
                raise InputError(f"{OPTION[key]} {cli[key]!r} is not allowed; allowed: "
                                 f"{_allowed(key)}", file=path, key=key)
            values[key], sources[key] = value, "command line"
        elif key in BUILTIN_DEFAULTS:
            values[key], sources[key] = BUILTIN_DEFAULTS[key], "default"
        else:
            raise InputError(
                f"missing: {key} ({_allowed(key)}) is given neither on the command line "
                f"({OPTION[key]}) nor in the file (a comment line '# {key} = ...')",
                file=path, key=key)
    return values, sources


# ---- reading ------------------------------------------------------------------------------
@dataclass
class Profile:
    """One measured run: y, s, b in metres (y increasing), with its parameters."""

    path: str
    y: np.ndarray
    s: np.ndarray
    b: np.ndarray
    params: dict
    sources: dict
    metadata: dict = field(default_factory=dict)
    reversed: bool = False

    @property
    def name(self) -> str:
        return Path(self.path).stem


def _parse_metadata(value: str):
    try:
        return int(value)
    except ValueError:
        pass
    try:
        return float(value)
    except ValueError:
        return value.strip()


def read_profile(path: str | Path, cli: dict | None = None) -> Profile:
    """Read a ``y,s,b`` CSV with ``#`` comments and ``# key = value`` header lines."""
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise InputError("no such file; allowed: a CSV file with columns y,s,b or a folder of "
                         "them", file=name)
    header: dict[str, str] = {}
    metadata: dict = {}
    rows: list[tuple[int, list[str]]] = []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot be read as UTF-8 text ({exc})", file=name) from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if "=" in body:
                key, value = (t.strip() for t in body.split("=", 1))
                if key in FILE_KEYS:
                    header[key] = value
                elif key.replace("_", "").replace("-", "").isalnum():
                    metadata[key] = _parse_metadata(value)
            continue
        rows.append((lineno, next(csv.reader([line]))))
    if not rows:
        raise InputError("has no header line and no data; allowed: a CSV with a header line "
                         "'y,s,b' and one row per point", file=name)
    head_line, head = rows[0]
    columns = [h.strip() for h in head]
    missing = [c for c in ("y", "s", "b") if c not in columns]
    if missing:
        raise InputError(
            f"missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"(header on line {head_line} is {','.join(columns)}); allowed: a header naming "
            "the columns y,s,b (any order, extra columns ignored)",
            file=name, key="column " + missing[0])
    idx = {c: columns.index(c) for c in ("y", "s", "b")}
    params, sources = resolve_parameters(name, header, cli or {})
    data = np.empty((len(rows) - 1, 3))
    for k, (lineno, row) in enumerate(rows[1:]):
        for j, col in enumerate(("y", "s", "b")):
            try:
                raw = row[idx[col]]
            except IndexError:
                raise InputError(f"line {lineno} has {len(row)} fields, so no value for column "
                                 f"'{col}'; allowed: {len(columns)} comma-separated numbers",
                                 file=name, key="column " + col) from None
            try:
                value = float(raw)
            except ValueError:
                raise InputError(f"line {lineno}: {raw.strip()!r} is not a number; allowed: "
                                 "finite numbers", file=name, key="column " + col) from None
            if not math.isfinite(value):
                raise InputError(f"line {lineno}: value {raw.strip()!r} (NaN or infinite); "
                                 "allowed: finite numbers", file=name, key="column " + col)
            data[k, j] = value
    lines = [ln for ln, _ in rows[1:]]
    if data.shape[0] < MIN_WETTED:
        raise InputError(f"only {data.shape[0]} data rows; allowed: at least {MIN_WETTED} "
                         "(and at least that many in the wetted region)", file=name)
    scale = UNITS[params["units"]]
    y, s, b = data[:, 0] * scale, data[:, 1] * scale, data[:, 2] * scale
    dy = np.diff(y)
    rev = False
    if np.all(dy < 0):
        y, s, b, rev = y[::-1], s[::-1], b[::-1], True
    elif not np.all(dy > 0):
        k = int(np.nonzero(dy <= 0)[0][0]) if dy[0] > 0 else int(np.nonzero(dy >= 0)[0][0])
        raise InputError(
            f"not monotonic: y = {data[k + 1, 0]:g} on line {lines[k + 1]} follows y = "
            f"{data[k, 0]:g} on line {lines[k]}; allowed: y strictly increasing (or strictly "
            "decreasing) down the file, no repeated values", file=name, key="column y")
    return Profile(name, y, s, b, params, sources, metadata, rev)


def collect_files(paths: list[str]) -> list[Path]:
    """Files as given, folders expanded to their ``*.csv`` files (sorted)."""
    out: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            found = sorted(q for q in path.glob("*.csv") if q.is_file())
            if not found:
                raise InputError("folder holds no *.csv files; allowed: CSV files with "
                                 "columns y,s,b", file=str(path))
            out.extend(found)
        elif path.is_file():
            out.append(path)
        else:
            raise InputError("no such file or folder", file=str(path))
    return out
