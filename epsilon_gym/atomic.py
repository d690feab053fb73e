"""The one atomic writer: outputs appear complete or not at all, and survive a power cut.

A file or directory is built under a temporary name in its destination's folder, fsynced,
renamed into place, and the folder is fsynced. ``append_line`` is the durable append of
append-only logs. Imports nothing from the package.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # some file systems cannot fsync a directory
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_tree(path: Path) -> None:
    """fsync a file, or every file and folder under a directory."""
    if path.is_dir():
        for root, _, files in os.walk(path):
            for name in files:
                _fsync_file(Path(root) / name)
            _fsync_dir(Path(root))
    elif path.exists():
        _fsync_file(path)


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def temp_path(path: str | os.PathLike) -> Path:
    """A fresh hidden name next to ``path`` that keeps its suffix (``.x.zip`` for ``x.zip``)."""
    path = Path(path)
    return path.with_name(f".{path.stem}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def move_into_place(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """fsync ``src`` (a file or a directory tree), rename it to ``dst`` (replacing a file there)
    and fsync ``dst``'s folder. Both must be on one file system."""
    src, dst = Path(src), Path(dst)
    _fsync_tree(src)
    os.replace(src, dst)
    _fsync_dir(dst.parent)
    return dst


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` (nothing is created there); whatever the body
    writes at it (a file or a directory) is moved into place on success and removed on
    failure. The parent folder is created if missing."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"nothing was written at {tmp} for {path}")
        move_into_place(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode())


def write_json(path: str | os.PathLike, data: Any, **dumps_kwargs: Any) -> Path:
    """Write ``json.dumps(data, **dumps_kwargs)`` plus a newline to ``path`` atomically."""
    return write_text(path, json.dumps(data, **dumps_kwargs) + "\n")


def writable_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` as a writable folder, created if missing; ``ValueError`` naming ``option`` and
    saying why not (a file there, cannot be created, not writable)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {path} is a file; give a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{option} {path} cannot be created: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path} is not writable; choose another folder")
    return path


def append_line(file: IO[str], line: str) -> None:
    """Append ``line`` (a newline is added) to the open text ``file``, then flush and fsync."""
    file.write(line + "\n")
    file.flush()
    os.fsync(file.fileno())
