"""Files written whole, for every output directory (run, ramp stage, store point, jamming
study, report): the atomic write, checksums, a write probe, and the error of a failed write
(a full disk, an I/O error) that names the file."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
from collections.abc import Callable
from pathlib import Path

from shearjam.errors import ShearjamError

#: what to do about a write that failed with each errno (others: the generic remedy)
_REMEDIES = {
    errno.ENOSPC: "free space on that file system (or choose another directory)",
    errno.EDQUOT: "free space within your quota (or choose another directory)",
    errno.EFBIG: "choose a file system that takes larger files",
    errno.EIO: "check the device (an input/output error: a failing disk or a lost network "
               "mount)",
    errno.EROFS: "remount it writable or choose another directory",
}


class StorageError(ShearjamError):
    """A file could not be written (full disk, quota, I/O error, read-only file system):
    the message names the file, what was kept, and what to do."""

    def __init__(self, message: str, path: str | None = None):
        super().__init__(message)
        self.path = path


def storage_error(exc: OSError, path: str | Path, kept: str) -> StorageError:
    """The ``StorageError`` of ``exc``, raised while writing ``path`` (or the file the error
    names); ``kept`` says what survives, e.g. "the last checkpoint is kept"."""
    code = exc.errno
    if code is None and "No space left" in str(exc):  # h5py reports errno in its message
        code = errno.ENOSPC
    what = (exc.strerror or os.strerror(code)) if code else " ".join(str(exc).split())
    where = exc.filename or path
    remedy = _REMEDIES.get(code, "fix the cause")
    return StorageError(f"cannot write {where}: {what}; {kept}; {remedy}, then run the same "
                        "command again", str(where))


def sha256_file(path: Path) -> str:
    """sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_problem(directory: Path) -> str | None:
    """Why a file cannot be created in ``directory`` (None: it can), found by making and
    removing one, since permission bits do not tell (root, read-only mounts, full disks)."""
    probe = directory / f".shearjam-probe.{os.getpid()}.tmp"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"x")
        probe.unlink()
    except OSError as exc:
        return str(exc.strerror or exc)
    return None


def fsync_path(path: Path, directory: bool = False) -> None:
    """fsync a file, or a directory (its entries: a rename in it is then durable). A path
    that cannot be opened is passed over; a directory the file system will not fsync too."""
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:  # some filesystems refuse fsync on directories
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.EACCES, errno.EPERM):
            raise
    finally:
        os.close(fd)


def temporary_name(path: Path, folder: Path | None = None) -> Path:
    """Where ``atomic_write`` writes ``path`` first: a hidden name in ``folder`` (default the
    file's own) with the process id, keeping the suffix (numpy adds .npz to a name without)."""
    return (folder or path.parent) / f".{path.stem}.{os.getpid()}.tmp{path.suffix}"


def atomic_write(path: Path, write: Callable[[Path], None], *, kept: str | None = None,
                 tmp_dir: Path | None = None) -> Path:
    """Write ``path`` whole or not at all: ``write(tmp)`` fills a temporary file (in
    ``tmp_dir`` if given, on the same file system), which is fsynced and renamed over
    ``path``, and the folder fsynced. A reader sees the old file or the new one, never part
    of one; a failure removes the temporary file. ``kept``: what survives a failed write (a
    full disk), for the ``StorageError`` that then names the file; without it the OSError
    is raised as it is."""
    tmp = temporary_name(path, tmp_dir)
    try:
        write(tmp)
        fsync_path(tmp)
        os.replace(tmp, path)
        fsync_path(path.parent, directory=True)
    except OSError as exc:
        if kept is None:
            raise
        raise storage_error(exc, path, kept) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()
    return path


def atomic_write_text(path: Path, text: str, **kw: object) -> Path:
    """``atomic_write`` of a UTF-8 text."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), **kw)
