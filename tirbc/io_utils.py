"""Small I/O helpers: output folders checked up front, files written whole (temp file + rename)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def ensure_writable_dir(path) -> Path:
    """Create ``path`` if needed and check that files can be written there.

    Raises:
        ValueError: the folder cannot be created or written, with the path and the reason.
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as err:
        raise ValueError(
            f"output folder {str(path)!r} is not writable: {err.strerror or err}"
        ) from None
    return path


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_save_figure(fig, path, **kwargs) -> None:
    """Save a matplotlib figure whole: render to memory, then write atomically."""
    import io

    buffer = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buffer, format=fmt, dpi=kwargs.pop("dpi", 120), **kwargs)
    atomic_write_bytes(path, buffer.getvalue())
