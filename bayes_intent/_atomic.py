"""Crash-safe file replacement: unique temporary file, fsync, rename; a folder commit lock.

A reader of a file replaced with `atomic_write` sees the old content or the new, never a
part, and concurrent writers never share a temporary name. `commit_lock` serializes short
read-modify-replace steps of writers in one folder (advisory ``flock``; readers never
take it).
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_write", "commit_lock", "fsync_dir", "unlink_quietly"]


def fsync_dir(folder: Path) -> None:
    """Make renames in ``folder`` durable where the OS can open folders (not Windows)."""
    flags = getattr(os, "O_DIRECTORY", None)
    if flags is None:
        return
    fd = os.open(folder, os.O_RDONLY | flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def commit_lock(folder: Path) -> Iterator[None]:
    """Serialize the commit step of saves into one folder (advisory; POSIX only).

    Readers never take it. Without it two saves racing between reading the old header and
    replacing it would each remove the same superseded array file and leave the other's
    behind; with it every superseded file is removed by the save that replaced it.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no flock; leftovers are swept by age instead
        yield
        return
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def unlink_quietly(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def atomic_write(path: str | os.PathLike[str], data: bytes) -> Path:
    """Replace ``path`` by ``data`` atomically: unique temporary file, fsync, rename.

    Readers see the old content or the new, never a part. The temporary file
    ``.<name>.<random>.tmp`` lives in the same folder and is removed on any error.

    Parameters
    ----------
    path : str or path-like
        Target file; its folder must exist.
    data : bytes
        The whole new content.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> atomic_write("notes.txt", b"hello")  # doctest: +SKIP
    """
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    fd = os.open(tmp, flags, 0o666)
    try:
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        unlink_quietly(tmp)
        raise
    return target
