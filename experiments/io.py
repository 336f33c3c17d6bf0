"""Files: atomic, strict-JSON writing, and output paths checked before any work is done.

A stopped run never leaves a half-written file behind (a temporary file in the same folder and an
atomic rename), files get the usual permissions for the user's umask (``mkstemp`` alone would
make them 0600), JSON is written strictly (a NaN is an error, not an invalid file), and every
command checks where it will write before it computes anything, so a bad path never costs the
work.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` via a temporary file in the same folder and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Strict JSON (``allow_nan=False``): a non-finite number raises instead of writing NaN."""
    write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def read_json(path: str | os.PathLike, what: str = "file") -> Any:
    """Parse a JSON file; raise ValueError naming the file when it is missing or damaged."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {path} is a folder, not a file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{what} {path} cannot be read: {err}") from None
    try:
        return json.loads(text, parse_constant=_no_constant)
    except (json.JSONDecodeError, ValueError) as err:
        raise ValueError(f"{what} {path} is not valid JSON: {err}") from None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _writable_folder(folder: Path, flag: str) -> None:
    """Raise unless `folder` (or its nearest existing parent) is a writable folder."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{flag} {folder}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {folder}: {probe} is not writable")


def check_output_file(path: str | None, flag: str) -> None:
    """Check, before any work, that `path` can be written as a file (None: nothing to write)."""
    if path is None:
        return
    if not str(path).strip():
        raise ValueError(f"{flag} is empty: give a file name")
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path} is a folder; give a file name")
    _writable_folder(p.parent if str(p.parent) else Path("."), flag)
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{flag} {path} is not writable")


def check_output_folder(path: str, flag: str) -> Path:
    """Check, before any work, that `path` is or can become a writable folder."""
    if not str(path).strip():
        raise ValueError(f"{flag} is empty: give a folder name")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag} {path} is a file, not a folder")
    _writable_folder(p, flag)
    return p


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on, for the results files."""
    import platform
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in ("cosyne-jax", "jax", "jaxlib", "numpy", "optax", "chex"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
