"""Atomic file output and provenance: every output is written whole or not at all, and records the
versions, parameters and inputs that produced it."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import tempfile
from collections.abc import Callable
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise write_error(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise write_error(path, exc) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    log.debug("wrote %s (%d bytes)", path, len(data))
    return path


def write_error(path: str | Path, exc: OSError):
    """A `RetargetError` for a file that could not be written (a read-only or full folder): what the system said,
    and that the file as it was before, and every file written before it, are kept."""
    from retarget.errors import RetargetError

    return RetargetError(f"cannot write the file: {exc.strerror or exc}", file=path,
                         fix="give a writable output folder with free space; this file as it was before and the "
                             "files written before it are kept")


def derived_file(kind: str, source: bytes, suffix: str, derive: Callable[[bytes], bytes]) -> Path:
    """The file `derive(source)` (a URDF stripped for Pinocchio, a mesh converted for MuJoCo), written once per
    `source` content into the user's cache folder (`XDG_CACHE_HOME` or ~/.cache, then retarget/`kind`/, named by the
    source's SHA-256 and `suffix`)."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "retarget" / kind
    path = cache / f"{hashlib.sha256(source).hexdigest()[:24]}{suffix}"
    if not path.is_file():
        write_bytes_atomic(path, derive(source))
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | Path, obj: Any, indent: int | None = 1) -> Path:
    return write_text_atomic(path, json.dumps(obj, indent=indent, default=_default) + "\n")


def read_json(path: str | Path, what: str = "file", error=None):
    """Parse a JSON file (`retarget.validate.read_json_file`: bounded size and nesting, NaN refused); a missing
    file or invalid JSON raises `error` (default `RetargetError`) naming the file and the line and column."""
    from retarget.validate import read_json_file

    return read_json_file(path, what=what, error=error)


def versioned_object(d: Any, fmt: str, what: str, made_by: str, required: tuple[str, ...],
                     file: str | Path | None = None) -> dict:
    """`d` if it is a JSON object of format `fmt` holding every `required` field, else a `RetargetError` naming the
    file and the field ("not a <what> file" with how such a file is made, or the missing field)."""
    from retarget.errors import RetargetError

    if not isinstance(d, dict) or d.get("format") != fmt:
        raise RetargetError(f"not a {what} file", file=file, where="format",
                            fix=f'a {what} file has "format": "{fmt}" (made by {made_by})')
    for key in required:
        if key not in d:
            raise RetargetError(f"missing field {key!r}", file=file, where=key)
    return d


def shipped_dir(name: str) -> Path:
    """The folder of shipped data `name` ("robots" or "mocap"): inside the installed package (a wheel puts the
    repository's robots/ and mocap_data/ at retarget/data/), or at the top of a source checkout."""
    from importlib import resources

    installed = Path(str(resources.files("retarget"))) / "data" / name
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parent.parent / {"robots": "robots", "mocap": "mocap_data"}[name]


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    from retarget import __version__  # the running code's own: an editable install's metadata keeps the version
    # it was installed at (provenance read 0.2.0 from a checkout at 0.3.0)

    out = {"python": platform.python_version(), "retarget": __version__}
    for pkg in ("numpy", "scipy", "mujoco", "pin", "placo", "pin-pink", "opencv-python-headless"):
        out[pkg] = _version(pkg)
    return tuple(out.items())


def versions() -> dict[str, str]:
    """Versions of Python and of the packages whose behaviour shapes the numbers (read once)."""
    return dict(_versions())


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "not installed"


def provenance(inputs: dict[str, str | Path] | None = None, **parameters: Any) -> dict[str, Any]:
    """A provenance record: versions, parameters, and each input file with its SHA-256."""
    files = {}
    for key, p in (inputs or {}).items():
        p = Path(p)
        files[key] = {"path": str(p), "sha256": file_sha256(p) if p.is_file() else None}
    return {"versions": versions(), "parameters": parameters, "inputs": files}
