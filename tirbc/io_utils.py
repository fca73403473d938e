"""Small I/O helpers: output folders checked up front, files written whole (temp file + rename)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def ensure_writable_dir(path) -> Path:
    """Create ``path`` if needed and check that files can be written there; returns it as an
    absolute path (what a subprocess started in another folder must be given).

    Raises:
        ValueError: the folder cannot be created or written, with the path and the reason.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{str(path)!r} is a file, not a folder; name a folder (new or existing)")
    blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise ValueError(f"{str(blocking)!r} is a file, so no folder can be made inside it")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as err:
        raise ValueError(
            f"output folder {str(path)!r} is not writable: {err.strerror or err}"
        ) from None
    return path.resolve()


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()
"""The process's umask, read once at import (setting it to read it is not thread-safe)."""


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_csv(path, rows: list[dict], fieldnames=None) -> None:
    """Write ``rows`` (dicts) as a CSV whole; columns ``fieldnames`` (default: the first row's
    keys), keys outside them left out."""
    import csv
    import io

    buffer = io.StringIO()
    keys = list(rows[0]) if fieldnames is None else list(fieldnames)
    writer = csv.DictWriter(buffer, fieldnames=keys, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def atomic_save_figure(fig, path, **kwargs) -> None:
    """Save a matplotlib figure whole: render to memory, then write atomically."""
    import io

    buffer = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buffer, format=fmt, dpi=kwargs.pop("dpi", 120), **kwargs)
    atomic_write_bytes(path, buffer.getvalue())
