"""The one lock of a store or a run directory: an exclusive, non-blocking ``fcntl.flock`` on a
file that holds the owner's "pid host", so that a refused process can be told who has it."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import socket
from pathlib import Path


class LockHeld(Exception):
    """Another process holds the lock; ``holder`` is its "pid" or "pid on host"."""

    def __init__(self, holder: str):
        super().__init__(holder)
        self.holder = holder


def acquire(path: Path) -> int:
    """Lock ``path`` (created if needed) and write this process into it; returns the open
    descriptor that holds the lock. Raises LockHeld, or OSError when it cannot be made."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise LockHeld(holder(path)) from None
        raise
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        os.fsync(fd)
    except OSError:  # a full disk: not held, or this process would lock itself out
        release(fd)
        raise
    return fd


def holder(path: Path) -> str:
    """Who the lock file names: "pid", "pid on host", or "?"."""
    try:
        text = path.read_text().split()
    except OSError:
        return "?"
    if not text:
        return "?"
    return text[0] if len(text) < 2 else f"{text[0]} on {text[1]}"


def release(fd: int) -> None:
    """Unlock and close a descriptor from ``acquire``."""
    with contextlib.suppress(OSError):
        fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)
