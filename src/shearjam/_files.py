"""File checks shared by the store and the run directory: checksums, a write probe, and
the error of a failed write (a full disk, an I/O error) that names the file."""

from __future__ import annotations

import errno
import hashlib
import os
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
